//! Full-state backstepping (Härkegård & Glad style): the design of
//! [`super::observer_backstepping`] — the same α and β channel laws
//! ([`crate::backstepping::channel_law`]), the same prefilters, the same p_s
//! law — with q_s and r_s measured by the gyros (stability-axis rates from
//! [`LawInput::omega_stab_radps`]) instead of estimated from the vanes.
//! No observer: η̂1 = y, η̂2 = the gyro, and the K02 (y − η̂1) term vanishes.
//!
//! ```text
//! setpoints ─► prefilters ─► r, ṙ, r̈ ─┐
//! α, β vanes, q_s, r_s gyros ────────┴─► α / β laws ─► u2, u3 ─┐
//! gyros ─► p_s ──────────────────────────► p_s law ───► u1 ──┴─► (saturate) u = ω̇_s
//! ```
//!
//! Integral action (FSB_KI = k_i): the model's f differs from the
//! aircraft's, and without the observer — whose η̂2 absorbs that difference
//! — a constant error in f leaves a constant z1. As in Härkegård's
//! backstepping with integral action, the virtual control gets
//! λ1 = −(f − ṙ) − c z1 − k_i ξ with ξ̇ = z1; the channel law is then the
//! same with the reference's ṙ → ṙ − k_i ξ and r̈ → r̈ − k_i z1 + c k_i ξ
//! (what makes μ2 the derivative of the new λ1), and
//! V = ½ k_i ξ² + ½ z1² + ½ z2² has the same V̇ ≤ 0. ξ is frozen while the
//! channel's u is at its limit (anti-windup).
//!
//! Gains FSB_C_ALPHA, FSB_C_BETA, FSB_C_PS, FSB_KAPPA, FSB_KI (its own
//! rows, so that the two backstepping laws can be tuned apart); the u
//! limits U_MAX_* and the prefilter REF_* are shared with
//! observer-backstepping.

use crate::backstepping::{channel_law, roll_rate_law, ChannelGains, ChannelInput};
use crate::law::{required, ControlLaw, LawCommand, LawError, LawInput, ParamSource};
use crate::reference::{AlphaBetaPrefilters, Prefilter, PrefilterGains, Reference};
use crate::{Measurements, Setpoint};

/// The registry's name of this law.
pub const NAME: &str = "full-state-backstepping";

/// Every tunable of the law (from the parameter table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FsbGains {
    pub c_alpha: f64,
    pub c_beta: f64,
    pub c_ps: f64,
    pub kappa: f64,
    /// integral gain k_i (1/s²), both channels
    pub ki: f64,
    /// |u| limits [p, q, r] (rad/s²)
    pub u_max_radps2: [f64; 3],
    pub prefilter: PrefilterGains,
    pub loop_hz: f64,
}

impl FsbGains {
    /// The gains the parameter table holds (FSB_*, U_MAX_*, REF_*, LOOP_HZ).
    ///
    /// # Errors
    /// A parameter of the law is not in the table.
    pub fn from_params(p: &dyn ParamSource) -> Result<Self, LawError> {
        let v = |name: &'static str| required(p, NAME, name);
        let shared = super::SharedGains::from_params(p, NAME)?;
        Ok(Self {
            c_alpha: v("FSB_C_ALPHA")?,
            c_beta: v("FSB_C_BETA")?,
            c_ps: v("FSB_C_PS")?,
            kappa: v("FSB_KAPPA")?,
            ki: v("FSB_KI")?,
            u_max_radps2: shared.u_max_radps2,
            prefilter: shared.prefilter,
            loop_hz: shared.loop_hz,
        })
    }
}

/// The signals the law publishes: per channel the prefiltered r, ṙ, r̈,
/// the measured y, the measured η2 (q_s for α, −r_s for β), f, f′, z1,
/// z2, the integral ξ; then p_s.
pub const SIGNALS: &[&str] = &[
    "alpha_r_rad",
    "alpha_rdot_radps",
    "alpha_rddot_radps2",
    "alpha_y_rad",
    "qs_radps",
    "alpha_f_radps",
    "alpha_fprime_1ps",
    "alpha_z1_rad",
    "alpha_z2_radps",
    "alpha_xi_rads",
    "beta_r_rad",
    "beta_rdot_radps",
    "beta_rddot_radps2",
    "beta_y_rad",
    "minus_rs_radps",
    "beta_f_radps",
    "beta_fprime_1ps",
    "beta_z1_rad",
    "beta_z2_radps",
    "beta_xi_rads",
    "ps_radps",
];

const CHANNEL_SIGNALS: usize = 10;

/// The full-state backstepping law.
#[derive(Debug, Clone)]
pub struct FullStateBackstepping {
    gains: FsbGains,
    refs: AlphaBetaPrefilters,
    /// ξ of α and β
    xi: [f64; 2],
    /// the computed step's increments of ξ (0 where frozen)
    pending: [f64; 2],
}

/// The registry's constructor.
///
/// # Errors
/// A parameter of the law is not in the table.
pub fn build(p: &dyn ParamSource) -> Result<Box<dyn ControlLaw>, LawError> {
    Ok(Box::new(FullStateBackstepping::new(
        &FsbGains::from_params(p)?,
    )))
}

impl FullStateBackstepping {
    pub fn new(gains: &FsbGains) -> Self {
        let dt = 1.0 / gains.loop_hz;
        Self {
            gains: *gains,
            refs: AlphaBetaPrefilters::new(gains.prefilter, dt),
            xi: [0.0; 2],
            pending: [0.0; 2],
        }
    }

    /// Put the prefilters at rest on the given references.
    pub fn reset_reference(&mut self, alpha_rad: f64, beta_rad: f64) {
        self.refs.reset(alpha_rad, beta_rad);
    }
}

/// One channel on η̇1 = f + η2, η̇2 = u with η1 = y and η2 measured, ξ
/// its integral; fills the channel's signals, returns (u unsaturated, u
/// saturated, z1).
#[inline]
#[allow(clippy::too_many_arguments)]
fn channel(
    (c, kappa, ki): (f64, f64, f64),
    xi: f64,
    reference: &Prefilter,
    r_cmd: f64,
    y: f64,
    eta2: f64,
    (f, f_prime): (f64, f64),
    u_max: f64,
    out: &mut [f64],
) -> (f64, f64, f64) {
    let r0 = reference.current(r_cmd);
    let z1 = y - r0.r;
    let r = Reference {
        r: r0.r,
        r_dot: r0.r_dot - ki * xi,
        r_ddot: r0.r_ddot - ki * z1 + c * ki * xi,
    };
    let law = channel_law(
        &ChannelGains { c, kappa },
        &ChannelInput {
            y,
            eta1_hat: y,
            eta2_hat: eta2,
            f,
            f_prime,
            sigma_hat: 0.0,
            k02: 0.0,
            reference: r,
        },
    );
    out.copy_from_slice(&[
        r0.r, r0.r_dot, r0.r_ddot, y, eta2, f, f_prime, law.z1, law.z2, xi,
    ]);
    (law.u, law.u.clamp(-u_max, u_max), z1)
}

impl ControlLaw for FullStateBackstepping {
    fn name(&self) -> &'static str {
        NAME
    }

    fn signals(&self) -> &'static [&'static str] {
        SIGNALS
    }

    fn set_params(&mut self, params: &dyn ParamSource) -> Result<(), LawError> {
        let g = FsbGains::from_params(params)?;
        let dt = 1.0 / g.loop_hz;
        self.refs.retune(g.prefilter, dt);
        self.gains = g;
        Ok(())
    }

    /// Prefilters at rest on the measured α, β, integrals empty.
    fn reset(&mut self, m: &Measurements) {
        self.xi = [0.0; 2];
        self.pending = [0.0; 2];
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        self.refs.reset(finite(m.alpha_rad), finite(m.beta_rad));
    }

    #[inline]
    fn compute(&mut self, x: &LawInput, sp: &Setpoint, signals: &mut [f64]) -> LawCommand {
        let g = &self.gains;
        let m = x.measurements;
        let c = x.coefficients;
        let w = &x.omega_stab_radps;
        let (alpha_sig, rest) = signals.split_at_mut(CHANNEL_SIGNALS);
        let (beta_sig, rest) = rest.split_at_mut(CHANNEL_SIGNALS);
        let fa = x.model.f_alpha_at(x.condition, c.cl, c.cl_alpha_per_rad);
        let (u2_raw, u2, za) = channel(
            (g.c_alpha, g.kappa, g.ki),
            self.xi[0],
            &self.refs.alpha,
            sp.alpha_rad,
            m.alpha_rad,
            w.y,
            fa,
            g.u_max_radps2[1],
            alpha_sig,
        );
        let fb = x.model.f_beta_at(x.condition, c.lateral.cy_beta_per_rad);
        let (v_raw, v_beta, zb) = channel(
            (g.c_beta, g.kappa, g.ki),
            self.xi[1],
            &self.refs.beta,
            sp.beta_rad,
            m.beta_rad,
            -w.z,
            fb,
            g.u_max_radps2[2],
            beta_sig,
        );
        rest[0] = w.x;
        let u1_raw = roll_rate_law(g.c_ps, sp.ps_radps, w.x);
        let u1 = u1_raw.clamp(-g.u_max_radps2[0], g.u_max_radps2[0]);
        let dt = 1.0 / g.loop_hz;
        self.pending = [
            if u2 == u2_raw { za * dt } else { 0.0 },
            if v_beta == v_raw { zb * dt } else { 0.0 },
        ];
        LawCommand::StabAccel {
            u_radps2: [u1, u2, -v_beta],
            saturated: [u1 != u1_raw, u2 != u2_raw, v_beta != v_raw],
            alpha_dot_radps: w.y + fa.0,
        }
    }

    fn commit(&mut self, sp: &Setpoint) {
        self.xi[0] += self.pending[0];
        self.xi[1] += self.pending[1];
        self.refs.advance(sp.alpha_rad, sp.beta_rad);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::test_support::{fly_pitch, signal, DEG};

    fn gains() -> FsbGains {
        FsbGains {
            c_alpha: 6.0,
            c_beta: 5.0,
            c_ps: 4.0,
            kappa: 0.1,
            ki: 0.0,
            u_max_radps2: [1e3; 3],
            prefilter: PrefilterGains {
                wn_radps: 6.0,
                zeta: 0.9,
            },
            loop_hz: 400.0,
        }
    }

    /// With the reference at rest and the plant the design model, from an
    /// α offset, V2 = ½ (z1² + z2²) obeys V̇2 = −c z1² − k z2² with
    /// k = 1 + κ (∂λ1/∂α)² ≥ 1: it never grows and decays at least as
    /// e^(−2 min(c, 1) t) (the designed rate); α returns to the reference.
    #[test]
    fn z1_and_z2_decay_at_the_designed_rate() {
        /// V2 may not grow by more than the Euler plant's rounding
        const GROWTH_TOL: f64 = 1e-6;
        /// slack on the designed envelope (400 Hz sampling, Euler plant)
        const ENVELOPE_SLACK: f64 = 1.05;
        const FINAL_TOL_RAD: f64 = 1e-3 * DEG;
        let g = gains();
        let mut law = FullStateBackstepping::new(&g);
        let names = FullStateBackstepping::new(&g);
        let trim = crate::laws::test_support::trim().alpha_rad;
        let (mut v0, mut last) = (None, f64::INFINITY);
        let rate = 2.0 * g.c_alpha.min(1.0);
        let end = fly_pitch(&mut law, 3.0 * DEG, trim, 0.0, 4.0, |t, _, _, sig| {
            let z1 = signal(&names, sig, "alpha_z1_rad");
            let z2 = signal(&names, sig, "alpha_z2_radps");
            let v = 0.5 * (z1 * z1 + z2 * z2);
            let v0 = *v0.get_or_insert(v);
            assert!(v <= last * (1.0 + GROWTH_TOL), "V2 grew at {t} s");
            assert!(
                v <= v0 * (-rate * t).exp() * ENVELOPE_SLACK,
                "V2 {v} at {t} s"
            );
            last = v;
        });
        assert!(
            (end.alpha_rad - trim).abs() < FINAL_TOL_RAD,
            "{}",
            end.alpha_rad / DEG
        );
    }
}
