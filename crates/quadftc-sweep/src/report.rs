//! The campaign's report: one self-contained HTML file (no script, no
//! link out) with the aggregate table and SVG charts drawn by plotters'
//! SVG backend: a heat map of the identification rate over the first two
//! axes, and histograms of the loss error and the detection delay. plotters
//! is built without fonts, so charts carry no text: their titles, axis
//! values and ranges are HTML around them.

use std::fmt::Write;

use plotters::prelude::*;

use quadftc_campaign::aggregate::{Accumulator, Aggregate};
use quadftc_campaign::campaign::CampaignFile;
use quadftc_campaign::row::split_csv_line;

/// Size of each chart `[px]`.
const CHART: (u32, u32) = (480, 320);

/// Bins of a histogram.
const HISTOGRAM_BINS: usize = 20;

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
    let mut all = aggregate.all.clone();
    for (name, values, unit) in [
        ("loss error |f̂ − f| of the identified faults", &mut all.loss_errors, ""),
        ("detection delay after the fault's onset", &mut all.detection_delays_s, "s"),
        ("touchdown speed after the fault", &mut all.touchdown_speeds_mps, "m/s"),
    ] {
        if let Some(figure) = histogram(name, values, unit) {
            out.push_str(&figure);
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
    let [first, second, ..] = aggregate.axes.as_slice() else { return None };
    let rows: Vec<&String> = first.groups.iter().map(|(label, _)| label).collect();
    let columns: Vec<&String> = second.groups.iter().map(|(label, _)| label).collect();
    let rate = |a: &String, b: &String| -> Option<f64> {
        aggregate
            .pairs
            .iter()
            .find(|(x, y, _)| x == a && y == b)
            .and_then(|(_, _, acc): &(_, _, Accumulator)| acc.identification_rate())
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, CHART).into_drawing_area();
        let (w, h) = (CHART.0 as f64 / columns.len() as f64, CHART.1 as f64 / rows.len() as f64);
        for (i, a) in rows.iter().enumerate() {
            for (j, b) in columns.iter().enumerate() {
                let color = match rate(a, b) {
                    Some(r) => RGBColor((255.0 * (1.0 - r)) as u8, (255.0 * (1.0 - 0.7 * r)) as u8, 255),
                    None => RGBColor(220, 220, 220),
                };
                let corner = |x: f64, y: f64| (x as i32, y as i32);
                let _ = root.draw(&Rectangle::new(
                    [corner(j as f64 * w, i as f64 * h), corner((j + 1) as f64 * w, (i + 1) as f64 * h)],
                    color.filled(),
                ));
            }
        }
        let _ = root.present();
    }
    Some(format!(
        "<figure><figcaption>Identification rate (white 0, blue 1): rows {} = {}, columns {} = {}</figcaption>\n{svg}\n</figure>\n",
        escape(&first.path),
        escape(&rows.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")),
        escape(&second.path),
        escape(&columns.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")),
    ))
}

/// A histogram of `values` in [`HISTOGRAM_BINS`] bins from the least to the largest.
fn histogram(name: &str, values: &mut [f64], unit: &str) -> Option<String> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let (low, high) = (values[0], values[values.len() - 1]);
    let width = if high > low { (high - low) / HISTOGRAM_BINS as f64 } else { 1.0 };
    let mut counts = [0u32; HISTOGRAM_BINS];
    for &x in values.iter() {
        counts[(((x - low) / width) as usize).min(HISTOGRAM_BINS - 1)] += 1;
    }
    let most = counts.iter().copied().max().unwrap_or(1);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, CHART).into_drawing_area();
        let _ = root.fill(&WHITE);
        let mut chart =
            ChartBuilder::on(&root).margin(10).build_cartesian_2d(0..HISTOGRAM_BINS as u32, 0..most).ok()?;
        let _ = chart.draw_series(counts.iter().enumerate().map(|(i, &count)| {
            Rectangle::new([(i as u32, 0), (i as u32 + 1, count)], RGBColor(70, 110, 180).filled())
        }));
        let _ = root.present();
    }
    Some(format!(
        "<figure><figcaption>{} ({} values, {low:.4} to {high:.4} {unit}; tallest bar {most})</figcaption>\n{svg}\n</figure>\n",
        escape(name),
        values.len()
    ))
}
