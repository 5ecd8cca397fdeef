//! The `quadftc` binary as a user meets it: presets, runs, CSV and summary
//! output, and one clear line on stderr for each kind of bad input.

mod common;

use common::{TempFile, quadftc, stderr, stdout};

const GOOD: &str = "duration_s = 1.0\n";

#[test]
fn presets_lists_one_line_per_preset() {
    let output = quadftc(&["presets"]);
    assert!(output.status.success());
    let text = stdout(&output);
    assert_eq!(text.lines().count(), quadftc_sim::PRESETS.len());
    assert!(text.lines().any(|l| l.starts_with("s500 ")), "{text}");
}

#[test]
fn a_shown_preset_runs_back_unchanged() {
    for preset in quadftc_sim::PRESETS {
        let shown = quadftc(&["presets", "--show", preset.name]);
        assert!(shown.status.success(), "{}", stderr(&shown));
        let file = TempFile::new(&format!("{}.toml", preset.name), &stdout(&shown));
        let from_file = quadftc(&["run", file.path(), "--summary"]);
        let from_preset = quadftc(&["run", "--preset", preset.name, "--summary"]);
        assert!(from_file.status.success(), "{}: {}", preset.name, stderr(&from_file));
        assert_eq!(stdout(&from_file), stdout(&from_preset), "{}", preset.name);
    }
}

#[test]
fn csv_has_the_required_columns_and_one_row_per_control_period() {
    let output = quadftc(&["run", "--preset", "s500", "--out", "-"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let text = stdout(&output);
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    let required = "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,roll_rad,pitch_rad,yaw_rad,p_radps,q_radps,r_radps,\
                    rotor1_rpm,rotor2_rpm,rotor3_rpm,rotor4_rpm,loss1,loss2,loss3,loss4";
    assert!(header.starts_with(required), "{header}");
    let rows: Vec<&str> = lines.collect();
    // 10 s at Ts = 0.01 s: 1000 periods, plus the initial state.
    assert_eq!(rows.len(), 1001);
    assert_eq!(rows[1].split(',').next(), Some("0.01"));
    assert!(rows.iter().all(|r| r.split(',').count() == header.split(',').count()));
}

#[test]
fn out_file_and_summary_json() {
    let dir = std::env::temp_dir().join(format!("quadftc-cli-out-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let csv_path = dir.join("run.csv");
    let output = quadftc(&["run", "--preset", "free-fall", "--out", csv_path.to_str().expect("path"), "--summary"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let summary: serde_json::Value = serde_json::from_str(stdout(&output).trim()).expect("one JSON object");
    assert_eq!(summary["crashed"], true);
    assert!(summary["duration_s"].as_f64().expect("duration") < 5.0);
    assert_eq!(summary["final"]["position_m"][2], 0.0);
    let csv = std::fs::read_to_string(&csv_path).expect("csv written");
    assert!(csv.starts_with("t_s,"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn no_fsync_writes_the_same_files_and_leaves_no_temporary_file() {
    let dir = std::env::temp_dir().join(format!("quadftc-cli-no-fsync-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let mut written = Vec::new();
    for (name, extra) in [("flushed", &[][..]), ("unflushed", &["--no-fsync"][..])] {
        let (csv, ulog) = (dir.join(format!("{name}.csv")), dir.join(format!("{name}.ulg")));
        let mut args = vec!["run", "--preset", "hover", "--out", csv.to_str().expect("path")];
        args.extend(["--ulog", ulog.to_str().expect("path")]);
        args.extend(extra);
        let output = quadftc(&args);
        assert!(output.status.success(), "{name}: {}", stderr(&output));
        written.push((std::fs::read(&csv).expect("csv"), std::fs::read(&ulog).expect("ulog")));
    }
    assert!(written[0] == written[1], "--no-fsync changed what was written");
    let names: Vec<String> =
        std::fs::read_dir(&dir).expect("dir").map(|e| e.expect("entry").file_name().to_string_lossy().into()).collect();
    assert_eq!(names.len(), 4, "{names:?}");
    let _ = std::fs::remove_dir_all(dir);
}

/// Runs `quadftc run FILE` on `contents` and returns its stderr, checking it
/// failed with exactly one line.
fn refused(file_name: &str, contents: &str) -> String {
    let file = TempFile::new(file_name, contents);
    let output = quadftc(&["run", file.path()]);
    assert!(!output.status.success(), "{file_name} was accepted");
    let message = stderr(&output);
    assert_eq!(message.lines().count(), 1, "not one line:\n{message}");
    assert!(message.starts_with("error: "), "{message}");
    message
}

#[test]
fn missing_file() {
    let output = quadftc(&["run", "/nonexistent/scenario.toml"]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert_eq!(message.lines().count(), 1, "{message}");
    assert!(message.contains("cannot read /nonexistent/scenario.toml"), "{message}");
}

#[test]
fn malformed_toml_names_the_line() {
    let message = refused("malformed.toml", "duration_s = 1.0\n[vehicle\nmass_kg = 2\n");
    assert!(message.contains("invalid TOML") && message.contains("line 2"), "{message}");
}

#[test]
fn unknown_field_names_it_and_its_table() {
    let message = refused("unknown.toml", "duration_s = 1.0\n[vehicle]\nmass_lb = 3.5\n");
    assert!(message.contains("vehicle") && message.contains("mass_lb"), "{message}");
}

#[test]
fn wrong_type_names_the_field() {
    let message = refused("type.toml", "duration_s = 1.0\n[vehicle]\nmass_kg = \"heavy\"\n");
    assert!(message.contains("vehicle.mass_kg"), "{message}");
}

#[test]
fn missing_required_field() {
    let message = refused("missing.toml", "seed = 3\n");
    assert!(message.contains("duration_s"), "{message}");
}

#[test]
fn out_of_range_value_names_the_field_and_range() {
    let message = refused("range.toml", "duration_s = 1.0\n[[faults]]\nrotor = 2\nloss = 1.5\nat_s = 0.5\n");
    assert!(message.contains("faults[0].loss: must be at least 0 and at most 1, got 1.5"), "{message}");
    let message = refused("rotor.toml", "duration_s = 1.0\n[[faults]]\nrotor = 5\nloss = 0.5\nat_s = 0.5\n");
    assert!(message.contains("faults[0].rotor: must be 1, 2, 3 or 4, got 5"), "{message}");
}

#[test]
fn nan_is_refused() {
    let message = refused("nan.toml", "duration_s = 1.0\n[vehicle]\nmass_kg = nan\n");
    assert!(message.contains("vehicle.mass_kg: must be a finite number"), "{message}");
}

#[test]
fn a_run_longer_than_the_limit_is_refused() {
    let message = refused("long.toml", "duration_s = 3600.0\n");
    assert!(message.contains("duration_s: must be greater than 0 and at most 600 s, got 3600"), "{message}");
}

#[test]
fn malformed_json_is_refused() {
    let message = refused("bad.json", "{\"duration_s\": 1.0,");
    assert!(message.contains("invalid JSON"), "{message}");
}

#[test]
fn a_json_scenario_runs() {
    let file = TempFile::new("good.json", "{\"duration_s\": 0.5, \"seed\": 4}");
    let output = quadftc(&["run", file.path(), "--summary"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let toml_file = TempFile::new("good.toml", GOOD);
    assert!(quadftc(&["run", toml_file.path()]).status.success());
}

#[test]
fn unknown_preset_lists_the_available_ones() {
    let output = quadftc(&["run", "--preset", "paper-fig99"]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert_eq!(message.lines().count(), 1, "{message}");
    assert!(message.contains("no preset named `paper-fig99`") && message.contains("s500"), "{message}");
}

#[test]
fn csv_and_summary_cannot_share_standard_output() {
    let output = quadftc(&["run", "--preset", "s500", "--out", "-", "--summary"]);
    assert!(!output.status.success());
    assert!(stderr(&output).contains("both write to standard output"), "{}", stderr(&output));
}

#[test]
fn the_paper_fig6_summary_reports_the_detection_and_the_tracking() {
    let output = quadftc(&["run", "--preset", "paper-fig6", "--summary"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let summary: serde_json::Value = serde_json::from_str(stdout(&output).trim()).expect("one JSON object");
    assert_eq!(summary["fdi"]["detected"], true);
    assert_eq!(summary["fdi"]["rotor"], 2);
    assert_eq!(summary["fdi"]["time_s"], 10.01);
    let loss = summary["fdi"]["loss"].as_f64().expect("loss");
    assert!((loss - 0.4).abs() < 0.03, "{loss}");
    let tracking = &summary["tracking"];
    for field in ["rms_position_error_m", "max_position_error_m", "max_tilt_deg", "final_position_error_m"] {
        assert!(tracking[field].as_f64().is_some_and(|v| v >= 0.0), "tracking.{field}: {tracking}");
    }
    assert_eq!(summary["saturated_s"].as_array().map(Vec::len), Some(4));
}

#[test]
fn an_open_loop_summary_has_null_fdi_fields_and_no_tracking() {
    let output = quadftc(&["run", "--preset", "s500", "--summary"]);
    let summary: serde_json::Value = serde_json::from_str(stdout(&output).trim()).expect("one JSON object");
    assert_eq!(summary["fdi"]["detected"], false);
    for field in ["rotor", "loss", "time_s"] {
        assert!(summary["fdi"][field].is_null(), "fdi.{field}: {}", summary["fdi"]);
    }
    assert!(summary["tracking"].is_null());
}
