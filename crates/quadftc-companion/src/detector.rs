//! Landing-site detection, section 2: "on-line images in the drone's Field
//! of View ... along with image processing algorithms are implemented for
//! suitable landing site detection as well as obstacles/human detection ...
//! The area that is free from the obstacle and closest to the center of the
//! image is defined as the most immediate and suitable landing zone."
//!
//! 1. Segmentation cleanup: a hazard label no neighbour shares is a
//!    classifier mistake (every real obstacle, a person included, covers
//!    more than one pixel at the camera's resolution) and takes its
//!    neighbours' majority label.
//! 2. Masks: obstacles (anything not grass or road, pixels that see no
//!    ground, and the image border, beyond which nothing is known) and people.
//! 3. Distance transforms of both masks, less half a pixel (an edge may lie
//!    anywhere in its pixel), scaled to metres by each pixel's ground sample
//!    distance (the footprint follows altitude and attitude). The border
//!    counts for both: what lies beyond it, a person included, is unknown.
//! 4. Clearance = distance to the nearest obstacle, or to the nearest person
//!    less a margin; a site needs the vehicle's radius plus the position
//!    uncertainty.
//! 5. Candidates: free pixels scored by closeness to the image centre (the
//!    paper's rule) with a bonus for clearance, picked greedily with a
//!    minimum separation, at most eight.
//! 6. The emptiest area for a safe crash: the point farthest from people,
//!    buildings and roads.

use alloc::vec::Vec;

use quadftc_flight::emergency::{GroundType, LandingReport, MAX_CANDIDATES, SiteCandidate};
use quadftc_flight::math::Vec3;

use crate::camera::{CameraModel, CameraPose};
use crate::distance::squared_distance_px2;
use crate::image::{ClassImage, UNKNOWN_LABEL};

/// Settings of the detector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetectorConfig {
    /// Radius of the vehicle with its propellers `[m]` (S500: 0.243 m arms
    /// plus 0.13 m propeller radius).
    pub vehicle_radius_m: f64,
    /// How far the vehicle may touch down from the site it aims for: the
    /// estimator's position error, the image's pose error projected to
    /// the ground and the position loop's tracking error `[m]`.
    pub position_uncertainty_m: f64,
    /// Extra distance kept from people beyond the clearance `[m]`.
    pub person_margin_m: f64,
    /// Smallest distance between two reported candidates `[m]`.
    pub min_separation_m: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            vehicle_radius_m: 0.4,
            position_uncertainty_m: 1.0,
            person_margin_m: 2.0,
            min_separation_m: 3.0,
        }
    }
}

impl DetectorConfig {
    /// The clearance a site needs `[m]`.
    pub fn required_clearance_m(&self) -> f64 {
        self.vehicle_radius_m + self.position_uncertainty_m
    }
}

/// One camera frame as the companion receives it.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// The segmented image.
    pub image: ClassImage,
    /// The autopilot's estimated pose when the image was taken.
    pub pose: CameraPose,
    /// The camera that took it.
    pub camera: CameraModel,
    /// The site the flight code is flying to, whose clearance the report
    /// returns `[x, y]` `[m]`.
    pub target_world_m: Option<[f64; 2]>,
}

fn is_landable(label: u8) -> bool {
    GroundType::from_code(label).is_some_and(GroundType::is_landable)
}

/// Step 1: isolated hazard labels take their neighbours' majority.
fn clean(image: &ClassImage) -> ClassImage {
    let mut cleaned = image.clone();
    let (w, h) = (image.width_px, image.height_px);
    for row in 0..h {
        for col in 0..w {
            let label = image.get(col, row);
            if label == GroundType::Grass as u8 || label == UNKNOWN_LABEL {
                continue;
            }
            let mut counts = [0u8; GroundType::ALL.len()];
            let mut shared = false;
            for (dc, dr) in NEIGHBOURS {
                let (c, r) = (col as isize + dc, row as isize + dr);
                if c < 0 || r < 0 || c as usize >= w || r as usize >= h {
                    continue;
                }
                let neighbour = image.get(c as usize, r as usize);
                shared |= neighbour == label;
                if let Some(slot) = counts.get_mut(usize::from(neighbour)) {
                    *slot += 1;
                }
            }
            if !shared {
                // Ties go to the lower code, the more landable ground.
                let majority = (0..counts.len()).max_by_key(|&k| (counts[k], core::cmp::Reverse(k))).unwrap_or(0);
                cleaned.set(col, row, majority as u8);
            }
        }
    }
    cleaned
}

const NEIGHBOURS: [(isize, isize); 8] = [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)];

/// Distance `[m]` from every pixel to the nearest pixel where `hazard`
/// holds, the one-pixel ring around the image counting as a hazard when
/// `border_is_hazard`.
fn distance_m(
    image: &ClassImage,
    ground_sample_m: &[f64],
    border_is_hazard: bool,
    hazard: impl Fn(u8) -> bool,
) -> Vec<f64> {
    let (w, h) = (image.width_px, image.height_px);
    let (pw, ph) = (w + 2, h + 2);
    let mut mask = alloc::vec![border_is_hazard; pw * ph];
    for row in 0..h {
        for col in 0..w {
            mask[(row + 1) * pw + col + 1] = hazard(image.get(col, row));
        }
    }
    let d2 = squared_distance_px2(&mask, pw, ph);
    let mut out = Vec::with_capacity(w * h);
    for row in 0..h {
        for col in 0..w {
            // Centre to centre, less half a pixel: the hazard's edge may lie
            // anywhere within its pixel.
            let distance_px = (libm::sqrt(d2[(row + 1) * pw + col + 1]) - 0.5).max(0.0);
            out.push(distance_px * ground_sample_m[row * w + col]);
        }
    }
    out
}

/// Runs the detector on one frame.
pub fn detect(config: &DetectorConfig, frame: &Frame) -> LandingReport {
    let mut report = LandingReport::default();
    let (w, h) = (frame.image.width_px, frame.image.height_px);
    // A frame whose declared size does not match its pixels (or overflows)
    // is refused before anything loops over the declared size.
    if w == 0 || h == 0 || w.checked_mul(h) != Some(frame.image.labels.len()) {
        return report;
    }
    let image = clean(&frame.image);
    let camera = &frame.camera;
    let projector = camera.projector(&frame.pose);
    let ground: Vec<Option<[f64; 2]>> =
        (0..w * h).map(|i| projector.ground_point((i % w) as f64 + 0.5, (i / w) as f64 + 0.5)).collect();
    // Ground sample distance: the shorter step to a neighbour, so the
    // clearance in metres is never overstated where the view is oblique.
    let ground_sample_m: Vec<f64> = (0..w * h)
        .map(|i| {
            let (col, row) = (i % w, i / w);
            let neighbour_col = if col + 1 < w { i + 1 } else { i.wrapping_sub(1) };
            let neighbour_row = if row + 1 < h { i + w } else { i.wrapping_sub(w) };
            let step = |j: usize| match (ground[i], ground.get(j).copied().flatten()) {
                (Some(a), Some(b)) => libm::hypot(a[0] - b[0], a[1] - b[1]),
                _ => f64::INFINITY,
            };
            step(neighbour_col).min(step(neighbour_row))
        })
        .collect();
    let known = |i: usize| ground[i].is_some() && ground_sample_m[i].is_finite();
    let obstacle = distance_m(&image, &ground_sample_m, true, |l| !is_landable(l));
    let person = distance_m(&image, &ground_sample_m, true, |l| l == GroundType::Person as u8);
    let crash_hazard = distance_m(&image, &ground_sample_m, true, |l| {
        matches!(GroundType::from_code(l), Some(GroundType::Person | GroundType::Building | GroundType::Road))
    });

    let required_m = config.required_clearance_m();
    let centre = (0.5 * w as f64, 0.5 * h as f64);
    let half_diagonal = libm::hypot(centre.0, centre.1);
    let off_centre =
        |i: usize| libm::hypot((i % w) as f64 + 0.5 - centre.0, (i / w) as f64 + 0.5 - centre.1) / half_diagonal;
    let clearance = |i: usize| obstacle[i].min(person[i] - config.person_margin_m);

    let mut eligible: Vec<(usize, f64)> = (0..w * h)
        .filter(|&i| known(i) && is_landable(image.labels[i]) && clearance(i) >= required_m)
        .map(|i| (i, 0.7 * (1.0 - off_centre(i)) + 0.3 * (clearance(i) / (2.0 * required_m)).min(1.0)))
        .collect();
    // Best score first; equal scores in pixel order, so the result does not
    // depend on the sort's internals.
    eligible.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut count = 0usize;
    for (i, score) in eligible {
        if count == MAX_CANDIDATES {
            break;
        }
        let Some(point) = ground[i] else { continue };
        let separated = report.candidates[..count].iter().all(|c| {
            libm::hypot(f64::from(c.position_world_m.x) - point[0], f64::from(c.position_world_m.y) - point[1])
                >= config.min_separation_m
        });
        if separated {
            report.candidates[count] = SiteCandidate {
                position_world_m: Vec3::new(point[0] as f32, point[1] as f32, 0.0),
                clearance_m: clearance(i) as f32,
                ground: image.ground(i % w, i / w).unwrap_or_default(),
                detector_score: score as f32,
            };
            count += 1;
        }
    }
    report.count = count as u8;
    report.required_clearance_m = required_m as f32;
    // Freed before the target's own distances are measured, so a frame
    // with a target peaks no higher than one without (tests/tests/memory.rs).
    drop((obstacle, person));
    // A point's pixel: the one seeing the ground nearest it, if that is
    // within a pixel's reach (else the point is out of view).
    let pixel_of = |point: [f64; 2]| {
        (0..w * h)
            .filter_map(|i| ground[i].map(|p| (i, libm::hypot(p[0] - point[0], p[1] - point[1]))))
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .filter(|&(i, d)| d <= ground_sample_m[i])
    };
    // The flown-to site was found free in an earlier frame; this one checks
    // what it shows of the site's surroundings, and the border hides only
    // what that frame saw. Counted as a hazard, the border came within the
    // required clearance of the site low in the descent (5 m up a 90°
    // image leaning 13-20° into a wind reaches 2-3 m upwind of the point
    // below), and each re-plan chose a site nearer the image centre,
    // downwind: 15 of the 200 windy worlds walked downwind until the end.
    if let Some((i, distance)) = frame.target_world_m.and_then(pixel_of) {
        let seen = |hazard: fn(u8) -> bool| distance_m(&image, &ground_sample_m, false, hazard)[i];
        let obstacle_seen = seen(|l| !is_landable(l));
        let person_seen = seen(|l| l == GroundType::Person as u8);
        let clearance_seen = obstacle_seen.min(person_seen - config.person_margin_m);
        report.target_clearance_m = Some((clearance_seen - distance).max(0.0) as f32);
    }
    let [x, y, _] = frame.pose.position_world_m;
    if let Some((i, distance)) = pixel_of([x, y]) {
        report.nadir_clearance_m = Some((crash_hazard[i] - distance).max(0.0) as f32);
    }

    // Farthest from what a falling vehicle must not hit; nearer the centre
    // (less to fly) on a tie.
    let emptiest = (0..w * h)
        .filter(|&i| known(i) && crash_hazard[i] > 0.0 && crash_hazard[i].is_finite())
        .max_by(|&a, &b| crash_hazard[a].total_cmp(&crash_hazard[b]).then(off_centre(b).total_cmp(&off_centre(a))));
    if let Some(i) = emptiest {
        report.emptiest_world_m = ground[i].map(|p| Vec3::new(p[0] as f32, p[1] as f32, 0.0));
        report.emptiest_clearance_m = crash_hazard[i] as f32;
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    const CAMERA: CameraModel =
        CameraModel { field_of_view_rad: core::f64::consts::FRAC_PI_2, width_px: 40, height_px: 40 };

    /// A frame from 10 m straight above the origin: 20 m across, 0.5 m per
    /// pixel; pixel (c, r) sees x = 10 − 0.5 (r + 0.5), y = 10 − 0.5 (c + 0.5).
    fn frame(draw: impl Fn(&mut ClassImage)) -> Frame {
        let mut image = ClassImage::filled(40, 40, GroundType::Grass as u8);
        draw(&mut image);
        Frame {
            image,
            pose: CameraPose { position_world_m: [0.0, 0.0, 10.0], euler_rad: [0.0; 3] },
            camera: CAMERA,
            target_world_m: None,
        }
    }

    fn block(image: &mut ClassImage, cols: core::ops::Range<usize>, rows: core::ops::Range<usize>, ground: GroundType) {
        for r in rows {
            for c in cols.clone() {
                image.set(c, r, ground as u8);
            }
        }
    }

    fn detect_default(frame: &Frame) -> LandingReport {
        detect(&DetectorConfig::default(), frame)
    }

    #[test]
    fn a_frame_whose_size_does_not_match_its_pixels_is_refused() {
        for (width_px, height_px) in [(41, 40), (usize::MAX, 2), (0, 40)] {
            let mut bad = frame(|_| {});
            bad.image.width_px = width_px;
            bad.image.height_px = height_px;
            let report = detect_default(&bad);
            assert_eq!(report.count, 0, "{width_px}×{height_px}");
        }
    }

    #[test]
    fn an_empty_field_gives_the_centre_first() {
        let report = detect_default(&frame(|_| {}));
        assert_eq!(report.count as usize, MAX_CANDIDATES);
        let best = report.candidates[0];
        // The four pixels around the centre tie on distance; the first in
        // pixel order, (19, 19), sees (0.25, 0.25).
        assert!(
            (best.position_world_m.x - 0.25).abs() < 1e-6 && (best.position_world_m.y - 0.25).abs() < 1e-6,
            "{best:?}"
        );
        assert_eq!(best.ground, GroundType::Grass);
        // Clearance: the border (20 px away, less half a pixel, of 0.5 m)
        // may hide a person, so less the 2 m margin: 7.75 m.
        assert!((best.clearance_m - 7.75).abs() < 1e-6, "{best:?}");
        for pair in report.candidates().windows(2) {
            assert!(pair[0].detector_score >= pair[1].detector_score);
        }
    }

    #[test]
    fn a_building_in_the_centre_moves_the_site_to_its_edge_plus_the_clearance() {
        // A building over pixels 12..28 both ways: x and y in [-4, 4] m.
        let report = detect_default(&frame(|image| block(image, 12..28, 12..28, GroundType::Building)));
        let required = DetectorConfig::default().required_clearance_m() as f32;
        assert!(report.count > 0);
        for site in report.candidates() {
            let p = site.position_world_m;
            let outside = p.x.abs().max(p.y.abs()) - 4.0;
            assert!(outside >= required - 0.01, "{site:?} is {outside} m from the building");
            assert!(site.clearance_m >= required);
        }
        // The nearest free ring: just beyond 4 m + 1.4 m, i.e. at most 6 m out.
        let best = report.candidates[0].position_world_m;
        assert!(best.x.abs().max(best.y.abs()) < 6.0, "{best:?}");
    }

    #[test]
    fn people_keep_their_margin_and_water_is_never_a_site() {
        let report = detect_default(&frame(|image| {
            block(image, 19..21, 19..21, GroundType::Person);
            block(image, 0..40, 0..10, GroundType::Water);
        }));
        let config = DetectorConfig::default();
        let from_person = (config.required_clearance_m() + config.person_margin_m) as f32;
        for site in report.candidates() {
            let p = site.position_world_m;
            // The person covers x, y in [-0.5, 0.5]; water is x > 5.
            let to_person = libm::hypotf((p.x.abs() - 0.5).max(0.0), (p.y.abs() - 0.5).max(0.0));
            assert!(to_person >= from_person - 0.3, "{site:?}: {to_person} m from the person");
            assert!(p.x < 5.0 - 1.3, "{site:?} is at the water");
            assert_eq!(site.ground, GroundType::Grass);
        }
        // A crash away from the person, not in the water's direction only:
        // the emptiest point is far from the person.
        let emptiest = report.emptiest_world_m.expect("emptiest");
        assert!(libm::hypotf(emptiest.x, emptiest.y) > 5.0, "{emptiest:?}");
    }

    #[test]
    fn isolated_misclassifications_are_cleaned_but_a_two_pixel_person_is_kept() {
        let speckled = frame(|image| {
            for (c, r) in [(5, 5), (20, 20), (33, 8), (9, 30)] {
                image.set(c, r, GroundType::Person as u8);
            }
        });
        let clean_report = detect_default(&frame(|_| {}));
        assert_eq!(detect_default(&speckled), clean_report, "single pixels changed the report");
        let person = detect_default(&frame(|image| block(image, 20..22, 20..21, GroundType::Person)));
        assert_ne!(person, clean_report, "a two-pixel person was cleaned away");
    }

    #[test]
    fn the_target_site_is_checked_when_in_view() {
        let with_target = |target: [f64; 2]| {
            let mut f = frame(|image| block(image, 16..24, 16..24, GroundType::Building));
            f.target_world_m = Some(target);
            detect_default(&f)
        };
        // The building covers x, y in [-2, 2]. On it: no clearance; 5 m
        // out: 3 m to the building, less half a pixel; 9 m out, 1 m from
        // the border: 7 m to the building, the border not counted (it hides
        // only what this frame does not show of a site found free from
        // higher up); 30 m out: not in view.
        assert_eq!(with_target([0.0, 0.0]).target_clearance_m, Some(0.0));
        let free = with_target([5.0, 0.0]).target_clearance_m.expect("in view");
        assert!((free - 2.75).abs() < 0.2, "{free}");
        let by_the_border = with_target([9.0, 0.0]).target_clearance_m.expect("in view");
        assert!((by_the_border - 6.75).abs() < 0.2, "{by_the_border}");
        assert_eq!(with_target([30.0, 0.0]).target_clearance_m, None);
    }

    #[test]
    fn nothing_free_gives_no_candidate() {
        let report = detect_default(&frame(|image| block(image, 0..40, 0..40, GroundType::Tree)));
        assert_eq!(report.count, 0);
    }
}
