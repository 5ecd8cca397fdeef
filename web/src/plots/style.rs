//! What every chart shares: the palette, the line kinds, the legend strip,
//! tick labels and the padded value ranges of an axis.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_canvas::CanvasBackend;

/// A drawing's result: plotters' errors are boxed, and `PlotStore::draw`
/// turns them into one JavaScript error.
pub type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

/// A chart's drawing area on its canvas.
pub type Area = DrawingArea<CanvasBackend, Shift>;

/// The Okabe-Ito palette: eight colours told apart with any colour vision.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
];
/// Text and axes.
pub const INK: RGBColor = RGBColor(33, 37, 41);
/// Grid lines.
pub const GRID: RGBColor = RGBColor(226, 230, 234);
/// Limit and threshold guides.
pub const GUIDE: RGBColor = RGBColor(200, 30, 30);
/// How much of its colour a compared run (slot 1) keeps.
pub const COMPARED_OPACITY: f64 = 0.45;

/// How a series is drawn: the true value solid, the flight code's estimate
/// or command dashed in the same colour.
#[derive(Clone, Copy, PartialEq)]
pub enum Line {
    Solid,
    Dashed,
}

/// Device pixels for a length in CSS pixels, at the page's `scale`.
pub fn px(css: f64, scale: f64) -> i32 {
    (css * scale).round() as i32
}

/// The page's scale kept to what the layout was made for.
pub fn clamped_scale(scale: f64) -> f64 {
    scale.clamp(0.5, 4.0)
}

/// Fills the canvas white and writes the chart's title above the returned
/// area.
pub fn titled(root: &Area, title: &str, scale: f64) -> DrawResult<Area> {
    root.fill(&WHITE)?;
    let title_font = ("sans-serif", px(15.0, scale)).into_font().color(&INK);
    Ok(root.titled(title, title_font)?)
}

/// A text style anchored at `h`, `v` of the text.
pub fn anchored(font: TextStyle<'static>, h: HPos, v: VPos) -> TextStyle<'static> {
    font.pos(Pos::new(h, v))
}

/// An axis tick as a reader writes it: `10`, `2.5`, `-0.05`, not `10.0`.
pub fn tick_label(value: &f64) -> String {
    let text = if value.abs() >= 1000.0 { format!("{value:.0}") } else { format!("{value:.3}") };
    let text = if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.') } else { &text };
    if text == "-0" { "0".to_string() } else { text.to_string() }
}

/// A padded range that holds every finite value; a flat or empty series
/// still gets a visible band around its value.
pub fn value_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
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

/// Horizontal ranges with one scale on both axes (so a circle looks like one)
/// and an aspect of `width_per_height`, holding every point.
pub fn equal_scale_ranges(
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

/// Width of one legend entry `[CSS px]`: fits the longest label ("pitch cmd").
pub const LEGEND_ENTRY_CSS_PX: f64 = 96.0;

/// One legend entry: the line's colour and dash, and its label.
pub type LegendItem<'a> = (RGBAColor, Line, &'a str);

/// Rows of legend entries, each `entry_css_px` wide, for a chart this wide.
fn legend_row_count(entries: usize, width_px: u32, scale: f64, entry_css_px: f64) -> usize {
    let usable = f64::from(width_px) - 8.0 * scale;
    let per_row = ((usable / (entry_css_px * scale)).floor() as usize).max(1);
    entries.div_ceil(per_row).max(1)
}

/// Draws the legend strip at the top of `area`, a line sample and a label
/// per item flowing into as many rows as the width needs, and returns the
/// area below it.
pub fn with_legend(area: &Area, items: &[LegendItem], scale: f64, entry_css_px: f64) -> DrawResult<Area> {
    let px = |css: f64| px(css, scale);
    let (width_px, _) = area.dim_in_pixel();
    let rows = legend_row_count(items.len(), width_px, scale, entry_css_px);
    let (legend_area, plot_area) = area.split_vertically(px(18.0) * rows as i32 + px(4.0));
    let entry_px = px(entry_css_px);
    let (mut x, mut y) = (px(8.0), px(10.0));
    for &(colour, line, label) in items {
        if x + entry_px > width_px as i32 {
            x = px(8.0);
            y += px(18.0);
        }
        draw_legend_entry(&legend_area, (x, y), colour, line, label, scale)?;
        x += entry_px;
    }
    Ok(plot_area)
}

/// One legend entry at `(x, y)`, the left end of its line sample.
fn draw_legend_entry(
    area: &Area,
    (x, y): (i32, i32),
    colour: RGBAColor,
    line: Line,
    label: &str,
    scale: f64,
) -> DrawResult<()> {
    let px = |css: f64| px(css, scale);
    let style = colour.stroke_width(px(2.0).max(1) as u32);
    match line {
        Line::Solid => area.draw(&PathElement::new([(x, y), (x + px(22.0), y)], style))?,
        Line::Dashed => {
            area.draw(&PathElement::new([(x, y), (x + px(8.0), y)], style))?;
            area.draw(&PathElement::new([(x + px(13.0), y), (x + px(22.0), y)], style))?;
        }
    }
    let font = ("sans-serif", px(12.0)).into_font().color(&INK);
    area.draw(&Text::new(label.to_string(), (x + px(27.0), y), anchored(font, HPos::Left, VPos::Center)))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_drop_needless_zeros() {
        for (value, label) in
            [(10.0, "10"), (2.5, "2.5"), (-0.05, "-0.05"), (4000.0, "4000"), (-0.0001, "0"), (0.125, "0.125")]
        {
            assert_eq!(tick_label(&value), label, "{value}");
        }
    }

    #[test]
    fn value_range_pads_and_survives_flat_or_missing_data() {
        let (low, high) = value_range([0.0, 10.0].into_iter());
        assert!(low < 0.0 && high > 10.0);
        let (low, high) = value_range([3.0, 3.0].into_iter());
        assert!(low < 3.0 && high > 3.0);
        assert_eq!(value_range([f64::NAN].into_iter()), (-1.0, 1.0));
    }
}
