//! `backstep-sitl`: the flight-dynamics plant every flight, test and benchmark of
//! backstep flies against (DESIGN.md §3).
//!
//! Data flow of one [`Plant::step`] (6-DOF airframe):
//!
//! ```text
//! ActuatorCommands (normalised) ─► computer delay ─► limits ─► rate limit ─► lag 1/(τs+1) ─┐
//!                     throttle ─► engine lag ─────────────────────────────────────────────┤
//!                                                                                          ▼
//!                  turbulence, gust (air-relative v, ω)
//!                        ▼
//!        ISA ρ(h) ─► aero build-up (tables at α) ─► forces & moments ─► 6-DOF rigid body (RK4)
//!                                                                                          │
//!  SensorReadings ◄─ faults ◄─ bias + seeded noise ◄─ ADMIRE sensor dynamics ◄─ truth ◄───┘
//! ```
//!
//! Files by concern: [`six_dof`] (rigid body, forces, the 6-DOF model), [`ideal`] (the
//! seed's reduced model), [`aero`] (the one aerodynamic build-up), [`turbulence`]
//! (Dryden turbulence and 1 − cos gusts), [`actuators`],
//! [`sensors`], [`options`], [`state`], [`trim`], and [`plant`] (the [`Plant`] front that
//! steps either model behind one API). The airframe file types, the ISA and the table
//! interpolation come from the shared crate `backstep-airframe`, re-exported here.
//!
//! Units: SI, angles in rad, except `_deg`-suffixed fields at the human edges (airframe
//! files, noise options). Frames: NED navigation (flat earth), body x forward, y right,
//! z down; attitude quaternion body → NED.

// unit tests may take the platform's trigonometry as an independent
// reference (clippy.toml keeps it out of the code they test)
#![cfg_attr(test, allow(clippy::disallowed_methods))]

pub mod actuators;
pub mod aero;
pub mod ideal;
pub mod options;
pub mod plant;
pub mod sensors;
pub mod six_dof;
pub mod state;
pub mod trim;
pub mod turbulence;

pub use aero::{coefficients, AeroCoefficients, AeroInput};
/// The shared crate's airframe module (file types and validation), as `backstep_sitl::airframe`.
pub use backstep_airframe::airframe;
pub use backstep_airframe::{
    isa, speed_of_sound_mps, ActuatorCommands, ActuatorSpec, Airframe, AirframeError, AirframeKind,
    Atmosphere,
};
pub use ideal::IdealState;
pub use options::{
    apply_sim_option, sim_option_value, AirframeVariation, FaultKind, FaultSpec, GustAxis,
    GustSpec, NoiseOptions, PlantOptions, SensorChannel, SimOptionError, SimOptionSpec,
    SimParamSet, TurbulenceLevel, TurbulenceSpec, SIM_OPTIONS,
};
pub use plant::{Plant, PlantError, SensorReadings, StateDerivative};
pub use six_dof::PhysicsSwitches;
pub use state::{AirData, AirDisturbance, AircraftState, EffectorPositions};
pub use trim::{trim, TrimCondition, TrimError, TrimPoint};
