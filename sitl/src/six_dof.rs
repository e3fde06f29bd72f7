//! The 6-DOF airframe: rigid-body equations (flat earth, full inertia tensor with Ixz),
//! the forces acting on it (gravity, aerodynamics, thrust along body x), and the model
//! the plant steps — body state, surface actuators, engine and computer delay.
//!
//! Body axes about the c.g.:
//!   v̇ = F/m − ω × v + Rᵀ g,   ω̇ = I⁻¹ (M − ω × I ω),   q̇ = ½ q ⊗ (0, ω),   ṗ_ned = R v.
//! The α̇ and β̇ aerodynamic terms make the force depend on the velocity derivative; the
//! dependence is linear, so it is solved in closed form instead of being neglected
//! (the short-period root depends on C_mα̇, gam_m05.toml [trim.short_period]).

use crate::actuators::{DelayLine, Engine, SurfaceActuator};
use crate::aero::{body_force_coefficients, AeroInput, TablesAt};
use crate::state::{euler_of, AirData, AirDisturbance, AircraftState, EffectorPositions};
use crate::trim::TrimPoint;
use backstep_airframe::{density_gradient_kgm4, isa, ActuatorCommands, Airframe};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use std::ops::{Add, Mul};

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

/// Time derivative of a [`BodyState`], with the by-products the sensors and tests read.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyDerivative {
    pub position_ned_mps: Vector3<f64>,
    pub velocity_body_mps2: Vector3<f64>,
    pub attitude_per_s: Quaternion<f64>,
    pub omega_body_radps2: Vector3<f64>,
    /// Air data of the state (air-relative).
    pub air: AirData,
    pub alphadot_radps: f64,
    pub betadot_radps: f64,
    /// Non-gravitational acceleration (what an accelerometer at the c.g. reads).
    pub specific_force_body_mps2: Vector3<f64>,
}

impl BodyState {
    fn plus(&self, d: &BodyDerivative, h: f64) -> BodyState {
        BodyState {
            position_ned_m: self.position_ned_m + d.position_ned_mps * h,
            velocity_body_mps: self.velocity_body_mps + d.velocity_body_mps2 * h,
            attitude: self.attitude + d.attitude_per_s * h,
            omega_body_radps: self.omega_body_radps + d.omega_body_radps2 * h,
        }
    }
}

/// k1 + 2 k2 + 2 k3 + k4, RK4's weighted sum of stage derivatives.
fn rk4_sum<T: Copy + Add<Output = T> + Mul<f64, Output = T>>(k: [T; 4]) -> T {
    k[0] + k[1] * 2.0 + k[2] * 2.0 + k[3]
}

/// Air density near one altitude, ρ(h) ≈ ρ0 + (dρ/dh)(h − h0): exact at h0 and
/// second-order accurate over the ~0.2 m an aircraft climbs in one physics step, so the
/// ISA is evaluated once per step, not at every RK4 stage.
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

    pub fn density_kgm3(&self, altitude_m: f64) -> f64 {
        self.density_kgm3 + self.gradient_kgm4 * (altitude_m - self.altitude_m)
    }
}

/// What drives the rigid body during one RK4 stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forcing<'a> {
    pub effectors: EffectorPositions,
    pub thrust_n: f64,
    pub wind_ned_mps: Vector3<f64>,
    /// Turbulence and gusts on top of the wind; `None` when off (costs a branch).
    pub disturbance: Option<&'a AirDisturbance>,
    pub air: LocalDensity,
}

/// Constants of the rigid body, from the airframe.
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

    /// The state derivative (the equations in the module docs).
    pub fn derivative(&self, af: &Airframe, s: &BodyState, f: &Forcing) -> BodyDerivative {
        let rotation = UnitQuaternion::new_unchecked(s.attitude).to_rotation_matrix();
        let r = rotation.matrix();
        let (v, omega) = (s.velocity_body_mps, s.omega_body_radps);
        let wind_body = r.tr_mul(&f.wind_ned_mps);
        let mut v_air = v - wind_body;
        if let Some(d) = f.disturbance {
            v_air -= d.velocity_body_mps;
        }
        let air = AirData::of(&v_air);
        let m = self.mass_kg;

        // Gravity Rᵀ (0, 0, g) and the transport term − ω × v.
        let gravity_body = if self.switches.gravity {
            r.row(2).transpose() * self.g_mps2
        } else {
            Vector3::zeros()
        };
        let kinematic = gravity_body - omega.cross(&v);

        let thrust_n = if self.switches.thrust {
            f.thrust_n
        } else {
            0.0
        };
        let mut specific_force = Vector3::new(thrust_n / m, 0.0, 0.0);
        let mut moment = Vector3::new(0.0, self.thrust_z_from_cg_m * thrust_n, 0.0);
        let (mut alphadot, mut betadot) = (0.0, 0.0);

        if self.switches.aerodynamics && air.airspeed_mps > MIN_AERO_AIRSPEED_MPS {
            let g = &af.geometry;
            let vt = air.airspeed_mps;
            let half_b_over_v = g.b_ref_m / (2.0 * vt);
            let half_c_over_v = g.c_ref_m / (2.0 * vt);
            let e = &f.effectors;
            // The rate terms see the rates relative to the air, ω − ω_g.
            let omega_air = match f.disturbance {
                Some(d) => omega - d.omega_body_radps,
                None => omega,
            };
            let mut input = AeroInput {
                alpha_rad: air.alpha_rad,
                beta_rad: air.beta_rad,
                p_hat: omega_air.x * half_b_over_v,
                q_hat: omega_air.y * half_c_over_v,
                r_hat: omega_air.z * half_b_over_v,
                alphadot_hat: 0.0,
                betadot_hat: 0.0,
                elevator_rad: e.elevator_rad,
                aileron_rad: e.aileron_rad,
                rudder_rad: e.rudder_rad,
            };
            let tables = TablesAt::new(af, air.alpha_rad);
            let qbar_s = 0.5 * f.air.density_kgm3(-s.position_ned_m.z) * vt * vt * g.s_ref_m2;
            let (sa, ca) = (air.sin_alpha, air.cos_alpha);
            let acceleration = |cl: f64, cd: f64, cy: f64| {
                let (cx, cz) = body_force_coefficients(cl, cd, sa, ca);
                Vector3::new(cx, cy, cz) * (qbar_s / m)
            };

            // α̇ and β̇ from the air-relative acceleration without their own terms
            // (constant NED wind seen from rotating axes: + ω × w_body). The
            // disturbance's own rate of change is left out: its gradient along the
            // airframe enters as ω_g (MIL-F-8785C), and the derivative of a Dryden
            // velocity holds white noise that would make α̇ depend on the step. With
            // ∂α/∂v_air = (−w, 0, u)/(u² + w²), ∂β/∂v_air = (−u v, u² + w², −w v)/(V² √(u² + w²))
            // and the accelerations per unit α̇ and β̇ along (sin α, 0, −cos α) and e_y,
            // the two linear equations decouple.
            let quasi_steady = tables.coefficients(&input);
            let b0 = kinematic
                + specific_force
                + acceleration(quasi_steady.cl, quasi_steady.cd, quasi_steady.cy)
                + omega.cross(&wind_body);
            let k_alphadot = qbar_s / m * half_c_over_v * tables.longitudinal.cl_alphadot;
            let k_betadot = qbar_s / m * half_b_over_v * tables.lateral.cy_betadot;
            let (u, vy, w) = (v_air.x, v_air.y, v_air.z);
            let uw2 = u * u + w * w;
            let uw = uw2.sqrt();
            alphadot = (u * b0.z - w * b0.x) / (uw * (uw + k_alphadot));
            betadot = (uw2 * b0.y - vy * (u * b0.x + w * b0.z)) / (uw * (vt * vt - uw * k_betadot));
            input.alphadot_hat = alphadot * half_c_over_v;
            input.betadot_hat = betadot * half_b_over_v;

            let c = tables.coefficients(&input);
            let aero = acceleration(c.cl, c.cd, c.cy);
            specific_force += aero;
            // Moments about the ARP, moved to the c.g.: M_cg = M_arp + (r_arp − r_cg) × F.
            let moment_arp =
                Vector3::new(g.b_ref_m * c.cl_roll, g.c_ref_m * c.cm, g.b_ref_m * c.cn) * qbar_s;
            moment += moment_arp - self.cg_from_arp_m.cross(&(aero * m));
        }

        let angular_momentum = self.inertia_kgm2 * omega;
        BodyDerivative {
            position_ned_mps: r * v,
            velocity_body_mps2: kinematic + specific_force,
            attitude_per_s: s.attitude * Quaternion::from_imag(omega) * 0.5,
            omega_body_radps2: self.inertia_inv * (moment - omega.cross(&angular_momentum)),
            air,
            alphadot_radps: alphadot,
            betadot_radps: betadot,
            specific_force_body_mps2: specific_force,
        }
    }

    /// One classical RK4 step of `dt_s` from `s`, whose derivative `k1` (with the forcing
    /// at the step's start) is known; `mid` and `end` are the forcing at t + dt/2 and t + dt.
    /// The quaternion is renormalised after the step.
    #[allow(clippy::too_many_arguments)]
    pub fn rk4_step(
        &self,
        af: &Airframe,
        s: &BodyState,
        k1: &BodyDerivative,
        mid: &Forcing<'_>,
        end: &Forcing<'_>,
        dt_s: f64,
    ) -> BodyState {
        let k2 = self.derivative(af, &s.plus(k1, 0.5 * dt_s), mid);
        let k3 = self.derivative(af, &s.plus(&k2, 0.5 * dt_s), mid);
        let k4 = self.derivative(af, &s.plus(&k3, dt_s), end);
        let k = [k1, &k2, &k3, &k4];
        let h = dt_s / 6.0;
        BodyState {
            position_ned_m: s.position_ned_m + rk4_sum(k.map(|k| k.position_ned_mps)) * h,
            velocity_body_mps: s.velocity_body_mps + rk4_sum(k.map(|k| k.velocity_body_mps2)) * h,
            attitude: (s.attitude + rk4_sum(k.map(|k| k.attitude_per_s)) * h).normalize(),
            omega_body_radps: s.omega_body_radps + rk4_sum(k.map(|k| k.omega_body_radps2)) * h,
        }
    }
}

/// The 6-DOF model the plant steps: the body, its surfaces, engine and computer delay.
#[derive(Debug, Clone, PartialEq)]
pub struct SixDof {
    pub body: RigidBody,
    pub state: BodyState,
    pub elevator: SurfaceActuator,
    pub aileron: SurfaceActuator,
    pub rudder: SurfaceActuator,
    pub engine: Engine,
    pub delay: DelayLine,
    /// The ISA linearised around the current altitude.
    air_now: LocalDensity,
    /// Turbulence and gusts now; `None` when off.
    pub disturbance: Option<AirDisturbance>,
    /// The derivative at the current state, effectors, thrust and wind: the next step's
    /// first RK4 stage, the accelerometer's reading and the truth's air data.
    pub derivative_now: BodyDerivative,
    /// The current attitude's (roll, pitch, yaw).
    pub euler_rad: (f64, f64, f64),
}

impl SixDof {
    /// At rest on the trim point `trim`, moving with the air mass `wind_ned_mps`.
    pub fn new(
        af: &Airframe,
        trim: &TrimPoint,
        delay_steps: usize,
        dt_s: f64,
        wind_ned_mps: Vector3<f64>,
    ) -> SixDof {
        let (a, c) = (&af.actuators, &trim.commands);
        let mut state = trim.body_state();
        let attitude = UnitQuaternion::new_unchecked(state.attitude);
        // Trim is air-relative; the aircraft moves with the air mass on top.
        state.velocity_body_mps += attitude.inverse_transform_vector(&wind_ned_mps);
        let surface = |spec: backstep_airframe::ActuatorSpec, norm: f64| {
            SurfaceActuator::new(spec, spec.norm_to_rad(norm), dt_s)
        };
        let mut model = SixDof {
            body: RigidBody::new(af),
            state,
            elevator: surface(a.elevator, c.elevator_norm),
            aileron: surface(a.aileron, c.aileron_norm),
            rudder: surface(a.rudder, c.rudder_norm),
            engine: Engine::new(af.engine, c.throttle * af.engine.max_thrust_n, dt_s),
            delay: DelayLine::new(delay_steps, *c),
            air_now: LocalDensity::isa_at(trim.altitude_m),
            disturbance: None,
            derivative_now: BodyDerivative::default(),
            euler_rad: (0.0, 0.0, 0.0),
        };
        model.refresh(af, wind_ned_mps);
        model
    }

    pub fn effectors(&self) -> EffectorPositions {
        EffectorPositions {
            elevator_rad: self.elevator.position_rad,
            aileron_rad: self.aileron.position_rad,
            rudder_rad: self.rudder.position_rad,
        }
    }

    /// Re-evaluates what depends on the current state (`air_now`, `derivative_now`, the
    /// Euler angles); whatever changes the state, effectors, thrust or wind calls it.
    pub fn refresh(&mut self, af: &Airframe, wind_ned_mps: Vector3<f64>) {
        self.air_now = LocalDensity::isa_at(-self.state.position_ned_m.z);
        let forcing = Forcing {
            effectors: self.effectors(),
            thrust_n: self.engine.thrust_n,
            wind_ned_mps,
            disturbance: self.disturbance.as_ref(),
            air: self.air_now,
        };
        self.derivative_now = self.body.derivative(af, &self.state, &forcing);
        self.euler_rad = euler_of(&self.state.attitude);
    }

    /// One physics step with `cmd` arriving at its start; the disturbance goes from
    /// `self.disturbance` to `disturbance_end` linearly over the step (`None`: off).
    pub fn step(
        &mut self,
        af: &Airframe,
        cmd: &ActuatorCommands,
        wind_ned_mps: Vector3<f64>,
        disturbance_end: Option<AirDisturbance>,
        dt_s: f64,
    ) {
        let applied = self.delay.push(*cmd);
        let (elevator_mid, elevator_end) = self.elevator.step_normalised(applied.elevator_norm);
        let (aileron_mid, aileron_end) = self.aileron.step_normalised(applied.aileron_norm);
        let (rudder_mid, rudder_end) = self.rudder.step_normalised(applied.rudder_norm);
        let (thrust_mid, thrust_end) = self.engine.step(applied.throttle);
        let disturbance_mid =
            disturbance_end.map(|end| self.disturbance.unwrap_or_default().midway(&end));
        let forcing = |elevator_rad, aileron_rad, rudder_rad, thrust_n, disturbance| Forcing {
            effectors: EffectorPositions {
                elevator_rad,
                aileron_rad,
                rudder_rad,
            },
            thrust_n,
            wind_ned_mps,
            disturbance,
            air: self.air_now,
        };
        self.state = self.body.rk4_step(
            af,
            &self.state,
            &self.derivative_now,
            &forcing(
                elevator_mid,
                aileron_mid,
                rudder_mid,
                thrust_mid,
                disturbance_mid.as_ref(),
            ),
            &forcing(
                elevator_end,
                aileron_end,
                rudder_end,
                thrust_end,
                disturbance_end.as_ref(),
            ),
            dt_s,
        );
        self.disturbance = disturbance_end;
        self.refresh(af, wind_ned_mps);
    }

    /// The truth in the wind `wind_ned_mps`.
    pub fn truth(&self, wind_ned_mps: Vector3<f64>) -> AircraftState {
        AircraftState {
            position_ned_m: self.state.position_ned_m,
            velocity_body_mps: self.state.velocity_body_mps,
            attitude: UnitQuaternion::new_unchecked(self.state.attitude),
            omega_body_radps: self.state.omega_body_radps,
            effectors: self.effectors(),
            thrust_n: self.engine.thrust_n,
            wind_ned_mps,
            disturbance: self.disturbance.unwrap_or_default(),
        }
    }

    pub fn set_dt(&mut self, dt_s: f64) {
        for a in [&mut self.elevator, &mut self.aileron, &mut self.rudder] {
            a.set_dt(dt_s);
        }
        self.engine.set_dt(dt_s);
    }

    /// Every state derivative now, named: the rigid body's, the surfaces' lag and rate
    /// limiter, and the engine's, with the next command out of the delay line.
    pub fn state_derivative(&self, af: &Airframe, dt_s: f64) -> Vec<(&'static str, f64)> {
        let d = &self.derivative_now;
        let mut c = vec![
            // Position moves at flight speed; only its vertical rate vanishes at level trim.
            ("altitude_rate_mps", -d.position_ned_mps.z),
            ("u_dot", d.velocity_body_mps2.x),
            ("v_dot", d.velocity_body_mps2.y),
            ("w_dot", d.velocity_body_mps2.z),
            ("p_dot", d.omega_body_radps2.x),
            ("q_dot", d.omega_body_radps2.y),
            ("r_dot", d.omega_body_radps2.z),
            ("qw_dot", d.attitude_per_s.w),
            ("qx_dot", d.attitude_per_s.i),
            ("qy_dot", d.attitude_per_s.j),
            ("qz_dot", d.attitude_per_s.k),
        ];
        let next = self.delay.pending().next().copied().unwrap_or_default();
        let a = &af.actuators;
        for (name_lag, name_limiter, actuator, target) in [
            (
                "elevator_rate",
                "elevator_rate_limiter",
                &self.elevator,
                a.elevator.norm_to_rad(next.elevator_norm),
            ),
            (
                "aileron_rate",
                "aileron_rate_limiter",
                &self.aileron,
                a.aileron.norm_to_rad(next.aileron_norm),
            ),
            (
                "rudder_rate",
                "rudder_rate_limiter",
                &self.rudder,
                a.rudder.norm_to_rad(next.rudder_norm),
            ),
        ] {
            c.push((name_lag, actuator.rate_radps()));
            c.push((name_limiter, (target - actuator.rate_limited_rad) / dt_s));
        }
        c.push((
            "thrust_rate",
            (self.engine.commanded_thrust_n(next.throttle) - self.engine.thrust_n)
                / af.engine.tau_s,
        ));
        c
    }
}
