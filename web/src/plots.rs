//! The playground's charts: the telemetry of up to two runs (slot 0, the run;
//! slot 1, the run it is compared with), and each chart drawn with plotters
//! on a page canvas from a table of what it shows. The page calls this on its
//! main thread; see the crate documentation for why not in the worker.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_canvas::CanvasBackend;
use quadftc_flight::emergency::{Phase, TransitionReason};
use quadftc_sim::COLUMNS;
use quadftc_sim::world::{Ground, Shape};
use serde::{Deserialize, Serialize};
use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

use crate::aela::{CandidateView, FRAME_VALUES, FrameView, decode_frame, phase_name, reason_name};
use crate::decimate::min_max_per_column;
use crate::scenario_tools::to_js;

/// Degrees in a radian, for the angle and rate charts.
const DEG_PER_RAD: f64 = 180.0 / core::f64::consts::PI;

/// The Okabe-Ito palette: eight colours told apart with any colour vision.
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
];
/// Text and axes.
const INK: RGBColor = RGBColor(33, 37, 41);
/// Grid lines.
const GRID: RGBColor = RGBColor(226, 230, 234);
/// Limit and threshold guides.
const GUIDE: RGBColor = RGBColor(200, 30, 30);
/// How much of its colour a compared run (slot 1) keeps.
const COMPARED_OPACITY: f64 = 0.45;

/// How a series is drawn: the true value solid, the flight code's estimate
/// or command dashed in the same colour.
#[derive(Clone, Copy, PartialEq)]
enum Line {
    Solid,
    Dashed,
}

/// One line of a chart: a telemetry column, scaled into the chart's unit.
struct Series {
    column: &'static str,
    label: &'static str,
    colour: usize,
    line: Line,
    scale: f64,
}

/// Horizontal lines a chart adds to its data.
#[derive(Clone, Copy, PartialEq)]
enum Guide {
    None,
    /// The rotor speed limits of the vehicle.
    RotorLimits,
    /// ± the detector's rate-jump threshold.
    FdiThreshold,
}

/// A chart of quantities against time.
struct TimeChart {
    id: &'static str,
    title: &'static str,
    y_label: &'static str,
    series: &'static [Series],
    guide: Guide,
}

const fn solid(column: &'static str, label: &'static str, colour: usize, scale: f64) -> Series {
    Series { column, label, colour, line: Line::Solid, scale }
}

const fn dashed(column: &'static str, label: &'static str, colour: usize, scale: f64) -> Series {
    Series { column, label, colour, line: Line::Dashed, scale }
}

/// Every chart against time, in page order.
const TIME_CHARTS: &[TimeChart] = &[
    TimeChart {
        id: "position",
        title: "Position against reference",
        y_label: "position [m]",
        series: &[
            solid("x_m", "x", 0, 1.0),
            solid("y_m", "y", 1, 1.0),
            solid("z_m", "z", 2, 1.0),
            dashed("ref_x_m", "x ref", 0, 1.0),
            dashed("ref_y_m", "y ref", 1, 1.0),
            dashed("ref_z_m", "z ref", 2, 1.0),
        ],
        guide: Guide::None,
    },
    TimeChart {
        id: "attitude",
        title: "Euler angles against command",
        y_label: "angle [deg]",
        series: &[
            solid("roll_rad", "roll", 0, DEG_PER_RAD),
            solid("pitch_rad", "pitch", 1, DEG_PER_RAD),
            solid("yaw_rad", "yaw", 2, DEG_PER_RAD),
            dashed("ref_roll_rad", "roll cmd", 0, DEG_PER_RAD),
            dashed("ref_pitch_rad", "pitch cmd", 1, DEG_PER_RAD),
            dashed("ref_yaw_rad", "yaw cmd", 2, DEG_PER_RAD),
        ],
        guide: Guide::None,
    },
    TimeChart {
        id: "rates",
        title: "Body rates, true against estimated",
        y_label: "rate [deg/s]",
        series: &[
            solid("p_radps", "p", 0, DEG_PER_RAD),
            solid("q_radps", "q", 1, DEG_PER_RAD),
            solid("r_radps", "r", 2, DEG_PER_RAD),
            dashed("est_p_radps", "p est", 0, DEG_PER_RAD),
            dashed("est_q_radps", "q est", 1, DEG_PER_RAD),
            dashed("est_r_radps", "r est", 2, DEG_PER_RAD),
        ],
        guide: Guide::None,
    },
    TimeChart {
        id: "rotors",
        title: "Rotor speeds and their limits",
        y_label: "speed [rpm]",
        series: &[
            solid("rotor1_rpm", "rotor 1", 0, 1.0),
            solid("rotor2_rpm", "rotor 2", 1, 1.0),
            solid("rotor3_rpm", "rotor 3", 2, 1.0),
            solid("rotor4_rpm", "rotor 4", 3, 1.0),
        ],
        guide: Guide::RotorLimits,
    },
    TimeChart {
        id: "loss",
        title: "Rotor loss, true against estimated",
        y_label: "loss f [-]",
        series: &[
            solid("loss1", "rotor 1", 0, 1.0),
            solid("loss2", "rotor 2", 1, 1.0),
            solid("loss3", "rotor 3", 2, 1.0),
            solid("loss4", "rotor 4", 3, 1.0),
            dashed("loss_est1", "1 est", 0, 1.0),
            dashed("loss_est2", "2 est", 1, 1.0),
            dashed("loss_est3", "3 est", 2, 1.0),
            dashed("loss_est4", "4 est", 3, 1.0),
        ],
        guide: Guide::None,
    },
    TimeChart {
        id: "fdi",
        title: "Detector rate jumps and threshold",
        y_label: "jump [deg/s]",
        series: &[solid("fdi_dp_degps", "Δp", 0, 1.0), solid("fdi_dq_degps", "Δq", 1, 1.0)],
        guide: Guide::FdiThreshold,
    },
    TimeChart {
        id: "thrust",
        title: "Collective thrust command",
        y_label: "thrust [N]",
        series: &[solid("uz_N", "u_z", 0, 1.0)],
        guide: Guide::None,
    },
    TimeChart {
        id: "torques",
        title: "Torque commands",
        y_label: "torque [N·m]",
        series: &[
            solid("uroll_Nm", "u_roll", 0, 1.0),
            solid("upitch_Nm", "u_pitch", 1, 1.0),
            solid("uyaw_Nm", "u_yaw", 2, 1.0),
        ],
        guide: Guide::None,
    },
];

/// The id of the 3-D trajectory chart, drawn apart from [`TIME_CHARTS`].
const TRAJECTORY_CHART: &str = "trajectory";
/// The id of the emergency landing's map: the ground from above.
const MAP_CHART: &str = "map";
/// The id of the emergency state machine's timeline.
const TIMELINE_CHART: &str = "timeline";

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
/// The telemetry codes of the transition reasons that pick a site.
const CHOICE_REASONS: [f64; 2] =
    [TransitionReason::SiteChosen as u8 as f64, TransitionReason::SiteChanged as u8 as f64];
/// Candidates labelled with their decision score on the map.
const LABELLED_CANDIDATES: usize = 3;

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

/// A moment marked on every chart.
#[derive(Deserialize)]
struct Marker {
    t_s: f64,
    /// Shown at the top of the line: `fault`, `detected`.
    label: String,
    /// `"fault"` or `"detection"`: decides the colour.
    kind: String,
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

/// One value of the hover readout; `text` replaces the number when given
/// (a phase's name).
#[derive(Serialize)]
struct ReadoutValue {
    label: &'static str,
    value: f64,
    unit: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    text: Option<&'static str>,
}

impl ReadoutValue {
    fn number(label: &'static str, value: f64, unit: &'static str) -> ReadoutValue {
        ReadoutValue { label, value, unit, text: None }
    }
}

/// The telemetry of the two runs, one growing vector per column, and, for
/// the emergency landing, each run's camera frames and ground map.
#[wasm_bindgen]
pub struct PlotStore {
    runs: [Vec<Vec<f64>>; 2],
    frames: [Vec<FrameView>; 2],
    maps: [Vec<Shape>; 2],
}

impl Default for PlotStore {
    fn default() -> Self {
        PlotStore {
            runs: [vec![Vec::new(); COLUMNS.len()], vec![Vec::new(); COLUMNS.len()]],
            frames: [Vec::new(), Vec::new()],
            maps: [Vec::new(), Vec::new()],
        }
    }
}

#[wasm_bindgen]
impl PlotStore {
    /// An empty store.
    #[wasm_bindgen(constructor)]
    pub fn new() -> PlotStore {
        PlotStore::default()
    }

    /// The ids of every chart, in page order: the 3-D trajectory first, then
    /// the emergency landing's map and timeline (the page shows those two
    /// only for scenarios with a world or emergency logic).
    pub fn chart_ids() -> js_sys::Array {
        [TRAJECTORY_CHART, MAP_CHART, TIMELINE_CHART]
            .into_iter()
            .chain(TIME_CHARTS.iter().map(|chart| chart.id))
            .map(JsValue::from)
            .collect()
    }

    /// Appends camera frames (as `SimHandle::take_frames` gives them) to run
    /// `slot`.
    pub fn append_frames(&mut self, slot: usize, rows: &[f64]) -> Result<(), JsValue> {
        let frames = self.frames.get_mut(slot).ok_or_else(|| slot_error(slot))?;
        if !rows.len().is_multiple_of(FRAME_VALUES) {
            return Err(js_sys::Error::new(&format!(
                "camera frames of {} values are not whole rows of {FRAME_VALUES}",
                rows.len()
            ))
            .into());
        }
        frames.extend(rows.chunks_exact(FRAME_VALUES).filter_map(decode_frame));
        Ok(())
    }

    /// Sets the ground map of run `slot` (as `SimHandle::ground_map` gives
    /// it; `null` for none).
    pub fn set_ground_map(&mut self, slot: usize, shapes: JsValue) -> Result<(), JsValue> {
        let shapes: Vec<Shape> = if shapes.is_null() || shapes.is_undefined() {
            Vec::new()
        } else {
            serde_wasm_bindgen::from_value(shapes)?
        };
        *self.maps.get_mut(slot).ok_or_else(|| slot_error(slot))? = shapes;
        Ok(())
    }

    /// Appends telemetry rows (as `SimHandle::take_telemetry` gives them) to
    /// run `slot` (0 or 1).
    pub fn append(&mut self, slot: usize, rows: &[f64]) -> Result<(), JsValue> {
        let run = self.run_mut(slot)?;
        if !rows.len().is_multiple_of(COLUMNS.len()) {
            return Err(js_sys::Error::new(&format!(
                "telemetry of {} values is not whole rows of {} columns",
                rows.len(),
                COLUMNS.len()
            ))
            .into());
        }
        for row in rows.chunks_exact(COLUMNS.len()) {
            for (column, value) in run.iter_mut().zip(row) {
                column.push(*value);
            }
        }
        Ok(())
    }

    /// Forgets run `slot`'s telemetry and camera frames (its map stays: a
    /// reset flies over the same ground).
    pub fn clear(&mut self, slot: usize) -> Result<(), JsValue> {
        self.run_mut(slot)?.iter_mut().for_each(Vec::clear);
        self.frames[slot].clear();
        Ok(())
    }

    /// Rows held for run `slot`.
    pub fn rows(&self, slot: usize) -> usize {
        self.runs.get(slot).map_or(0, |run| run[0].len())
    }

    /// Copies run `from` over run `to`: "keep this run to compare with".
    pub fn copy_run(&mut self, from: usize, to: usize) -> Result<(), JsValue> {
        let copied = self.runs.get(from).cloned().ok_or_else(|| slot_error(from))?;
        *self.run_mut(to)? = copied;
        self.frames[to] = self.frames[from].clone();
        self.maps[to] = self.maps[from].clone();
        Ok(())
    }

    /// Draws chart `chart` on `canvas` (at the canvas's own pixel size).
    /// Returns the plotting area of a time chart or the timeline (`{left_px,
    /// right_px, top_px, bottom_px, t_start_s, t_end_s}`), `null` for the
    /// 3-D chart and the map.
    pub fn draw(&self, canvas: HtmlCanvasElement, chart: &str, options: JsValue) -> Result<JsValue, JsValue> {
        let options: DrawOptions = serde_wasm_bindgen::from_value(options)?;
        let backend = CanvasBackend::with_canvas_object(canvas)
            .ok_or_else(|| JsValue::from(js_sys::Error::new("cannot get a 2-D context from the canvas")))?;
        let root = backend.into_drawing_area();
        if chart == TRAJECTORY_CHART {
            self.draw_trajectory(&root, &options).map_err(draw_error)?;
            root.present().map_err(draw_error)?;
            return Ok(JsValue::NULL);
        }
        if chart == MAP_CHART {
            self.draw_map(&root, &options).map_err(draw_error)?;
            root.present().map_err(draw_error)?;
            return Ok(JsValue::NULL);
        }
        if chart == TIMELINE_CHART {
            let geometry = self.draw_timeline(&root, &options).map_err(draw_error)?;
            root.present().map_err(draw_error)?;
            return to_js(&geometry);
        }
        let spec = time_chart(chart)?;
        let geometry = self.draw_time_chart(&root, spec, &options).map_err(draw_error)?;
        root.present().map_err(draw_error)?;
        to_js(&geometry)
    }

    /// The values of chart `chart`'s series in run `slot` at the record
    /// nearest `t_s`, for the hover readout: `[{label, value, unit}]`, the
    /// time first.
    pub fn readout(&self, chart: &str, slot: usize, t_s: f64) -> Result<JsValue, JsValue> {
        let run = self.runs.get(slot).ok_or_else(|| slot_error(slot))?;
        let Some(row) = nearest_row(&run[0], t_s) else { return Ok(JsValue::NULL) };
        let mut values = vec![ReadoutValue::number("t", run[0][row], "s")];
        if chart == TRAJECTORY_CHART {
            for (name, label) in [("x_m", "x"), ("y_m", "y"), ("z_m", "z")] {
                values.push(ReadoutValue::number(label, run[column_index(name)][row], "m"));
            }
        } else if chart == TIMELINE_CHART {
            let phase = run[column_index("emergency_state")][row];
            let reason = run[column_index("emergency_reason")][row];
            values.push(ReadoutValue { label: "phase", value: phase, unit: "", text: phase_name(phase) });
            values.push(ReadoutValue { label: "why", value: reason, unit: "", text: reason_name(reason) });
            values.push(ReadoutValue::number("z", run[column_index("z_m")][row], "m"));
        } else {
            let spec = time_chart(chart)?;
            let unit = unit_of(spec.y_label);
            for series in spec.series {
                let value = run[column_index(series.column)][row] * series.scale;
                values.push(ReadoutValue::number(series.label, value, unit));
            }
        }
        to_js(&values)
    }
}

impl PlotStore {
    fn run_mut(&mut self, slot: usize) -> Result<&mut Vec<Vec<f64>>, JsValue> {
        self.runs.get_mut(slot).ok_or_else(|| slot_error(slot))
    }

    /// The runs that hold data, with their slot.
    fn filled_runs(&self) -> impl Iterator<Item = (usize, &Vec<Vec<f64>>)> {
        self.runs.iter().enumerate().filter(|(_, run)| !run[0].is_empty())
    }

    fn draw_time_chart(
        &self,
        root: &DrawingArea<CanvasBackend, Shift>,
        spec: &TimeChart,
        options: &DrawOptions,
    ) -> Result<ChartGeometry, Box<dyn std::error::Error>> {
        let scale = options.scale.clamp(0.5, 4.0);
        let px = |css: f64| (css * scale).round() as i32;
        root.fill(&WHITE)?;
        let (width_px, _) = root.dim_in_pixel();
        let t_end_s = options.t_end_s.max(1e-3);
        let columns_px = width_px as usize;

        // Decimate every series of every run once; the ranges and the lines
        // both use the result.
        let mut lines = Vec::new();
        for (slot, run) in self.filled_runs() {
            for series in spec.series {
                let values: Vec<f64> = run[column_index(series.column)].iter().map(|v| v * series.scale).collect();
                let points = min_max_per_column(&run[0], &values, 0.0, t_end_s, columns_px);
                if !points.is_empty() {
                    lines.push((slot, series, points));
                }
            }
        }
        let guides = guide_values(spec.guide, options);
        let (y_min, data_max) =
            value_range(lines.iter().flat_map(|(_, _, p)| p.iter().map(|p| p.1)).chain(guides.iter().copied()));
        // Headroom above the data for the marker labels, one line each.
        let label_lines = options
            .markers
            .iter()
            .filter(|marker| (0.0..=t_end_s).contains(&marker.t_s))
            .map(marker_label_line)
            .max()
            .map_or(0, |line| line + 1);
        let y_max = data_max + (data_max - y_min) * 0.08 * label_lines as f64;

        let title_font = ("sans-serif", px(15.0)).into_font().color(&INK);
        let area = root.titled(spec.title, title_font)?;
        let mut legend: Vec<LegendItem> = spec
            .series
            .iter()
            .filter(|series| lines.iter().any(|(_, drawn, _)| core::ptr::eq(*drawn, *series)))
            .map(|series| (PALETTE[series.colour].to_rgba(), series.line, series.label))
            .collect();
        if self.rows(1) > 0 {
            legend.push((INK.mix(COMPARED_OPACITY), Line::Solid, "faded: compared"));
        }
        let legend_rows = legend_row_count(legend.len(), width_px, scale, LEGEND_ENTRY_CSS_PX);
        let (legend_area, plot_area) = area.split_vertically(px(18.0) * legend_rows as i32 + px(4.0));
        draw_legend(&legend_area, &legend, scale, LEGEND_ENTRY_CSS_PX)?;

        let mut chart = ChartBuilder::on(&plot_area)
            .margin_left(px(6.0))
            .margin_right(px(14.0))
            .margin_bottom(px(4.0))
            .x_label_area_size(px(38.0))
            .y_label_area_size(px(62.0))
            .build_cartesian_2d(0.0..t_end_s, y_min..y_max)?;
        let label_font = ("sans-serif", px(12.0)).into_font().color(&INK);
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(spec.y_label)
            .axis_desc_style(label_font.clone())
            .label_style(label_font)
            .bold_line_style(GRID)
            .light_line_style(WHITE)
            .axis_style(INK)
            .x_labels(8)
            .y_labels(6)
            .x_label_formatter(&tick_label)
            .y_label_formatter(&tick_label)
            .draw()?;

        for guide in &guides {
            let style = GUIDE.mix(0.8).stroke_width(px(1.0) as u32);
            chart.draw_series(DashedLineSeries::new([(0.0, *guide), (t_end_s, *guide)], px(6.0), px(4.0), style))?;
        }
        for marker in &options.markers {
            if !(0.0..=t_end_s).contains(&marker.t_s) {
                continue;
            }
            let colour = if marker.kind == "fault" { PALETTE[1] } else { PALETTE[2] };
            let opacity = if marker.slot == 0 { 0.9 } else { COMPARED_OPACITY };
            let style = colour.mix(opacity).stroke_width(px(1.5) as u32);
            let line = [(marker.t_s, y_min), (marker.t_s, y_max)];
            chart.draw_series(DashedLineSeries::new(line, px(3.0), px(3.0), style))?;
            let text_style = ("sans-serif", px(11.0)).into_font().color(&colour.mix(opacity)).pos(
                plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Left,
                    plotters::style::text_anchor::VPos::Top,
                ),
            );
            let offset = (px(3.0), px(2.0) + px(13.0) * marker_label_line(marker) as i32);
            chart.draw_series(core::iter::once(
                EmptyElement::at((marker.t_s, y_max)) + Text::new(marker.label.clone(), offset, text_style),
            ))?;
        }
        // The compared run first, so the run itself is drawn on top of it.
        lines.sort_by_key(|(slot, _, _)| core::cmp::Reverse(*slot));
        for (slot, series, points) in lines {
            let opacity = if slot == 0 { 1.0 } else { COMPARED_OPACITY };
            let width = if slot == 0 { px(1.6) } else { px(1.2) };
            let style = PALETTE[series.colour].mix(opacity).stroke_width(width.max(1) as u32);
            match series.line {
                Line::Solid => chart.draw_series(LineSeries::new(points, style))?,
                Line::Dashed => chart.draw_series(DashedLineSeries::new(points, px(5.0), px(3.0), style))?,
            };
        }

        let (x_px, y_px) = chart.plotting_area().get_pixel_range();
        Ok(ChartGeometry {
            left_px: x_px.start,
            right_px: x_px.end,
            top_px: y_px.start,
            bottom_px: y_px.end,
            t_start_s: 0.0,
            t_end_s,
        })
    }

    /// The trajectory against the reference: in 3-D, like the paper's Fig.
    /// 5a, and from above, with the position at each marked moment as a dot.
    fn draw_trajectory(
        &self,
        root: &DrawingArea<CanvasBackend, Shift>,
        options: &DrawOptions,
    ) -> Result<(), Box<dyn std::error::Error>> {
        let scale = options.scale.clamp(0.5, 4.0);
        let px = |css: f64| (css * scale).round() as i32;
        root.fill(&WHITE)?;
        let title_font = ("sans-serif", px(15.0)).into_font().color(&INK);
        let area = root.titled("Trajectory against reference: x east, y north, z up [m]", title_font)?;

        let mut paths = Vec::new();
        for (slot, run) in self.filled_runs() {
            for (names, line) in
                [(["x_m", "y_m", "z_m"], Line::Solid), (["ref_x_m", "ref_y_m", "ref_z_m"], Line::Dashed)]
            {
                let [x, y, z] = names.map(|name| &run[column_index(name)]);
                let points: Vec<(f64, f64, f64)> = (0..x.len())
                    .map(|i| (x[i], y[i], z[i]))
                    .filter(|(x, y, z)| !(x.is_nan() || y.is_nan() || z.is_nan()))
                    .collect();
                if !points.is_empty() {
                    paths.push(TrajectoryPath { slot, line, points });
                }
            }
        }
        let dots = self.marker_positions(options);
        // The compared run first, so the run itself is drawn on top of it.
        paths.sort_by_key(|path| core::cmp::Reverse(path.slot));

        let legend: [LegendItem; 4] = [
            (PALETTE[0].to_rgba(), Line::Solid, "flown"),
            (INK.to_rgba(), Line::Dashed, "reference"),
            (PALETTE[1].to_rgba(), Line::Solid, "● fault"),
            (PALETTE[2].to_rgba(), Line::Solid, "● detected"),
        ];
        let (width_px, _) = area.dim_in_pixel();
        let legend_rows = legend_row_count(legend.len(), width_px, scale, LEGEND_ENTRY_CSS_PX);
        let (legend_area, plot_area) = area.split_vertically(px(18.0) * legend_rows as i32 + px(4.0));
        draw_legend(&legend_area, &legend, scale, LEGEND_ENTRY_CSS_PX)?;
        // Side by side when there is room, the top view below on a phone.
        let (width_px, height_px) = plot_area.dim_in_pixel();
        let (view_3d, view_top) = if width_px as f64 > 1.6 * height_px as f64 {
            plot_area.split_horizontally(width_px * 55 / 100)
        } else {
            plot_area.split_vertically(height_px / 2)
        };
        draw_trajectory_3d(&view_3d, &paths, &dots, scale)?;
        draw_trajectory_top(&view_top, &paths, &dots, scale)?;
        Ok(())
    }

    /// Where each run was at each marked moment it has reached: `(position
    /// [m], kind)`.
    fn marker_positions(&self, options: &DrawOptions) -> Vec<([f64; 3], MarkerKind)> {
        let mut dots = Vec::new();
        for marker in &options.markers {
            let Some(run) = self.runs.get(marker.slot) else { continue };
            let Some(row) = nearest_row(&run[0], marker.t_s) else { continue };
            if run[0][row] + 1e-9 < marker.t_s {
                // The run has not reached the moment yet.
                continue;
            }
            let position = ["x_m", "y_m", "z_m"].map(|name| run[column_index(name)][row]);
            dots.push((position, MarkerKind::of(marker)));
        }
        dots
    }
}

/// The emergency landing's charts.
impl PlotStore {
    /// The ground from above, x east to the right and y north up: the map's
    /// shapes, the flown path and its reference, the latest camera
    /// footprint, the latest report's candidates with their scores, the
    /// emptiest area and the chosen site.
    fn draw_map(
        &self,
        root: &DrawingArea<CanvasBackend, Shift>,
        options: &DrawOptions,
    ) -> Result<(), Box<dyn std::error::Error>> {
        let scale = options.scale.clamp(0.5, 4.0);
        let px = |css: f64| (css * scale).round() as i32;
        root.fill(&WHITE)?;
        // The run's own map and frames; the compared run's when it alone has them.
        let slot = if self.frames[0].is_empty() && !self.frames[1].is_empty() { 1 } else { 0 };
        let frames = &self.frames[slot];
        let latest = frames.last();
        // The candidates the last choice of a site was made from; the latest
        // report's until a site is chosen.
        let run = &self.runs[slot];
        let chosen_at_s =
            phase_segments(&run[0], &run[column_index("emergency_state")], &run[column_index("emergency_reason")])
                .iter()
                .rev()
                .find(|segment| CHOICE_REASONS.contains(&segment.reason))
                .map(|segment| segment.start_s);
        let reported = frames
            .iter()
            .rev()
            .filter(|f| chosen_at_s.is_none_or(|t_s| f.t_s <= t_s + 1e-9))
            .find(|f| !f.candidates.is_empty());
        let site = self.runs[slot].get(column_index("site_x_m")).and_then(|xs| {
            let ys = &self.runs[slot][column_index("site_y_m")];
            xs.iter().zip(ys).rev().find(|(x, y)| x.is_finite() && y.is_finite()).map(|(x, y)| [*x, *y])
        });
        let title = match (reported, chosen_at_s) {
            (Some(frame), Some(_)) => format!("Ground below: the site chosen from the view at t = {:.1} s", frame.t_s),
            (Some(frame), None) => format!("Ground below: candidate sites in the view at t = {:.1} s", frame.t_s),
            (None, _) => "Ground below: the camera's view".to_string(),
        };
        let title_font = ("sans-serif", px(15.0)).into_font().color(&INK);
        let area = root.titled(&title, title_font)?;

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
        let (width_px, _) = area.dim_in_pixel();
        let legend_rows = legend_row_count(legend.len(), width_px, scale, MAP_LEGEND_ENTRY_CSS_PX);
        let (legend_area, plot_area) = area.split_vertically(px(18.0) * legend_rows as i32 + px(4.0));
        draw_legend(&legend_area, &legend, scale, MAP_LEGEND_ENTRY_CSS_PX)?;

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
        ordered.sort_by_key(|s| map_layer(s.ground));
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

    /// The state machine's phase against time, one row per phase and a bar
    /// where the run was in it, each bar labelled with why it began.
    fn draw_timeline(
        &self,
        root: &DrawingArea<CanvasBackend, Shift>,
        options: &DrawOptions,
    ) -> Result<ChartGeometry, Box<dyn std::error::Error>> {
        let scale = options.scale.clamp(0.5, 4.0);
        let px = |css: f64| (css * scale).round() as i32;
        root.fill(&WHITE)?;
        let t_end_s = options.t_end_s.max(1e-3);
        let title_font = ("sans-serif", px(15.0)).into_font().color(&INK);
        let area = root.titled("Emergency state machine", title_font)?;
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
        let name_style = label_font.pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Right,
            plotters::style::text_anchor::VPos::Center,
        ));
        for (phase, name) in Phase::ALL.iter().map(|p| p.name()).enumerate() {
            let y = row_y(phase);
            chart.draw_series(LineSeries::new([(0.0, y), (t_end_s, y)], GRID.stroke_width(1)))?;
            let (x_px, y_px) = chart.backend_coord(&(0.0, y));
            root.draw(&Text::new(name.to_string(), (x_px - px(6.0), y_px), name_style.clone()))?;
        }
        for (slot, run) in self.filled_runs().collect::<Vec<_>>().into_iter().rev() {
            let segments =
                phase_segments(&run[0], &run[column_index("emergency_state")], &run[column_index("emergency_reason")]);
            let (half, offset, opacity) = if slot == 0 { (0.28, 0.0, 1.0) } else { (0.08, -0.36, COMPARED_OPACITY) };
            let mut previous: Option<f64> = None;
            for segment in &segments {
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
                    // Right of the bar's start, or left of it near the end of the axis.
                    let late = segment.start_s > 0.72 * t_end_s;
                    let anchor = plotters::style::text_anchor::Pos::new(
                        if late {
                            plotters::style::text_anchor::HPos::Right
                        } else {
                            plotters::style::text_anchor::HPos::Left
                        },
                        plotters::style::text_anchor::VPos::Bottom,
                    );
                    let style = ("sans-serif", px(11.0)).into_font().color(&INK).pos(anchor);
                    let dx = if late { -px(4.0) } else { px(4.0) };
                    chart.draw_series(core::iter::once(
                        EmptyElement::at((segment.start_s, y + half))
                            + Text::new(reason.to_string(), (dx, -px(1.0)), style),
                    ))?;
                }
            }
        }
        let (x_px, y_px) = chart.plotting_area().get_pixel_range();
        Ok(ChartGeometry {
            left_px: x_px.start,
            right_px: x_px.end,
            top_px: y_px.start,
            bottom_px: y_px.end,
            t_start_s: 0.0,
            t_end_s,
        })
    }
}

/// A stretch of time in one phase, and why it began.
#[derive(Debug, PartialEq)]
struct PhaseSegment {
    phase: usize,
    reason: f64,
    start_s: f64,
    end_s: f64,
}

/// The runs of equal phase in a run's telemetry; rows without emergency
/// logic (NaN) break no run and start none.
fn phase_segments(time_s: &[f64], phase: &[f64], reason: &[f64]) -> Vec<PhaseSegment> {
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

/// Which ground is painted over which on the map (matching what shows
/// from above in the simulation's `ground_at`).
fn map_layer(ground: Ground) -> u8 {
    match ground {
        Ground::Grass => 0,
        Ground::Road => 1,
        Ground::Water => 2,
        Ground::Building => 3,
        Ground::Tree => 4,
        Ground::Person => 5,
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

/// One line of the trajectory chart.
struct TrajectoryPath {
    slot: usize,
    line: Line,
    points: Vec<(f64, f64, f64)>,
}

impl TrajectoryPath {
    fn style(&self, scale: f64) -> ShapeStyle {
        let opacity = if self.slot == 0 { 1.0 } else { COMPARED_OPACITY };
        let colour = if self.line == Line::Solid { PALETTE[0] } else { INK };
        colour.mix(opacity).stroke_width(((1.6 * scale).round() as u32).max(1))
    }
}

/// What a marker marks, which sets its colour.
#[derive(Clone, Copy)]
enum MarkerKind {
    Fault,
    Detection,
}

impl MarkerKind {
    fn of(marker: &Marker) -> MarkerKind {
        if marker.kind == "fault" { MarkerKind::Fault } else { MarkerKind::Detection }
    }

    fn colour(self) -> RGBColor {
        match self {
            MarkerKind::Fault => PALETTE[1],
            MarkerKind::Detection => PALETTE[2],
        }
    }
}

/// Horizontal ranges with one scale on both axes (so a circle looks like one)
/// and an aspect of `width_per_height`, holding every point.
fn equal_scale_ranges(
    points: impl Iterator<Item = (f64, f64)> + Clone,
    width_per_height: f64,
) -> (core::ops::Range<f64>, core::ops::Range<f64>) {
    let (x_min, x_max) = value_range(points.clone().map(|p| p.0));
    let (y_min, y_max) = value_range(points.map(|p| p.1));
    let half_height = ((x_max - x_min) / width_per_height).max(y_max - y_min) / 2.0;
    let half_width = half_height * width_per_height;
    let (x_mid, y_mid) = ((x_min + x_max) / 2.0, (y_min + y_max) / 2.0);
    ((x_mid - half_width)..(x_mid + half_width), (y_mid - half_height)..(y_mid + half_height))
}

fn draw_trajectory_3d(
    area: &DrawingArea<CanvasBackend, Shift>,
    paths: &[TrajectoryPath],
    dots: &[([f64; 3], MarkerKind)],
    scale: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let px = |css: f64| (css * scale).round() as i32;
    let all = || paths.iter().flat_map(|path| path.points.iter());
    let (x_range, y_range) = equal_scale_ranges(all().map(|p| (p.0, p.1)), 1.0);
    let (z_min, z_max) = value_range(all().map(|p| p.2));
    // Plotters' vertical 3-D axis is its second one: pass (x, z, y).
    let mut chart = ChartBuilder::on(area)
        .margin_top(px(4.0))
        .margin_bottom(px(22.0))
        .margin_left(px(18.0))
        .margin_right(px(18.0))
        .build_cartesian_3d(x_range, z_min..z_max, y_range)?;
    chart.with_projection(|mut projection| {
        projection.yaw = 0.65;
        projection.pitch = 0.35;
        projection.scale = 0.78;
        projection.into_matrix()
    });
    chart
        .configure_axes()
        .label_style(("sans-serif", px(11.0)).into_font().color(&INK))
        .bold_grid_style(GRID)
        .light_grid_style(WHITE)
        .max_light_lines(1)
        .x_labels(4)
        .z_labels(4)
        .x_formatter(&tick_label)
        .y_formatter(&tick_label)
        .z_formatter(&tick_label)
        .draw()?;
    for path in paths {
        let style = path.style(scale);
        let points = path.points.iter().map(|&(x, y, z)| (x, z, y));
        match path.line {
            Line::Solid => chart.draw_series(LineSeries::new(points, style))?,
            Line::Dashed => chart.draw_series(DashedLineSeries::new(points, px(5.0), px(3.0), style))?,
        };
    }
    for ([x, y, z], kind) in dots {
        chart.draw_series(core::iter::once(Circle::new((*x, *z, *y), px(4.0), kind.colour().filled())))?;
    }
    Ok(())
}

/// The ground track seen from above, x east to the right and y north up.
fn draw_trajectory_top(
    area: &DrawingArea<CanvasBackend, Shift>,
    paths: &[TrajectoryPath],
    dots: &[([f64; 3], MarkerKind)],
    scale: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let px = |css: f64| (css * scale).round() as i32;
    let (label_x, label_y, margin) = (px(36.0), px(50.0), px(10.0));
    let (width_px, height_px) = area.dim_in_pixel();
    let plot_width = (width_px as i32 - label_y - 2 * margin).max(1) as f64;
    let plot_height = (height_px as i32 - label_x - 2 * margin).max(1) as f64;
    let all = paths.iter().flat_map(|path| path.points.iter().map(|p| (p.0, p.1)));
    let (x_range, y_range) = equal_scale_ranges(all, plot_width / plot_height);
    let mut chart = ChartBuilder::on(area)
        .margin(margin)
        .x_label_area_size(label_x)
        .y_label_area_size(label_y)
        .build_cartesian_2d(x_range, y_range)?;
    let label_font = ("sans-serif", px(12.0)).into_font().color(&INK);
    chart
        .configure_mesh()
        .x_desc("x east [m]")
        .y_desc("y north [m]")
        .axis_desc_style(label_font.clone())
        .label_style(label_font)
        .bold_line_style(GRID)
        .light_line_style(WHITE)
        .axis_style(INK)
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&tick_label)
        .y_label_formatter(&tick_label)
        .draw()?;
    for path in paths {
        let style = path.style(scale);
        let points = path.points.iter().map(|&(x, y, _)| (x, y));
        match path.line {
            Line::Solid => chart.draw_series(LineSeries::new(points, style))?,
            Line::Dashed => chart.draw_series(DashedLineSeries::new(points, px(5.0), px(3.0), style))?,
        };
    }
    for ([x, y, _], kind) in dots {
        chart.draw_series(core::iter::once(Circle::new((*x, *y), px(4.0), kind.colour().filled())))?;
    }
    Ok(())
}

/// The line, counted from the top, of a marker's label: a fault and its
/// detection are one period apart, so their labels go on separate lines
/// (faults, then detections; the compared run's below the run's).
fn marker_label_line(marker: &Marker) -> usize {
    2 * marker.slot + usize::from(marker.kind != "fault")
}

/// An axis tick as a reader writes it: `10`, `2.5`, `-0.05`, not `10.0`.
fn tick_label(value: &f64) -> String {
    let text = if value.abs() >= 1000.0 { format!("{value:.0}") } else { format!("{value:.3}") };
    let text = if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.') } else { &text };
    if text == "-0" { "0".to_string() } else { text.to_string() }
}

/// The time chart with this id.
fn time_chart(id: &str) -> Result<&'static TimeChart, JsValue> {
    TIME_CHARTS
        .iter()
        .find(|chart| chart.id == id)
        .ok_or_else(|| js_sys::Error::new(&format!("no chart named `{id}`")).into())
}

/// The index of a telemetry column the chart table names. The table only
/// names columns of `COLUMNS` (a test checks every one), so the fallback to
/// column 0 is never taken.
fn column_index(name: &str) -> usize {
    COLUMNS.iter().position(|column| column.name == name).unwrap_or(0)
}

/// The unit inside a `"name [unit]"` axis label.
fn unit_of(y_label: &'static str) -> &'static str {
    y_label.split_once('[').and_then(|(_, rest)| rest.strip_suffix(']')).unwrap_or("")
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

/// The values a guide draws as horizontal lines.
fn guide_values(guide: Guide, options: &DrawOptions) -> Vec<f64> {
    match guide {
        Guide::None => Vec::new(),
        Guide::RotorLimits => vec![options.rotor_speed_min_rpm, options.rotor_speed_max_rpm],
        Guide::FdiThreshold => vec![-options.fdi_threshold_degps, options.fdi_threshold_degps],
    }
}

/// A padded range that holds every finite value; a flat or empty series
/// still gets a visible band around its value.
fn value_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (low, high) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(low, high), v| (low.min(v), high.max(v)));
    if low > high {
        return (-1.0, 1.0);
    }
    let span = high - low;
    let pad =
        if span > 1e-9 * high.abs().max(low.abs()).max(1e-12) { 0.06 * span } else { 0.05 * high.abs().max(1e-3) };
    (low - pad, high + pad)
}

/// Width of one legend entry `[CSS px]`: fits the longest label ("pitch cmd").
const LEGEND_ENTRY_CSS_PX: f64 = 96.0;

/// Width of one entry of the map's legend, whose labels are longer `[CSS px]`.
const MAP_LEGEND_ENTRY_CSS_PX: f64 = 118.0;

/// Rows of legend entries, each `entry_css_px` wide, for a chart this wide.
fn legend_row_count(entries: usize, width_px: u32, scale: f64, entry_css_px: f64) -> usize {
    let usable = f64::from(width_px) - 8.0 * scale;
    let per_row = ((usable / (entry_css_px * scale)).floor() as usize).max(1);
    entries.div_ceil(per_row).max(1)
}

/// One legend entry: the line's colour and dash, and its label.
type LegendItem<'a> = (RGBAColor, Line, &'a str);

/// The legend strip above a plot: a line sample and a label per item,
/// flowing into as many rows as [`legend_row_count`] gives.
fn draw_legend(
    area: &DrawingArea<CanvasBackend, Shift>,
    items: &[LegendItem],
    scale: f64,
    entry_css_px: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let px = |css: f64| (css * scale).round() as i32;
    let (width_px, _) = area.dim_in_pixel();
    let entry_px = px(entry_css_px);
    let (mut x, mut y) = (px(8.0), px(10.0));
    for &(colour, line, label) in items {
        if x + entry_px > width_px as i32 {
            x = px(8.0);
            y += px(18.0);
        }
        draw_legend_entry(area, x, y, colour, line, label, scale)?;
        x += entry_px;
    }
    Ok(())
}

/// One legend entry at `(x, y)`, the left end of its line sample.
fn draw_legend_entry(
    area: &DrawingArea<CanvasBackend, Shift>,
    x: i32,
    y: i32,
    colour: RGBAColor,
    line: Line,
    label: &str,
    scale: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let px = |css: f64| (css * scale).round() as i32;
    let style = colour.stroke_width(px(2.0).max(1) as u32);
    let sample = [(x, y), (x + px(22.0), y)];
    match line {
        Line::Solid => area.draw(&PathElement::new(sample, style))?,
        Line::Dashed => {
            area.draw(&PathElement::new([(x, y), (x + px(8.0), y)], style))?;
            area.draw(&PathElement::new([(x + px(13.0), y), (x + px(22.0), y)], style))?;
        }
    }
    let font = ("sans-serif", px(12.0)).into_font().color(&INK);
    let text_style = font.pos(plotters::style::text_anchor::Pos::new(
        plotters::style::text_anchor::HPos::Left,
        plotters::style::text_anchor::VPos::Center,
    ));
    area.draw(&Text::new(label.to_string(), (x + px(27.0), y), text_style))?;
    Ok(())
}

fn slot_error(slot: usize) -> JsValue {
    js_sys::Error::new(&format!("run slot {slot} does not exist; use 0 (the run) or 1 (the compared run)")).into()
}

fn draw_error(error: impl core::fmt::Display) -> JsValue {
    js_sys::Error::new(&format!("drawing failed: {error}")).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_charted_column_exists() {
        for chart in TIME_CHARTS {
            for series in chart.series {
                assert!(
                    COLUMNS.iter().any(|column| column.name == series.column),
                    "chart {} names unknown column {}",
                    chart.id,
                    series.column
                );
            }
            assert!(!unit_of(chart.y_label).is_empty(), "chart {} has no unit in its axis label", chart.id);
        }
    }

    #[test]
    fn tick_labels_drop_needless_zeros() {
        for (value, label) in
            [(10.0, "10"), (2.5, "2.5"), (-0.05, "-0.05"), (4000.0, "4000"), (-0.0001, "0"), (0.125, "0.125")]
        {
            assert_eq!(tick_label(&value), label, "{value}");
        }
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

    #[test]
    fn value_range_pads_and_survives_flat_or_missing_data() {
        let (low, high) = value_range([0.0, 10.0].into_iter());
        assert!(low < 0.0 && high > 10.0);
        let (low, high) = value_range([3.0, 3.0].into_iter());
        assert!(low < 3.0 && high > 3.0);
        assert_eq!(value_range([f64::NAN].into_iter()), (-1.0, 1.0));
    }

    #[test]
    fn polygons_are_cut_to_the_view() {
        let square = [(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)];
        let clipped = clip_polygon(&square, [-1.0, 1.0, -1.0, 1.0]);
        assert_eq!(clipped.len(), 4);
        assert!(clipped.iter().all(|(x, y)| x.abs() <= 1.0 + 1e-12 && y.abs() <= 1.0 + 1e-12));
        assert_eq!(clip_polygon(&square, [-10.0, 10.0, -10.0, 10.0]).len(), 4);
        assert!(clip_polygon(&square, [5.0, 6.0, 5.0, 6.0]).is_empty());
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
