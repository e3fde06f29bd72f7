//! backstep: an observer-backstepping inner-loop autopilot.
// unit tests may take the platform's trigonometry as an independent
// reference (clippy.toml keeps it out of the code they test)
#![cfg_attr(test, allow(clippy::disallowed_methods))]

pub mod autopilot;
pub mod campaign;
pub use backstep_control as control;
pub mod fly;
pub mod link;
pub mod params;
