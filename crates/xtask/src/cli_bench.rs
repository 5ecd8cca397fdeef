//! The command line's speed benchmarks, whole process as a user runs it:
//! `quadftc run --summary` and `--out run.csv` of paper-fig6 flown for 60 s
//! (real-time factors), `--out` again with `--no-fsync` (the difference of
//! the two wall-clock medians is the flush to disk before the rename; the
//! CPU time barely moves), `quadftc sweep` on one and on two threads (plant
//! steps per second), and the peak memory of campaigns of 10,000 and
//! 100,000 cases (rows are streamed out, so it must not grow). Beside each
//! wall-clock figure it prints the CPU time (user + system, which other
//! work on the machine disturbs far less), and for the single runs the
//! instructions they execute under callgrind (load-independent): the
//! figures to compare on a shared machine. The wall-clock targets are for
//! a quiet one.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use nix::sys::resource::{UsageWho, getrusage};
use nix::sys::time::TimeValLike;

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
    let mut wall_medians = Vec::new();
    for (what, extra) in [
        ("--summary", vec!["--summary"]),
        ("--out run.csv", vec!["--out", path(&csv)]),
        ("--out run.csv --no-fsync", vec!["--out", path(&csv), "--no-fsync"]),
    ] {
        let runs = (0..REPEATS)
            .map(|_| timed(Command::new(&quadftc).arg("run").arg(&scenario).args(&extra), Memory::NotSampled))
            .collect::<Result<Vec<_>>>()?;
        let cpu_s = runs.iter().map(|r| r.cpu_s).sum::<f64>() / REPEATS as f64;
        let (cpu_median, _) = median_and_best(runs.iter().map(|r| r.cpu_s).collect());
        let (median, best) = median_and_best(runs.iter().map(|r| r.wall_s).collect());
        wall_medians.push(median);
        println!(
            "bench: quadftc run paper-fig6 60 s {what}: median {:.1} ms ({:.0}x real time), best {:.1} ms ({:.0}x); CPU median {:.1} ms a run ({:.0}x), mean {:.1} ms ({:.0}x), of {REPEATS}",
            median * 1e3,
            FLIGHT_S / median,
            best * 1e3,
            FLIGHT_S / best,
            cpu_median * 1e3,
            FLIGHT_S / cpu_median,
            cpu_s * 1e3,
            FLIGHT_S / cpu_s
        );
        if extra.contains(&"--no-fsync") {
            // The same instructions as `--out`: the flush is the kernel's and the disk's.
            println!(
                "bench: the flush to disk of --out (wall-clock median with it less without): {:.1} ms",
                (wall_medians[1] - wall_medians[2]) * 1e3
            );
            continue;
        }
        let args = [path(&scenario)].into_iter().chain(extra.iter().copied());
        match instructions(&quadftc, std::iter::once("run").chain(args)) {
            Some(count) => println!(
                "bench: quadftc run paper-fig6 60 s {what}: {:.1} M instructions (callgrind)",
                count as f64 / 1e6
            ),
            None => println!("bench: quadftc run paper-fig6 60 s {what}: instructions unknown (no valgrind)"),
        }
    }
    let mut per_thread = Vec::new();
    for threads in [1u64, 2] {
        let cases = 16 * threads;
        let campaign = write_campaign(dir, &format!("throughput-{threads}"), "paper-fig6-60s.toml", cases)?;
        let out = dir.join(format!("throughput-{threads}.results"));
        let _ = std::fs::remove_dir_all(&out);
        let sweep = timed(
            Command::new(&quadftc)
                .arg("sweep")
                .arg(&campaign)
                .args(["--jobs", &threads.to_string(), "--out"])
                .arg(&out),
            Memory::NotSampled,
        )?;
        let (seconds, steps) = (sweep.wall_s, cases as f64 * PLANT_STEPS_PER_CASE);
        let rate = steps / seconds;
        per_thread.push(rate);
        println!(
            "bench: quadftc sweep, {cases} cases of paper-fig6 60 s on {threads} thread(s): {seconds:.2} s, {:.2} M plant steps/s ({:.2} M/s per thread); CPU {:.2} s, {:.2} M plant steps per CPU second",
            rate / 1e6,
            rate / 1e6 / threads as f64,
            sweep.cpu_s,
            steps / sweep.cpu_s / 1e6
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
        let sweep = timed(Command::new(&quadftc).arg("sweep").arg(&campaign).arg("--out").arg(&out), Memory::Sampled)?;
        let (seconds, peak_kib) = (sweep.wall_s, sweep.peak_kib);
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

/// What one command took.
struct Timed {
    /// Wall time `[s]`.
    wall_s: f64,
    /// User and system CPU time `[s]`, to the microsecond.
    cpu_s: f64,
    /// Peak resident memory (Linux's VmHWM, read while it runs) `[KiB]`.
    peak_kib: Option<u64>,
}

/// The CPU time of this process's waited-for children so far `[s]`:
/// `getrusage(RUSAGE_CHILDREN)`'s user and system time, to the microsecond
/// (`/proc/self/stat`'s cutime counts 10 ms ticks: a mean of 11 runs of
/// some 20 ms each was good to ±1 ms, 5 %, and a median not at all); 0 if
/// the call fails.
fn children_cpu_s() -> f64 {
    getrusage(UsageWho::RUSAGE_CHILDREN).map_or(0.0, |usage| {
        (usage.user_time().num_microseconds() + usage.system_time().num_microseconds()) as f64 / 1e6
    })
}

/// The instructions `program args` executes under callgrind, from its
/// `Collected` line; `None` without valgrind.
fn instructions<'a>(program: &Path, args: impl Iterator<Item = &'a str>) -> Option<u64> {
    let output = Command::new("valgrind")
        .args(["--tool=callgrind", "--callgrind-out-file=/dev/null"])
        .arg(program)
        .args(args)
        .stdout(Stdio::null())
        .output()
        .ok()?;
    collected(&String::from_utf8_lossy(&output.stderr))
}

/// The count of callgrind's `==PID== Collected : N` line.
fn collected(stderr: &str) -> Option<u64> {
    let line = stderr.lines().find(|l| l.contains("Collected :"))?;
    line.rsplit(':').next()?.trim().parse().ok()
}

/// Whether [`timed`] samples the command's memory while it runs.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Memory {
    /// Read its peak resident memory every 200 µs: the memory campaigns'.
    Sampled,
    /// Only wait for it: the timed runs'. Reading `/proc/PID/status` this
    /// often keeps the other core busy and takes the process's memory lock
    /// while it is being timed.
    NotSampled,
}

/// Runs a command that must succeed: its wall and CPU time and, when
/// sampled, its peak memory.
fn timed(cmd: &mut Command, memory: Memory) -> Result<Timed> {
    let cpu_before = children_cpu_s();
    let start = Instant::now();
    let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::null()).spawn().context("cannot start quadftc")?;
    let status_file = format!("/proc/{}/status", child.id());
    let mut peak = None;
    let status = loop {
        if memory == Memory::NotSampled {
            break child.wait()?;
        }
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if let Some(kib) = std::fs::read_to_string(&status_file).ok().as_deref().and_then(vm_hwm_kib) {
            peak = Some(kib);
        }
        std::thread::sleep(Duration::from_micros(200));
    };
    let wall_s = start.elapsed().as_secs_f64();
    if !status.success() {
        bail!("quadftc failed ({status})");
    }
    Ok(Timed { wall_s, cpu_s: children_cpu_s() - cpu_before, peak_kib: peak })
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
    fn instructions_are_read_from_callgrinds_collected_line() {
        assert_eq!(collected("==12== Events    : Ir\n==12== Collected : 123456789\n==12==\n"), Some(123_456_789));
        assert_eq!(collected("valgrind: not found\n"), None);
    }

    #[test]
    fn the_median_is_the_middle_time_and_the_best_the_least() {
        assert_eq!(median_and_best(vec![3.0, 1.0, 2.0, 5.0, 4.0]), (3.0, 1.0));
    }
}
