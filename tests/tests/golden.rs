//! Golden traces: the CSV and summary of selected presets, compared byte
//! for byte with the files committed under tests/golden/. Any change in the
//! model shows up as a diff there; `cargo xtask golden` regenerates them.

use quadftc_sim::{preset, run, to_csv};
use quadftc_tests::check_golden;

/// Presets whose runs are pinned: a fault signature, a ramped fault, a
/// take-off from the ground and a touchdown.
const GOLDEN_PRESETS: &[&str] = &["open-loop-rotor2-loss", "open-loop-ramped-loss", "takeoff", "touchdown"];

#[test]
fn golden_traces_are_unchanged() {
    for name in GOLDEN_PRESETS {
        let output = run(&preset(name).expect("preset")).expect("run");
        check_golden(&format!("{name}.csv"), &to_csv(&output.records));
        let summary = serde_json::to_string_pretty(&output.summary).expect("summary JSON") + "\n";
        check_golden(&format!("{name}.summary.json"), &summary);
    }
}
