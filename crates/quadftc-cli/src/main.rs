//! `quadftc`, the command line: list and show presets, run a scenario from a
//! file or a preset, write its telemetry as CSV and its summary as JSON, and
//! make or check the playground's share links, run campaigns (`sweep`).
//!
//! It behaves as a Unix tool: every failure, an output one included, is one
//! `error:` line on standard error (when standard error can still be written)
//! and exit code 2; a reader that closes standard output early (`| head`)
//! ends the run quietly with exit code 0; `--out` files appear whole or not
//! at all, and are on disk before they appear unless `--no-fsync` says
//! otherwise; input is read up to [`MAX_INPUT_BYTES`].

mod hil;
mod sweep;
mod ulog;

use std::fs::File;
use std::io::{self, ErrorKind, Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::mpsc;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Parser, Subcommand};
use quadftc_sim::scenario::one_line;
use quadftc_sim::telemetry::{CsvRows, EndReason, Record, csv_header};
use quadftc_sim::{PRESETS, Scenario, Simulation, Summary, preset, share_link};

/// Where `cargo xtask serve` serves the playground, the default base of `link`.
const DEFAULT_BASE: &str = "http://127.0.0.1:8080/";

/// Largest scenario file (or standard input) read `[bytes]`, 1 MiB. A
/// scenario is a few kilobytes (the largest preset, aela-crowded, is 2.3 kB
/// of TOML: `quadftc presets --show aela-crowded | wc -c`), so this is
/// hundreds of times any real one, and it stops `/dev/zero` or a wrong file
/// from being read until memory runs out.
const MAX_INPUT_BYTES: u64 = 1 << 20;

/// Exit code of every refusal and failure, input or output.
const EXIT_FAILURE: u8 = 2;

/// Exit code of a run that ended as a numerical failure (`end_reason =
/// "numerical_failure"`): its outputs were written, finite, up to its last
/// finite record, but the run did not reach its end, so a script must not
/// read them as a completed run. Distinct from [`EXIT_FAILURE`], where
/// nothing was run or written whole.
const EXIT_NUMERICAL_FAILURE: u8 = 3;

/// What `quadftc --help` says of the exit codes, from [`EXIT_FAILURE`] and [`EXIT_NUMERICAL_FAILURE`].
const EXIT_CODES_HELP: &str = "Exit codes: 0 done (a reader that closed standard output early included); \
2 refused or failed (one `error:` line names why); 3 the run failed numerically (its outputs are written, \
finite, up to the last finite record; end_reason \"numerical_failure\")";

/// Quadrotor rotor-fault simulator.
#[derive(Parser)]
#[command(name = "quadftc", version, about, after_help = EXIT_CODES_HELP)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in scenarios, or print one as editable TOML.
    Presets {
        /// Print this preset as a complete TOML scenario that `run` reads back unchanged.
        #[arg(long, value_name = "NAME")]
        show: Option<String>,
    },
    /// Run a scenario and write its telemetry and summary.
    Run {
        /// Scenario file (TOML, or JSON when it ends in .json); `-` reads
        /// standard input (JSON when it starts with `{`).
        #[arg(value_name = "FILE", required_unless_present = "preset", conflicts_with = "preset")]
        file: Option<PathBuf>,
        /// Run a built-in scenario instead of a file.
        #[arg(long, value_name = "NAME")]
        preset: Option<String>,
        /// Write the telemetry CSV here (`-` for standard output). The file is
        /// written beside it under a temporary name and renamed into place.
        #[arg(long, value_name = "PATH")]
        out: Option<PathBuf>,
        /// Print the run's summary as one JSON object on standard output.
        #[arg(long)]
        summary: bool,
        /// Write the run as a PX4 ULog file here (PlotJuggler, Flight Review, pyulog).
        #[arg(long, value_name = "PATH")]
        ulog: Option<PathBuf>,
        /// Do not flush the --out and --ulog files to disk before renaming them
        /// into place: a reader still sees the old file or the whole new one,
        /// but a power cut soon after the run may leave the old file or an
        /// empty one. For scratch outputs: the flush waits for the disk
        /// (docs/campaigns.md, "Speed and memory").
        #[arg(long)]
        no_fsync: bool,
    },
    /// Print the playground link that opens a scenario, or check a link.
    #[command(override_usage = "quadftc link <FILE|--preset NAME> [--base URL]\n       quadftc link --decode LINK")]
    Link {
        /// Scenario file (TOML, or JSON when it ends in .json); `-` reads
        /// standard input.
        #[arg(
            value_name = "FILE",
            required_unless_present_any = ["preset", "decode"],
            conflicts_with_all = ["preset", "decode"]
        )]
        file: Option<PathBuf>,
        /// Link a built-in scenario instead of a file.
        #[arg(long, value_name = "NAME", conflicts_with = "decode")]
        preset: Option<String>,
        /// Address of the playground; a fragment it has is replaced.
        #[arg(long, value_name = "URL", default_value = DEFAULT_BASE, conflicts_with = "decode")]
        base: String,
        /// Print the scenario in this link (or fragment) as TOML instead.
        #[arg(long, value_name = "LINK")]
        decode: Option<String>,
    },
    /// Run a campaign: cases over axes of a base scenario, on every core.
    Sweep(sweep::SweepArgs),
    /// Fly a scenario with the flight code on a flight computer over MAVLink (hardware in the loop).
    Hil(hil::HilArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(usage) => return clap_exit(&usage),
    };
    match execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        // The reader took what it wanted and left, as `head` does: not an error.
        Err(error) if error.is::<ReaderGone>() => ExitCode::SUCCESS,
        Err(error) => {
            // One line, the whole chain of causes: what a user can act on. If
            // standard error itself is broken there is nowhere left to say it;
            // the exit code still does.
            let _ = writeln!(io::stderr(), "error: {}", one_line(&format!("{error:#}")));
            ExitCode::from(exit_code(&error))
        }
    }
}

/// The exit code of a failure: [`EXIT_NUMERICAL_FAILURE`] for a run that
/// failed numerically, [`EXIT_FAILURE`] for everything else.
fn exit_code(error: &anyhow::Error) -> u8 {
    if error.is::<FailedNumerically>() { EXIT_NUMERICAL_FAILURE } else { EXIT_FAILURE }
}

/// A run ended as a numerical failure; its outputs are written.
#[derive(Debug)]
struct FailedNumerically {
    /// Simulated time of its last finite record `[s]`.
    t_s: f64,
}

impl std::fmt::Display for FailedNumerically {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the run failed numerically after {:.2} s: a state, command or estimate stopped being finite, so the \
             outputs stop at the last finite record (end_reason \"numerical_failure\")",
            self.t_s
        )
    }
}

impl std::error::Error for FailedNumerically {}

/// Prints clap's help, version or usage error and exits with its code (0 for
/// help and version, 2 for a usage error), never panicking on a broken stream.
fn clap_exit(usage: &clap::Error) -> ExitCode {
    let code = u8::try_from(usage.exit_code()).unwrap_or(EXIT_FAILURE);
    match usage.print() {
        Ok(()) => ExitCode::from(code),
        // Help and version go to standard output, usage errors to standard error.
        Err(e) if !usage.use_stderr() => {
            if e.kind() == ErrorKind::BrokenPipe {
                return ExitCode::from(code);
            }
            let _ = writeln!(io::stderr(), "error: cannot write the help to standard output: {e}");
            ExitCode::from(EXIT_FAILURE)
        }
        Err(_) => ExitCode::from(EXIT_FAILURE),
    }
}

/// Standard output was closed by its reader (`quadftc ... | head -c 1`).
/// `main` ends quietly with exit code 0 on it: the reader chose to stop, as
/// with `yes | head` (ripgrep and fd do the same; a shell tool killed by
/// SIGPIPE would report 141, which fails `set -o pipefail` scripts that only
/// wanted the first lines).
#[derive(Debug)]
struct ReaderGone;

impl std::fmt::Display for ReaderGone {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("standard output was closed by its reader")
    }
}

impl std::error::Error for ReaderGone {}

/// Writes `text` (which is `what`, for the message) to standard output and
/// flushes it, so a full disk is reported here and not lost at exit.
fn write_stdout(what: &str, text: &str) -> Result<()> {
    let mut stdout = io::stdout().lock();
    match stdout.write_all(text.as_bytes()).and_then(|()| stdout.flush()) {
        Err(e) if e.kind() == ErrorKind::BrokenPipe => Err(ReaderGone.into()),
        written => written.with_context(|| format!("cannot write {what} to standard output")),
    }
}

/// Writes one line to standard error, the channel of `run`'s closing status.
fn write_stderr_line(what: &str, line: &str) -> Result<()> {
    let mut stderr = io::stderr().lock();
    writeln!(stderr, "{line}")
        .and_then(|()| stderr.flush())
        .with_context(|| format!("cannot write {what} to standard error"))
}

fn execute(command: Command) -> Result<()> {
    match command {
        Command::Presets { show: None } => list_presets(),
        Command::Presets { show: Some(name) } => write_stdout("the preset", &preset(&name)?.to_toml_string()),
        Command::Run { file, preset, out, summary, ulog, no_fsync } => {
            let out = out.map(|path| OutPath::checked(path, file.as_deref())).transpose()?;
            let scenario = chosen_scenario(file, preset)?;
            let flush = if no_fsync { Flush::No } else { Flush::ToDisk };
            run_scenario(&scenario, out.as_ref(), ulog.as_deref(), summary, flush)
        }
        Command::Link { decode: Some(text), .. } => {
            write_stdout("the scenario", &share_link::decode(&text)?.to_toml_string())
        }
        Command::Hil(args) => hil::run(&chosen_scenario(args.file.clone(), args.preset.clone())?, &args),
        Command::Link { file, preset, base, decode: None } => {
            let url = share_link::link(&base, &chosen_scenario(file, preset)?)?;
            write_stdout("the link", &format!("{url}\n"))
        }
        Command::Sweep(args) => sweep::execute(args),
    }
}

fn list_presets() -> Result<()> {
    let width = PRESETS.iter().map(|p| p.name.len()).max().unwrap_or(0);
    let mut list = String::new();
    for p in PRESETS {
        let scenario = preset(p.name)?;
        list.push_str(&format!("{:width$}  {}\n", p.name, scenario.description));
    }
    write_stdout("the preset list", &list)
}

/// The scenario of a `FILE` or `--preset NAME` argument, as `run` and `link` take it.
fn chosen_scenario(file: Option<PathBuf>, preset_name: Option<String>) -> Result<Scenario> {
    match (file, preset_name) {
        (Some(path), _) => read_scenario(&path),
        (None, Some(name)) => Ok(preset(&name)?),
        (None, None) => bail!("give a scenario FILE or --preset NAME"),
    }
}

/// Whether a FILE argument means standard input.
fn is_stdin(path: &Path) -> bool {
    path == Path::new("-")
}

fn read_scenario(path: &Path) -> Result<Scenario> {
    let (label, text) = if is_stdin(path) {
        ("standard input".to_string(), read_limited(io::stdin().lock(), "standard input")?)
    } else {
        let label = path.display().to_string();
        let file = File::open(path).with_context(|| format!("cannot read {label}"))?;
        (label.clone(), read_limited(file, &label)?)
    };
    // TOML cannot start with `{`; a JSON scenario must.
    let is_json = if is_stdin(path) {
        text.trim_start().starts_with('{')
    } else {
        path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"))
    };
    let parsed = if is_json { Scenario::from_json_str(&text) } else { Scenario::from_toml_str(&text) };
    parsed.with_context(|| label)
}

/// The UTF-8 text of `reader`, refused once it passes [`MAX_INPUT_BYTES`]
/// (one byte more is read to tell "exactly the limit" from "longer").
fn read_limited(reader: impl Read, label: &str) -> Result<String> {
    let mut bytes = Vec::new();
    reader.take(MAX_INPUT_BYTES + 1).read_to_end(&mut bytes).with_context(|| format!("cannot read {label}"))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        bail!(
            "{label} is longer than {} bytes (1 MiB), the most a scenario may be; a scenario is a few kilobytes",
            MAX_INPUT_BYTES
        );
    }
    String::from_utf8(bytes)
        .map_err(|e| anyhow!("{label} is not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()))
}

/// Where `--out` writes the CSV.
enum OutPath {
    /// Standard output (`--out -`).
    Stdout,
    /// A file, replaced whole.
    File(PathBuf),
}

impl OutPath {
    /// The `--out` argument, refused before the run when it names the
    /// scenario file itself (by inode, so a hard link or another spelling of
    /// the path is caught too): the run would overwrite its own input.
    fn checked(path: PathBuf, input: Option<&Path>) -> Result<OutPath> {
        if is_stdin(&path) {
            return Ok(OutPath::Stdout);
        }
        if let Some(input) = input.filter(|i| !is_stdin(i))
            && same_file::is_same_file(input, &path).unwrap_or(false)
        {
            bail!("--out {} is the scenario file itself; write the CSV to another file", path.display());
        }
        Ok(OutPath::File(path))
    }

    /// Runs `simulation` to its end, writing its CSV there row by row as the
    /// run makes them, so a long run never holds its telemetry in memory.
    fn run_writing(&self, simulation: Simulation, flush: Flush, also: &mut dyn FnMut(&Record)) -> Result<Summary> {
        match self {
            OutPath::Stdout => match write_csv(simulation, io::stdout(), also) {
                Err(e) if e.kind() == ErrorKind::BrokenPipe => Err(ReaderGone.into()),
                written => written.context("cannot write the CSV to standard output"),
            },
            OutPath::File(path) => write_replacing(path, flush, |file| write_csv(simulation, file, also))
                .with_context(|| format!("cannot write {}", path.display())),
        }
    }
}

/// Whether a file written by [`write_replacing`] is flushed to disk before
/// it is renamed into place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Flush {
    /// `fsync` first: after a power cut the path holds the old file or the
    /// whole new one. It waits for the disk (its wall-clock cost is printed
    /// by `cargo xtask bench -- --cli-only`).
    ToDisk,
    /// Rename at once (`--no-fsync`): readers still see the old file or the
    /// whole new one, but a power cut soon after may leave an empty file.
    No,
}

/// Has `write` write the file at `path` so that a reader sees the old file or
/// the whole new one, never part of it: into a temporary file in the same directory
/// (same file system, so the rename is atomic), flushed to disk (unless
/// `flush` is [`Flush::No`]), then renamed over `path`. Concurrent runs writing the same path leave the file of one
/// of them. A symbolic link is followed, so the file it points to is the one
/// replaced. A path that exists and is not a regular file (`/dev/null`, a
/// FIFO) is written in place: renaming over it would replace the device.
fn write_replacing<T>(
    path: &Path,
    flush: Flush,
    write: impl FnOnce(&mut WritingBack<'_>) -> io::Result<T>,
) -> io::Result<T> {
    let target = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    if std::fs::metadata(&target).is_ok_and(|m| !m.is_file()) {
        let mut file = std::fs::OpenOptions::new().write(true).open(&target)?;
        return write(&mut WritingBack::new(&mut file, Flush::No));
    }
    let dir = match target.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".quadftc-out-").suffix(".tmp");
    // Mode 0666 less the umask, as `File::create` gives, not tempfile's 0600.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut temporary = builder.tempfile_in(dir)?;
    let written = write(&mut WritingBack::new(temporary.as_file_mut(), flush))?;
    if flush == Flush::ToDisk {
        temporary.as_file().sync_all()?;
    }
    temporary.persist(&target).map_err(|e| e.error)?;
    Ok(written)
}

/// Bytes written between two requests to the kernel to start writing them
/// to disk `[bytes]`.
const WRITEBACK_BYTES: u64 = 1 << 18;

/// A file being written by [`write_replacing`]. When it is to be flushed
/// ([`Flush::ToDisk`]), every [`WRITEBACK_BYTES`] written it asks the kernel
/// to start writing them out (`posix_fadvise(POSIX_FADV_DONTNEED)`, which on
/// Linux starts the writeback of the range's dirty pages without waiting for
/// it), so the disk works while the run goes on and the `fsync` at the end
/// waits for the last 256 KiB instead of the whole file (the wall-clock cost
/// of the flush: `cargo xtask bench -- --cli-only`). The advice is only that:
/// a kernel that ignores it leaves the whole flush to the `fsync`, and its
/// error is not the write's.
struct WritingBack<'a> {
    file: &'a mut File,
    /// Whether to ask for the writeback at all.
    flush: Flush,
    /// Bytes written so far `[bytes]`.
    written: u64,
    /// Bytes already handed to the writeback `[bytes]`.
    handed: u64,
}

impl<'a> WritingBack<'a> {
    fn new(file: &'a mut File, flush: Flush) -> Self {
        WritingBack { file, flush, written: 0, handed: 0 }
    }
}

impl Write for WritingBack<'_> {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        let n = self.file.write(bytes)?;
        self.written += n as u64;
        let pending = self.written - self.handed;
        if self.flush == Flush::ToDisk && pending >= WRITEBACK_BYTES {
            #[cfg(target_os = "linux")]
            {
                let range = std::num::NonZeroU64::new(pending);
                let _ = rustix::fs::fadvise(&*self.file, self.handed, range, rustix::fs::Advice::DontNeed);
            }
            self.handed = self.written;
        }
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

/// Flies `scenario` once, writing its CSV to `out` and its ULog to `ulog`
/// as it goes, and prints the summary or the status line.
fn run_scenario(
    scenario: &Scenario,
    out: Option<&OutPath>,
    ulog: Option<&Path>,
    print_summary: bool,
    flush: Flush,
) -> Result<()> {
    if print_summary && matches!(out, Some(OutPath::Stdout)) {
        bail!("--out - and --summary would both write to standard output; write the CSV to a file");
    }
    let simulation = Simulation::new(scenario.clone())?;
    let fly = |simulation: Simulation, also: &mut dyn FnMut(&Record)| match out {
        Some(out) => out.run_writing(simulation, flush, also),
        None => Ok(simulation.run_to_end(|record| {
            also(record);
            Ok::<(), std::convert::Infallible>(())
        })?),
    };
    let s = match ulog {
        Some(path) => ulog::write_with(path, scenario, flush, |log| fly(simulation, &mut |record| log.push(record)))?,
        None => fly(simulation, &mut |_| {})?,
    };
    if print_summary {
        write_stdout("the summary", &format!("{}\n", serde_json::to_string(&s)?))?;
    }
    let ending = ending(&s)?;
    if print_summary {
        return Ok(());
    }
    let [x, y, z] = s.final_state.truth.position_m;
    let status = format!(
        "{ending} after {:.2} s; final position ({x:.3}, {y:.3}, {z:.3}) m; {} touchdown(s)",
        s.duration_s,
        s.touchdowns.len()
    );
    write_stderr_line("the run's status", &status)
}

/// How a run ended, as its status line says it; a numerical failure is an
/// error ([`FailedNumerically`], exit code [`EXIT_NUMERICAL_FAILURE`]).
fn ending(summary: &Summary) -> Result<&'static str> {
    match summary.end_reason {
        EndReason::NumericalFailure => Err(FailedNumerically { t_s: summary.duration_s }.into()),
        EndReason::Crashed => Ok("crashed"),
        EndReason::Completed | EndReason::Running => Ok("completed"),
    }
}

/// Records the flight hands the CSV's writer thread at a time: one
/// hand-over per 1.28 s of a 100 Hz flight, so the two threads meet some 50
/// times in a minute's run, not 6,000.
const CSV_BATCH_RECORDS: usize = 128;

/// Room for a batch's text `[bytes]`, more than its lines take (paper-fig6's
/// are about 1.2 kB), so that it is allocated once.
const CSV_BATCH_TEXT_BYTES: usize = CSV_BATCH_RECORDS * 2048;

/// Batches on their way to the writer thread: while it is this far
/// behind, the flight waits, so a run holds at most a few batches of its
/// telemetry whatever its length.
const CSV_BATCHES_IN_FLIGHT: usize = 2;

/// Runs the simulation to its end, writing its CSV to `out` as it goes and
/// handing each record to `also`.
///
/// The CSV is made and written on a second thread beside the flight:
/// formatting a value costs more than computing it (paper-fig6's 60 s:
/// 150 M instructions of flight, 97 M of CSV, `cargo xtask bench --
/// --cli-only`) and the kernel's copy of 7 MB into the page cache a few
/// milliseconds more, and on two cores they overlap, so the run takes
/// about the flight's wall-clock time. This thread flies and hands the
/// records over in batches ([`CSV_BATCH_RECORDS`]), in order; `also` stays
/// on it.
fn write_csv(simulation: Simulation, mut out: impl Write + Send, also: &mut dyn FnMut(&Record)) -> io::Result<Summary> {
    let (to_format, batches) = mpsc::sync_channel::<CsvBatch>(CSV_BATCHES_IN_FLIGHT);
    let (to_reuse, reusable) = mpsc::channel::<CsvBatch>();
    std::thread::scope(|scope| {
        let writer = scope.spawn(move || -> io::Result<()> {
            let mut rows = CsvRows::new();
            for mut batch in batches {
                for record in &batch.records {
                    rows.push(&mut batch.text, record);
                }
                out.write_all(&batch.text)?;
                batch.records.clear();
                batch.text.clear();
                // Refused only once the flight has ended and needs no more.
                let _ = to_reuse.send(batch);
            }
            out.flush()
        });
        let mut batch = CsvBatch::new();
        batch.text.extend_from_slice(csv_header().as_bytes());
        let flown = simulation.run_to_end(|record| -> Result<(), WriterGone> {
            also(record);
            batch.records.push(*record);
            if batch.records.len() < CSV_BATCH_RECORDS {
                return Ok(());
            }
            let next = reusable.try_recv().unwrap_or_else(|_| CsvBatch::new());
            to_format.send(std::mem::replace(&mut batch, next)).map_err(|_| WriterGone)
        });
        if flown.is_ok() {
            // A refusal means the writer has stopped on an error, returned below.
            let _ = to_format.send(batch);
        }
        drop(to_format);
        writer.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))?;
        flown.map_err(|WriterGone| io::Error::other("the CSV's writer stopped"))
    })
}

/// The CSV's writer thread has ended before the flight: it ends early only
/// on a failed write, whose error is the one reported.
struct WriterGone;

/// Records on their way to the CSV's writer thread; it sends each batch
/// back emptied, and a run reuses a few instead of allocating each.
struct CsvBatch {
    records: Vec<Record>,
    text: Vec<u8>,
}

impl CsvBatch {
    fn new() -> Self {
        CsvBatch { records: Vec::with_capacity(CSV_BATCH_RECORDS), text: Vec::with_capacity(CSV_BATCH_TEXT_BYTES) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_ending_has_its_status_or_its_exit_code() {
        // A real run's summary, its ending set as the loop's guard sets it
        // (no accepted scenario is known to fail numerically).
        let summary = quadftc_sim::run(&preset("free-fall").expect("preset")).expect("runs").summary;
        let cases = [
            (EndReason::Completed, Ok("completed")),
            (EndReason::Crashed, Ok("crashed")),
            (EndReason::NumericalFailure, Err(EXIT_NUMERICAL_FAILURE)),
        ];
        for (end_reason, expected) in cases {
            let ended = ending(&Summary { end_reason, ..summary.clone() }).map_err(|e| exit_code(&e));
            assert_eq!(ended, expected, "{end_reason:?}");
        }
        assert_eq!(exit_code(&anyhow!("any other failure")), EXIT_FAILURE);
        assert_ne!(EXIT_NUMERICAL_FAILURE, EXIT_FAILURE);
        for code in [EXIT_FAILURE, EXIT_NUMERICAL_FAILURE] {
            assert!(EXIT_CODES_HELP.contains(&format!("; {code} ")), "the help names exit code {code}");
        }
    }
}
