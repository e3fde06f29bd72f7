//! The seam between the vehicle and a control law ([`ControlLaw`]).
//!
//! A law sees one sensor sample ([`Measurements`]), the model evaluated at
//! it once ([`LawInput`]) and the [`Setpoint`]; it answers with a
//! [`LawCommand`] — u = ω̇_s, which the shared allocation stage turns into
//! surface deflections, or the surfaces themselves — and fills its named
//! telemetry signals. The names are a fixed list the law publishes once
//! ([`ControlLaw::signals`]); run.csv, the controller-state message, the
//! plots and the criteria look them up by name.
//!
//! A step is two calls: [`ControlLaw::compute`] evaluates the command
//! without advancing the law's state, and [`ControlLaw::commit`] advances
//! it once the shell has checked that the command is usable, so a refused
//! step leaves the law where it was.

use nalgebra::Vector3;

use crate::allocation::SurfaceEffect;
use crate::model::{AeroCoefficients, ControllerModel, FlightCondition};
use crate::{Measurements, Setpoint};

/// The most signals a law may publish (the output keeps them in a fixed
/// array, so that an output is a plain copyable value).
pub const MAX_SIGNALS: usize = 32;

/// Where a law reads its gains: the parameter table, by name.
pub trait ParamSource {
    /// The value of parameter `name` (the table's default where none was
    /// set), `None` for a name the table does not have.
    fn param(&self, name: &str) -> Option<f64>;
}

/// Why a law cannot be built or retuned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LawError {
    #[error("unknown control law {0:?} (known: {1})")]
    UnknownName(String, String),
    #[error("unknown control law code {0} (known: {1})")]
    UnknownCode(f64, String),
    #[error("control law {law}: parameter {name} is not in the parameter table")]
    MissingParam {
        law: &'static str,
        name: &'static str,
    },
    #[error("control law {law}: {why}")]
    BadGains { law: &'static str, why: String },
}

/// A parameter the law cannot do without.
///
/// # Errors
/// [`LawError::MissingParam`] when the table lacks `name`.
pub fn required(
    p: &dyn ParamSource,
    law: &'static str,
    name: &'static str,
) -> Result<f64, LawError> {
    p.param(name).ok_or(LawError::MissingParam { law, name })
}

/// What a law sees at one sample, beyond the setpoint: the sensor sample
/// and the controller's model evaluated there (once per step, shared with
/// the allocation).
#[derive(Debug, Clone, Copy)]
pub struct LawInput<'a> {
    pub measurements: &'a Measurements,
    pub model: &'a ControllerModel,
    pub condition: &'a FlightCondition,
    pub coefficients: &'a AeroCoefficients,
    /// [p_s, q_s, r_s] from the gyros
    pub omega_stab_radps: Vector3<f64>,
}

/// What a law commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LawCommand {
    /// u = ω̇_s (rad/s², after the law's own limits) for the shared
    /// allocation stage, which needs α̇ for the rotation of the stability
    /// axes (the law's estimate of it).
    StabAccel {
        u_radps2: [f64; 3],
        /// which of u1..u3 the law limited
        saturated: [bool; 3],
        alpha_dot_radps: f64,
    },
    /// Surface deflections (rad) directly; the shell clamps them.
    Surfaces { surfaces_rad: [f64; 3] },
}

/// What became of a [`LawCommand::StabAccel`] command: the surfaces the
/// shell commands for it (clamped to their limits) and the model's means to
/// say what ω̇_s any surface positions produce at this sample.
#[derive(Debug, Clone, Copy)]
pub struct Applied<'a> {
    /// elevator, aileron, rudder as commanded (rad, within the limits)
    pub surfaces_rad: [f64; 3],
    /// whether the allocation clamped one of them
    pub surfaces_clamped: bool,
    /// ω̇_s from surface positions, by the controller's model
    pub effect: &'a SurfaceEffect,
    /// the model (its surface limits and actuators)
    pub model: &'a ControllerModel,
}

/// A control law behind the vehicle.
pub trait ControlLaw: Send {
    /// The name the registry knows it by ([`crate::laws::LAWS`]).
    fn name(&self) -> &'static str;

    /// The names of the signals [`Self::compute`] fills, in its order
    /// (units in the names, as run.csv's columns).
    fn signals(&self) -> &'static [&'static str];

    /// New gains between two steps; states are kept.
    ///
    /// # Errors
    /// A parameter the law needs is not in the table.
    fn set_params(&mut self, params: &dyn ParamSource) -> Result<(), LawError>;

    /// Start the law's states at the measurement, so that engaging causes
    /// no jump.
    fn reset(&mut self, m: &Measurements);

    /// This sample's command, and its signals written into `signals` (as
    /// many as [`Self::signals`] names); the law's state is not advanced.
    fn compute(&mut self, x: &LawInput, sp: &Setpoint, signals: &mut [f64]) -> LawCommand;

    /// What the surfaces make of the last [`Self::compute`]'s
    /// [`LawCommand::StabAccel`] (told before [`Self::commit`], not for a
    /// refused step): a law whose state follows its input (an observer)
    /// advances with this rather than with what it asked for.
    fn applied(&mut self, _applied: &Applied<'_>) {}

    /// Advance the law's state past the sample of the last
    /// [`Self::compute`], whose command is the one applied.
    fn commit(&mut self, sp: &Setpoint);
}

impl<L: ControlLaw + ?Sized> ControlLaw for Box<L> {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn signals(&self) -> &'static [&'static str] {
        (**self).signals()
    }
    fn set_params(&mut self, params: &dyn ParamSource) -> Result<(), LawError> {
        (**self).set_params(params)
    }
    fn reset(&mut self, m: &Measurements) {
        (**self).reset(m);
    }
    #[inline]
    fn compute(&mut self, x: &LawInput, sp: &Setpoint, signals: &mut [f64]) -> LawCommand {
        (**self).compute(x, sp, signals)
    }
    #[inline]
    fn applied(&mut self, applied: &Applied<'_>) {
        (**self).applied(applied);
    }
    #[inline]
    fn commit(&mut self, sp: &Setpoint) {
        (**self).commit(sp);
    }
}
