//! Pass criteria computed from a recorded flight ([`super::trace`]). Pure: a
//! [`Trace`] (SI units, one sample per control step) in, a
//! [`CriterionResult`] (display units: deg, deg/s, %, s, rad/s²) out.
//!
//! Step-response figures follow the usual definitions, measured on the
//! response the autopilot sees (the sensed α, β, p_s), relative to the change
//! the raw command makes across the window:
//! - overshoot: largest excursion past the final command, % of the change;
//! - rise time: from the first 10 % to the first 90 % crossing of the change;
//! - roll-mode time constant: from the step (`from_s`) to 63.2 % of the change
//!   (the time constant of a first-order fit through the step).

use super::script::{About, CriterionKind, CriterionSpec, Quantity};
use super::trace::{Columns, Signal, Trace};
use crate::autopilot::vehicle::Mode;
use crate::control::monitor::Sensor;

const RAD2DEG: f64 = 180.0 / std::f64::consts::PI;
/// A commanded change smaller than this (SI) is no step at all.
const MIN_STEP: f64 = 1e-9;
/// FAILSAFE in [`Signal::Mode`] (the MAVLink custom_mode).
pub const FAILSAFE_MODE: f64 = Mode::Failsafe as u32 as f64;
/// 1 − e⁻¹: a first-order response reaches it after one time constant.
pub const ONE_TIME_CONSTANT: f64 = 0.632_120_558_828_557_7;

/// The response a step-response quantity is measured on, and its raw
/// command.
fn response_signals(q: Quantity) -> (Signal, Signal) {
    match q {
        Quantity::Alpha | Quantity::AlphaTrue => (Signal::Alpha, Signal::CmdAlpha),
        Quantity::Beta | Quantity::BetaTrue => (Signal::Beta, Signal::CmdBeta),
        _ => (Signal::Ps, Signal::CmdPs),
    }
}

/// The prefiltered reference a tracking error is measured against (the raw
/// command where the law has none).
fn reference_signal(q: Quantity) -> Option<Signal> {
    match q {
        Quantity::Alpha => Some(Signal::RAlpha),
        Quantity::Beta => Some(Signal::RBeta),
        _ => None,
    }
}

fn max_abs_signal(q: Quantity) -> Signal {
    match q {
        Quantity::AlphaTrue => Signal::AlphaTrue,
        Quantity::BetaTrue => Signal::BetaTrue,
        Quantity::Alpha => Signal::Alpha,
        Quantity::Beta => Signal::Beta,
        Quantity::Ps => Signal::Ps,
        Quantity::Roll => Signal::Roll,
        Quantity::Pitch => Signal::Pitch,
        _ => Signal::Airspeed,
    }
}

fn u_signal(q: Quantity) -> Signal {
    match q {
        Quantity::P => Signal::U1,
        Quantity::Q => Signal::U2,
        _ => Signal::U3,
    }
}

/// The sensor a detection_delay quantity names.
fn sensor_of(q: Quantity) -> Sensor {
    match q {
        Quantity::AlphaVane => Sensor::AlphaVane,
        Quantity::BetaVane => Sensor::BetaVane,
        Quantity::AirspeedSensor => Sensor::Airspeed,
        _ => Sensor::Gyro,
    }
}

/// The true value a vane measures.
fn true_signal(q: Quantity) -> Option<Signal> {
    match q {
        Quantity::AlphaVane => Some(Signal::AlphaTrue),
        Quantity::BetaVane => Some(Signal::BetaTrue),
        _ => None,
    }
}

/// (value, estimate) of an estimation-error quantity.
fn estimate_signals(q: Quantity) -> (Signal, Signal) {
    match q {
        Quantity::Alpha => (Signal::Alpha, Signal::AlphaHat),
        Quantity::Beta => (Signal::Beta, Signal::BetaHat),
        Quantity::QS => (Signal::Qs, Signal::QsHat),
        _ => (Signal::Rs, Signal::RsHat),
    }
}

/// The surface-command signals a surface_at_limit quantity names, with
/// their place in [`SurfaceLimits`].
fn surface_signals(q: Quantity) -> &'static [(Signal, usize)] {
    const ALL: [(Signal, usize); 3] = [
        (Signal::Elevator, 0),
        (Signal::Aileron, 1),
        (Signal::Rudder, 2),
    ];
    match q {
        Quantity::Elevator => &ALL[0..1],
        Quantity::Aileron => &ALL[1..2],
        Quantity::Rudder => &ALL[2..3],
        _ => &ALL,
    }
}

fn surface_name(s: Signal) -> &'static str {
    match s {
        Signal::Elevator => "elevator",
        Signal::Aileron => "aileron",
        _ => "rudder",
    }
}

/// The signals [`evaluate`] reads for `spec` (a test holds the two in
/// step: evaluating on these columns alone gives the same result).
pub fn columns_of(spec: &CriterionSpec) -> Columns {
    let c = Columns::default();
    let response = |c: Columns| {
        let (y, cmd) = response_signals(spec.quantity);
        c.with(y).with(cmd)
    };
    match spec.kind {
        CriterionKind::TrackingError => {
            let c = response(c);
            match reference_signal(spec.quantity) {
                Some(r) => c.with(r),
                None => c,
            }
        }
        CriterionKind::Overshoot | CriterionKind::RiseTime | CriterionKind::RollTimeConstant => {
            response(c)
        }
        CriterionKind::MaxAbs => {
            let c = c.with(max_abs_signal(spec.quantity));
            match spec.about {
                About::Command => c.with(response_signals(spec.quantity).1),
                _ => c,
            }
        }
        CriterionKind::DetectionDelay => {
            let c = c.with(Signal::Failed);
            match true_signal(spec.quantity) {
                Some(s) if spec.after_change.is_some() => c.with(s),
                _ => c,
            }
        }
        CriterionKind::MaxU => c.with(u_signal(spec.quantity)),
        CriterionKind::FailsafeDelay => c.with(Signal::Mode),
        CriterionKind::SurfaceAtLimit => surface_signals(spec.quantity)
            .iter()
            .fold(c, |c, (s, _)| c.with(*s)),
        CriterionKind::EstimationError => {
            let (x, xh) = estimate_signals(spec.quantity);
            c.with(x).with(xh)
        }
    }
}

/// The signals any of `specs` reads.
pub fn columns_of_all(specs: &[CriterionSpec]) -> Columns {
    specs
        .iter()
        .map(columns_of)
        .fold(Columns::default(), Columns::union)
}

/// Index range of the samples with from ≤ t < to (half open, so that a
/// window may end where the next step begins).
fn window(t_s: &[f64], from_s: f64, to_s: Option<f64>) -> std::ops::Range<usize> {
    let start = t_s.partition_point(|&t| t < from_s - 1e-9);
    let end = match to_s {
        Some(to) => t_s.partition_point(|&t| t < to - 1e-9),
        None => t_s.len(),
    };
    start..end.max(start)
}

/// Values of the trim point that `about = "trim"` refers to (SI).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrimValues {
    pub alpha_rad: f64,
    pub pitch_rad: f64,
    pub airspeed_mps: f64,
}

/// The limits (min, max) of the elevator, aileron and rudder commands
/// (rad), from the airframe: what surface_at_limit calls a limit.
pub type SurfaceLimits = [(f64, f64); 3];

/// A command this close (rad) to a limit is at it: the controller clamps
/// to the limit exactly, so this only absorbs the limits' own rounding.
pub const AT_LIMIT_TOL_RAD: f64 = 1e-9;

/// What a flight is judged against besides its trace: the trim point and
/// the surfaces' limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightConstants {
    pub trim: TrimValues,
    pub surface_limits_rad: SurfaceLimits,
}

impl FlightConstants {
    /// The trim point and the limits of `airframe`'s surfaces.
    pub fn new(trim: TrimValues, airframe: &backstep_airframe::Airframe) -> Self {
        let a = &airframe.actuators;
        let lim = |s: &backstep_airframe::ActuatorSpec| (s.min_rad(), s.max_rad());
        FlightConstants {
            trim,
            surface_limits_rad: [lim(&a.elevator), lim(&a.aileron), lim(&a.rudder)],
        }
    }
}

/// The longest unbroken run of samples in `w` at which `at_limit` holds:
/// (last − first sample time of the run, its first sample time); (0, None)
/// when no sample is at a limit.
fn longest_run(
    t: &[f64],
    w: std::ops::Range<usize>,
    at_limit: impl Fn(usize) -> bool,
) -> (f64, Option<f64>) {
    let mut best = (0.0, None);
    let mut since = None;
    for i in w {
        if at_limit(i) {
            let s = *since.get_or_insert(t[i]);
            if best.1.is_none() || t[i] - s > best.0 {
                best = (t[i] - s, Some(s));
            }
        } else {
            since = None;
        }
    }
    best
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

/// The unit a criterion of this kind on this quantity is measured in, and
/// the factor from SI to it.
pub fn unit_of(kind: CriterionKind, q: Quantity) -> (&'static str, f64) {
    match kind {
        CriterionKind::Overshoot => ("%", 100.0),
        CriterionKind::RiseTime
        | CriterionKind::RollTimeConstant
        | CriterionKind::FailsafeDelay
        | CriterionKind::DetectionDelay
        | CriterionKind::SurfaceAtLimit => ("s", 1.0),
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
pub fn evaluate(spec: &CriterionSpec, tr: &Trace, flight: &FlightConstants) -> CriterionResult {
    let trim = &flight.trim;
    let (unit, scale) = unit_of(spec.kind, spec.quantity);
    let t = tr.get(Signal::Time);
    let w = window(t, spec.from_s, spec.to_s);
    let mut note = None;
    let (measured_si, at_s) = if w.is_empty() {
        note = Some("no samples in the window (the run stopped before it)".to_string());
        (f64::INFINITY, None)
    } else {
        match spec.kind {
            CriterionKind::TrackingError => {
                let (y, cmd) = response_signals(spec.quantity);
                let (y, cmd) = (tr.get(y), tr.get(cmd));
                let r = reference_signal(spec.quantity).map_or(cmd, |r| tr.get(r));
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
                let (y, cmd) = response_signals(spec.quantity);
                let (y, cmd) = (tr.get(y), tr.get(cmd));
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
                let x = tr.get(max_abs_signal(spec.quantity));
                let base = match max_abs_signal(spec.quantity) {
                    Signal::Alpha | Signal::AlphaTrue => trim.alpha_rad,
                    Signal::Pitch => trim.pitch_rad,
                    Signal::Airspeed => trim.airspeed_mps,
                    _ => 0.0,
                };
                match spec.about {
                    About::Command => {
                        let cmd = tr.get(response_signals(spec.quantity).1);
                        max_abs_diff(t, x, cmd, w)
                    }
                    about => {
                        let base = if about == About::Trim { base } else { 0.0 };
                        let zero = vec![base; x.len()];
                        max_abs_diff(t, x, &zero, w)
                    }
                }
            }
            CriterionKind::MaxU => {
                let zero = vec![0.0; t.len()];
                max_abs_diff(t, tr.get(u_signal(spec.quantity)), &zero, w)
            }
            CriterionKind::FailsafeDelay => {
                let mode = tr.get(Signal::Mode);
                let failsafe = |m: f64| Mode::from_custom(m as u32) == Some(Mode::Failsafe);
                match w.clone().find(|&i| failsafe(mode[i])) {
                    Some(i) => (t[i] - spec.from_s, Some(t[i])),
                    None => {
                        note = Some("the vehicle never entered FAILSAFE in the window".into());
                        (f64::INFINITY, None)
                    }
                }
            }
            CriterionKind::EstimationError => {
                let (x, xh) = estimate_signals(spec.quantity);
                max_abs_diff(t, tr.get(x), tr.get(xh), w)
            }
            CriterionKind::SurfaceAtLimit => {
                let mut worst: (f64, Option<f64>, Signal) = (0.0, None, Signal::Elevator);
                for &(s, k) in surface_signals(spec.quantity) {
                    let (min, max) = flight.surface_limits_rad[k];
                    let x = tr.get(s);
                    // a NaN command is at no limit; the divergence check
                    // reports it
                    let (d, at) = longest_run(t, w.clone(), |i| {
                        x[i] <= min + AT_LIMIT_TOL_RAD || x[i] >= max - AT_LIMIT_TOL_RAD
                    });
                    if at.is_some() && (worst.1.is_none() || d > worst.0) {
                        worst = (d, at, s);
                    }
                }
                let (d, at, s) = worst;
                note = Some(match at {
                    Some(a) => format!("{} from {a:.3} s", surface_name(s)),
                    None => "no surface at a limit in the window".into(),
                });
                (d, at)
            }
            CriterionKind::DetectionDelay => {
                let bit = 1u32 << sensor_of(spec.quantity).index();
                let failed = tr.get(Signal::Failed);
                let start = match (spec.after_change, true_signal(spec.quantity)) {
                    (Some(change), Some(s)) => {
                        let x = tr.get(s);
                        let x0 = x[w.start];
                        // after_change is in degrees (a vane's display unit)
                        let moved = change.to_radians();
                        w.clone()
                            .find(|&i| (x[i] - x0).abs() >= moved)
                            .map(|i| t[i])
                    }
                    _ => Some(spec.from_s),
                };
                let found = w.clone().find(|&i| failed[i] as u32 & bit != 0);
                match (start, found) {
                    (Some(s), Some(i)) => ((t[i] - s).max(0.0), Some(t[i])),
                    (None, Some(i)) => {
                        note = Some("failed before the true value moved".into());
                        (0.0, Some(t[i]))
                    }
                    (_, None) => {
                        note = Some("the monitors never failed the sensor in the window".into());
                        (f64::INFINITY, None)
                    }
                }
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
    /// The surfaces' limits of the test flights (rad).
    const LIMITS: SurfaceLimits = [(-0.5, 0.5), (-0.4, 0.3), (-0.5, 0.5)];

    fn flight() -> FlightConstants {
        FlightConstants {
            trim: TrimValues::default(),
            surface_limits_rad: LIMITS,
        }
    }

    fn spec(kind: CriterionKind, q: Quantity, from_s: f64, max: f64) -> CriterionSpec {
        CriterionSpec {
            name: "c".into(),
            kind,
            quantity: q,
            from_s,
            to_s: None,
            about: About::Zero,
            after_change: None,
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
            let row = Signal::ALL.map(|s| match s {
                Signal::Time => t,
                Signal::CmdAlpha | Signal::CmdPs | Signal::RAlpha => c,
                Signal::Alpha | Signal::Ps | Signal::AlphaHat => y,
                Signal::Mode if t >= 1.5 => FAILSAFE_MODE,
                _ => 0.0,
            });
            tr.push(&row);
        }
        tr
    }

    #[test]
    fn each_criterion_reads_only_the_columns_it_names() {
        let tr = step_trace(1.0, 3.0, |t| 1.0 - (-t / 0.3).exp());
        let trim = flight();
        let kinds = [
            CriterionKind::TrackingError,
            CriterionKind::Overshoot,
            CriterionKind::RiseTime,
            CriterionKind::RollTimeConstant,
            CriterionKind::MaxAbs,
            CriterionKind::MaxU,
            CriterionKind::EstimationError,
            CriterionKind::FailsafeDelay,
            CriterionKind::SurfaceAtLimit,
        ];
        let quantities = [
            Quantity::Alpha,
            Quantity::Beta,
            Quantity::Ps,
            Quantity::Roll,
            Quantity::Pitch,
            Quantity::Airspeed,
            Quantity::QS,
            Quantity::RS,
            Quantity::P,
            Quantity::Q,
            Quantity::R,
            Quantity::Mode,
            Quantity::Surfaces,
            Quantity::Rudder,
        ];
        for kind in kinds {
            for q in quantities {
                let sp = spec(kind, q, 0.5, 1.0);
                let cols = columns_of(&sp);
                assert_ne!(cols, Columns::ALL, "{kind:?} {q:?} reads a subset");
                // an index into an emptied column would panic here
                let few = evaluate(&sp, &tr.restricted(cols), &trim);
                assert_eq!(few, evaluate(&sp, &tr, &trim), "{kind:?} {q:?}");
            }
        }
        let all = columns_of_all(&[
            spec(CriterionKind::MaxU, Quantity::Q, 0.0, 1.0),
            spec(CriterionKind::EstimationError, Quantity::QS, 0.0, 1.0),
        ]);
        for (s, kept) in [
            (Signal::U2, true),
            (Signal::Qs, true),
            (Signal::QsHat, true),
            (Signal::U1, false),
            (Signal::Alpha, false),
        ] {
            assert_eq!(all.contains(s), kept, "{s:?}");
        }
    }

    #[test]
    fn first_order_response_gives_its_time_constant_and_rise_time() {
        let tau = 0.4;
        let tr = step_trace(1.0, 5.0, |t| 1.0 - (-t / tau).exp());
        let trim = flight();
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
            &flight(),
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
            &flight(),
        );
        assert!(!tight.pass);
    }

    #[test]
    fn a_response_that_never_arrives_fails_with_a_reason() {
        let tr = step_trace(1.0, 3.0, |t| 0.5 * t.min(1.0));
        let r = evaluate(
            &spec(CriterionKind::RiseTime, Quantity::Alpha, 1.0, 10.0),
            &tr,
            &flight(),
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
            &flight(),
        );
        assert!(!r.pass);
        assert!(r.note.unwrap_or_default().contains("no change"));
    }

    #[test]
    fn tracking_error_is_against_the_prefiltered_reference_and_reports_the_raw_one() {
        let mut tr = step_trace(1.0, 2.0, |_| 1.0);
        // the response is off the prefiltered reference by 0.01 rad, and the
        // reference is itself 0.1 rad off the raw command
        let cmd = tr.get(Signal::CmdAlpha).to_vec();
        let r: Vec<f64> = cmd.iter().map(|c| c - 0.1).collect();
        *tr.get_mut(Signal::Alpha) = r.iter().map(|r| r + 0.01).collect();
        *tr.get_mut(Signal::RAlpha) = r;
        let r = evaluate(
            &spec(CriterionKind::TrackingError, Quantity::Alpha, 0.0, 1.0),
            &tr,
            &flight(),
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
        for a in tr.get_mut(Signal::Alpha).iter_mut() {
            *a = 0.05;
        }
        let trim = FlightConstants {
            trim: TrimValues {
                alpha_rad: 0.04,
                ..TrimValues::default()
            },
            ..flight()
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
            &flight(),
        );
        assert!((r.measured - 0.5).abs() < 1e-9, "{r:?}");
        assert!(r.pass);
    }

    #[test]
    fn a_non_finite_sample_fails() {
        let mut tr = step_trace(1.0, 2.0, |_| 1.0);
        tr.get_mut(Signal::U2)[500] = f64::NAN;
        let r = evaluate(
            &spec(CriterionKind::MaxU, Quantity::Q, 0.0, 1e9),
            &tr,
            &flight(),
        );
        assert!(!r.pass);
        assert_eq!(r.at_s, Some(0.5));
    }

    /// A trace of `n` samples DT apart whose surface commands are `surf(t)`.
    fn surface_trace(t_end: f64, surf: impl Fn(f64) -> [f64; 3]) -> Trace {
        let n = (t_end / DT).round() as usize + 1;
        let mut tr = Trace::with_capacity(n);
        for k in 0..n {
            let t = k as f64 * DT;
            let [e, a, r] = surf(t);
            let row = Signal::ALL.map(|s| match s {
                Signal::Time => t,
                Signal::Elevator => e,
                Signal::Aileron => a,
                Signal::Rudder => r,
                _ => 0.0,
            });
            tr.push(&row);
        }
        tr
    }

    fn at_limit(q: Quantity, from_s: f64, max: f64, tr: &Trace) -> CriterionResult {
        evaluate(
            &spec(CriterionKind::SurfaceAtLimit, q, from_s, max),
            tr,
            &flight(),
        )
    }

    /// The rudder sits at +0.5 rad from 1.0 to 1.2 s and again from 2.0 to
    /// 2.6 s, the elevator at −0.5 rad from 3.0 to 3.1 s: the longest run
    /// is the rudder's second, 0.6 s, and its start is reported.
    #[test]
    fn the_longest_run_at_a_limit_is_measured_from_its_first_to_its_last_sample() {
        let tr = surface_trace(4.0, |t| {
            let r = if (1.0..=1.2).contains(&t) || (2.0..=2.6 + 1e-9).contains(&t) {
                0.5
            } else {
                0.1
            };
            let e = if (3.0..=3.1).contains(&t) { -0.5 } else { 0.0 };
            [e, 0.0, r]
        });
        let r = at_limit(Quantity::Surfaces, 0.0, 0.5, &tr);
        assert!((r.measured - 0.6).abs() < 1.5 * DT, "{r:?}");
        assert!(!r.pass);
        assert!((r.at_s.expect("a run") - 2.0).abs() < 1.5 * DT, "{r:?}");
        assert!(r.note.unwrap_or_default().contains("rudder"));
        let e = at_limit(Quantity::Elevator, 0.0, 0.5, &tr);
        assert!((e.measured - 0.1).abs() < 1.5 * DT, "{e:?}");
        assert!(e.pass);
        // a run that began before the window counts from the window's start
        let late = at_limit(Quantity::Rudder, 2.5, 0.5, &tr);
        assert!((late.measured - 0.1).abs() < 1.5 * DT, "{late:?}");
    }

    /// Banging from one limit to the other is one run at the limits; a
    /// command short of a limit, as on the aileron's asymmetric range
    /// (−0.4..0.3 rad), is at none.
    #[test]
    fn switching_between_the_limits_is_staying_at_them() {
        let tr = surface_trace(2.0, |t| {
            let bang = if (t / 0.05).floor() as i64 % 2 == 0 {
                0.5
            } else {
                -0.5
            };
            [0.0, if t < 1.0 { 0.35 } else { 0.29 }, bang]
        });
        let r = at_limit(Quantity::Rudder, 0.0, 1.0, &tr);
        assert!((r.measured - 2.0).abs() < 1.5 * DT, "{r:?}");
        assert!(!r.pass);
        // 0.35 rad lies beyond the aileron's +0.3 limit: at it for 1 s;
        // 0.29 rad is inside
        let a = at_limit(Quantity::Aileron, 0.0, 1.0, &tr);
        assert!((a.measured - (1.0 - DT)).abs() < 1.5 * DT, "{a:?}");
        assert!(a.pass);
    }

    /// No surface at a limit: 0 s, and the note says so.
    #[test]
    fn no_surface_at_a_limit_measures_zero() {
        let tr = surface_trace(1.0, |_| [0.1, -0.1, 0.2]);
        let r = at_limit(Quantity::Surfaces, 0.0, 0.0, &tr);
        assert_eq!(r.measured, 0.0);
        assert!(r.pass);
        assert_eq!(r.at_s, None);
        assert!(r.note.unwrap_or_default().contains("no surface"));
    }
}
