//! The command line's speed benchmarks, whole process as a user runs it:
//! `quadftc run --summary` and `--out run.csv` of paper-fig6 flown for 60 s
//! (real-time factors), `quadftc sweep` on one and on two threads (plant
//! steps per second), and the peak memory of campaigns of 10,000 and
//! 100,000 cases (rows are streamed out, so it must not grow).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

use crate::cmd::{cargo, run};

/// Where the benchmark's scenario, campaigns and results go.
const DIR: &str = "target/cli-bench";

/// Runs of each single-run measurement; the median is reported with the best.
const REPEATS: usize = 11;

/// Simulated time of the single runs and of each campaign case `[s]`.
const FLIGHT_S: f64 = 60.0;

/// Plant steps of one 60 s case (1 kHz plant).
const PLANT_STEPS_PER_CASE: f64 = 60_000.0;

/// Builds the release binary, then prints every figure.
pub fn bench() -> Result<()> {
    run(cargo().args(["build", "--release", "-p", "quadftc-cli"]))?;
    let quadftc = PathBuf::from("target/release/quadftc");
    let dir = Path::new(DIR);
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {DIR}"))?;
    let scenario = dir.join("paper-fig6-60s.toml");
    let preset = Command::new(&quadftc).args(["presets", "--show", "paper-fig6"]).output()?;
    let text = String::from_utf8(preset.stdout)?;
    let sixty = text
        .lines()
        .map(|l| if l.starts_with("duration_s") { format!("duration_s = {FLIGHT_S:.1}") } else { l.to_string() });
    std::fs::write(&scenario, sixty.collect::<Vec<_>>().join("\n") + "\n")?;
    let csv = dir.join("run.csv");
    for (what, extra) in [("--summary", vec!["--summary"]), ("--out run.csv", vec!["--out", path(&csv)])] {
        let times = (0..REPEATS)
            .map(|_| timed(Command::new(&quadftc).arg("run").arg(&scenario).args(&extra)).map(|(t, _)| t))
            .collect::<Result<Vec<_>>>()?;
        let (median, best) = median_and_best(times);
        println!(
            "bench: quadftc run paper-fig6 60 s {what}: median {:.1} ms ({:.0}x real time), best {:.1} ms ({:.0}x)",
            median * 1e3,
            FLIGHT_S / median,
            best * 1e3,
            FLIGHT_S / best
        );
    }
    let mut per_thread = Vec::new();
    for threads in [1u64, 2] {
        let cases = 16 * threads;
        let campaign = write_campaign(dir, &format!("throughput-{threads}"), "paper-fig6-60s.toml", cases)?;
        let out = dir.join(format!("throughput-{threads}.results"));
        let _ = std::fs::remove_dir_all(&out);
        let (seconds, _) = timed(
            Command::new(&quadftc)
                .arg("sweep")
                .arg(&campaign)
                .args(["--jobs", &threads.to_string(), "--out"])
                .arg(&out),
        )?;
        let rate = cases as f64 * PLANT_STEPS_PER_CASE / seconds;
        per_thread.push(rate);
        println!(
            "bench: quadftc sweep, {cases} cases of paper-fig6 60 s on {threads} thread(s): {seconds:.2} s, {:.2} M plant steps/s ({:.2} M/s per thread)",
            rate / 1e6,
            rate / 1e6 / threads as f64
        );
    }
    println!("bench: quadftc sweep two threads over one: {:.2}x", per_thread[1] / per_thread[0]);
    let hover = dir.join("hover-short.toml");
    let preset = Command::new(&quadftc).args(["presets", "--show", "hover"]).output()?;
    let text = String::from_utf8(preset.stdout)?;
    let short =
        text.lines().map(|l| if l.starts_with("duration_s") { "duration_s = 0.05".to_string() } else { l.to_string() });
    std::fs::write(&hover, short.collect::<Vec<_>>().join("\n") + "\n")?;
    for cases in [10_000u64, 100_000] {
        let campaign = write_campaign(dir, &format!("memory-{cases}"), "hover-short.toml", cases)?;
        let out = dir.join(format!("memory-{cases}.results"));
        let _ = std::fs::remove_dir_all(&out);
        let (seconds, peak_kib) = timed(Command::new(&quadftc).arg("sweep").arg(&campaign).arg("--out").arg(&out))?;
        let peak =
            peak_kib.map_or_else(|| "unknown (no /proc)".to_string(), |k| format!("{:.1} MiB", k as f64 / 1024.0));
        println!("bench: quadftc sweep, {cases} cases of hover 0.05 s: {seconds:.1} s, peak resident memory {peak}");
    }
    Ok(())
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap_or(".")
}

/// A campaign of `cases` seeds of a base scenario file beside it.
fn write_campaign(dir: &Path, name: &str, base: &str, cases: u64) -> Result<PathBuf> {
    let campaign = dir.join(format!("{name}.toml"));
    std::fs::write(
        &campaign,
        format!("description = \"benchmark\"\nbase = {{ file = \"{base}\" }}\nseeds = {cases}\n"),
    )?;
    Ok(campaign)
}

/// Wall time of a command that must succeed, and its peak resident memory
/// (Linux's VmHWM, read while it runs) `[KiB]`.
fn timed(cmd: &mut Command) -> Result<(f64, Option<u64>)> {
    let start = Instant::now();
    let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::null()).spawn().context("cannot start quadftc")?;
    let status_file = format!("/proc/{}/status", child.id());
    let mut peak = None;
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if let Some(kib) = std::fs::read_to_string(&status_file).ok().as_deref().and_then(vm_hwm_kib) {
            peak = Some(kib);
        }
        std::thread::sleep(Duration::from_micros(200));
    };
    let seconds = start.elapsed().as_secs_f64();
    if !status.success() {
        bail!("quadftc failed ({status})");
    }
    Ok((seconds, peak))
}

/// The `VmHWM:` line of `/proc/PID/status` `[KiB]`.
fn vm_hwm_kib(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn median_and_best(mut times: Vec<f64>) -> (f64, f64) {
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], times[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_is_read_from_vm_hwm() {
        assert_eq!(vm_hwm_kib("Name:\tquadftc\nVmPeak:\t  9000 kB\nVmHWM:\t   7844 kB\n"), Some(7844));
        assert_eq!(vm_hwm_kib("Name:\tquadftc\n"), None);
    }

    #[test]
    fn the_median_is_the_middle_time_and_the_best_the_least() {
        assert_eq!(median_and_best(vec![3.0, 1.0, 2.0, 5.0, 4.0]), (3.0, 1.0));
    }
}
