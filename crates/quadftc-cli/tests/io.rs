//! `quadftc` as a Unix tool under broken output and hostile input, with real
//! processes: a pipe closed by its reader, a full disk (`/dev/full`) on
//! standard output, standard error or `--out`, concurrent writers of one
//! `--out` file, `--out` naming the input, and inputs too long to read.

mod common;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{TempFile, quadftc, stderr, stdout};

/// Where a child's standard output or error goes in a case.
#[derive(Clone, Copy, Debug)]
enum Sink {
    /// A pipe whose read end is closed before the child starts: its first
    /// write fails with EPIPE, deterministically.
    ClosedPipe,
    /// `/dev/full`: every write fails with ENOSPC, as on a full disk.
    Full,
    /// A pipe the test reads.
    Captured,
}

impl Sink {
    fn stdio(self) -> Stdio {
        match self {
            Sink::ClosedPipe => {
                let (reader, writer) = std::io::pipe().expect("pipe");
                drop(reader);
                Stdio::from(writer)
            }
            Sink::Full => Stdio::from(File::options().write(true).open("/dev/full").expect("/dev/full")),
            Sink::Captured => Stdio::piped(),
        }
    }
}

/// Runs `quadftc ARGS` with its standard output and error sent to `stdout`
/// and `stderr`, and standard input from `stdin` when given.
fn quadftc_into(args: &[&str], stdout: Sink, stderr: Sink, stdin: Option<&Path>) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_quadftc"));
    command.args(args).stdout(stdout.stdio()).stderr(stderr.stdio());
    command.stdin(match stdin {
        Some(path) => Stdio::from(File::open(path).expect("stdin file")),
        None => Stdio::null(),
    });
    command.output().expect("run quadftc")
}

/// The commands that write to standard output, with what they write.
fn stdout_writers(link: &str) -> Vec<Vec<String>> {
    let campaign = concat!(env!("CARGO_MANIFEST_DIR"), "/../../campaigns/paper-5.2.toml");
    let commands: [&[&str]; 8] = [
        &["presets"],
        &["presets", "--show", "hover"],
        &["run", "--preset", "hover", "--summary"],
        &["run", "--preset", "s500", "--out", "-"],
        &["link", "--preset", "hover"],
        &["link", "--decode", link],
        &["--help"],
        &["sweep", campaign, "--case", "0"],
    ];
    commands.iter().map(|args| args.iter().map(ToString::to_string).collect()).collect()
}

/// The link of the hover preset, made by the CLI.
fn hover_link() -> String {
    let output = quadftc(&["link", "--preset", "hover"]);
    assert!(output.status.success());
    stdout(&output).trim().to_string()
}

/// Checks that `output` is one `error:` line containing `words`, exit code 2.
fn assert_one_error_line(output: &Output, words: &str, case: &str) {
    let message = stderr(output);
    assert_eq!(output.status.code(), Some(2), "{case}: {message}");
    assert_eq!(message.lines().count(), 1, "{case}: not one line:\n{message}");
    assert!(message.starts_with("error: ") && message.contains(words), "{case}: {message}");
}

#[test]
fn a_reader_that_closes_standard_output_ends_the_run_quietly_with_exit_0() {
    for args in stdout_writers(&hover_link()) {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let output = quadftc_into(&args, Sink::ClosedPipe, Sink::Captured, None);
        assert_eq!(output.status.code(), Some(0), "{args:?}: {}", stderr(&output));
        assert_eq!(stderr(&output), "", "{args:?}");
    }
}

#[test]
fn a_full_standard_output_is_one_error_line_and_exit_2() {
    for args in stdout_writers(&hover_link()) {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let output = quadftc_into(&args, Sink::Full, Sink::Captured, None);
        assert_one_error_line(&output, "to standard output: No space left on device", &format!("{args:?}"));
    }
}

#[test]
fn a_broken_standard_error_still_exits_2_without_a_panic() {
    let cases: [&[&str]; 4] = [
        // A refusal whose error line cannot be written.
        &["run", "/nonexistent/scenario.toml"],
        &["link", "--decode", "v01.Zm9v.00000000"],
        // A usage error, which clap reports.
        &["run", "--no-such-flag"],
        // A successful run whose closing status line cannot be written.
        &["run", "--preset", "hover"],
    ];
    for args in cases {
        for sink in [Sink::ClosedPipe, Sink::Full] {
            let output = quadftc_into(args, Sink::Captured, sink, None);
            assert_eq!(output.status.code(), Some(2), "{args:?} with stderr {sink:?}");
        }
    }
}

#[test]
fn out_on_a_full_disk_is_one_error_line_naming_the_file() {
    let output =
        quadftc_into(&["run", "--preset", "hover", "--out", "/dev/full"], Sink::Captured, Sink::Captured, None);
    assert_one_error_line(&output, "cannot write /dev/full: No space left on device", "--out /dev/full");
    // A device is written in place, never replaced by a rename.
    assert!(!std::fs::metadata("/dev/full").expect("/dev/full").is_file());
}

#[test]
fn out_into_a_missing_directory_or_onto_a_directory_is_refused() {
    let dir = scratch_dir("out-dir");
    let cases = [(dir.join("no/such/dir/run.csv"), "No such file or directory"), (dir.clone(), "")];
    for (path, words) in cases {
        let path = path.to_str().expect("utf-8 path");
        let output = quadftc(&["run", "--preset", "hover", "--out", path]);
        assert_one_error_line(&output, &format!("cannot write {path}"), path);
        assert!(stderr(&output).contains(words), "{}", stderr(&output));
    }
    assert!(dir.is_dir(), "a directory given as --out is left as it is");
    let _ = std::fs::remove_dir_all(dir);
}

/// A fresh directory for one test, named after it.
fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadftc-io-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

#[test]
fn out_naming_the_input_file_is_refused_and_the_input_kept() {
    let dir = scratch_dir("same-file");
    let input = dir.join("scenario.toml");
    let contents = "duration_s = 0.5\n";
    std::fs::write(&input, contents).expect("input");
    let hard_link = dir.join("hard-link.toml");
    std::fs::hard_link(&input, &hard_link).expect("hard link");
    let symlink = dir.join("symlink.toml");
    std::os::unix::fs::symlink(&input, &symlink).expect("symlink");
    let input_path = input.to_str().expect("utf-8");
    // The same file by its own path, another spelling, a hard link and a symbolic link.
    let spelled = format!("{}/../{}/scenario.toml", dir.display(), dir.file_name().expect("name").to_string_lossy());
    let names = [input_path.to_string(), spelled, path_text(&hard_link), path_text(&symlink)];
    for out in &names {
        let output = quadftc(&["run", input_path, "--out", out]);
        assert_one_error_line(&output, "is the scenario file itself", out);
        assert_eq!(std::fs::read_to_string(&input).expect("input"), contents, "{out}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

fn path_text(path: &Path) -> String {
    path.to_str().expect("utf-8 path").to_string()
}

#[test]
fn out_replaces_the_file_whole_and_keeps_its_directory_clean() {
    let dir = scratch_dir("replace");
    let out = dir.join("run.csv");
    std::fs::write(&out, "old contents").expect("old file");
    let output = quadftc(&["run", "--preset", "hover", "--out", &path_text(&out)]);
    assert!(output.status.success(), "{}", stderr(&output));
    let expected = quadftc(&["run", "--preset", "hover", "--out", "-"]).stdout;
    assert_eq!(std::fs::read(&out).expect("csv"), expected);
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(&dir).expect("dir").map(|e| e.expect("entry").file_name()).collect();
    assert_eq!(names, ["run.csv"]);
    // Written through a symbolic link, the link stays and its target changes.
    let link = dir.join("latest.csv");
    std::os::unix::fs::symlink(&out, &link).expect("symlink");
    let short = TempFile::new("short.toml", "duration_s = 0.2\n");
    assert!(quadftc(&["run", short.path(), "--out", &path_text(&link)]).status.success());
    assert!(std::fs::symlink_metadata(&link).expect("link").file_type().is_symlink());
    assert!(std::fs::read_to_string(&out).expect("csv").lines().count() == 22);
    let _ = std::fs::remove_dir_all(dir);
}

/// Concurrent runs of different scenarios writing one `--out` file, while a
/// reader polls it: every read, and the file left at the end, is the whole
/// CSV of one of the runs.
#[test]
fn concurrent_writers_of_one_out_file_leave_one_whole_run_in_20_of_20_trials() {
    const TRIALS: usize = 20;
    const WRITERS: u64 = 4;
    let dir = scratch_dir("concurrent");
    let out = dir.join("shared.csv");
    let scenarios: Vec<TempFile> = (0..WRITERS)
        .map(|seed| TempFile::new(&format!("writer{seed}.toml"), &format!("duration_s = 3.0\nseed = {seed}\n")))
        .collect();
    let expected: Vec<Vec<u8>> = scenarios.iter().map(|s| quadftc(&["run", s.path(), "--out", "-"]).stdout).collect();
    assert!(expected.windows(2).all(|w| w[0] != w[1]), "the writers' CSVs must differ for the test to see a mix");
    let (mut torn, mut reads) = (0, 0);
    for trial in 0..TRIALS {
        let _ = std::fs::remove_file(&out);
        let children: Vec<_> = scenarios
            .iter()
            .map(|s| {
                Command::new(env!("CARGO_BIN_EXE_quadftc"))
                    .args(["run", s.path(), "--out", &path_text(&out)])
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .expect("spawn writer")
            })
            .collect();
        let mut outputs = Vec::new();
        let mut running = children;
        let deadline = Instant::now() + Duration::from_secs(60);
        while !running.is_empty() && Instant::now() < deadline {
            if let Ok(bytes) = std::fs::read(&out) {
                reads += 1;
                torn += usize::from(!expected.contains(&bytes));
            }
            let (done, still) = finished_and_running(running);
            outputs.extend(done);
            running = still;
        }
        assert!(running.is_empty(), "trial {trial}: writers did not finish within 60 s");
        for output in &outputs {
            assert!(output.status.success(), "trial {trial}: {}", stderr(output));
        }
        let left = std::fs::read(&out).expect("the file exists after the runs");
        assert!(expected.contains(&left), "trial {trial}: the file is none of the runs ({} bytes)", left.len());
        let strays = std::fs::read_dir(&dir).expect("dir").count();
        assert_eq!(strays, 1, "trial {trial}: temporary files were left behind");
    }
    assert_eq!(torn, 0, "{torn} of {reads} reads during the writes saw a file equal to no run");
    let _ = std::fs::remove_dir_all(dir);
}

/// Splits children into the finished (waited for) and the still running.
fn finished_and_running(children: Vec<std::process::Child>) -> (Vec<Output>, Vec<std::process::Child>) {
    let (mut done, mut running) = (Vec::new(), Vec::new());
    for mut child in children {
        match child.try_wait().expect("try_wait") {
            Some(_) => done.push(child.wait_with_output().expect("output")),
            None => running.push(child),
        }
    }
    (done, running)
}

#[test]
fn endless_input_is_refused_at_the_size_limit_quickly() {
    let cases: [(&[&str], Option<&Path>, &str); 3] = [
        (&["run", "/dev/zero"], None, "/dev/zero is longer than 1048576 bytes"),
        (&["run", "-"], Some(Path::new("/dev/zero")), "standard input is longer than 1048576 bytes"),
        (&["link", "/dev/zero"], None, "/dev/zero is longer than 1048576 bytes"),
    ];
    for (args, stdin, words) in cases {
        let start = Instant::now();
        let output = quadftc_into(args, Sink::Captured, Sink::Captured, stdin);
        assert_one_error_line(&output, words, &format!("{args:?}"));
        // Reading 1 MiB takes milliseconds; reading on would take until memory runs out.
        assert!(start.elapsed() < Duration::from_secs(10), "{args:?} took {:?}", start.elapsed());
    }
}

#[test]
fn input_of_exactly_the_limit_is_read_and_one_byte_more_is_not() {
    const LIMIT: usize = 1 << 20;
    let head = "duration_s = 0.2\n";
    // A comment pads the file to the length wanted.
    let padded = |length: usize| format!("{head}#{}\n", "x".repeat(length - head.len() - 2));
    let at_limit = TempFile::new("at-limit.toml", &padded(LIMIT));
    let output = quadftc(&["run", at_limit.path()]);
    assert!(output.status.success(), "{}", stderr(&output));
    let over = TempFile::new("over-limit.toml", &padded(LIMIT + 1));
    assert_one_error_line(&quadftc(&["run", over.path()]), "is longer than 1048576 bytes", "limit + 1");
}

#[test]
fn input_that_is_not_utf8_is_one_error_line() {
    let path = std::env::temp_dir().join(format!("quadftc-io-latin1-{}.toml", std::process::id()));
    std::fs::write(&path, b"duration_s = 1.0\n# caf\xe9\n").expect("file");
    let output = quadftc(&["run", &path_text(&path)]);
    assert_one_error_line(&output, "is not UTF-8 text (invalid byte at offset 22)", "latin-1");
    let _ = std::fs::remove_file(path);
}

#[test]
fn a_scenario_is_read_from_standard_input_as_toml_or_json() {
    for (name, text) in
        [("stdin.toml", "duration_s = 0.5\nseed = 2\n"), ("stdin.json", "{\"duration_s\": 0.5, \"seed\": 2}")]
    {
        let file = TempFile::new(name, text);
        let output =
            quadftc_into(&["run", "-", "--summary"], Sink::Captured, Sink::Captured, Some(Path::new(file.path())));
        assert!(output.status.success(), "{name}: {}", stderr(&output));
        assert_eq!(output.stdout, quadftc(&["run", file.path(), "--summary"]).stdout, "{name}");
    }
    let bad = TempFile::new("bad-stdin.toml", "duration_s = 0.0\n");
    let output = quadftc_into(&["run", "-"], Sink::Captured, Sink::Captured, Some(Path::new(bad.path())));
    assert_one_error_line(&output, "standard input: duration_s: must be greater than 0", "bad stdin");
}

#[test]
fn link_never_prints_a_link_that_decode_refuses() {
    // A disc's size_m is not a disc's field; a NaN there once passed into a
    // link that `link --decode` refused.
    let file = TempFile::new(
        "nan-disc.toml",
        "duration_s = 1.0\n[world]\n[[world.shapes]]\nground = \"person\"\ncenter_m = [1.0, 1.0]\nradius_m = 0.4\nsize_m = [nan, 1.0]\n",
    );
    let output = quadftc(&["link", file.path()]);
    if output.status.success() {
        let url = String::from_utf8(output.stdout).expect("utf-8");
        let decoded = quadftc(&["link", "--decode", url.trim()]);
        assert!(decoded.status.success(), "link printed a link that --decode refuses: {}", stderr(&decoded));
    } else {
        assert_one_error_line(&output, "size_m", "a NaN size");
    }
    // Every preset's link reads back.
    for preset in quadftc_sim::PRESETS {
        let url = quadftc(&["link", "--preset", preset.name]).stdout;
        let url = String::from_utf8(url).expect("utf-8");
        assert!(quadftc(&["link", "--decode", url.trim()]).status.success(), "{}", preset.name);
    }
}

#[test]
fn a_too_long_link_is_refused_before_it_is_decoded() {
    // Linux passes at most 128 KiB in one argument, so this is as long as a
    // link given on the command line gets.
    let long = format!("v1.{}.00000000", "A".repeat(100_000));
    let output = quadftc(&["link", "--decode", &long]);
    assert_one_error_line(&output, "100012 bytes long, and a link may be at most 65536 bytes", "long link");
}

#[test]
fn a_line_break_in_a_file_name_or_a_key_stays_inside_one_error_line() {
    let output = quadftc(&["run", "/nonexistent/two\nlines.toml"]);
    assert_one_error_line(&output, "cannot read /nonexistent/two\\nlines.toml", "file name");
    let key = TempFile::new("key.json", "{\"duration_s\": 1.0, \"a\\nb\": 2}");
    assert_one_error_line(&quadftc(&["run", key.path()]), "unknown field `a\\nb`", "JSON key");
    let key = TempFile::new("key.toml", "duration_s = 1.0\n\"a\\nb\" = 2\n");
    assert_one_error_line(&quadftc(&["run", key.path()]), "unknown field `a\\nb`", "TOML key");
}
