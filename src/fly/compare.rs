//! `backstep compare SCRIPTS... --laws a,b,c|all`: every script flown with
//! every law, in process (the lockstep runner of `fly`), judged by the
//! script's own criteria, and a few figures every law can be measured by,
//! side by side in one table; overlay plots (one per script).
//!
//! The figures beyond the criteria, from every control step's record (the
//! truth, not the sensors):
//! - α, β, p_s tracking RMS and max error against the reference the law
//!   follows: the prefiltered r_α, r_β where the law publishes them
//!   (`alpha_r_rad`, `beta_r_rad`), else the raw command; p_s against its
//!   command;
//! - α rise time and overshoot: the worst of the script's α rise-time and
//!   overshoot criteria;
//! - max |β| during rolls (while the p_s command is not zero);
//! - surface-rate RMS (deg/s, the three surfaces together): control
//!   activity;
//! - noise-driven activity while holding (the commands constant for 1.5 s
//!   or more): the largest |u| (rad/s², "—" for a law that commands the
//!   surfaces) and the surface-command noise, the RMS of successive
//!   differences / √2 (deg).
//!
//! A criterion a law cannot be judged by (an observer-estimate error for a
//! law without an observer, a bound on u for a law that commands the
//! surfaces) is "n/a" and counts for nothing.
//!
//! p_s is tracked against its raw command (no law prefilters it): its RMS
//! and max error are dominated by the doublet's steps and compare the laws'
//! roll-mode lag, not an error that should be zero.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::control::laws::{self, LawSpec};

use super::cli::{load, FlyError};
use super::metrics::CriterionResult;
use super::record::Record;
use super::report::Outcome;
use super::runner::{self, Keep};
use super::script::{CriterionKind, Quantity};
use super::Expect;

const DEG: f64 = 180.0 / std::f64::consts::PI;
/// How long the commands must have been constant for a sample to count as
/// holding (s).
const HOLD_AFTER_S: f64 = 1.5;

#[derive(Debug, Clone, clap::Args)]
pub struct CompareArgs {
    /// Maneuver scripts (TOML)
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Laws to fly, by registry name, comma-separated, or `all`
    #[arg(long, default_value = "all")]
    pub laws: String,
    /// Folder for the overlay plots (one PNG per script); none without it
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the table as Markdown to this file
    #[arg(long)]
    pub markdown: Option<PathBuf>,
}

/// The laws `--laws` names.
///
/// # Errors
/// An unknown name (the message lists the known ones) or an empty list.
pub fn parse_laws(spec: &str) -> Result<Vec<&'static LawSpec>, String> {
    if spec.trim() == "all" {
        return Ok(laws::LAWS.iter().collect());
    }
    let v = spec
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|n| laws::by_name(n).map_err(|e| e.to_string()))
        .collect::<Result<Vec<_>, _>>()?;
    if v.is_empty() {
        return Err("--laws: no law named".to_string());
    }
    Ok(v)
}

/// The figures of one flight beyond its criteria.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Figures {
    /// RMS and max |error| of α, β (deg) and p_s (deg/s)
    pub rms: [f64; 3],
    pub max_err: [f64; 3],
    pub rise_s: Option<f64>,
    pub overshoot_pct: Option<f64>,
    /// max |β| while rolling (deg); `None` without rolls
    pub beta_in_rolls_deg: Option<f64>,
    pub surface_rate_rms_dps: f64,
    /// max |u| while holding; `None` for a surface-commanding law or no hold
    pub hold_u_max: Option<f64>,
    pub hold_surface_noise_deg: Option<f64>,
}

/// One script flown by one law.
#[derive(Debug, Clone)]
pub struct Run {
    pub law: &'static str,
    pub outcome: Outcome,
    /// per criterion: false where the law cannot be judged by it
    pub applicable: Vec<bool>,
    pub figures: Figures,
    pub records: Vec<Record>,
    pub signals: &'static [&'static str],
}

impl Run {
    /// Every applicable criterion passed and nothing diverged.
    pub fn passed(&self) -> bool {
        self.outcome.divergence.is_none()
            && self
                .outcome
                .results
                .iter()
                .zip(&self.applicable)
                .all(|(r, a)| r.pass || !a)
    }

    /// Passed, or the script expects a failure.
    pub fn as_expected(&self) -> bool {
        self.outcome.expect == Expect::Fail || self.passed()
    }
}

/// One script and its runs, in the order of the laws.
#[derive(Debug, Clone)]
pub struct ScriptRuns {
    pub name: String,
    pub runs: Vec<Run>,
}

/// Whether a law can be judged by criterion `r`: an estimation error needs
/// an observer's estimates, a limit on u a law that commands u.
fn applicable(r: &CriterionResult, signals: &[&str], commands_u: bool) -> bool {
    match r.kind {
        CriterionKind::EstimationError => signals.iter().any(|s| s.contains("hat")),
        CriterionKind::MaxU => commands_u,
        _ => true,
    }
}

/// Fly `path` with `law`.
///
/// # Errors
/// A bad script or a plant that cannot trim.
pub fn fly_one(path: &Path, law: &'static LawSpec) -> Result<Run, FlyError> {
    let setup = load(path, &[("CTRL_LAW".to_string(), law.code as f32)])?;
    let flight = runner::fly(
        &setup,
        Keep {
            records: true,
            tlog: false,
        },
        &mut |_| {},
    )?;
    let outcome = Outcome::judge(&setup, &flight);
    let commands_u = flight.records.iter().any(|r| r.u != [0.0; 3]);
    let applicable = outcome
        .results
        .iter()
        .map(|r| applicable(r, flight.signal_names, commands_u))
        .collect();
    let figures = figures(&outcome.results, &flight.records, flight.signal_names);
    Ok(Run {
        law: law.name,
        outcome,
        applicable,
        figures,
        records: flight.records,
        signals: flight.signal_names,
    })
}

fn rms_max(e: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut s, mut m, mut n) = (0.0, 0.0_f64, 0usize);
    for v in e {
        s += v * v;
        m = m.max(v.abs());
        n += 1;
    }
    if n == 0 {
        (0.0, 0.0)
    } else {
        ((s / n as f64).sqrt(), m)
    }
}

/// The figures of a flight from its records.
pub fn figures(results: &[CriterionResult], records: &[Record], signals: &[&str]) -> Figures {
    let idx = |name: &str| signals.iter().position(|s| *s == name);
    let (ia, ib) = (idx("alpha_r_rad"), idx("beta_r_rad"));
    let r_alpha = |r: &Record| ia.map_or(r.cmd[0], |i| r.law[i]);
    let r_beta = |r: &Record| ib.map_or(r.cmd[1], |i| r.law[i]);
    let (ra, ma) = rms_max(records.iter().map(|r| (r.alpha_true - r_alpha(r)) * DEG));
    let (rb, mb) = rms_max(records.iter().map(|r| (r.beta_true - r_beta(r)) * DEG));
    let (rp, mp) = rms_max(
        records
            .iter()
            .map(|r| (r.omega_stab_true[0] - r.cmd[2]) * DEG),
    );
    let worst = |kind: CriterionKind| {
        results
            .iter()
            .filter(|c| c.kind == kind && c.quantity == Quantity::Alpha)
            .map(|c| c.measured)
            .reduce(f64::max)
    };
    let rolling: Vec<f64> = records
        .iter()
        .filter(|r| r.cmd[2] != 0.0)
        .map(|r| r.beta_true.abs() * DEG)
        .collect();
    let beta_in_rolls_deg = rolling.into_iter().reduce(f64::max);
    let rates = records.windows(2).filter_map(|w| {
        let dt = w[1].t_s - w[0].t_s;
        (dt > 0.0).then(|| {
            (0..3)
                .map(|k| ((w[1].surf_pos[k] - w[0].surf_pos[k]) / dt * DEG).powi(2))
                .sum::<f64>()
                / 3.0
        })
    });
    let (mut s, mut n) = (0.0, 0usize);
    for v in rates {
        s += v;
        n += 1;
    }
    let surface_rate_rms_dps = if n > 0 { (s / n as f64).sqrt() } else { 0.0 };
    // holding: the commands unchanged for HOLD_AFTER_S
    let mut since = 0.0_f64;
    let mut prev: Option<&Record> = None;
    let (mut u_max, mut any_u, mut d2, mut nd) = (0.0_f64, false, 0.0, 0usize);
    for r in records {
        if let Some(p) = prev {
            if p.cmd != r.cmd {
                since = r.t_s;
            }
            if r.t_s - since.max(0.0) >= HOLD_AFTER_S {
                for k in 0..3 {
                    u_max = u_max.max(r.u[k].abs());
                    any_u |= r.u[k] != 0.0;
                    d2 += ((r.surf_cmd[k] - p.surf_cmd[k]) * DEG).powi(2);
                }
                nd += 3;
            }
        }
        prev = Some(r);
    }
    Figures {
        rms: [ra, rb, rp],
        max_err: [ma, mb, mp],
        rise_s: worst(CriterionKind::RiseTime),
        overshoot_pct: worst(CriterionKind::Overshoot),
        beta_in_rolls_deg,
        surface_rate_rms_dps,
        hold_u_max: (nd > 0 && any_u).then_some(u_max),
        hold_surface_noise_deg: (nd > 0).then(|| (d2 / nd as f64 / 2.0).sqrt()),
    }
}

fn fmt(v: f64) -> String {
    if v.is_infinite() {
        "—".to_string()
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("—".to_string(), fmt)
}

/// One table: per script its criteria (value per law, ✗ where it fails)
/// and the figures; `md` for Markdown, else aligned text.
pub fn table(all: &[ScriptRuns], md: bool) -> String {
    let laws: Vec<&str> = all
        .first()
        .map(|s| s.runs.iter().map(|r| r.law).collect())
        .unwrap_or_default();
    let mut body: Vec<Vec<String>> = Vec::new();
    for s in all {
        let first = &s.runs[0].outcome;
        for (i, c) in first.results.iter().enumerate() {
            let mut row = vec![
                s.name.clone(),
                format!("{} ({})", c.name, c.unit),
                fmt(c.max),
            ];
            for run in &s.runs {
                let r = &run.outcome.results[i];
                row.push(if !run.applicable[i] {
                    "n/a".to_string()
                } else if r.pass {
                    fmt(r.measured)
                } else {
                    format!("{} ✗", fmt(r.measured))
                });
            }
            body.push(row);
        }
        let fig = |label: &str, f: &dyn Fn(&Figures) -> String| {
            let mut row = vec![s.name.clone(), label.to_string(), String::new()];
            row.extend(s.runs.iter().map(|r| f(&r.figures)));
            row
        };
        for (k, (q, unit)) in [("α", "deg"), ("β", "deg"), ("p_s", "deg/s")]
            .iter()
            .enumerate()
        {
            body.push(fig(&format!("{q} tracking RMS / max ({unit})"), &|f| {
                format!("{} / {}", fmt(f.rms[k]), fmt(f.max_err[k]))
            }));
        }
        body.push(fig("α rise time, worst (s)", &|f| opt(f.rise_s)));
        body.push(fig("α overshoot, worst (%)", &|f| opt(f.overshoot_pct)));
        body.push(fig("max |β| in rolls (deg)", &|f| opt(f.beta_in_rolls_deg)));
        body.push(fig("surface-rate RMS (deg/s)", &|f| {
            fmt(f.surface_rate_rms_dps)
        }));
        body.push(fig("holding: max |u| (rad/s²)", &|f| opt(f.hold_u_max)));
        body.push(fig("holding: surface-command noise (deg)", &|f| {
            opt(f.hold_surface_noise_deg)
        }));
        let mut row = vec![s.name.clone(), "verdict".to_string(), String::new()];
        row.extend(s.runs.iter().map(|r| {
            let v = if r.passed() { "PASS" } else { "FAIL" };
            match (r.outcome.divergence.as_ref(), r.outcome.expect) {
                (Some(d), _) => format!("{v} (diverged {:.2} s)", d.t_s),
                (None, Expect::Fail) => format!("{v} (fail expected)"),
                (None, Expect::Pass) => v.to_string(),
            }
        }));
        body.push(row);
    }
    let mut head = vec![
        "script".to_string(),
        "figure".to_string(),
        "bound".to_string(),
    ];
    head.extend(laws.iter().map(|l| (*l).to_string()));
    let mut out = String::new();
    if md {
        let cell = |t: &str| t.replace('|', "\\|");
        let _ = writeln!(
            out,
            "| {} |",
            head.iter().map(|h| cell(h)).collect::<Vec<_>>().join(" | ")
        );
        let _ = writeln!(
            out,
            "|---|---|---:|{}",
            laws.iter().map(|_| "---:|").collect::<String>()
        );
        for row in &body {
            let _ = writeln!(
                out,
                "| {} |",
                row.iter().map(|c| cell(c)).collect::<Vec<_>>().join(" | ")
            );
        }
    } else {
        let width = |i: usize| {
            body.iter()
                .chain(std::iter::once(&head))
                .map(|r| r[i].chars().count())
                .max()
                .unwrap_or(0)
        };
        let widths: Vec<usize> = (0..head.len()).map(width).collect();
        for row in std::iter::once(&head).chain(&body) {
            let line: Vec<String> = row
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    let pad = widths[i].saturating_sub(c.chars().count());
                    if i < 2 {
                        format!("{c}{}", " ".repeat(pad))
                    } else {
                        format!("{}{c}", " ".repeat(pad))
                    }
                })
                .collect();
            let _ = writeln!(out, "{}", line.join("  ").trim_end());
        }
    }
    out
}

/// Fly every script with every law.
///
/// # Errors
/// The first script that cannot be flown.
pub fn compare(files: &[PathBuf], laws: &[&'static LawSpec]) -> Result<Vec<ScriptRuns>, FlyError> {
    files
        .iter()
        .map(|path| {
            let runs = laws
                .iter()
                .map(|law| fly_one(path, law))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(ScriptRuns {
                name: runs[0].outcome.name.clone(),
                runs,
            })
        })
        .collect()
}

/// The `compare` subcommand: 0 every law passed what it is expected to
/// pass, 1 one did not, 2 bad input.
pub fn run(args: &CompareArgs) -> ExitCode {
    let started = std::time::Instant::now();
    let laws = match parse_laws(&args.laws) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let all = match compare(&args.files, &laws) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    print!("{}", table(&all, false));
    println!(
        "{} scripts × {} laws in {:.2} s",
        all.len(),
        laws.len(),
        started.elapsed().as_secs_f64()
    );
    let mut bad_output = false;
    if let Some(md) = &args.markdown {
        if let Err(e) = std::fs::write(md, table(&all, true)) {
            eprintln!("error: {}: {e}", md.display());
            bad_output = true;
        }
    }
    if let Some(dir) = &args.out {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("error: {}: {e}", dir.display());
            bad_output = true;
        }
        for s in &all {
            let runs: Vec<super::plot::OverlayRun<'_>> = s
                .runs
                .iter()
                .map(|r| super::plot::OverlayRun {
                    label: r.law,
                    records: &r.records,
                })
                .collect();
            let path = dir.join(format!("{}.png", s.name));
            if let Err(e) = super::plot::write_overlay(&path, &s.name, &runs) {
                eprintln!("warning: {}: plot not written: {e}", path.display());
            }
        }
    }
    if bad_output {
        ExitCode::from(2)
    } else if all.iter().all(|s| s.runs.iter().all(Run::as_expected)) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
