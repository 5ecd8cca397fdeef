//! The emergency landing's map: the ground from above, x east to the right
//! and y north up, with the map's shapes, the flown path and its reference,
//! the camera's footprint, the candidates the decision maker scored, the
//! emptiest area and the chosen site.

use plotters::prelude::*;
use quadftc_sim::world::{Ground, Shape};

use super::style::{
    Area, COMPARED_OPACITY, DrawResult, INK, LegendItem, Line, PALETTE, clamped_scale, equal_scale_ranges, px,
    tick_label, titled, value_range, with_legend,
};
use super::{DrawOptions, PlotStore, column_index};
use crate::aela::CandidateView;

/// The chart's title before the camera has seen anything; the drawn title
/// then names the view the candidates come from.
pub const TITLE: &str = "Ground below: the camera's view";

/// Ground colours of the map, as a map reader expects them.
const GRASS_COLOUR: RGBColor = RGBColor(232, 243, 222);
const ROAD_COLOUR: RGBColor = RGBColor(92, 96, 104);
const BUILDING_COLOUR: RGBColor = RGBColor(168, 170, 176);
const WATER_COLOUR: RGBColor = RGBColor(120, 176, 230);
const TREE_COLOUR: RGBColor = RGBColor(70, 150, 80);
const PERSON_COLOUR: RGBColor = RGBColor(220, 38, 38);
/// The halo around a person, the margin the companion keeps from them.
const PERSON_HALO_COLOUR: RGBColor = RGBColor(245, 140, 30);
/// The camera footprint's outline.
const FOOTPRINT_COLOUR: RGBColor = RGBColor(204, 121, 167);
/// The chosen site.
const SITE_COLOUR: RGBColor = RGBColor(230, 159, 0);
/// The emptiest area, where a safe crash cuts the motors.
const EMPTIEST_COLOUR: RGBColor = RGBColor(120, 40, 160);
/// Candidates labelled with their decision score on the map.
const LABELLED_CANDIDATES: usize = 3;

impl PlotStore {
    /// The ground from above, x east to the right and y north up: the map's
    /// shapes, the flown path and its reference, the latest camera
    /// footprint, the latest report's candidates with their scores, the
    /// emptiest area and the chosen site.
    pub(super) fn draw_map(&self, root: &Area, options: &DrawOptions) -> DrawResult<()> {
        let scale = clamped_scale(options.scale);
        let px = |css: f64| px(css, scale);
        // The run's own map and frames; the compared run's when it alone has them.
        let slot = if self.frames[0].is_empty() && !self.frames[1].is_empty() { 1 } else { 0 };
        let frames = &self.frames[slot];
        let latest = frames.last();
        // The report the last choice of a site was made from, as the flight
        // code names it (the run's frames are its reports in order); the
        // latest report's candidates until a site is chosen.
        let run = &self.runs[slot];
        let chosen_report = run
            .get(column_index("site_report"))
            .and_then(|numbers| numbers.iter().rev().find(|n| n.is_finite()))
            .map(|&n| n as usize);
        let reported = match chosen_report {
            Some(number) => frames.get(number),
            None => frames.iter().rev().find(|f| !f.candidates.is_empty()),
        };
        let site = run.get(column_index("site_x_m")).and_then(|xs| {
            let ys = &run[column_index("site_y_m")];
            xs.iter().zip(ys).rev().find(|(x, y)| x.is_finite() && y.is_finite()).map(|(x, y)| [*x, *y])
        });
        let title = match (reported, chosen_report) {
            (Some(frame), Some(_)) => format!("Ground below: the site chosen from the view at t = {:.1} s", frame.t_s),
            (Some(frame), None) => format!("Ground below: candidate sites in the view at t = {:.1} s", frame.t_s),
            (None, _) => TITLE.to_string(),
        };
        let area = titled(root, &title, scale)?;

        let legend: [LegendItem; 12] = [
            (PALETTE[0].to_rgba(), Line::Solid, "flown"),
            (INK.to_rgba(), Line::Dashed, "reference"),
            (FOOTPRINT_COLOUR.to_rgba(), Line::Solid, "camera view"),
            (FOOTPRINT_COLOUR.to_rgba(), Line::Dashed, "view now"),
            (INK.mix(0.7), Line::Solid, "○ MCDM score"),
            (SITE_COLOUR.to_rgba(), Line::Solid, "● chosen"),
            (EMPTIEST_COLOUR.to_rgba(), Line::Solid, "✕ emptiest"),
            (PERSON_COLOUR.to_rgba(), Line::Solid, "● person"),
            (BUILDING_COLOUR.to_rgba(), Line::Solid, "building"),
            (ROAD_COLOUR.to_rgba(), Line::Solid, "road"),
            (WATER_COLOUR.to_rgba(), Line::Solid, "water"),
            (TREE_COLOUR.to_rgba(), Line::Solid, "tree"),
        ];
        let plot_area = with_legend(&area, &legend, scale)?;

        // The view holds what the run flew over and saw, with a margin.
        let mut paths = Vec::new();
        for (run_slot, run) in self.filled_runs() {
            for (names, line) in [(["x_m", "y_m"], Line::Solid), (["ref_x_m", "ref_y_m"], Line::Dashed)] {
                let [x, y] = names.map(|name| &run[column_index(name)]);
                let points: Vec<(f64, f64)> =
                    x.iter().zip(y).map(|(x, y)| (*x, *y)).filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
                if !points.is_empty() {
                    paths.push((run_slot, line, points));
                }
            }
        }
        paths.sort_by_key(|(run_slot, _, _)| core::cmp::Reverse(*run_slot));
        let seen = frames.iter().flat_map(|f| f.footprint_m.into_iter().flatten()).map(|[x, y]| (x, y));
        let sites = reported.into_iter().flat_map(|f| f.candidates.iter().map(|c| (c.position_m[0], c.position_m[1])));
        // The compared run may fly far off (FDI off, say): it does not widen the view.
        let mut extent: Vec<(f64, f64)> = paths
            .iter()
            .filter(|(run_slot, _, _)| *run_slot == slot)
            .flat_map(|(_, _, points)| points.iter().copied())
            .collect();
        extent.extend(seen.chain(sites).chain(site.map(|[x, y]| (x, y))));
        let (x_min, x_max) = value_range(extent.iter().map(|p| p.0));
        let (y_min, y_max) = value_range(extent.iter().map(|p| p.1));
        let padded = [(x_min - 3.0, y_min - 3.0), (x_max + 3.0, y_max + 3.0)];

        let (label_x, label_y, margin) = (px(36.0), px(50.0), px(10.0));
        let (width_px, height_px) = plot_area.dim_in_pixel();
        let plot_width = (width_px as i32 - label_y - 2 * margin).max(1) as f64;
        let plot_height = (height_px as i32 - label_x - 2 * margin).max(1) as f64;
        let (x_range, y_range) = equal_scale_ranges(padded.into_iter(), plot_width / plot_height);
        let view = [x_range.start, x_range.end, y_range.start, y_range.end];
        let metres_to_px = plot_width / (x_range.end - x_range.start);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(margin)
            .x_label_area_size(label_x)
            .y_label_area_size(label_y)
            .build_cartesian_2d(x_range, y_range)?;
        let label_font = ("sans-serif", px(12.0)).into_font().color(&INK);
        chart.plotting_area().fill(&GRASS_COLOUR)?;
        chart
            .configure_mesh()
            .x_desc("x east [m]")
            .y_desc("y north [m]")
            .axis_desc_style(label_font.clone())
            .label_style(label_font)
            .bold_line_style(WHITE.mix(0.6))
            .light_line_style(TRANSPARENT)
            .axis_style(INK)
            .x_labels(8)
            .y_labels(6)
            .x_label_formatter(&tick_label)
            .y_label_formatter(&tick_label)
            .draw()?;

        // Ground first, in order of what shows from above; people last, as dots.
        let shapes = &self.maps[slot];
        let mut ordered: Vec<&Shape> = shapes.iter().filter(|s| s.ground != Ground::Person).collect();
        ordered.sort_by_key(|s| s.ground.precedence());
        for shape in ordered {
            let polygon = clip_polygon(&shape_outline(shape), view);
            if polygon.len() >= 3 {
                let colour = ground_colour(shape.ground);
                let opacity = if shape.ground == Ground::Tree { 0.85 } else { 1.0 };
                chart.draw_series(core::iter::once(Polygon::new(polygon, colour.mix(opacity).filled())))?;
            }
        }
        let inside = |[x, y]: [f64; 2]| (view[0]..=view[1]).contains(&x) && (view[2]..=view[3]).contains(&y);
        for person in shapes.iter().filter(|s| s.ground == Ground::Person && inside(s.center_m)) {
            let at = (person.center_m[0], person.center_m[1]);
            let radius_px = (person.radius_m.unwrap_or(0.4) * metres_to_px).round() as i32;
            let halo_px = radius_px.max(px(3.0)) + px(4.0);
            chart.draw_series(core::iter::once(Circle::new(at, halo_px, PERSON_HALO_COLOUR.mix(0.35).filled())))?;
            chart.draw_series(core::iter::once(Circle::new(at, radius_px.max(px(3.0)), PERSON_COLOUR.filled())))?;
        }

        for (run_slot, line, points) in &paths {
            let opacity = if *run_slot == 0 { 1.0 } else { COMPARED_OPACITY };
            let colour = if *line == Line::Solid { PALETTE[0] } else { INK };
            let style = colour.mix(opacity).stroke_width(px(if *line == Line::Solid { 2.0 } else { 1.4 }) as u32);
            // Plotters does not clip: only the stretches inside the view are drawn.
            for stretch in points.split(|&(x, y)| !inside([x, y])).filter(|stretch| stretch.len() > 1) {
                let points = stretch.iter().copied();
                match line {
                    Line::Solid => chart.draw_series(LineSeries::new(points, style))?,
                    Line::Dashed => chart.draw_series(DashedLineSeries::new(points, px(5.0), px(3.0), style))?,
                };
            }
        }
        // The view the candidates come from solid, the camera's view now dashed.
        let outline =
            |corners: [[f64; 2]; 4]| corners.iter().chain(&corners[..1]).map(|&[x, y]| (x, y)).collect::<Vec<_>>();
        if let Some(corners) = reported.and_then(|f| f.footprint_m) {
            chart.draw_series(LineSeries::new(outline(corners), FOOTPRINT_COLOUR.stroke_width(px(2.0) as u32)))?;
        }
        if let Some(corners) = latest.filter(|f| !reported.is_some_and(|r| r.t_s == f.t_s)).and_then(|f| f.footprint_m)
        {
            let style = FOOTPRINT_COLOUR.stroke_width(px(1.5) as u32);
            chart.draw_series(DashedLineSeries::new(outline(corners), px(5.0), px(3.0), style))?;
        }
        // The scores go on last, over the site's marker, each on a light patch.
        let mut labels: Vec<(String, (i32, i32))> = Vec::new();
        let (label_w, label_h) = (px(52.0), px(14.0));
        if let Some(frame) = reported {
            // Label corners placed so far `[px]`: a label that would cover one moves down a line.
            let mut placed: Vec<(i32, i32)> = Vec::new();
            // The site's marker counts as a label: scores keep off it.
            if let Some([x, y]) = site {
                let (x_px, y_px) = chart.backend_coord(&(x, y));
                placed.push((x_px - px(8.0), y_px - px(8.0)));
            }
            // The decision maker's ranking, best first; the sites it does
            // not score (unlandable, out of reach) last, faded and unlabelled.
            let mut ranked: Vec<&CandidateView> = frame.candidates.iter().collect();
            ranked.sort_by(|a, b| {
                let key = |c: &CandidateView| c.decision_score.unwrap_or(f64::NEG_INFINITY);
                key(b).total_cmp(&key(a))
            });
            for (rank, candidate) in ranked.into_iter().enumerate() {
                let [x, y] = candidate.position_m;
                let ring: Vec<(f64, f64)> = circle_points([x, y], candidate.clearance_m).collect();
                let labelled = rank < LABELLED_CANDIDATES && candidate.decision_score.is_some();
                let opacity = if labelled { 0.9 } else { 0.45 };
                chart.draw_series(core::iter::once(Polygon::new(ring.clone(), WHITE.mix(0.25).filled())))?;
                chart.draw_series(LineSeries::new(ring, INK.mix(opacity).stroke_width(px(1.2) as u32)))?;
                chart.draw_series(core::iter::once(Circle::new((x, y), px(2.0), INK.mix(opacity).filled())))?;
                if let Some(score) = candidate.decision_score.filter(|_| labelled) {
                    let text = format!("{}: {:.2}", rank + 1, score);
                    let (x_px, y_px) = chart.backend_coord(&(x, y));
                    let mut corner = (x_px + px(9.0), y_px - px(17.0));
                    while placed.iter().any(|&(a, b)| (a - corner.0).abs() < label_w && (b - corner.1).abs() < label_h)
                    {
                        corner.1 += label_h;
                    }
                    placed.push(corner);
                    labels.push((text, corner));
                }
            }
        }
        if let Some(([x, y], _)) = reported.or(latest).and_then(|f| f.emptiest_m) {
            let style = EMPTIEST_COLOUR.stroke_width(px(2.5) as u32);
            chart.draw_series(core::iter::once(Cross::new((x, y), px(6.0), style)))?;
        }
        if let Some([x, y]) = site {
            chart.draw_series(core::iter::once(
                EmptyElement::at((x, y))
                    + Circle::new((0, 0), px(7.0), SITE_COLOUR.filled())
                    + Circle::new((0, 0), px(7.0), INK.stroke_width(px(1.5) as u32)),
            ))?;
        }
        let label_style = ("sans-serif", px(12.0)).into_font().color(&INK);
        for (text, (x_px, y_px)) in labels {
            let patch = [(x_px - px(2.0), y_px - px(1.0)), (x_px + label_w - px(4.0), y_px + label_h - px(1.0))];
            root.draw(&Rectangle::new(patch, WHITE.mix(0.8).filled()))?;
            root.draw(&Text::new(text, (x_px, y_px), label_style.clone()))?;
        }
        Ok(())
    }
}

fn ground_colour(ground: Ground) -> RGBColor {
    match ground {
        Ground::Grass => GRASS_COLOUR,
        Ground::Road => ROAD_COLOUR,
        Ground::Water => WATER_COLOUR,
        Ground::Building => BUILDING_COLOUR,
        Ground::Tree => TREE_COLOUR,
        Ground::Person => PERSON_COLOUR,
    }
}

/// Points around a circle `[m]`, enough to look round at chart sizes.
fn circle_points(center_m: [f64; 2], radius_m: f64) -> impl Iterator<Item = (f64, f64)> {
    const SIDES: usize = 32;
    (0..=SIDES).map(move |i| {
        let angle = core::f64::consts::TAU * i as f64 / SIDES as f64;
        (center_m[0] + radius_m * angle.cos(), center_m[1] + radius_m * angle.sin())
    })
}

/// A shape's outline as a polygon `[m]`.
fn shape_outline(shape: &Shape) -> Vec<(f64, f64)> {
    match shape.corners_m() {
        Some(corners) => corners.into_iter().map(|[x, y]| (x, y)).collect(),
        None => circle_points(shape.center_m, shape.radius_m.unwrap_or(0.0)).collect(),
    }
}

/// A polygon cut to the view `[x_min, x_max, y_min, y_max]` (Sutherland-
/// Hodgman): plotters does not clip, and a road runs far past the view.
fn clip_polygon(polygon: &[(f64, f64)], view: [f64; 4]) -> Vec<(f64, f64)> {
    let [x_min, x_max, y_min, y_max] = view;
    // Each edge of the view: whether it bounds x (else y), whether the inside
    // lies above it, and where it is.
    let edges = [(true, true, x_min), (true, false, x_max), (false, true, y_min), (false, false, y_max)];
    let mut points = polygon.to_vec();
    for (on_x, above, value) in edges {
        let inside = |x: f64, y: f64, value: f64| {
            let v = if on_x { x } else { y };
            if above { v >= value } else { v <= value }
        };
        let input = core::mem::take(&mut points);
        for (i, &(x, y)) in input.iter().enumerate() {
            let (px, py) = input[(i + input.len() - 1) % input.len()];
            let crossing = || {
                let f = if on_x { (value - px) / (x - px) } else { (value - py) / (y - py) };
                (px + f * (x - px), py + f * (y - py))
            };
            match (inside(x, y, value), inside(px, py, value)) {
                (true, true) => points.push((x, y)),
                (true, false) => points.extend([crossing(), (x, y)]),
                (false, true) => points.push(crossing()),
                (false, false) => {}
            }
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygons_are_cut_to_the_view() {
        let square = [(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)];
        let clipped = clip_polygon(&square, [-1.0, 1.0, -1.0, 1.0]);
        assert_eq!(clipped.len(), 4);
        assert!(clipped.iter().all(|(x, y)| x.abs() <= 1.0 + 1e-12 && y.abs() <= 1.0 + 1e-12));
        assert_eq!(clip_polygon(&square, [-10.0, 10.0, -10.0, 10.0]).len(), 4);
        assert!(clip_polygon(&square, [5.0, 6.0, 5.0, 6.0]).is_empty());
    }
}
