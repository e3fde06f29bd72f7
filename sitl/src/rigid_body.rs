//! 6-DOF rigid-body equations (flat earth, full inertia tensor with Ixz) and the
//! forces acting on the GAM airframe: gravity, aerodynamics, thrust along body x.
//!
//! Body axes about the c.g.:
//!   v̇ = F/m − ω × v + Rᵀ g,   ω̇ = I⁻¹ (M − ω × I ω),   q̇ = ½ q ⊗ (0, ω),   ṗ_ned = R v.
//! The α̇ and β̇ aerodynamic terms make the force depend on the velocity derivative; the
//! dependence is linear, so it is solved in closed form instead of being neglected
//! (the short-period root depends on C_mα̇, gam_m05.toml [trim.short_period]).

use crate::aero::{body_force_coefficients_sin_cos, quasi_steady, AeroInput};
use crate::airframe::Airframe;
use crate::atmosphere::{density_gradient_kgm4, isa};
use crate::state::EffectorPositions;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Below this airspeed the aerodynamic model (which divides by V) is switched off.
const MIN_AERO_AIRSPEED_MPS: f64 = 1.0;

/// Which forces act — the verification tests switch aerodynamics and thrust off to check
/// the rigid body's conservation laws. All on in normal use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhysicsSwitches {
    pub aerodynamics: bool,
    pub thrust: bool,
    pub gravity: bool,
}

impl Default for PhysicsSwitches {
    fn default() -> Self {
        PhysicsSwitches {
            aerodynamics: true,
            thrust: true,
            gravity: true,
        }
    }
}

/// The integrated rigid-body state (quaternion kept raw inside RK4, normalised after).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    pub position_ned_m: Vector3<f64>,
    pub velocity_body_mps: Vector3<f64>,
    pub attitude: Quaternion<f64>,
    pub omega_body_radps: Vector3<f64>,
}

/// Time derivative of a [`BodyState`], plus the by-products sensors and tests use.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyDerivative {
    pub position_ned_mps: Vector3<f64>,
    pub velocity_body_mps2: Vector3<f64>,
    pub attitude_per_s: Quaternion<f64>,
    pub omega_body_radps2: Vector3<f64>,
    pub alphadot_radps: f64,
    pub betadot_radps: f64,
    /// Air data of the state (V_T, α = atan2(w, u), β = asin(v / V_T), air-relative),
    /// by-products the air-data sensors read instead of recomputing them.
    pub airspeed_mps: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    /// Non-gravitational acceleration (what an accelerometer at the c.g. reads).
    pub specific_force_body_mps2: Vector3<f64>,
}

impl BodyState {
    #[inline]
    fn plus(&self, d: &BodyDerivative, h: f64) -> BodyState {
        BodyState {
            position_ned_m: self.position_ned_m + d.position_ned_mps * h,
            velocity_body_mps: self.velocity_body_mps + d.velocity_body_mps2 * h,
            attitude: self.attitude + d.attitude_per_s * h,
            omega_body_radps: self.omega_body_radps + d.omega_body_radps2 * h,
        }
    }
}

/// Air density near one altitude, ρ(h) ≈ ρ0 + (dρ/dh)(h − h0): exact at h0 and
/// second-order accurate over the ~0.2 m an aircraft climbs in one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalDensity {
    pub altitude_m: f64,
    pub density_kgm3: f64,
    pub gradient_kgm4: f64,
}

impl LocalDensity {
    /// The ISA around `altitude_m`.
    pub fn isa_at(altitude_m: f64) -> LocalDensity {
        let a = isa(altitude_m);
        LocalDensity {
            altitude_m,
            density_kgm3: a.density_kgm3,
            gradient_kgm4: density_gradient_kgm4(&a, altitude_m),
        }
    }

    #[inline]
    pub fn density_kgm3(&self, altitude_m: f64) -> f64 {
        self.density_kgm3 + self.gradient_kgm4 * (altitude_m - self.altitude_m)
    }
}

/// What drives the rigid body during one RK4 stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceInputs {
    pub effectors: EffectorPositions,
    pub thrust_n: f64,
    pub wind_ned_mps: Vector3<f64>,
    pub air: LocalDensity,
}

/// Constants of the rigid body precomputed from the airframe.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBody {
    pub inertia_kgm2: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    mass_kg: f64,
    g_mps2: f64,
    /// c.g. relative to the ARP (body axes).
    cg_from_arp_m: Vector3<f64>,
    /// Thrust-line z relative to the c.g.
    thrust_z_from_cg_m: f64,
    pub switches: PhysicsSwitches,
}

impl RigidBody {
    pub fn new(af: &Airframe) -> RigidBody {
        let m = &af.mass;
        let inertia = m.inertia_tensor_kgm2();
        // Validated positive definite by the airframe loader, so the inverse exists.
        let inertia_inv = inertia.try_inverse().unwrap_or_else(Matrix3::zeros);
        RigidBody {
            inertia_kgm2: inertia,
            inertia_inv,
            mass_kg: m.mass_kg,
            g_mps2: m.g_mps2,
            cg_from_arp_m: Vector3::new(af.geometry.x_cg_m, 0.0, af.geometry.z_cg_m),
            thrust_z_from_cg_m: af.engine.thrust_line_z_m - af.geometry.z_cg_m,
            switches: PhysicsSwitches::default(),
        }
    }

    /// The state derivative (6-DOF equations above).
    pub fn derivative(&self, af: &Airframe, s: &BodyState, inp: &ForceInputs) -> BodyDerivative {
        let rot = UnitQuaternion::new_unchecked(s.attitude).to_rotation_matrix();
        let rot = rot.matrix();
        let vel = s.velocity_body_mps;
        let omega = s.omega_body_radps;
        let gravity_body = if self.switches.gravity {
            rot.transpose() * Vector3::new(0.0, 0.0, self.g_mps2)
        } else {
            Vector3::zeros()
        };
        let mut force_n = Vector3::zeros();
        let mut moment_nm = Vector3::zeros();
        if self.switches.thrust {
            force_n.x += inp.thrust_n;
            moment_nm.y += self.thrust_z_from_cg_m * inp.thrust_n;
        }
        let mut vdot = gravity_body - omega.cross(&vel) + force_n / self.mass_kg;
        let mut alphadot = 0.0;
        let mut betadot = 0.0;

        let wind_body = rot.transpose() * inp.wind_ned_mps;
        let v_air = vel - wind_body;
        let vt = v_air.norm();
        let (u, v, w) = (v_air.x, v_air.y, v_air.z);
        let alpha = w.atan2(u);
        let beta = if vt > 0.0 {
            (v / vt).clamp(-1.0, 1.0).asin()
        } else {
            0.0
        };
        if self.switches.aerodynamics && vt > MIN_AERO_AIRSPEED_MPS {
            let g = &af.geometry;
            let uw2 = u * u + w * w;
            let uw = uw2.sqrt();
            // sin α and cos α straight from the velocity: two fewer transcendental calls
            // per RK4 stage than sin_cos(atan2(w, u)), equal to round-off.
            let (sa, ca) = (w / uw, u / uw);
            let rho = inp.air.density_kgm3(-s.position_ned_m.z);
            let qbar_s = 0.5 * rho * vt * vt * g.s_ref_m2;
            let half_b_over_v = g.b_ref_m / (2.0 * vt);
            let half_c_over_v = g.c_ref_m / (2.0 * vt);
            let e = &inp.effectors;
            let input = AeroInput {
                alpha_rad: alpha,
                beta_rad: beta,
                p_hat: omega.x * half_b_over_v,
                q_hat: omega.y * half_c_over_v,
                r_hat: omega.z * half_b_over_v,
                alphadot_hat: 0.0,
                betadot_hat: 0.0,
                elevator_rad: e.elevator_rad,
                aileron_rad: e.aileron_rad,
                rudder_rad: e.rudder_rad,
            };
            let (c, uns) = quasi_steady(af, &input);
            let (cx, cz) = body_force_coefficients_sin_cos(c.cl, c.cd, sa, ca);
            let f_qs = Vector3::new(cx, c.cy, cz) * qbar_s;
            vdot += f_qs / self.mass_kg;

            // Acceleration per unit α̇ (lift acts at −z of the wind axes) and per unit β̇.
            let a_ad = Vector3::new(sa, 0.0, -ca)
                * (qbar_s / self.mass_kg * half_c_over_v * uns.cl_alphadot);
            let a_bd = Vector3::new(0.0, 1.0, 0.0)
                * (qbar_s / self.mass_kg * half_b_over_v * uns.cy_betadot);
            // Air-relative acceleration (constant NED wind seen from rotating axes).
            let b0 = vdot + omega.cross(&wind_body);
            let g_alpha = Vector3::new(-w, 0.0, u) / uw2;
            let g_beta = (Vector3::new(0.0, vt * vt, 0.0) - v_air * v) / (vt * vt * uw);
            alphadot = g_alpha.dot(&b0) / (1.0 - g_alpha.dot(&a_ad));
            betadot = (g_beta.dot(&b0) + g_beta.dot(&a_ad) * alphadot) / (1.0 - g_beta.dot(&a_bd));
            let a_unsteady = a_ad * alphadot + a_bd * betadot;
            vdot += a_unsteady;

            let ad_hat = alphadot * half_c_over_v;
            let bd_hat = betadot * half_b_over_v;
            let m_arp = Vector3::new(
                g.b_ref_m * (c.cl_roll + uns.cl_roll_betadot * bd_hat),
                g.c_ref_m * (c.cm + uns.cm_alphadot * ad_hat),
                g.b_ref_m * (c.cn + uns.cn_betadot * bd_hat),
            ) * qbar_s;
            let f_aero = f_qs + a_unsteady * self.mass_kg;
            // Transfer from the ARP to the c.g.: M_cg = M_arp + (r_arp − r_cg) × F.
            moment_nm += m_arp - self.cg_from_arp_m.cross(&f_aero);
            force_n += f_aero;
        }

        let omega_dot = self.inertia_inv * (moment_nm - omega.cross(&(self.inertia_kgm2 * omega)));
        let attitude_per_s = s.attitude * Quaternion::new(0.0, omega.x, omega.y, omega.z) * 0.5;
        BodyDerivative {
            position_ned_mps: rot * vel,
            velocity_body_mps2: vdot,
            attitude_per_s,
            omega_body_radps2: omega_dot,
            alphadot_radps: alphadot,
            betadot_radps: betadot,
            airspeed_mps: vt,
            alpha_rad: alpha,
            beta_rad: beta,
            specific_force_body_mps2: force_n / self.mass_kg,
        }
    }

    /// One classical RK4 step of `dt_s`; `inputs` are the forcing at t, t + dt/2, t + dt.
    /// The quaternion is renormalised after the step.
    pub fn rk4_step(
        &self,
        af: &Airframe,
        s: &BodyState,
        inputs: &[ForceInputs; 3],
        dt_s: f64,
    ) -> BodyState {
        let k1 = self.derivative(af, s, &inputs[0]);
        self.rk4_step_from(af, s, &k1, inputs, dt_s)
    }

    /// [`RigidBody::rk4_step`] with the first stage `k1 = derivative(s, inputs[0])` already
    /// known: the plant evaluates it at the end of the previous step (where the sensors
    /// need it for the accelerometer), so each step costs three new evaluations, not four.
    pub fn rk4_step_from(
        &self,
        af: &Airframe,
        s: &BodyState,
        k1: &BodyDerivative,
        inputs: &[ForceInputs; 3],
        dt_s: f64,
    ) -> BodyState {
        let k2 = self.derivative(af, &s.plus(k1, 0.5 * dt_s), &inputs[1]);
        let k3 = self.derivative(af, &s.plus(&k2, 0.5 * dt_s), &inputs[1]);
        let k4 = self.derivative(af, &s.plus(&k3, dt_s), &inputs[2]);
        let sixth = dt_s / 6.0;
        let q = s.attitude
            + (k1.attitude_per_s
                + k2.attitude_per_s * 2.0
                + k3.attitude_per_s * 2.0
                + k4.attitude_per_s)
                * sixth;
        BodyState {
            position_ned_m: s.position_ned_m
                + (k1.position_ned_mps
                    + 2.0 * k2.position_ned_mps
                    + 2.0 * k3.position_ned_mps
                    + k4.position_ned_mps)
                    * sixth,
            velocity_body_mps: s.velocity_body_mps
                + (k1.velocity_body_mps2
                    + 2.0 * k2.velocity_body_mps2
                    + 2.0 * k3.velocity_body_mps2
                    + k4.velocity_body_mps2)
                    * sixth,
            attitude: q.normalize(),
            omega_body_radps: s.omega_body_radps
                + (k1.omega_body_radps2
                    + 2.0 * k2.omega_body_radps2
                    + 2.0 * k3.omega_body_radps2
                    + k4.omega_body_radps2)
                    * sixth,
        }
    }
}
