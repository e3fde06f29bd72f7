//! The shell every law runs in: it checks the inputs, evaluates the
//! controller's model at the sample once, asks the [`ControlLaw`] for its
//! command, turns u = ω̇_s into surface deflections through the shared
//! stage (ω̇_body, required moment, [`Allocator`]) and holds the last good
//! output when an input or a result is unusable.

use nalgebra::Vector3;

use crate::air::AirDensity;
use crate::allocation::{Allocator, DirectInverse, Inertia, SurfaceEffect};
use crate::frames;
use crate::law::{Applied, ControlLaw, LawCommand, LawInput, MAX_SIGNALS};
use crate::model::{ControllerModel, FlightCondition, FlightData, ModelScales, SinCos};
use crate::{ControlStatus, Measurements, Setpoint, MAX_BETA_RAD, MIN_AIRSPEED_MPS};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// u = ω̇_s = [u1, u2, u3] after the law's limits (rad/s²; zero for a
    /// law that commands the surfaces)
    pub u_stab_radps2: [f64; 3],
    /// elevator, aileron, rudder (rad, within limits)
    pub surfaces_rad: [f64; 3],
    /// the same, normalised to −1..1
    pub surfaces_norm: [f64; 3],
    /// which of u1..u3 hit its limit
    pub u_saturated: [bool; 3],
    pub surfaces_clamped: bool,
    pub status: ControlStatus,
    /// [p_s, q_s, r_s]: this sample's gyro rates in stability axes
    /// (rad/s), resolved once for the law, the allocation and whoever
    /// records the step; the sample's own on a held step too (non-finite
    /// where the sample's α or rates are)
    pub omega_stab_radps: [f64; 3],
    /// the law's signals, in the order of its names (the first
    /// `signals().len()` entries; on a held step, the last good step's)
    pub signals: [f64; MAX_SIGNALS],
}

impl Default for ControlOutput {
    fn default() -> Self {
        Self::neutral()
    }
}

impl ControlOutput {
    /// No command, nothing saturated, status Ok, signals zero.
    pub fn neutral() -> Self {
        Self {
            u_stab_radps2: [0.0; 3],
            surfaces_rad: [0.0; 3],
            surfaces_norm: [0.0; 3],
            u_saturated: [false; 3],
            surfaces_clamped: false,
            status: ControlStatus::Ok,
            omega_stab_radps: [0.0; 3],
            signals: [0.0; MAX_SIGNALS],
        }
    }

    /// Whether every command and every signal is finite (the surfaces are
    /// clamped, but a 0/0 in the normalisation is not).
    #[inline]
    fn all_finite(&self, n_signals: usize) -> bool {
        [
            &self.u_stab_radps2[..],
            &self.surfaces_rad,
            &self.surfaces_norm,
            &self.signals[..n_signals],
        ]
        .iter()
        .all(|values| values.iter().all(|v| v.is_finite()))
    }
}

/// A control law in its shell, with the controller's model and allocator.
#[derive(Debug, Clone)]
pub struct Controller<L: ControlLaw, A: Allocator = DirectInverse> {
    law: L,
    allocator: A,
    base_model: ControllerModel,
    scales: ModelScales,
    model: ControllerModel,
    /// `model`'s inertia tensor as the allocation multiplies by it
    inertia: Inertia,
    /// the ISA density near the measured altitude
    air: AirDensity,
    /// this step's output and the last good one: `outputs[good]` is the
    /// last good command, a step is computed into the other slot and
    /// becomes the good one when it checks out
    outputs: [ControlOutput; 2],
    good: usize,
    /// the slot of the output the last step returned
    last: usize,
}

impl<L: ControlLaw> Controller<L> {
    /// `law` on `model`, allocating by the direct inverse.
    ///
    /// # Panics
    /// If the law publishes more than [`MAX_SIGNALS`] signals.
    pub fn new(model: ControllerModel, law: L) -> Self {
        Self::with_allocator(model, law, DirectInverse)
    }
}

impl<L: ControlLaw, A: Allocator> Controller<L, A> {
    /// `law` on `model`, allocating with `allocator`.
    ///
    /// # Panics
    /// If the law publishes more than [`MAX_SIGNALS`] signals.
    pub fn with_allocator(model: ControllerModel, law: L, allocator: A) -> Self {
        assert!(
            law.signals().len() <= MAX_SIGNALS,
            "law {} publishes {} signals, more than {MAX_SIGNALS}",
            law.name(),
            law.signals().len()
        );
        Self {
            law,
            allocator,
            inertia: Inertia::new(&model.inertia_kgm2),
            air: AirDensity::default(),
            model: model.clone(),
            base_model: model,
            scales: ModelScales::default(),
            outputs: [ControlOutput::neutral(); 2],
            good: 0,
            last: 0,
        }
    }

    pub fn law(&self) -> &L {
        &self.law
    }

    pub fn law_mut(&mut self) -> &mut L {
        &mut self.law
    }

    /// The model the law and the allocation use (scaled).
    pub fn model(&self) -> &ControllerModel {
        &self.model
    }

    /// The law's signal names.
    pub fn signal_names(&self) -> &'static [&'static str] {
        self.law.signals()
    }

    /// Index of the law's signal `name` in [`ControlOutput::signals`].
    pub fn signal_index(&self, name: &str) -> Option<usize> {
        self.law.signals().iter().position(|s| *s == name)
    }

    /// The last step's value of the law's signal `name`.
    pub fn signal(&self, name: &str) -> Option<f64> {
        self.signal_index(name).map(|i| self.output().signals[i])
    }

    /// New mismatch scales (MDL_*) on the model between two steps.
    pub fn set_model_scales(&mut self, scales: &ModelScales) {
        if *scales != self.scales {
            self.scales = *scales;
            self.model = self.base_model.scaled(scales);
            self.inertia = Inertia::new(&self.model.inertia_kgm2);
        }
    }

    /// Start the law at the measurement (bumpless engagement).
    pub fn reset(&mut self, m: &Measurements) {
        self.law.reset(m);
    }

    /// One control step. Never returns a non-finite command: a bad input (or
    /// a bad result) holds the last good command and leaves the law's state
    /// as it was.
    pub fn step(&mut self, m: &Measurements, sp: &Setpoint) -> &ControlOutput {
        let sample = Sample::of(m);
        if let Some(reason) = first_invalid(m, sp) {
            return self.hold(reason, &sample);
        }
        let next = 1 - self.good;
        self.compute(m, sp, &sample, next);
        if !self.outputs[next].all_finite(self.law.signals().len()) {
            return self.hold("non-finite result", &sample);
        }
        self.law.commit(sp);
        self.good = next;
        self.last = next;
        &self.outputs[next]
    }

    /// The output the last step returned (before the first step, the
    /// neutral output).
    pub fn output(&self) -> &ControlOutput {
        &self.outputs[self.last]
    }

    /// The last good output, held, with why (and this sample's rates).
    fn hold(&mut self, reason: &'static str, sample: &Sample) -> &ControlOutput {
        let next = 1 - self.good;
        self.outputs[next] = self.outputs[self.good];
        self.outputs[next].status = ControlStatus::HeldLastGood(reason);
        self.outputs[next].omega_stab_radps = sample.omega_stab.into();
        self.last = next;
        &self.outputs[next]
    }

    /// The command for this sample, written into `outputs[slot]`; the law
    /// is not advanced here.
    #[inline]
    fn compute(&mut self, m: &Measurements, sp: &Setpoint, sample: &Sample, slot: usize) {
        let rho = self.air.at(m.altitude_m);
        let Sample {
            alpha,
            omega_body,
            omega_stab,
        } = *sample;
        let fc = FlightCondition {
            data: FlightData {
                alpha_rad: m.alpha_rad,
                beta_rad: m.beta_rad,
                ps_radps: omega_stab.x,
                airspeed_mps: m.airspeed_mps,
                roll_rad: m.roll_rad,
                pitch_rad: m.pitch_rad,
                thrust_n: m.thrust_n,
                qbar_pa: 0.5 * rho * m.airspeed_mps * m.airspeed_mps,
            },
            alpha,
            beta: SinCos::of(m.beta_rad),
            roll: SinCos::of(m.roll_rad),
            pitch: SinCos::of(m.pitch_rad),
        };
        let coefficients = self.model.coefficients(m.alpha_rad);
        let input = LawInput {
            measurements: m,
            model: &self.model,
            condition: &fc,
            coefficients: &coefficients,
            omega_stab_radps: omega_stab,
        };
        let out = &mut self.outputs[slot];
        let n = self.law.signals().len();
        let command = self.law.compute(&input, sp, &mut out.signals[..n]);
        let surfaces = &self.model.surfaces;
        let ((surfaces_rad, clamped), u, saturated) = match command {
            LawCommand::StabAccel {
                u_radps2,
                saturated,
                alpha_dot_radps,
            } => {
                let omega_dot_body = frames::body_accel_from_stab_sc(
                    alpha.sin,
                    alpha.cos,
                    alpha_dot_radps,
                    &omega_stab,
                    &Vector3::from(u_radps2),
                );
                let required = self.inertia.required_moment(&omega_body, &omega_dot_body);
                let (aero, effectiveness) =
                    self.model
                        .moments_at(&fc, &m.omega_body_radps, &coefficients);
                let allocated = self.allocator.allocate_structured(
                    &(required - aero),
                    &effectiveness,
                    surfaces,
                );
                let effect = SurfaceEffect {
                    aero_nm: aero,
                    effectiveness,
                    inertia: self.inertia,
                    omega_body_radps: omega_body,
                    omega_stab_radps: omega_stab,
                    sin_alpha: alpha.sin,
                    cos_alpha: alpha.cos,
                    alpha_dot_radps,
                };
                self.law.applied(&Applied {
                    surfaces_rad: allocated.0,
                    surfaces_clamped: allocated.1,
                    effect: &effect,
                    model: &self.model,
                });
                (allocated, u_radps2, saturated)
            }
            LawCommand::Surfaces { surfaces_rad } => (
                crate::allocation::clamp_to_limits(Some(surfaces_rad.into()), surfaces),
                [0.0; 3],
                [false; 3],
            ),
        };
        let norm = |i: usize| (surfaces_rad[i] / surfaces[i].norm_scale_rad).clamp(-1.0, 1.0);
        out.u_stab_radps2 = u;
        out.surfaces_rad = surfaces_rad;
        out.surfaces_norm = [norm(0), norm(1), norm(2)];
        out.u_saturated = saturated;
        out.surfaces_clamped = clamped;
        out.status = ControlStatus::Ok;
        out.omega_stab_radps = omega_stab.into();
    }
}

/// What the step resolves from a sample before anything else, once: sin α
/// and cos α, and the gyro rates in body and stability axes.
#[derive(Debug, Clone, Copy)]
struct Sample {
    alpha: SinCos,
    omega_body: Vector3<f64>,
    omega_stab: Vector3<f64>,
}

impl Sample {
    #[inline]
    fn of(m: &Measurements) -> Self {
        let alpha = SinCos::of(m.alpha_rad);
        let omega_body = Vector3::from(m.omega_body_radps);
        Self {
            omega_stab: frames::body_to_stab_rates_sc(alpha.sin, alpha.cos, &omega_body),
            alpha,
            omega_body,
        }
    }
}

/// Why this sample's inputs cannot be used, if they cannot.
#[inline]
fn first_invalid(m: &Measurements, sp: &Setpoint) -> Option<&'static str> {
    // A sum of finite numbers is finite unless it overflows, and any NaN or
    // ±∞ makes it NaN or ±∞: a finite sum clears all thirteen at once.
    let sum = m.alpha_rad
        + m.beta_rad
        + m.omega_body_radps[0]
        + m.omega_body_radps[1]
        + m.omega_body_radps[2]
        + m.roll_rad
        + m.pitch_rad
        + m.airspeed_mps
        + m.altitude_m
        + m.thrust_n
        + sp.alpha_rad
        + sp.beta_rad
        + sp.ps_radps;
    let in_range = m.airspeed_mps >= MIN_AIRSPEED_MPS && m.beta_rad.abs() <= MAX_BETA_RAD;
    if sum.is_finite() && in_range {
        return None;
    }
    m.first_invalid().or_else(|| sp.first_invalid())
}
