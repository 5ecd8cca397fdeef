//! What a campaign's charts show, worked out once for the HTML report (SVG)
//! and the playground's campaign panel (canvas): the heat map of one
//! aggregate figure over the first two axes (one row for a single axis),
//! and histograms of a spread in equal bins.

use alloc::string::{String, ToString};
use alloc::vec::Vec;

use crate::aggregate::{Accumulator, Aggregate};

/// Bins of a histogram.
pub const HISTOGRAM_BINS: usize = 20;

/// The aggregate figures a heat map can show: the rates, each in `[0, 1]`.
pub const HEAT_MAP_FIGURES: [&str; 6] =
    ["identification_rate", "detection_rate", "false_alarm_rate", "crash_rate", "landed_rate", "safe_crash_rate"];

/// One cell of a heat map.
#[derive(Clone, Debug, PartialEq)]
pub struct HeatCell {
    /// Its row (a group of the first axis; 0 with a single axis).
    pub row: usize,
    /// Its column (a group of the second axis, or of the only one).
    pub column: usize,
    /// The figure, `None` where no case gives one (no faulty case for a detection rate).
    pub value: Option<f64>,
    /// Cases in it.
    pub cases: u64,
    /// The lowest case id in it.
    pub first_case: u64,
}

/// A heat map: its axes' paths and the labels of their groups, and its cells.
#[derive(Clone, Debug, PartialEq)]
pub struct HeatMap {
    /// The rows' axis (`all` with a single axis).
    pub row_axis: String,
    /// The columns' axis.
    pub column_axis: String,
    /// Row labels, top to bottom.
    pub rows: Vec<String>,
    /// Column labels, left to right.
    pub columns: Vec<String>,
    /// The cells that hold cases.
    pub cells: Vec<HeatCell>,
}

impl HeatMap {
    /// The heat map of the figure `figure` (an aggregate column) so far; `None` before any
    /// case, or for a campaign without axes.
    pub fn of(aggregate: &Aggregate, figure: &str) -> Option<HeatMap> {
        let cell = |row, column, figures: &Accumulator, first_case| HeatCell {
            row,
            column,
            value: figures.figure(figure),
            cases: figures.cases,
            first_case,
        };
        let labels = |axis: &crate::aggregate::AxisGroups| axis.groups.iter().map(|g| g.label.clone()).collect();
        let heat = match aggregate.axes.as_slice() {
            [] => return None,
            [only] => HeatMap {
                row_axis: "all".to_string(),
                column_axis: only.path.clone(),
                rows: alloc::vec![String::new()],
                columns: labels(only),
                cells: only.groups.iter().enumerate().map(|(j, g)| cell(0, j, &g.figures, g.first_case)).collect(),
            },
            [first, second, ..] => {
                let place = |groups: &[crate::aggregate::Group], index| groups.iter().position(|g| g.index == index);
                let cells = aggregate
                    .pairs
                    .values()
                    .filter_map(|p| {
                        let (i, j) = (place(&first.groups, p.row)?, place(&second.groups, p.column)?);
                        Some(cell(i, j, &p.figures, p.first_case))
                    })
                    .collect();
                HeatMap {
                    row_axis: first.path.clone(),
                    column_axis: second.path.clone(),
                    rows: labels(first),
                    columns: labels(second),
                    cells,
                }
            }
        };
        (!heat.cells.is_empty()).then_some(heat)
    }
}

/// The colour of a heat map cell: white for 0 to dark blue for 1, grey
/// where there is no figure; `(red, green, blue)`.
pub fn heat_colour(value: Option<f64>) -> (u8, u8, u8) {
    match value {
        Some(r) => {
            let r = r.clamp(0.0, 1.0);
            ((255.0 * (1.0 - r)) as u8, (255.0 * (1.0 - 0.7 * r)) as u8, 255)
        }
        None => (220, 220, 220),
    }
}

/// A histogram: `counts` of values in equal bins from `low` to `high`.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    /// The least value.
    pub low: f64,
    /// The largest value.
    pub high: f64,
    /// Values per bin, [`HISTOGRAM_BINS`] of them.
    pub counts: [u32; HISTOGRAM_BINS],
    /// Values in all.
    pub values: usize,
}

impl Histogram {
    /// The histogram of `values`; `None` when there are none.
    pub fn of(values: &[f64]) -> Option<Histogram> {
        let low = values.iter().copied().reduce(f64::min)?;
        let high = values.iter().copied().reduce(f64::max)?;
        Some(Histogram::binned(values, low, high))
    }

    /// The histogram of `values` in the bins from `low` to `high`, which
    /// hold every one of them (another histogram's range, so the two
    /// compare bar by bar).
    pub fn binned(values: &[f64], low: f64, high: f64) -> Histogram {
        let width = if high > low { (high - low) / HISTOGRAM_BINS as f64 } else { 1.0 };
        let mut counts = [0u32; HISTOGRAM_BINS];
        for &x in values {
            counts[(((x - low) / width).max(0.0) as usize).min(HISTOGRAM_BINS - 1)] += 1;
        }
        Histogram { low, high, counts, values: values.len() }
    }

    /// The tallest bar.
    pub fn most(&self) -> u32 {
        self.counts.iter().copied().max().unwrap_or(0)
    }
}

/// The spreads the charts show as histograms: (title, unit, the whole
/// campaign's values).
pub fn spreads(all: &Accumulator) -> [(&'static str, &'static str, &[f64]); 3] {
    [
        ("loss error |f̂ − f| of the identified faults", "", &all.loss_errors),
        ("detection delay after the fault's onset", "s", &all.detection_delays_s),
        ("touchdown speed after the fault", "m/s", &all.touchdown_speeds_mps),
    ]
}

/// One spread's histograms per value of one axis, all in the bins of the
/// whole campaign's histogram: the bars of two values compare, and for each
/// bin the counts of an axis' values add up to the campaign's.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisHistograms {
    /// The axis' path.
    pub axis: String,
    /// Each value (or bin) of the axis with cases: its label and histogram, in the axis' order.
    pub groups: Vec<(String, Histogram)>,
}

impl AxisHistograms {
    /// Spread `spread` (an index of [`spreads`]) per value of axis `axis`
    /// (an index of the campaign's axes); `None` for an axis or spread that
    /// does not exist, or before the campaign has a value of the spread.
    pub fn of(aggregate: &Aggregate, spread: usize, axis: usize) -> Option<AxisHistograms> {
        let whole = Histogram::of(spreads(&aggregate.all).get(spread)?.2)?;
        let axis = aggregate.axes.get(axis)?;
        let groups = axis
            .groups
            .iter()
            .map(|g| (g.label.clone(), Histogram::binned(spreads(&g.figures)[spread].2, whole.low, whole.high)))
            .collect();
        Some(AxisHistograms { axis: axis.path.clone(), groups })
    }

    /// The tallest bar of any value's histogram.
    pub fn most(&self) -> u32 {
        self.groups.iter().map(|(_, h)| h.most()).max().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_histogram_puts_the_largest_value_in_the_last_bin() {
        assert_eq!(Histogram::of(&[]), None);
        let h = Histogram::of(&[0.0, 1.0, 2.0, 10.0]).expect("values");
        assert_eq!((h.low, h.high, h.values, h.most()), (0.0, 10.0, 4, 1));
        assert_eq!((h.counts[0], h.counts[2], h.counts[4], h.counts[HISTOGRAM_BINS - 1]), (1, 1, 1, 1));
        let same = Histogram::of(&[3.0, 3.0]).expect("values");
        assert_eq!(same.counts[0], 2);
    }

    #[test]
    fn each_axis_values_histograms_add_up_to_the_campaigns() {
        let aggregate = crate::aggregate::test_support::made_up_aggregate();
        let whole = Histogram::of(&aggregate.all.loss_errors).expect("loss errors");
        assert!(whole.counts.iter().filter(|&&c| c > 0).count() > 1, "the made-up errors spread over bins");
        for (axis, labels) in [(0, ["4", "1", "2"].as_slice()), (1, ["0.3", "0.1"].as_slice())] {
            let per_value = AxisHistograms::of(&aggregate, 0, axis).expect("histograms");
            assert_eq!(per_value.axis, aggregate.axes[axis].path);
            assert_eq!(per_value.groups.iter().map(|(label, _)| label.as_str()).collect::<Vec<_>>(), labels);
            for bin in 0..HISTOGRAM_BINS {
                let sum: u32 = per_value.groups.iter().map(|(_, h)| h.counts[bin]).sum();
                assert_eq!(sum, whole.counts[bin], "axis {axis}, bin {bin}");
            }
            for (label, histogram) in &per_value.groups {
                assert_eq!((histogram.low, histogram.high), (whole.low, whole.high), "{label}: the campaign's bins");
            }
            assert!(per_value.most() <= whole.most());
        }
        // Each value has its own spread: the histograms are not the campaign's copied.
        let by_rotor = AxisHistograms::of(&aggregate, 0, 0).expect("histograms");
        assert_ne!(by_rotor.groups[0].1.counts, by_rotor.groups[1].1.counts);
        assert_eq!(AxisHistograms::of(&aggregate, 0, 2), None, "no third axis");
        assert_eq!(AxisHistograms::of(&aggregate, 3, 0), None, "no fourth spread");
        assert_eq!(AxisHistograms::of(&aggregate, 2, 0), None, "no touchdowns yet");
    }
}
