//! The setpoint timeline: segments (step, ramp, smooth step, doublet, hold)
//! on α_ref, β_ref and p_s_ref. Pure: a segment list is compiled once
//! against the starting values (the trim α, β = 0, p_s = 0) into pieces that
//! are evaluated at any time.
//!
//! A segment starts at its `at_s`, or where the previous segment on the same
//! signal ends. Values are in the script's units (deg, deg/s); [`Compiled`]
//! answers in SI (rad, rad/s).

use serde::Deserialize;

/// The three setpoint signals, named with their script units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Signal {
    #[serde(rename = "alpha_deg")]
    Alpha,
    #[serde(rename = "beta_deg")]
    Beta,
    #[serde(rename = "ps_dps")]
    Ps,
}

impl Signal {
    pub const ALL: [Signal; 3] = [Signal::Alpha, Signal::Beta, Signal::Ps];

    pub fn index(self) -> usize {
        match self {
            Signal::Alpha => 0,
            Signal::Beta => 1,
            Signal::Ps => 2,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Signal::Alpha => "alpha_deg",
            Signal::Beta => "beta_deg",
            Signal::Ps => "ps_dps",
        }
    }
}

/// Where a step, ramp or smooth step goes: an absolute value or a change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    To(f64),
    By(f64),
}

impl Target {
    fn from(self, v0: f64) -> f64 {
        match self {
            Target::To(v) => v,
            Target::By(d) => v0 + d,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Step(Target),
    /// linear to the target over the duration (s)
    Ramp(Target, f64),
    /// C²-continuous quintic 10τ³ − 15τ⁴ + 6τ⁵ to the target over the duration
    SmoothStep(Target, f64),
    /// +amplitude for the first half, −amplitude for the second, then back
    Doublet {
        amplitude: f64,
        duration_s: f64,
    },
    /// keep the value for the duration (advances the segment clock)
    Hold(f64),
}

impl Shape {
    pub fn duration_s(&self) -> f64 {
        match *self {
            Shape::Step(_) => 0.0,
            Shape::Ramp(_, d) | Shape::SmoothStep(_, d) | Shape::Hold(d) => d,
            Shape::Doublet { duration_s, .. } => duration_s,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub signal: Signal,
    /// `None`: where the previous segment on this signal ends
    pub at_s: Option<f64>,
    pub shape: Shape,
}

/// Segments per signal, with resolved start times.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Timeline {
    /// (start time, shape), in order, per signal
    per_signal: [Vec<(f64, Shape)>; 3],
}

impl Timeline {
    /// Append a segment; returns its start time.
    ///
    /// # Errors
    /// When it would start before the previous segment on its signal ends.
    pub fn push(&mut self, seg: Segment) -> Result<f64, String> {
        let list = &mut self.per_signal[seg.signal.index()];
        let prev_end = list.last().map_or(0.0, |(t, s)| t + s.duration_s());
        let start = seg.at_s.unwrap_or(prev_end);
        if start < prev_end - 1e-12 {
            return Err(format!(
                "starts at {start} s, before the previous {} segment ends ({prev_end} s)",
                seg.signal.name()
            ));
        }
        list.push((start, seg.shape));
        Ok(start)
    }

    pub fn segments(&self, signal: Signal) -> &[(f64, Shape)] {
        &self.per_signal[signal.index()]
    }

    /// Times at which any command starts to change (for plots and reports).
    pub fn change_times(&self) -> Vec<f64> {
        let mut t: Vec<f64> = self
            .per_signal
            .iter()
            .flatten()
            .filter(|(_, s)| !matches!(s, Shape::Hold(_)))
            .map(|(t, _)| *t)
            .collect();
        t.sort_by(f64::total_cmp);
        t.dedup();
        t
    }

    /// Pieces for evaluation, starting from `initial` (script units: deg, deg/s).
    pub fn compile(&self, initial: [f64; 3]) -> Compiled {
        let mut pieces: [Vec<Piece>; 3] = Default::default();
        for sig in Signal::ALL {
            let i = sig.index();
            let mut v = initial[i];
            for &(t0, shape) in &self.per_signal[i] {
                let (kind, v1) = match shape {
                    Shape::Step(tg) => (PieceKind::Step, tg.from(v)),
                    Shape::Ramp(tg, _) => (PieceKind::Ramp, tg.from(v)),
                    Shape::SmoothStep(tg, _) => (PieceKind::Smooth, tg.from(v)),
                    Shape::Doublet { amplitude, .. } => (PieceKind::Doublet(amplitude), v),
                    Shape::Hold(_) => (PieceKind::Hold, v),
                };
                pieces[i].push(Piece {
                    t0,
                    t1: t0 + shape.duration_s(),
                    v0: v,
                    v1,
                    kind,
                });
                v = v1;
            }
        }
        Compiled {
            initial,
            pieces,
            scale: [DEG, DEG, DEG],
        }
    }
}

const DEG: f64 = std::f64::consts::PI / 180.0;

#[derive(Debug, Clone, Copy, PartialEq)]
enum PieceKind {
    Step,
    Ramp,
    Smooth,
    Doublet(f64),
    Hold,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    t0: f64,
    t1: f64,
    v0: f64,
    v1: f64,
    kind: PieceKind,
}

impl Piece {
    fn value(&self, t: f64) -> f64 {
        if t < self.t0 {
            return self.v0;
        }
        let d = self.t1 - self.t0;
        let tau = if d > 0.0 {
            ((t - self.t0) / d).min(1.0)
        } else {
            1.0
        };
        match self.kind {
            PieceKind::Step | PieceKind::Hold => self.v1,
            PieceKind::Ramp => self.v0 + (self.v1 - self.v0) * tau,
            PieceKind::Smooth => self.v0 + (self.v1 - self.v0) * smooth_step(tau),
            PieceKind::Doublet(a) => {
                if t >= self.t1 {
                    self.v0
                } else if tau < 0.5 {
                    self.v0 + a
                } else {
                    self.v0 - a
                }
            }
        }
    }
}

/// 10τ³ − 15τ⁴ + 6τ⁵: zero slope and curvature at both ends.
pub fn smooth_step(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

/// A timeline ready for evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Compiled {
    initial: [f64; 3],
    pieces: [Vec<Piece>; 3],
    scale: [f64; 3],
}

impl Compiled {
    /// One signal at time t, script units.
    pub fn value_script_units(&self, signal: Signal, t: f64) -> f64 {
        let i = signal.index();
        // the last piece that has started decides; before the first, the initial value
        match self.pieces[i].iter().rev().find(|p| t >= p.t0) {
            Some(p) => p.value(t),
            None => self.initial[i],
        }
    }

    /// [α_ref (rad), β_ref (rad), p_s_ref (rad/s)] at time t.
    pub fn at(&self, t: f64) -> [f64; 3] {
        Signal::ALL.map(|s| self.value_script_units(s, t) * self.scale[s.index()])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: f64 = 1e-12;

    fn tl(segs: &[Segment]) -> Timeline {
        let mut t = Timeline::default();
        for s in segs {
            t.push(*s).expect("valid");
        }
        t
    }

    #[test]
    fn segments_chain_and_start_where_the_last_ended() {
        let t = tl(&[
            Segment {
                signal: Signal::Alpha,
                at_s: Some(1.0),
                shape: Shape::Ramp(Target::To(10.0), 2.0),
            },
            Segment {
                signal: Signal::Alpha,
                at_s: None,
                shape: Shape::Hold(1.0),
            },
            Segment {
                signal: Signal::Alpha,
                at_s: None,
                shape: Shape::Step(Target::By(-4.0)),
            },
        ]);
        let c = t.compile([2.0, 0.0, 0.0]);
        let a = |x| c.value_script_units(Signal::Alpha, x);
        assert!((a(0.5) - 2.0).abs() < TOL);
        assert!((a(2.0) - 6.0).abs() < TOL, "half way up the ramp");
        assert!((a(3.5) - 10.0).abs() < TOL);
        assert!((a(3.999) - 10.0).abs() < TOL);
        assert!((a(4.0) - 6.0).abs() < TOL, "the step comes after the hold");
        assert!((c.value_script_units(Signal::Beta, 3.0)).abs() < TOL);
    }

    #[test]
    fn a_doublet_returns_to_its_base() {
        let t = tl(&[Segment {
            signal: Signal::Ps,
            at_s: Some(1.0),
            shape: Shape::Doublet {
                amplitude: 30.0,
                duration_s: 2.0,
            },
        }]);
        let c = t.compile([0.0; 3]);
        let p = |x| c.value_script_units(Signal::Ps, x);
        assert_eq!((p(0.9), p(1.2), p(2.5), p(3.1)), (0.0, 30.0, -30.0, 0.0));
        assert!((c.at(1.5)[2] - 30.0_f64.to_radians()).abs() < TOL);
    }

    #[test]
    fn the_smooth_step_is_flat_at_both_ends_and_half_way_in_the_middle() {
        assert_eq!(smooth_step(0.0), 0.0);
        assert_eq!(smooth_step(1.0), 1.0);
        assert!((smooth_step(0.5) - 0.5).abs() < TOL);
        let h = 1e-4;
        assert!((smooth_step(h) / h).abs() < 1e-6);
        assert!(((1.0 - smooth_step(1.0 - h)) / h).abs() < 1e-6);
    }

    #[test]
    fn an_overlap_is_refused() {
        let mut t = Timeline::default();
        t.push(Segment {
            signal: Signal::Alpha,
            at_s: Some(1.0),
            shape: Shape::Hold(2.0),
        })
        .expect("valid");
        assert!(t
            .push(Segment {
                signal: Signal::Alpha,
                at_s: Some(2.0),
                shape: Shape::Step(Target::To(1.0)),
            })
            .is_err());
        // another signal has its own clock
        assert!(t
            .push(Segment {
                signal: Signal::Beta,
                at_s: Some(2.0),
                shape: Shape::Step(Target::To(1.0)),
            })
            .is_ok());
    }
}
