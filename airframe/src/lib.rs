//! `backstep-airframe`: the data the controller and the plant both read, and nothing
//! else — airframe files (mass, geometry, engine, actuators, sensor dynamics,
//! aerodynamic tables) with their validation, the ISA atmosphere, and the project's one
//! table interpolation and trigonometry. It knows no equations of motion and no control law.
//!
//! Units: SI, angles in rad, except `_deg`-suffixed fields at the human edge (the
//! airframe files). Frames: body x forward, y right, z down.

pub mod airframe;
pub mod atmosphere;
pub mod commands;
pub mod condition;
pub mod table;
pub mod trig;

pub use airframe::{
    ActuatorSpec, Actuators, AeroTables, Airframe, AirframeError, AirframeKind, EngineSpec,
    Geometry, IdealSpec, LateralAt, LateralTables, LongitudinalAt, LongitudinalTables,
    MassProperties, SensorSpecs, TransferFunction,
};
pub use atmosphere::{density_gradient_kgm4, isa, speed_of_sound_mps, Atmosphere};
pub use commands::ActuatorCommands;
pub use condition::TrimCondition;
pub use table::{hermite, hermite_between, interp, lerp, Grid, GridPoint, TableError};
