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

use crate::aero::ClInterval;
use crate::airframe::Airframe;
use crate::trig::{rotated_sin_cos, SinCosRef};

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
        self.omega_body_radps_with(s, c)
    }

    /// [`IdealState::omega_body_radps`] with sin α and cos α already known.
    #[inline]
    pub(crate) fn omega_body_radps_with(&self, sin_alpha: f64, cos_alpha: f64) -> [f64; 3] {
        let (s, c) = (sin_alpha, cos_alpha);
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
    /// The products of constants in f_α and f_β: (g/V_T) cos θ cos φ, (g/V_T) sin θ −
    /// F_T/(m V_T), (g/V_T) cos θ sin φ and q̄ S C_Yβ / (m V_T).
    g_cos_theta_cos_phi: f64,
    g_sin_theta_less_thrust: f64,
    g_cos_theta_sin_phi: f64,
    side_force_per_rad: f64,
}

impl IdealModel {
    pub fn new(af: &Airframe, condition: IdealCondition) -> IdealModel {
        let m = af.mass.mass_kg;
        let v = condition.airspeed_mps;
        let qbar = 0.5 * condition.density_kgm3 * v * v;
        let (sin_theta, cos_theta) = condition.theta_rad.sin_cos();
        let (sin_phi, cos_phi) = condition.phi_rad.sin_cos();
        let qs_over_mv = qbar * af.geometry.s_ref_m2 / (m * v);
        let thrust_over_mv = condition.thrust_n / (m * v);
        let g_over_v = af.mass.g_mps2 / v;
        IdealModel {
            condition,
            qs_over_mv,
            thrust_over_mv,
            g_cos_theta_cos_phi: g_over_v * cos_theta * cos_phi,
            g_sin_theta_less_thrust: g_over_v * sin_theta - thrust_over_mv,
            g_cos_theta_sin_phi: g_over_v * cos_theta * sin_phi,
            side_force_per_rad: qs_over_mv * af.ideal.map_or(0.0, |i| i.cy_beta_per_rad),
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
        let angles = FlowAngles::of(alpha_rad, beta_rad);
        self.f_alpha_beta_at(af, &angles, p_s_radps)
    }

    /// [`IdealModel::f_alpha_beta`] with the sines and cosines already known. The terms
    /// are grouped by sine and cosine around the folded constants:
    ///   f_α = (−p_s sin β − q̄S/(mV) C_L + (g/V) cos θ cos φ cos α
    ///          + ((g/V) sin θ − F_T/(mV)) sin α) / cos β,
    ///   f_β = q̄S C_Yβ/(mV) β + (g/V) cos θ sin φ cos β
    ///          + sin β (((g/V) sin θ − F_T/(mV)) cos α − (g/V) cos θ cos φ sin α).
    #[inline(always)]
    fn f_alpha_beta_at(&self, af: &Airframe, a: &FlowAngles, p_s_radps: f64) -> (f64, f64) {
        self.f_alpha_beta_with_cl(af.aero.packed.cl(a.alpha_rad), a, p_s_radps)
    }

    /// [`IdealModel::f_alpha_beta_at`] with C_L(α) already looked up.
    #[inline(always)]
    fn f_alpha_beta_with_cl(&self, cl: f64, a: &FlowAngles, p_s_radps: f64) -> (f64, f64) {
        let (sa, ca) = (a.sin_alpha, a.cos_alpha);
        let (sb, cb) = (a.sin_beta, a.cos_beta);
        let (k_cc, k_s, k_cs) = (
            self.g_cos_theta_cos_phi,
            self.g_sin_theta_less_thrust,
            self.g_cos_theta_sin_phi,
        );
        // 1/cos β is ready long before the sum that needs it (β's chain is short, C_L's
        // long): a multiplication at the end of α's chain instead of a division
        let sec_beta = 1.0 / cb;
        let f_alpha = (-p_s_radps * sb - self.qs_over_mv * cl + k_cc * ca + k_s * sa) * sec_beta;
        let f_beta = self.side_force_per_rad * a.beta_rad + k_cs * cb + sb * (k_s * ca - k_cc * sa);
        (f_alpha, f_beta)
    }

    /// The derivative with C_L(α) from `cl_near`'s interval when α lies in it.
    #[inline(always)]
    fn derivative_at(
        &self,
        af: &Airframe,
        s: &IdealState,
        a: &FlowAngles,
        u: &[f64; 3],
        cl_near: &ClInterval,
    ) -> IdealState {
        self.derivative_with_cl(af.aero.packed.cl_near(cl_near, a.alpha_rad), s, a, u)
    }

    /// [`IdealModel::derivative_at`] with C_L(α) already looked up.
    #[inline(always)]
    fn derivative_with_cl(
        &self,
        cl: f64,
        s: &IdealState,
        a: &FlowAngles,
        u: &[f64; 3],
    ) -> IdealState {
        let (f_alpha, f_beta) = self.f_alpha_beta_with_cl(cl, a, s.p_s_radps);
        IdealState {
            p_s_radps: u[0],
            alpha_rad: s.q_s_radps + f_alpha,
            q_s_radps: u[1],
            beta_rad: -s.r_s_radps + f_beta,
            r_s_radps: u[2],
        }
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

    /// [`IdealModel::rk4_step`] from `start` (the state's sines and cosines already known,
    /// and `cl_start` = C_L(α) of the state, which the plant's sensors read too) with the
    /// stages' sines and cosines evaluated near `refs` (equal to round-off) and their C_L
    /// from the interval `cl_near` while they lie in it (the same bits).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn rk4_step_near(
        &self,
        af: &Airframe,
        s: &IdealState,
        start: &FlowAngles,
        cl_start: f64,
        u: &[f64; 3],
        dt_s: f64,
        refs: &FlowSinCosRefs,
        cl_near: &ClInterval,
    ) -> IdealState {
        let near = |x: &IdealState| start.advanced(x.alpha_rad, x.beta_rad, refs);
        let k1 = self.derivative_with_cl(cl_start, s, start, u);
        let s2 = s.plus(&k1, 0.5 * dt_s);
        let k2 = self.derivative_at(af, &s2, &near(&s2), u, cl_near);
        let s3 = s.plus(&k2, 0.5 * dt_s);
        let k3 = self.derivative_at(af, &s3, &near(&s3), u, cl_near);
        let s4 = s.plus(&k3, dt_s);
        let k4 = self.derivative_at(af, &s4, &near(&s4), u, cl_near);
        let sum = k1.plus(&k2, 2.0).plus(&k3, 2.0).plus(&k4, 1.0);
        s.plus(&sum, dt_s / 6.0)
    }
}

/// α and β with their sines and cosines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FlowAngles {
    pub alpha_rad: f64,
    pub sin_alpha: f64,
    pub cos_alpha: f64,
    pub beta_rad: f64,
    pub sin_beta: f64,
    pub cos_beta: f64,
}

impl FlowAngles {
    /// libm's sines and cosines.
    #[inline]
    pub(crate) fn of(alpha_rad: f64, beta_rad: f64) -> FlowAngles {
        let (sin_alpha, cos_alpha) = alpha_rad.sin_cos();
        let (sin_beta, cos_beta) = beta_rad.sin_cos();
        FlowAngles {
            alpha_rad,
            sin_alpha,
            cos_alpha,
            beta_rad,
            sin_beta,
            cos_beta,
        }
    }

    /// The angles of a nearby state (an RK4 stage): its sines and cosines by a small
    /// rotation from these, or near `refs` further away.
    #[inline(always)]
    fn advanced(&self, alpha_rad: f64, beta_rad: f64, refs: &FlowSinCosRefs) -> FlowAngles {
        // The references' way out of line: a stage is beyond the rotation's reach only
        // after a jump (a reset), and its call's register spills stay off the hot path.
        #[cold]
        #[inline(never)]
        fn far(r: &SinCosRef, x: f64) -> (f64, f64) {
            r.sin_cos(x)
        }
        let (sin_alpha, cos_alpha) =
            rotated_sin_cos(self.alpha_rad, self.sin_alpha, self.cos_alpha, alpha_rad)
                .unwrap_or_else(|| far(&refs.alpha, alpha_rad));
        let (sin_beta, cos_beta) =
            rotated_sin_cos(self.beta_rad, self.sin_beta, self.cos_beta, beta_rad)
                .unwrap_or_else(|| far(&refs.beta, beta_rad));
        FlowAngles {
            alpha_rad,
            sin_alpha,
            cos_alpha,
            beta_rad,
            sin_beta,
            cos_beta,
        }
    }
}

/// sin/cos references that follow the reduced model's α and β (see [`crate::trig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FlowSinCosRefs {
    alpha: SinCosRef,
    beta: SinCosRef,
}

impl FlowSinCosRefs {
    pub(crate) fn new(s: &IdealState) -> FlowSinCosRefs {
        FlowSinCosRefs {
            alpha: SinCosRef::new(s.alpha_rad),
            beta: SinCosRef::new(s.beta_rad),
        }
    }

    /// The state's angles with sines and cosines, the references following the state.
    #[inline]
    pub(crate) fn angles_updating(&mut self, s: &IdealState) -> FlowAngles {
        let (sin_alpha, cos_alpha) = self.alpha.sin_cos_updating(s.alpha_rad);
        let (sin_beta, cos_beta) = self.beta.sin_cos_updating(s.beta_rad);
        FlowAngles {
            alpha_rad: s.alpha_rad,
            sin_alpha,
            cos_alpha,
            beta_rad: s.beta_rad,
            sin_beta,
            cos_beta,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::atmosphere::isa;

    /// Round-off a 2 s open-loop flight may gather between two exact forms
    /// of the same RK4 step (rad, rad/s).
    const ROUND_OFF_TOL: f64 = 1e-12;

    /// The plant's step (sines and cosines near references, rotated between
    /// the RK4 stages) against the plain step with libm's sin_cos: the same
    /// trajectory to round-off while α sweeps across many references.
    #[test]
    fn stepping_near_references_follows_the_libm_step() {
        // Rolling and yawing inputs (β moves), then pitch alone (β held at exactly 0, the
        // stages' β "rotation" is the identity).
        stepping_near_references_follows_the_libm_step_with([3.0, 0.6, -0.3]);
        stepping_near_references_follows_the_libm_step_with([0.0, 0.6, 0.0]);
    }

    fn stepping_near_references_follows_the_libm_step_with(gains: [f64; 3]) {
        let af = Airframe::builtin("ideal").expect("built-in ideal airframe");
        let model = IdealModel::new(
            &af,
            IdealCondition {
                airspeed_mps: 170.0,
                theta_rad: 0.05,
                phi_rad: 0.0,
                altitude_m: 1000.0,
                density_kgm3: isa(1000.0).density_kgm3,
                thrust_n: 10_000.0,
            },
        );
        let start = IdealState {
            alpha_rad: 0.05,
            ..IdealState::default()
        };
        let (mut plain, mut near) = (start, start);
        let mut refs = FlowSinCosRefs::new(&near);
        let mut cl_near = af.aero.packed.cl_interval(near.alpha_rad);
        let dt_s = 1e-4;
        let (mut alpha_lo, mut alpha_hi) = (start.alpha_rad, start.alpha_rad);
        for k in 0..20_000 {
            let t = k as f64 * dt_s;
            let u = [
                gains[0] * (5.0 * t).sin(),
                gains[1] * (3.0 * t).cos(),
                gains[2] * (4.0 * t).sin(),
            ];
            let angles = refs.angles_updating(&near);
            let cl = af.aero.packed.cl_updating(&mut cl_near, near.alpha_rad);
            near = model.rk4_step_near(&af, &near, &angles, cl, &u, dt_s, &refs, &cl_near);
            plain = model.rk4_step(&af, &plain, &u, dt_s);
            alpha_lo = alpha_lo.min(plain.alpha_rad);
            alpha_hi = alpha_hi.max(plain.alpha_rad);
        }
        assert!(
            (alpha_hi - alpha_lo).to_degrees() > 3.0,
            "α swept {:.2}°..{:.2}°",
            alpha_lo.to_degrees(),
            alpha_hi.to_degrees()
        );
        for (name, a, b) in [
            ("p_s", plain.p_s_radps, near.p_s_radps),
            ("alpha", plain.alpha_rad, near.alpha_rad),
            ("q_s", plain.q_s_radps, near.q_s_radps),
            ("beta", plain.beta_rad, near.beta_rad),
            ("r_s", plain.r_s_radps, near.r_s_radps),
        ] {
            assert!((a - b).abs() <= ROUND_OFF_TOL, "{name}: {a} vs {b}");
        }
    }
}
