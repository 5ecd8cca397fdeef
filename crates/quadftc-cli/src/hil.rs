//! `quadftc hil`: the plant on this computer, the flight code on a flight
//! computer at the other end of a MAVLink link (a board on USB or a serial
//! line, or the firmware's QEMU build on a TCP socket), in lockstep: the
//! same summary and CSV as `quadftc run`.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use quadftc_hil::host::{HilComputer, HilError, StreamLink, scenario_params};
use quadftc_sim::telemetry::{CsvRows, csv_header};
use quadftc_sim::{Scenario, Simulation};

/// How long a period's answer may take before its burst goes out again:
/// far more than one flight-code step takes, even under QEMU.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(1);
/// Bursts sent for one period before the link counts as dead.
const ATTEMPTS: u32 = 10;
/// How long to keep trying to connect (QEMU opens its socket a moment after it starts).
const CONNECT_TIMEOUT: Duration = Duration::from_secs(20);

/// `quadftc hil`'s arguments.
#[derive(Args)]
pub struct HilArgs {
    /// Scenario file (TOML, or JSON when it ends in .json).
    #[arg(value_name = "FILE", required_unless_present = "preset", conflicts_with = "preset")]
    pub file: Option<PathBuf>,
    /// Fly a built-in scenario instead of a file.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<String>,
    /// The flight computer listens on this TCP address (the QEMU build).
    #[arg(long, value_name = "HOST:PORT", required_unless_present = "serial", conflicts_with = "serial")]
    pub tcp: Option<String>,
    /// The flight computer is on this serial device (set raw, e.g. `stty -F PATH raw 921600`).
    #[arg(long, value_name = "PATH")]
    pub serial: Option<PathBuf>,
    /// Write the telemetry CSV here.
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    /// Print the run's summary as one JSON object on standard output.
    #[arg(long)]
    pub summary: bool,
}

/// Connects to the flight computer, trying again until it listens.
fn connect(address: &str) -> Result<TcpStream> {
    let start = Instant::now();
    loop {
        match TcpStream::connect(address) {
            Ok(stream) => {
                stream.set_read_timeout(Some(ANSWER_TIMEOUT))?;
                stream.set_nodelay(true)?;
                return Ok(stream);
            }
            Err(e) if start.elapsed() < CONNECT_TIMEOUT => {
                let _ = e;
                std::thread::sleep(Duration::from_millis(100));
            }
            Err(e) => return Err(e).with_context(|| format!("cannot connect to {address}")),
        }
    }
}

/// Flies `scenario` through the link `args` names.
pub fn run(scenario: &Scenario, args: &HilArgs) -> Result<()> {
    match (&args.tcp, &args.serial) {
        (Some(address), _) => fly(scenario, connect(address)?, args),
        (None, Some(path)) => {
            let device: File = OpenOptions::new()
                .read(true)
                .write(true)
                .open(path)
                .with_context(|| format!("cannot open {}", path.display()))?;
            fly(scenario, device, args)
        }
        (None, None) => bail!("give --tcp HOST:PORT or --serial PATH"),
    }
}

fn fly<S: Read + Write>(scenario: &Scenario, stream: S, args: &HilArgs) -> Result<()> {
    // The flight computer's messages for the operator go to standard error
    // as they come; one that cannot be written is dropped, the run goes on.
    let link = StreamLink::new(stream, |time_usec, text| {
        let line = format!("flight computer at {:.2} s: {text}", time_usec as f64 * 1e-6);
        let _ = crate::write_stderr_line("the flight computer's message", &line);
    });
    let mut computer = HilComputer::new(link, scenario.control_period_s, ATTEMPTS);
    // The scenario's tunable values (FDI, rate loop, emergency logic), so the
    // flight computer flies them rather than its own.
    if let Some(params) = scenario_params(scenario) {
        computer.configure(&params).map_err(|error| link_error(&error))?;
    }
    let started = Simulation::with_flight_computer(scenario.clone(), &mut computer);
    let mut simulation = match (started, computer.error()) {
        (_, Some(error)) => return Err(link_error(error)),
        (started, None) => started?,
    };
    let mut csv = match &args.out {
        Some(path) => Some(csv_writer(path)?),
        None => None,
    };
    let (mut row, mut rows) = (Vec::new(), CsvRows::new());
    let mut write_row = |csv: &mut Option<std::io::BufWriter<File>>, record: &quadftc_sim::Record| -> Result<()> {
        if let Some(out) = csv {
            row.clear();
            rows.push(&mut row, record);
            out.write_all(&row)?;
        }
        Ok(())
    };
    write_row(&mut csv, &simulation.record())?;
    while let Some(record) = simulation.step_with(&mut computer) {
        write_row(&mut csv, &record)?;
    }
    if let Some(error) = computer.error() {
        return Err(link_error(error));
    }
    if let Some(out) = csv.as_mut() {
        out.flush()?;
    }
    let summary = simulation.summary();
    if args.summary {
        crate::write_stdout("the summary", &format!("{}\n", serde_json::to_string(&summary)?))?;
    }
    crate::write_stderr_line(
        "the link's figures",
        &format!("flown through the link: {:.2} s, {} bursts sent again", summary.duration_s, computer.resends()),
    )
}

fn csv_writer(path: &Path) -> Result<std::io::BufWriter<File>> {
    let file = File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    out.write_all(csv_header().as_bytes())?;
    Ok(out)
}

fn link_error(error: &HilError<std::io::Error>) -> anyhow::Error {
    match error {
        HilError::Link(e) => anyhow::anyhow!("the link to the flight computer failed: {e}"),
        HilError::NoAnswer { time_usec, attempts } => anyhow::anyhow!(
            "the flight computer did not answer the period at {:.2} s ({attempts} bursts sent)",
            *time_usec as f64 / 1e6
        ),
        HilError::BadAnswer { time_usec } => anyhow::anyhow!(
            "the flight computer's answer at {:.2} s carries a code the flight code does not have",
            *time_usec as f64 / 1e6
        ),
        HilError::RestartRefused { result } => {
            anyhow::anyhow!("the flight computer refused to restart for the run ({result:?})")
        }
        HilError::ParamRefused { name, set, kept } => {
            anyhow::anyhow!("the flight computer kept {name} = {kept} instead of the scenario's {set}")
        }
    }
}
