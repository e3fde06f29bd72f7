//! The seed's reduced model (DESIGN.md §2, eqs. 5–9), `kind = "ideal"`:
//!
//!   ṗ_s = u1,  α̇ = q_s + f_α,  q̇_s = u2,  β̇ = −r_s + f_β,  ṙ_s = u3
//!   f_α = −p_s tan β + (−L(α) − F_T sin α + m g1) / (m V_T cos β)
//!   f_β = (Y(β) − F_T cos α sin β + m g2) / (m V_T)
//!   g1 = g (cos α cos θ cos φ + sin α sin θ)
//!   g2 = g (cos β cos θ sin φ + sin β cos α sin θ − sin α sin β cos θ cos φ)
//!
//! with L = q̄ S C_L(α) (the airframe's table), Y = q̄ S C_Y_β β, and V_T, θ, φ, h, F_T
//! frozen at the trim condition. Everything constant is folded into coefficients once,
//! so a derivative costs one table lookup and a few trig calls (10 kHz paper runs).

use crate::airframe::Airframe;

/// The five states of the reduced model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IdealState {
    pub p_s_radps: f64,
    pub alpha_rad: f64,
    pub q_s_radps: f64,
    pub beta_rad: f64,
    pub r_s_radps: f64,
}

impl IdealState {
    #[inline]
    fn plus(&self, d: &IdealState, h: f64) -> IdealState {
        IdealState {
            p_s_radps: self.p_s_radps + d.p_s_radps * h,
            alpha_rad: self.alpha_rad + d.alpha_rad * h,
            q_s_radps: self.q_s_radps + d.q_s_radps * h,
            beta_rad: self.beta_rad + d.beta_rad * h,
            r_s_radps: self.r_s_radps + d.r_s_radps * h,
        }
    }

    /// Body rates: p = p_s cos α − r_s sin α, q = q_s, r = p_s sin α + r_s cos α.
    pub fn omega_body_radps(&self) -> [f64; 3] {
        let (s, c) = self.alpha_rad.sin_cos();
        [
            self.p_s_radps * c - self.r_s_radps * s,
            self.q_s_radps,
            self.p_s_radps * s + self.r_s_radps * c,
        ]
    }
}

/// Frozen flight condition of the reduced model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealCondition {
    pub airspeed_mps: f64,
    pub theta_rad: f64,
    pub phi_rad: f64,
    pub altitude_m: f64,
    pub density_kgm3: f64,
    pub thrust_n: f64,
}

/// The reduced model with its constants folded.
#[derive(Debug, Clone, PartialEq)]
pub struct IdealModel {
    pub condition: IdealCondition,
    /// q̄ S / (m V_T): turns C_L into an α̇ contribution.
    qs_over_mv: f64,
    /// F_T / (m V_T).
    thrust_over_mv: f64,
    /// g / V_T.
    g_over_v: f64,
    cy_beta_per_rad: f64,
    sin_theta: f64,
    cos_theta: f64,
    sin_phi: f64,
    cos_phi: f64,
}

impl IdealModel {
    pub fn new(af: &Airframe, condition: IdealCondition) -> IdealModel {
        let m = af.mass.mass_kg;
        let v = condition.airspeed_mps;
        let qbar = 0.5 * condition.density_kgm3 * v * v;
        let (sin_theta, cos_theta) = condition.theta_rad.sin_cos();
        let (sin_phi, cos_phi) = condition.phi_rad.sin_cos();
        IdealModel {
            condition,
            qs_over_mv: qbar * af.geometry.s_ref_m2 / (m * v),
            thrust_over_mv: condition.thrust_n / (m * v),
            g_over_v: af.mass.g_mps2 / v,
            cy_beta_per_rad: af.ideal.map_or(0.0, |i| i.cy_beta_per_rad),
            sin_theta,
            cos_theta,
            sin_phi,
            cos_phi,
        }
    }

    /// (f_α, f_β) of eqs. 5–9.
    #[inline]
    pub fn f_alpha_beta(
        &self,
        af: &Airframe,
        alpha_rad: f64,
        beta_rad: f64,
        p_s_radps: f64,
    ) -> (f64, f64) {
        let cl = af.aero.cl(alpha_rad);
        let (sa, ca) = alpha_rad.sin_cos();
        let (sb, cb) = beta_rad.sin_cos();
        let g1_over_g = ca * self.cos_theta * self.cos_phi + sa * self.sin_theta;
        let g2_over_g = cb * self.cos_theta * self.sin_phi + sb * ca * self.sin_theta
            - sa * sb * self.cos_theta * self.cos_phi;
        let f_alpha = -p_s_radps * sb / cb
            + (-self.qs_over_mv * cl - self.thrust_over_mv * sa + self.g_over_v * g1_over_g) / cb;
        let f_beta = self.qs_over_mv * self.cy_beta_per_rad * beta_rad
            - self.thrust_over_mv * ca * sb
            + self.g_over_v * g2_over_g;
        (f_alpha, f_beta)
    }

    #[inline]
    pub fn derivative(&self, af: &Airframe, s: &IdealState, u: &[f64; 3]) -> IdealState {
        let (f_alpha, f_beta) = self.f_alpha_beta(af, s.alpha_rad, s.beta_rad, s.p_s_radps);
        IdealState {
            p_s_radps: u[0],
            alpha_rad: s.q_s_radps + f_alpha,
            q_s_radps: u[1],
            beta_rad: -s.r_s_radps + f_beta,
            r_s_radps: u[2],
        }
    }

    /// One RK4 step with u held over the step.
    pub fn rk4_step(&self, af: &Airframe, s: &IdealState, u: &[f64; 3], dt_s: f64) -> IdealState {
        let k1 = self.derivative(af, s, u);
        let k2 = self.derivative(af, &s.plus(&k1, 0.5 * dt_s), u);
        let k3 = self.derivative(af, &s.plus(&k2, 0.5 * dt_s), u);
        let k4 = self.derivative(af, &s.plus(&k3, dt_s), u);
        let sum = k1.plus(&k2, 2.0).plus(&k3, 2.0).plus(&k4, 1.0);
        s.plus(&sum, dt_s / 6.0)
    }
}
