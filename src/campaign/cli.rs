//! `backstep campaign FILE [--cases N] [--jobs J] [--shard I/N] --out DIR`:
//! the I/O shell around the campaign — reads the file, flies the cases on
//! a thread pool with a progress bar (on a terminal only), writes
//! results.parquet, summary.md and the plots, prints the summary and the
//! speed, and sets the exit code (0 every case passes, 1 any fails or
//! cannot be flown, 2 bad input).

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::str::FromStr;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use super::draw::{case, shard_range};
use super::file;
use super::results::Verdict;
use super::summary::{self, Speed};

/// `--shard I/N`: the I-th of N contiguous slices of the case list.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}`: expected I/N, e.g. 1/4"))?;
        let parse = |x: &str| {
            x.trim()
                .parse::<usize>()
                .map_err(|_| format!("`{s}`: `{x}` is not a whole number"))
        };
        let (index, count) = (parse(i)?, parse(n)?);
        if count == 0 || !(1..=count).contains(&index) {
            return Err(format!("`{s}`: needs 1 ≤ I ≤ N"));
        }
        Ok(Shard { index, count })
    }
}

#[derive(Debug, Clone, clap::Args)]
pub struct CampaignArgs {
    /// Campaign file (TOML), e.g. tests/campaigns/example.toml
    pub file: PathBuf,
    /// Number of cases (default: the file's `cases`)
    #[arg(long)]
    pub cases: Option<usize>,
    /// Flights in parallel (default: every core)
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Fly only the I-th of N contiguous slices of the cases (e.g. 2/4)
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Output folder: results.parquet, summary.md, plots
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the PNG plots
    #[arg(long)]
    pub no_plots: bool,
}

/// The process's CPU time (user + system) so far, where it can be read.
fn cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        // SAFETY: getrusage writes one rusage struct into the zeroed one it is given
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
            return None;
        }
        let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        Some(tv(u.ru_utime) + tv(u.ru_stime))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// Print to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn say(text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|()| out.flush());
}

/// The `campaign` subcommand.
pub fn run(args: &CampaignArgs) -> ExitCode {
    match run_inner(args) {
        Ok(all_pass) => {
            if all_pass {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("backstep: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run_inner(args: &CampaignArgs) -> anyhow::Result<bool> {
    let mut c = file::load(&args.file)?;
    if let Some(n) = args.cases {
        if n == 0 || n as i64 > file::MAX_CASES {
            anyhow::bail!("--cases: must be within 1..={}", file::MAX_CASES);
        }
        c.cases = n;
    }
    let jobs = match args.jobs {
        Some(0) => anyhow::bail!("--jobs: must be ≥ 1"),
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let shard = args.shard.unwrap_or(Shard { index: 1, count: 1 });
    let indices = shard_range(c.cases, shard.index, shard.count);
    let range_text = if shard.count == 1 {
        "all of them".to_string()
    } else {
        format!(
            "shard {}/{}: cases {}..{}",
            shard.index, shard.count, indices.start, indices.end
        )
    };
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.out.display()))?;

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| anyhow::anyhow!("thread pool: {e}"))?;
    let bar = ProgressBar::with_draw_target(
        Some(indices.len() as u64),
        if std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} cases, {per_sec}, eta {eta}")
            .expect("a fixed template")
            .progress_chars("=> "),
    );
    bar.set_prefix(c.name.clone());

    let cpu0 = cpu_seconds();
    let started = Instant::now();
    let campaign = &c;
    let rows = pool.install(|| {
        indices
            .clone()
            .into_par_iter()
            .map(|i| {
                let row = super::fly_case(campaign, &case(campaign, i));
                bar.inc(1);
                row
            })
            .collect::<Vec<_>>()
    });
    let wall_s = started.elapsed().as_secs_f64();
    let cpu_s = cpu0.zip(cpu_seconds()).map(|(a, b)| b - a);
    bar.finish_and_clear();

    let speed = Speed {
        jobs,
        cases: rows.len(),
        wall_s,
        sim_s: rows.iter().map(|r| r.sim_s).sum(),
        cpu_s,
    };
    let table = super::table(&c, rows);
    let parquet = args.out.join("results.parquet");
    table.write_parquet(&parquet)?;
    let md = summary::markdown(&c, &table, &args.out, &range_text, Some(&speed));
    let md_path = args.out.join("summary.md");
    std::fs::write(&md_path, md).map_err(|e| anyhow::anyhow!("{}: {e}", md_path.display()))?;
    if !args.no_plots {
        // a machine without fonts still gets its results and summary
        if let Err(e) = super::plot::write_all(&args.out, &table) {
            eprintln!("warning: {}: plots not written: {e}", args.out.display());
        }
    }
    say(&summary::console(&c, &table, &args.out));
    say(&format!(
        "\n  outputs: {} (results.parquet, summary.md{})\n  {}\n",
        args.out.display(),
        if args.no_plots { "" } else { ", plots" },
        speed.text()
    ));
    Ok(table.rows.iter().all(|r| r.verdict == Verdict::Pass))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_bad_ones_are_refused() {
        assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, count: 4 }));
        for bad in ["0/2", "3/2", "1/0", "1", "a/2", "1/-2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
