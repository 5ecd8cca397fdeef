//! `cargo xtask fw` and `cargo xtask pil`, and the firmware steps of `cargo xtask test`:
//! building the Pixhawk 4 binary and the processor-in-the-loop binary, their sizes
//! against the board, running scenarios under QEMU and comparing them with the native
//! run, and the instruction counts of one flight-code step.

use std::fmt;
use std::fs;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, bail, ensure};

use crate::cmd::{cargo, output_with_timeout, probe, run_with_timeout};
use crate::setup::{self, CrossMode};

/// The firmware crate, outside the workspace.
pub const FIRMWARE_DIR: &str = "crates/quadftc-firmware";
/// The firmware's target.
pub const THUMB: &str = "thumbv7em-none-eabihf";
/// Where the firmware's builds go, one directory per CPU: the CPU is a rustc flag, and
/// a change of flags in a shared directory would rebuild everything, while the board
/// binary and the Cortex-M7 processor-in-the-loop binary share `core` and the flight code.
const FIRMWARE_TARGET_DIR: &str = "target/firmware";
/// Where scenarios are staged for QEMU: a relative path without spaces or commas,
/// which QEMU's `-semihosting-config arg=` and the guest's argument split would mangle.
const SCENARIO_DIR: &str = "target/firmware/scenarios";
/// The presets' TOML files; `cargo xtask pil --preset NAME` reads `NAME.toml`.
const PRESET_DIR: &str = "crates/quadftc-sim/presets";

/// A firmware build (the first, with `core` built from source, takes about a
/// minute on a quiet machine and up to 15 on a loaded one), the native release
/// build of the CLI and one run, or the firmware's host tests;
/// [`BUILD_TIMEOUT_ENV`] overrides it.
const BUILD_TIMEOUT: Duration = Duration::from_secs(900);
/// The environment variable that sets [`BUILD_TIMEOUT`] in seconds.
pub const BUILD_TIMEOUT_ENV: &str = "QUADFTC_BUILD_TIMEOUT_S";
/// One scenario under QEMU: a 20 s flight takes about 3 s on the Cortex-M4F, and
/// minutes on a loaded machine; [`QEMU_TIMEOUT_ENV`] overrides it.
const QEMU_TIMEOUT: Duration = Duration::from_secs(300);
/// The environment variable that sets [`QEMU_TIMEOUT`] in seconds.
pub const QEMU_TIMEOUT_ENV: &str = "QUADFTC_QEMU_TIMEOUT_S";

/// How long one run under QEMU may take: [`QEMU_TIMEOUT_ENV`]'s seconds, or [`QEMU_TIMEOUT`].
fn qemu_timeout() -> Result<Duration> {
    timeout_from(QEMU_TIMEOUT_ENV, std::env::var(QEMU_TIMEOUT_ENV).ok().as_deref(), QEMU_TIMEOUT)
}

/// How long a build may take: [`BUILD_TIMEOUT_ENV`]'s seconds, or [`BUILD_TIMEOUT`].
fn build_timeout() -> Result<Duration> {
    timeout_from(BUILD_TIMEOUT_ENV, std::env::var(BUILD_TIMEOUT_ENV).ok().as_deref(), BUILD_TIMEOUT)
}

/// The timeout `value` (of the environment variable `name`) sets, or `default` without one.
fn timeout_from(name: &str, value: Option<&str>, default: Duration) -> Result<Duration> {
    match value {
        None => Ok(default),
        Some(text) => {
            let seconds: u64 = text
                .trim()
                .parse()
                .ok()
                .filter(|&s| s > 0)
                .with_context(|| format!("{name}={text}: not a whole number of seconds above 0"))?;
            Ok(Duration::from_secs(seconds))
        }
    }
}

/// Flash of the Pixhawk 4's STM32F765II `[bytes]`.
pub const BOARD_FLASH_BYTES: u64 = 2048 * 1024;
/// RAM of the STM32F765II (DTCM and SRAM1/2) `[bytes]`.
pub const BOARD_RAM_BYTES: u64 = 512 * 1024;
/// The board binary may use at most this fraction of flash and of RAM, leaving the rest
/// for what a flying vehicle adds (drivers, logging, parameters, stacks).
const BOARD_USE_LIMIT: f64 = 0.5;

/// Instructions one flight-code step may take: 10 % of a 400 Hz cycle is 250 µs, which
/// is 54,000 cycles of the Pixhawk 4's 216 MHz Cortex-M7, counted at one cycle per
/// instruction (the M7 issues up to two per cycle; flash wait states hidden by its
/// caches and 14-cycle divisions cost more, and one is the usual average).
pub const STEP_BUDGET_INSTRUCTIONS: u64 = 54_000;

/// The presets that `cargo xtask test` runs under QEMU: section 5's, an emergency
/// landing among buildings and people (the companion computer's site detection and the
/// emergency logic run on the microcontroller too), and a safe crash steered with yaw
/// given up (the reduced-attitude law and the traded mixer).
pub const PIL_PRESETS: [&str; 6] =
    ["paper-fig6", "paper-fig7-30pct", "paper-fig7-40pct", "paper-fig7-50pct", "aela-crowded", "aela-safe-crash"];
/// The presets `cargo xtask hil` flies in hardware-in-the-loop mode (the plant on the
/// host, the flight code under QEMU, over MAVLink): a fault identified and flown
/// through, an emergency landing with the companion's reports, and a second rotor
/// lost and the safe crash. The firmware library's host tests fly all three through
/// the same firmware code and exchange, without QEMU.
pub const HIL_PRESETS: [&str; 3] = ["paper-fig6", "aela-crowded", "aela-second-fault"];
/// The one of [`HIL_PRESETS`] that `cargo xtask test` flies under QEMU (a full flight
/// through QEMU's UART takes about 4 s of wall time per simulated second): the one
/// whose exchange carries the most (GPS, sonar and the companion's reports; a fault
/// identified, a second one, the emergency logic's safe crash).
pub const HIL_TEST_PRESET: &str = "aela-second-fault";
/// The presets the step benchmark profiles: a fault, its identification and GPS fixes;
/// an emergency landing, whose steps also rank sites and plan trajectories; one that
/// searches for a site first, planning each leg of the search; one whose search fails
/// and plans the descent to the emptiest area; a loss beyond the limit, whose
/// decision plans the steer; a propeller gone, whose steps search for the
/// relaxed-hover equilibrium and fly it; the same over the crowded square,
/// landed in relaxed hover (the emergency logic and the spin in one step);
/// two opposite rotors gone one after the other, the second found and
/// measured in the spin and the equilibrium searched again on two rotors;
/// and two adjacent rotors gone, whose search finds no equilibrium. Each
/// profiled run is also compared with the native one, bit for bit.
pub const BENCH_PRESETS: [&str; 9] = [
    "paper-fig6",
    "aela-crowded",
    "aela-search",
    "aela-nowhere",
    "aela-safe-crash",
    "prop-lost-hover",
    "aela-prop-lost",
    "two-opposite-lost",
    "two-adjacent-lost",
];

/// The two cores QEMU emulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cpu {
    /// Cortex-M4F (single-precision FPU) on QEMU's mps2-an386.
    M4,
    /// Cortex-M7 (double-precision FPU, the Pixhawk 4's core) on QEMU's mps2-an500.
    M7,
}

impl Cpu {
    /// Both, in the order the steps run.
    pub const ALL: [Cpu; 2] = [Cpu::M4, Cpu::M7];

    /// rustc's name of the core, for `-C target-cpu`.
    fn rustc_cpu(self) -> &'static str {
        match self {
            Cpu::M4 => "cortex-m4",
            Cpu::M7 => "cortex-m7",
        }
    }

    /// QEMU's machine with this core.
    fn machine(self) -> &'static str {
        match self {
            Cpu::M4 => "mps2-an386",
            Cpu::M7 => "mps2-an500",
        }
    }

    /// The short name used in target directories and on the command line.
    pub fn short(self) -> &'static str {
        match self {
            Cpu::M4 => "m4",
            Cpu::M7 => "m7",
        }
    }

    /// Parses `m4` or `m7`.
    pub fn parse(name: &str) -> Option<Cpu> {
        Cpu::ALL.into_iter().find(|cpu| cpu.short() == name)
    }
}

impl fmt::Display for Cpu {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Cpu::M4 => "Cortex-M4F",
            Cpu::M7 => "Cortex-M7",
        })
    }
}

/// One of the firmware's binaries, built for one core.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Binary {
    /// The Pixhawk 4 board binary (Cortex-M7), PWM ESCs.
    Board,
    /// The same for DShot600 ESCs (feature `dshot`).
    BoardDshot,
    /// The board binary linked after PX4's bootloader, for PWM or (`dshot`) DShot600 ESCs.
    BoardAfterPx4Bootloader {
        /// DShot600 rather than PWM.
        dshot: bool,
    },
    /// The processor-in-the-loop binary.
    Pil(Cpu),
}

impl Binary {
    fn name(self) -> &'static str {
        match self {
            Binary::Board | Binary::BoardDshot | Binary::BoardAfterPx4Bootloader { .. } => "pixhawk4",
            Binary::Pil(_) => "pil",
        }
    }

    /// The crate features that select it.
    fn features(self) -> &'static str {
        match self {
            Binary::Board => "pixhawk4",
            Binary::BoardDshot => "pixhawk4,dshot",
            Binary::BoardAfterPx4Bootloader { dshot: false } => "pixhawk4,px4-bootloader",
            Binary::BoardAfterPx4Bootloader { dshot: true } => "pixhawk4,dshot,px4-bootloader",
            Binary::Pil(_) => "pil",
        }
    }

    fn cpu(self) -> Cpu {
        match self {
            Binary::Board | Binary::BoardDshot | Binary::BoardAfterPx4Bootloader { .. } => Cpu::M7,
            Binary::Pil(cpu) => cpu,
        }
    }

    fn target_dir(self, root: &Path) -> PathBuf {
        root.join(FIRMWARE_TARGET_DIR).join(self.cpu().short())
    }

    fn label(self) -> String {
        match self {
            Binary::Board => "pixhawk4 (Cortex-M7)".into(),
            Binary::BoardDshot => "pixhawk4 dshot (M7)".into(),
            Binary::BoardAfterPx4Bootloader { dshot: false } => "pixhawk4 px4-bl (M7)".into(),
            Binary::BoardAfterPx4Bootloader { dshot: true } => "pixhawk4 dshot px4-bl".into(),
            Binary::Pil(cpu) => format!("pil ({cpu})"),
        }
    }
}

/// Builds a binary and returns the path of its ELF file.
fn build(mode: CrossMode, binary: Binary) -> Result<PathBuf> {
    let root = std::env::current_dir().context("cannot read the current directory")?;
    let target_dir = binary.target_dir(&root);
    let target_dir_arg = target_dir.to_string_lossy().into_owned();
    let features = binary.features();
    let mut cmd = mode.cargo_build_into(
        &["--release", "--locked", "--features", features, "--bin", binary.name(), "--target-dir", &target_dir_arg],
        THUMB,
    );
    cmd.current_dir(FIRMWARE_DIR).env("RUSTFLAGS", format!("-C target-cpu={}", binary.cpu().rustc_cpu()));
    run_with_timeout(&mut cmd, build_timeout()?).with_context(|| format!("building {}", binary.label()))?;
    Ok(target_dir.join(THUMB).join("release").join(binary.name()))
}

/// Builds the processor-in-the-loop binary for `cpu` and returns the path of its ELF
/// file: the browser's "Connect a board" test flies its `hil` mode.
pub fn build_pil(mode: CrossMode, cpu: Cpu) -> Result<PathBuf> {
    build(mode, Binary::Pil(cpu))
}

/// Builds the board binary linked after PX4's bootloader (for DShot600 ESCs with
/// `dshot`) and returns the path of its ELF file, which the other board builds share.
pub fn build_board_after_px4_bootloader(mode: CrossMode, dshot: bool) -> Result<PathBuf> {
    build(mode, Binary::BoardAfterPx4Bootloader { dshot })
}

/// The sizes `size` reports: code and constants, initialised data, zeroed data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sizes {
    /// Allocated, read-only sections (vector table, code, constants) `[bytes]`.
    pub text: u64,
    /// Allocated, writable sections with contents (their image is in flash too) `[bytes]`.
    pub data: u64,
    /// Allocated, writable sections without contents `[bytes]`.
    pub bss: u64,
}

impl Sizes {
    /// What flash holds: code, constants and the initial values of `.data`.
    pub fn flash(&self) -> u64 {
        self.text + self.data
    }

    /// Static RAM: `.data` and `.bss` (the stack comes on top, from the rest).
    pub fn ram(&self) -> u64 {
        self.data + self.bss
    }
}

/// Section sizes of a 32-bit little-endian ELF file, summed the way Berkeley `size`
/// does: allocated sections only, by their write flag and whether they have contents.
pub fn elf_sizes(elf: &[u8]) -> Result<Sizes> {
    const SHF_WRITE: u32 = 0x1;
    const SHF_ALLOC: u32 = 0x2;
    const SHT_NOBITS: u32 = 8;
    ensure!(elf.len() >= 52 && elf[..4] == *b"\x7fELF", "not an ELF file");
    ensure!(elf[4] == 1 && elf[5] == 1, "not a 32-bit little-endian ELF file");
    let u16_at = |at: usize| elf.get(at..at + 2).map(|b| u16::from_le_bytes([b[0], b[1]]));
    let u32_at = |at: usize| elf.get(at..at + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    let truncated = || anyhow::anyhow!("truncated ELF file");
    let section_headers = u32_at(0x20).ok_or_else(truncated)? as usize;
    let entry_size = usize::from(u16_at(0x2E).ok_or_else(truncated)?);
    let count = usize::from(u16_at(0x30).ok_or_else(truncated)?);
    let mut sizes = Sizes::default();
    for i in 0..count {
        let at = section_headers + i * entry_size;
        let kind = u32_at(at + 4).ok_or_else(truncated)?;
        let flags = u32_at(at + 8).ok_or_else(truncated)?;
        let size = u64::from(u32_at(at + 20).ok_or_else(truncated)?);
        if flags & SHF_ALLOC == 0 {
            continue;
        }
        if flags & SHF_WRITE == 0 {
            sizes.text += size;
        } else if kind == SHT_NOBITS {
            sizes.bss += size;
        } else {
            sizes.data += size;
        }
    }
    Ok(sizes)
}

/// `part` of `whole` as a percentage.
fn percent(part: u64, whole: u64) -> f64 {
    100.0 * part as f64 / whole as f64
}

/// `cargo xtask fw`: builds the board binary (linked after PX4's bootloader, for DShot
/// ESCs, then for PWM ones, which is the one left at the binary's path), both
/// processor-in-the-loop binaries, prints their sizes and checks that each board binary
/// fits the board with room left, and that the one after the bootloader makes an image
/// that starts at the bootloader's application address.
pub fn fw() -> Result<()> {
    build_and_check(setup::cross_mode(THUMB)?)
}

/// The body of `cargo xtask fw`, for a known toolchain mode.
pub fn build_and_check(mode: CrossMode) -> Result<()> {
    let mut rows = Vec::new();
    // Both board builds link to the same path; each is measured right after its build.
    let binaries = [
        Binary::BoardAfterPx4Bootloader { dshot: false },
        Binary::BoardDshot,
        Binary::Board,
        Binary::Pil(Cpu::M4),
        Binary::Pil(Cpu::M7),
    ];
    for binary in binaries {
        let elf = build(mode, binary)?;
        let bytes = fs::read(&elf).with_context(|| format!("cannot read {}", elf.display()))?;
        let sizes = elf_sizes(&bytes).with_context(|| elf.display().to_string())?;
        if matches!(binary, Binary::BoardAfterPx4Bootloader { .. }) {
            let (origin, max_bytes) = (crate::px4::APP_LOAD_ADDRESS, crate::px4::FMU_V5_IMAGE_MAX_BYTES as usize);
            let image = crate::px4::flash_image(&bytes, origin, max_bytes).context(binary.label())?;
            println!(
                "{}: an image of {} bytes from {:#010x}",
                binary.label(),
                image.len(),
                crate::px4::APP_LOAD_ADDRESS
            );
        }
        rows.push((binary, sizes));
    }
    println!("{:<22} {:>9} {:>7} {:>9}", "binary", "text", "data", "bss");
    for (binary, sizes) in &rows {
        println!("{:<22} {:>9} {:>7} {:>9}", binary.label(), sizes.text, sizes.data, sizes.bss);
    }
    let on_board = |binary: &Binary| !matches!(binary, Binary::Pil(_));
    for (binary, sizes) in rows.iter().filter(|(binary, _)| on_board(binary)) {
        println!("{}", board_fit_line(binary.label(), sizes));
        check_board_fit(sizes).with_context(|| binary.label())?;
    }
    Ok(())
}

/// The line that puts a board binary's use against the STM32F765II.
fn board_fit_line(label: String, board: &Sizes) -> String {
    format!(
        "{label} on the STM32F765II: flash {} of {} bytes ({:.1} %), static RAM {} of {} bytes ({:.1} %)",
        board.flash(),
        BOARD_FLASH_BYTES,
        percent(board.flash(), BOARD_FLASH_BYTES),
        board.ram(),
        BOARD_RAM_BYTES,
        percent(board.ram(), BOARD_RAM_BYTES)
    )
}

/// Fails unless the board binary uses at most [`BOARD_USE_LIMIT`] of flash and of RAM.
fn check_board_fit(board: &Sizes) -> Result<()> {
    let limit = |whole: u64| (whole as f64 * BOARD_USE_LIMIT) as u64;
    ensure!(board.flash() > 0, "the board binary has no code");
    ensure!(
        board.flash() <= limit(BOARD_FLASH_BYTES) && board.ram() <= limit(BOARD_RAM_BYTES),
        "the board binary uses more than {:.0} % of the board's flash or RAM",
        BOARD_USE_LIMIT * 100.0
    );
    Ok(())
}

/// Where a scenario comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScenarioSource {
    /// A scenario file (TOML, or JSON when it ends in `.json`).
    File(PathBuf),
    /// A preset by name.
    Preset(String),
}

/// Copies the scenario into [`SCENARIO_DIR`] and returns its path relative to the root,
/// which is how the guest names it.
fn stage(source: &ScenarioSource) -> Result<String> {
    let (from, name) = match source {
        ScenarioSource::File(path) => {
            let extension =
                if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) { "json" } else { "toml" };
            (path.clone(), format!("scenario.{extension}"))
        }
        ScenarioSource::Preset(name) => {
            let path = Path::new(PRESET_DIR).join(format!("{name}.toml"));
            if !path.is_file() {
                bail!("unknown preset `{name}`; the presets are: {}", preset_names()?.join(", "));
            }
            (path, format!("{name}.toml"))
        }
    };
    fs::create_dir_all(SCENARIO_DIR).with_context(|| format!("cannot create {SCENARIO_DIR}"))?;
    let staged = format!("{SCENARIO_DIR}/{name}");
    fs::copy(&from, &staged).with_context(|| format!("cannot copy {} to {staged}", from.display()))?;
    Ok(staged)
}

/// The preset names, from the files in [`PRESET_DIR`].
fn preset_names() -> Result<Vec<String>> {
    let mut names: Vec<String> = fs::read_dir(PRESET_DIR)
        .with_context(|| format!("cannot list {PRESET_DIR}"))?
        .flatten()
        .filter_map(|entry| entry.file_name().to_string_lossy().strip_suffix(".toml").map(String::from))
        .collect();
    names.sort();
    Ok(names)
}

/// Runs the processor-in-the-loop binary under QEMU: `pil <mode> <scenario>`, with
/// `-icount` for the benchmark. Returns its stdout.
fn qemu(cpu: Cpu, elf: &Path, mode: &str, scenario: &str) -> Result<String> {
    let mut cmd = Command::new("qemu-system-arm");
    cmd.args(["-machine", cpu.machine(), "-nographic", "-monitor", "none", "-serial", "none"]);
    if mode == "bench" {
        // 64 ns of virtual time per instruction: SysTick (at the machine's 25 MHz)
        // counts 1.6 ticks per instruction, and the calibration measures exactly that.
        cmd.args(["-icount", "shift=6"]);
    }
    cmd.arg("-semihosting-config")
        .arg(format!("enable=on,target=native,arg=pil,arg={mode},arg={scenario}"))
        .arg("-kernel")
        .arg(elf);
    output_with_timeout(&mut cmd, qemu_timeout()?)
        .with_context(|| format!("running {scenario} on the {cpu} under QEMU"))
}

/// A run's summary line and telemetry digest, from the guest's output or the native run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunResult {
    /// The summary JSON, one line.
    pub summary: String,
    /// The telemetry digest.
    pub digest: u64,
}

/// Parses the guest's `pil run` output: the summary line, then
/// `telemetry digest: <16 hex digits> over N records`.
pub fn parse_pil_output(out: &str) -> Result<RunResult> {
    let mut lines = out.lines().filter(|line| !line.trim().is_empty());
    let summary = lines.next().context("the guest printed no summary")?.to_string();
    ensure!(summary.starts_with('{'), "the guest's first line is not a JSON summary: {summary}");
    let digest_line = lines.next().context("the guest printed no telemetry digest")?;
    let hex = digest_line
        .strip_prefix("telemetry digest: ")
        .and_then(|rest| rest.split_whitespace().next())
        .with_context(|| format!("not a digest line: {digest_line}"))?;
    let digest = u64::from_str_radix(hex, 16).with_context(|| format!("not a hex digest: {hex}"))?;
    Ok(RunResult { summary, digest })
}

/// The telemetry digest of a CSV written by `quadftc run --out` (see
/// `quadftc_sim::telemetry::TelemetryDigest`): FNV-1a 64 over the little-endian bits
/// of every value, NaN taken as the one quiet NaN. The CSV's shortest round-trip
/// floats parse back to the very bits the run computed.
pub fn csv_digest(csv: &str) -> Result<u64> {
    const OFFSET_BASIS: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut hash = OFFSET_BASIS;
    for (number, line) in csv.lines().enumerate().skip(1) {
        for field in line.split(',') {
            let value: f64 =
                field.parse().with_context(|| format!("CSV line {}: `{field}` is not a number", number + 1))?;
            let bits = if value.is_nan() { f64::NAN.to_bits() } else { value.to_bits() };
            for byte in bits.to_le_bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(PRIME);
            }
        }
    }
    Ok(hash)
}

/// The native run of a preset, as the README's `cargo run --release -p quadftc-cli --
/// run --preset NAME --summary` makes it: the CLI's summary and the digest of its CSV.
fn native_run(preset: &str) -> Result<RunResult> {
    let csv = Path::new(FIRMWARE_TARGET_DIR).join("native").join(format!("{preset}.csv"));
    fs::create_dir_all(csv.parent().unwrap_or(Path::new("."))).context("cannot create the native output directory")?;
    let mut cmd = cargo();
    cmd.args(["run", "--quiet", "--release", "--locked", "-p", "quadftc-cli", "--", "run", "--preset", preset])
        .arg("--out")
        .arg(&csv)
        .arg("--summary");
    let out = output_with_timeout(&mut cmd, build_timeout()?).with_context(|| format!("running {preset} natively"))?;
    let summary = out.lines().find(|line| line.starts_with('{')).context("the CLI printed no summary")?.to_string();
    let text = fs::read_to_string(&csv).with_context(|| format!("cannot read {}", csv.display()))?;
    Ok(RunResult { summary, digest: csv_digest(&text)? })
}

/// `cargo xtask pil`: runs a scenario under QEMU on one core and prints its summary
/// (and the telemetry digest), or with `bench` the flight code's step in instructions.
pub fn pil(source: &ScenarioSource, cpu: Cpu, bench: bool) -> Result<()> {
    let mode = setup::cross_mode(THUMB)?;
    let elf = build(mode, Binary::Pil(cpu))?;
    let scenario = stage(source)?;
    let named = || match source {
        ScenarioSource::File(path) => format!("{} (staged as {scenario})", path.display()),
        ScenarioSource::Preset(name) => format!("preset {name}"),
    };
    if bench {
        let out = qemu(cpu, &elf, "bench", &scenario).with_context(named)?;
        print!("{out}");
        println!("{}", budget_line(cpu, &parse_bench_output(&out)?));
    } else {
        print!("{}", qemu(cpu, &elf, "run", &scenario).with_context(named)?);
    }
    Ok(())
}

/// The step counts against [`STEP_BUDGET_INSTRUCTIONS`], and as shares of a 400 Hz cycle.
fn budget_line(cpu: Cpu, counts: &StepCounts) -> String {
    let budget = STEP_BUDGET_INSTRUCTIONS;
    format!(
        "{cpu}: mean {} and max {} instructions per step against a budget of {budget} \
         (10 % of a 400 Hz cycle at 216 MHz, one cycle per instruction): mean {:.1} %, max {:.1} % of the cycle",
        counts.mean,
        counts.max,
        percent(counts.mean, budget) / 10.0,
        percent(counts.max, budget) / 10.0
    )
}

/// Test step: every preset of [`PIL_PRESETS`] under QEMU on `cpu` gives the native
/// summary, byte for byte, and the native telemetry digest (the flight code's outputs
/// and the plant's state, bit for bit, at every record).
pub fn check_determinism(mode: CrossMode, cpu: Cpu) -> Result<()> {
    let elf = build(mode, Binary::Pil(cpu))?;
    for preset in PIL_PRESETS {
        let scenario = stage(&ScenarioSource::Preset(preset.into()))?;
        let guest = parse_pil_output(&qemu(cpu, &elf, "run", &scenario)?)?;
        let native = native_run(preset)?;
        ensure!(
            guest.summary == native.summary,
            "{preset} on the {cpu}: the summary differs from the native run\n  qemu:   {}\n  native: {}",
            guest.summary,
            native.summary
        );
        ensure!(
            guest.digest == native.digest,
            "{preset} on the {cpu}: telemetry digest {:016x} differs from the native {:016x}",
            guest.digest,
            native.digest
        );
        println!("{preset} on the {cpu}: same summary as native, telemetry digest {:016x} identical", guest.digest);
    }
    Ok(())
}

/// A free loopback port: the system's choice for a listener that is then closed, so
/// that helpers running QEMU at the same time each get their own.
fn free_port() -> Result<u16> {
    let listener = TcpListener::bind("127.0.0.1:0").context("cannot bind a loopback port")?;
    Ok(listener.local_addr().context("the listener has no address")?.port())
}

/// Flies a staged scenario in hardware-in-the-loop mode: the guest's `pil hil` on
/// UART0, which QEMU serves on a loopback TCP port, and `quadftc hil --tcp` against
/// it. Returns the CLI's summary line and the digest of its CSV.
fn hil_run(cpu: Cpu, elf: &Path, scenario: &str) -> Result<RunResult> {
    let mut build = cargo();
    build.args(["build", "--quiet", "--release", "--locked", "-p", "quadftc-cli"]);
    run_with_timeout(&mut build, build_timeout()?).context("building the CLI")?;
    let port = free_port()?;
    let mut qemu = Command::new("qemu-system-arm");
    qemu.args(["-machine", cpu.machine(), "-nographic", "-monitor", "none"])
        .arg("-serial")
        .arg(format!("tcp:127.0.0.1:{port},server=on,wait=off"))
        .arg("-semihosting-config")
        .arg(format!("enable=on,target=native,arg=pil,arg=hil,arg={scenario}"))
        .arg("-kernel")
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    let mut guest = qemu.spawn().context("cannot start qemu-system-arm")?;
    let csv = Path::new(FIRMWARE_TARGET_DIR).join("hil").join(format!("{}.csv", scenario.replace('/', "_")));
    fs::create_dir_all(csv.parent().unwrap_or(Path::new("."))).context("cannot create the HIL output directory")?;
    let mut host = Command::new(Path::new("target").join("release").join("quadftc"));
    host.args(["hil", scenario, "--tcp"]).arg(format!("127.0.0.1:{port}")).arg("--summary").arg("--out").arg(&csv);
    let flown = qemu_timeout().and_then(|timeout| output_with_timeout(&mut host, timeout));
    // The guest serves until it is stopped; this is the process started above.
    let _ = guest.kill();
    let _ = guest.wait();
    let out = flown.with_context(|| format!("flying {scenario} on the {cpu} in the loop"))?;
    let summary = out.lines().find(|line| line.starts_with('{')).context("the CLI printed no summary")?.to_string();
    let text = fs::read_to_string(&csv).with_context(|| format!("cannot read {}", csv.display()))?;
    Ok(RunResult { summary, digest: csv_digest(&text)? })
}

/// `cargo xtask pil --hil`: flies a scenario with the plant on the host and the flight
/// code under QEMU, and prints the summary and the telemetry digest.
pub fn hil(source: &ScenarioSource, cpu: Cpu) -> Result<()> {
    let mode = setup::cross_mode(THUMB)?;
    let elf = build(mode, Binary::Pil(cpu))?;
    let run = hil_run(cpu, &elf, &stage(source)?)?;
    println!("{}", run.summary);
    println!("telemetry digest: {:016x}", run.digest);
    Ok(())
}

/// Test step ([`HIL_TEST_PRESET`]) and `cargo xtask hil` ([`HIL_PRESETS`]): each preset
/// flown in the loop, the flight code under QEMU on `cpu` and the plant on the host,
/// through MAVLink on a socket, gives the native summary byte for byte and the native
/// telemetry digest.
pub fn check_hil(mode: CrossMode, cpu: Cpu, presets: &[&str]) -> Result<()> {
    let elf = build(mode, Binary::Pil(cpu))?;
    for &preset in presets {
        let scenario = stage(&ScenarioSource::Preset(preset.into()))?;
        let flown = hil_run(cpu, &elf, &scenario)?;
        let native = native_run(preset)?;
        ensure!(
            flown.summary == native.summary,
            "{preset} in the loop on the {cpu}: the summary differs from the native run\n  hil:    {}\n  native: {}",
            flown.summary,
            native.summary
        );
        ensure!(
            flown.digest == native.digest,
            "{preset} in the loop on the {cpu}: telemetry digest {:016x} differs from the native {:016x}",
            flown.digest,
            native.digest
        );
        println!("{preset} in the loop on the {cpu}: same summary as native, telemetry digest {:016x}", flown.digest);
    }
    Ok(())
}

/// `cargo xtask hil [--cpu m4|m7]`: every preset of [`HIL_PRESETS`] in the loop.
pub fn hil_presets(cpu: Cpu) -> Result<()> {
    check_hil(setup::cross_mode(THUMB)?, cpu, &HIL_PRESETS)
}

/// The step profile the guest's `pil bench` prints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepCounts {
    /// Mean instructions per step.
    pub mean: u64,
    /// Most instructions of one step.
    pub max: u64,
    /// Steps measured.
    pub steps: u64,
}

/// Parses `flight step: mean N instructions, max M at t = T s, over K steps`.
pub fn parse_bench_output(out: &str) -> Result<StepCounts> {
    let line =
        out.lines().find(|line| line.starts_with("flight step: ")).context("the guest printed no step profile")?;
    let number_after = |key: &str| -> Result<u64> {
        let rest = line.split_once(key).with_context(|| format!("no `{key}` in: {line}"))?.1;
        let word = rest.split_whitespace().next().unwrap_or_default();
        word.parse().with_context(|| format!("`{word}` after `{key}` is not a count in: {line}"))
    };
    Ok(StepCounts { mean: number_after("mean ")?, max: number_after("max ")?, steps: number_after("over ")? })
}

/// Test step and benchmark: instruction counts of the flight code's step on `cpu` over
/// each of [`BENCH_PRESETS`], against [`STEP_BUDGET_INSTRUCTIONS`]: every step must fit,
/// on both cores. The profiled run's summary and telemetry digest must also be the
/// native run's, byte for byte and bit for bit (the check of [`check_determinism`],
/// for these presets at no second run under QEMU).
pub fn check_step_budget(mode: CrossMode, cpu: Cpu) -> Result<()> {
    let elf = build(mode, Binary::Pil(cpu))?;
    let budget = STEP_BUDGET_INSTRUCTIONS;
    for preset in BENCH_PRESETS {
        let scenario = stage(&ScenarioSource::Preset(preset.into()))?;
        let out = qemu(cpu, &elf, "bench", &scenario)?;
        print!("{out}");
        let counts = parse_bench_output(&out)?;
        ensure!(counts.steps > 1000, "{preset}: only {} steps were profiled", counts.steps);
        println!("{preset}: {}", budget_line(cpu, &counts));
        let guest = parse_pil_output(&out)?;
        let native = native_run(preset)?;
        ensure!(
            guest.summary == native.summary && guest.digest == native.digest,
            "{preset} profiled on the {cpu}: the run differs from the native one\n  qemu:   {} ({:016x})\n  native: {} ({:016x})",
            guest.summary,
            guest.digest,
            native.summary,
            native.digest
        );
        println!("{preset} on the {cpu}: same summary as native, telemetry digest {:016x} identical", guest.digest);
        ensure!(
            counts.max <= budget,
            "{preset}: the flight code's worst step on the {cpu}, {} instructions, exceeds its budget of {budget}",
            counts.max
        );
    }
    Ok(())
}

/// Test step: the firmware library's formatting, lints and unit tests, on the host.
/// Returns the test run's output, for counting its tests.
pub fn host_checks() -> Result<String> {
    let host = host_triple()?;
    let target_dir =
        std::env::current_dir().context("cannot read the current directory")?.join(FIRMWARE_TARGET_DIR).join("host");
    let target_dir = target_dir.to_string_lossy().into_owned();
    let in_firmware = |args: &[&str]| {
        let mut cmd = cargo();
        cmd.args(args).current_dir(FIRMWARE_DIR);
        cmd
    };
    if probe(cargo().args(["fmt", "--version"])).is_some() {
        run_with_timeout(&mut in_firmware(&["fmt", "--check"]), build_timeout()?)?;
    }
    // `gps`: the u-blox driver is the board's only, and tested here.
    let target_args = ["--locked", "--features", "sim,gps", "--target", &host, "--target-dir", &target_dir];
    if probe(cargo().args(["clippy", "--version"])).is_some() {
        let mut clippy = in_firmware(&["clippy", "--lib", "--tests"]);
        clippy.args(target_args).args(["--", "-D", "warnings"]);
        run_with_timeout(&mut clippy, build_timeout()?)?;
    }
    let mut test = in_firmware(&["test", "--lib"]);
    test.args(target_args);
    let out = output_with_timeout(&mut test, build_timeout()?)?;
    print!("{out}");
    Ok(out)
}

/// The host's target triple, from `rustc -vV`.
fn host_triple() -> Result<String> {
    let out = probe(Command::new("rustc").arg("-vV")).context("cannot run `rustc -vV`")?;
    out.lines()
        .find_map(|line| line.strip_prefix("host: "))
        .map(|host| host.trim().to_string())
        .context("`rustc -vV` names no host")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_timeout_is_its_default_unless_the_environment_says_otherwise() {
        for (name, default) in [(QEMU_TIMEOUT_ENV, QEMU_TIMEOUT), (BUILD_TIMEOUT_ENV, BUILD_TIMEOUT)] {
            assert_eq!(timeout_from(name, None, default).unwrap(), default);
            assert_eq!(timeout_from(name, Some(" 1200 "), default).unwrap(), Duration::from_secs(1200));
            for bad in ["0", "-5", "ten", "1.5", ""] {
                let error = timeout_from(name, Some(bad), default).unwrap_err().to_string();
                assert!(error.starts_with(&format!("{name}={bad}:")), "{error}");
            }
        }
        assert_eq!(QEMU_TIMEOUT, Duration::from_secs(300));
    }

    /// A minimal ELF32 header followed by section headers of (type, flags, size).
    fn elf_with_sections(sections: &[(u32, u32, u32)]) -> Vec<u8> {
        let mut elf = vec![0u8; 52];
        elf[..4].copy_from_slice(b"\x7fELF");
        elf[4] = 1;
        elf[5] = 1;
        elf[0x20..0x24].copy_from_slice(&52u32.to_le_bytes());
        elf[0x2E..0x30].copy_from_slice(&40u16.to_le_bytes());
        elf[0x30..0x32].copy_from_slice(&(sections.len() as u16).to_le_bytes());
        for &(kind, flags, size) in sections {
            let mut header = [0u8; 40];
            header[4..8].copy_from_slice(&kind.to_le_bytes());
            header[8..12].copy_from_slice(&flags.to_le_bytes());
            header[20..24].copy_from_slice(&size.to_le_bytes());
            elf.extend_from_slice(&header);
        }
        elf
    }

    #[test]
    fn elf_sizes_add_up_like_berkeley_size() {
        // .vector_table and .text (alloc + exec), .rodata (alloc), .data (alloc + write,
        // progbits), .bss (alloc + write, nobits), .debug_info (not allocated).
        let elf = elf_with_sections(&[
            (0, 0, 0),
            (1, 6, 1024),
            (1, 6, 70_000),
            (1, 2, 5000),
            (1, 3, 80),
            (8, 3, 3364),
            (1, 0, 99_999),
        ]);
        let sizes = elf_sizes(&elf).unwrap();
        assert_eq!(sizes, Sizes { text: 76_024, data: 80, bss: 3364 });
        assert_eq!((sizes.flash(), sizes.ram()), (76_104, 3444));
        assert!(elf_sizes(b"not an elf at all, but long enough to have a header of fifty-two bytes").is_err());
        assert!(elf_sizes(&elf[..60]).is_err(), "truncated section headers are refused");
    }

    #[test]
    fn the_board_must_leave_room() {
        assert!(check_board_fit(&Sizes { text: 78_608, data: 80, bss: 3364 }).is_ok());
        assert!(check_board_fit(&Sizes { text: 1_200_000, data: 0, bss: 0 }).is_err());
        assert!(check_board_fit(&Sizes { text: 1000, data: 0, bss: 300_000 }).is_err());
        assert!(check_board_fit(&Sizes::default()).is_err());
        assert!(
            board_fit_line("pixhawk4".into(), &Sizes { text: 1000, data: 48, bss: 0 })
                .contains("pixhawk4 on the STM32F765II: flash 1048 of 2097152 bytes (0.0 %)")
        );
    }

    #[test]
    fn guest_output_gives_the_summary_and_digest() {
        let out = "{\"crashed\":false}\ntelemetry digest: 9116e039a70aec62 over 2001 records\n";
        let run = parse_pil_output(out).unwrap();
        assert_eq!(run, RunResult { summary: "{\"crashed\":false}".into(), digest: 0x9116_e039_a70a_ec62 });
        assert!(parse_pil_output("error: no such file\n").is_err());
        assert!(parse_pil_output("{}\n").is_err());
    }

    #[test]
    fn the_csv_digest_matches_the_simulators_definition() {
        // Header skipped; 0.0 is eight zero bytes (each only multiplies by the prime);
        // every NaN spelling counts as the one quiet NaN.
        let mut by_hand = 0xcbf2_9ce4_8422_2325_u64;
        for _ in 0..8 {
            by_hand = by_hand.wrapping_mul(0x0000_0100_0000_01b3);
        }
        assert_eq!(csv_digest("t_s\n0.0\n").unwrap(), by_hand);
        assert_eq!(csv_digest("a,b\nNaN,1e-17\n").unwrap(), csv_digest("a,b\nNaN,0.00000000000000001\n").unwrap());
        assert_ne!(csv_digest("a\n0.1\n").unwrap(), csv_digest("a\n0.10000000000000002\n").unwrap());
        assert!(csv_digest("a\nx\n").is_err());
    }

    #[test]
    fn bench_output_gives_the_counts() {
        let out = "flight step: mean 17022 instructions, max 33972 at t = 5.20 s, over 2001 steps\nsystick ...\n";
        assert_eq!(parse_bench_output(out).unwrap(), StepCounts { mean: 17_022, max: 33_972, steps: 2001 });
        assert!(parse_bench_output("flight step: mean x instructions").is_err());
        let line = budget_line(Cpu::M7, &StepCounts { mean: 27_000, max: 54_000, steps: 2001 });
        assert!(line.ends_with("mean 5.0 %, max 10.0 % of the cycle"), "{line}");
    }

    #[test]
    fn cpus_parse_and_pick_their_machines() {
        assert_eq!(Cpu::parse("m4"), Some(Cpu::M4));
        assert_eq!(Cpu::parse("m7").map(Cpu::machine), Some("mps2-an500"));
        assert_eq!(Cpu::parse("m3"), None);
        assert_eq!(Binary::Board.cpu(), Cpu::M7);
        assert_eq!((Binary::BoardDshot.cpu(), Binary::BoardDshot.features()), (Cpu::M7, "pixhawk4,dshot"));
    }
}
