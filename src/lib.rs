//! backstep: an observer-backstepping inner-loop autopilot.
pub mod params;
