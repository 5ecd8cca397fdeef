//! The emergency state machine's timeline: one row per phase, a bar where
//! the run was in it, each bar labelled with why it began.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use quadftc_flight::emergency::Phase;

use super::style::{Area, COMPARED_OPACITY, DrawResult, GRID, INK, anchored, clamped_scale, px, tick_label, titled};
use super::{ChartGeometry, DrawOptions, PlotStore, column_index};
use crate::aela::{phase_name, reason_name};

/// The chart's title.
pub const TITLE: &str = "Emergency state machine";

/// Each phase's colour on the timeline, by code.
const PHASE_COLOURS: [RGBColor; Phase::ALL.len()] = [
    RGBColor(150, 160, 170), // nominal
    RGBColor(213, 94, 0),    // fault detected
    RGBColor(230, 159, 0),   // stabilised
    RGBColor(240, 228, 66),  // searching
    RGBColor(204, 121, 167), // site selected
    RGBColor(86, 180, 233),  // approaching
    RGBColor(0, 114, 178),   // descending
    RGBColor(0, 158, 115),   // landed
    RGBColor(160, 20, 20),   // safe crash
];

/// A stretch of time in one phase, and why it began.
#[derive(Debug, PartialEq)]
pub struct PhaseSegment {
    pub phase: usize,
    pub reason: f64,
    pub start_s: f64,
    pub end_s: f64,
}

/// The runs of equal phase in a run's telemetry; rows without emergency
/// logic (NaN) break no run and start none.
pub fn phase_segments(time_s: &[f64], phase: &[f64], reason: &[f64]) -> Vec<PhaseSegment> {
    let mut segments: Vec<PhaseSegment> = Vec::new();
    for ((&t, &code), &why) in time_s.iter().zip(phase).zip(reason) {
        if phase_name(code).is_none() {
            continue;
        }
        let code = code as usize;
        match segments.last_mut() {
            Some(last) if last.phase == code => last.end_s = t,
            _ => {
                if let Some(last) = segments.last_mut() {
                    last.end_s = t;
                }
                segments.push(PhaseSegment { phase: code, reason: why, start_s: t, end_s: t });
            }
        }
    }
    segments
}

/// The phase segments of one run's telemetry.
pub fn run_segments(run: &[Vec<f64>]) -> Vec<PhaseSegment> {
    phase_segments(&run[0], &run[column_index("emergency_state")], &run[column_index("emergency_reason")])
}

/// The spans of a run's telemetry `(start, end) [s]` in which the flight
/// code's emergency logic was in its landed phase: at rest on the ground,
/// commanding and detecting nothing. The last runs to the latest record.
pub fn landed_spans(run: &[Vec<f64>]) -> Vec<(f64, f64)> {
    run_segments(run)
        .iter()
        .filter(|segment| segment.phase == Phase::Landed as usize)
        .map(|segment| (segment.start_s, segment.end_s))
        .collect()
}

impl PlotStore {
    pub(super) fn draw_timeline(&self, root: &Area, options: &DrawOptions) -> DrawResult<ChartGeometry> {
        let scale = clamped_scale(options.scale);
        let px = |css: f64| px(css, scale);
        let t_end_s = options.t_end_s.max(1e-3);
        let area = titled(root, TITLE, scale)?;
        let rows = Phase::ALL.len() as f64;
        // Phase 0 on the top row.
        let row_y = |phase: usize| rows - 1.0 - phase as f64;
        let mut chart = ChartBuilder::on(&area)
            .margin_left(px(6.0))
            .margin_right(px(14.0))
            .margin_bottom(px(4.0))
            .margin_top(px(6.0))
            .x_label_area_size(px(38.0))
            .y_label_area_size(px(96.0))
            .build_cartesian_2d(0.0..t_end_s, -0.6..rows - 0.4)?;
        let label_font = ("sans-serif", px(12.0)).into_font().color(&INK);
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .axis_desc_style(label_font.clone())
            .label_style(label_font.clone())
            .bold_line_style(GRID)
            .light_line_style(WHITE)
            .axis_style(INK)
            .disable_y_mesh()
            .y_labels(0)
            .x_labels(8)
            .x_label_formatter(&tick_label)
            .draw()?;
        let name_style = anchored(label_font, HPos::Right, VPos::Center);
        for (phase, name) in Phase::ALL.iter().map(|p| p.name()).enumerate() {
            let y = row_y(phase);
            chart.draw_series(LineSeries::new([(0.0, y), (t_end_s, y)], GRID.stroke_width(1)))?;
            let (x_px, y_px) = chart.backend_coord(&(0.0, y));
            root.draw(&Text::new(name.to_string(), (x_px - px(6.0), y_px), name_style.clone()))?;
        }
        for (slot, run) in self.filled_runs().collect::<Vec<_>>().into_iter().rev() {
            let (half, offset, opacity) = if slot == 0 { (0.28, 0.0, 1.0) } else { (0.08, -0.36, COMPARED_OPACITY) };
            let mut previous: Option<f64> = None;
            for segment in &run_segments(run) {
                let y = row_y(segment.phase) + offset;
                let colour = PHASE_COLOURS[segment.phase].mix(opacity);
                let bar =
                    [(segment.start_s, y - half), (segment.end_s.max(segment.start_s + 1e-3 * t_end_s), y + half)];
                chart.draw_series(core::iter::once(Rectangle::new(bar, colour.filled())))?;
                if let Some(previous_y) = previous {
                    let step = [(segment.start_s, previous_y), (segment.start_s, y)];
                    chart.draw_series(LineSeries::new(step, INK.mix(0.5 * opacity).stroke_width(px(1.0) as u32)))?;
                }
                previous = Some(y);
                if slot == 0
                    && let Some(reason) = reason_name(segment.reason).filter(|r| !r.is_empty())
                {
                    let (at, side) = reason_label_anchor(segment.start_s, bar[1].0, t_end_s);
                    let font = ("sans-serif", px(11.0)).into_font().color(&INK);
                    let style = anchored(font, side, VPos::Center);
                    let dx = if matches!(side, HPos::Right) { -px(4.0) } else { px(4.0) };
                    chart.draw_series(core::iter::once(
                        EmptyElement::at((at, y)) + Text::new(reason.to_string(), (dx, 0), style),
                    ))?;
                }
            }
        }
        Ok(ChartGeometry::of(chart.plotting_area().get_pixel_range(), t_end_s))
    }
}

/// Where a phase's reason goes `[s]`, and which way its text runs from
/// there: on the bar's own row, where no other phase's bar is, right of
/// the bar's end, or left of its start for a bar that runs on to the end of
/// the axis (landed). Above the bar, a label would cover the row above.
fn reason_label_anchor(start_s: f64, bar_end_s: f64, t_end_s: f64) -> (f64, HPos) {
    if bar_end_s > 0.72 * t_end_s { (start_s, HPos::Right) } else { (bar_end_s, HPos::Left) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_flight::emergency::TransitionReason;

    #[test]
    fn reasons_are_written_beside_their_bar_never_over_it() {
        // (start, end) of bars on a 60 s axis: a short early one, a long one
        // ending late, and the landed bar running to the end.
        for (start_s, end_s) in [(6.0, 7.0), (20.0, 51.0), (51.0, 60.0)] {
            let (at, side) = reason_label_anchor(start_s, end_s, 60.0);
            let clear = match side {
                HPos::Left => at >= end_s,
                HPos::Right => at <= start_s,
                HPos::Center => false,
            };
            assert!(clear, "the label of the bar {start_s}-{end_s} s starts at {at} s over the bar");
        }
    }

    #[test]
    fn phase_segments_follow_the_changes() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let [detected, landed] = [Phase::FaultDetected, Phase::Landed].map(|p| p as u8 as f64);
        let [identified, touchdown] =
            [TransitionReason::FaultIdentified, TransitionReason::TouchdownDetected].map(|r| r as u8 as f64);
        let phase = [f64::NAN, 0.0, detected, detected, landed];
        let reason = [f64::NAN, 0.0, identified, identified, touchdown];
        let segments = phase_segments(&t, &phase, &reason);
        let spans: Vec<(usize, f64, f64)> = segments.iter().map(|s| (s.phase, s.start_s, s.end_s)).collect();
        assert_eq!(spans, [(0, 1.0, 2.0), (1, 2.0, 4.0), (Phase::Landed as usize, 4.0, 4.0)]);
        assert_eq!(segments[2].reason, touchdown);
        assert!(phase_segments(&t, &[f64::NAN; 5], &reason).is_empty());
    }
}
