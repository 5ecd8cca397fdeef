//! `cargo xtask golden`: regenerates the committed golden traces in tests/golden.

use std::process::Command;

use anyhow::Result;

use crate::cmd::{cargo, run};

/// Runs the golden test with `QUADFTC_BLESS=1`, which rewrites the traces instead of
/// comparing against them, then shows which trace files changed.
pub fn golden() -> Result<()> {
    run(cargo().args(["test", "-p", "quadftc-tests", "--test", "golden", "--locked"]).env("QUADFTC_BLESS", "1"))?;
    run(Command::new("git").args(["status", "--short", "tests/golden"]))?;
    println!("review the changes with `git diff tests/golden` before committing them");
    Ok(())
}
