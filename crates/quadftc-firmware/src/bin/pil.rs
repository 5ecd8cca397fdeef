//! The processor-in-the-loop binary for QEMU's mps2-an386 (Cortex-M4F) and
//! mps2-an500 (Cortex-M7): reads a scenario from the host through
//! semihosting and either runs it (`pil run FILE`: the summary JSON of
//! `quadftc run --summary`, then the telemetry digest) or profiles the
//! flight code's step in instructions (`pil bench FILE`, under `-icount`),
//! or flies the scenario's flight code in hardware-in-the-loop mode
//! (`pil hil FILE`: the plant is the host's, over MAVLink on UART0, which
//! QEMU wires to a TCP socket; it serves until QEMU is stopped).
//! Exits 0 on success and 1 with an `error:` line otherwise.

#![no_std]
#![no_main]

extern crate alloc;

use alloc::ffi::CString;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec;

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::entry;
use embedded_alloc::LlffHeap;
use quadftc_firmware::hil::HilFirmware;
use quadftc_firmware::icount::{Calibration, SYSTICK_MASK, elapsed_ticks};
use quadftc_firmware::pil;
use quadftc_firmware::supervisor::FailsafeConfig;
use quadftc_hil::MavMessage;
use quadftc_hil::mavlink::{MavlinkReader, MavlinkVersion};
use quadftc_hil::wire::parse_used;
use quadftc_sim::scenario::ControllerConfig;
use semihosting::experimental::env;
use semihosting::fs::File;
use semihosting::io::Read;
use semihosting::{eprintln, println};

#[global_allocator]
static HEAP: LlffHeap = LlffHeap::empty();

/// Heap for the scenario, the simulation and the serialised summary
/// `[bytes]`; a run needs about 100 KiB, the machines have 4 MiB of RAM.
const HEAP_BYTES: usize = 1024 * 1024;

/// NOPs of the short block the SysTick calibration runs; the long block has twice as many.
const CALIBRATION_INSTRUCTIONS: u32 = 4096;

#[entry]
fn main() -> ! {
    // SAFETY: runs once, first thing, before anything allocates; the heap's
    // memory is a static buffer that nothing else touches.
    unsafe {
        embedded_alloc::init!(HEAP, HEAP_BYTES);
    }
    let code = match command() {
        Ok(()) => 0,
        Err(message) => {
            eprintln!("error: {message}");
            1
        }
    };
    semihosting::process::exit(code)
}

/// Parses the arguments (`pil run|bench|hil FILE`) and runs the command.
fn command() -> Result<(), String> {
    let args = env::args::<1024>().map_err(|e| format!("cannot read the arguments: {e:?}"))?;
    let mut words = (&args).skip(1).map(|a| a.unwrap_or(""));
    let (Some(mode), Some(path), None) = (words.next(), words.next(), words.next()) else {
        return Err("usage: pil <run|bench|hil> FILE".into());
    };
    let text = read_host_file(path)?;
    let scenario = pil::parse(&text, pil::format_of(path)).map_err(|e| format!("{path}: {e}"))?;
    match mode {
        "run" => {
            let outcome = pil::run(scenario).map_err(|e| format!("{path}: {e}"))?;
            println!("{}", pil::summary_line(&outcome.summary));
            println!("{}", pil::digest_line(&outcome));
            Ok(())
        }
        "bench" => bench(scenario),
        "hil" => hil(scenario),
        other => Err(format!("unknown mode `{other}`; expected run, bench or hil")),
    }
}

/// Reads a whole file of the host.
fn read_host_file(path: &str) -> Result<String, String> {
    let cannot = |e: semihosting::io::Error| format!("cannot read {path} on the host: {e:?}");
    let c_path = CString::new(path).map_err(|_| format!("{path}: a path cannot hold a NUL byte"))?;
    let mut file = File::open(&c_path).map_err(cannot)?;
    let len = file.metadata().map_err(cannot)?.len() as usize;
    let mut bytes = vec![0u8; len];
    file.read_exact(&mut bytes).map_err(cannot)?;
    String::from_utf8(bytes).map_err(|_| format!("{path} is not UTF-8"))
}

/// Profiles the flight code's step and prints the run's summary and digest,
/// then the step's instruction counts.
fn bench(scenario: quadftc_sim::Scenario) -> Result<(), String> {
    let mut syst = cortex_m::Peripherals::take().ok_or("the core peripherals are taken")?.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(SYSTICK_MASK);
    syst.clear_current();
    syst.enable_counter();
    let empty = measure(&mut || {});
    let short = measure(&mut nops::<CALIBRATION_INSTRUCTIONS>);
    let long = measure(&mut nops::<{ 2 * CALIBRATION_INSTRUCTIONS }>);
    let calibration = Calibration::new(empty, short, long, CALIBRATION_INSTRUCTIONS)
        .ok_or("SysTick does not advance with instructions; run under QEMU with -icount")?;
    let profile = pil::profile_flight_steps(scenario, |step| calibration.instructions(measure(step)))
        .map_err(|e| e.to_string())?;
    // The run's summary and digest first, as `run` prints them.
    println!("{}", pil::summary_line(&profile.run.summary));
    println!("{}", pil::digest_line(&profile.run));
    println!(
        "flight step: mean {:.0} instructions, max {} at t = {:.2} s, over {} steps",
        profile.mean, profile.max, profile.max_at_s, profile.steps
    );
    println!(
        "systick calibration: {:.4} ticks per instruction, {:.1} ticks of overhead",
        calibration.ticks_per_instruction, calibration.overhead_ticks
    );
    Ok(())
}

/// SysTick ticks while `work` runs. Never inlined, so that every
/// measurement, the calibration's included, pays the same overhead.
#[inline(never)]
fn measure(work: &mut dyn FnMut()) -> u32 {
    let start = SYST::get_current();
    work();
    let end = SYST::get_current();
    elapsed_ticks(start, end)
}

/// `COUNT` NOPs (16-bit), and the function's own entry and return.
#[inline(never)]
fn nops<const COUNT: u32>() {
    // SAFETY: NOPs read and write nothing.
    unsafe {
        core::arch::asm!(
            ".rept {count}",
            "nop",
            ".endr",
            count = const COUNT,
            options(nomem, nostack, preserves_flags)
        )
    };
}

/// MAVLink system id of the vehicle.
const SYSTEM_ID: u8 = 1;

/// Flies the scenario's flight code on the host's sensors over UART0, in
/// lockstep, until QEMU is stopped. The scenario gives the flight code's
/// configuration only (the trajectory, the detector's settings), as a
/// board's parameters and mission would; the host may set the tunable
/// values again (PARAM_SET) before the first period.
fn hil(scenario: quadftc_sim::Scenario) -> Result<(), String> {
    let ControllerConfig::Cascade(settings) = &scenario.controller else {
        return Err("hil flies the flight code: the scenario's controller must be `cascade`".into());
    };
    let config = settings.to_flight(&scenario.believed_vehicle(), &scenario.initial, scenario.control_period_s);
    let mut firmware = HilFirmware::new(config, scenario.control_period_s as f32, SYSTEM_ID, FailsafeConfig::default())
        .map_err(|e| format!("the flight code cannot fly this vehicle: {e:?}"))?;
    let mut reader = MavlinkReader::new(Uart::start());
    loop {
        // A frame with a bad checksum, or of a message quadftc does not use, is
        // skipped; parsing only those keeps the other parsers out of the binary.
        let raw = reader.read_raw_message::<MavMessage>(MavlinkVersion::V2);
        if let Some(message) = raw.ok().and_then(|raw| parse_used(raw.message_id(), raw.payload())) {
            let uart = reader.get_mut();
            firmware.receive(&message, |frame| frame.iter().for_each(|&byte| uart.write_byte(byte)));
        }
    }
}

/// UART0 of QEMU's mps2 machines, an ARM CMSDK APB UART at 0x4000_4000
/// (QEMU hw/arm/mps2.c; registers from hw/char/cmsdk-apb-uart.c), polled.
struct Uart;

impl Uart {
    const BASE: usize = 0x4000_4000;
    const DATA: usize = Self::BASE;
    const STATE: usize = Self::BASE + 0x4;
    const CTRL: usize = Self::BASE + 0x8;
    const BAUDDIV: usize = Self::BASE + 0x10;
    const STATE_TX_FULL: u32 = 1 << 0;
    const STATE_RX_FULL: u32 = 1 << 1;
    const CTRL_TX_RX_ENABLE: u32 = 0b11;
    /// The smallest divider the UART accepts; QEMU sends at the socket's pace anyway.
    const MIN_BAUDDIV: u32 = 16;

    /// Enables the transmitter and the receiver.
    fn start() -> Self {
        Self::write(Self::BAUDDIV, Self::MIN_BAUDDIV);
        Self::write(Self::CTRL, Self::CTRL_TX_RX_ENABLE);
        Uart
    }

    fn read(register: usize) -> u32 {
        // SAFETY: a register of UART0, which only this binary uses, at its
        // aligned address in the machine's peripheral space.
        unsafe { core::ptr::read_volatile(register as *const u32) }
    }

    fn write(register: usize, value: u32) {
        // SAFETY: as in `read`.
        unsafe { core::ptr::write_volatile(register as *mut u32, value) }
    }

    fn write_byte(&mut self, byte: u8) {
        while Self::read(Self::STATE) & Self::STATE_TX_FULL != 0 {}
        Self::write(Self::DATA, u32::from(byte));
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = core::convert::Infallible;
}

impl embedded_io::Read for Uart {
    /// Waits for at least one byte.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        let Some(first) = buf.first_mut() else { return Ok(0) };
        while Self::read(Self::STATE) & Self::STATE_RX_FULL == 0 {}
        *first = Self::read(Self::DATA) as u8;
        Ok(1)
    }
}
