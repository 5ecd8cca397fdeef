//! `cargo xtask bench`: runs the plant benchmark of quadftc-sim.

use anyhow::Result;

use crate::cmd::{cargo, run};

/// `cargo bench -p quadftc-sim --bench plant`, with `extra` passed to the benchmark
/// harness after `--` (e.g. `--save-baseline main`).
pub fn bench(extra: &[String]) -> Result<()> {
    let mut cmd = cargo();
    cmd.args(["bench", "-p", "quadftc-sim", "--bench", "plant"]);
    if !extra.is_empty() {
        cmd.arg("--").args(extra);
    }
    run(&mut cmd)
}
