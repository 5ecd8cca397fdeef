//! Each chart's text alternative: what it shows and its key values (the
//! marked fault and detection, each series' extremes, the phases, the
//! chosen site), written from the same telemetry the chart draws, for a
//! screen reader and for anyone who cannot read the canvas.

use core::fmt::Write;

use super::time_chart::TimeChart;
use super::timeline::{landed_spans, run_segments};
use super::{Chart, ChartKind, DrawOptions, PlotStore, column_index, trajectory};
use crate::aela::reason_name;
use quadftc_flight::emergency::Phase;

impl PlotStore {
    /// The text alternative of `chart` for run 0 (the run), as drawn with
    /// `options`: its title, the marked moments, then what the chart holds.
    pub(super) fn description(&self, chart: &Chart, options: &DrawOptions) -> String {
        let mut text = format!("{}.", chart.title());
        let run = &self.runs[0];
        let Some(&t_last) = run[0].last() else {
            text.push_str(" No run yet.");
            return text;
        };
        let _ = write!(text, " The run, 0 to {} s.", seconds(t_last));
        let marked: Vec<String> = options
            .markers
            .iter()
            .filter(|marker| marker.slot == 0)
            .map(|marker| format!("{} at {} s", marker.label, seconds(marker.t_s)))
            .collect();
        if !marked.is_empty() {
            let _ = write!(text, " Marked: {}.", marked.join("; "));
        }
        match chart.kind {
            ChartKind::Time(spec) => self.describe_series(&mut text, spec),
            ChartKind::Trajectory | ChartKind::Map => {
                self.describe_path(&mut text, matches!(chart.kind, ChartKind::Map))
            }
            ChartKind::Timeline => self.describe_phases(&mut text),
        }
        if self.rows(1) > 0 {
            text.push_str(" Faded: the compared run.");
        }
        text
    }

    /// Each series' extremes, `x -0.03 to 2.01 m`.
    fn describe_series(&self, text: &mut String, spec: &TimeChart) {
        let run = &self.runs[0];
        // A unitless quantity's axis says `[-]`; the text says nothing.
        let unit = match spec.unit() {
            "-" => String::new(),
            unit => format!(" {unit}"),
        };
        let ranges: Vec<String> = spec
            .series
            .iter()
            .filter_map(|series| {
                let values = run[column_index(series.column)].iter().map(|v| v * series.scale);
                let (low, high) = extremes(values)?;
                Some(format!("{} {} to {}{unit}", series.label, reading(low), reading(high)))
            })
            .collect();
        if !ranges.is_empty() {
            let _ = write!(text, " Extremes: {}.", ranges.join("; "));
        }
        let t_last = run[0].last().copied().unwrap_or(0.0);
        let landed: Vec<String> = landed_spans(run)
            .into_iter()
            .map(|(start_s, end_s)| match end_s >= t_last {
                true => format!("from {} s to the end", seconds(start_s)),
                false => format!("from {} to {} s", seconds(start_s), seconds(end_s)),
            })
            .collect();
        if !landed.is_empty() {
            let _ = write!(text, " Shaded: landed, at rest, {}.", landed.join("; "));
        }
    }

    /// The flown path's extent and where it ended; the map adds the chosen site.
    fn describe_path(&self, text: &mut String, with_site: bool) {
        let run = &self.runs[0];
        let ranges: Vec<String> = trajectory::READOUT
            .iter()
            .filter_map(|(column, label)| {
                let (low, high) = extremes(run[column_index(column)].iter().copied())?;
                Some(format!("{label} {} to {} m", reading(low), reading(high)))
            })
            .collect();
        if !ranges.is_empty() {
            let _ = write!(text, " Flown: {}.", ranges.join("; "));
        }
        let last = trajectory::READOUT.map(|(column, _)| run[column_index(column)].last().copied().unwrap_or(f64::NAN));
        if last.iter().all(|v| v.is_finite()) {
            let [x, y, z] = last.map(reading);
            let _ = write!(text, " Ends at x {x}, y {y}, z {z} m.");
        }
        if with_site {
            let [xs, ys] = ["site_x_m", "site_y_m"].map(|name| &run[column_index(name)]);
            let site = xs.iter().zip(ys).rev().find(|(x, y)| x.is_finite() && y.is_finite());
            match site {
                Some((x, y)) => {
                    let _ = write!(text, " Chosen site: x {}, y {} m.", reading(*x), reading(*y));
                }
                None => text.push_str(" No site chosen."),
            }
        }
    }

    /// The phases in the order the run went through them, with why each began.
    fn describe_phases(&self, text: &mut String) {
        let phases: Vec<String> = run_segments(&self.runs[0])
            .iter()
            .map(|segment| {
                let name = Phase::ALL.get(segment.phase).map_or("unknown", |phase| phase.name());
                match reason_name(segment.reason).filter(|reason| !reason.is_empty()) {
                    Some(reason) => format!("{name} from {} s ({reason})", seconds(segment.start_s)),
                    None => format!("{name} from {} s", seconds(segment.start_s)),
                }
            })
            .collect();
        if phases.is_empty() {
            text.push_str(" No emergency logic in this run.");
        } else {
            let _ = write!(text, " Phases: {}.", phases.join(", "));
        }
    }
}

/// The smallest and largest finite value; `None` for none.
fn extremes(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.filter(|v| v.is_finite()).fold(None, |range, v| match range {
        None => Some((v, v)),
        Some((low, high)) => Some((low.min(v), high.max(v))),
    })
}

/// A time to the control period's hundredth of a second: `10.01`, `20`.
fn seconds(t_s: f64) -> String {
    trimmed(format!("{t_s:.2}"))
}

/// Number text without trailing zeros after the point, and no `-0`.
fn trimmed(text: String) -> String {
    let text = if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.') } else { &text };
    if text == "-0" { "0".to_string() } else { text.to_string() }
}

/// A value to three significant digits, as a reader says it: `10`, `0.397`,
/// `-2.5`, `4030` (no `-0`).
fn reading(value: f64) -> String {
    if value == 0.0 || !value.is_finite() {
        return if value.is_finite() { "0".to_string() } else { "none".to_string() };
    }
    let digits = (2 - value.abs().log10().floor() as i32).clamp(0, 6) as usize;
    trimmed(format!("{value:.digits$}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plots::tests::flown_store;
    use crate::plots::{Marker, MarkerKind};

    #[test]
    fn readings_keep_three_significant_digits() {
        for (value, text) in [(10.0, "10"), (0.39746, "0.397"), (-2.5, "-2.5"), (4027.8, "4028"), (-0.0004, "-0.0004")]
        {
            assert_eq!(reading(value), text, "{value}");
        }
        assert_eq!(reading(0.0), "0");
        assert_eq!((seconds(10.01), seconds(20.0), seconds(-0.001)), ("10.01".into(), "20".into(), "0".into()));
    }

    /// Draw options with no markers.
    fn plain_options(t_end_s: f64) -> DrawOptions {
        DrawOptions {
            t_end_s,
            scale: 1.0,
            markers: Vec::new(),
            rotor_speed_min_rpm: 0.0,
            rotor_speed_max_rpm: 4500.0,
            fdi_threshold_degps: 2.0,
        }
    }

    /// The text alternative of paper-fig6's loss chart names the fault, the
    /// detection and the loss each line reaches, read from the run.
    #[test]
    fn the_loss_chart_says_what_the_run_reached() {
        let loss = Chart::all().find(|chart| chart.id() == "loss").expect("a loss chart");
        let mut options = plain_options(11.0);
        options.markers = vec![Marker { t_s: 10.0, label: "fault r2".to_string(), kind: MarkerKind::Fault, slot: 0 }];
        assert!(PlotStore::new().description(&loss, &options).ends_with("No run yet."));
        let (_, store) = flown_store("paper-fig6", Some(11.0));
        let text = store.description(&loss, &options);
        assert!(text.starts_with("Rotor loss, true against estimated. The run, 0 to 11 s."), "{text}");
        assert!(text.contains("Marked: fault r2 at 10 s."), "{text}");
        assert!(text.contains("Extremes: rotor 1 0 to 0; rotor 2 0 to 0.4;"), "{text}");
        let estimate: f64 =
            text.split("2 est 0 to ").nth(1).and_then(|rest| rest.split(';').next()?.parse().ok()).expect(&text);
        assert!((estimate - 0.4).abs() < 0.03, "the estimated loss of rotor 2 reaches {estimate}: {text}");
    }

    /// After aela-crowded's touchdown every chart against time says it is
    /// shaded as landed from the first record of the flight code's landed
    /// phase to the end; a run that never lands says nothing of it.
    #[test]
    fn the_time_charts_say_where_the_run_rests_landed() {
        let (records, store) = flown_store("aela-crowded", None);
        let landed_code = f64::from(Phase::Landed as u8);
        let landed_s = records.iter().find(|r| r.flight.emergency_phase == landed_code).expect("it lands").truth.t_s;
        let t_end_s = records.last().expect("records").truth.t_s;
        assert!(landed_s < t_end_s - 1.0, "landed at {landed_s} s of {t_end_s} s: no rest to show");
        let expected = format!("Shaded: landed, at rest, from {} s to the end.", seconds(landed_s));
        let options = plain_options(t_end_s);
        for chart in Chart::all().filter(|chart| matches!(chart.kind, ChartKind::Time(_))) {
            let text = store.description(&chart, &options);
            assert!(text.contains(&expected), "{}: {text}", chart.id());
        }

        let (_, store) = flown_store("paper-fig6", Some(11.0));
        for chart in Chart::all() {
            let text = store.description(&chart, &plain_options(11.0));
            assert!(!text.contains("landed"), "{}: {text}", chart.id());
        }
    }
}
