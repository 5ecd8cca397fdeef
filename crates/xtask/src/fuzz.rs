//! `cargo xtask fuzz [--runs N] [--target T]`: runs the cargo-fuzz targets of
//! crates/quadftc-fuzz (libFuzzer) and prints, per target, the inputs run, the
//! time taken and the findings; and the short run of the same that
//! `cargo xtask test` does.
//!
//! cargo-fuzz needs nightly compiler flags (sanitizer coverage); the stable
//! toolchain allows them with `RUSTC_BOOTSTRAP=1`, as the Debian build-std
//! builds do. No sanitizer is used (`--sanitizer none`): the targets are safe
//! Rust, and a finding is a panic or an assertion of the target itself.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::cmd::{cargo, log_path, spawn_logged};

/// The fuzz crate, its own workspace outside the main one.
const FUZZ_DIR: &str = "crates/quadftc-fuzz";

/// Where the fuzz builds, corpora and findings go.
const FUZZ_TARGET_DIR: &str = "target/fuzz";

/// The targets, in the order they run.
pub const TARGETS: [&str; 4] = ["scenario_toml", "scenario_json", "share_link", "simulation"];

/// Inputs per target of `cargo xtask fuzz` without `--runs`.
pub const DEFAULT_RUNS: u64 = 1_000_000;

/// Seconds per target of the short run in `cargo xtask test`.
pub const TEST_SECONDS: u64 = 5;

/// What one target's run did.
#[derive(Debug, PartialEq)]
pub struct Figures {
    /// Inputs libFuzzer ran.
    pub inputs: u64,
    /// Wall time of the run, the build excluded `[s]`.
    pub seconds: f64,
    /// Inputs saved as findings (crashes, timeouts, out-of-memory).
    pub findings: usize,
}

/// The committed seed corpus of a target: the presets' TOML for the TOML
/// reader, the presets' JSON, links and indices (crates/quadftc-fuzz/seeds)
/// for the others.
fn seeds(target: &str) -> PathBuf {
    if target == "scenario_toml" {
        PathBuf::from("crates/quadftc-sim/presets")
    } else {
        Path::new(FUZZ_DIR).join("seeds").join(target)
    }
}

/// `cargo xtask fuzz`: `runs` inputs for each of `targets`; fails on any finding.
pub fn fuzz(runs: u64, targets: &[&str]) -> Result<()> {
    run_all(targets, &[format!("-runs={runs}")])
}

/// The step of `cargo xtask test`: every target for [`TEST_SECONDS`].
pub fn short_run() -> Result<()> {
    run_all(&TARGETS, &[format!("-max_total_time={TEST_SECONDS}")])
}

fn run_all(targets: &[&str], limits: &[String]) -> Result<()> {
    build()?;
    let mut findings = 0;
    for target in targets {
        let figures = run_target(target, limits)?;
        println!(
            "fuzz {target}: {} inputs in {:.1} s ({:.0} per second), {} findings",
            figures.inputs,
            figures.seconds,
            figures.inputs as f64 / figures.seconds.max(1e-9),
            figures.findings
        );
        findings += figures.findings;
    }
    if findings > 0 {
        bail!(
            "{findings} finding(s), saved under {FUZZ_TARGET_DIR}/artifacts/; replay one with \
             `cargo fuzz run --fuzz-dir {FUZZ_DIR} TARGET FILE` and commit it as a regression test in {FUZZ_DIR}/tests"
        );
    }
    Ok(())
}

/// `cargo fuzz` with the flags every call here shares.
fn cargo_fuzz(action: &str) -> std::process::Command {
    let mut cmd = cargo();
    cmd.args(["fuzz", action, "--fuzz-dir", FUZZ_DIR, "--sanitizer", "none", "--target-dir", FUZZ_TARGET_DIR, "-O"]);
    cmd.env("RUSTC_BOOTSTRAP", "1");
    cmd
}

/// Builds every target once, so the runs' times are the fuzzing alone.
fn build() -> Result<()> {
    let log = log_path("fuzz-build.log");
    println!("fuzz: building the targets (log: {})", log.display());
    spawn_logged(&mut cargo_fuzz("build"), &log)?.check()
}

fn run_target(target: &str, limits: &[String]) -> Result<Figures> {
    let corpus = Path::new(FUZZ_TARGET_DIR).join("corpus").join(target);
    let artifacts = Path::new(FUZZ_TARGET_DIR).join("artifacts").join(target);
    for dir in [&corpus, &artifacts] {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let before = count_files(&artifacts)?;
    let mut cmd = cargo_fuzz("run");
    cmd.arg(target).arg(&corpus).arg(seeds(target)).arg("--");
    cmd.args(limits).arg(format!("-artifact_prefix={}/", artifacts.display()));
    let log = log_path(&format!("fuzz-{target}.log"));
    let start = Instant::now();
    let logged = spawn_logged(&mut cmd, &log)?;
    let seconds = start.elapsed().as_secs_f64();
    let findings = count_files(&artifacts)? - before;
    let text = logged.log_text();
    if !logged.success() && findings == 0 {
        // Not a finding: libFuzzer or the build failed.
        logged.check()?;
    }
    let inputs = inputs_run(&text).with_context(|| format!("no libFuzzer status line in {}", log.display()))?;
    Ok(Figures { inputs, seconds, findings })
}

fn count_files(dir: &Path) -> Result<usize> {
    Ok(std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))?.count())
}

/// The inputs run, from libFuzzer's log: its closing `Done N runs in T
/// second(s)`, or after a finding the last status line `#N ...`.
fn inputs_run(log: &str) -> Option<u64> {
    let done = log.lines().rev().find_map(|line| line.strip_prefix("Done ")?.split_whitespace().next()?.parse().ok());
    done.or_else(|| log.lines().rev().find_map(|line| line.strip_prefix('#')?.split_whitespace().next()?.parse().ok()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_come_from_the_done_line_or_the_last_status_line() {
        let done =
            "#1048576\tpulse  cov: 812 ft: 2301 corp: 90/41Kb exec/s: 9532\nDone 1000000 runs in 105 second(s)\n";
        assert_eq!(inputs_run(done), Some(1_000_000));
        let crashed = "#512\tpulse  cov: 10\n#640\tNEW    cov: 12\n==123== ERROR: libFuzzer: deadly signal\n";
        assert_eq!(inputs_run(crashed), Some(640));
        assert_eq!(inputs_run("error: could not compile"), None);
    }

    #[test]
    fn every_target_has_a_seed_corpus_and_a_source() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).ancestors().nth(2).expect("workspace root");
        for target in TARGETS {
            assert!(root.join(seeds(target)).read_dir().is_ok_and(|mut d| d.next().is_some()), "{target}");
            assert!(root.join(FUZZ_DIR).join("fuzz_targets").join(format!("{target}.rs")).is_file(), "{target}");
        }
    }
}
