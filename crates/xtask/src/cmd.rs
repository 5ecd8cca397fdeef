//! Running external commands: print what runs, stream or log its output, and turn a
//! failure into one error line that names the command and its exit status.

use std::borrow::Cow;
use std::ffi::OsStr;
use std::fs::{self, File};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

/// Directory, relative to the workspace root, holding the logs of long and noisy installs.
const LOG_DIR: &str = "target/xtask-logs";

/// How many closing lines of a failed command's log are echoed to the terminal.
const LOG_TAIL_LINES: usize = 20;

/// A `cargo` command without arguments.
///
/// Plain `cargo` from PATH rather than `$CARGO`: rustup exports `RUSTUP_TOOLCHAIN` to
/// `cargo xtask`, so the proxy resolves to the very toolchain running xtask, and the
/// printed `$ cargo ...` line can be pasted into a shell as is.
pub fn cargo() -> Command {
    Command::new("cargo")
}

/// Path of the log file `name` under [`LOG_DIR`].
pub fn log_path(name: &str) -> PathBuf {
    Path::new(LOG_DIR).join(name)
}

/// Prints `$ <cmd>`, runs it with the terminal's stdin/stdout/stderr and fails unless it
/// exits successfully.
pub fn run(cmd: &mut Command) -> Result<()> {
    let shown = display(cmd);
    println!("$ {shown}");
    // The child writes to the same terminal; flush so our line comes before its output.
    std::io::stdout().flush().context("cannot write to stdout")?;
    let status = cmd.status().with_context(|| format!("cannot start `{shown}`"))?;
    if !status.success() {
        bail!("`{shown}` failed with {status}");
    }
    Ok(())
}

/// How often a command under a timeout is polled.
const POLL_INTERVAL: Duration = Duration::from_millis(20);

/// Like [`run`], but kills the command and fails if it has not finished within `timeout`.
pub fn run_with_timeout(cmd: &mut Command, timeout: Duration) -> Result<()> {
    let shown = display(cmd);
    println!("$ {shown}");
    std::io::stdout().flush().context("cannot write to stdout")?;
    let mut child = cmd.spawn().with_context(|| format!("cannot start `{shown}`"))?;
    let status = wait_or_kill(&mut child, timeout, &shown)?;
    if !status.success() {
        bail!("`{shown}` failed with {status}");
    }
    Ok(())
}

/// Runs `cmd` with stdin closed and stderr on the terminal, and returns its stdout;
/// fails if it exits unsuccessfully or has not finished within `timeout` (then it is killed).
pub fn output_with_timeout(cmd: &mut Command, timeout: Duration) -> Result<String> {
    let shown = display(cmd);
    println!("$ {shown}");
    std::io::stdout().flush().context("cannot write to stdout")?;
    let mut child =
        cmd.stdin(Stdio::null()).stdout(Stdio::piped()).spawn().with_context(|| format!("cannot start `{shown}`"))?;
    // Read on another thread so a chatty child never blocks on a full pipe while we wait.
    let mut stdout = child.stdout.take().context("the child's stdout is piped")?;
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut text).map(|_| text)
    });
    let status = wait_or_kill(&mut child, timeout, &shown)?;
    let text = match reader.join() {
        Ok(read) => read.with_context(|| format!("cannot read the output of `{shown}`"))?,
        Err(_) => bail!("the reader of `{shown}` panicked"),
    };
    if !status.success() {
        print!("{text}");
        bail!("`{shown}` failed with {status}");
    }
    Ok(text)
}

/// Waits for `child` until `timeout`, then kills it and fails.
fn wait_or_kill(child: &mut Child, timeout: Duration, shown: &str) -> Result<ExitStatus> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(status) = child.try_wait().with_context(|| format!("cannot wait for `{shown}`"))? {
            return Ok(status);
        }
        if Instant::now() >= deadline {
            // Killing can only fail if it has just exited, which is what we want anyway.
            let _ = child.kill();
            let _ = child.wait();
            bail!("`{shown}` did not finish within {:.1} s and was stopped", timeout.as_secs_f64());
        }
        std::thread::sleep(POLL_INTERVAL);
    }
}

/// Prints `$ <cmd>`, runs it with its stdout echoed line by line, and returns the sum of
/// what `passed_in` counts in those lines (the passed tests of a test runner's summary);
/// fails unless the command exits successfully.
pub fn run_counting(cmd: &mut Command, passed_in: fn(&str) -> usize) -> Result<usize> {
    let shown = display(cmd);
    println!("$ {shown}");
    std::io::stdout().flush().context("cannot write to stdout")?;
    let mut child = cmd.stdout(Stdio::piped()).spawn().with_context(|| format!("cannot start `{shown}`"))?;
    let mut passed = 0;
    if let Some(stdout) = child.stdout.take() {
        let mut terminal = std::io::stdout().lock();
        for line in BufReader::new(stdout).lines() {
            let line = line.context("cannot read the test output")?;
            passed += passed_in(&line);
            writeln!(terminal, "{line}").context("cannot write to stdout")?;
        }
    }
    let status = child.wait().with_context(|| format!("cannot wait for `{shown}`"))?;
    if !status.success() {
        bail!("`{shown}` failed with {status}");
    }
    Ok(passed)
}

/// The passed count of a libtest (or wasm-bindgen-test) summary such as
/// `test result: ok. 22 passed; 0 failed; 0 ignored; ...`; 0 for any other line.
pub fn passed_in_result_line(line: &str) -> usize {
    let Some(rest) = line.trim().strip_prefix("test result: ") else { return 0 };
    rest.split(['.', ';'])
        .find_map(|part| part.trim().strip_suffix(" passed"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or(0)
}

/// A finished command whose output went to a log file.
pub struct Logged {
    /// The command line, for error messages.
    shown: String,
    /// How it exited.
    status: ExitStatus,
    /// Where its output is.
    log: PathBuf,
}

impl Logged {
    /// Whether the command exited successfully.
    pub fn success(&self) -> bool {
        self.status.success()
    }

    /// The text of the log; empty if it cannot be read.
    pub fn log_text(&self) -> String {
        fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// `Ok` on success; otherwise echoes the end of the log and returns an error naming
    /// the command, its exit status and the log file.
    pub fn check(self) -> Result<()> {
        if self.success() {
            return Ok(());
        }
        eprintln!("--- last lines of {} ---", self.log.display());
        for line in tail(&self.log_text(), LOG_TAIL_LINES) {
            eprintln!("{line}");
        }
        eprintln!("---");
        bail!("`{}` failed with {}; full log: {}", self.shown, self.status, self.log.display());
    }
}

/// Runs `cmd` with its stdout and stderr sent to the file `log` (stdin closed, so nothing
/// can wait for input) and fails unless it exits successfully; see [`Logged::check`].
pub fn run_logged(cmd: &mut Command, log: &Path) -> Result<()> {
    spawn_logged(cmd, log)?.check()
}

/// Like [`run_logged`], but hands back the result so the caller can look at the log
/// before deciding whether the failure is final. Fails only if `cmd` cannot start.
pub fn spawn_logged(cmd: &mut Command, log: &Path) -> Result<Logged> {
    let shown = display(cmd);
    let file = create_log(log, &shown)?;
    let stderr = file.try_clone().with_context(|| format!("cannot reuse log file {}", log.display()))?;
    let status = cmd
        .stdin(Stdio::null())
        .stdout(file)
        .stderr(stderr)
        .status()
        .with_context(|| format!("cannot start `{shown}`"))?;
    Ok(Logged { shown, status, log: log.to_path_buf() })
}

/// Creates `log` (and its directory) and writes the command line at its top, so the log
/// says on its own what produced it.
fn create_log(log: &Path, shown: &str) -> Result<File> {
    if let Some(dir) = log.parent() {
        fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let mut file = File::create(log).with_context(|| format!("cannot create log file {}", log.display()))?;
    writeln!(file, "$ {shown}").with_context(|| format!("cannot write {}", log.display()))?;
    Ok(file)
}

/// The last `n` lines of `text`.
fn tail(text: &str, n: usize) -> Vec<&str> {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].to_vec()
}

/// Runs `cmd` silently to detect something, returning its stdout if it exited
/// successfully and `None` if it failed or could not be started (e.g. not installed).
pub fn probe(cmd: &mut Command) -> Option<String> {
    let output = cmd.stdin(Stdio::null()).stderr(Stdio::null()).output().ok()?;
    output.status.success().then(|| String::from_utf8_lossy(&output.stdout).into_owned())
}

/// Whether `program` can be started, judged by `program --version` succeeding.
pub fn has_program(program: &str) -> bool {
    probe(Command::new(program).arg("--version")).is_some()
}

/// The command as one shell-like line: the environment it sets, the program, the arguments.
pub fn display(cmd: &Command) -> String {
    let envs = cmd.get_envs().filter_map(|(key, value)| {
        // Removed variables (value `None`) are not shown: the line stays short and the
        // removal only matters for tools that would otherwise redirect to another rustc.
        value.map(|value| format!("{}={}", key.to_string_lossy(), quote(value)))
    });
    let program = std::iter::once(quote(cmd.get_program()).into_owned());
    let args = cmd.get_args().map(|arg| quote(arg).into_owned());
    envs.chain(program).chain(args).collect::<Vec<_>>().join(" ")
}

/// Quotes `word` for a POSIX shell when it holds characters the shell would interpret.
fn quote(word: &OsStr) -> Cow<'_, str> {
    let word = word.to_string_lossy();
    let plain = |c: char| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c);
    if !word.is_empty() && word.chars().all(plain) {
        word
    } else {
        Cow::Owned(format!("'{}'", word.replace('\'', r"'\''")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_shows_env_program_and_args() {
        let mut cmd = Command::new("cargo");
        cmd.args(["build", "-Zbuild-std=core,alloc"]).env("RUSTC_BOOTSTRAP", "1").env_remove("RUSTUP_TOOLCHAIN");
        assert_eq!(display(&cmd), "RUSTC_BOOTSTRAP=1 cargo build -Zbuild-std=core,alloc");
    }

    #[test]
    fn quote_leaves_plain_words_and_quotes_the_rest() {
        assert_eq!(quote(OsStr::new("--target-dir")), "--target-dir");
        assert_eq!(quote(OsStr::new("-f=${Status}")), "'-f=${Status}'");
        assert_eq!(quote(OsStr::new("it's")), r"'it'\''s'");
        assert_eq!(quote(OsStr::new("")), "''");
    }

    #[test]
    fn tail_keeps_the_last_lines() {
        assert_eq!(tail("a\nb\nc\n", 2), ["b", "c"]);
        assert_eq!(tail("a\nb", 5), ["a", "b"]);
        assert!(tail("", 3).is_empty());
    }

    #[test]
    fn probe_captures_stdout_and_reports_failures() {
        assert_eq!(probe(Command::new("sh").args(["-c", "echo hi"])), Some("hi\n".to_string()));
        assert_eq!(probe(Command::new("sh").args(["-c", "exit 3"])), None);
        assert_eq!(probe(&mut Command::new("no-such-program-xtask")), None);
    }

    #[test]
    fn run_names_the_command_and_its_status() {
        let err = run(Command::new("sh").args(["-c", "exit 3"])).unwrap_err().to_string();
        assert_eq!(err, "`sh -c 'exit 3'` failed with exit status: 3");
    }

    #[test]
    fn timeouts_stop_slow_commands_and_keep_fast_ones() {
        let out = output_with_timeout(Command::new("sh").args(["-c", "echo fast"]), Duration::from_secs(10));
        assert_eq!(out.unwrap(), "fast\n");
        let start = Instant::now();
        let err = run_with_timeout(Command::new("sleep").arg("5"), Duration::from_millis(200)).unwrap_err();
        assert!(err.to_string().contains("did not finish within 0.2 s"), "{err}");
        assert!(start.elapsed() < Duration::from_secs(4), "the child was killed, not waited for");
        let err = output_with_timeout(Command::new("sh").args(["-c", "exit 2"]), Duration::from_secs(10));
        assert!(err.unwrap_err().to_string().contains("exit status: 2"));
    }

    #[test]
    fn failed_logged_command_names_its_log() {
        let log = std::env::temp_dir().join(format!("xtask-fail-{}.log", std::process::id()));
        let logged = spawn_logged(Command::new("sh").args(["-c", "echo boom; exit 4"]), &log).unwrap();
        assert!(!logged.success());
        assert!(logged.log_text().contains("boom"));
        let err = logged.check().unwrap_err().to_string();
        fs::remove_file(&log).unwrap();
        assert!(err.contains("exit status: 4"), "{err}");
        assert!(err.ends_with(&format!("full log: {}", log.display())), "{err}");
    }

    #[test]
    fn run_logged_writes_the_log() {
        let log = std::env::temp_dir().join(format!("xtask-test-{}.log", std::process::id()));
        run_logged(Command::new("sh").args(["-c", "echo out; echo err >&2"]), &log).unwrap();
        let text = fs::read_to_string(&log).unwrap();
        fs::remove_file(&log).unwrap();
        assert!(text.starts_with("$ sh -c "), "{text}");
        assert!(text.contains("out\n") && text.contains("err\n"), "{text}");
    }
}
