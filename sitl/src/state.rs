//! The typed true state of the aircraft (what `Plant::truth()` returns) and the air data
//! derived from a velocity.

use backstep_airframe::trig;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Actual surface positions (rad), after delay, limits and actuator lag.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EffectorPositions {
    /// All four elevons together, + = trailing edge down.
    pub elevator_rad: f64,
    /// Differential elevons, + = left elevons down / right up.
    pub aileron_rad: f64,
    /// + = trailing edge left.
    pub rudder_rad: f64,
}

impl EffectorPositions {
    pub fn as_array(&self) -> [f64; 3] {
        [self.elevator_rad, self.aileron_rad, self.rudder_rad]
    }
}

/// Airspeed and flow angles of an air-relative velocity (u, v, w) in body axes:
/// V_T = |v|, α = atan2(w, u), β = asin(v / V_T); sin α and cos α come from the velocity
/// itself (w and u over √(u² + w²)), not from trigonometry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AirData {
    pub airspeed_mps: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub sin_alpha: f64,
    pub cos_alpha: f64,
}

impl AirData {
    #[inline]
    pub fn of(air_velocity_body_mps: &Vector3<f64>) -> AirData {
        let (u, v, w) = (
            air_velocity_body_mps.x,
            air_velocity_body_mps.y,
            air_velocity_body_mps.z,
        );
        let uw = (u * u + w * w).sqrt();
        let airspeed_mps = air_velocity_body_mps.norm();
        let (sin_alpha, cos_alpha) = if uw > 0.0 {
            (w / uw, u / uw)
        } else {
            (0.0, 1.0)
        };
        AirData {
            airspeed_mps,
            alpha_rad: trig::atan2(w, u),
            beta_rad: if airspeed_mps > 0.0 {
                trig::asin((v / airspeed_mps).clamp(-1.0, 1.0))
            } else {
                0.0
            },
            sin_alpha,
            cos_alpha,
        }
    }
}

/// The air's motion relative to the mean wind at the c.g., as the aerodynamics sees it
/// (turbulence and gusts, `turbulence.rs`): a velocity in body axes, subtracted from
/// the aircraft's air-relative velocity, and angular rates subtracted from the body
/// rates in the aerodynamic rate terms. Zero in still or constant wind.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AirDisturbance {
    pub velocity_body_mps: Vector3<f64>,
    pub omega_body_radps: Vector3<f64>,
}

impl AirDisturbance {
    /// The mean of two disturbances (the middle of a physics step).
    pub fn midway(&self, other: &AirDisturbance) -> AirDisturbance {
        AirDisturbance {
            velocity_body_mps: (self.velocity_body_mps + other.velocity_body_mps) * 0.5,
            omega_body_radps: (self.omega_body_radps + other.omega_body_radps) * 0.5,
        }
    }
}

/// The nalgebra quaternion of a body-to-NED quaternion [w, x, y, z] (the
/// order of [`trig`]'s conversions and of MAVLink).
pub(crate) fn quaternion([w, x, y, z]: [f64; 4]) -> Quaternion<f64> {
    Quaternion::new(w, x, y, z)
}

/// ZYX Euler angles (roll φ, pitch θ, yaw ψ) of a body-to-NED nalgebra
/// quaternion ([`trig::euler_of`] on its [w, x, y, z]).
pub(crate) fn euler_of(q: &Quaternion<f64>) -> (f64, f64, f64) {
    trig::euler_of([q.w, q.i, q.j, q.k])
}

/// True state. Flat earth, NED navigation frame, body axes x forward, y right, z down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AircraftState {
    /// c.g. position, NED (altitude = −down).
    pub position_ned_m: Vector3<f64>,
    /// Inertial (ground-relative) c.g. velocity in body axes.
    pub velocity_body_mps: Vector3<f64>,
    /// Attitude, rotation body → NED.
    pub attitude: UnitQuaternion<f64>,
    /// Body angular rate (p, q, r).
    pub omega_body_radps: Vector3<f64>,
    pub effectors: EffectorPositions,
    /// Engine thrust along body x (after the engine lag).
    pub thrust_n: f64,
    /// The (constant) wind the air-relative accessors subtract.
    pub wind_ned_mps: Vector3<f64>,
    /// Turbulence and gusts on top of the wind, also subtracted.
    pub disturbance: AirDisturbance,
}

impl AircraftState {
    /// At the origin, at rest, level, in the wind `wind_ned_mps`.
    pub fn at_rest(wind_ned_mps: Vector3<f64>) -> AircraftState {
        AircraftState {
            position_ned_m: Vector3::zeros(),
            velocity_body_mps: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            omega_body_radps: Vector3::zeros(),
            effectors: EffectorPositions::default(),
            thrust_n: 0.0,
            wind_ned_mps,
            disturbance: AirDisturbance::default(),
        }
    }

    /// Air-relative velocity in body axes (ground velocity minus wind, turbulence and gusts).
    pub fn air_velocity_body_mps(&self) -> Vector3<f64> {
        self.velocity_body_mps
            - self.attitude.inverse_transform_vector(&self.wind_ned_mps)
            - self.disturbance.velocity_body_mps
    }
    pub fn air_data(&self) -> AirData {
        AirData::of(&self.air_velocity_body_mps())
    }
    /// True airspeed V_T.
    pub fn airspeed_mps(&self) -> f64 {
        self.air_velocity_body_mps().norm()
    }
    /// α = atan2(w, u) of the air-relative velocity.
    pub fn alpha_rad(&self) -> f64 {
        self.air_data().alpha_rad
    }
    /// β = asin(v / V_T) of the air-relative velocity.
    pub fn beta_rad(&self) -> f64 {
        self.air_data().beta_rad
    }
    pub fn altitude_m(&self) -> f64 {
        -self.position_ned_m.z
    }
    /// (roll φ, pitch θ, yaw ψ), ZYX Euler angles.
    pub fn euler_rad(&self) -> (f64, f64, f64) {
        euler_of(&self.attitude)
    }
    pub fn velocity_ned_mps(&self) -> Vector3<f64> {
        self.attitude.transform_vector(&self.velocity_body_mps)
    }
    /// Stability-axis rates (p_s, q_s, r_s): p_s = p cos α + r sin α, r_s = −p sin α + r cos α.
    pub fn omega_stab_radps(&self) -> Vector3<f64> {
        let a = self.air_data();
        let (s, c) = (a.sin_alpha, a.cos_alpha);
        let w = &self.omega_body_radps;
        Vector3::new(w.x * c + w.z * s, w.y, -w.x * s + w.z * c)
    }
}
