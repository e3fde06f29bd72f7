//! backstep: an observer-backstepping inner-loop autopilot.
pub mod autopilot;
pub mod campaign;
pub use backstep_control as control;
pub mod fly;
pub mod link;
pub mod params;
