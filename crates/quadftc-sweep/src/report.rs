//! The campaign's report: one self-contained HTML file (no script, no
//! link out) with the aggregate table and SVG charts drawn by plotters'
//! SVG backend: a heat map of the identification rate over the first two
//! axes, and histograms of the loss error, the detection delay and the
//! touchdown speed, for the whole campaign and per value of each axis (in
//! the whole campaign's bins and bar scale, so they compare). plotters
//! is built without fonts, so charts carry no text: their titles, axis
//! values and ranges are HTML around them.

use std::fmt::Write;

use plotters::prelude::*;

use quadftc_campaign::aggregate::Aggregate;
use quadftc_campaign::campaign::CampaignFile;
use quadftc_campaign::figures::{AxisHistograms, HISTOGRAM_BINS, HeatMap, Histogram, heat_colour, spreads};
use quadftc_campaign::row::split_csv_line;

/// Size of each chart `[px]`.
const CHART: (u32, u32) = (480, 320);

/// Size of each histogram of one axis value `[px]`.
const SMALL_CHART: (u32, u32) = (240, 110);

/// The report's HTML.
pub fn html(campaign: &CampaignFile, aggregate: &Aggregate, aggregate_csv: &str) -> String {
    let mut out = String::new();
    let title = if campaign.description.is_empty() { "quadftc campaign" } else { campaign.description.as_str() };
    let _ = write!(
        out,
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>\n<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse;font-size:0.8em}}td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}}figure{{display:inline-block;margin:1em}}</style></head><body>\n<h1>{}</h1>\n<p>{} cases.</p>\n",
        escape(title),
        escape(title),
        aggregate.all.cases
    );
    if let Some(heat) = heat_map(aggregate) {
        out.push_str(&heat);
    }
    for (name, unit, values) in spreads(&aggregate.all) {
        if let Some(figure) = histogram(name, values, unit) {
            out.push_str(&figure);
        }
    }
    for (spread, (name, unit, _)) in spreads(&aggregate.all).into_iter().enumerate() {
        for axis in 0..aggregate.axes.len() {
            if let Some(per_value) = AxisHistograms::of(aggregate, spread, axis) {
                out.push_str(&axis_histograms(name, unit, &per_value));
            }
        }
    }
    out.push_str("<h2>Aggregate per axis value</h2>\n<table>\n");
    for (i, line) in aggregate_csv.lines().enumerate() {
        let cell = if i == 0 { "th" } else { "td" };
        out.push_str("<tr>");
        for text in split_csv_line(line) {
            let shown = text.parse::<f64>().map_or_else(|_| text.clone(), |x| format_number(x, &text));
            let _ = write!(out, "<{cell}>{}</{cell}>", escape(&shown));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n</body></html>\n");
    out
}

fn format_number(x: f64, text: &str) -> String {
    if text.contains('.') || text.contains('e') { format!("{x:.4}") } else { text.to_string() }
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The identification rate over the first two axes, white (0) to dark blue (1).
fn heat_map(aggregate: &Aggregate) -> Option<String> {
    if aggregate.axes.len() < 2 {
        return None;
    }
    let heat = HeatMap::of(aggregate, "identification_rate")?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, CHART).into_drawing_area();
        let (w, h) = (CHART.0 as f64 / heat.columns.len() as f64, CHART.1 as f64 / heat.rows.len() as f64);
        for cell in &heat.cells {
            let (red, green, blue) = heat_colour(cell.value);
            let color = RGBColor(red, green, blue);
            let corner = |x: f64, y: f64| (x as i32, y as i32);
            let (i, j) = (cell.row as f64, cell.column as f64);
            let _ = root
                .draw(&Rectangle::new([corner(j * w, i * h), corner((j + 1.0) * w, (i + 1.0) * h)], color.filled()));
        }
        let _ = root.present();
    }
    Some(format!(
        "<figure><figcaption>Identification rate (white 0, blue 1): rows {} = {}, columns {} = {}</figcaption>\n{svg}\n</figure>\n",
        escape(&heat.row_axis),
        escape(&heat.rows.join(", ")),
        escape(&heat.column_axis),
        escape(&heat.columns.join(", ")),
    ))
}

/// A histogram of `values` in [`HISTOGRAM_BINS`] bins from the least to the largest.
fn histogram(name: &str, values: &[f64], unit: &str) -> Option<String> {
    let histogram = Histogram::of(values)?;
    let (low, high, most) = (histogram.low, histogram.high, histogram.most());
    Some(format!(
        "<figure><figcaption>{} ({} values, {low:.4} to {high:.4} {unit}; tallest bar {most})</figcaption>\n{}\n</figure>\n",
        escape(name),
        histogram.values,
        bars(&histogram, CHART, most)?
    ))
}

/// One spread's histograms per value of one axis, each bar scaled to the tallest of any value.
fn axis_histograms(name: &str, unit: &str, per_value: &AxisHistograms) -> String {
    let most = per_value.most();
    let (low, high) = per_value.groups.first().map_or((0.0, 0.0), |(_, h)| (h.low, h.high));
    let mut out = format!(
        "<section><h3>{} by {} ({low:.4} to {high:.4} {unit} in every chart; tallest bar {most})</h3>\n",
        escape(name),
        escape(&per_value.axis)
    );
    for (label, histogram) in &per_value.groups {
        let Some(svg) = bars(histogram, SMALL_CHART, most) else { continue };
        let _ = write!(
            out,
            "<figure><figcaption>{} = {}: {} values</figcaption>\n{svg}\n</figure>\n",
            escape(&per_value.axis),
            escape(label),
            histogram.values
        );
    }
    out.push_str("</section>\n");
    out
}

/// The bars of `histogram` as an SVG of `size`, `most` values tall.
fn bars(histogram: &Histogram, size: (u32, u32), most: u32) -> Option<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        let _ = root.fill(&WHITE);
        let mut chart =
            ChartBuilder::on(&root).margin(10).build_cartesian_2d(0..HISTOGRAM_BINS as u32, 0..most.max(1)).ok()?;
        let _ = chart.draw_series(histogram.counts.iter().enumerate().map(|(i, &count)| {
            Rectangle::new([(i as u32, 0), (i as u32 + 1, count)], RGBColor(70, 110, 180).filled())
        }));
        let _ = root.present();
    }
    Some(svg)
}
