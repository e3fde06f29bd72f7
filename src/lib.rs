//! backstep: an observer-backstepping inner-loop autopilot.
pub mod control;
pub mod fly;
pub mod params;
