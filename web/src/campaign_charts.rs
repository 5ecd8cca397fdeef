//! The campaign panel's charts, drawn with plotters on the page's canvases
//! like every other chart: the heat map of an aggregate figure over the
//! first two axes (one row for a single axis), whose cells a click maps
//! back to a case, and the histograms of the campaign's spreads, of the
//! whole campaign or one per value of an axis. What they show is
//! quadftc-campaign's `figures`, which the HTML report draws too.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use plotters_canvas::CanvasBackend;
use quadftc_campaign::aggregate::{Accumulator, Aggregate};
use quadftc_campaign::figures::{AxisHistograms, HISTOGRAM_BINS, HeatCell, HeatMap, Histogram, heat_colour, spreads};
use wasm_bindgen::JsValue;
use web_sys::HtmlCanvasElement;

use crate::plots::style::{self, Area, DrawResult, INK, PALETTE, anchored, clamped_scale, px, tick_label, titled};

/// Space for the row labels, left of the cells `[CSS px]`.
const ROW_LABELS_CSS_PX: f64 = 64.0;
/// Space for the column labels, below the cells `[CSS px]`.
const COLUMN_LABELS_CSS_PX: f64 = 34.0;
/// The title's band `[CSS px]`.
const TITLE_CSS_PX: f64 = 26.0;

fn root_of(canvas: HtmlCanvasElement) -> Result<Area, JsValue> {
    CanvasBackend::with_canvas_object(canvas)
        .map(IntoDrawingArea::into_drawing_area)
        .ok_or_else(|| js_sys::Error::new("cannot get a 2-D context from the canvas").into())
}

fn draw_error(error: impl core::fmt::Display) -> JsValue {
    js_sys::Error::new(&format!("drawing failed: {error}")).into()
}

/// Where the cells go on a canvas of `size` device pixels: `(left, top,
/// cell width, cell height)`, the one layout the drawing and a click share.
fn cell_layout(heat: &HeatMap, size: (f64, f64), scale: f64) -> (f64, f64, f64, f64) {
    let scale = clamped_scale(scale);
    let (left, top) = (ROW_LABELS_CSS_PX * scale, TITLE_CSS_PX * scale);
    let width = (size.0 - left - 8.0 * scale).max(1.0);
    let height = (size.1 - top - COLUMN_LABELS_CSS_PX * scale).max(1.0);
    (left, top, width / heat.columns.len().max(1) as f64, height / heat.rows.len().max(1) as f64)
}

/// The cell at `(x, y)` device pixels, if a cell with cases is there.
pub fn heat_map_cell_at(heat: &HeatMap, size: (f64, f64), (x, y): (f64, f64), scale: f64) -> Option<&HeatCell> {
    let (left, top, w, h) = cell_layout(heat, size, scale);
    let (column, row) = ((x - left) / w, (y - top) / h);
    if column < 0.0 || row < 0.0 {
        return None;
    }
    heat.cells.iter().find(|c| c.row == row as usize && c.column == column as usize)
}

/// Draws the heat map of `figure` (an aggregate column), or an empty frame
/// with the title before the first case.
pub fn draw_heat_map(
    canvas: HtmlCanvasElement,
    heat: Option<&HeatMap>,
    figure: &str,
    scale: f64,
) -> Result<(), JsValue> {
    let size = (f64::from(canvas.width()), f64::from(canvas.height()));
    let root = root_of(canvas)?;
    draw_heat_cells(&root, heat, figure, size, scale).map_err(draw_error)?;
    root.present().map_err(draw_error)
}

fn draw_heat_cells(root: &Area, heat: Option<&HeatMap>, figure: &str, size: (f64, f64), scale: f64) -> DrawResult<()> {
    let scale = clamped_scale(scale);
    let title = match heat {
        Some(heat) if heat.row_axis == "all" => format!("{} by {}", figure.replace('_', " "), heat.column_axis),
        Some(heat) => format!("{}: rows {}, columns {}", figure.replace('_', " "), heat.row_axis, heat.column_axis),
        None => format!("{} (waiting for the first case)", figure.replace('_', " ")),
    };
    root.fill(&WHITE)?;
    let title_font = ("sans-serif", px(14.0, scale)).into_font().color(&INK);
    root.draw(&Text::new(title, (px(8.0, scale), px(6.0, scale)), title_font))?;
    let Some(heat) = heat else { return Ok(()) };
    let (left, top, w, h) = cell_layout(heat, size, scale);
    let font = ("sans-serif", px(11.0, scale)).into_font();
    for cell in &heat.cells {
        let (x0, y0) = (left + cell.column as f64 * w, top + cell.row as f64 * h);
        let (red, green, blue) = heat_colour(cell.value);
        let corner = |x: f64, y: f64| (x.round() as i32, y.round() as i32);
        root.draw(&Rectangle::new(
            [corner(x0, y0), corner(x0 + w - 1.0, y0 + h - 1.0)],
            RGBColor(red, green, blue).filled(),
        ))?;
        if w > 34.0 * scale && h > 16.0 * scale {
            let text = cell.value.map_or_else(|| "–".to_string(), |v| format!("{:.0}%", 100.0 * v));
            let ink = if cell.value.unwrap_or(0.0) > 0.55 { WHITE } else { INK };
            let style = anchored(font.clone().color(&ink), HPos::Center, VPos::Center);
            root.draw(&Text::new(text, corner(x0 + w / 2.0, y0 + h / 2.0), style))?;
        }
    }
    let label_font = font.color(&INK);
    // At most about one label per 40 CSS px, so long axes stay legible.
    let every = |count: usize, room: f64| ((count as f64 * 40.0 * scale / room).ceil() as usize).max(1);
    let row_every = every(heat.rows.len(), h * heat.rows.len() as f64);
    for (i, label) in heat.rows.iter().enumerate().filter(|(i, _)| i % row_every == 0) {
        let at = (px(ROW_LABELS_CSS_PX - 6.0, scale), (top + (i as f64 + 0.5) * h) as i32);
        root.draw(&Text::new(short(label), at, anchored(label_font.clone(), HPos::Right, VPos::Center)))?;
    }
    let column_every = every(heat.columns.len(), w * heat.columns.len() as f64);
    let below = (top + heat.rows.len() as f64 * h) as i32 + px(4.0, scale);
    for (j, label) in heat.columns.iter().enumerate().filter(|(j, _)| j % column_every == 0) {
        let at = ((left + (j as f64 + 0.5) * w) as i32, below);
        root.draw(&Text::new(short(label), at, anchored(label_font.clone(), HPos::Center, VPos::Top)))?;
    }
    Ok(())
}

/// A label cut to what fits under a cell.
fn short(label: &str) -> String {
    match label.parse::<f64>() {
        Ok(x) if label.contains('.') => tick_label(&x),
        _ if label.chars().count() > 14 => label.chars().take(13).chain(['…']).collect(),
        _ => label.to_string(),
    }
}

/// The title and unit of histogram `index` of [`spreads`], and its values in `figures`.
fn spread(figures: &Accumulator, index: usize) -> Result<(&'static str, &'static str, &[f64]), JsValue> {
    spreads(figures)
        .get(index)
        .copied()
        .ok_or_else(|| js_sys::Error::new(&format!("there is no histogram {index}")).into())
}

/// Draws histogram `index` of [`spreads`] (loss error, detection delay,
/// touchdown speed) of the cases so far.
pub fn draw_histogram(canvas: HtmlCanvasElement, all: &Accumulator, index: usize, scale: f64) -> Result<(), JsValue> {
    let (name, unit, values) = spread(all, index)?;
    let root = root_of(canvas)?;
    draw_bars(&root, name, unit, Histogram::of(values).as_ref(), scale).map_err(draw_error)?;
    root.present().map_err(draw_error)
}

/// Draws histogram `index` of [`spreads`] of the cases so far once per
/// value of axis `axis`, one band a value, in the whole campaign's bins and
/// bar scale.
pub fn draw_axis_histograms(
    canvas: HtmlCanvasElement,
    aggregate: &Aggregate,
    index: usize,
    axis: usize,
    scale: f64,
) -> Result<(), JsValue> {
    let (name, unit, _) = spread(&aggregate.all, index)?;
    let path = aggregate
        .axes
        .get(axis)
        .ok_or_else(|| JsValue::from(js_sys::Error::new(&format!("there is no axis {axis}"))))?;
    let root = root_of(canvas)?;
    let per_value = AxisHistograms::of(aggregate, index, axis);
    draw_bands(&root, &format!("{name} by {}", path.path), unit, per_value.as_ref(), scale).map_err(draw_error)?;
    root.present().map_err(draw_error)
}

/// Space for a band's label, left of its bars `[CSS px]`.
const BAND_LABELS_CSS_PX: f64 = 64.0;

fn draw_bands(root: &Area, title: &str, unit: &str, per_value: Option<&AxisHistograms>, scale: f64) -> DrawResult<()> {
    let scale = clamped_scale(scale);
    let Some(per_value) = per_value else {
        titled(root, &format!("{title}: no values"), scale)?;
        return Ok(());
    };
    let (low, high) = per_value.groups.first().map_or((0.0, 1.0), |(_, h)| (h.low, h.high));
    let unit_text = if unit.is_empty() { String::new() } else { format!(" {unit}") };
    let area = titled(root, &format!("{title}, {} to {}{unit_text}", tick_label(&low), tick_label(&high)), scale)?;
    let (width, height) = area.dim_in_pixel();
    let bands = per_value.groups.len().max(1);
    let band = f64::from(height) / bands as f64;
    let left = BAND_LABELS_CSS_PX * scale;
    let bar = (f64::from(width) - left - 4.0 * scale).max(1.0) / HISTOGRAM_BINS as f64;
    let most = f64::from(per_value.most().max(1));
    let font = ("sans-serif", px(11.0, scale)).into_font().color(&INK);
    for (row, (label, histogram)) in per_value.groups.iter().enumerate() {
        let bottom = (row as f64 + 1.0) * band - 2.0 * scale;
        let middle = (row as f64 + 0.5) * band;
        let text = format!("{} ({})", short(label), histogram.values);
        area.draw(&Text::new(
            text,
            (px(BAND_LABELS_CSS_PX - 6.0, scale), middle as i32),
            anchored(font.clone(), HPos::Right, VPos::Center),
        ))?;
        for (i, &count) in histogram.counts.iter().enumerate().filter(|(_, c)| **c > 0) {
            let x0 = left + i as f64 * bar;
            let top = bottom - (band - 4.0 * scale) * f64::from(count) / most;
            let corner = |x: f64, y: f64| (x.round() as i32, y.round() as i32);
            area.draw(&Rectangle::new([corner(x0, top), corner(x0 + bar - 1.0, bottom)], PALETTE[0].filled()))?;
        }
    }
    Ok(())
}

fn draw_bars(root: &Area, name: &str, unit: &str, histogram: Option<&Histogram>, scale: f64) -> DrawResult<()> {
    let scale = clamped_scale(scale);
    let Some(histogram) = histogram else {
        titled(root, &format!("{name}: no values"), scale)?;
        return Ok(());
    };
    let unit_text = if unit.is_empty() { String::new() } else { format!(" [{unit}]") };
    let area = titled(root, &format!("{name}{unit_text}, {} values", histogram.values), scale)?;
    let high = if histogram.high > histogram.low { histogram.high } else { histogram.low + 1.0 };
    let width = (high - histogram.low) / HISTOGRAM_BINS as f64;
    let font = ("sans-serif", px(11.0, scale)).into_font().color(&INK);
    // Ticks with the digits the span needs: a loss error spans thousandths.
    let digits = (1 - (high - histogram.low).log10().floor() as i32).clamp(0, 8) as usize;
    let x_tick = move |x: &f64| format!("{x:.digits$}");
    let mut chart = ChartBuilder::on(&area)
        .margin(px(8.0, scale))
        .x_label_area_size(px(22.0, scale))
        .y_label_area_size(px(36.0, scale))
        .build_cartesian_2d(histogram.low..high, 0u32..histogram.most().max(1) + 1)?;
    chart
        .configure_mesh()
        .light_line_style(style::GRID)
        .label_style(font)
        .x_label_formatter(&x_tick)
        .x_labels(5)
        .y_labels(4)
        .draw()?;
    chart.draw_series(histogram.counts.iter().enumerate().map(|(i, &count)| {
        let x0 = histogram.low + i as f64 * width;
        Rectangle::new([(x0, 0), (x0 + width, count)], PALETTE[0].filled())
    }))?;
    Ok(())
}
