//! `quadftc run --ulog PATH`: the run as a ULog file (quadftc-sim's
//! `ulog`), written from the same run as `--out` and the summary (the
//! scenario flies once), into a temporary file beside `PATH` that is renamed
//! over it only once the run and the log are whole, as `--out` is.

use std::io::{self, Write};
use std::path::Path;

use anyhow::{Context, Result};
use quadftc_sim::Scenario;
use quadftc_sim::telemetry::{COLUMNS, Record, push_row_values};
use quadftc_sim::ulog::UlogWriter;

/// The ULog side of a run: rows go to the log as the run makes them.
pub struct UlogSink<'a> {
    writer: UlogWriter,
    file: io::BufWriter<&'a mut dyn Write>,
    bytes: Vec<u8>,
    row: Vec<f64>,
    /// The first write that failed; the run goes on, and the log is then refused.
    failed: Option<io::Error>,
}

impl UlogSink<'_> {
    /// Logs one record.
    pub fn push(&mut self, record: &Record) {
        if self.failed.is_some() {
            return;
        }
        self.row.clear();
        push_row_values(record, &mut self.row);
        self.bytes.clear();
        self.writer.push(&self.row, &mut self.bytes);
        if let Err(e) = self.file.write_all(&self.bytes) {
            self.failed = Some(e);
        }
    }
}

/// Runs `run` with a [`UlogSink`] writing the ULog of `scenario` to `path`,
/// which is replaced only when `run` succeeds and the log is whole.
pub fn write_with<T>(
    path: &Path,
    scenario: &Scenario,
    flush: crate::Flush,
    run: impl FnOnce(&mut UlogSink) -> Result<T>,
) -> Result<T> {
    let mut run_failure = None;
    let written = crate::write_replacing(path, flush, |file| {
        let mut head = Vec::new();
        let writer = UlogWriter::new(scenario, &mut head);
        let mut file = io::BufWriter::new(file as &mut dyn Write);
        file.write_all(&head)?;
        let mut sink =
            UlogSink { writer, file, bytes: Vec::new(), row: Vec::with_capacity(COLUMNS.len()), failed: None };
        match run(&mut sink) {
            // An error leaves the temporary file unrenamed, and removed.
            Err(error) => {
                run_failure = Some(error);
                Err(io::Error::other("the run failed"))
            }
            Ok(value) => match sink.failed.take() {
                Some(error) => Err(error),
                None => sink.file.flush().map(|()| value),
            },
        }
    });
    if let Some(error) = run_failure {
        return Err(error);
    }
    written.with_context(|| format!("cannot write {}", path.display()))
}
