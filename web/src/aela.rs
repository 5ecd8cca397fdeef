//! The emergency landing's data on its way to the page: each camera frame
//! the companion processed, flattened into a fixed row of numbers so the
//! worker can transfer it with the telemetry chunk, read back into a
//! [`FrameView`] for the map chart; and the names of the state machine's
//! phases and transition reasons, for the timeline chart.

use quadftc_flight::emergency::{Phase, TransitionReason};
use quadftc_sim::CameraFrame;
use quadftc_sim::world::Ground;

/// Candidates a frame row holds (the companion's `MAX_CANDIDATES`).
pub const FRAME_CANDIDATES: usize = quadftc_flight::emergency::MAX_CANDIDATES;
/// Values per candidate: x, y, clearance, ground code, the companion's
/// score, the decision maker's score.
const CANDIDATE_VALUES: usize = 6;
/// Values before the candidates: t, four footprint corners, the emptiest
/// area (x, y, clearance), the candidate count.
const HEAD_VALUES: usize = 1 + 8 + 3 + 1;
/// Values in one frame row.
pub const FRAME_VALUES: usize = HEAD_VALUES + FRAME_CANDIDATES * CANDIDATE_VALUES;

/// One candidate site as the map draws it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CandidateView {
    /// Position on the ground `[m]`.
    pub position_m: [f64; 2],
    /// Free radius around it `[m]`.
    pub clearance_m: f64,
    /// The ground there.
    pub ground: Option<Ground>,
    /// The companion's detector score in [0, 1].
    pub detector_score: f64,
    /// The decision maker's weighted sum, `None` where it does not score
    /// the candidate (not landable, or out of reach).
    pub decision_score: Option<f64>,
}

/// One camera frame as the map draws it.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameView {
    /// When it was taken `[s]`.
    pub t_s: f64,
    /// The ground the image covered, corner after corner `[m]`.
    pub footprint_m: Option<[[f64; 2]; 4]>,
    /// Where a safe crash would cut the motors, and its clearance `[m]`.
    pub emptiest_m: Option<([f64; 2], f64)>,
    /// The candidates, in the companion's order (best detector score first).
    pub candidates: Vec<CandidateView>,
}

/// A frame as one row of [`FRAME_VALUES`] numbers, NaN where a part is absent.
pub fn encode_frame(frame: &CameraFrame) -> [f64; FRAME_VALUES] {
    let mut row = [f64::NAN; FRAME_VALUES];
    row[0] = frame.t_s;
    if let Some(corners) = frame.footprint_m {
        for (i, [x, y]) in corners.into_iter().enumerate() {
            row[1 + 2 * i] = x;
            row[2 + 2 * i] = y;
        }
    }
    let report = &frame.report;
    if let Some(point) = report.emptiest_world_m {
        row[9] = f64::from(point.x);
        row[10] = f64::from(point.y);
        row[11] = f64::from(report.emptiest_clearance_m);
    }
    let candidates = report.candidates();
    row[12] = candidates.len() as f64;
    for (i, c) in candidates.iter().enumerate() {
        let at = HEAD_VALUES + i * CANDIDATE_VALUES;
        row[at] = f64::from(c.position_world_m.x);
        row[at + 1] = f64::from(c.position_world_m.y);
        row[at + 2] = f64::from(c.clearance_m);
        row[at + 3] = f64::from(c.ground as u8);
        row[at + 4] = f64::from(c.detector_score);
        row[at + 5] = frame.decision_scores[i].map_or(f64::NAN, f64::from);
    }
    row
}

/// A row of [`encode_frame`] read back; `None` if it is not one.
pub fn decode_frame(row: &[f64]) -> Option<FrameView> {
    if row.len() != FRAME_VALUES {
        return None;
    }
    let corner = |i: usize| [row[1 + 2 * i], row[2 + 2 * i]];
    let footprint_m = row[1..9].iter().all(|v| v.is_finite()).then(|| [0, 1, 2, 3].map(corner));
    let emptiest_m = row[9..12].iter().all(|v| v.is_finite()).then(|| ([row[9], row[10]], row[11]));
    let count = (row[12] as usize).min(FRAME_CANDIDATES);
    let candidates = (0..count)
        .map(|i| {
            let c = &row[HEAD_VALUES + i * CANDIDATE_VALUES..][..CANDIDATE_VALUES];
            CandidateView {
                position_m: [c[0], c[1]],
                clearance_m: c[2],
                ground: ground_of_code(c[3]),
                detector_score: c[4],
                decision_score: c[5].is_finite().then_some(c[5]),
            }
        })
        .collect();
    Some(FrameView { t_s: row[0], footprint_m, emptiest_m, candidates })
}

/// The ground whose flight-code label is `code`.
fn ground_of_code(code: f64) -> Option<Ground> {
    [Ground::Grass, Ground::Road, Ground::Building, Ground::Tree, Ground::Water, Ground::Person]
        .into_iter()
        .find(|g| f64::from(g.to_flight() as u8) == code)
}

/// The name of the phase with telemetry code `code`; `None` for NaN (no
/// emergency logic) or an unknown code.
pub fn phase_name(code: f64) -> Option<&'static str> {
    small_code(code).and_then(Phase::from_code).map(Phase::name)
}

/// The transition reason with telemetry code `code`; `None` for NaN or an
/// unknown code.
pub fn reason_of(code: f64) -> Option<TransitionReason> {
    small_code(code).and_then(TransitionReason::from_code)
}

/// The name of the transition reason with telemetry code `code`.
pub fn reason_name(code: f64) -> Option<&'static str> {
    reason_of(code).map(TransitionReason::name)
}

/// A telemetry code read back as the integer it was written from.
fn small_code(code: f64) -> Option<u8> {
    (code.is_finite() && (0.0..=255.0).contains(&code) && code.fract() == 0.0).then_some(code as u8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_flight::emergency::{GroundType, LandingReport, SiteCandidate};
    use quadftc_flight::math::Vec3;

    #[test]
    fn a_frame_row_reads_back_as_the_frame() {
        let mut report =
            LandingReport { count: 2, emptiest_world_m: Some(Vec3::new(3.0, -4.0, 0.0)), ..LandingReport::default() };
        report.emptiest_clearance_m = 6.5;
        report.candidates[0] = SiteCandidate {
            position_world_m: Vec3::new(1.0, 2.0, 0.0),
            clearance_m: 2.5,
            ground: GroundType::Road,
            detector_score: 0.75,
        };
        report.candidates[1] = SiteCandidate { ground: GroundType::Grass, ..report.candidates[0] };
        let footprint = [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0], [6.0, 7.0]];
        let mut decision_scores = [None; FRAME_CANDIDATES];
        decision_scores[0] = Some(0.625);
        let frame = CameraFrame { t_s: 7.0, footprint_m: Some(footprint), report, decision_scores };
        let view = decode_frame(&encode_frame(&frame)).expect("a whole row");
        assert_eq!(view.t_s, 7.0);
        assert_eq!(view.footprint_m, Some(footprint));
        assert_eq!(view.emptiest_m, Some(([3.0, -4.0], 6.5)));
        assert_eq!(view.candidates.len(), 2);
        let c = view.candidates[0];
        assert_eq!(
            (c.position_m, c.clearance_m, c.ground, c.detector_score, c.decision_score),
            ([1.0, 2.0], 2.5, Some(Ground::Road), 0.75, Some(0.625))
        );
        assert_eq!((view.candidates[1].ground, view.candidates[1].decision_score), (Some(Ground::Grass), None));

        let bare = CameraFrame {
            t_s: 1.0,
            footprint_m: None,
            report: LandingReport::default(),
            decision_scores: [None; FRAME_CANDIDATES],
        };
        let view = decode_frame(&encode_frame(&bare)).expect("a whole row");
        assert_eq!((view.footprint_m, view.emptiest_m, view.candidates.len()), (None, None, 0));
        assert_eq!(decode_frame(&[0.0; 3]), None);
    }

    #[test]
    fn names_follow_the_codes() {
        for phase in Phase::ALL {
            assert_eq!(phase_name(phase as u8 as f64), Some(phase.name()));
        }
        for reason in TransitionReason::ALL {
            assert_eq!(reason_of(reason as u8 as f64), Some(reason));
            assert_eq!(reason_name(reason as u8 as f64), Some(reason.name()));
        }
        assert_eq!(phase_name(Phase::SafeCrash as u8 as f64), Some("safe crash"));
        assert_eq!(reason_name(TransitionReason::SiteBlocked as u8 as f64), Some("site blocked"));
        assert_eq!(phase_name(f64::NAN), None);
        assert_eq!(phase_name(Phase::ALL.len() as f64), None);
        assert_eq!(phase_name(1.5), None);
        assert_eq!(phase_name(-1.0), None);
    }
}
