//! Keeps ARCHITECTURE.md true: the layout exists, every crate is in the code
//! map, no_std crates use no `std`, dependencies point the allowed way,
//! every source file opens with a `//!` line saying what it is for, and the
//! repository explains itself: it cites no document outside it, and every
//! correction of the paper it cites is numbered in docs/paper.md.

use std::path::{Path, PathBuf};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the repository root").to_path_buf()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// Every file under `dir` whose extension is one of `extensions`, outside
/// build output, installed packages, generated files and hidden folders.
fn files_with(dir: &Path, extensions: &[&str], found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        let skipped = ["target", "pkg", "node_modules", "golden", "artifacts"];
        if skipped.iter().any(|s| name == *s) || name.to_string_lossy().starts_with('.') {
            continue;
        }
        if path.is_dir() {
            files_with(&path, extensions, found);
        } else if path.extension().is_some_and(|e| extensions.iter().any(|x| e == *x)) {
            found.push(path);
        }
    }
}

fn rust_files(dir: &Path, found: &mut Vec<PathBuf>) {
    files_with(dir, &["rs"], found);
}

/// Every file a reader reads: sources, docs, manifests and the page, with
/// the hidden folders' CI scripts and tool settings.
fn text_files() -> Vec<PathBuf> {
    let root = repo_root();
    let mut files = Vec::new();
    let extensions = ["rs", "md", "js", "mjs", "toml", "html", "css", "sh"];
    files_with(&root, &extensions, &mut files);
    for hidden in [".ci", ".cargo", "crates/quadftc-firmware/.cargo"] {
        files_with(&root.join(hidden), &extensions, &mut files);
    }
    if root.join(".ci/run").exists() {
        files.push(root.join(".ci/run"));
    }
    files
}

#[test]
fn the_layout_exists() {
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

/// Crates that must build without the standard library: the list
/// `cargo xtask test` builds for every cross target (`NO_STD_CRATES` in
/// crates/xtask/src/test.rs), read from there so it is written once.
fn no_std_crates() -> Vec<String> {
    let source = read(&repo_root().join("crates/xtask/src/test.rs"));
    let declaration =
        source.lines().find(|l| l.starts_with("pub const NO_STD_CRATES")).expect("NO_STD_CRATES in xtask");
    let list = declaration.split_once("= [").and_then(|(_, rest)| rest.split_once(']')).expect("a list").0;
    let crates: Vec<String> = list.split(',').map(|name| name.trim().trim_matches('"').to_string()).collect();
    assert!(crates.len() >= 3 && crates.iter().all(|c| repo_root().join("crates").join(c).exists()), "{crates:?}");
    crates
}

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
    for name in &no_std_crates() {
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

/// Each `needle` found in `text`, as (line number, line).
fn lines_containing<'a>(text: &'a str, needle: &str) -> Vec<(usize, &'a str)> {
    text.lines().enumerate().filter(|(_, l)| l.to_lowercase().contains(needle)).map(|(i, l)| (i + 1, l)).collect()
}

/// The number written right after each `prefix` in `text`.
fn numbers_after(text: &str, prefix: &str) -> Vec<u32> {
    text.match_indices(prefix)
        .filter_map(|(at, _)| {
            let digits: String = text[at + prefix.len()..].chars().take_while(char::is_ascii_digit).collect();
            digits.parse().ok()
        })
        .collect()
}

#[test]
fn the_repository_cites_nothing_outside_itself() {
    // Assembled, so this file does not match itself.
    let outside = [["paper", "-notes"].concat(), ["design", ".md"].concat(), ["shared", "/"].concat()];
    let files = text_files();
    assert!(files.len() > 50, "found only {} files", files.len());
    let mut found = Vec::new();
    for file in &files {
        let text = read(file);
        for needle in &outside {
            for (number, line) in lines_containing(&text, needle) {
                found.push(format!("{}:{number}: {line}", file.display()));
            }
        }
        // An issue number ("issue", then a number, with or without "#"):
        // a tracker this repository does not carry.
        let lower = text.to_lowercase();
        for (at, _) in lower.match_indices("issue") {
            let after = lower[at + 5..].trim_start_matches([' ', '#']);
            if after.starts_with(|c: char| c.is_ascii_digit()) {
                let number = lower[..at].lines().count().max(1);
                found.push(format!("{}:{number}: an issue number", file.display()));
            }
        }
    }
    assert!(found.is_empty(), "copy the fact into docs/ and cite that:\n{}", found.join("\n"));
}

#[test]
fn every_cited_correction_is_numbered_in_docs_paper_md() {
    let paper = read(&repo_root().join("docs/paper.md"));
    let defined = numbers_after(&paper, "| **C");
    let expected: Vec<u32> = (1..=defined.len() as u32).collect();
    assert!(
        !defined.is_empty()
            && defined.iter().copied().collect::<std::collections::BTreeSet<_>>().len() == defined.len()
    );
    let mut sorted = defined.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, expected, "docs/paper.md numbers its corrections C1, C2, … once each");
    let mut cited = 0;
    let mut unresolved = Vec::new();
    for file in text_files() {
        let text = read(&file);
        for number in numbers_after(&text, "paper.md C") {
            cited += 1;
            if !defined.contains(&number) {
                unresolved.push(format!("{}: C{number}", file.display()));
            }
        }
        // A correction is cited by its number, C1 to Cn; an "item N" is a
        // numbering docs/paper.md does not have.
        for (number, line) in lines_containing(&text, "item ") {
            let items = numbers_after(&line.to_lowercase(), "item ");
            if !items.is_empty() {
                unresolved.push(format!("{}:{number}: {line}", file.display()));
            }
        }
    }
    assert!(cited >= 4, "only {cited} citations of docs/paper.md's corrections found");
    assert!(unresolved.is_empty(), "cited but not in docs/paper.md:\n{}", unresolved.join("\n"));
}
