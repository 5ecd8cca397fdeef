//! Entry point of `cargo xtask`: parses the command line and dispatches to the subcommands.
//!
//! Arguments are parsed by hand so that xtask needs few dependencies (`anyhow`, and for
//! the `.px4` image `base64`, `flate2`, `crc32fast` and `serde_json`) and builds in
//! seconds on a fresh machine.

mod bench;
mod cli_bench;
mod cmd;
mod fuzz;
mod fw;
mod golden;
mod px4;
mod serve;
mod setup;
mod test;
mod web;

use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};

/// Usage text printed by `cargo xtask help`.
const USAGE: &str = "\
usage: cargo xtask <command> [args]

commands:
  setup              detect and install the toolchains and tools the project needs
  test               run every test of the project (what CI runs; runs setup first)
  bench [-- ARGS]    run the plant, closed-loop and playground speed benchmarks; ARGS go to criterion
  golden             regenerate the committed golden traces in tests/golden
  fuzz [--runs N] [--target T]
                     run the cargo-fuzz targets (scenario_toml, scenario_json, share_link,
                     simulation), N inputs each (1000000), and print inputs, time and findings
  fw                 build the Pixhawk 4 and processor-in-the-loop firmware, print their sizes
  pil <FILE|--preset NAME> [--cpu m4|m7] [--bench|--hil]
                     run a scenario on the firmware under QEMU (Cortex-M4F by default)
                     and print its summary, or with --bench the instruction counts of
                     the flight code's step against its budget, or with --hil fly it
                     in the loop: the plant on the host (`quadftc hil`), the flight
                     code under QEMU, over MAVLink on a loopback socket
  px4 [--dshot] [--upload PORT]
                     build the Pixhawk 4 binary linked after PX4's bootloader and write
                     target/firmware/pixhawk4.px4 (for QGroundControl or px_uploader.py);
                     with --upload, flash it through the bootloader on that serial port
  hil [--cpu m4|m7]  fly every hardware-in-the-loop preset (the test flies one) under QEMU
                     against `quadftc hil` and compare each with the native run
  serve [--port N]   set up, build the playground and serve it on http://127.0.0.1:N/ (8080)
  web [--e2e]        build the wasm package of the playground into www/pkg; with --e2e
                     also serve it and run the browser end-to-end tests (that step alone
                     of `test`)
  help               print this help";

/// Names accepted as the first argument, listed in error messages.
const COMMANDS: &str = "setup, test, bench, golden, fuzz, serve, web, fw, px4, pil, hil, help";

/// One parsed invocation of xtask.
#[derive(Debug, PartialEq, Eq)]
enum Task {
    /// `cargo xtask setup`.
    Setup,
    /// `cargo xtask test`.
    Test,
    /// `cargo xtask bench [-- ARGS]`, holding the ARGS.
    Bench(Vec<String>),
    /// `cargo xtask golden`.
    Golden,
    /// `cargo xtask fuzz [--runs N] [--target T]`.
    Fuzz {
        /// Inputs per target.
        runs: u64,
        /// The targets to run, every one by default.
        targets: Vec<&'static str>,
    },
    /// `cargo xtask fw`.
    Fw,
    /// `cargo xtask px4 [--dshot] [--upload PORT]`.
    Px4 {
        /// The DShot600 build rather than the PWM one.
        dshot: bool,
        /// The serial port of PX4's bootloader to flash it through.
        upload: Option<PathBuf>,
    },
    /// `cargo xtask pil <FILE|--preset NAME> [--cpu m4|m7] [--bench|--hil]`.
    Pil {
        /// The scenario.
        scenario: fw::ScenarioSource,
        /// The core to run it on.
        cpu: fw::Cpu,
        /// Profile the flight code's step instead of printing the summary.
        bench: bool,
        /// Fly it in hardware-in-the-loop mode: the plant on the host (`quadftc hil`),
        /// the flight code under QEMU, over MAVLink on a loopback socket.
        hil: bool,
    },
    /// `cargo xtask hil [--cpu m4|m7]`, holding the core.
    Hil(fw::Cpu),
    /// `cargo xtask serve [--port N]`, holding the port.
    Serve(u16),
    /// `cargo xtask web [--e2e]`, holding whether to run the end-to-end tests too.
    Web {
        /// Serve the page and run the browser end-to-end tests after the build.
        e2e: bool,
    },
    /// `cargo xtask help`.
    Help,
}

fn main() -> ExitCode {
    // Safety net: a panic (say, stdout closed under `println!`) still ends as one
    // `error:` line rather than a stack trace, as RUST_BACKTRACE is often set.
    std::panic::set_hook(Box::new(|info| {
        let message = info.payload_as_str().unwrap_or("unexpected panic");
        match info.location() {
            Some(at) => eprintln!("error: {message} (xtask panicked at {at})"),
            None => eprintln!("error: {message} (xtask panicked)"),
        }
    }));
    match try_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // `{:#}` joins the context chain into one line, which is what the user should see.
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

/// Parses the arguments, moves to the workspace root and runs the requested task.
fn try_main() -> Result<()> {
    let task = absolute_scenario_path(parse_args(std::env::args().skip(1))?)?;
    // Every path used by the tasks (target/, tests/golden) is relative to the workspace
    // root, so they work no matter where `cargo xtask` was started from.
    let root = workspace_root();
    std::env::set_current_dir(root).with_context(|| format!("cannot enter the workspace root {}", root.display()))?;
    match task {
        Task::Setup => setup::setup().map(drop),
        Task::Test => test::test(),
        Task::Bench(extra) => bench::bench(&extra),
        Task::Golden => golden::golden(),
        Task::Fuzz { runs, targets } => {
            setup::cargo_fuzz()?;
            fuzz::fuzz(runs, &targets)
        }
        Task::Fw => fw::fw(),
        Task::Px4 { dshot, upload } => px4::px4(dshot, upload.as_deref()),
        Task::Pil { scenario, cpu, bench: _, hil: true } => fw::hil(&scenario, cpu),
        Task::Pil { scenario, cpu, bench, hil: false } => fw::pil(&scenario, cpu, bench),
        Task::Hil(cpu) => fw::hil_presets(cpu),
        Task::Serve(port) => serve::serve(port),
        Task::Web { e2e } => build_web(e2e),
        Task::Help => print_usage(),
    }
}

/// A scenario file named relative to where `cargo xtask` was started, made absolute
/// before the task moves to the workspace root.
fn absolute_scenario_path(task: Task) -> Result<Task> {
    match task {
        Task::Pil { scenario: fw::ScenarioSource::File(path), cpu, bench, hil } if path.is_relative() => {
            let here = std::env::current_dir().context("cannot read the current directory")?;
            Ok(Task::Pil { scenario: fw::ScenarioSource::File(here.join(path)), cpu, bench, hil })
        }
        other => Ok(other),
    }
}

/// Prints [`USAGE`]; a reader that stops early (`cargo xtask help | head -1`) is fine.
fn print_usage() -> Result<()> {
    match writeln!(std::io::stdout(), "{USAGE}") {
        Err(err) if err.kind() != ErrorKind::BrokenPipe => Err(err).context("cannot write the usage to stdout"),
        _ => Ok(()),
    }
}

/// The workspace root: this crate lives in `<root>/crates/xtask`.
fn workspace_root() -> &'static Path {
    let manifest_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest_dir.ancestors().nth(2).unwrap_or(manifest_dir)
}

/// Turns the arguments after the program name into a [`Task`].
fn parse_args(args: impl IntoIterator<Item = String>) -> Result<Task> {
    let mut args = args.into_iter();
    let Some(command) = args.next() else {
        bail!("no command given; expected one of: {COMMANDS} (see `cargo xtask help`)");
    };
    let rest: Vec<String> = args.collect();
    let task = match command.as_str() {
        "setup" => Task::Setup,
        "test" => Task::Test,
        "bench" => return parse_bench_args(&rest),
        "pil" => return parse_pil_args(&rest),
        "fuzz" => return parse_fuzz_args(&rest),
        "serve" => return parse_serve_args(&rest),
        "hil" => return parse_hil_args(&rest),
        "px4" => return px4::parse_args(&rest).map(|(dshot, upload)| Task::Px4 { dshot, upload }),
        "web" => return parse_web_args(&rest),
        "golden" => Task::Golden,
        "fw" => Task::Fw,
        "help" | "-h" | "--help" => Task::Help,
        other => bail!("unknown command `{other}`; expected one of: {COMMANDS}"),
    };
    if let Some(extra) = rest.first() {
        bail!("`{command}` takes no arguments, got `{extra}`");
    }
    Ok(task)
}

/// `bench` only forwards what comes after `--`, so a typo is not silently handed to
/// the benchmark harness as a filter.
fn parse_bench_args(rest: &[String]) -> Result<Task> {
    match rest.split_first() {
        None => Ok(Task::Bench(Vec::new())),
        Some((sep, extra)) if sep == "--" => Ok(Task::Bench(extra.to_vec())),
        Some((other, _)) => {
            bail!("unexpected argument `{other}` for `bench`; pass benchmark arguments after `--`")
        }
    }
}

/// `pil` takes one scenario (a FILE or `--preset NAME`), optionally `--cpu m4|m7` and
/// `--bench` or `--hil`.
fn parse_pil_args(rest: &[String]) -> Result<Task> {
    let mut scenario = None;
    let mut cpu = fw::Cpu::M4;
    let mut bench = false;
    let mut hil = false;
    let mut args = rest.iter();
    while let Some(arg) = args.next() {
        let next = match arg.as_str() {
            "--preset" => {
                let name = args.next().context("`--preset` needs a NAME")?;
                fw::ScenarioSource::Preset(name.clone())
            }
            "--cpu" => {
                let name = args.next().context("`--cpu` needs m4 or m7")?;
                cpu = fw::Cpu::parse(name).with_context(|| format!("unknown cpu `{name}`; expected m4 or m7"))?;
                continue;
            }
            "--bench" => {
                bench = true;
                continue;
            }
            "--hil" => {
                hil = true;
                continue;
            }
            flag if flag.starts_with('-') => bail!("unexpected argument `{flag}` for `pil`"),
            file => fw::ScenarioSource::File(PathBuf::from(file)),
        };
        if scenario.replace(next).is_some() {
            bail!("`pil` runs one scenario: give a FILE or --preset NAME, not both");
        }
    }
    let scenario = scenario.context("`pil` needs a scenario FILE or --preset NAME")?;
    if bench && hil {
        bail!("`pil` either profiles (--bench) or flies in the loop (--hil), not both");
    }
    Ok(Task::Pil { scenario, cpu, bench, hil })
}

/// `fuzz` takes `--runs N` (inputs per target) and `--target T` (one target).
fn parse_fuzz_args(rest: &[String]) -> Result<Task> {
    let (mut runs, mut targets) = (fuzz::DEFAULT_RUNS, fuzz::TARGETS.to_vec());
    let mut args = rest.iter();
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--runs" => {
                let n = args.next().context("`--runs` needs a number of inputs, e.g. `--runs 10000`")?;
                runs = n
                    .parse()
                    .ok()
                    .filter(|&n| n > 0)
                    .with_context(|| format!("`--runs` takes a positive number, got `{n}`"))?;
            }
            "--target" => {
                let name = args.next().context("`--target` needs a target name")?;
                let known = fuzz::TARGETS.iter().find(|t| *t == name);
                let target = known.with_context(|| {
                    format!("unknown fuzz target `{name}`; expected one of: {}", fuzz::TARGETS.join(", "))
                })?;
                targets = vec![*target];
            }
            other => bail!("unexpected argument `{other}` for `fuzz`; the options are `--runs N` and `--target T`"),
        }
    }
    Ok(Task::Fuzz { runs, targets })
}

/// `hil` takes an optional `--cpu m4|m7`.
fn parse_hil_args(rest: &[String]) -> Result<Task> {
    match rest {
        [] => Ok(Task::Hil(fw::Cpu::M4)),
        [flag, cpu] if flag == "--cpu" => {
            fw::Cpu::parse(cpu).map(Task::Hil).with_context(|| format!("`--cpu` takes m4 or m7, got `{cpu}`"))
        }
        [other, ..] => bail!("unexpected argument `{other}` for `hil`; the only option is `--cpu m4|m7`"),
    }
}

/// `serve` takes an optional `--port N`.
fn parse_serve_args(rest: &[String]) -> Result<Task> {
    match rest {
        [] => Ok(Task::Serve(serve::DEFAULT_PORT)),
        [flag, port] if flag == "--port" => match port.parse::<u16>() {
            Ok(port) if port > 0 => Ok(Task::Serve(port)),
            _ => bail!("`--port` takes a port number from 1 to 65535, got `{port}`"),
        },
        [flag] if flag == "--port" => bail!("`--port` needs a port number, e.g. `--port 8081`"),
        [other, ..] => bail!("unexpected argument `{other}` for `serve`; the only option is `--port N`"),
    }
}

/// `web` takes `--e2e` or nothing.
fn parse_web_args(rest: &[String]) -> Result<Task> {
    match rest {
        [] => Ok(Task::Web { e2e: false }),
        [flag] if flag == "--e2e" => Ok(Task::Web { e2e: true }),
        [other, ..] => bail!("unexpected argument `{other}` for `web`; the only option is `--e2e`"),
    }
}

/// `cargo xtask web [--e2e]`: setup, then the release build of the wasm package into
/// www/pkg; with `--e2e` the browser end-to-end tests against it, as `cargo xtask test`
/// runs them.
fn build_web(e2e: bool) -> Result<()> {
    let toolchain = setup::setup().context("setup failed")?;
    let mode = toolchain.wasm_mode()?;
    if !e2e {
        return web::build(mode);
    }
    let passed = web::e2e(mode)?;
    println!("web: {passed} end-to-end tests passed");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Task> {
        parse_args(args.iter().map(ToString::to_string))
    }

    #[test]
    fn parses_each_command() {
        assert_eq!(parse(&["setup"]).unwrap(), Task::Setup);
        assert_eq!(parse(&["test"]).unwrap(), Task::Test);
        assert_eq!(parse(&["golden"]).unwrap(), Task::Golden);
        assert_eq!(parse(&["fw"]).unwrap(), Task::Fw);
        assert_eq!(parse(&["px4", "--dshot"]).unwrap(), Task::Px4 { dshot: true, upload: None });
        assert_eq!(parse(&["hil"]).unwrap(), Task::Hil(fw::Cpu::M4));
        assert_eq!(parse(&["hil", "--cpu", "m7"]).unwrap(), Task::Hil(fw::Cpu::M7));
        assert!(parse(&["hil", "--cpu", "m3"]).is_err());
        assert_eq!(parse(&["web"]).unwrap(), Task::Web { e2e: false });
        assert_eq!(parse(&["web", "--e2e"]).unwrap(), Task::Web { e2e: true });
        assert!(parse(&["web", "--fast"]).is_err());
        assert_eq!(parse(&["help"]).unwrap(), Task::Help);
        assert_eq!(parse(&["--help"]).unwrap(), Task::Help);
    }

    #[test]
    fn bench_forwards_args_after_double_dash() {
        assert_eq!(parse(&["bench"]).unwrap(), Task::Bench(vec![]));
        assert_eq!(
            parse(&["bench", "--", "--save-baseline", "main"]).unwrap(),
            Task::Bench(vec!["--save-baseline".into(), "main".into()])
        );
        assert!(parse(&["bench", "plant"]).is_err());
    }

    #[test]
    fn pil_takes_one_scenario_and_a_cpu() {
        use fw::{Cpu, ScenarioSource};
        assert_eq!(
            parse(&["pil", "--preset", "paper-fig6"]).unwrap(),
            Task::Pil { scenario: ScenarioSource::Preset("paper-fig6".into()), cpu: Cpu::M4, bench: false, hil: false }
        );
        assert_eq!(
            parse(&["pil", "my.toml", "--cpu", "m7", "--bench"]).unwrap(),
            Task::Pil { scenario: ScenarioSource::File("my.toml".into()), cpu: Cpu::M7, bench: true, hil: false }
        );
        assert_eq!(
            parse(&["pil", "--hil", "--preset", "aela-crowded"]).unwrap(),
            Task::Pil {
                scenario: ScenarioSource::Preset("aela-crowded".into()),
                cpu: Cpu::M4,
                bench: false,
                hil: true
            }
        );
        assert!(parse(&["pil", "--preset", "hover", "--hil", "--bench"]).is_err());
        assert!(parse(&["pil"]).is_err());
        assert!(parse(&["pil", "a.toml", "--preset", "hover"]).is_err());
        assert!(parse(&["pil", "--preset"]).is_err());
        assert!(parse(&["pil", "a.toml", "--cpu", "m0"]).is_err());
        assert!(parse(&["pil", "--fast", "a.toml"]).is_err());
        assert!(parse(&["fw", "extra"]).is_err());
    }

    #[test]
    fn fuzz_takes_runs_and_one_target() {
        let all = fuzz::TARGETS.to_vec();
        assert_eq!(parse(&["fuzz"]).unwrap(), Task::Fuzz { runs: 1_000_000, targets: all.clone() });
        assert_eq!(parse(&["fuzz", "--runs", "500"]).unwrap(), Task::Fuzz { runs: 500, targets: all });
        assert_eq!(
            parse(&["fuzz", "--target", "share_link", "--runs", "7"]).unwrap(),
            Task::Fuzz { runs: 7, targets: vec!["share_link"] }
        );
        for bad in [
            &["fuzz", "--runs"][..],
            &["fuzz", "--runs", "0"],
            &["fuzz", "--runs", "many"],
            &["fuzz", "--target", "x"],
            &["fuzz", "x"],
        ] {
            assert!(parse(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn serve_takes_an_optional_port() {
        assert_eq!(parse(&["serve"]).unwrap(), Task::Serve(8080));
        assert_eq!(parse(&["serve", "--port", "9000"]).unwrap(), Task::Serve(9000));
        for bad in
            [&["serve", "--port"][..], &["serve", "--port", "0"], &["serve", "--port", "http"], &["serve", "9000"]]
        {
            assert!(parse(bad).is_err(), "{bad:?}");
        }
        let message = parse(&["serve", "--port", "99999"]).unwrap_err().to_string();
        assert!(message.contains("1 to 65535"), "{message}");
    }

    #[test]
    fn rejects_unknown_missing_and_extra_args() {
        let unknown = parse(&["tset"]).unwrap_err().to_string();
        assert!(unknown.contains("unknown command `tset`"), "{unknown}");
        assert!(unknown.contains(COMMANDS), "{unknown}");
        assert!(parse(&[]).is_err());
        assert!(parse(&["test", "--fast"]).is_err());
    }

    #[test]
    fn workspace_root_holds_the_workspace_manifest() {
        assert!(workspace_root().join("crates/xtask/Cargo.toml").is_file());
    }
}
