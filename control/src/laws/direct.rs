//! The DIRECT law: what flies when no air data can be trusted. It
//! stabilises the airframe on the gyros and the attitude alone — rate
//! damping on p_s, q_s, r_s, the pitch attitude brought from where it was
//! at engagement to the trim pitch at DIR_THETA_RATE and held there (with
//! an integral, so that the trim elevator is found without α), and the
//! wings rolled level by the roll-rate reference the vehicle gives it
//! (p_s,ref = −K φ).
//!
//! ```text
//! θ_ref: from θ at engagement toward the trim pitch at DIR_THETA_RATE
//! θ, θ_ref ─► u2 = −K_θ (θ − θ_ref) − K_I ∫(θ − θ_ref) − K_q q_s
//! p_s, p_s,ref ─► u1 = K_p (p_s,ref − p_s)
//! r_s ─► u3 = −K_r r_s
//! ```
//!
//! The statically unstable airframe's α divergence is a rotation of the
//! body against a slowly turning flight path, so holding θ (with q
//! damping) holds α near the trim: the cubic
//! s³ + (Z_α + K_q) s² + (K_q Z_α − M_α + K_θ) s + K_θ Z_α is Hurwitz for
//! the default gains at every M_α the airframe data has at the trim.
//!
//! The setpoint's α is read as the pitch attitude to hold (in level
//! flight at the trim θ = α), its β is ignored (no vane to track it with)
//! and its p_s is the roll-rate reference. The command is u = ω̇_s for
//! the shared allocation; the vehicle evaluates the model at the trim α
//! when no α is trusted.

use crate::law::{required, ControlLaw, LawCommand, LawError, LawInput, ParamSource};
use crate::{Measurements, Setpoint};

/// The registry's name of this law.
pub const NAME: &str = "direct";

/// The law's gains (DIR_* rows of the parameter table, the shared |u|
/// limits and the loop rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectGains {
    /// roll-rate gain K_p (1/s)
    pub k_p: f64,
    /// pitch-rate damping K_q (1/s)
    pub k_q: f64,
    /// pitch-attitude gain K_θ (1/s²)
    pub k_theta: f64,
    /// pitch-attitude integral gain K_I (1/s³)
    pub k_i: f64,
    /// yaw-rate damping K_r (1/s)
    pub k_r: f64,
    /// how fast the pitch reference moves to the trim pitch (rad/s)
    pub theta_rate_radps: f64,
    /// |u| limits [p, q, r] (rad/s²)
    pub u_max_radps2: [f64; 3],
    pub loop_hz: f64,
}

impl DirectGains {
    /// The gains the parameter table holds.
    ///
    /// # Errors
    /// A parameter of the law is not in the table.
    pub fn from_params(p: &dyn ParamSource) -> Result<Self, LawError> {
        let v = |name: &'static str| required(p, NAME, name);
        let shared = super::SharedGains::from_params(p, NAME)?;
        Ok(Self {
            k_p: v("DIR_K_P")?,
            k_q: v("DIR_K_Q")?,
            k_theta: v("DIR_K_THETA")?,
            k_i: v("DIR_K_I")?,
            k_r: v("DIR_K_R")?,
            theta_rate_radps: v("DIR_THETA_RATE")?.to_radians(),
            u_max_radps2: shared.u_max_radps2,
            loop_hz: shared.loop_hz,
        })
    }
}

/// The signals the law publishes: the pitch attitude error, its
/// integral's share of u2 and the rates it damps.
pub const SIGNALS: &[&str] = &[
    "theta_err_rad",
    "theta_int_radps2",
    "ps_radps",
    "qs_radps",
    "rs_radps",
];

/// The DIRECT law.
#[derive(Debug, Clone)]
pub struct Direct {
    gains: DirectGains,
    /// K_I ∫(θ − θ_ref) dt (rad/s²), the integral's share of u2
    integral_radps2: f64,
    /// the pitch reference θ_ref (rad), on its way to the trim pitch
    theta_ref_rad: f64,
    /// what [`ControlLaw::commit`] adds to the integral: this step's
    /// increment, zero when u2 saturated in the integral's direction
    pending_radps2: f64,
}

impl Direct {
    pub fn new(gains: DirectGains) -> Self {
        Self {
            gains,
            integral_radps2: 0.0,
            theta_ref_rad: 0.0,
            pending_radps2: 0.0,
        }
    }
}

/// The registry's constructor.
///
/// # Errors
/// A parameter of the law is not in the table.
pub fn build(p: &dyn ParamSource) -> Result<Box<dyn ControlLaw>, LawError> {
    Ok(Box::new(Direct::new(DirectGains::from_params(p)?)))
}

fn sat(v: f64, max: f64) -> f64 {
    v.clamp(-max, max)
}

impl ControlLaw for Direct {
    fn name(&self) -> &'static str {
        NAME
    }

    fn signals(&self) -> &'static [&'static str] {
        SIGNALS
    }

    fn set_params(&mut self, params: &dyn ParamSource) -> Result<(), LawError> {
        self.gains = DirectGains::from_params(params)?;
        Ok(())
    }

    /// The pitch reference starts at the measured pitch, the integral
    /// empty: the vehicle limits the surfaces' rate across the switch, so
    /// the command does not jump.
    fn reset(&mut self, m: &Measurements) {
        self.integral_radps2 = 0.0;
        self.pending_radps2 = 0.0;
        self.theta_ref_rad = if m.pitch_rad.is_finite() {
            m.pitch_rad
        } else {
            0.0
        };
    }

    #[inline]
    fn compute(&mut self, x: &LawInput, sp: &Setpoint, signals: &mut [f64]) -> LawCommand {
        let g = &self.gains;
        let [ps, qs, rs] = [
            x.omega_stab_radps.x,
            x.omega_stab_radps.y,
            x.omega_stab_radps.z,
        ];
        let theta_err = x.measurements.pitch_rad - self.theta_ref_rad;
        let u1_raw = g.k_p * (sp.ps_radps - ps);
        let u2_raw = -g.k_theta * theta_err - self.integral_radps2 - g.k_q * qs;
        let u3_raw = -g.k_r * rs;
        let u = [
            sat(u1_raw, g.u_max_radps2[0]),
            sat(u2_raw, g.u_max_radps2[1]),
            sat(u3_raw, g.u_max_radps2[2]),
        ];
        // the integral winds only while u2 is not pinned in its direction
        let increment = g.k_i * theta_err / g.loop_hz;
        let winds_up = u[1] != u2_raw && (u2_raw - u[1]) * -increment > 0.0;
        self.pending_radps2 = if winds_up { 0.0 } else { increment };
        signals.copy_from_slice(&[theta_err, self.integral_radps2, ps, qs, rs]);
        LawCommand::StabAccel {
            u_radps2: u,
            saturated: [u[0] != u1_raw, u[1] != u2_raw, u[2] != u3_raw],
            // no α to differentiate: the flight path turns slowly, so α̇ ≈ q_s
            alpha_dot_radps: qs,
        }
    }

    /// The integral advances; the pitch reference moves toward the
    /// setpoint's (the trim pitch) by at most DIR_THETA_RATE.
    fn commit(&mut self, sp: &Setpoint) {
        self.integral_radps2 += self.pending_radps2;
        let step = self.gains.theta_rate_radps / self.gains.loop_hz;
        self.theta_ref_rad += (sp.alpha_rad - self.theta_ref_rad).clamp(-step, step);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::test_support::{gam, step, trim};

    fn gains() -> DirectGains {
        DirectGains {
            k_p: 4.0,
            k_q: 6.0,
            k_theta: 12.0,
            k_i: 4.0,
            k_r: 3.0,
            theta_rate_radps: 3f64.to_radians(),
            u_max_radps2: [10.0, 5.0, 2.0],
            loop_hz: 400.0,
        }
    }

    /// Trim with the nose `theta_err_rad` above the pitch to hold, body
    /// rates `w`; wings level wanted.
    fn at(theta_err_rad: f64, w: [f64; 3]) -> (Measurements, Setpoint) {
        let mut m = trim();
        m.pitch_rad += theta_err_rad;
        m.omega_body_radps = w;
        let sp = Setpoint {
            alpha_rad: trim().pitch_rad,
            beta_rad: 0.0,
            ps_radps: 0.0,
        };
        (m, sp)
    }

    /// Nose above the pitch to hold and pitching up: u2 pitches down by
    /// K_θ Δθ + K_q q; rolling right with wings level wanted: u1 < 0;
    /// yawing right: u3 < 0.
    #[test]
    fn the_command_opposes_attitude_error_and_rates() {
        let model = gam();
        let mut law = Direct::new(gains());
        let (theta_err, q) = (0.02, 0.05);
        let (m, sp) = at(theta_err, [0.1, q, 0.04]);
        law.reset(&trim());
        let (cmd, _) = step(&mut law, &model, &m, &sp);
        let LawCommand::StabAccel { u_radps2: u, .. } = cmd else {
            panic!("DIRECT answers u")
        };
        let g = gains();
        // q_s = q in stability axes
        let want_u2 = -g.k_theta * theta_err - g.k_q * q;
        assert!((u[1] - want_u2).abs() < 1e-12, "{} vs {want_u2}", u[1]);
        assert!(u[0] < 0.0 && u[2] < 0.0, "{u:?}");
    }

    /// A standing pitch error grows the integral's share of u2 by K_I Δθ
    /// per second; with u2 pinned by its limit in the same direction the
    /// integral stops.
    #[test]
    fn the_integral_trims_and_does_not_wind_up() {
        let model = gam();
        let mut law = Direct::new(gains());
        let theta_err = -0.01;
        let (m, sp) = at(theta_err, [0.0; 3]);
        law.reset(&trim());
        for _ in 0..400 {
            step(&mut law, &model, &m, &sp);
        }
        let want = gains().k_i * theta_err;
        assert!(
            (law.integral_radps2 - want).abs() < 1e-9,
            "{} vs {want}",
            law.integral_radps2
        );
        let (m, sp) = at(-1.0, [0.0; 3]);
        law.reset(&trim());
        for _ in 0..400 {
            step(&mut law, &model, &m, &sp);
        }
        assert_eq!(law.integral_radps2, 0.0, "u2 pinned: no wind-up");
    }

    /// Engaged 10° above the trim pitch, the reference starts there (no
    /// pitch error at engagement) and reaches the trim pitch after
    /// 10° / DIR_THETA_RATE.
    #[test]
    fn the_pitch_reference_moves_to_trim_at_its_rate() {
        let model = gam();
        let mut law = Direct::new(gains());
        let (m, sp) = at(10f64.to_radians(), [0.0; 3]);
        law.reset(&m);
        let (_, sig) = step(&mut law, &model, &m, &sp);
        assert_eq!(sig[0], 0.0, "no pitch error at engagement");
        let rate = gains().theta_rate_radps;
        let steps = (10f64.to_radians() / rate * 400.0).ceil() as usize;
        for _ in 1..steps {
            step(&mut law, &model, &m, &sp);
        }
        assert!((law.theta_ref_rad - sp.alpha_rad).abs() < 1e-12);
    }
}
