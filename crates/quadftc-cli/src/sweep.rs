//! `quadftc sweep`: a campaign from the command line. Reads the campaign
//! file and its base scenario, prints one case, or runs the cases on every
//! core with a progress bar (Ctrl-C keeps the finished cases; the same
//! command resumes), one shard of them, or merges shards' results.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use quadftc_campaign::campaign::BaseScenario;
use quadftc_campaign::{Campaign, CampaignFile};
use quadftc_sim::preset;
use quadftc_sweep::{self as host, Shard};

/// Set by Ctrl-C: start no new case.
static STOP: AtomicBool = AtomicBool::new(false);

/// Exit status of an interrupted campaign (128 + SIGINT, as shells report it).
const INTERRUPTED: i32 = 130;

/// `quadftc sweep` arguments.
#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// Campaign file (TOML): a base scenario and axes over its fields.
    #[arg(value_name = "CAMPAIGN", required = true)]
    campaign: Option<PathBuf>,
    /// Print case K as a complete TOML scenario instead of running.
    #[arg(long, value_name = "K")]
    case: Option<u64>,
    /// Results directory (cases.csv, cases.parquet, aggregate.csv,
    /// report.html); the campaign file's name with `.results` by default.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Run only shard K of N (the cases whose id is K modulo N), for
    /// `quadftc sweep merge`.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Threads (every core by default).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Combine the results of every shard of a campaign into one directory.
    Merge {
        /// Where the merged results go.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// The shards' results directories.
        #[arg(value_name = "SHARD_DIR", required = true)]
        shards: Vec<PathBuf>,
    },
}

/// Runs `quadftc sweep`.
pub fn execute(args: SweepArgs) -> Result<()> {
    if let Some(SweepCommand::Merge { out, shards }) = args.command {
        let aggregate = host::merge(&shards, &out)?;
        return print_table(&aggregate);
    }
    let Some(path) = args.campaign else { bail!("give a CAMPAIGN file") };
    let campaign = read_campaign(&path)?;
    if let Some(k) = args.case {
        return crate::write_stdout("the case", &campaign.case(k)?.to_toml_string());
    }
    let shard = match args.shard.as_deref() {
        None => Shard::ALL,
        Some(text) => Shard::parse(text).with_context(|| format!("--shard {text}: must be K/N with 0 <= K < N"))?,
    };
    let out = args.out.unwrap_or_else(|| path.with_extension("results"));
    let prepared = host::prepare(campaign, &out, shard)?;
    let threads = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    ctrlc::set_handler(|| {
        // A second Ctrl-C leaves at once; the table is whole up to its last newline.
        if STOP.swap(true, Ordering::SeqCst) {
            std::process::exit(INTERRUPTED);
        }
    })
    .context("cannot catch Ctrl-C")?;
    let bar = progress_bar(prepared.total(), prepared.done);
    let report = host::run(&prepared, threads, &STOP, |done, _| bar.set_position(done))?;
    bar.finish_and_clear();
    if !report.complete() {
        // Said where it can be; the exit code carries it when stderr is gone.
        let _ = crate::write_stderr_line(
            "the interruption",
            &format!(
                "interrupted: {} of {} cases kept in {}; run the same command again to resume",
                report.done,
                report.total,
                out.display()
            ),
        );
        std::process::exit(INTERRUPTED);
    }
    if shard == Shard::ALL {
        print_table(&host::finish(&out)?)
    } else {
        crate::write_stderr_line(
            "the shard's figures",
            &format!(
                "shard {}/{}: {} cases in {}; combine the shards with `quadftc sweep merge`",
                shard.index,
                shard.count,
                report.done,
                out.display()
            ),
        )
    }
}

/// Cases done, rate and time left on standard error; hidden when standard
/// error is not a terminal (indicatif's stderr target checks it).
fn progress_bar(total: u64, done: u64) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{bar:30} {pos}/{len} cases  {per_sec}  {elapsed} elapsed, {eta} left")
    {
        bar.set_style(style);
    }
    bar.set_position(done);
    bar.enable_steady_tick(Duration::from_millis(250));
    bar
}

/// Reads a campaign file and its base (a preset, or a file beside it).
fn read_campaign(path: &Path) -> Result<Campaign> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let file = CampaignFile::from_toml_str(&text).with_context(|| path.display().to_string())?;
    let base = match &file.base {
        BaseScenario::Preset(name) => preset(name).context("base.preset")?,
        BaseScenario::File(relative) => {
            let beside = path.parent().unwrap_or(Path::new(".")).join(relative);
            crate::read_scenario(&beside).context("base.file")?
        }
    };
    Campaign::new(file, &base).with_context(|| path.display().to_string())
}

/// The aggregate CSV as aligned columns on standard output.
fn print_table(csv: &str) -> Result<()> {
    let rows: Vec<Vec<String>> = csv.lines().map(quadftc_campaign::row::split_csv_line).collect();
    let columns = rows.first().map_or(0, Vec::len);
    let widths: Vec<usize> = (0..columns)
        .map(|i| rows.iter().map(|row| row.get(i).map_or(0, |cell| shown(cell).len())).max().unwrap_or(0))
        .collect();
    let mut table = String::new();
    for row in &rows {
        let cells: Vec<String> =
            row.iter().zip(&widths).map(|(cell, &width)| format!("{:>width$}", shown(cell))).collect();
        table.push_str(cells.join("  ").trim_end());
        table.push('\n');
    }
    crate::write_stdout("the aggregate", &table)
}

/// A cell as the table shows it: reals to four decimals.
fn shown(cell: &str) -> String {
    match cell.parse::<f64>() {
        Ok(x) if cell.contains(['.', 'e']) => format!("{x:.4}"),
        _ => cell.to_string(),
    }
}
