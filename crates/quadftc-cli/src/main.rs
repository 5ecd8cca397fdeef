//! `quadftc`, the command line: list and show presets, run a scenario from a
//! file or a preset, write its telemetry as CSV and its summary as JSON, and
//! make or check the playground's share links.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use quadftc_sim::telemetry::{EndReason, csv_header, push_csv_row};
use quadftc_sim::{PRESETS, Scenario, Simulation, Summary, preset, share_link};

/// Where `cargo xtask serve` serves the playground, the default base of `link`.
const DEFAULT_BASE: &str = "http://127.0.0.1:8080/";

/// Quadrotor rotor-fault simulator.
#[derive(Parser)]
#[command(name = "quadftc", version, about)]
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
        /// Scenario file (TOML, or JSON when it ends in .json).
        #[arg(value_name = "FILE", required_unless_present = "preset", conflicts_with = "preset")]
        file: Option<PathBuf>,
        /// Run a built-in scenario instead of a file.
        #[arg(long, value_name = "NAME")]
        preset: Option<String>,
        /// Write the telemetry CSV here (`-` for standard output).
        #[arg(long, value_name = "PATH")]
        out: Option<PathBuf>,
        /// Print the run's summary as one JSON object on standard output.
        #[arg(long)]
        summary: bool,
    },
    /// Print the playground link that opens a scenario, or check a link.
    #[command(override_usage = "quadftc link <FILE|--preset NAME> [--base URL]\n       quadftc link --decode LINK")]
    Link {
        /// Scenario file (TOML, or JSON when it ends in .json).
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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // One line, the whole chain of causes: what a user can act on.
            eprintln!("error: {error:#}");
            ExitCode::from(2)
        }
    }
}

fn execute(command: Command) -> Result<()> {
    match command {
        Command::Presets { show: None } => list_presets(),
        Command::Presets { show: Some(name) } => {
            let scenario = preset(&name)?;
            print!("{}", scenario.to_toml_string());
            Ok(())
        }
        Command::Run { file, preset, out, summary } => {
            run_scenario(&chosen_scenario(file, preset)?, out.as_deref(), summary)
        }
        Command::Link { decode: Some(text), .. } => {
            print!("{}", share_link::decode(&text)?.to_toml_string());
            Ok(())
        }
        Command::Link { file, preset, base, decode: None } => {
            println!("{}", share_link::link(&base, &chosen_scenario(file, preset)?));
            Ok(())
        }
    }
}

fn list_presets() -> Result<()> {
    let width = PRESETS.iter().map(|p| p.name.len()).max().unwrap_or(0);
    let mut stdout = std::io::stdout().lock();
    for p in PRESETS {
        let scenario = preset(p.name)?;
        writeln!(stdout, "{:width$}  {}", p.name, scenario.description)?;
    }
    Ok(())
}

/// The scenario of a `FILE` or `--preset NAME` argument, as `run` and `link` take it.
fn chosen_scenario(file: Option<PathBuf>, preset_name: Option<String>) -> Result<Scenario> {
    match (file, preset_name) {
        (Some(path), _) => read_scenario(&path),
        (None, Some(name)) => Ok(preset(&name)?),
        (None, None) => bail!("give a scenario FILE or --preset NAME"),
    }
}

fn read_scenario(path: &Path) -> Result<Scenario> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let is_json = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let parsed = if is_json { Scenario::from_json_str(&text) } else { Scenario::from_toml_str(&text) };
    parsed.with_context(|| path.display().to_string())
}

fn run_scenario(scenario: &Scenario, out: Option<&Path>, print_summary: bool) -> Result<()> {
    if print_summary && out == Some(Path::new("-")) {
        bail!("--out - and --summary would both write to standard output; write the CSV to a file");
    }
    let simulation = Simulation::new(scenario.clone())?;
    // The CSV is written row by row as the run makes them, so a long run
    // never holds its telemetry in memory.
    let s = match out {
        Some(path) if path == Path::new("-") => write_csv(simulation, std::io::stdout().lock())?,
        Some(path) => {
            let file = std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
            write_csv(simulation, file).with_context(|| format!("cannot write {}", path.display()))?
        }
        None => simulation.run_to_end(|_| Ok::<(), std::convert::Infallible>(()))?,
    };
    if print_summary {
        println!("{}", serde_json::to_string(&s)?);
    } else {
        let [x, y, z] = s.final_state.truth.position_m;
        let ending = match s.end_reason {
            EndReason::Crashed => "crashed",
            EndReason::NumericalFailure => "failed numerically",
            EndReason::Completed | EndReason::Running => "completed",
        };
        eprintln!(
            "{ending} after {:.2} s; final position ({x:.3}, {y:.3}, {z:.3}) m; {} touchdown(s)",
            s.duration_s,
            s.touchdowns.len()
        );
    }
    Ok(())
}

/// Runs the simulation to its end, writing its CSV to `out` as it goes.
fn write_csv(simulation: Simulation, out: impl Write) -> Result<Summary> {
    let mut out = std::io::BufWriter::new(out);
    out.write_all(csv_header().as_bytes())?;
    let mut row = String::new();
    let summary = simulation.run_to_end(|record| {
        row.clear();
        push_csv_row(&mut row, record);
        out.write_all(row.as_bytes())
    })?;
    out.flush()?;
    Ok(summary)
}
