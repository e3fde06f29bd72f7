//! The controller's model of its surface actuators: where the surfaces are,
//! given the commands sent to them, so that the observers are fed the u the
//! surfaces actually produce (a surface at its stop, one that is still
//! moving), not the u the law asked for.
//!
//! Each actuator is modelled as the airframe file describes it: the command
//! clamped to the position limits, a rate limit, then the first-order lag
//! 1/(τ s + 1), held over the sample (exact for a held input). The
//! computer's delay is not modelled. An airframe whose u reaches the plant
//! directly (the ideal model) has no actuator model: the surfaces are
//! where they were commanded.

use crate::model::SurfaceLimits;

/// The dynamics of one actuator (from the airframe file).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorDynamics {
    /// first-order lag time constant (s)
    pub tau_s: f64,
    /// rate limit (rad/s)
    pub rate_limit_radps: f64,
}

/// The modelled positions of elevator, aileron and rudder.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorModel {
    /// the rate-limited targets (the lag's input), rad
    rate_limited_rad: [f64; 3],
    /// the positions, rad
    position_rad: [f64; 3],
}

impl ActuatorModel {
    /// At rest at `position_rad`.
    pub fn at_rest(position_rad: [f64; 3]) -> Self {
        Self {
            rate_limited_rad: position_rad,
            position_rad,
        }
    }

    pub fn position_rad(&self) -> [f64; 3] {
        self.position_rad
    }

    /// The model one sample of `dt_s` later with `command_rad` held over
    /// it (already within the limits, as the allocation clamps it).
    #[must_use]
    pub fn next(
        &self,
        command_rad: &[f64; 3],
        limits: &[SurfaceLimits; 3],
        dynamics: &[ActuatorDynamics; 3],
        dt_s: f64,
    ) -> Self {
        let mut next = *self;
        for i in 0..3 {
            let d = &dynamics[i];
            let target = command_rad[i].clamp(limits[i].min_rad, limits[i].max_rad);
            let max_step = d.rate_limit_radps * dt_s;
            let u0 = self.rate_limited_rad[i];
            let u1 = u0 + (target - u0).clamp(-max_step, max_step);
            let k = 1.0 - (-dt_s / d.tau_s).exp();
            next.rate_limited_rad[i] = u1;
            next.position_rad[i] = self.position_rad[i] + (u1 - self.position_rad[i]) * k;
        }
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: [SurfaceLimits; 3] = [SurfaceLimits {
        min_rad: -0.5,
        max_rad: 0.5,
        norm_scale_rad: 0.5,
    }; 3];

    /// A small step: no rate limit, the lag's exponential at its τ.
    #[test]
    fn a_small_step_follows_the_lag() {
        let dyn_ = [ActuatorDynamics {
            tau_s: 0.05,
            rate_limit_radps: 10.0,
        }; 3];
        let dt = 0.0025;
        let mut m = ActuatorModel::at_rest([0.0; 3]);
        let cmd = [0.01, -0.02, 0.0];
        let n = 20; // one τ
        for _ in 0..n {
            m = m.next(&cmd, &LIMITS, &dyn_, dt);
        }
        let frac = 1.0 - (-1.0_f64).exp();
        const TOL: f64 = 1e-12;
        let p = m.position_rad();
        assert!((p[0] - 0.01 * frac).abs() < TOL, "{p:?}");
        assert!((p[1] + 0.02 * frac).abs() < TOL, "{p:?}");
        assert_eq!(p[2], 0.0);
    }

    /// A large step: the rate limit sets the slope, and the position never
    /// passes the limit the command is clamped to.
    #[test]
    fn a_large_step_is_rate_limited_and_clamped() {
        let dyn_ = [ActuatorDynamics {
            tau_s: 0.05,
            rate_limit_radps: 2.0,
        }; 3];
        let dt = 0.0025;
        let mut m = ActuatorModel::at_rest([0.0; 3]);
        for _ in 0..40 {
            m = m.next(&[5.0, 0.0, 0.0], &LIMITS, &dyn_, dt);
        }
        // after 0.1 s the rate-limited target is at 0.2 rad, the position
        // behind it by about rate × τ = 0.1 rad
        let p = m.position_rad()[0];
        assert!(p > 0.08 && p < 0.12, "{p}");
        for _ in 0..400 {
            m = m.next(&[5.0, 0.0, 0.0], &LIMITS, &dyn_, dt);
        }
        let p = m.position_rad()[0];
        assert!(p <= 0.5 && p > 0.499, "{p}");
    }
}
