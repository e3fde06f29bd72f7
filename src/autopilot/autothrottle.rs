//! A PI autothrottle on true airspeed (AERO only) and the thrust estimate
//! the controller's f_α, f_β need (throttle × maximum thrust through the
//! engine's first-order lag).

use super::vehicle::TrimInfo;
use crate::params::ParamSet;

#[derive(Debug, Clone)]
pub struct Autothrottle {
    kp: f64,
    ki: f64,
    trim_throttle: f64,
    target_mps: f64,
    integral: f64,
    max_thrust_n: f64,
    tau_s: f64,
    thrust_n: f64,
    /// the engine lag's gain per control step, 1 − e^(−dt/τ), dt = 1/LOOP_HZ
    lag_gain: f64,
}

/// The first-order lag's gain over one step of `dt_s` (1 with no lag).
fn lag_gain(dt_s: f64, tau_s: f64) -> f64 {
    if tau_s > 0.0 {
        1.0 - (-dt_s / tau_s).exp()
    } else {
        1.0
    }
}

impl Autothrottle {
    pub fn new(trim: &TrimInfo, p: &ParamSet) -> Self {
        let thr = trim.commands.throttle;
        Self {
            kp: p.num("THR_KP"),
            ki: p.num("THR_KI"),
            trim_throttle: thr,
            target_mps: trim.airspeed_mps,
            integral: 0.0,
            max_thrust_n: trim.max_thrust_n,
            tau_s: trim.engine_tau_s,
            thrust_n: thr * trim.max_thrust_n,
            lag_gain: lag_gain(1.0 / p.num("LOOP_HZ"), trim.engine_tau_s),
        }
    }

    pub fn set_gains(&mut self, p: &ParamSet) {
        self.kp = p.num("THR_KP");
        self.ki = p.num("THR_KI");
        self.lag_gain = lag_gain(1.0 / p.num("LOOP_HZ"), self.tau_s);
    }

    pub fn set_target(&mut self, v_mps: f64) {
        self.target_mps = v_mps;
    }

    pub fn target_mps(&self) -> f64 {
        self.target_mps
    }

    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// Throttle 0..1 for this step; the integrator stops where the output
    /// saturates (anti-windup).
    pub fn step(&mut self, airspeed_mps: f64, dt_s: f64) -> f64 {
        let e = self.target_mps - airspeed_mps;
        if !e.is_finite() {
            return self.trim_throttle;
        }
        let candidate = self.integral + self.ki * e * dt_s;
        let out = self.trim_throttle + self.kp * e + candidate;
        if (0.0..=1.0).contains(&out) {
            self.integral = candidate;
        }
        (self.trim_throttle + self.kp * e + self.integral).clamp(0.0, 1.0)
    }

    /// Advances the thrust estimate by one control step (1/LOOP_HZ) at
    /// `throttle`.
    pub fn track_thrust(&mut self, throttle: f64) {
        let target = throttle * self.max_thrust_n;
        self.thrust_n += (target - self.thrust_n) * self.lag_gain;
    }

    pub fn thrust_estimate_n(&self) -> f64 {
        self.thrust_n
    }
}
