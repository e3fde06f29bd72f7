//! `backstep fly`: scripted maneuvers flown in-process in lockstep, judged by
//! their own pass criteria, leaving a CSV, a summary, a telemetry log and
//! plots (DESIGN.md §6).
//!
//! ```text
//! script.toml ─► script::parse ─► Script ─► runner::fly ─► Flight (records, trace)
//!                                   │          │ plant.sensors → driver → plant.step × N
//!                                   │          ▼
//!                                   └─► criteria::evaluate ─► report (table, summary.json)
//!                                                  output: run.csv, plots, .tlog
//! ```
//!
//! Pure parts: [`script`], [`timeline`], [`criteria`]. The runner owns the
//! lockstep loop; [`cli`] owns files, progress and the exit code.

pub mod autopilot_driver;
pub mod cli;
pub mod criteria;
pub mod plot;
pub mod record;
pub mod report;
pub mod runner;
pub mod script;
pub mod timeline;

pub use script::{Expect, Script};
