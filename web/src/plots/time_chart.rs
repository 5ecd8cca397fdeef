//! The charts of quantities against time, declared as a table: each names
//! its telemetry columns, how each is drawn, and the guides it adds. A new
//! time chart is one more entry of [`TIME_CHARTS`].

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::style::{
    Area, COMPARED_OPACITY, DrawResult, GRID, GUIDE, INK, LANDED, LANDED_OPACITY, LegendItem, Line, PALETTE, Swatch,
    anchored, clamped_scale, px, tick_label, titled, value_range, with_legend,
};
use super::timeline::landed_spans;
use super::{ChartGeometry, DrawOptions, Marker, MarkerKind, PlotStore, column_index};
use crate::decimate::min_max_per_column;

/// Degrees in a radian, for the angle and rate charts.
const DEG_PER_RAD: f64 = 180.0 / core::f64::consts::PI;

/// One line of a chart: a telemetry column, scaled into the chart's unit.
pub struct Series {
    pub column: &'static str,
    pub label: &'static str,
    colour: usize,
    line: Line,
    pub scale: f64,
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
pub struct TimeChart {
    pub id: &'static str,
    pub title: &'static str,
    y_label: &'static str,
    pub series: &'static [Series],
    guide: Guide,
}

impl TimeChart {
    /// The unit inside the `"name [unit]"` axis label.
    pub fn unit(&self) -> &'static str {
        self.y_label.split_once('[').and_then(|(_, rest)| rest.strip_suffix(']')).unwrap_or("")
    }
}

const fn solid(column: &'static str, label: &'static str, colour: usize, scale: f64) -> Series {
    Series { column, label, colour, line: Line::Solid, scale }
}

const fn dashed(column: &'static str, label: &'static str, colour: usize, scale: f64) -> Series {
    Series { column, label, colour, line: Line::Dashed, scale }
}

/// Every chart against time, in page order.
pub const TIME_CHARTS: &[TimeChart] = &[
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
    TimeChart {
        id: "wind",
        title: "Wind at the vehicle and airspeed",
        y_label: "speed [m/s]",
        series: &[
            solid("wind_east_mps", "wind east", 0, 1.0),
            solid("wind_north_mps", "wind north", 1, 1.0),
            solid("wind_up_mps", "wind up", 2, 1.0),
            dashed("airspeed_mps", "airspeed", 3, 1.0),
        ],
        guide: Guide::None,
    },
];

impl Guide {
    /// The guide's legend label; `None` for no guide.
    fn label(self) -> Option<&'static str> {
        match self {
            Guide::None => None,
            Guide::RotorLimits => Some("limits"),
            Guide::FdiThreshold => Some("± threshold"),
        }
    }
}

/// How much of its colour a guide line (and its legend sample) keeps.
const GUIDE_OPACITY: f64 = 0.8;

/// The values a guide draws as horizontal lines.
fn guide_values(guide: Guide, options: &DrawOptions) -> Vec<f64> {
    match guide {
        Guide::None => Vec::new(),
        Guide::RotorLimits => vec![options.rotor_speed_min_rpm, options.rotor_speed_max_rpm],
        Guide::FdiThreshold => vec![-options.fdi_threshold_degps, options.fdi_threshold_degps],
    }
}

/// How much of [`LANDED`] a run's shading of its landed rest keeps.
pub(super) fn landed_opacity(slot: usize) -> f64 {
    if slot == 0 { LANDED_OPACITY } else { LANDED_OPACITY * COMPARED_OPACITY }
}

/// The line, counted from the top, of a marker's label: a fault and its
/// detection are one period apart, so their labels go on separate lines
/// (faults, then detections; the compared run's below the run's).
fn marker_label_line(marker: &Marker) -> usize {
    2 * marker.slot + usize::from(marker.kind != MarkerKind::Fault)
}

impl PlotStore {
    /// The legend of a chart against time: each series `drawn`, the guide,
    /// the landed shading when a run rests `landed`, and the compared run's
    /// fading when there is one.
    fn legend(
        &self,
        spec: &TimeChart,
        drawn: impl Fn(&Series) -> bool,
        landed: bool,
    ) -> Vec<LegendItem<'static, Swatch>> {
        let mut legend: Vec<LegendItem<Swatch>> = spec
            .series
            .iter()
            .filter(|series| drawn(series))
            .map(|series| (PALETTE[series.colour].to_rgba(), Swatch::Line(series.line), series.label))
            .collect();
        if let Some(label) = spec.guide.label() {
            legend.push((GUIDE.mix(GUIDE_OPACITY), Swatch::Line(Line::Dashed), label));
        }
        if landed {
            legend.push((LANDED.mix(LANDED_OPACITY), Swatch::Band, "landed"));
        }
        if self.rows(1) > 0 {
            legend.push((INK.mix(COMPARED_OPACITY), Swatch::Line(Line::Solid), "faded: compared"));
        }
        legend
    }

    pub(super) fn draw_time_chart(
        &self,
        root: &Area,
        spec: &TimeChart,
        options: &DrawOptions,
    ) -> DrawResult<ChartGeometry> {
        let scale = clamped_scale(options.scale);
        let px = |css: f64| px(css, scale);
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

        // Where each run rested landed, the compared run's first (drawn below the run's).
        let landed: Vec<(f64, (f64, f64))> = self
            .filled_runs()
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .flat_map(|(slot, run)| landed_spans(run).into_iter().map(move |span| (landed_opacity(slot), span)))
            .collect();

        let area = titled(root, spec.title, scale)?;
        let drawn = |series: &Series| lines.iter().any(|(_, drawn, _)| core::ptr::eq(*drawn, series));
        let legend = self.legend(spec, drawn, !landed.is_empty());
        let plot_area = with_legend(&area, &legend, scale)?;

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

        for &(opacity, (start_s, end_s)) in &landed {
            let band = [(start_s.max(0.0), y_min), (end_s.min(t_end_s), y_max)];
            chart.draw_series(core::iter::once(Rectangle::new(band, LANDED.mix(opacity).filled())))?;
        }
        for guide in &guides {
            let style = GUIDE.mix(GUIDE_OPACITY).stroke_width(px(1.0) as u32);
            chart.draw_series(DashedLineSeries::new([(0.0, *guide), (t_end_s, *guide)], px(6.0), px(4.0), style))?;
        }
        for marker in &options.markers {
            if !(0.0..=t_end_s).contains(&marker.t_s) {
                continue;
            }
            let colour = marker.kind.colour();
            let opacity = if marker.slot == 0 { 0.9 } else { COMPARED_OPACITY };
            let style = colour.mix(opacity).stroke_width(px(1.5) as u32);
            let line = [(marker.t_s, y_min), (marker.t_s, y_max)];
            chart.draw_series(DashedLineSeries::new(line, px(3.0), px(3.0), style))?;
            // The label keeps its full contrast on the compared run's line too; its text says "(faded)".
            let font = ("sans-serif", px(11.0)).into_font().color(&marker.kind.text_colour());
            let text_style = anchored(font, HPos::Left, VPos::Top);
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
        Ok(ChartGeometry::of(chart.plotting_area().get_pixel_range(), t_end_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plots::tests::flown_store;
    use quadftc_sim::COLUMNS;

    /// Every line drawn has its legend entry, and so has each guide, the
    /// landed shading (on aela-crowded, which lands; not on paper-fig6) and
    /// the compared run.
    #[test]
    fn the_legend_names_the_guides_the_landed_shading_and_the_compared_run() {
        let labels = |store: &PlotStore, spec: &TimeChart| -> Vec<&'static str> {
            let landed = store.filled_runs().any(|(_, run)| !landed_spans(run).is_empty());
            store.legend(spec, |_| true, landed).into_iter().map(|(_, _, label)| label).collect()
        };
        let (_, mut landing) = flown_store("aela-crowded", None);
        let (_, flying) = flown_store("paper-fig6", Some(11.0));
        for spec in TIME_CHARTS {
            let with = labels(&landing, spec);
            let series: Vec<&str> = spec.series.iter().map(|series| series.label).collect();
            assert_eq!(with[..series.len()], series[..], "{}", spec.id);
            let guide = match spec.id {
                "rotors" => vec!["limits"],
                "fdi" => vec!["± threshold"],
                _ => vec![],
            };
            assert_eq!(with[series.len()..], [guide.clone(), vec!["landed"]].concat()[..], "{}", spec.id);
            assert_eq!(labels(&flying, spec)[series.len()..], guide[..], "{}", spec.id);
        }
        landing.copy_run(0, 1).expect("two slots");
        assert_eq!(labels(&landing, &TIME_CHARTS[0]).last(), Some(&"faded: compared"));
    }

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
            assert!(!chart.unit().is_empty(), "chart {} has no unit in its axis label", chart.id);
        }
    }
}
