//! The autopilot: the vehicle logic around the control law (modes,
//! failsafes, autothrottle), the control thread that runs it on simulated
//! time, its telemetry, and the start-up of `sitl`, `autopilot` and `plant`.
pub mod auto;
pub mod autothrottle;
pub mod cli;
pub mod plant_adapter;
pub mod runner;
pub mod session;
pub mod telemetry;
pub mod vehicle;
