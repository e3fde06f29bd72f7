//! `backstep fly FILE... [--out DIR]`: the I/O shell around the runner —
//! reads scripts, shows progress, prints the tables, writes the outputs and
//! sets the exit code (0 all criteria pass, 1 any fails, 2 bad input).

use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use super::report::{self, Outcome};
use super::runner::{self, Flight, Setup};
use super::script;
use super::Expect;

#[derive(Debug, Clone, clap::Args)]
pub struct FlyArgs {
    /// Maneuver scripts (TOML), e.g. tests/maneuvers/*.toml
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output folder; each script writes to DIR/<script name>/
    #[arg(long, default_value = "target/fly")]
    pub out: PathBuf,
    /// Skip the PNG plots
    #[arg(long)]
    pub no_plots: bool,
    /// Skip run.csv
    #[arg(long)]
    pub no_csv: bool,
    /// Write the overview table as Markdown to this file
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Override a parameter after the script's own (NAME=VALUE; repeatable),
    /// for tuning sweeps
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
}

/// What to write for a flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outputs {
    pub csv: bool,
    pub plots: bool,
    pub tlog: bool,
    pub summary: bool,
}

impl Outputs {
    pub const ALL: Outputs = Outputs {
        csv: true,
        plots: true,
        tlog: true,
        summary: true,
    };
    pub const NONE: Outputs = Outputs {
        csv: false,
        plots: false,
        tlog: false,
        summary: false,
    };

    /// What the flight must keep to write these outputs.
    pub fn keep(self) -> runner::Keep {
        runner::Keep {
            records: self.csv,
            tlog: self.tlog,
        }
    }
}

/// A script that could not be flown.
#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    #[error("{0}")]
    Script(#[from] script::ScriptError),
    #[error("{0}")]
    Setup(#[from] runner::SetupError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> FlyError + '_ {
    move |source| FlyError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Read and validate a script; `cli` parameter values apply last.
///
/// # Errors
/// The file cannot be read or the script is invalid (with line and field).
pub fn load(path: &Path, cli: &[(String, f32)]) -> Result<Setup, FlyError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let s = script::parse(&text, &path.display().to_string())?;
    Ok(runner::setup(s, cli)?)
}

/// Fly one script and write what `outputs` asks for under `dir`.
/// `progress(sim_s)` is called about once per simulated second.
///
/// # Errors
/// A bad script, a plant that cannot trim, an output that cannot be written.
pub fn fly_file(
    path: &Path,
    dir: Option<&Path>,
    outputs: Outputs,
    progress: &mut dyn FnMut(f64),
) -> Result<(Outcome, Setup, Flight), FlyError> {
    let setup = load(path, &[])?;
    let flight = runner::fly(&setup, outputs.keep(), progress)?;
    let outcome = Outcome::judge(&setup, &flight);
    if let Some(dir) = dir {
        write_outputs(dir, outputs, &outcome, &setup, &flight)?;
    }
    Ok((outcome, setup, flight))
}

/// Write run.csv, summary.json, the plots and the telemetry log.
///
/// # Errors
/// Any file that cannot be written.
pub fn write_outputs(
    dir: &Path,
    outputs: Outputs,
    o: &Outcome,
    setup: &Setup,
    flight: &Flight,
) -> Result<(), FlyError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    if outputs.csv {
        let p = dir.join("run.csv");
        let f = std::fs::File::create(&p).map_err(io_err(&p))?;
        let mut w = BufWriter::with_capacity(1 << 20, f);
        let law = flight.signal_names;
        super::record::Record::write_header(&mut w, law).map_err(io_err(&p))?;
        for r in &flight.records {
            r.write_csv(&mut w, law.len()).map_err(io_err(&p))?;
        }
        w.flush().map_err(io_err(&p))?;
    }
    if outputs.plots {
        // a machine without fonts still gets its CSV and verdicts
        if let Err(e) = super::plot::write_all(dir, o, flight.plot_records(), flight.signal_names) {
            eprintln!("warning: {}: plots not written: {e}", dir.display());
        }
    }
    if outputs.tlog && !flight.tlog.is_empty() {
        let p = dir.join("telemetry.tlog");
        std::fs::write(&p, &flight.tlog).map_err(io_err(&p))?;
    }
    if outputs.summary {
        let p = dir.join("summary.json");
        let text = serde_json::to_string_pretty(&report::summary_json(o, setup, flight))
            .unwrap_or_default();
        std::fs::write(&p, text + "\n").map_err(io_err(&p))?;
    }
    Ok(())
}

/// Parse `NAME=VALUE` pairs from the command line.
///
/// # Errors
/// A malformed pair or a value that is not a number.
pub fn parse_sets(set: &[String]) -> Result<Vec<(String, f32)>, FlyError> {
    set.iter()
        .map(|kv| {
            let bad = |message: String| runner::SetupError::Script {
                file: "--set".to_string(),
                line: 0,
                field: kv.clone(),
                message,
            };
            let (name, value) = kv
                .split_once('=')
                .ok_or_else(|| bad("expected NAME=VALUE".to_string()))?;
            let v: f32 = value
                .trim()
                .parse()
                .map_err(|_| bad(format!("`{value}` is not a number")))?;
            Ok((name.trim().to_string(), v))
        })
        .collect()
}

/// A progress line on stderr, only when stderr is a terminal, at most every
/// half second of wall time.
struct Progress {
    enabled: bool,
    last: Instant,
    shown: bool,
}

impl Progress {
    fn new() -> Self {
        Progress {
            enabled: std::io::stderr().is_terminal(),
            last: Instant::now(),
            shown: false,
        }
    }

    fn show(&mut self, name: &str, sim_s: f64, total_s: f64) {
        if self.enabled && self.last.elapsed() >= Duration::from_millis(500) {
            self.last = Instant::now();
            self.shown = true;
            eprint!("\r  {name}: {sim_s:.1} / {total_s:.1} s simulated ");
        }
    }

    fn clear(&mut self) {
        if self.shown {
            eprint!("\r{:60}\r", "");
            self.shown = false;
        }
    }
}

fn dir_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Print to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn say(text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|()| out.flush());
}

/// The `fly` subcommand.
pub fn run(args: FlyArgs) -> ExitCode {
    let outputs = Outputs {
        csv: !args.no_csv,
        plots: !args.no_plots,
        tlog: true,
        summary: true,
    };
    let mut outcomes = Vec::new();
    let mut bad_input = false;
    for path in &args.files {
        // the whole run, which the speed figure (the lockstep loop) leaves out
        let started = std::time::Instant::now();
        let mut progress = Progress::new();
        let setup = match parse_sets(&args.set).and_then(|cli| load(path, &cli)) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: {e}");
                bad_input = true;
                continue;
            }
        };
        let name = setup.script.name.clone();
        let total = setup.script.duration_s;
        let dir = args.out.join(dir_name(&name));
        let flown = runner::fly(&setup, outputs.keep(), &mut |t| {
            progress.show(&name, t, total)
        });
        progress.clear();
        let flight = match flown {
            Ok(f) => f,
            Err(e) => {
                eprintln!("error: {}: {e}", path.display());
                bad_input = true;
                continue;
            }
        };
        let outcome = Outcome::judge(&setup, &flight);
        say(&report::table(&outcome));
        if let Err(e) = write_outputs(&dir, outputs, &outcome, &setup, &flight) {
            eprintln!("error: {e}");
            bad_input = true;
        } else {
            say(&format!(
                "  outputs: {}\n  whole run (setup, flight, judging, writing): {:.3} s\n\n",
                dir.display(),
                started.elapsed().as_secs_f64()
            ));
        }
        outcomes.push(outcome);
    }
    if outcomes.len() > 1 {
        say(&format!(
            "{:<20} {:<8} {:<8} {:>10}\n",
            "script", "verdict", "expected", "× real time"
        ));
        for o in &outcomes {
            say(&format!(
                "{:<20} {:<8} {:<8} {:>10.0}\n",
                o.name,
                if o.passed() { "PASS" } else { "FAIL" },
                match o.expect {
                    Expect::Pass => "pass",
                    Expect::Fail => "fail",
                },
                o.speed_x()
            ));
        }
    }
    if let Some(md) = &args.markdown {
        if let Err(e) = std::fs::write(md, report::overview_markdown(&outcomes)) {
            eprintln!("error: {}: {e}", md.display());
            bad_input = true;
        }
    }
    if bad_input {
        ExitCode::from(2)
    } else if outcomes.iter().all(Outcome::passed) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
