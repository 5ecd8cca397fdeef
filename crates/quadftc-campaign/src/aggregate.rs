//! The aggregate of a campaign's rows: for every value of every axis (a
//! continuous axis in ten equal bins) and for the whole campaign, the rates
//! and spreads a fault-detection study reports. Rows are pushed one at a
//! time, so the page can fill the same table in as its cases finish; the
//! groups are kept in the axis' order (its values, or its bins), so the
//! table is the same whatever order the rows come in.

use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;

use alloc::collections::BTreeMap;

use crate::campaign::Campaign;
use crate::row::{Cell, ColumnSpec, TRUTH_COLUMNS};

/// Bins of a continuous axis.
pub const BINS: usize = 10;

/// The percentiles reported of each spread (nearest rank), with 100 the worst case.
pub const PERCENTILES: [f64; 3] = [50.0, 90.0, 100.0];

/// The aggregate's columns, in its CSV order.
pub const AGGREGATE_COLUMNS: &[&str] = &[
    "axis",
    "value",
    "cases",
    "faulty_cases",
    "detection_rate",
    "identification_rate",
    "false_alarm_rate",
    "loss_error_p50",
    "loss_error_p90",
    "loss_error_max",
    "detection_delay_s_p50",
    "detection_delay_s_p90",
    "detection_delay_s_max",
    "crash_rate",
    "landed_rate",
    "safe_crash_rate",
    "touchdown_speed_mps_p50",
    "touchdown_speed_mps_p90",
    "touchdown_speed_mps_max",
];

/// What is collected for one group of cases.
#[derive(Clone, Debug, Default)]
pub struct Accumulator {
    /// Cases.
    pub cases: u64,
    /// Cases flying a fault.
    pub faulty: u64,
    /// Faulty cases whose fault was detected.
    pub detected: u64,
    /// Faulty cases whose faulty rotor was identified.
    pub identified: u64,
    /// Healthy cases.
    pub healthy: u64,
    /// Healthy cases that raised a detection.
    pub false_alarms: u64,
    /// Crashed runs.
    pub crashed: u64,
    /// Runs that landed on their chosen site.
    pub landed: u64,
    /// Runs that decided on the safe crash.
    pub safe_crashes: u64,
    /// |f̂ - f| of each identified fault.
    pub loss_errors: Vec<f64>,
    /// Time from onset to detection of each detected fault `[s]`.
    pub detection_delays_s: Vec<f64>,
    /// Speed at the first touchdown after the fault `[m/s]`.
    pub touchdown_speeds_mps: Vec<f64>,
}

impl Accumulator {
    /// Identified faults over faulty cases.
    pub fn identification_rate(&self) -> Option<f64> {
        ratio(self.identified, self.faulty)
    }

    /// Detected faults over faulty cases.
    pub fn detection_rate(&self) -> Option<f64> {
        ratio(self.detected, self.faulty)
    }

    /// The figure of the aggregate column `name` (`identification_rate`,
    /// `loss_error_p90`, ...), `None` where no case gives one.
    pub fn figure(&self, name: &str) -> Option<f64> {
        let index = AGGREGATE_COLUMNS.iter().position(|c| *c == name)?.checked_sub(2)?;
        self.clone().cells().get(index).and_then(Cell::as_f64)
    }

    fn push(&mut self, metrics: &Metrics) {
        self.cases += 1;
        self.crashed += u64::from(metrics.crashed);
        self.landed += u64::from(metrics.outcome.as_deref() == Some("landed"));
        self.safe_crashes += u64::from(metrics.outcome.as_deref() == Some("safe_crash"));
        if let Some(speed) = metrics.touchdown_speed_mps {
            self.touchdown_speeds_mps.push(speed);
        }
        match metrics.true_rotor {
            None => {
                self.healthy += 1;
                self.false_alarms += u64::from(metrics.detected);
            }
            Some(rotor) => {
                self.faulty += 1;
                if metrics.detected {
                    self.detected += 1;
                    if let (Some(t), Some(at)) = (metrics.detection_time_s, metrics.fault_at_s) {
                        self.detection_delays_s.push(t - at);
                    }
                }
                if metrics.detected && metrics.rotor == Some(rotor) {
                    self.identified += 1;
                    if let (Some(estimate), Some(truth)) = (metrics.loss, metrics.true_loss) {
                        self.loss_errors.push(libm::fabs(estimate - truth));
                    }
                }
            }
        }
    }

    /// The group's line of the aggregate, in [`AGGREGATE_COLUMNS`] order after axis and value.
    fn cells(&mut self) -> Vec<Cell> {
        let float = |x: Option<f64>| x.map_or(Cell::Null, Cell::Float);
        let mut cells = alloc::vec![Cell::Int(self.cases as i64), Cell::Int(self.faulty as i64)];
        cells.push(float(self.detection_rate()));
        cells.push(float(self.identification_rate()));
        cells.push(float(ratio(self.false_alarms, self.healthy)));
        for spread in [&mut self.loss_errors, &mut self.detection_delays_s] {
            cells.extend(percentiles(spread).map(float));
        }
        cells.push(float(ratio(self.crashed, self.cases)));
        cells.push(float(ratio(self.landed, self.cases)));
        cells.push(float(ratio(self.safe_crashes, self.cases)));
        cells.extend(percentiles(&mut self.touchdown_speeds_mps).map(float));
        cells
    }
}

fn ratio(count: u64, of: u64) -> Option<f64> {
    (of > 0).then(|| count as f64 / of as f64)
}

/// [`PERCENTILES`] of `values` by nearest rank (sorts them).
pub fn percentiles(values: &mut [f64]) -> [Option<f64>; 3] {
    values.sort_by(f64::total_cmp);
    PERCENTILES.map(|p| {
        let n = values.len();
        (n > 0).then(|| values[((libm::ceil(p / 100.0 * n as f64) as usize).max(1) - 1).min(n - 1)])
    })
}

/// The fields of one row the aggregate reads.
struct Metrics {
    true_rotor: Option<i64>,
    true_loss: Option<f64>,
    fault_at_s: Option<f64>,
    detected: bool,
    rotor: Option<i64>,
    loss: Option<f64>,
    detection_time_s: Option<f64>,
    crashed: bool,
    outcome: Option<String>,
    touchdown_speed_mps: Option<f64>,
}

/// Column positions of the fields [`Metrics`] reads.
#[derive(Clone, Debug)]
struct MetricColumns {
    true_rotor: Option<usize>,
    true_loss: Option<usize>,
    fault_at_s: Option<usize>,
    detected: Option<usize>,
    rotor: Option<usize>,
    loss: Option<usize>,
    detection_time_s: Option<usize>,
    crashed: Option<usize>,
    outcome: Option<usize>,
    touchdown_speed_mps: Option<usize>,
}

impl MetricColumns {
    fn new(columns: &[ColumnSpec]) -> Self {
        let at = |name: &str| columns.iter().position(|c| c.name == name);
        MetricColumns {
            true_rotor: at(TRUTH_COLUMNS[0]),
            true_loss: at(TRUTH_COLUMNS[1]),
            fault_at_s: at(TRUTH_COLUMNS[2]),
            detected: at("fdi.detected"),
            rotor: at("fdi.rotor"),
            loss: at("fdi.loss"),
            detection_time_s: at("fdi.time_s"),
            crashed: at("crashed"),
            outcome: at("landing.outcome"),
            touchdown_speed_mps: at("landing.touchdown_speed_mps"),
        }
    }

    fn read(&self, cells: &[Cell]) -> Metrics {
        let cell = |i: Option<usize>| i.and_then(|i| cells.get(i)).unwrap_or(&Cell::Null);
        let number = |i| cell(i).as_f64();
        let int = |i| number(i).map(|x| x as i64);
        let flag = |i| matches!(cell(i), Cell::Bool(true));
        Metrics {
            true_rotor: int(self.true_rotor),
            true_loss: number(self.true_loss),
            fault_at_s: number(self.fault_at_s),
            detected: flag(self.detected),
            rotor: int(self.rotor),
            loss: number(self.loss),
            detection_time_s: number(self.detection_time_s),
            crashed: flag(self.crashed),
            outcome: match cell(self.outcome) {
                Cell::Text(text) => Some(text.clone()),
                _ => None,
            },
            touchdown_speed_mps: number(self.touchdown_speed_mps),
        }
    }
}

/// How one axis groups its cases.
#[derive(Clone, Debug)]
enum Grouping {
    /// One group per value of the axis' list: the labels of its values, in order.
    Values(Vec<String>),
    /// [`BINS`] equal bins over the axis' interval.
    Bins { min: f64, max: f64 },
}

/// The cases of one group.
#[derive(Clone, Debug)]
pub struct Group {
    /// Its place along the axis (the value's index, or the bin's).
    pub index: usize,
    /// The value (or bin) as text.
    pub label: String,
    /// The lowest case id in it: the case a click on it opens.
    pub first_case: u64,
    /// Its figures.
    pub figures: Accumulator,
}

/// Adds a row to the group at `index` of `groups` (kept sorted by index), creating it.
fn push_group(groups: &mut Vec<Group>, index: usize, label: impl FnOnce() -> String, case: u64, metrics: &Metrics) {
    let at = match groups.binary_search_by_key(&index, |g| g.index) {
        Ok(at) => at,
        Err(at) => {
            let group = Group { index, label: label(), first_case: case, figures: Accumulator::default() };
            groups.insert(at, group);
            at
        }
    };
    let group = &mut groups[at];
    group.first_case = group.first_case.min(case);
    group.figures.push(metrics);
}

/// One axis' groups.
#[derive(Clone, Debug)]
pub struct AxisGroups {
    /// The axis' path.
    pub path: String,
    /// Its column in the rows.
    column: usize,
    grouping: Grouping,
    /// The groups with at least one case, in the axis' order.
    pub groups: Vec<Group>,
}

impl AxisGroups {
    /// The group index and label of a row's cell of this axis.
    fn place(&self, cell: &Cell) -> (usize, String) {
        match &self.grouping {
            Grouping::Values(labels) => {
                let mut text = String::new();
                cell.push_csv(&mut text);
                // Every value of a case is one of the axis' values.
                let index = labels.iter().position(|l| *l == text).unwrap_or(labels.len());
                (index, text)
            }
            Grouping::Bins { min, max } => {
                let x = cell.as_f64().unwrap_or(*min);
                let width = (max - min) / BINS as f64;
                let bin = (libm::floor((x - min) / width).max(0.0) as usize).min(BINS - 1);
                let low = min + bin as f64 * width;
                (bin, format!("[{}, {})", low, low + width))
            }
        }
    }
}

/// The cases of one pair of groups of the first two axes.
#[derive(Clone, Debug)]
pub struct Pair {
    /// The first axis' group index.
    pub row: usize,
    /// The second axis' group index.
    pub column: usize,
    /// The lowest case id in it.
    pub first_case: u64,
    /// Its figures.
    pub figures: Accumulator,
}

/// The aggregate being filled in.
#[derive(Clone, Debug)]
pub struct Aggregate {
    metrics: MetricColumns,
    /// The whole campaign.
    pub all: Accumulator,
    /// Each axis' groups.
    pub axes: Vec<AxisGroups>,
    /// The first two axes' groups together, by (row, column) index.
    pub pairs: BTreeMap<(usize, usize), Pair>,
}

impl Aggregate {
    /// An empty aggregate of a campaign whose rows have `columns`.
    pub fn new(campaign: &Campaign, columns: &[ColumnSpec]) -> Aggregate {
        let axes = campaign
            .axes()
            .iter()
            .map(|axis| {
                let column = columns.iter().position(|c| c.name == axis.path()).unwrap_or(0);
                let kind = columns.get(column).map_or(crate::row::Kind::Text, |c| c.kind);
                let grouping = match (axis.discrete_values(), axis.bounds()) {
                    (Some(values), _) => Grouping::Values(
                        values
                            .iter()
                            .map(|v| {
                                let mut text = String::new();
                                Cell::from_json(v, kind).push_csv(&mut text);
                                text
                            })
                            .collect(),
                    ),
                    (None, Some((min, max))) => Grouping::Bins { min, max },
                    (None, None) => Grouping::Values(Vec::new()),
                };
                AxisGroups { path: axis.path().to_string(), column, grouping, groups: Vec::new() }
            })
            .collect();
        Aggregate { metrics: MetricColumns::new(columns), all: Accumulator::default(), axes, pairs: BTreeMap::new() }
    }

    /// Adds one case's row.
    pub fn push(&mut self, cells: &[Cell]) {
        let metrics = self.metrics.read(cells);
        let case = cells.first().and_then(Cell::as_f64).map_or(0, |k| k as u64);
        self.all.push(&metrics);
        let mut places = Vec::with_capacity(self.axes.len());
        for axis in &mut self.axes {
            let (index, label) = axis.place(cells.get(axis.column).unwrap_or(&Cell::Null));
            push_group(&mut axis.groups, index, || label, case, &metrics);
            places.push(index);
        }
        if let [row, column, ..] = *places.as_slice() {
            let pair = self.pairs.entry((row, column)).or_insert_with(|| Pair {
                row,
                column,
                first_case: case,
                figures: Accumulator::default(),
            });
            pair.first_case = pair.first_case.min(case);
            pair.figures.push(&metrics);
        }
    }

    /// The aggregate's lines: the whole campaign (axis `all`), then each
    /// axis' groups; each line in [`AGGREGATE_COLUMNS`] order.
    pub fn lines(&self) -> Vec<Vec<Cell>> {
        let mut lines = Vec::new();
        let mut line = |axis: &str, value: &str, acc: &Accumulator| {
            let mut cells = alloc::vec![Cell::Text(axis.to_string()), Cell::Text(value.to_string())];
            cells.extend(acc.clone().cells());
            lines.push(cells);
        };
        line("all", "", &self.all);
        for axis in &self.axes {
            for group in &axis.groups {
                line(&axis.path, &group.label, &group.figures);
            }
        }
        lines
    }

    /// The aggregate as CSV text, its header first.
    pub fn csv(&self) -> String {
        let header: Vec<Cell> = AGGREGATE_COLUMNS.iter().map(|c| Cell::Text(c.to_string())).collect();
        let mut text = crate::row::csv_line(&header);
        for line in self.lines() {
            text.push_str(&crate::row::csv_line(&line));
        }
        text
    }
}

/// A campaign and made-up rows of it, for the tests of what is worked out of an aggregate.
#[cfg(test)]
pub(crate) mod test_support {
    use super::*;
    use crate::campaign::CampaignFile;

    /// Rotors 4, 1, 2 × losses 0.3, 0.1 × 3 seeds, and one made-up row per
    /// case (no flight): every other case detected, with a loss error
    /// growing with its id.
    pub fn made_up_rows() -> (Campaign, Vec<ColumnSpec>, Vec<Vec<Cell>>) {
        let text = "base = { preset = \"paper-table2\" }\nseeds = 3\n\
                    [[axes]]\npath = \"faults[0].rotor\"\nvalues = [4, 1, 2]\n\
                    [[axes]]\npath = \"faults[0].loss\"\nvalues = [0.3, 0.1]\n";
        let base = quadftc_sim::preset("paper-table2").expect("preset");
        let campaign = Campaign::new(CampaignFile::from_toml_str(text).expect("file"), &base).expect("campaign");
        let columns = crate::row::columns(&campaign).expect("columns");
        let at = |name: &str| columns.iter().position(|c| c.name == name).expect(name);
        let rows: Vec<Vec<Cell>> = (0..campaign.case_count())
            .map(|k| {
                let mut cells = vec![Cell::Null; columns.len()];
                let values = campaign.axis_values(k);
                let (rotor, loss) = (values[0].as_i64().expect("rotor"), values[1].as_f64().expect("loss"));
                cells[0] = Cell::Int(k as i64);
                cells[at("faults[0].rotor")] = Cell::Int(rotor);
                cells[at("faults[0].loss")] = Cell::Float(loss);
                cells[at("true_rotor")] = Cell::Int(rotor);
                cells[at("true_loss")] = Cell::Float(loss);
                cells[at("fault_at_s")] = Cell::Float(5.0);
                cells[at("fdi.detected")] = Cell::Bool(k % 2 == 0);
                cells[at("fdi.rotor")] = Cell::Int(rotor);
                cells[at("fdi.loss")] = Cell::Float(loss + 0.001 * k as f64);
                cells[at("fdi.time_s")] = Cell::Float(5.01);
                assert!(cells.iter().zip(&columns).all(|(c, col)| c.fits(col.kind)));
                cells
            })
            .collect();
        (campaign, columns, rows)
    }

    /// The aggregate of [`made_up_rows`].
    pub fn made_up_aggregate() -> Aggregate {
        let (campaign, columns, rows) = made_up_rows();
        let mut aggregate = Aggregate::new(&campaign, &columns);
        rows.iter().for_each(|cells| aggregate.push(cells));
        aggregate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_aggregate_is_the_same_whatever_order_the_rows_come_in() {
        let (campaign, columns, rows) = test_support::made_up_rows();
        let aggregate_of = |order: &mut dyn Iterator<Item = &Vec<Cell>>| {
            let mut aggregate = Aggregate::new(&campaign, &columns);
            order.for_each(|cells| aggregate.push(cells));
            aggregate
        };
        let forward = aggregate_of(&mut rows.iter());
        let backward = aggregate_of(&mut rows.iter().rev());
        let shuffled = aggregate_of(&mut rows.iter().skip(5).chain(rows.iter().take(5)));
        assert_eq!(forward.csv(), backward.csv());
        assert_eq!(forward.csv(), shuffled.csv());
        // The groups in the axis' order, not the rows': rotor 4 first, as written.
        let rotors: Vec<&str> = forward.axes[0].groups.iter().map(|g| g.label.as_str()).collect();
        assert_eq!(rotors, ["4", "1", "2"]);
        assert_eq!(backward.pairs.values().map(|p| p.first_case).collect::<Vec<_>>(), [0, 3, 6, 9, 12, 15]);
    }

    #[test]
    fn percentiles_are_nearest_rank_with_the_worst_case_last() {
        let cases: &[(&[f64], [Option<f64>; 3])] = &[
            (&[], [None, None, None]),
            (&[3.0], [Some(3.0), Some(3.0), Some(3.0)]),
            (&[4.0, 1.0, 3.0, 2.0], [Some(2.0), Some(4.0), Some(4.0)]),
            (&[10.0, 9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0], [Some(5.0), Some(9.0), Some(10.0)]),
        ];
        for (values, expected) in cases {
            let mut values = values.to_vec();
            assert_eq!(percentiles(&mut values), *expected, "{values:?}");
        }
    }
}
