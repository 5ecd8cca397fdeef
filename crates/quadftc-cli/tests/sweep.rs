//! `quadftc sweep` as a user runs it: bad campaign files, a case printed and
//! run on its own, shards in separate processes merged to the unsharded
//! bytes, Ctrl-C and resume, and the Parquet table read by pyarrow.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn quadftc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadftc")).args(args).output().expect("quadftc runs")
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadftc-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write");
    path
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A small grid: 2 rotors × 3 losses × 2 seeds of Table 2's 8 s hover.
const GRID: &str = "description = \"test grid\"\nbase = { preset = \"paper-table2\" }\nseeds = 2\n\
    [[axes]]\npath = \"faults[0].rotor\"\nvalues = [1, 3]\n\
    [[axes]]\npath = \"faults[0].loss\"\nrange = { start = 0.1, stop = 0.3, count = 3 }\n";

const OUTPUTS: [&str; 5] = ["campaign.json", "cases.csv", "cases.parquet", "aggregate.csv", "report.html"];

#[test]
fn bad_campaign_files_get_one_error_line_naming_the_field_and_exit_code_2() {
    let dir = scratch("bad");
    let base = "base = { preset = \"paper-table2\" }\n";
    let cases: &[(&str, &str)] = &[
        (
            "[[axes]]\npath = \"faults[0].gain\"\nvalues = [1]\n",
            "axes[0].path: the base scenario has no field faults[0].gain",
        ),
        (
            "[[axes]]\npath = \"faults[0].loss\"\nrange = { start = 0.1, stop = 0.5, step = -0.1 }\n",
            "axes[0].range.step: the range from 0.1 to 0.5 never ends",
        ),
        ("seeds = 2000000\n", "seeds: 1 points of 2000000 seeds are more than 1000000 cases"),
        ("[[axes]]\npath = \"faults[0].loss\"\nvalues = [2.0]\n", "axes[0] value 0 (2.0): faults[0].loss: must be"),
        ("[[axes]]\npath = \"faults[0].loss\"\nvalus = [0.1]\n", "invalid campaign TOML"),
    ];
    for (i, (body, expected)) in cases.iter().enumerate() {
        let file = write(&dir, &format!("bad{i}.toml"), &format!("{base}{body}"));
        let output = quadftc(&["sweep", file.to_str().expect("path"), "--out", dir.join("r").to_str().expect("path")]);
        let stderr = text(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{body}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{body}: {stderr}");
        assert!(stderr.starts_with("error: ") && stderr.contains(expected), "{body}: {stderr}");
    }
    let missing = write(&dir, "missing.toml", "base = { preset = \"no-such\" }\n");
    let stderr = text(&quadftc(&["sweep", missing.to_str().expect("path"), "--case", "0"]).stderr);
    assert!(stderr.starts_with("error: base.preset: no preset named `no-such`"), "{stderr}");
}

#[test]
fn a_printed_case_runs_on_its_own_to_the_row_of_the_table_and_makes_a_link() {
    let dir = scratch("case");
    let campaign = write(&dir, "grid.toml", GRID);
    let out = dir.join("r");
    let run = quadftc(&["sweep", campaign.to_str().expect("path"), "--out", out.to_str().expect("path")]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let table = std::fs::read_to_string(out.join("cases.csv")).expect("table");
    let header: Vec<&str> = table.lines().next().expect("header").split(',').collect();
    let loss_column = header.iter().position(|c| *c == "fdi.loss").expect("fdi.loss column");
    for k in [0usize, 7, 11] {
        let printed = quadftc(&["sweep", campaign.to_str().expect("path"), "--case", &k.to_string()]);
        assert!(printed.status.success(), "{}", text(&printed.stderr));
        let case_file = write(&dir, &format!("case{k}.toml"), &text(&printed.stdout));
        let summary = quadftc(&["run", case_file.to_str().expect("path"), "--summary"]);
        assert!(summary.status.success(), "{}", text(&summary.stderr));
        let json: serde_json::Value = serde_json::from_slice(&summary.stdout).expect("summary JSON");
        let row: Vec<&str> = table.lines().nth(k + 1).expect("row").split(',').collect();
        assert_eq!(row[0], k.to_string());
        assert_eq!(row[loss_column], json["fdi"]["loss"].to_string(), "case {k}");
        let link = quadftc(&["link", case_file.to_str().expect("path")]);
        assert!(link.status.success() && text(&link.stdout).contains("#v1."), "{}", text(&link.stderr));
    }
}

#[test]
fn shards_run_as_separate_processes_merge_to_the_unsharded_bytes() {
    let dir = scratch("shards");
    let campaign = write(&dir, "grid.toml", GRID);
    let campaign = campaign.to_str().expect("path");
    let whole = dir.join("whole");
    assert!(quadftc(&["sweep", campaign, "--out", whole.to_str().expect("path")]).status.success());
    let shards = 3;
    let children: Vec<_> = (0..shards)
        .map(|k| {
            let out = dir.join(format!("shard{k}"));
            Command::new(env!("CARGO_BIN_EXE_quadftc"))
                .args(["sweep", campaign, "--shard", &format!("{k}/{shards}"), "--jobs", "1", "--out"])
                .arg(&out)
                .stderr(Stdio::null())
                .spawn()
                .expect("shard starts")
        })
        .collect();
    for mut child in children {
        assert!(child.wait().expect("shard ends").success());
    }
    let merged = dir.join("merged");
    let mut args = vec!["sweep".to_string(), "merge".into(), "--out".into(), merged.display().to_string()];
    // In any order.
    args.extend((0..shards).rev().map(|k| dir.join(format!("shard{k}")).display().to_string()));
    let merge = Command::new(env!("CARGO_BIN_EXE_quadftc")).args(&args).output().expect("merge runs");
    assert!(merge.status.success(), "{}", text(&merge.stderr));
    for name in OUTPUTS {
        let (a, b) = (std::fs::read(whole.join(name)).expect(name), std::fs::read(merged.join(name)).expect(name));
        assert!(a == b, "{name} differs between the merged shards and the unsharded run");
    }
    // A missing shard is refused.
    let partial = quadftc(&[
        "sweep",
        "merge",
        "--out",
        dir.join("partial").to_str().expect("path"),
        dir.join("shard0").to_str().expect("path"),
    ]);
    assert_eq!(partial.status.code(), Some(2));
    assert!(text(&partial.stderr).contains("shard 1/3 is missing"), "{}", text(&partial.stderr));
}

#[test]
fn ctrl_c_keeps_the_finished_cases_and_a_second_run_resumes_to_the_same_bytes() {
    let dir = scratch("resume");
    // 120 cases of 20 s on one thread: seconds of work, time to interrupt.
    let campaign = write(
        &dir,
        "long.toml",
        "base = { preset = \"paper-fig6\" }\nseeds = 30\n[[axes]]\npath = \"faults[0].rotor\"\nvalues = [1, 2, 3, 4]\n",
    );
    let campaign = campaign.to_str().expect("path");
    let whole = dir.join("whole");
    assert!(quadftc(&["sweep", campaign, "--out", whole.to_str().expect("path")]).status.success());
    let resumed = dir.join("resumed");
    let child = Command::new(env!("CARGO_BIN_EXE_quadftc"))
        .args(["sweep", campaign, "--jobs", "1", "--out"])
        .arg(&resumed)
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    let table = resumed.join("cases.csv");
    let started = Instant::now();
    while std::fs::read_to_string(&table).map_or(0, |t| t.lines().count()) < 3 {
        assert!(started.elapsed() < Duration::from_secs(60), "no case finished");
        std::thread::sleep(Duration::from_millis(5));
    }
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill runs");
    assert!(kill.success());
    let output = child.wait_with_output().expect("ends");
    assert_eq!(output.status.code(), Some(130), "{}", text(&output.stderr));
    assert!(text(&output.stderr).contains("run the same command again to resume"), "{}", text(&output.stderr));
    let kept = std::fs::read_to_string(&table).expect("table").lines().count() - 1;
    assert!(kept > 0 && kept < 120, "kept {kept} cases");
    assert!(quadftc(&["sweep", campaign, "--out", resumed.to_str().expect("path")]).status.success());
    for name in OUTPUTS {
        assert!(
            std::fs::read(whole.join(name)).expect(name) == std::fs::read(resumed.join(name)).expect(name),
            "{name}"
        );
    }
}

#[test]
fn pyarrow_reads_the_parquet_table_with_the_csv_values() {
    let dir = scratch("parquet");
    let campaign = write(&dir, "grid.toml", GRID);
    let out = dir.join("r");
    assert!(
        quadftc(&["sweep", campaign.to_str().expect("path"), "--out", out.to_str().expect("path")]).status.success()
    );
    // Every cell: the same value, or both empty; the types as the schema says.
    let script = r#"
import csv, math, sys
import pyarrow.parquet as pq
table = pq.read_table(sys.argv[1] + "/cases.parquet").to_pylist()
with open(sys.argv[1] + "/cases.csv", newline="") as f:
    rows = list(csv.DictReader(f))
assert len(table) == len(rows) > 0, (len(table), len(rows))
for parquet_row, csv_row in zip(table, rows):
    assert list(parquet_row) == list(csv_row)
    for name, text in csv_row.items():
        value = parquet_row[name]
        if text == "":
            assert value is None, (name, value)
        elif isinstance(value, bool):
            assert str(value).lower() == text, (name, value, text)
        elif isinstance(value, (int, float)):
            assert value == float(text), (name, value, text)
        else:
            assert value == text, (name, value, text)
print(len(rows), "rows equal")
"#;
    let output = Command::new("python3").args(["-c", script]).arg(&out).output().expect("python3 runs");
    assert!(
        output.status.success(),
        "pyarrow check failed (cargo xtask setup installs pyarrow): {}",
        text(&output.stderr)
    );
    assert_eq!(text(&output.stdout).trim(), "12 rows equal");
    // The report stands alone: its charts inline, nothing loaded from elsewhere.
    let report = std::fs::read_to_string(out.join("report.html")).expect("report");
    assert!(report.matches("<svg").count() >= 3, "a heat map and histograms");
    assert!(!report.contains("<script") && !report.contains("src=") && !report.contains("href="));
    assert!(report.contains("faults[0].rotor = 1, 3"), "the heat map names its axes' values");
    // Each spread again per value of each axis, one chart a value.
    for axis in ["faults[0].rotor", "faults[0].loss"] {
        assert!(report.contains(&format!("loss error |f̂ − f| of the identified faults by {axis} (")), "{axis}");
    }
    for value in ["faults[0].rotor = 1: ", "faults[0].rotor = 3: "] {
        assert!(report.contains(&format!("<figcaption>{value}")), "{value}");
    }
}
