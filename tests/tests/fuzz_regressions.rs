//! Replays the fuzz targets' seed corpora and committed findings
//! (crates/quadftc-fuzz/seeds, crates/quadftc-fuzz/regressions) through the
//! checks the targets run (quadftc_tests::fuzz), in the ordinary test build:
//! a fixed finding stays fixed without libFuzzer or a nightly flag.

use std::path::{Path, PathBuf};

use quadftc_tests::fuzz::{check_json, check_link, check_simulation, check_toml};

/// A target's check, taking the input's bytes.
type Check = fn(&[u8]);

/// Each target and its check.
const TARGETS: [(&str, Check); 4] = [
    ("scenario_toml", |bytes| as_text(bytes, check_toml)),
    ("scenario_json", |bytes| as_text(bytes, check_json)),
    ("share_link", |bytes| as_text(bytes, check_link)),
    ("simulation", check_simulation),
];

/// Runs a text check on UTF-8 input, as the targets do (other input is skipped there too).
fn as_text(bytes: &[u8], check: fn(&str)) {
    if let Ok(text) = std::str::from_utf8(bytes) {
        check(text);
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf()
}

/// The files in `dir`, sorted; none when it does not exist.
fn inputs(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|entries| entries.map(|e| e.expect("entry").path()).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    files.sort();
    files
}

#[test]
fn seeds_and_committed_findings_pass_every_check() {
    let fuzz_dir = root().join("crates/quadftc-fuzz");
    for (target, check) in TARGETS {
        let seeds = match target {
            "scenario_toml" => root().join("crates/quadftc-sim/presets"),
            _ => fuzz_dir.join("seeds").join(target),
        };
        let seeds = inputs(&seeds);
        assert!(!seeds.is_empty(), "{target} has no seeds");
        for input in seeds.iter().chain(&inputs(&fuzz_dir.join("regressions").join(target))) {
            let bytes = std::fs::read(input).expect("read input");
            let outcome = std::panic::catch_unwind(|| check(&bytes));
            assert!(outcome.is_ok(), "{target}: {} fails its check", input.display());
        }
    }
}
