//! The processor-in-the-loop binary for QEMU's mps2-an386 (Cortex-M4F) and
//! mps2-an500 (Cortex-M7): reads a scenario from the host through
//! semihosting and either runs it (`pil run FILE`: the summary JSON of
//! `quadftc run --summary`, then the telemetry digest) or profiles the
//! flight code's step in instructions (`pil bench FILE`, under `-icount`).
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
use quadftc_firmware::icount::{Calibration, SYSTICK_MASK, elapsed_ticks};
use quadftc_firmware::pil;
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

/// Parses the arguments (`pil run FILE` or `pil bench FILE`) and runs the command.
fn command() -> Result<(), String> {
    let args = env::args::<1024>().map_err(|e| format!("cannot read the arguments: {e:?}"))?;
    let mut words = (&args).skip(1).map(|a| a.unwrap_or(""));
    let (Some(mode), Some(path), None) = (words.next(), words.next(), words.next()) else {
        return Err("usage: pil <run|bench> FILE".into());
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
        other => Err(format!("unknown mode `{other}`; expected run or bench")),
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

/// Profiles the flight code's step and prints its instruction counts.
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
