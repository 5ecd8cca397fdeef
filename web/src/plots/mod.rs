//! The playground's charts: the telemetry of up to two runs (slot 0, the run;
//! slot 1, the run it is compared with) in a [`PlotStore`], and each chart
//! drawn with plotters on a page canvas. The page calls this on its main
//! thread; see the crate documentation for why not in the worker.
//!
//! One file per kind of chart: `time_chart` (quantities against time, a
//! table of series), `trajectory` (3-D and from above), `map` (the
//! emergency landing's ground) and `timeline` (the state machine's
//! phases); `store` holds the data and the wasm API, `style` what every
//! chart shares.

mod describe;
mod map;
mod store;
// The campaign panel's charts (`campaign_charts.rs`) share the palette and text.
pub(crate) mod style;
mod time_chart;
mod timeline;
mod trajectory;

use plotters::style::RGBColor;
use serde::{Deserialize, Serialize};
use wasm_bindgen::prelude::*;

pub use store::PlotStore;
use style::PALETTE;
use time_chart::{TIME_CHARTS, TimeChart};

/// A chart of the page. The page gets every chart once from
/// [`PlotStore::charts`] and hands the same object back to draw and read
/// it, so a chart is never looked up by name.
#[wasm_bindgen]
#[derive(Clone, Copy)]
pub struct Chart {
    kind: ChartKind,
}

/// What a chart shows, which decides how it is drawn.
#[derive(Clone, Copy)]
enum ChartKind {
    /// The trajectory in 3-D and from above.
    Trajectory,
    /// The emergency landing's ground from above.
    Map,
    /// The emergency state machine's phases against time.
    Timeline,
    /// Quantities against time, one entry of [`TIME_CHARTS`].
    Time(&'static TimeChart),
}

impl Chart {
    /// Every chart, in page order: the 3-D trajectory first, then the
    /// emergency landing's map and timeline, then the time charts.
    fn all() -> impl Iterator<Item = Chart> {
        [ChartKind::Trajectory, ChartKind::Map, ChartKind::Timeline]
            .into_iter()
            .chain(TIME_CHARTS.iter().map(ChartKind::Time))
            .map(|kind| Chart { kind })
    }
}

#[wasm_bindgen]
impl Chart {
    /// The chart's id, for the page's element ids (`chart-<id>`) and labels.
    #[wasm_bindgen(getter)]
    pub fn id(&self) -> String {
        match self.kind {
            ChartKind::Trajectory => "trajectory",
            ChartKind::Map => "map",
            ChartKind::Timeline => "timeline",
            ChartKind::Time(spec) => spec.id,
        }
        .to_string()
    }

    /// The chart's title, as drawn above it (the map's drawn title also
    /// says which camera view its candidates come from); the canvas's
    /// accessible name.
    #[wasm_bindgen(getter)]
    pub fn title(&self) -> String {
        match self.kind {
            ChartKind::Trajectory => trajectory::TITLE,
            ChartKind::Map => map::TITLE,
            ChartKind::Timeline => timeline::TITLE,
            ChartKind::Time(spec) => spec.title,
        }
        .to_string()
    }

    /// True for a chart drawn across the whole width (the trajectory and
    /// the map, whose two axes share one scale).
    #[wasm_bindgen(getter)]
    pub fn wide(&self) -> bool {
        matches!(self.kind, ChartKind::Trajectory | ChartKind::Map)
    }
}

/// The TypeScript shapes of what [`PlotStore::draw`] and
/// [`PlotStore::readout`] take and give, written beside the serde types they
/// mirror ([`DrawOptions`], [`Marker`], [`ChartGeometry`] and the store's
/// readout value), for the page's type check.
#[wasm_bindgen(typescript_custom_section)]
const CHART_TYPES: &'static str = r#"
/** A moment marked on every chart. */
export interface ChartMarker { t_s: number; label: string; kind: "fault" | "detection"; slot: number; }
/** What the page tells `PlotStore.draw`. */
export interface DrawOptions {
  t_end_s: number; scale: number; markers?: ChartMarker[];
  rotor_speed_min_rpm: number; rotor_speed_max_rpm: number; fdi_threshold_degps: number;
}
/** Where a time chart or the timeline put its plotting area, in canvas pixels. */
export interface ChartGeometry {
  left_px: number; right_px: number; top_px: number; bottom_px: number; t_start_s: number; t_end_s: number;
}
/** One value of the readout; `text` replaces the number when given (a phase's name). */
export interface ReadoutValue { label: string; value: number; unit: string; text?: string; }
"#;

/// What a marker marks, which sets its colour.
#[derive(Clone, Copy, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum MarkerKind {
    Fault,
    Detection,
}

impl MarkerKind {
    /// The marker's line and dot.
    fn colour(self) -> RGBColor {
        match self {
            MarkerKind::Fault => PALETTE[1],
            MarkerKind::Detection => PALETTE[2],
        }
    }

    /// The marker's label: its colour darkened to at least 4.5:1 against
    /// white and against the landed shading (WCAG 2.1's AA for text; the
    /// line colours reach 3.4-3.9:1 on white).
    fn text_colour(self) -> RGBColor {
        match self {
            MarkerKind::Fault => RGBColor(160, 64, 0),
            MarkerKind::Detection => RGBColor(0, 110, 80),
        }
    }
}

/// A moment marked on every chart.
#[derive(Deserialize)]
struct Marker {
    t_s: f64,
    /// Shown at the top of the line: `fault`, `detected`.
    label: String,
    kind: MarkerKind,
    /// The run it belongs to.
    slot: usize,
}

/// What the page tells [`PlotStore::draw`].
#[derive(Deserialize)]
struct DrawOptions {
    /// End of the time axis `[s]`: the longer scenario's duration, so the axis
    /// stays put while a run streams.
    t_end_s: f64,
    /// Device pixels per CSS pixel; text and lines scale with it.
    scale: f64,
    #[serde(default)]
    markers: Vec<Marker>,
    rotor_speed_min_rpm: f64,
    rotor_speed_max_rpm: f64,
    fdi_threshold_degps: f64,
}

/// Where a time chart put its plotting area, in canvas pixels, so the page
/// can turn a mouse position into a time for its cursor and readout.
#[derive(Serialize)]
struct ChartGeometry {
    left_px: i32,
    right_px: i32,
    top_px: i32,
    bottom_px: i32,
    t_start_s: f64,
    t_end_s: f64,
}

impl ChartGeometry {
    /// The geometry of a plotting area spanning `0..t_end_s`, from plotters'
    /// pixel ranges.
    fn of((x_px, y_px): (core::ops::Range<i32>, core::ops::Range<i32>), t_end_s: f64) -> ChartGeometry {
        ChartGeometry {
            left_px: x_px.start,
            right_px: x_px.end,
            top_px: y_px.start,
            bottom_px: y_px.end,
            t_start_s: 0.0,
            t_end_s,
        }
    }
}

/// The index of a telemetry column a chart names. Charts only name columns
/// of `COLUMNS` (a test checks every one), so the fallback to column 0 is
/// never taken.
fn column_index(name: &str) -> usize {
    quadftc_sim::COLUMNS.iter().position(|column| column.name == name).unwrap_or(0)
}

/// The row whose time is nearest `t_s` in a column of increasing times.
fn nearest_row(time_s: &[f64], t_s: f64) -> Option<usize> {
    if time_s.is_empty() {
        return None;
    }
    let after = time_s.partition_point(|&t| t < t_s).min(time_s.len() - 1);
    if after > 0 && (t_s - time_s[after - 1]).abs() <= (time_s[after] - t_s).abs() {
        Some(after - 1)
    } else {
        Some(after)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use quadftc_sim::telemetry::push_row_values;

    /// A preset flown for `duration_s` (its own duration for `None`): its
    /// records, and a store holding their telemetry as run 0, appended as
    /// the worker sends it.
    pub(crate) fn flown_store(preset: &str, duration_s: Option<f64>) -> (Vec<quadftc_sim::Record>, PlotStore) {
        let mut scenario = quadftc_sim::preset(preset).expect("preset");
        scenario.duration_s = duration_s.unwrap_or(scenario.duration_s);
        let output = quadftc_sim::run(&scenario).expect("valid");
        let mut rows = Vec::new();
        for record in &output.records {
            push_row_values(record, &mut rows);
        }
        let mut store = PlotStore::new();
        store.append(0, &rows).expect("whole rows");
        (output.records, store)
    }

    #[test]
    fn nearest_row_picks_the_closest_time() {
        let t = [0.0, 0.01, 0.02, 0.03];
        assert_eq!(nearest_row(&t, -1.0), Some(0));
        assert_eq!(nearest_row(&t, 0.012), Some(1));
        assert_eq!(nearest_row(&t, 0.018), Some(2));
        assert_eq!(nearest_row(&t, 5.0), Some(3));
        assert_eq!(nearest_row(&[], 1.0), None);
    }

    /// WCAG 2.1's relative luminance of an sRGB colour.
    fn luminance(RGBColor(r, g, b): RGBColor) -> f64 {
        let linear = |c: u8| {
            let c = f64::from(c) / 255.0;
            if c <= 0.03928 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
        };
        0.2126 * linear(r) + 0.7152 * linear(g) + 0.0722 * linear(b)
    }

    /// `colour` at `opacity` over `background`, as the canvas blends it.
    fn over(RGBColor(r, g, b): RGBColor, opacity: f64, background: RGBColor) -> RGBColor {
        let blend = |c: u8, under: u8| (f64::from(c) * opacity + f64::from(under) * (1.0 - opacity)).round() as u8;
        RGBColor(blend(r, background.0), blend(g, background.1), blend(b, background.2))
    }

    /// WCAG 2.1's contrast ratio of two colours.
    fn contrast(a: RGBColor, b: RGBColor) -> f64 {
        let (light, dark) = (luminance(a).max(luminance(b)), luminance(a).min(luminance(b)));
        (light + 0.05) / (dark + 0.05)
    }

    #[test]
    fn chart_text_has_at_least_aa_contrast_on_white_and_on_the_landed_shading() {
        let white = RGBColor(255, 255, 255);
        // The darkest the landed shading gets: the compared run's under the run's.
        let compared_landed = over(style::LANDED, time_chart::landed_opacity(1), white);
        let landed = over(style::LANDED, time_chart::landed_opacity(0), compared_landed);
        let texts = [
            ("ink", style::INK),
            ("fault", MarkerKind::Fault.text_colour()),
            ("detection", MarkerKind::Detection.text_colour()),
        ];
        for (name, colour) in texts {
            for (background_name, background) in [("white", white), ("the landed shading", landed)] {
                let ratio = contrast(colour, background);
                assert!(ratio >= 4.5, "{name} text is {ratio:.2}:1 on {background_name}");
            }
        }
        // The line colours alone would not do, which is why labels have their own.
        assert!(contrast(MarkerKind::Detection.colour(), white) < 4.5);
    }

    #[test]
    fn chart_ids_are_unique_and_the_wide_ones_share_a_scale() {
        let ids: Vec<String> = Chart::all().map(|chart| chart.id()).collect();
        let mut unique = ids.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), ids.len(), "{ids:?}");
        let wide: Vec<String> = Chart::all().filter(Chart::wide).map(|chart| chart.id()).collect();
        assert_eq!(wide, ["trajectory", "map"]);
    }
}
