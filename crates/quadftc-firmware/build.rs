//! Build script: hands the linker the memory map of the binary being built
//! (QEMU's mps2 map for the processor-in-the-loop binary; the STM32F765II's,
//! without the parameters' flash sector, for the Pixhawk 4, and without PX4's
//! bootloader's sector too with the `px4-bootloader` feature), cortex-m-rt's
//! `link.x` and, for the board, defmt's `defmt.x`. Host builds of the
//! library (its unit tests) get none.

use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=memory/mps2.x");
    println!("cargo:rerun-if-changed=memory/pixhawk4.x");
    println!("cargo:rerun-if-changed=memory/pixhawk4-px4-bootloader.x");
    println!("cargo:rerun-if-changed=build.rs");
    let bare_metal = env::var("CARGO_CFG_TARGET_OS").is_ok_and(|os| os == "none");
    let pil = env::var_os("CARGO_FEATURE_PIL").is_some();
    let board = env::var_os("CARGO_FEATURE_PIXHAWK4").is_some();
    if pil && board {
        // Each binary has its own memory map; one build cannot link both.
        panic!("features `pil` and `pixhawk4` are built separately (see `cargo xtask fw`)");
    }
    if !bare_metal {
        return;
    }
    if pil || board {
        let after_px4_bootloader = env::var_os("CARGO_FEATURE_PX4_BOOTLOADER").is_some();
        let map = match (pil, after_px4_bootloader) {
            (true, _) => "memory/mps2.x",
            (false, false) => "memory/pixhawk4.x",
            (false, true) => "memory/pixhawk4-px4-bootloader.x",
        };
        let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
        fs::copy(map, out.join("memory.x")).unwrap_or_else(|e| panic!("{map} is not readable: {e}"));
        println!("cargo:rustc-link-search={}", out.display());
    }
    if pil || board {
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
        println!("cargo:rustc-link-arg-bins=--nmagic");
    }
    if board {
        // defmt's symbol table for the probe's decoder; its log level is
        // info unless DEFMT_LOG says otherwise.
        println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
        println!("cargo:rerun-if-env-changed=DEFMT_LOG");
        if env::var_os("DEFMT_LOG").is_none() {
            println!("cargo:rustc-env=DEFMT_LOG=info");
        }
    }
}
