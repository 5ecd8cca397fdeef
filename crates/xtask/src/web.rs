//! The browser face: builds quadftc-web into `www/pkg` with wasm-pack, type-checks the
//! page's modules with TypeScript, runs its headless wasm tests in Chromium, and runs the
//! page's end-to-end tests (Playwright through playwright-core, driven by Node's test
//! runner) against the page served by xtask.

use std::ffi::OsString;
use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result};

use crate::cmd::{cargo, passed_in_result_line, run, run_counting};
use crate::fw::{self, Cpu};
use crate::serve::Server;
use crate::setup::{self, CrossMode, use_debian_toolchain};

/// The wasm-bindgen crate, relative to the workspace root.
const WEB_CRATE: &str = "web";
/// Where the generated package goes: inside the served folder, ignored by git.
pub const PAGE_DIR: &str = "www";
/// The browser end-to-end tests and their npm manifest.
pub const E2E_DIR: &str = "tests/e2e";
/// The end-to-end test files of [`E2E_DIR`]: the playground's features, the page for every visitor
/// (phone and desktop layouts, touch, keyboard, the accessibility audit), the campaign panel's (which
/// compares the page with `quadftc sweep`, so the CLI is built first), and "Connect a board" (the
/// firmware's QEMU build in the loop, compared with `quadftc run`).
const E2E_TESTS: [&str; 4] = ["playground.test.mjs", "access.test.mjs", "campaign.test.mjs", "hil.test.mjs"];
/// The quadftc binary the campaign panel's test runs, as `cargo build -p quadftc-cli` leaves it.
const CLI_BINARY: &str = "target/debug/quadftc";
/// Where end-to-end tests leave their screenshots.
pub const ARTIFACTS_DIR: &str = "tests/artifacts";
/// TypeScript's compiler, installed by setup from the lockfile of [`E2E_DIR`].
const TSC: &str = "tests/e2e/node_modules/.bin/tsc";
/// The type-check projects of `www/`: the page's modules (the DOM's types) and the
/// worker's (a worker's global scope), which share `protocol.js`.
const TYPE_PROJECTS: [&str; 2] = ["www/tsconfig.json", "www/tsconfig.worker.json"];
/// Debian's ChromeDriver and Chromium (packages chromium-driver and chromium).
pub const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
/// Debian's Chromium.
pub const CHROMIUM: &str = "/usr/bin/chromium";
/// Separate target dir for the Debian web build: its std is built with other flags
/// (`std,panic_abort`) than the `no_std` checks' `core,alloc`.
const DEBIAN_WEB_TARGET_DIR: &str = "target/debian-web";

/// The wasm build's code generation: 128-bit SIMD (f64x2), which every browser
/// the page supports runs (Chrome 91, Firefox 89, Safari 16.4), so the plant's
/// and the flight code's loops vectorise as they do natively (SSE2). IEEE
/// arithmetic lane by lane, the same bits.
const WASM_RUSTFLAGS: &str = "-C target-feature=+simd128";
/// The variable cargo reads the wasm target's flags from.
const WASM_RUSTFLAGS_ENV: &str = "CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS";

/// `wasm-pack <args>` in `web/`, set up for how this machine builds wasm32.
fn wasm_pack(mode: CrossMode, args: &[&str]) -> Command {
    let mut cmd = Command::new("wasm-pack");
    cmd.args(args).current_dir(WEB_CRATE);
    // The page is served as built; line tables only make the download bigger.
    cmd.env("CARGO_PROFILE_RELEASE_DEBUG", "false");
    if mode == CrossMode::DebianBuildStd {
        use_debian_toolchain(&mut cmd);
        // wasm-pack runs the `cargo` it finds first on PATH: make that Debian's.
        let mut path = OsString::from("/usr/bin:");
        path.push(std::env::var_os("PATH").unwrap_or_default());
        let target_dir = Path::new("..").join(DEBIAN_WEB_TARGET_DIR);
        cmd.env("PATH", path).env("CARGO_UNSTABLE_BUILD_STD", "std,panic_abort").env("CARGO_TARGET_DIR", target_dir);
    }
    cmd.env(WASM_RUSTFLAGS_ENV, WASM_RUSTFLAGS);
    cmd
}

/// Builds the wasm package (release) into `www/pkg`.
pub fn build(mode: CrossMode) -> Result<()> {
    // `--mode force` skips wasm-pack's check for a rustup-installed wasm32 target, which
    // the Debian build-std toolchain does not have; the tools themselves come from setup.
    let args = [
        "build",
        "--target",
        "web",
        "--release",
        "--mode",
        "force",
        "--no-pack",
        "--no-opt",
        "--out-dir",
        "../www/pkg",
    ];
    run(&mut wasm_pack(mode, &args)).context("building the wasm package failed")?;
    let wasm = Path::new(PAGE_DIR).join("pkg/quadftc_web_bg.wasm");
    let size = std::fs::metadata(&wasm).with_context(|| format!("the build left no {}", wasm.display()))?.len();
    println!("web: {} is {:.2} MB", wasm.display(), size as f64 / 1e6);
    Ok(())
}

/// Builds the wasm package (whose generated declarations type every call into wasm) and
/// runs `tsc --checkJs --noEmit` over each project of `www/`. The projects include
/// `tests/e2e/protocol-misuse.js`, whose deliberate message errors must each be reported.
pub fn type_check(mode: CrossMode) -> Result<()> {
    build(mode)?;
    for project in TYPE_PROJECTS {
        run(Command::new(TSC).args(["--project", project, "--checkJs", "--noEmit"]))
            .with_context(|| format!("tsc found type errors in the page ({project})"))?;
    }
    Ok(())
}

/// `wasm-pack test --headless --chrome` of quadftc-web; returns the number of tests that
/// passed.
pub fn wasm_tests(mode: CrossMode) -> Result<usize> {
    let mut cmd = wasm_pack(
        mode,
        &["test", "--headless", "--chrome", "--chromedriver", CHROMEDRIVER, "--mode", "no-install", "--release"],
    );
    // The whole suite flies several scenarios; the runner's default of 20 s is for unit tests.
    cmd.env("WASM_BINDGEN_TEST_TIMEOUT", "600");
    run_counting(&mut cmd, passed_in_result_line)
}

/// Builds the page, serves it on a free loopback port and runs the end-to-end tests
/// against it; returns the number of tests that passed.
pub fn e2e(mode: CrossMode) -> Result<usize> {
    build(mode)?;
    run(cargo().args(["build", "-p", "quadftc-cli"])).context("building the CLI for the campaign test failed")?;
    let pil = fw::build_pil(setup::cross_mode(fw::THUMB)?, Cpu::M4).context("building the board the HIL test flies")?;
    let server = Server::start(Path::new(PAGE_DIR), "127.0.0.1:0")?;
    std::fs::create_dir_all(ARTIFACTS_DIR).with_context(|| format!("cannot create {ARTIFACTS_DIR}"))?;
    let mut cmd = Command::new("node");
    cmd.args(["--test", "--test-reporter=tap", "--test-timeout=300000", "--test-concurrency=1"])
        .args(E2E_TESTS.map(|file| Path::new(E2E_DIR).join(file)))
        .env("QUADFTC_CLI", CLI_BINARY)
        .env("QUADFTC_PIL_ELF", pil)
        .env("QUADFTC_URL", server.url())
        .env("QUADFTC_CHROMIUM", CHROMIUM)
        .env("QUADFTC_ARTIFACTS", ARTIFACTS_DIR);
    run_counting(&mut cmd, passed_in_tap_line)
}

/// The passed count of Node's TAP reporter, the closing `# pass 6` line.
fn passed_in_tap_line(line: &str) -> usize {
    line.trim().strip_prefix("# pass ").and_then(|n| n.trim().parse().ok()).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_counts_come_from_each_runners_closing_line() {
        assert_eq!(passed_in_result_line("  test result: ok. 4 passed; 0 failed; 0 ignored"), 4);
        assert_eq!(passed_in_tap_line("# pass 6"), 6);
        assert_eq!(passed_in_tap_line("# fail 0"), 0);
        assert_eq!(passed_in_tap_line("ok 1 - loads the page"), 0);
    }

    #[test]
    fn debian_wasm_pack_runs_debian_cargo_with_build_std() {
        let cmd = wasm_pack(CrossMode::DebianBuildStd, &["build"]);
        let env: Vec<(String, String)> = cmd
            .get_envs()
            .filter_map(|(k, v)| Some((k.to_string_lossy().into_owned(), v?.to_string_lossy().into_owned())))
            .collect();
        let get = |key: &str| env.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str());
        assert!(get("PATH").is_some_and(|path| path.starts_with("/usr/bin:")));
        assert_eq!(get("CARGO_UNSTABLE_BUILD_STD"), Some("std,panic_abort"));
        assert_eq!(get("RUSTC"), Some("/usr/bin/rustc"));
        let plain = wasm_pack(CrossMode::Rustup, &["build"]);
        assert!(plain.get_envs().all(|(k, _)| k != "CARGO_UNSTABLE_BUILD_STD"));
    }
}
