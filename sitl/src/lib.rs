//! `backstep-sitl`: the flight-dynamics plant every flight, test and benchmark of
//! backstep flies against (DESIGN.md §3).
//!
//! Data flow of one [`Plant::step`] (6-DOF airframe):
//!
//! ```text
//! ActuatorCommands (normalised) ─► computer delay ─► limits ─► rate limit ─► lag 1/(τs+1) ─┐
//!                     throttle ─► engine lag ─────────────────────────────────────────────┤
//!                                                                                          ▼
//!        ISA ρ(h), a(h) ─► aero tables (α) ─► forces & moments ─► 6-DOF rigid body (RK4)
//!                                                                                          │
//!  SensorReadings ◄─ faults ◄─ bias + seeded noise ◄─ ADMIRE sensor dynamics ◄─ truth ◄───┘
//! ```
//!
//! Units: SI, angles in rad, except `_deg`-suffixed fields at the human edges (airframe
//! files, noise options). Frames: NED navigation (flat earth), body x forward, y right,
//! z down; attitude quaternion body → NED.
//!
//! The ideal airframe (`kind = "ideal"`) replaces all of that by the seed's reduced
//! model ([`ideal`]) behind the same API.

pub mod actuators;
pub mod aero;
pub mod airframe;
pub mod atmosphere;
pub mod ideal;
pub mod options;
pub mod plant;
pub mod rigid_body;
pub mod sensors;
pub mod state;
pub mod table;
pub mod trig;
pub mod trim;

pub use actuators::ActuatorCommands;
pub use aero::{coefficients, AeroCoefficients, AeroInput};
pub use airframe::{ActuatorSpec, Airframe, AirframeError, AirframeKind};
pub use atmosphere::{isa, Atmosphere};
pub use ideal::IdealState;
pub use options::{
    apply_sim_option, sim_option_value, FaultKind, FaultSpec, NoiseOptions, PlantOptions,
    SensorChannel, SimOptionError, SimOptionSpec, SimParamSet, SIM_OPTIONS,
};
pub use plant::{Plant, PlantError, SensorReadings, StateDerivative};
pub use rigid_body::PhysicsSwitches;
pub use state::{AircraftState, EffectorPositions};
pub use trig::SinCosRef;
pub use trim::{trim, TrimCondition, TrimError, TrimPoint};
