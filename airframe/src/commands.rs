//! The effector commands the autopilot sends and the plant takes: the one command
//! struct of the project (the in-process plant, the HIL link and the logs carry it).

/// What the autopilot sends each step (normalised surfaces, throttle 0..1).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorCommands {
    /// −1..1 → [`crate::ActuatorSpec::norm_to_rad`] of the elevator.
    pub elevator_norm: f64,
    pub aileron_norm: f64,
    pub rudder_norm: f64,
    /// 0..1 of `engine.max_thrust_n`.
    pub throttle: f64,
    /// [u1, u2, u3] = ω̇_s (rad/s²), used by the ideal model only.
    pub omega_dot_stab_radps2: [f64; 3],
}
