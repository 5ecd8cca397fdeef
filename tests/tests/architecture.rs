//! Keeps ARCHITECTURE.md true: the layout exists, every crate is in the code
//! map, no_std crates use no `std`, dependencies point the allowed way, and
//! every source file opens with a `//!` line saying what it is for.

use std::path::{Path, PathBuf};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the repository root").to_path_buf()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn rust_files(dir: &Path, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if name == "target" || name == "pkg" || name.to_string_lossy().starts_with('.') {
            continue;
        }
        if path.is_dir() {
            rust_files(&path, found);
        } else if path.extension().is_some_and(|e| e == "rs") {
            found.push(path);
        }
    }
}

#[test]
fn the_layout_of_design_md_exists() {
    let root = repo_root();
    for required in
        ["Cargo.toml", "crates", "web", "www", "tests", "README.md", "ARCHITECTURE.md", ".ci/run", "docs/paper.md"]
    {
        assert!(root.join(required).exists(), "{required} is missing");
    }
}

#[test]
fn every_rust_file_opens_with_a_doc_line() {
    let root = repo_root();
    let mut files = Vec::new();
    for dir in ["crates", "tests", "web"] {
        rust_files(&root.join(dir), &mut files);
    }
    assert!(files.len() > 10, "found only {} files", files.len());
    for file in files {
        let text = read(&file);
        assert!(text.starts_with("//! "), "{} does not open with a `//!` line", file.display());
    }
}

#[test]
fn the_code_map_names_every_crate() {
    let root = repo_root();
    let architecture = read(&root.join("ARCHITECTURE.md"));
    let crates = std::fs::read_dir(root.join("crates")).expect("crates/").flatten();
    for entry in crates {
        let name = entry.file_name().to_string_lossy().into_owned();
        assert!(architecture.contains(&format!("crates/{name}")), "ARCHITECTURE.md's code map lacks crates/{name}");
    }
}

/// Crates that must build without the standard library.
const NO_STD_CRATES: &[&str] = &["quadftc-flight", "quadftc-companion", "quadftc-sim"];

/// Every line of a crate's sources above its unit tests (which run on the
/// host with std), comments excluded, as (file, line number, text).
fn code_lines(name: &str) -> Vec<(PathBuf, usize, String)> {
    let src = repo_root().join("crates").join(name).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut lines = Vec::new();
    for file in files {
        let text = read(&file);
        let code = text.split("#[cfg(test)]").next().unwrap_or_default();
        for (i, line) in code.lines().enumerate() {
            if !line.trim_start().starts_with("//") {
                lines.push((file.clone(), i + 1, line.to_string()));
            }
        }
    }
    lines
}

#[test]
fn no_std_crates_use_core_and_alloc_only() {
    for name in NO_STD_CRATES {
        let lib = repo_root().join("crates").join(name).join("src/lib.rs");
        assert!(read(&lib).contains("no_std"), "{name} is not #![no_std]");
        for (file, number, line) in code_lines(name) {
            assert!(!line.contains("std::"), "{}:{number} uses std: {line}", file.display());
        }
    }
}

#[test]
fn the_flight_code_allocates_nothing() {
    for (file, number, line) in code_lines("quadftc-flight") {
        let allocates = line.contains("alloc::") || line.contains("extern crate alloc");
        assert!(!allocates, "{}:{number} allocates: {line}", file.display());
    }
}

/// (crate, crates it must never depend on): the world does not know its
/// users, flight code never imports the plant nor the companion computer
/// (it only sees the companion's message, whose type it defines), and the
/// companion knows nothing of the simulator that feeds it images.
const FORBIDDEN_DEPENDENCIES: &[(&str, &[&str])] = &[
    ("quadftc-sim", &["quadftc-cli", "quadftc-tests", "quadftc-web", "xtask"]),
    ("quadftc-flight", &["quadftc-sim", "quadftc-companion", "quadftc-cli", "quadftc-tests", "quadftc-web", "xtask"]),
    ("quadftc-companion", &["quadftc-sim", "quadftc-cli", "quadftc-tests", "quadftc-web", "xtask"]),
];

#[test]
fn dependencies_point_the_allowed_way() {
    let root = repo_root();
    let mut checked = 0;
    for (name, forbidden) in FORBIDDEN_DEPENDENCIES {
        let manifest = root.join("crates").join(name).join("Cargo.toml");
        if !manifest.exists() {
            continue;
        }
        checked += 1;
        let text = read(&manifest);
        for dependency in *forbidden {
            let mentioned = text.lines().any(|l| {
                l.trim_start().starts_with(&format!("{dependency} "))
                    || l.trim_start().starts_with(&format!("{dependency}."))
            });
            assert!(!mentioned, "{name} depends on {dependency}");
        }
    }
    assert!(checked >= 1, "no crate of the dependency rules exists");
}
