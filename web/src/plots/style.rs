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
/// The shading of the time a run rests landed: the timeline's colour of
/// the landed phase (bluish green), light enough that every text of a chart
/// keeps 4.5:1 on it, both runs' shading overlapping included.
pub const LANDED: RGBColor = RGBColor(0, 158, 115);
/// How much of [`LANDED`] the run's shading keeps (the compared run's keeps
/// [`COMPARED_OPACITY`] of that).
pub const LANDED_OPACITY: f64 = 0.14;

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
/// area, in as many centred lines as the width needs (a phone's chart is
/// narrower than the longest title).
pub fn titled(root: &Area, title: &str, scale: f64) -> DrawResult<Area> {
    root.fill(&WHITE)?;
    let px = |css: f64| px(css, scale);
    let font = ("sans-serif", px(15.0)).into_font().color(&INK);
    let (width_px, _) = root.dim_in_pixel();
    let usable = (width_px as i32 - 2 * EDGE_CSS_PX as i32 * scale.ceil() as i32).max(1) as u32;
    let lines = wrap_text(title, usable, |text| root.estimate_text_size(text, &font).map_or(0, |(w, _)| w));
    let (top, line_px) = (px(5.0), px(19.0));
    let style = anchored(font.clone(), HPos::Center, VPos::Top);
    for (i, line) in lines.iter().enumerate() {
        root.draw(&Text::new(line.clone(), (width_px as i32 / 2, top + line_px * i as i32), style.clone()))?;
    }
    Ok(root.split_vertically(top + line_px * lines.len() as i32 + px(3.0)).1)
}

/// Space kept clear at each side of a chart's canvas `[CSS px]`.
const EDGE_CSS_PX: f64 = 8.0;

/// `text` broken at spaces into lines no wider than `width_px` by
/// `measure`; a word wider than that keeps a line of its own.
pub fn wrap_text(text: &str, width_px: u32, measure: impl Fn(&str) -> u32) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(line) if measure(&format!("{line} {word}")) <= width_px => {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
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

/// What a legend entry shows beside its label.
#[derive(Clone, Copy, PartialEq)]
pub enum Swatch {
    /// A line sample, solid or dashed.
    Line(Line),
    /// A filled band: a shaded span of time.
    Band,
}

impl From<Line> for Swatch {
    fn from(line: Line) -> Swatch {
        Swatch::Line(line)
    }
}

/// One legend entry: its colour, its swatch (a [`Line`] or a [`Swatch`]),
/// and its label.
pub type LegendItem<'a, S = Line> = (RGBAColor, S, &'a str);

/// The font of legend labels.
fn legend_font(scale: f64) -> TextStyle<'static> {
    ("sans-serif", px(12.0, scale)).into_font().color(&INK)
}

/// Where each legend entry goes (the left end of its line sample) when
/// entries of these widths flow into rows `usable_px` wide from `start_px`,
/// and how many rows they take.
fn legend_layout(widths_px: &[i32], start_px: i32, usable_px: i32, row_px: i32) -> (Vec<(i32, i32)>, usize) {
    let (mut x, mut row) = (start_px, 0);
    let mut at = Vec::with_capacity(widths_px.len());
    for &width in widths_px {
        if x > start_px && x + width > start_px + usable_px {
            x = start_px;
            row += 1;
        }
        at.push((x, row as i32 * row_px));
        x += width;
    }
    (at, row + 1)
}

/// Draws the legend strip at the top of `area`, a line sample and a label
/// per item, each as wide as its label measures, flowing into as many rows
/// as the width needs, and returns the area below it.
pub fn with_legend<S: Into<Swatch> + Copy>(area: &Area, items: &[LegendItem<S>], scale: f64) -> DrawResult<Area> {
    let px = |css: f64| px(css, scale);
    let (width_px, _) = area.dim_in_pixel();
    let font = legend_font(scale);
    // A line sample, a gap, the label, and room before the next entry.
    let widths: Vec<i32> = items
        .iter()
        .map(|(_, _, label)| px(27.0) + area.estimate_text_size(label, &font).map_or(0, |(w, _)| w as i32) + px(14.0))
        .collect();
    let edge = px(EDGE_CSS_PX);
    let (at, rows) = legend_layout(&widths, edge, width_px as i32 - 2 * edge, px(18.0));
    let (legend_area, plot_area) = area.split_vertically(px(18.0) * rows as i32 + px(4.0));
    for (&(colour, swatch, label), (x, y)) in items.iter().zip(at) {
        draw_legend_entry(&legend_area, (x, y + px(10.0)), colour, swatch.into(), label, scale)?;
    }
    Ok(plot_area)
}

/// One legend entry at `(x, y)`, the left end of its swatch.
fn draw_legend_entry(
    area: &Area,
    (x, y): (i32, i32),
    colour: RGBAColor,
    swatch: Swatch,
    label: &str,
    scale: f64,
) -> DrawResult<()> {
    let px = |css: f64| px(css, scale);
    let style = colour.stroke_width(px(2.0).max(1) as u32);
    match swatch {
        Swatch::Line(Line::Solid) => area.draw(&PathElement::new([(x, y), (x + px(22.0), y)], style))?,
        Swatch::Line(Line::Dashed) => {
            area.draw(&PathElement::new([(x, y), (x + px(8.0), y)], style))?;
            area.draw(&PathElement::new([(x + px(13.0), y), (x + px(22.0), y)], style))?;
        }
        Swatch::Band => area.draw(&Rectangle::new([(x, y - px(6.0)), (x + px(22.0), y + px(6.0))], colour.filled()))?,
    }
    let font = legend_font(scale);
    area.draw(&Text::new(label.to_string(), (x + px(27.0), y), anchored(font, HPos::Left, VPos::Center)))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn titles_wrap_at_spaces_to_the_width() {
        // One pixel per character.
        let measure = |text: &str| text.chars().count() as u32;
        let title = "Ground below: the site chosen from the view at t = 12.3 s";
        let lines = wrap_text(title, 24, measure);
        assert!(lines.iter().all(|line| line.len() <= 24), "{lines:?}");
        assert_eq!(lines.join(" "), title);
        assert_eq!(wrap_text(title, 1000, measure), [title]);
        assert_eq!(wrap_text("unbreakable-word", 4, measure), ["unbreakable-word"]);
    }

    #[test]
    fn legend_entries_flow_into_rows_by_their_widths() {
        // Three entries of 40, 60 and 50 px in 110 px: two fit the first row.
        let (at, rows) = legend_layout(&[40, 60, 50], 8, 110, 18);
        assert_eq!(at, [(8, 0), (48, 0), (8, 18)]);
        assert_eq!(rows, 2);
        // An entry wider than the row still gets one of its own.
        assert_eq!(legend_layout(&[500, 20], 8, 110, 18), (vec![(8, 0), (8, 18)], 2));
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
    fn value_range_pads_and_survives_flat_or_missing_data() {
        let (low, high) = value_range([0.0, 10.0].into_iter());
        assert!(low < 0.0 && high > 10.0);
        let (low, high) = value_range([3.0, 3.0].into_iter());
        assert!(low < 3.0 && high > 3.0);
        assert_eq!(value_range([f64::NAN].into_iter()), (-1.0, 1.0));
    }
}
