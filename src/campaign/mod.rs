//! `backstep campaign`: a Monte Carlo campaign — many cases of the
//! maneuver scripts, each with its own dispersed parameters, flown in
//! parallel in-process (the lockstep runner of `fly`), judged by the
//! scripts' own criteria, with the results as Parquet, a summary and plots.
//!
//! ```text
//! campaign.toml ─► file::parse ─► Campaign ─► draw::case(seed, index) ─► Case (script, values)
//!                                                 │ rayon, every core
//!                                                 ▼
//!                      fly::runner::setup(script, values as `fly --set`) ─► fly ─► Outcome
//!                                                 ▼
//!                 results::Table (a Row per case) ─► results.parquet, summary.md, plots
//! ```
//!
//! A case's dispersed values are applied exactly as `backstep fly --set
//! NAME=VALUE` applies them (after the script's own parameters and plant
//! table), so the command the summary prints for a failing case re-flies
//! it alone, with its run.csv. Any parameter of the table can be
//! dispersed, the plant's SIM_* options included: a new row or plant option
//! is dispersable by its name with no change here.
//!
//! Pure parts: [`file`], [`draw`], [`summary`]; [`results`] reads and
//! writes the Parquet file, [`cli`] owns the threads, the progress bar, the
//! outputs and the exit code.

pub mod cli;
pub mod draw;
pub mod file;
pub mod plot;
pub mod results;
pub mod summary;

use crate::fly::metrics::unit_of;
use crate::fly::report::Outcome;
use crate::fly::runner::{self, Keep};

use draw::Case;
use file::Campaign;
use results::{CriterionColumn, DispersionColumn, Row, Table, Verdict};

/// The columns of a campaign's results: its dispersions, then every
/// script's criteria in the campaign's order of scripts.
pub fn columns(c: &Campaign) -> (Vec<DispersionColumn>, Vec<CriterionColumn>) {
    let dispersions = c
        .dispersions
        .iter()
        .map(|d| DispersionColumn {
            param: d.param.to_string(),
            units: d.spec().units.to_string(),
        })
        .collect();
    let criteria = c
        .scripts
        .iter()
        .flat_map(|(_, s)| {
            s.criteria.iter().map(move |k| CriterionColumn {
                script: s.name.clone(),
                name: k.name.clone(),
                unit: unit_of(k.kind, k.quantity).0.to_string(),
                bound: k.max,
            })
        })
        .collect();
    (dispersions, criteria)
}

/// measured / bound: above 1 fails (a bound of 0 met exactly is 0).
fn ratio(measured: f64, bound: f64) -> f64 {
    if measured.is_nan() {
        f64::INFINITY
    } else if bound > 0.0 {
        measured / bound
    } else if measured > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

/// Fly one case and judge it. A case that cannot be flown (a draw outside
/// its parameter's range, a setup or trim the plant refuses) is an error
/// row with the reason.
pub fn fly_case(c: &Campaign, case: &Case) -> Row {
    let script = &c.scripts[case.script].1;
    let n_criteria: usize = c.scripts.iter().map(|(_, s)| s.criteria.len()).sum();
    let offset: usize = c.scripts[..case.script]
        .iter()
        .map(|(_, s)| s.criteria.len())
        .sum();
    let values = case
        .numbers()
        .into_iter()
        .map(|v| (!v.is_nan()).then_some(v))
        .collect();
    let mut row = Row {
        case: case.index as u64,
        script: script.name.clone(),
        values,
        verdict: Verdict::Error,
        worst_ratio: None,
        worst_criterion: None,
        divergence: None,
        error: None,
        sim_s: 0.0,
        criteria: vec![None; n_criteria],
    };
    let flown = case
        .overrides(c)
        .map_err(|(param, x)| {
            let spec = c
                .dispersions
                .iter()
                .find(|d| d.param == param)
                .map(|d| d.spec());
            match spec {
                Some(s) => format!(
                    "{param} drawn {x}, outside {}..{} {} (set `clamp = true` to clamp)",
                    s.min, s.max, s.units
                ),
                None => format!("{param} drawn {x}"),
            }
        })
        .and_then(|sets| runner::setup(script.clone(), &sets).map_err(|e| e.to_string()))
        .and_then(|setup| {
            runner::fly(
                &setup,
                Keep {
                    records: false,
                    tlog: false,
                },
                &mut |_| {},
            )
            .map(|flight| Outcome::judge(&setup, &flight))
            .map_err(|e| e.to_string())
        });
    let outcome = match flown {
        Ok(o) => o,
        Err(e) => {
            row.error = Some(e);
            return row;
        }
    };
    row.verdict = if outcome.passed() {
        Verdict::Pass
    } else {
        Verdict::Fail
    };
    row.sim_s = outcome.sim_s;
    let mut worst: Option<(f64, String)> = None;
    for (k, r) in outcome.results.iter().enumerate() {
        row.criteria[offset + k] = Some(r.measured);
        let q = ratio(r.measured, r.max);
        if worst.as_ref().is_none_or(|(w, _)| q > *w) {
            worst = Some((q, format!("{}: {}", script.name, r.name)));
        }
    }
    if let Some(d) = &outcome.divergence {
        row.divergence = Some(format!("t = {:.3} s: {}", d.t_s, d.what));
        worst = Some((f64::INFINITY, format!("{}: diverged", script.name)));
    }
    if let Some((q, name)) = worst {
        row.worst_ratio = Some(q);
        row.worst_criterion = Some(name);
    }
    row
}

/// The results of `rows` (flown cases, in case order) as a table.
pub fn table(c: &Campaign, rows: Vec<Row>) -> Table {
    let (dispersions, criteria) = columns(c);
    Table {
        dispersions,
        criteria,
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ratio_is_measured_over_bound() {
        assert_eq!(ratio(0.3, 0.6), 0.5);
        assert_eq!(ratio(f64::INFINITY, 0.6), f64::INFINITY);
        assert_eq!(ratio(f64::NAN, 0.6), f64::INFINITY);
        assert_eq!(ratio(0.0, 0.0), 0.0);
        assert_eq!(ratio(0.1, 0.0), f64::INFINITY);
    }
}
