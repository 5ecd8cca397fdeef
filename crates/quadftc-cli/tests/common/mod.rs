//! Helpers shared by the CLI's integration tests: run the binary, read its
//! output, and scratch files that clean up after themselves.

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `quadftc` with `args`.
pub fn quadftc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadftc")).args(args).output().expect("run quadftc")
}

/// Its standard output as text.
pub fn stdout(output: &Output) -> String {
    String::from_utf8(output.stdout.clone()).expect("utf-8 stdout")
}

/// Its standard error as text.
pub fn stderr(output: &Output) -> String {
    String::from_utf8(output.stderr.clone()).expect("utf-8 stderr")
}

/// A scratch file unique to one test, removed when dropped.
pub struct TempFile(PathBuf);

impl TempFile {
    /// Writes `contents` to a file called `name` in this test run's folder.
    pub fn new(name: &str, contents: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("quadftc-cli-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join(name);
        std::fs::write(&path, contents).expect("write temp file");
        TempFile(path)
    }

    /// The file's path.
    pub fn path(&self) -> &str {
        self.0.to_str().expect("utf-8 path")
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}
