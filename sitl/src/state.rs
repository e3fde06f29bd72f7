//! The typed true state of the aircraft (what `Plant::truth()` returns).

use nalgebra::{UnitQuaternion, Vector3};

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
    /// The (constant) wind the air-relative helpers subtract.
    pub wind_ned_mps: Vector3<f64>,
}

impl AircraftState {
    /// Air-relative velocity in body axes (ground velocity minus wind).
    pub fn air_velocity_body_mps(&self) -> Vector3<f64> {
        self.velocity_body_mps - self.attitude.inverse_transform_vector(&self.wind_ned_mps)
    }
    /// True airspeed V_T.
    pub fn airspeed_mps(&self) -> f64 {
        self.air_velocity_body_mps().norm()
    }
    /// α = atan2(w, u) of the air-relative velocity.
    pub fn alpha_rad(&self) -> f64 {
        let v = self.air_velocity_body_mps();
        v.z.atan2(v.x)
    }
    /// β = asin(v / V_T) of the air-relative velocity.
    pub fn beta_rad(&self) -> f64 {
        let v = self.air_velocity_body_mps();
        let vt = v.norm();
        if vt > 0.0 {
            (v.y / vt).clamp(-1.0, 1.0).asin()
        } else {
            0.0
        }
    }
    pub fn altitude_m(&self) -> f64 {
        -self.position_ned_m.z
    }
    /// (roll φ, pitch θ, yaw ψ), ZYX Euler angles.
    pub fn euler_rad(&self) -> (f64, f64, f64) {
        self.attitude.euler_angles()
    }
    pub fn velocity_ned_mps(&self) -> Vector3<f64> {
        self.attitude.transform_vector(&self.velocity_body_mps)
    }
    /// Stability-axis rates (p_s, q_s, r_s): p_s = p cos α + r sin α, r_s = −p sin α + r cos α.
    pub fn omega_stab_radps(&self) -> Vector3<f64> {
        let (s, c) = self.alpha_rad().sin_cos();
        let w = &self.omega_body_radps;
        Vector3::new(w.x * c + w.z * s, w.y, -w.x * s + w.z * c)
    }
}
