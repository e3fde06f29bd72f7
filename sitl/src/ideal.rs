//! The seed's reduced model (DESIGN.md §2, eqs. 5–9), `kind = "ideal"`:
//!
//!   ṗ_s = u1,  α̇ = q_s + f_α,  q̇_s = u2,  β̇ = −r_s + f_β,  ṙ_s = u3
//!   f_α = −p_s tan β + (−L(α) − F_T sin α + m g1) / (m V_T cos β)
//!   f_β = (Y(β) − F_T cos α sin β + m g2) / (m V_T)
//!   g1 = g (cos α cos θ cos φ + sin α sin θ)
//!   g2 = g (cos β cos θ sin φ + sin β cos α sin θ − sin α sin β cos θ cos φ)
//!
//! with L = q̄ S C_L(α) (the airframe's table), Y = q̄ S C_Y_β β, and V_T, θ, φ, h, F_T
//! frozen at the trim condition.

use crate::aero::body_force_coefficients;
use crate::state::{quaternion, AircraftState, EffectorPositions};
use backstep_airframe::{trig, Airframe};
use nalgebra::{UnitQuaternion, Vector3};

/// The five states of the reduced model (also its derivative, per second).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IdealState {
    pub p_s_radps: f64,
    pub alpha_rad: f64,
    pub q_s_radps: f64,
    pub beta_rad: f64,
    pub r_s_radps: f64,
}

impl IdealState {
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
        let (s, c) = trig::sin_cos(self.alpha_rad);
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

/// What the state alone determines (not the input u): f_α, f_β, C_L(α), and the sines and
/// cosines of α and β they were computed with.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IdealFlow {
    pub f_alpha_radps: f64,
    pub f_beta_radps: f64,
    pub cl: f64,
    pub sin_alpha: f64,
    pub cos_alpha: f64,
    pub sin_beta: f64,
    pub cos_beta: f64,
}

/// The reduced model with its constants folded.
#[derive(Debug, Clone, PartialEq)]
pub struct IdealModel {
    pub condition: IdealCondition,
    mass_kg: f64,
    /// q̄ S, the force per unit coefficient.
    qbar_s_n: f64,
    cy_beta_per_rad: f64,
    /// g / V_T, F_T / (m V_T), q̄ S / (m V_T) and the frozen attitude's sines and cosines.
    g_over_v: f64,
    thrust_over_mv: f64,
    qbar_s_over_mv: f64,
    sin_theta: f64,
    cos_theta: f64,
    sin_phi: f64,
    cos_phi: f64,
}

impl IdealModel {
    pub fn new(af: &Airframe, condition: IdealCondition) -> IdealModel {
        let m = af.mass.mass_kg;
        let v = condition.airspeed_mps;
        let qbar_s_n = 0.5 * condition.density_kgm3 * v * v * af.geometry.s_ref_m2;
        let (sin_theta, cos_theta) = trig::sin_cos(condition.theta_rad);
        let (sin_phi, cos_phi) = trig::sin_cos(condition.phi_rad);
        IdealModel {
            condition,
            mass_kg: m,
            qbar_s_n,
            cy_beta_per_rad: af.ideal.map_or(0.0, |i| i.cy_beta_per_rad),
            g_over_v: af.mass.g_mps2 / v,
            thrust_over_mv: condition.thrust_n / (m * v),
            qbar_s_over_mv: qbar_s_n / (m * v),
            sin_theta,
            cos_theta,
            sin_phi,
            cos_phi,
        }
    }

    /// f_α and f_β of eqs. 5–9 at `s` (the module docs).
    pub fn flow(&self, af: &Airframe, s: &IdealState) -> IdealFlow {
        let (sa, ca) = trig::sin_cos(s.alpha_rad);
        let (sb, cb) = trig::sin_cos(s.beta_rad);
        let cl = af.aero.cl(s.alpha_rad);
        let (st, ct, sp, cp) = (self.sin_theta, self.cos_theta, self.sin_phi, self.cos_phi);
        let g1_over_v = self.g_over_v * (ca * ct * cp + sa * st);
        let g2_over_v = self.g_over_v * (cb * ct * sp + sb * ca * st - sa * sb * ct * cp);
        IdealFlow {
            f_alpha_radps: (-s.p_s_radps * sb
                - self.qbar_s_over_mv * cl
                - self.thrust_over_mv * sa
                + g1_over_v)
                / cb,
            f_beta_radps: self.qbar_s_over_mv * self.cy_beta_per_rad * s.beta_rad
                - self.thrust_over_mv * ca * sb
                + g2_over_v,
            cl,
            sin_alpha: sa,
            cos_alpha: ca,
            sin_beta: sb,
            cos_beta: cb,
        }
    }

    /// The state derivative at `s` (whose flow is `flow`) under u = ω̇_s.
    pub fn derivative(s: &IdealState, flow: &IdealFlow, u: &[f64; 3]) -> IdealState {
        IdealState {
            p_s_radps: u[0],
            alpha_rad: s.q_s_radps + flow.f_alpha_radps,
            q_s_radps: u[1],
            beta_rad: -s.r_s_radps + flow.f_beta_radps,
            r_s_radps: u[2],
        }
    }

    /// One RK4 step with u held over the step, from `s` whose flow `flow` is known.
    pub fn rk4_step(
        &self,
        af: &Airframe,
        s: &IdealState,
        flow: &IdealFlow,
        u: &[f64; 3],
        dt_s: f64,
    ) -> IdealState {
        let stage = |x: &IdealState| IdealModel::derivative(x, &self.flow(af, x), u);
        let k1 = IdealModel::derivative(s, flow, u);
        let k2 = stage(&s.plus(&k1, 0.5 * dt_s));
        let k3 = stage(&s.plus(&k2, 0.5 * dt_s));
        let k4 = stage(&s.plus(&k3, dt_s));
        let sum = k1.plus(&k2, 2.0).plus(&k3, 2.0).plus(&k4, 1.0);
        s.plus(&sum, dt_s / 6.0)
    }

    /// What an accelerometer at the c.g. reads: lift, side force and thrust (the reduced
    /// model has no drag).
    pub fn specific_force_body_mps2(&self, s: &IdealState, flow: &IdealFlow) -> Vector3<f64> {
        let (cx, cz) = body_force_coefficients(flow.cl, 0.0, flow.sin_alpha, flow.cos_alpha);
        let cy = self.cy_beta_per_rad * s.beta_rad;
        Vector3::new(
            cx * self.qbar_s_n + self.condition.thrust_n,
            cy * self.qbar_s_n,
            cz * self.qbar_s_n,
        ) / self.mass_kg
    }
}

/// The reduced model the plant steps: its state, the flow at that state, and the frozen
/// attitude.
#[derive(Debug, Clone, PartialEq)]
pub struct Ideal {
    pub model: IdealModel,
    pub state: IdealState,
    /// The flow at `state`: the next step's first RK4 stage and the accelerometer's.
    pub flow_now: IdealFlow,
    pub attitude: UnitQuaternion<f64>,
    pub euler_rad: (f64, f64, f64),
}

impl Ideal {
    pub fn new(af: &Airframe, condition: IdealCondition, state: IdealState) -> Ideal {
        let model = IdealModel::new(af, condition);
        let q = trig::quaternion_of_euler(condition.phi_rad, condition.theta_rad, 0.0);
        let attitude = UnitQuaternion::new_unchecked(quaternion(q));
        Ideal {
            flow_now: model.flow(af, &state),
            model,
            state,
            attitude,
            euler_rad: trig::euler_of(q),
        }
    }

    pub fn set_state(&mut self, af: &Airframe, state: IdealState) {
        self.state = state;
        self.flow_now = self.model.flow(af, &state);
    }

    /// One physics step under u = ω̇_s (a non-finite component counts as 0, so a NaN
    /// input cannot poison the state).
    pub fn step(&mut self, af: &Airframe, u: &[f64; 3], dt_s: f64) {
        let u = u.map(|v| if v.is_finite() { v } else { 0.0 });
        let next = self
            .model
            .rk4_step(af, &self.state, &self.flow_now, &u, dt_s);
        self.set_state(af, next);
    }

    /// The reduced model seen as an aircraft at `time_s`: velocity from (V_T, α, β) with
    /// the air mass, rates from stability axes, a straight track at V_T, the frozen
    /// attitude, no effectors, the trim thrust.
    pub fn truth(&self, wind_ned_mps: Vector3<f64>, time_s: f64) -> AircraftState {
        let c = &self.model.condition;
        let f = &self.flow_now;
        let s = &self.state;
        let v_air = Vector3::new(
            f.cos_alpha * f.cos_beta,
            f.sin_beta,
            f.sin_alpha * f.cos_beta,
        ) * c.airspeed_mps;
        let (sa, ca) = (f.sin_alpha, f.cos_alpha);
        AircraftState {
            position_ned_m: Vector3::new(c.airspeed_mps * time_s, 0.0, -c.altitude_m)
                + wind_ned_mps * time_s,
            velocity_body_mps: v_air + self.attitude.inverse_transform_vector(&wind_ned_mps),
            attitude: self.attitude,
            omega_body_radps: Vector3::new(
                s.p_s_radps * ca - s.r_s_radps * sa,
                s.q_s_radps,
                s.p_s_radps * sa + s.r_s_radps * ca,
            ),
            effectors: EffectorPositions::default(),
            thrust_n: c.thrust_n,
            wind_ned_mps,
            disturbance: Default::default(),
        }
    }

    pub fn specific_force_body_mps2(&self) -> Vector3<f64> {
        self.model
            .specific_force_body_mps2(&self.state, &self.flow_now)
    }

    /// The state derivative at the current state with u = 0 (to check trim).
    pub fn state_derivative(&self) -> Vec<(&'static str, f64)> {
        let d = IdealModel::derivative(&self.state, &self.flow_now, &[0.0; 3]);
        vec![
            ("p_s_dot", d.p_s_radps),
            ("alpha_dot", d.alpha_rad),
            ("q_s_dot", d.q_s_radps),
            ("beta_dot", d.beta_rad),
            ("r_s_dot", d.r_s_radps),
        ]
    }
}
