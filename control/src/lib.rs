//! `backstep-control`: the pure control core — the controller's model of
//! the airframe and its trim, the control laws behind one seam
//! ([`ControlLaw`]), the observer, the prefilter, frames and allocation. No
//! I/O, no clock, no threads, no simulator: time enters only as the loop
//! rate among a law's gains, and every input is an argument of
//! [`Controller::step`].
//!
//! Data flow of one step (DESIGN.md §2):
//!
//! ```text
//! Measurements, Setpoint ─► model at the sample (q̄, sines, coefficients)
//!     ─► ControlLaw ─► u = ω̇_s ─► ω̇_body ─► moment ─► Allocator ─► δe, δa, δr
//!                 └──► named signals (run.csv, telemetry, plots, criteria)
//! ```

// unit tests may take the platform's trigonometry as an independent
// reference (clippy.toml keeps it out of the code they test)
#![cfg_attr(test, allow(clippy::disallowed_methods))]

pub mod actuator;
pub mod air;
pub mod allocation;
pub mod backstepping;
pub mod controller;
pub mod frames;
pub mod from_airframe;
pub mod law;
pub mod laws;
pub mod model;
pub mod monitor;
pub mod observer;
pub mod reference;
pub mod reversion;
pub mod trim;
pub mod zoh;

pub use allocation::{Allocator, ControlEffectiveness, DirectInverse, Inertia};
pub use backstepping::{channel_law, roll_rate_law, ChannelGains, ChannelInput, ChannelLawOutput};
pub use controller::{ControlOutput, Controller};
pub use from_airframe::ModelError;
pub use law::{Applied, ControlLaw, LawCommand, LawError, LawInput, ParamSource, MAX_SIGNALS};
pub use laws::observer_backstepping::{ControlGains, ObserverBackstepping};
pub use laws::{LawSpec, LAWS};
pub use model::{
    AeroCoefficients, ControllerModel, EngineModel, FlightCondition, FlightData, ModelScales,
    SinCos, SurfaceLimits,
};
pub use observer::{Disturbance, Observer, ObserverGains};
pub use reference::{Prefilter, PrefilterGains, Reference};
pub use trim::{ModelTrim, TrimCondition, TrimError};

/// What the sensors say at one sample (SI units, body axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurements {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    /// gyros [p, q, r]
    pub omega_body_radps: [f64; 3],
    pub roll_rad: f64,
    pub pitch_rad: f64,
    /// true airspeed
    pub airspeed_mps: f64,
    pub altitude_m: f64,
    /// the autopilot's estimate of the thrust
    pub thrust_n: f64,
}

impl Measurements {
    pub(crate) fn first_invalid(&self) -> Option<&'static str> {
        const NAMES: [&str; 10] = [
            "alpha", "beta", "p", "q", "r", "roll", "pitch", "airspeed", "altitude", "thrust",
        ];
        let values = [
            self.alpha_rad,
            self.beta_rad,
            self.omega_body_radps[0],
            self.omega_body_radps[1],
            self.omega_body_radps[2],
            self.roll_rad,
            self.pitch_rad,
            self.airspeed_mps,
            self.altitude_m,
            self.thrust_n,
        ];
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Some(NAMES[i]);
        }
        if self.airspeed_mps < MIN_AIRSPEED_MPS {
            return Some("airspeed below the model's range");
        }
        if self.beta_rad.abs() > MAX_BETA_RAD {
            return Some("beta beyond the model's range");
        }
        None
    }
}

/// Below this the 1/V_T in f_α, f_β is meaningless for a fighter in flight.
pub const MIN_AIRSPEED_MPS: f64 = 20.0;
/// f_α has 1/cos β: keep well away from ±90°.
pub const MAX_BETA_RAD: f64 = 1.2;

/// The commanded α, β and p_s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoint {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub ps_radps: f64,
}

impl Setpoint {
    pub(crate) fn first_invalid(&self) -> Option<&'static str> {
        let finite =
            self.alpha_rad.is_finite() && self.beta_rad.is_finite() && self.ps_radps.is_finite();
        (!finite).then_some("setpoint not finite")
    }
}

/// Whether this step's output is fresh or the last good command held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlStatus {
    Ok,
    /// Non-finite or out-of-model input (or output): the last good command
    /// is held and the controller's state is not advanced. The text says
    /// which input (or "non-finite result").
    HeldLastGood(&'static str),
}
