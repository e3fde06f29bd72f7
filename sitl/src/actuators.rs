//! Effectors: computer delay (pure transport delay at the physics rate), then for each
//! surface position limit → rate limit → first-order lag 1/(τ s + 1) (FOI eq. 2.73),
//! and the engine's first-order thrust lag (FOI eq. 2.36).
//!
//! The lag is integrated exactly rather than inside RK4: over one physics step the
//! rate-limited signal is a ramp, and a first-order lag driven by a ramp has a closed-form
//! solution. The rigid body's RK4 stages read that solution at t, t + dt/2 and t + dt.
//! Because the lag output's rate is itself a low-pass of the ramp slope, the surface
//! never exceeds the rate limit nor leaves the position limits.

use backstep_airframe::{ActuatorCommands, ActuatorSpec, EngineSpec};

/// Pure transport delay of a whole number of physics steps.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayLine {
    buffer: Vec<ActuatorCommands>,
    next: usize,
}

impl DelayLine {
    /// A delay of `steps` physics steps, pre-filled with `initial` (the trim commands).
    pub fn new(steps: usize, initial: ActuatorCommands) -> DelayLine {
        DelayLine {
            buffer: vec![initial; steps],
            next: 0,
        }
    }

    pub fn steps(&self) -> usize {
        self.buffer.len()
    }

    /// Pushes this step's command and returns the one from `steps` steps ago.
    pub fn push(&mut self, cmd: ActuatorCommands) -> ActuatorCommands {
        if self.buffer.is_empty() {
            return cmd;
        }
        let out = std::mem::replace(&mut self.buffer[self.next], cmd);
        self.next = (self.next + 1) % self.buffer.len();
        out
    }

    /// A delay of `steps` keeping the commands in flight: the newest `steps` of them,
    /// padded with the oldest (or `fallback` when none is in flight) when it grows.
    pub fn resized(&self, steps: usize, fallback: ActuatorCommands) -> DelayLine {
        let pending: Vec<ActuatorCommands> = self.pending().copied().collect();
        let oldest = pending.first().copied().unwrap_or(fallback);
        let kept = pending.len().min(steps);
        let mut buffer = vec![oldest; steps - kept];
        buffer.extend_from_slice(&pending[pending.len() - kept..]);
        DelayLine { buffer, next: 0 }
    }

    /// The commands in the line, oldest first.
    pub fn pending(&self) -> impl Iterator<Item = &ActuatorCommands> {
        self.buffer[self.next..]
            .iter()
            .chain(self.buffer[..self.next].iter())
    }
}

/// Exact solution of ẏ = (u(t) − y)/τ for u(t) = u0 + s t: y(t) = u(t) − sτ + (y0 − u0 + sτ) e^{−t/τ}.
#[inline]
fn lag_ramp(y0: f64, u0: f64, slope: f64, tau_s: f64, t_s: f64, decay: f64) -> f64 {
    u0 + slope * t_s - slope * tau_s + (y0 - u0 + slope * tau_s) * decay
}

/// One surface actuator. `decay_*` are e^{−dt/τ} and e^{−dt/(2τ)} for the current step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceActuator {
    pub spec: ActuatorSpec,
    /// Output of the rate limiter (the lag's input).
    pub rate_limited_rad: f64,
    /// Surface position (the lag's output).
    pub position_rad: f64,
    decay_half: f64,
    decay_full: f64,
    dt_s: f64,
}

impl SurfaceActuator {
    /// At rest at `position_rad` (limits applied).
    pub fn new(spec: ActuatorSpec, position_rad: f64, dt_s: f64) -> SurfaceActuator {
        let p = position_rad.clamp(spec.min_rad(), spec.max_rad());
        let mut a = SurfaceActuator {
            spec,
            rate_limited_rad: p,
            position_rad: p,
            decay_half: 0.0,
            decay_full: 0.0,
            dt_s,
        };
        a.set_dt(dt_s);
        a
    }

    pub fn set_dt(&mut self, dt_s: f64) {
        self.dt_s = dt_s;
        self.decay_half = (-0.5 * dt_s / self.spec.tau_s).exp();
        self.decay_full = (-dt_s / self.spec.tau_s).exp();
    }

    /// Current surface rate (rad/s).
    pub fn rate_radps(&self) -> f64 {
        (self.rate_limited_rad - self.position_rad) / self.spec.tau_s
    }

    /// [`SurfaceActuator::step`] towards a normalised command ([`ActuatorSpec::norm_to_rad`]).
    pub fn step_normalised(&mut self, command_norm: f64) -> (f64, f64) {
        self.step(self.spec.norm_to_rad(command_norm))
    }

    /// Advances one step towards `command_rad`; returns the positions at dt/2 and dt.
    /// A NaN command holds the previous target (a NaN must never reach a surface).
    pub fn step(&mut self, command_rad: f64) -> (f64, f64) {
        let (min_rad, max_rad) = (self.spec.min_rad(), self.spec.max_rad());
        let target = if command_rad.is_nan() {
            self.rate_limited_rad
        } else {
            command_rad.clamp(min_rad, max_rad)
        };
        let max_step = self.spec.rate_limit_radps() * self.dt_s;
        let u0 = self.rate_limited_rad;
        let u1 = u0 + (target - u0).clamp(-max_step, max_step);
        let slope = (u1 - u0) / self.dt_s;
        let tau = self.spec.tau_s;
        let y0 = self.position_rad;
        let mid = lag_ramp(y0, u0, slope, tau, 0.5 * self.dt_s, self.decay_half);
        let end = lag_ramp(y0, u0, slope, tau, self.dt_s, self.decay_full);
        self.rate_limited_rad = u1;
        // Round-off must not let the position creep past the limits.
        self.position_rad = end.clamp(min_rad, max_rad);
        (mid, self.position_rad)
    }
}

/// Engine: thrust follows throttle × max thrust through a first-order lag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Engine {
    pub spec: EngineSpec,
    pub thrust_n: f64,
    decay_half: f64,
    decay_full: f64,
}

impl Engine {
    pub fn new(spec: EngineSpec, thrust_n: f64, dt_s: f64) -> Engine {
        let mut e = Engine {
            spec,
            thrust_n,
            decay_half: 0.0,
            decay_full: 0.0,
        };
        e.set_dt(dt_s);
        e
    }

    pub fn set_dt(&mut self, dt_s: f64) {
        self.decay_half = (-0.5 * dt_s / self.spec.tau_s).exp();
        self.decay_full = (-dt_s / self.spec.tau_s).exp();
    }

    /// Thrust commanded by a throttle (clamped to 0..1; NaN holds the current thrust).
    pub fn commanded_thrust_n(&self, throttle: f64) -> f64 {
        if throttle.is_nan() {
            self.thrust_n
        } else {
            throttle.clamp(0.0, 1.0) * self.spec.max_thrust_n
        }
    }

    /// Advances one step; returns thrust at dt/2 and dt.
    #[inline]
    pub fn step(&mut self, throttle: f64) -> (f64, f64) {
        let target = self.commanded_thrust_n(throttle);
        let mid = target + (self.thrust_n - target) * self.decay_half;
        self.thrust_n = target + (self.thrust_n - target) * self.decay_full;
        (mid, self.thrust_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn elevator() -> ActuatorSpec {
        ActuatorSpec {
            tau_s: 0.05,
            min_deg: -30.0,
            max_deg: 25.0,
            rate_limit_dps: 150.0,
        }
    }

    /// Round-off allowance on limit checks (rad, rad/s).
    const LIMIT_TOL: f64 = 1e-12;
    const DT_S: f64 = 1e-3;

    #[test]
    fn actuator_respects_rate_and_position_limits() {
        let spec = elevator();
        let mut a = SurfaceActuator::new(spec, 0.0, DT_S);
        let mut prev = a.position_rad;
        let mut max_rate: f64 = 0.0;
        // Bang-bang beyond both limits, then a NaN, then back.
        for k in 0..3000 {
            let cmd = match k {
                0..=999 => spec.norm_to_rad(1.0) * 2.0,
                1000..=1999 => spec.norm_to_rad(-1.0) * 2.0,
                2000 => f64::NAN,
                _ => 0.0,
            };
            let (mid, end) = a.step(cmd);
            for p in [mid, end] {
                assert!(p <= spec.max_rad() + LIMIT_TOL && p >= spec.min_rad() - LIMIT_TOL);
            }
            max_rate = max_rate.max(((end - prev) / DT_S).abs());
            prev = end;
        }
        assert!(
            max_rate <= spec.rate_limit_radps() * (1.0 + 1e-9),
            "rate {max_rate}"
        );
        // It did reach the limits: the limits, not a slow lag, bounded the motion.
        assert!(max_rate > 0.9 * spec.rate_limit_radps());
    }

    #[test]
    fn actuator_small_step_is_a_first_order_lag() {
        let spec = elevator();
        let mut a = SurfaceActuator::new(spec, 0.0, DT_S);
        // 0.1° step: smaller than one step's rate-limited travel (150 °/s × 1 ms = 0.15°).
        let step_rad = 0.1_f64.to_radians();
        let n = (spec.tau_s / DT_S).round() as usize;
        for _ in 0..n {
            a.step(step_rad);
        }
        // The rate limiter turns the step into a ramp over the first step (the surface
        // cannot jump); exact response of a lag to a ramp-then-hold input of size A:
        // y(t) = A [1 − (τ/dt)(e^{dt/τ} − 1) e^{−t/τ}] for t ≥ dt.
        let t = n as f64 * DT_S;
        let tau = spec.tau_s;
        let expected =
            step_rad * (1.0 - tau / DT_S * ((DT_S / tau).exp() - 1.0) * (-t / tau).exp());
        // Exact discretisation of a step input: agreement to round-off.
        assert!((a.position_rad - expected).abs() < 1e-12 * step_rad.max(1.0));
    }

    #[test]
    fn delay_line_delays_by_its_length() {
        let mut d = DelayLine::new(3, ActuatorCommands::default());
        let outs: Vec<f64> = (1..=6)
            .map(|k| {
                d.push(ActuatorCommands {
                    throttle: k as f64,
                    ..Default::default()
                })
                .throttle
            })
            .collect();
        assert_eq!(outs, vec![0.0, 0.0, 0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn a_resized_delay_line_keeps_the_commands_in_flight() {
        let cmd = |k: f64| ActuatorCommands {
            throttle: k,
            ..Default::default()
        };
        let mut d = DelayLine::new(3, cmd(0.0));
        for k in 1..=3 {
            d.push(cmd(k as f64));
        }
        let throttles = |d: &DelayLine| d.pending().map(|c| c.throttle).collect::<Vec<_>>();
        assert_eq!(
            throttles(&d.resized(5, cmd(9.0))),
            vec![1.0, 1.0, 1.0, 2.0, 3.0]
        );
        assert_eq!(throttles(&d.resized(2, cmd(9.0))), vec![2.0, 3.0]);
        assert_eq!(throttles(&d.resized(0, cmd(9.0))), Vec::<f64>::new());
        let empty = DelayLine::new(0, cmd(0.0));
        assert_eq!(throttles(&empty.resized(2, cmd(9.0))), vec![9.0, 9.0]);
    }
}
