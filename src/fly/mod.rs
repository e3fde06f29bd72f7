//! `backstep fly`: scripted maneuvers flown in-process in lockstep, judged by
//! their own pass criteria, leaving a CSV, a summary, a telemetry log and
//! plots (DESIGN.md §6).
//!
//! ```text
//! script.toml ─► script::parse ─► Script ─► runner::fly ─► Flight (trace, records)
//!                                   │          │ plant.sensors → driver → plant.step × N
//!                                   │          ▼
//!                                   └─► criteria::evaluate ─► report (table, summary.json)
//!                                                  output: run.csv, plots, .tlog
//! ```
//!
//! Memory follows what is asked for: the criteria's trace keeps, every
//! control step, only the signals the script's criteria read; the full
//! 55-column record of every step is kept only when run.csv is written
//! (10 s at 10 kHz is 44 MB of records), otherwise an evenly thinned set of
//! a few thousand feeds the plots.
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
