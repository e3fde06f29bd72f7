//! Reference prefilter: r, ṙ, r̈ from a raw setpoint (DESIGN.md §2).
//!
//! r̈ = ω_n² (r_cmd − r) − 2 ζ ω_n ṙ, discretised exactly with the command
//! held over the sample. A step in r_cmd gives a jump in r̈ of ω_n² times the
//! step — finite — and continuous r and ṙ, which is what the backstepping
//! law differentiates.

use nalgebra::{SMatrix, SVector};

use crate::zoh::Zoh;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrefilterGains {
    pub wn_radps: f64,
    pub zeta: f64,
}

/// The prefiltered reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reference {
    pub r: f64,
    pub r_dot: f64,
    pub r_ddot: f64,
}

#[derive(Debug, Clone)]
pub struct Prefilter {
    gains: PrefilterGains,
    dt_s: f64,
    zoh: Zoh<2, 1>,
    /// ω_n² (1/s²) and 2 ζ ω_n (1/s), for r̈
    wn2_rps2: f64,
    two_zeta_wn_rps: f64,
    /// [r, ṙ]
    x: SVector<f64, 2>,
}

impl Prefilter {
    pub fn new(gains: PrefilterGains, dt_s: f64) -> Self {
        let (wn, z) = (gains.wn_radps, gains.zeta);
        let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -wn * wn, -2.0 * z * wn);
        let b = SMatrix::<f64, 2, 1>::new(0.0, wn * wn);
        Self {
            gains,
            dt_s,
            zoh: Zoh::exact(&a, &b, dt_s),
            wn2_rps2: wn * wn,
            two_zeta_wn_rps: 2.0 * z * wn,
            x: SVector::zeros(),
        }
    }

    pub fn retune(&mut self, gains: PrefilterGains, dt_s: f64) {
        if gains != self.gains || dt_s != self.dt_s {
            let x = self.x;
            *self = Self::new(gains, dt_s);
            self.x = x;
        }
    }

    /// Rest at `r` (ṙ = 0).
    pub fn reset(&mut self, r: f64) {
        self.x = SVector::<f64, 2>::new(r, 0.0);
    }

    /// The reference now, for the command `r_cmd` that will be held over the
    /// coming sample.
    #[inline]
    pub fn current(&self, r_cmd: f64) -> Reference {
        Reference {
            r: self.x[0],
            r_dot: self.x[1],
            r_ddot: self.wn2_rps2 * (r_cmd - self.x[0]) - self.two_zeta_wn_rps * self.x[1],
        }
    }

    /// Advance one sample with `r_cmd` held.
    #[inline]
    pub fn advance(&mut self, r_cmd: f64) {
        self.x = self.zoh.step(&self.x, &SVector::<f64, 1>::new(r_cmd));
    }
}

/// The α and β prefilters every law tracks its references through, tuned
/// and reset together.
#[derive(Debug, Clone)]
pub struct AlphaBetaPrefilters {
    pub alpha: Prefilter,
    pub beta: Prefilter,
}

impl AlphaBetaPrefilters {
    pub fn new(gains: PrefilterGains, dt_s: f64) -> Self {
        Self {
            alpha: Prefilter::new(gains, dt_s),
            beta: Prefilter::new(gains, dt_s),
        }
    }

    pub fn retune(&mut self, gains: PrefilterGains, dt_s: f64) {
        self.alpha.retune(gains, dt_s);
        self.beta.retune(gains, dt_s);
    }

    /// Both at rest on α and β.
    pub fn reset(&mut self, alpha_rad: f64, beta_rad: f64) {
        self.alpha.reset(alpha_rad);
        self.beta.reset(beta_rad);
    }

    /// Both one sample on, toward the commands.
    pub fn advance(&mut self, alpha_cmd_rad: f64, beta_cmd_rad: f64) {
        self.alpha.advance(alpha_cmd_rad);
        self.beta.advance(beta_cmd_rad);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_gives_finite_derivatives_and_settles_on_the_command() {
        let g = PrefilterGains {
            wn_radps: 6.0,
            zeta: 0.9,
        };
        let dt = 1.0 / 400.0;
        let mut p = Prefilter::new(g, dt);
        p.reset(0.0);
        let step = 0.1;
        let mut max_rddot: f64 = 0.0;
        let mut max_r: f64 = 0.0;
        for _ in 0..(4.0 / dt) as usize {
            let r = p.current(step);
            max_rddot = max_rddot.max(r.r_ddot.abs());
            max_r = max_r.max(r.r);
            p.advance(step);
        }
        // r̈ is largest at the step itself: ω_n² · step.
        const TOL: f64 = 1e-12;
        assert!((max_rddot - g.wn_radps * g.wn_radps * step).abs() < TOL);
        let end = p.current(step);
        assert!((end.r - step).abs() < 1e-6 && end.r_dot.abs() < 1e-5);
        // ζ = 0.9: overshoot e^{−πζ/√(1−ζ²)} ≈ 0.15 %.
        let overshoot = (max_r - step) / step;
        let expected = (-std::f64::consts::PI * 0.9 / (1.0f64 - 0.81).sqrt()).exp();
        assert!(
            (overshoot - expected).abs() < 2e-4,
            "{overshoot} vs {expected}"
        );
    }
}
