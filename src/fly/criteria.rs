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
    /// which signals are kept (the others are empty)
    pub columns: Columns,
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

/// Which of a [`Trace`]'s signals are recorded: a flight keeps only those
/// its criteria read ([`Columns::of`]), so that a long run at 10 kHz does not
/// fill memory with signals nobody judges. The time column is always kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Columns {
    pub cmd: [bool; 3],
    pub r_alpha: bool,
    pub r_beta: bool,
    pub alpha: bool,
    pub beta: bool,
    pub ps: bool,
    pub roll: bool,
    pub pitch: bool,
    pub airspeed: bool,
    pub qs: bool,
    pub rs: bool,
    pub alpha_hat: bool,
    pub beta_hat: bool,
    pub qs_hat: bool,
    pub rs_hat: bool,
    pub u: [bool; 3],
    pub mode: bool,
}

impl Columns {
    pub const ALL: Columns = Columns {
        cmd: [true; 3],
        r_alpha: true,
        r_beta: true,
        alpha: true,
        beta: true,
        ps: true,
        roll: true,
        pitch: true,
        airspeed: true,
        qs: true,
        rs: true,
        alpha_hat: true,
        beta_hat: true,
        qs_hat: true,
        rs_hat: true,
        u: [true; 3],
        mode: true,
    };

    /// The signals [`evaluate`] reads for `spec` (a test holds the two in
    /// step: evaluating on these columns alone gives the same result).
    pub fn of(spec: &CriterionSpec) -> Columns {
        let mut c = Columns::default();
        // Trace::response: the response and its raw command
        let response = |c: &mut Columns| match spec.quantity {
            Quantity::Alpha => {
                c.alpha = true;
                c.cmd[0] = true;
            }
            Quantity::Beta => {
                c.beta = true;
                c.cmd[1] = true;
            }
            _ => {
                c.ps = true;
                c.cmd[2] = true;
            }
        };
        match spec.kind {
            CriterionKind::TrackingError => {
                response(&mut c);
                match spec.quantity {
                    Quantity::Alpha => c.r_alpha = true,
                    Quantity::Beta => c.r_beta = true,
                    _ => {}
                }
            }
            CriterionKind::Overshoot
            | CriterionKind::RiseTime
            | CriterionKind::RollTimeConstant => response(&mut c),
            CriterionKind::MaxAbs => match spec.quantity {
                Quantity::Alpha => c.alpha = true,
                Quantity::Beta => c.beta = true,
                Quantity::Ps => c.ps = true,
                Quantity::Roll => c.roll = true,
                Quantity::Pitch => c.pitch = true,
                _ => c.airspeed = true,
            },
            CriterionKind::MaxU => match spec.quantity {
                Quantity::P => c.u[0] = true,
                Quantity::Q => c.u[1] = true,
                _ => c.u[2] = true,
            },
            CriterionKind::FailsafeDelay => c.mode = true,
            CriterionKind::EstimationError => match spec.quantity {
                Quantity::Alpha => (c.alpha, c.alpha_hat) = (true, true),
                Quantity::Beta => (c.beta, c.beta_hat) = (true, true),
                Quantity::QS => (c.qs, c.qs_hat) = (true, true),
                _ => (c.rs, c.rs_hat) = (true, true),
            },
        }
        c
    }

    /// The signals any of `specs` reads.
    pub fn of_all(specs: &[CriterionSpec]) -> Columns {
        specs
            .iter()
            .map(Columns::of)
            .fold(Columns::default(), Columns::union)
    }

    fn union(self, o: Columns) -> Columns {
        let or3 = |a: [bool; 3], b: [bool; 3]| [a[0] || b[0], a[1] || b[1], a[2] || b[2]];
        Columns {
            cmd: or3(self.cmd, o.cmd),
            r_alpha: self.r_alpha || o.r_alpha,
            r_beta: self.r_beta || o.r_beta,
            alpha: self.alpha || o.alpha,
            beta: self.beta || o.beta,
            ps: self.ps || o.ps,
            roll: self.roll || o.roll,
            pitch: self.pitch || o.pitch,
            airspeed: self.airspeed || o.airspeed,
            qs: self.qs || o.qs,
            rs: self.rs || o.rs,
            alpha_hat: self.alpha_hat || o.alpha_hat,
            beta_hat: self.beta_hat || o.beta_hat,
            qs_hat: self.qs_hat || o.qs_hat,
            rs_hat: self.rs_hat || o.rs_hat,
            u: or3(self.u, o.u),
            mode: self.mode || o.mode,
        }
    }
}

/// One control step's values of the signals a [`Trace`] holds (SI); the
/// stability-axis rates are computed only when a column wants them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    pub t_s: f64,
    pub cmd: [f64; 3],
    pub r_alpha: f64,
    pub r_beta: f64,
    pub alpha: f64,
    pub beta: f64,
    pub ps: f64,
    pub roll: f64,
    pub pitch: f64,
    pub airspeed: f64,
    pub alpha_hat: f64,
    pub beta_hat: f64,
    pub qs_hat: f64,
    pub rs_hat: f64,
    pub u: [f64; 3],
    pub mode: f64,
}

/// How many signals [`Sample::values`] lists.
const SIGNALS: usize = 22;

impl Sample {
    /// Every signal in one order (the time first), with the stability-axis
    /// rates (q_s, r_s) from the gyros: the order of [`Columns::flags`] and
    /// of [`Trace`]'s columns.
    #[inline]
    fn values(&self, qs: f64, rs: f64) -> [f64; SIGNALS] {
        [
            self.t_s,
            self.cmd[0],
            self.cmd[1],
            self.cmd[2],
            self.r_alpha,
            self.r_beta,
            self.alpha,
            self.beta,
            self.ps,
            self.roll,
            self.pitch,
            self.airspeed,
            qs,
            rs,
            self.alpha_hat,
            self.beta_hat,
            self.qs_hat,
            self.rs_hat,
            self.u[0],
            self.u[1],
            self.u[2],
            self.mode,
        ]
    }
}

impl Columns {
    /// Which of [`Sample::values`] are kept (the time always). The two lists
    /// and [`Trace`]'s column order are one mapping, written out three times;
    /// `recorded_rows_become_the_kept_columns` holds them together.
    fn flags(&self) -> [bool; SIGNALS] {
        [
            true,
            self.cmd[0],
            self.cmd[1],
            self.cmd[2],
            self.r_alpha,
            self.r_beta,
            self.alpha,
            self.beta,
            self.ps,
            self.roll,
            self.pitch,
            self.airspeed,
            self.qs,
            self.rs,
            self.alpha_hat,
            self.beta_hat,
            self.qs_hat,
            self.rs_hat,
            self.u[0],
            self.u[1],
            self.u[2],
            self.mode,
        ]
    }
}

/// What the lockstep loop records a [`Trace`] with: each control step's
/// signals as one whole row ([`Sample::values`]) of a buffer sized for the
/// flight and resident ([`super::resident_vec`]), so that a step costs one
/// capacity check and one fixed-size store. Storing every signal costs
/// less than picking out the kept ones each step (a gather through an
/// index list cost about 100 instructions a step, the whole row
/// about 45) and it is 176 bytes a step, less than the run's records.
/// [`TraceRecorder::finish`] keeps the columns the criteria read.
#[derive(Debug, Clone)]
pub struct TraceRecorder {
    columns: Columns,
    /// whether q_s or r_s is kept (the gyros' stability-axis rates)
    stab: bool,
    rows: Vec<[f64; SIGNALS]>,
}

impl TraceRecorder {
    /// Room for `n` steps of the signals `columns` names.
    pub fn new(n: usize, columns: Columns) -> Self {
        TraceRecorder {
            columns,
            stab: columns.qs || columns.rs,
            rows: super::resident_vec(n),
        }
    }

    /// Record one control step. `stab_rates()` gives the stability-axis
    /// (q_s, r_s) from the gyros; it is called only when a column wants them.
    #[inline]
    pub fn push(&mut self, s: &Sample, stab_rates: impl FnOnce() -> (f64, f64)) {
        let (qs, rs) = if self.stab { stab_rates() } else { (0.0, 0.0) };
        self.rows.push(s.values(qs, rs));
    }

    /// Steps recorded.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The recorded rows as a trace's columns: those [`Columns`] keeps.
    pub fn finish(self) -> Trace {
        let n = self.len();
        let mut trace = Trace::with_columns(0, self.columns);
        let flags = self.columns.flags();
        for i in (0..SIGNALS).filter(|&i| flags[i]) {
            let col = trace.column_mut(i);
            col.reserve_exact(n);
            col.extend(self.rows.iter().map(|row| row[i]));
        }
        trace
    }
}

/// Values of the trim point that `about = "trim"` refers to (SI).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrimValues {
    pub alpha_rad: f64,
    pub pitch_rad: f64,
    pub airspeed_mps: f64,
}

impl Trace {
    /// Room for `n` samples of every signal.
    pub fn with_capacity(n: usize) -> Self {
        Self::with_columns(n, Columns::ALL)
    }

    /// Room for `n` samples of the signals `c` names; the others stay empty.
    pub fn with_columns(n: usize, c: Columns) -> Self {
        let v = |want: bool| Vec::with_capacity(if want { n } else { 0 });
        Trace {
            columns: c,
            t_s: v(true),
            cmd: c.cmd.map(v),
            r_alpha: v(c.r_alpha),
            r_beta: v(c.r_beta),
            alpha: v(c.alpha),
            beta: v(c.beta),
            ps: v(c.ps),
            roll: v(c.roll),
            pitch: v(c.pitch),
            airspeed: v(c.airspeed),
            qs: v(c.qs),
            rs: v(c.rs),
            alpha_hat: v(c.alpha_hat),
            beta_hat: v(c.beta_hat),
            qs_hat: v(c.qs_hat),
            rs_hat: v(c.rs_hat),
            u: c.u.map(v),
            mode: v(c.mode),
        }
    }

    /// The column of signal `i`, in [`Sample::values`]'s order.
    fn column_mut(&mut self, i: usize) -> &mut Vec<f64> {
        match i {
            0 => &mut self.t_s,
            1..=3 => &mut self.cmd[i - 1],
            4 => &mut self.r_alpha,
            5 => &mut self.r_beta,
            6 => &mut self.alpha,
            7 => &mut self.beta,
            8 => &mut self.ps,
            9 => &mut self.roll,
            10 => &mut self.pitch,
            11 => &mut self.airspeed,
            12 => &mut self.qs,
            13 => &mut self.rs,
            14 => &mut self.alpha_hat,
            15 => &mut self.beta_hat,
            16 => &mut self.qs_hat,
            17 => &mut self.rs_hat,
            18..=20 => &mut self.u[i - 18],
            _ => &mut self.mode,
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

    /// `tr` with every column `c` does not name emptied.
    fn restricted(tr: &Trace, c: Columns) -> Trace {
        let keep = |want: bool, col: &Vec<f64>| if want { col.clone() } else { Vec::new() };
        Trace {
            columns: c,
            t_s: tr.t_s.clone(),
            cmd: [0, 1, 2].map(|i| keep(c.cmd[i], &tr.cmd[i])),
            r_alpha: keep(c.r_alpha, &tr.r_alpha),
            r_beta: keep(c.r_beta, &tr.r_beta),
            alpha: keep(c.alpha, &tr.alpha),
            beta: keep(c.beta, &tr.beta),
            ps: keep(c.ps, &tr.ps),
            roll: keep(c.roll, &tr.roll),
            pitch: keep(c.pitch, &tr.pitch),
            airspeed: keep(c.airspeed, &tr.airspeed),
            qs: keep(c.qs, &tr.qs),
            rs: keep(c.rs, &tr.rs),
            alpha_hat: keep(c.alpha_hat, &tr.alpha_hat),
            beta_hat: keep(c.beta_hat, &tr.beta_hat),
            qs_hat: keep(c.qs_hat, &tr.qs_hat),
            rs_hat: keep(c.rs_hat, &tr.rs_hat),
            u: [0, 1, 2].map(|i| keep(c.u[i], &tr.u[i])),
            mode: keep(c.mode, &tr.mode),
        }
    }

    /// The recorder's rows, turned into columns, are the samples' values
    /// column by column: every kept signal in step order, the others empty,
    /// and the stability-axis rates asked for only when kept.
    #[test]
    fn recorded_rows_become_the_kept_columns() {
        let sample = |k: usize| {
            let x = |j: usize| (k * 100 + j) as f64;
            Sample {
                t_s: x(0),
                cmd: [x(1), x(2), x(3)],
                r_alpha: x(4),
                r_beta: x(5),
                alpha: x(6),
                beta: x(7),
                ps: x(8),
                roll: x(9),
                pitch: x(10),
                airspeed: x(11),
                alpha_hat: x(14),
                beta_hat: x(15),
                qs_hat: x(16),
                rs_hat: x(17),
                u: [x(18), x(19), x(20)],
                mode: x(21),
            }
        };
        let stab = |k: usize| ((k * 100 + 12) as f64, (k * 100 + 13) as f64);
        let some = Columns {
            cmd: [true, false, true],
            alpha: true,
            qs: true,
            u: [false, true, false],
            mode: true,
            ..Columns::default()
        };
        for columns in [Columns::default(), some, Columns::ALL] {
            const N: usize = 37;
            let mut rec = TraceRecorder::new(N, columns);
            let mut asked = 0;
            for k in 0..N {
                rec.push(&sample(k), || {
                    asked += 1;
                    stab(k)
                });
            }
            assert_eq!(rec.len(), N);
            assert_eq!(asked, if columns.qs || columns.rs { N } else { 0 });
            let mut tr = rec.finish();
            assert_eq!(tr.columns, columns);
            let flags = columns.flags();
            for (i, kept) in flags.iter().enumerate() {
                let want: Vec<f64> = if *kept {
                    (0..N).map(|k| (k * 100 + i) as f64).collect()
                } else {
                    Vec::new()
                };
                assert_eq!(tr.column_mut(i), &want, "signal {i} of {columns:?}");
            }
        }
    }

    #[test]
    fn each_criterion_reads_only_the_columns_it_names() {
        let tr = step_trace(1.0, 3.0, |t| 1.0 - (-t / 0.3).exp());
        let trim = TrimValues::default();
        let kinds = [
            CriterionKind::TrackingError,
            CriterionKind::Overshoot,
            CriterionKind::RiseTime,
            CriterionKind::RollTimeConstant,
            CriterionKind::MaxAbs,
            CriterionKind::MaxU,
            CriterionKind::EstimationError,
            CriterionKind::FailsafeDelay,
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
        ];
        for kind in kinds {
            for q in quantities {
                let sp = spec(kind, q, 0.5, 1.0);
                let cols = Columns::of(&sp);
                assert_ne!(cols, Columns::ALL, "{kind:?} {q:?} reads a subset");
                // an index into an emptied column would panic here
                let few = evaluate(&sp, &restricted(&tr, cols), &trim);
                assert_eq!(few, evaluate(&sp, &tr, &trim), "{kind:?} {q:?}");
            }
        }
        let all = Columns::of_all(&[
            spec(CriterionKind::MaxU, Quantity::Q, 0.0, 1.0),
            spec(CriterionKind::EstimationError, Quantity::QS, 0.0, 1.0),
        ]);
        assert!(all.u[1] && all.qs && all.qs_hat && !all.u[0] && !all.alpha);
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
