//! `cargo xtask bench`: runs the benchmarks of quadftc-sim, the plant and the whole closed loop.

use anyhow::Result;

use crate::cmd::{cargo, run};

/// The criterion benchmarks of quadftc-sim: the plant alone (`benches/plant.rs`) and the closed loop with the flight
/// code (`benches/closed_loop.rs`, which ends with its real-time factor line). Cargo runs them in name order.
const BENCHES: [&str; 2] = ["plant", "closed_loop"];

/// `cargo bench -p quadftc-sim --bench plant --bench closed_loop`, with `extra` passed to each benchmark harness
/// after `--` (e.g. `--save-baseline main`).
pub fn bench(extra: &[String]) -> Result<()> {
    let mut cmd = cargo();
    cmd.args(["bench", "-p", "quadftc-sim"]);
    for name in BENCHES {
        cmd.args(["--bench", name]);
    }
    if !extra.is_empty() {
        cmd.arg("--").args(extra);
    }
    run(&mut cmd)
}
