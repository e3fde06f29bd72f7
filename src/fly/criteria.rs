//! Pass criteria computed from a recorded flight. Pure: a [`Trace`] (SI
//! units, one sample per control step) in, a [`CriterionResult`] (display
//! units: deg, deg/s, %, s, rad/s²) out.
//!
//! Step-response figures follow the usual definitions, measured on the
//! response the autopilot sees (the sensed α, β, p_s), relative to the change
//! the raw command makes across the window:
//! - overshoot: largest excursion past the final command, % of the change;
//! - rise time: from the first 10 % to the first 90 % crossing of the change;
//! - roll-mode time constant: from the step (`from_s`) to 63.2 % of the change
//!   (the time constant of a first-order fit through the step).

use super::script::{About, CriterionKind, CriterionSpec, Quantity};

const RAD2DEG: f64 = 180.0 / std::f64::consts::PI;
/// A commanded change smaller than this (SI) is no step at all.
const MIN_STEP: f64 = 1e-9;
/// The mode code of FAILSAFE in [`Trace::mode`].
pub const FAILSAFE_MODE: f64 = 1.0;
/// 1 − e⁻¹: a first-order response reaches it after one time constant.
pub const ONE_TIME_CONSTANT: f64 = 0.632_120_558_828_557_7;

/// The signals the criteria read, one entry per control step (SI).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    pub t_s: Vec<f64>,
    /// raw commands [α_ref, β_ref, p_s_ref] as the timeline gives them
    pub cmd: [Vec<f64>; 3],
    /// prefiltered references r_α, r_β the law tracks
    pub r_alpha: Vec<f64>,
    pub r_beta: Vec<f64>,
    /// sensed values
    pub alpha: Vec<f64>,
    pub beta: Vec<f64>,
    pub ps: Vec<f64>,
    pub roll: Vec<f64>,
    pub pitch: Vec<f64>,
    pub airspeed: Vec<f64>,
    /// stability-axis q_s, r_s from the gyros
    pub qs: Vec<f64>,
    pub rs: Vec<f64>,
    /// observer estimates
    pub alpha_hat: Vec<f64>,
    pub beta_hat: Vec<f64>,
    pub qs_hat: Vec<f64>,
    pub rs_hat: Vec<f64>,
    /// u1..u3 after saturation
    pub u: [Vec<f64>; 3],
    /// flight mode code (0 AERO, 1 FAILSAFE, 2 MANUAL)
    pub mode: Vec<f64>,
}

/// Values of the trim point that `about = "trim"` refers to (SI).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrimValues {
    pub alpha_rad: f64,
    pub pitch_rad: f64,
    pub airspeed_mps: f64,
}

impl Trace {
    pub fn with_capacity(n: usize) -> Self {
        let v = || Vec::with_capacity(n);
        Trace {
            t_s: v(),
            cmd: [v(), v(), v()],
            r_alpha: v(),
            r_beta: v(),
            alpha: v(),
            beta: v(),
            ps: v(),
            roll: v(),
            pitch: v(),
            airspeed: v(),
            qs: v(),
            rs: v(),
            alpha_hat: v(),
            beta_hat: v(),
            qs_hat: v(),
            rs_hat: v(),
            u: [v(), v(), v()],
            mode: v(),
        }
    }

    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Index range of the samples with from ≤ t < to (half open, so that a
    /// window may end where the next step begins).
    fn window(&self, from_s: f64, to_s: Option<f64>) -> std::ops::Range<usize> {
        let start = self.t_s.partition_point(|&t| t < from_s - 1e-9);
        let end = match to_s {
            Some(to) => self.t_s.partition_point(|&t| t < to - 1e-9),
            None => self.t_s.len(),
        };
        start..end.max(start)
    }

    /// The response and the raw command of a step-response quantity.
    fn response(&self, q: Quantity) -> (&[f64], &[f64]) {
        match q {
            Quantity::Alpha => (&self.alpha, &self.cmd[0]),
            Quantity::Beta => (&self.beta, &self.cmd[1]),
            _ => (&self.ps, &self.cmd[2]),
        }
    }
}

/// One criterion's verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct CriterionResult {
    pub name: String,
    pub kind: CriterionKind,
    pub quantity: Quantity,
    /// the bound, in `unit`
    pub max: f64,
    /// what was measured, in `unit` (∞ when the figure does not exist, e.g. a
    /// response that never reaches 90 %)
    pub measured: f64,
    pub unit: &'static str,
    pub pass: bool,
    /// time of the worst sample (s), where that means something
    pub at_s: Option<f64>,
    /// extra facts: the error against the raw command, why a figure is missing
    pub note: Option<String>,
}

fn unit_of(kind: CriterionKind, q: Quantity) -> (&'static str, f64) {
    match kind {
        CriterionKind::Overshoot => ("%", 100.0),
        CriterionKind::RiseTime
        | CriterionKind::RollTimeConstant
        | CriterionKind::FailsafeDelay => ("s", 1.0),
        CriterionKind::MaxU => ("rad/s²", 1.0),
        _ => match q {
            Quantity::Ps | Quantity::QS | Quantity::RS => ("deg/s", RAD2DEG),
            Quantity::Airspeed => ("m/s", 1.0),
            _ => ("deg", RAD2DEG),
        },
    }
}

/// (max |a − b| over the range, time of it)
fn max_abs_diff(t: &[f64], a: &[f64], b: &[f64], w: std::ops::Range<usize>) -> (f64, Option<f64>) {
    let mut best = (0.0, None);
    for i in w {
        let d = (a[i] - b[i]).abs();
        if !d.is_finite() {
            return (f64::INFINITY, Some(t[i]));
        }
        if d > best.0 || best.1.is_none() {
            best = (d, Some(t[i]));
        }
    }
    best
}

/// First time (linearly interpolated) in the range at which
/// (y − y0)·sign(Δ) reaches `fraction`·|Δ|.
pub fn crossing_time(
    t: &[f64],
    y: &[f64],
    y0: f64,
    delta: f64,
    fraction: f64,
    w: std::ops::Range<usize>,
) -> Option<f64> {
    let s = delta.signum();
    let level = fraction * delta.abs();
    let progress = |i: usize| (y[i] - y0) * s;
    let mut prev: Option<usize> = None;
    for i in w {
        let p = progress(i);
        if p >= level {
            return Some(match prev {
                Some(j) => {
                    let pj = progress(j);
                    if p > pj {
                        t[j] + (t[i] - t[j]) * (level - pj) / (p - pj)
                    } else {
                        t[i]
                    }
                }
                None => t[i],
            });
        }
        prev = Some(i);
    }
    None
}

/// The commanded change across a window: (value before `from_s`, change).
fn commanded_step(t: &[f64], cmd: &[f64], w: &std::ops::Range<usize>) -> Option<(f64, f64)> {
    if w.is_empty() {
        return None;
    }
    // the command just before the window starts is the level the step leaves
    let before = if w.start > 0 {
        cmd[w.start - 1]
    } else {
        cmd[w.start]
    };
    let after = cmd[w.end - 1];
    let _ = t;
    let delta = after - before;
    (delta.abs() > MIN_STEP).then_some((before, delta))
}

/// Overshoot as a fraction of the change: max over the window of how far the
/// response goes past the final value, ≥ 0.
pub fn overshoot_fraction(y: &[f64], y_final: f64, delta: f64, w: std::ops::Range<usize>) -> f64 {
    let s = delta.signum();
    w.map(|i| (y[i] - y_final) * s / delta.abs())
        .fold(0.0, f64::max)
}

/// Evaluate one criterion on a trace.
pub fn evaluate(spec: &CriterionSpec, tr: &Trace, trim: &TrimValues) -> CriterionResult {
    let (unit, scale) = unit_of(spec.kind, spec.quantity);
    let w = tr.window(spec.from_s, spec.to_s);
    let t = &tr.t_s;
    let mut note = None;
    let (measured_si, at_s) = if w.is_empty() {
        note = Some("no samples in the window (the run stopped before it)".to_string());
        (f64::INFINITY, None)
    } else {
        match spec.kind {
            CriterionKind::TrackingError => {
                let (y, cmd) = tr.response(spec.quantity);
                let r: &[f64] = match spec.quantity {
                    Quantity::Alpha => &tr.r_alpha,
                    Quantity::Beta => &tr.r_beta,
                    _ => cmd,
                };
                let (raw, raw_at) = max_abs_diff(t, y, cmd, w.clone());
                if !std::ptr::eq(r, cmd) {
                    note = Some(format!(
                        "vs prefiltered r; vs raw command: {:.4} {unit}{}",
                        raw * scale,
                        raw_at.map(|a| format!(" at {a:.3} s")).unwrap_or_default()
                    ));
                }
                max_abs_diff(t, y, r, w)
            }
            CriterionKind::Overshoot
            | CriterionKind::RiseTime
            | CriterionKind::RollTimeConstant => {
                let (y, cmd) = tr.response(spec.quantity);
                match commanded_step(t, cmd, &w) {
                    None => {
                        note = Some("no change commanded in the window".to_string());
                        (f64::INFINITY, None)
                    }
                    Some((y0, delta)) => {
                        let y_final = y0 + delta;
                        match spec.kind {
                            CriterionKind::Overshoot => {
                                (overshoot_fraction(y, y_final, delta, w), None)
                            }
                            CriterionKind::RiseTime => {
                                let t10 = crossing_time(t, y, y0, delta, 0.1, w.clone());
                                let t90 = crossing_time(t, y, y0, delta, 0.9, w);
                                match (t10, t90) {
                                    (Some(a), Some(b)) => (b - a, Some(b)),
                                    _ => {
                                        note = Some(
                                            "the response never reached 90 % of the change".into(),
                                        );
                                        (f64::INFINITY, None)
                                    }
                                }
                            }
                            _ => match crossing_time(t, y, y0, delta, ONE_TIME_CONSTANT, w) {
                                Some(b) => (b - spec.from_s, Some(b)),
                                None => {
                                    note = Some(
                                        "the response never reached 63 % of the change".into(),
                                    );
                                    (f64::INFINITY, None)
                                }
                            },
                        }
                    }
                }
            }
            CriterionKind::MaxAbs => {
                let (x, base): (&[f64], f64) = match spec.quantity {
                    Quantity::Alpha => (&tr.alpha, trim.alpha_rad),
                    Quantity::Beta => (&tr.beta, 0.0),
                    Quantity::Ps => (&tr.ps, 0.0),
                    Quantity::Roll => (&tr.roll, 0.0),
                    Quantity::Pitch => (&tr.pitch, trim.pitch_rad),
                    _ => (&tr.airspeed, trim.airspeed_mps),
                };
                let base = if spec.about == About::Trim { base } else { 0.0 };
                let zero = vec![base; x.len()];
                max_abs_diff(t, x, &zero, w)
            }
            CriterionKind::MaxU => {
                let i = match spec.quantity {
                    Quantity::P => 0,
                    Quantity::Q => 1,
                    _ => 2,
                };
                let zero = vec![0.0; t.len()];
                max_abs_diff(t, &tr.u[i], &zero, w)
            }
            CriterionKind::FailsafeDelay => {
                match w.clone().find(|&i| tr.mode[i] == FAILSAFE_MODE) {
                    Some(i) => (t[i] - spec.from_s, Some(t[i])),
                    None => {
                        note = Some("the vehicle never entered FAILSAFE in the window".into());
                        (f64::INFINITY, None)
                    }
                }
            }
            CriterionKind::EstimationError => {
                let (x, xh): (&[f64], &[f64]) = match spec.quantity {
                    Quantity::Alpha => (&tr.alpha, &tr.alpha_hat),
                    Quantity::Beta => (&tr.beta, &tr.beta_hat),
                    Quantity::QS => (&tr.qs, &tr.qs_hat),
                    _ => (&tr.rs, &tr.rs_hat),
                };
                max_abs_diff(t, x, xh, w)
            }
        }
    };
    let measured = measured_si * scale;
    CriterionResult {
        name: spec.name.clone(),
        kind: spec.kind,
        quantity: spec.quantity,
        max: spec.max,
        measured,
        unit,
        pass: measured.is_finite() && measured <= spec.max,
        at_s,
        note,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    fn spec(kind: CriterionKind, q: Quantity, from_s: f64, max: f64) -> CriterionSpec {
        CriterionSpec {
            name: "c".into(),
            kind,
            quantity: q,
            from_s,
            to_s: None,
            about: About::Zero,
            max,
            line: 1,
        }
    }

    /// A trace whose α command steps 0 → 1 rad at t_step and whose α follows
    /// `resp(t − t_step)` (the response to a unit step).
    fn step_trace(t_step: f64, t_end: f64, resp: impl Fn(f64) -> f64) -> Trace {
        let n = (t_end / DT) as usize + 1;
        let mut tr = Trace::with_capacity(n);
        for k in 0..n {
            let t = k as f64 * DT;
            let on = t >= t_step;
            let c = if on { 1.0 } else { 0.0 };
            let y = if on { resp(t - t_step) } else { 0.0 };
            tr.t_s.push(t);
            for (i, col) in tr.cmd.iter_mut().enumerate() {
                col.push(if i == 1 { 0.0 } else { c });
            }
            tr.r_alpha.push(c);
            tr.r_beta.push(0.0);
            tr.alpha.push(y);
            tr.beta.push(0.0);
            tr.ps.push(y);
            for col in [
                &mut tr.roll,
                &mut tr.pitch,
                &mut tr.airspeed,
                &mut tr.qs,
                &mut tr.rs,
            ] {
                col.push(0.0);
            }
            tr.alpha_hat.push(y);
            tr.beta_hat.push(0.0);
            tr.qs_hat.push(0.0);
            tr.rs_hat.push(0.0);
            for col in tr.u.iter_mut() {
                col.push(0.0);
            }
            tr.mode.push(if t >= 1.5 { FAILSAFE_MODE } else { 0.0 });
        }
        tr
    }

    #[test]
    fn first_order_response_gives_its_time_constant_and_rise_time() {
        let tau = 0.4;
        let tr = step_trace(1.0, 5.0, |t| 1.0 - (-t / tau).exp());
        let trim = TrimValues::default();
        let tc = evaluate(
            &spec(CriterionKind::RollTimeConstant, Quantity::Ps, 1.0, 1.0),
            &tr,
            &trim,
        );
        assert!((tc.measured - tau).abs() < 2.0 * DT, "{tc:?}");
        assert!(tc.pass);
        let rise = evaluate(
            &spec(CriterionKind::RiseTime, Quantity::Alpha, 1.0, 1.0),
            &tr,
            &trim,
        );
        // 10–90 % of 1 − e^(−t/τ): τ ln 9
        assert!(
            (rise.measured - tau * 9.0_f64.ln()).abs() < 1e-4,
            "{rise:?}"
        );
        let os = evaluate(
            &spec(CriterionKind::Overshoot, Quantity::Alpha, 1.0, 0.0),
            &tr,
            &trim,
        );
        assert_eq!(os.measured, 0.0);
        assert!(os.pass, "a bound of 0 % is met by no overshoot");
    }

    #[test]
    fn second_order_overshoot_matches_the_damping_ratio() {
        let (zeta, wn) = (0.5_f64, 8.0);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let phi = (1.0 - zeta * zeta).sqrt().atan2(zeta);
        let resp = |t: f64| {
            1.0 - (-zeta * wn * t).exp() * (wd * t + phi).sin() / (1.0 - zeta * zeta).sqrt()
        };
        let tr = step_trace(0.5, 4.0, resp);
        let os = evaluate(
            &spec(CriterionKind::Overshoot, Quantity::Alpha, 0.5, 20.0),
            &tr,
            &TrimValues::default(),
        );
        let expected = 100.0 * (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!(
            (os.measured - expected).abs() < 0.01,
            "{} vs {expected}",
            os.measured
        );
        assert!(os.pass);
        let tight = evaluate(
            &spec(CriterionKind::Overshoot, Quantity::Alpha, 0.5, 10.0),
            &tr,
            &TrimValues::default(),
        );
        assert!(!tight.pass);
    }

    #[test]
    fn a_response_that_never_arrives_fails_with_a_reason() {
        let tr = step_trace(1.0, 3.0, |t| 0.5 * t.min(1.0));
        let r = evaluate(
            &spec(CriterionKind::RiseTime, Quantity::Alpha, 1.0, 10.0),
            &tr,
            &TrimValues::default(),
        );
        assert!(!r.pass);
        assert!(r.measured.is_infinite());
        assert!(r.note.unwrap_or_default().contains("90 %"));
    }

    #[test]
    fn a_window_without_a_step_is_reported() {
        let tr = step_trace(1.0, 3.0, |_| 1.0);
        let r = evaluate(
            &spec(CriterionKind::Overshoot, Quantity::Alpha, 2.0, 10.0),
            &tr,
            &TrimValues::default(),
        );
        assert!(!r.pass);
        assert!(r.note.unwrap_or_default().contains("no change"));
    }

    #[test]
    fn tracking_error_is_against_the_prefiltered_reference_and_reports_the_raw_one() {
        let mut tr = step_trace(1.0, 2.0, |_| 1.0);
        // the response is off the prefiltered reference by 0.01 rad, and the
        // reference is itself 0.1 rad off the raw command
        for k in 0..tr.len() {
            tr.r_alpha[k] = tr.cmd[0][k] - 0.1;
            tr.alpha[k] = tr.r_alpha[k] + 0.01;
        }
        let r = evaluate(
            &spec(CriterionKind::TrackingError, Quantity::Alpha, 0.0, 1.0),
            &tr,
            &TrimValues::default(),
        );
        assert!((r.measured - 0.01 * RAD2DEG).abs() < 1e-9, "{r:?}");
        assert!(r
            .note
            .unwrap_or_default()
            .contains(&format!("{:.4}", 0.09 * RAD2DEG)));
    }

    #[test]
    fn max_abs_about_trim_subtracts_the_trim_value() {
        let mut tr = step_trace(1.0, 2.0, |_| 0.0);
        for a in tr.alpha.iter_mut() {
            *a = 0.05;
        }
        let trim = TrimValues {
            alpha_rad: 0.04,
            ..TrimValues::default()
        };
        let mut s = spec(CriterionKind::MaxAbs, Quantity::Alpha, 0.0, 1.0);
        s.about = About::Trim;
        let r = evaluate(&s, &tr, &trim);
        assert!((r.measured - 0.01 * RAD2DEG).abs() < 1e-9);
    }

    #[test]
    fn failsafe_delay_is_the_time_to_the_mode_change() {
        let tr = step_trace(1.0, 2.0, |_| 1.0);
        let r = evaluate(
            &spec(CriterionKind::FailsafeDelay, Quantity::Mode, 1.0, 0.6),
            &tr,
            &TrimValues::default(),
        );
        assert!((r.measured - 0.5).abs() < 1e-9, "{r:?}");
        assert!(r.pass);
    }

    #[test]
    fn a_non_finite_sample_fails() {
        let mut tr = step_trace(1.0, 2.0, |_| 1.0);
        tr.u[1][500] = f64::NAN;
        let r = evaluate(
            &spec(CriterionKind::MaxU, Quantity::Q, 0.0, 1e9),
            &tr,
            &TrimValues::default(),
        );
        assert!(!r.pass);
        assert_eq!(r.at_s, Some(0.5));
    }
}
