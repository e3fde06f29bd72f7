//! The verdict of a flown script: criteria results, speed, and the texts
//! made from them (the results table, `summary.json`). Pure: strings and
//! JSON values out, the caller writes them.

use serde_json::{json, Value};

use super::metrics::{evaluate, CriterionResult, FlightConstants};
use super::runner::{Flight, Setup};
use super::script::Expect;

/// A flown and judged script.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub name: String,
    pub file: String,
    pub expect: Expect,
    pub results: Vec<CriterionResult>,
    pub divergence: Option<super::runner::Divergence>,
    pub sim_s: f64,
    pub wall_s: f64,
    pub loop_hz: f64,
    pub physics_hz: f64,
    pub airframe: String,
}

impl Outcome {
    pub fn judge(setup: &Setup, flight: &Flight) -> Outcome {
        let trace = &flight.trace;
        let constants = FlightConstants::new(flight.trim_values(), &setup.airframe);
        let results = setup
            .script
            .criteria
            .iter()
            .map(|c| evaluate(c, trace, &constants))
            .collect();
        Outcome {
            name: setup.script.name.clone(),
            file: setup.script.file.clone(),
            expect: setup.script.expect,
            results,
            divergence: flight.divergence.clone(),
            sim_s: flight.sim_s,
            wall_s: flight.wall_s,
            loop_hz: setup.loop_hz,
            physics_hz: setup.plant_options.physics_hz,
            airframe: setup.airframe.name.clone(),
        }
    }

    /// Every criterion passed and nothing diverged.
    pub fn passed(&self) -> bool {
        self.divergence.is_none() && self.results.iter().all(|r| r.pass)
    }

    /// The verdict is the one the script expects.
    pub fn as_expected(&self) -> bool {
        self.passed() == (self.expect == Expect::Pass)
    }

    /// Simulated time over wall time of the lockstep loop.
    pub fn speed_x(&self) -> f64 {
        if self.wall_s > 0.0 {
            self.sim_s / self.wall_s
        } else {
            f64::INFINITY
        }
    }
}

fn fmt_value(v: f64) -> String {
    if v.is_infinite() {
        "—".to_string()
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

fn verdict(pass: bool) -> &'static str {
    if pass {
        "PASS"
    } else {
        "FAIL"
    }
}

/// The per-script results table (plain text, fixed columns).
pub fn table(o: &Outcome) -> String {
    let mut s = format!(
        "{} ({}) — {}, loop {} Hz, physics {} Hz: {:.1} s simulated in {:.3} s ({:.0}× real time)\n",
        o.name,
        o.file,
        o.airframe,
        o.loop_hz,
        o.physics_hz,
        o.sim_s,
        o.wall_s,
        o.speed_x()
    );
    let w = o
        .results
        .iter()
        .map(|r| r.name.chars().count())
        .max()
        .unwrap_or(9)
        .max(9);
    s.push_str(&format!(
        "  {:<w$}  {:>11}  {:>9}  {:<7} {}\n",
        "criterion", "measured", "bound", "unit", "verdict"
    ));
    for r in &o.results {
        s.push_str(&format!(
            "  {:<w$}  {:>11}  {:>9}  {:<7} {}{}\n",
            r.name,
            fmt_value(r.measured),
            fmt_value(r.max),
            r.unit,
            verdict(r.pass),
            r.note
                .as_ref()
                .map(|n| format!("  ({n})"))
                .unwrap_or_default()
        ));
    }
    if let Some(d) = &o.divergence {
        s.push_str(&format!("  DIVERGED at t = {:.4} s: {}\n", d.t_s, d.what));
    }
    let expect = match o.expect {
        Expect::Pass => "pass",
        Expect::Fail => "fail",
    };
    s.push_str(&format!(
        "  verdict: {} (expected to {expect}{})\n",
        verdict(o.passed()),
        if o.as_expected() {
            ""
        } else {
            " — UNEXPECTED"
        }
    ));
    s
}

/// One line per script, for the end of a multi-script run and the README.
pub fn overview_markdown(outcomes: &[Outcome]) -> String {
    let mut s = String::from(
        "| script | airframe | loop / physics (Hz) | criterion | measured | bound | verdict |\n|---|---|---|---|---:|---:|---|\n",
    );
    for o in outcomes {
        let head = format!(
            "`{}` | {} | {} / {}",
            o.name, o.airframe, o.loop_hz, o.physics_hz
        );
        if let Some(d) = &o.divergence {
            s.push_str(&format!(
                "| {head} | **diverged** at {:.3} s | {} | — | FAIL |\n",
                d.t_s,
                md_cell(&d.what)
            ));
        }
        for r in &o.results {
            s.push_str(&format!(
                "| {head} | {} | {} {} | {} | {} |\n",
                md_cell(&r.name),
                fmt_value(r.measured),
                r.unit,
                fmt_value(r.max),
                verdict(r.pass)
            ));
        }
        s.push_str(&format!(
            "| `{}` | | | **verdict** ({:.0}× real time) | | | **{}**{} |\n",
            o.name,
            o.speed_x(),
            verdict(o.passed()),
            match o.expect {
                Expect::Fail => " (expected)",
                Expect::Pass => "",
            }
        ));
    }
    s
}

/// Text for a Markdown table cell: a `|` (as in |α − r|) would end the cell.
fn md_cell(text: &str) -> String {
    text.replace('|', "\\|")
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// `summary.json`: verdict, criteria, speed, and every parameter the run used.
pub fn summary_json(o: &Outcome, setup: &Setup, flight: &Flight) -> Value {
    let criteria: Vec<Value> = o
        .results
        .iter()
        .zip(&setup.script.criteria)
        .map(|(r, c)| {
            json!({
                "name": r.name,
                "kind": r.kind.name(),
                "signal": r.quantity.name(),
                "from_s": c.from_s,
                "to_s": c.to_s,
                "max": r.max,
                "measured": finite_or_null(r.measured),
                "unit": r.unit,
                "pass": r.pass,
                "at_s": r.at_s,
                "note": r.note,
            })
        })
        .collect();
    let params: serde_json::Map<String, Value> = setup
        .params
        .iter()
        .map(|(_, spec, v)| (spec.name.to_string(), json!(f64::from(v))))
        .collect();
    let po = &setup.plant_options;
    let plant: serde_json::Map<String, Value> = backstep_sitl::SIM_OPTIONS
        .iter()
        .filter_map(|spec| {
            backstep_sitl::sim_option_value(po, spec.name)
                .map(|v| (spec.name.to_string(), json!(v)))
        })
        .collect();
    let t = &flight.trim;
    json!({
        "script": o.name,
        "file": o.file,
        "description": setup.script.description,
        "expect": match o.expect { Expect::Pass => "pass", Expect::Fail => "fail" },
        "pass": o.passed(),
        "as_expected": o.as_expected(),
        "divergence": o.divergence.as_ref().map(|d| json!({"t_s": d.t_s, "what": d.what})),
        "tracking_reference": "tracking_error is measured against the prefiltered reference r that the law tracks (alpha, beta) or the raw command (p_s); the note gives the error against the raw command",
        "criteria": criteria,
        "speed": {
            "sim_s": o.sim_s,
            "wall_s": o.wall_s,
            "x_real_time": finite_or_null(o.speed_x()),
            "loop_hz": o.loop_hz,
            "physics_hz": o.physics_hz,
            "control_steps": flight.steps,
        },
        "airframe": o.airframe,
        "controller": crate::params::control_law(&setup.params).map_or("?", |l| l.name),
        "params_file": setup.params_file.as_ref().map(|p| p.display().to_string()),
        "parameters": params,
        "plant_options": plant,
        "trim": {
            "mach": t.mach,
            "altitude_m": t.altitude_m,
            "alpha_deg": t.alpha_rad.to_degrees(),
            "theta_deg": t.theta_rad.to_degrees(),
            "elevator_deg": t.elevator_rad.to_degrees(),
            "throttle": t.throttle,
            "thrust_n": t.thrust_n,
            "airspeed_mps": t.airspeed_mps,
        },
    })
}
