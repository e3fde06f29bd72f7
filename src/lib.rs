//! backstep: an observer-backstepping inner-loop autopilot.
pub mod autopilot;
pub mod control;
pub mod link;
pub mod params;
