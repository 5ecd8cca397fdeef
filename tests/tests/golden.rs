//! Golden traces: the CSV and summary of selected presets, compared byte
//! for byte with the files committed under tests/golden/. Any change in the
//! model or the flight code shows up as a diff there; `cargo xtask golden`
//! regenerates them.

use quadftc_sim::{PRESETS, preset, run, to_csv};
use quadftc_tests::check_golden;

/// Open-loop presets pinned at every record: a fault signature, a ramped
/// fault, a take-off from the ground and a touchdown.
const GOLDEN_PRESETS: &[&str] = &["open-loop-rotor2-loss", "open-loop-ramped-loss", "takeoff", "touchdown"];

/// The paper presets' CSVs keep every tenth record (10 Hz): the full 100 Hz
/// traces would be megabytes each, and a change anywhere in the flight code
/// moves the decimated rows as surely. Their summaries are kept whole.
const PAPER_DECIMATION: usize = 10;

fn summary_json(summary: &quadftc_sim::Summary) -> String {
    serde_json::to_string_pretty(summary).expect("summary JSON") + "\n"
}

#[test]
fn golden_traces_are_unchanged() {
    for name in GOLDEN_PRESETS {
        let output = run(&preset(name).expect("preset")).expect("run");
        check_golden(&format!("{name}.csv"), &to_csv(&output.records));
        check_golden(&format!("{name}.summary.json"), &summary_json(&output.summary));
    }
}

#[test]
fn paper_preset_traces_are_unchanged() {
    let paper: Vec<&str> = PRESETS.iter().map(|p| p.name).filter(|n| n.starts_with("paper-")).collect();
    assert!(paper.len() >= 11, "paper presets: {paper:?}");
    for name in paper {
        let output = run(&preset(name).expect("preset")).expect("run");
        let decimated: Vec<_> = output.records.iter().step_by(PAPER_DECIMATION).copied().collect();
        check_golden(&format!("{name}.csv"), &to_csv(&decimated));
        check_golden(&format!("{name}.summary.json"), &summary_json(&output.summary));
    }
}
