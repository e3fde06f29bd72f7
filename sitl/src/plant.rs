//! The plant: one airframe (6-DOF or ideal), its effectors, engine and sensors, advanced
//! in fixed physics steps. Pure: no clock, no I/O; time is the count of steps taken.

use crate::actuators::{ActuatorCommands, DelayLine, Engine, SurfaceActuator};
use crate::aero::{body_force_coefficients_sin_cos, ClInterval};
use crate::airframe::{Airframe, AirframeKind};
use crate::atmosphere::{isa, speed_of_sound_mps, PressureRatioRef};
use crate::ideal::{FlowAngles, FlowSinCosRefs, IdealCondition, IdealModel, IdealState};
use crate::options::{FaultSpec, PlantOptions};
use crate::rigid_body::{
    BodyDerivative, BodyState, FlowAngleRefs, ForceInputs, LocalDensity, PhysicsSwitches, RigidBody,
};
use crate::sensors::{
    add_bias_and_noise_with, apply_fault, channel_values, SensorBias, SensorDynamics, SensorSignals,
};
use crate::state::{AircraftState, EffectorPositions};
use crate::trig::{AngleRef, SinCosRef};
use crate::trim::{trim, trim_body_state, TrimCondition, TrimError, TrimPoint};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Physics rates accepted (Hz): slow enough to be meaningful, fast enough for the paper's 10 kHz.
pub const PHYSICS_HZ_RANGE: (f64, f64) = (100.0, 100_000.0);
/// Longest computer delay accepted (s).
pub const MAX_COMPUTER_DELAY_S: f64 = 1.0;

/// What the autopilot sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReadings {
    pub time_s: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    /// True airspeed.
    pub airspeed_mps: f64,
    pub altitude_m: f64,
    pub omega_body_radps: [f64; 3],
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    /// w, x, y, z, body → NED, built from the reported roll, pitch, yaw.
    pub quaternion: [f64; 4],
    /// Truth (no navigation sensor model).
    pub position_ned_m: [f64; 3],
    /// Truth.
    pub velocity_ned_mps: [f64; 3],
    /// Specific force (accelerometer at the c.g.), truth.
    pub accel_body_mps2: [f64; 3],
    /// Reported airspeed over the speed of sound at the true altitude.
    pub mach: f64,
    /// false while a Dropout fault holds the frame.
    pub fresh: bool,
}

/// Why a plant could not be built or reconfigured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Trim(#[from] TrimError),
    #[error("plant option {field}: {reason}")]
    InvalidOption { field: &'static str, reason: String },
    #[error("not supported by the {kind:?} model: {what}")]
    Unsupported {
        kind: AirframeKind,
        what: &'static str,
    },
}

/// Time derivative of every state at the current instant (for fixed-point checks).
#[derive(Debug, Clone, PartialEq)]
pub struct StateDerivative {
    /// (name, value) in SI units per second.
    pub components: Vec<(&'static str, f64)>,
}

impl StateDerivative {
    /// The component with the largest magnitude.
    pub fn largest(&self) -> Option<(&'static str, f64)> {
        self.components
            .iter()
            .copied()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
    }
}

#[derive(Debug, Clone, PartialEq)]
struct SixDofPlant {
    body: RigidBody,
    state: BodyState,
    elevator: SurfaceActuator,
    aileron: SurfaceActuator,
    rudder: SurfaceActuator,
    engine: Engine,
    delay: DelayLine,
    /// The ISA linearised around the current altitude.
    air_now: LocalDensity,
    /// The state derivative now (current state, effectors, thrust, wind, `air_now`). It is
    /// both the next step's first RK4 stage and the accelerometer's reading, so it is
    /// evaluated once per step; whatever changes one of its inputs must call `refresh`.
    derivative_now: BodyDerivative,
    /// References following the current α, β, Euler angles and ISA pressure ratio, near
    /// which the stages and steps evaluate them without libm (`crate::trig`).
    flow_refs: FlowAngleRefs,
    euler_refs: EulerRefs,
    pressure_ref: PressureRatioRef,
    /// The truth's Euler angles (set with it by `update_truth`).
    euler_rad: (f64, f64, f64),
}

impl SixDofPlant {
    fn effectors(&self) -> EffectorPositions {
        EffectorPositions {
            elevator_rad: self.elevator.position_rad,
            aileron_rad: self.aileron.position_rad,
            rudder_rad: self.rudder.position_rad,
        }
    }

    /// Re-evaluates `air_now` and `derivative_now` for the current state.
    fn refresh(&mut self, af: &Airframe, wind_ned_mps: Vector3<f64>) {
        self.air_now = LocalDensity::isa_near(-self.state.position_ned_m.z, &mut self.pressure_ref);
        let inputs = ForceInputs {
            effectors: self.effectors(),
            thrust_n: self.engine.thrust_n,
            wind_ned_mps,
            air: self.air_now,
        };
        self.derivative_now = self
            .body
            .derivative_near(af, &self.state, &inputs, &self.flow_refs);
        self.flow_refs.follow(af, &self.derivative_now);
    }

    /// Brings the truth `t` (which holds the wind) to the state after `refresh`, in place:
    /// its air data are those `derivative_now` computed, its Euler angles are evaluated near
    /// `euler_refs` (which follow them).
    fn update_truth(&mut self, t: &mut AircraftState) {
        let attitude = UnitQuaternion::new_unchecked(self.state.attitude);
        t.position_ned_m = self.state.position_ned_m;
        t.velocity_body_mps = self.state.velocity_body_mps;
        t.attitude = attitude;
        t.omega_body_radps = self.state.omega_body_radps;
        t.effectors = self.effectors();
        t.thrust_n = self.engine.thrust_n;
        self.euler_rad = self.euler_refs.euler_updating(&attitude);
        let d = &self.derivative_now;
        // Ṗ_ned = R v is the NED velocity.
        t.attach_derived(
            (d.airspeed_mps, d.alpha_rad, d.beta_rad),
            self.euler_rad,
            d.position_ned_mps,
        );
    }
}

/// Beyond this |sin θ| (θ ≈ ±82°) the Euler angles come from nalgebra's own formulas,
/// whose special cases handle the gimbal lock.
const EULER_NEAR_MAX_SIN_PITCH: f64 = 0.99;

/// References near which roll, pitch and yaw are evaluated (ZYX Euler angles as nalgebra's
/// `euler_angles`: φ = atan2(R₂₁, R₂₂), θ = −asin R₂₀, ψ = atan2(R₁₀, R₀₀)).
#[derive(Debug, Clone, Copy, PartialEq)]
struct EulerRefs {
    roll: AngleRef,
    pitch: AngleRef,
    yaw: AngleRef,
}

impl EulerRefs {
    /// References at nothing in particular: the first `euler_updating` takes its own.
    fn unset() -> EulerRefs {
        let none = AngleRef::with_angle(f64::NAN, f64::NAN, f64::NAN);
        EulerRefs {
            roll: none,
            pitch: none,
            yaw: none,
        }
    }

    /// (roll, pitch, yaw) of `q`, the references following them.
    fn euler_updating(&mut self, q: &UnitQuaternion<f64>) -> (f64, f64, f64) {
        let rot = q.to_rotation_matrix();
        let r = rot.matrix();
        let (r00, r10, r20, r21, r22) = (r[(0, 0)], r[(1, 0)], r[(2, 0)], r[(2, 1)], r[(2, 2)]);
        if r20.is_nan() || r20.abs() >= EULER_NEAR_MAX_SIN_PITCH {
            return q.euler_angles();
        }
        // cos θ ≥ 0, as the length of the third row's other two entries.
        let cos_pitch = (r21 * r21 + r22 * r22).sqrt();
        (
            self.roll.near_updating(r21, r22, || r21.atan2(r22)),
            self.pitch.near_updating(-r20, cos_pitch, || -r20.asin()),
            self.yaw.near_updating(r10, r00, || r10.atan2(r00)),
        )
    }
}

/// sin/cos references at half the truth's Euler angles, for the quaternion the sensors
/// build from the reported roll, pitch and yaw (which stay within a few degrees of the
/// truth: filter lag, bias, noise; beyond that libm is called).
#[derive(Debug, Clone, Copy, PartialEq)]
struct HalfAngleRefs([SinCosRef; 3]);

impl HalfAngleRefs {
    fn new((roll, pitch, yaw): (f64, f64, f64)) -> HalfAngleRefs {
        HalfAngleRefs([roll, pitch, yaw].map(|a| SinCosRef::new(0.5 * a)))
    }

    fn follow(&mut self, (roll, pitch, yaw): (f64, f64, f64)) {
        for (r, a) in self.0.iter_mut().zip([roll, pitch, yaw]) {
            r.follow(0.5 * a);
        }
    }

    /// `UnitQuaternion::from_euler_angles(roll, pitch, yaw)` (the same products).
    #[inline(always)]
    fn quaternion(&self, roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
        let (sr, cr) = self.0[0].sin_cos(roll * 0.5);
        let (sp, cp) = self.0[1].sin_cos(pitch * 0.5);
        let (sy, cy) = self.0[2].sin_cos(yaw * 0.5);
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    }
}

#[derive(Debug, Clone, PartialEq)]
struct IdealPlant {
    model: IdealModel,
    state: IdealState,
    attitude: UnitQuaternion<f64>,
    /// The frozen attitude's Euler angles and rotation matrix.
    euler_rad: (f64, f64, f64),
    rotation: Matrix3<f64>,
    /// α and β of `state` with their sines and cosines, and references following them.
    angles: FlowAngles,
    refs: FlowSinCosRefs,
    /// C_L(α) of `state`: the next step's first RK4 stage and the accelerometer's lift.
    cl_now: f64,
    /// The C_L interval of `state`'s α, kept while α stays in it (the stages' lookups).
    cl_near: ClInterval,
    /// The truth's wind in body axes of the frozen attitude (what the inertial velocity
    /// adds to the air-relative one), None in calm air; set with the wind.
    wind_body_mps: Option<Vector3<f64>>,
    /// ½ ρ V_T² S of the frozen condition (the accelerometer's force per coefficient).
    qbar_s_n: f64,
    /// `af.ideal`'s C_Yβ (the accelerometer's side force per rad of β).
    cy_beta_per_rad: f64,
    /// The quaternion `Plant::sensors` built for reported (roll, pitch, yaw) with the
    /// current options: the attitude is frozen, so without noise or faults the same angles
    /// (the frozen ones plus the biases) are reported at every read.
    reported_quaternion: ([f64; 3], [f64; 4]),
}

impl IdealPlant {
    /// The reported quaternion for the noise- and fault-free (roll, pitch, yaw): the one
    /// built with the options (the same angles, so no comparison is needed).
    #[inline]
    fn quaternion(&self, roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
        let (key, q) = &self.reported_quaternion;
        debug_assert_eq!(key.map(f64::to_bits), [roll, pitch, yaw].map(f64::to_bits));
        *q
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Model {
    SixDof(Box<SixDofPlant>),
    Ideal(Box<IdealPlant>),
}

/// The flight-dynamics plant. See the crate docs for what it models.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    af: Airframe,
    opts: PlantOptions,
    trim: TrimPoint,
    model: Model,
    truth: AircraftState,
    sensors: SensorDynamics,
    dt_s: f64,
    /// Time at the last physics-rate change, and steps since (exact time without drift),
    /// counted in a float: exact below 2⁵³ steps, and the multiplication needs no
    /// integer-to-float conversion (several instructions for a u64).
    time_base_s: f64,
    steps_since_base: f64,
    /// `time_base_s + steps_since_base × dt_s`, updated with them (read several times a step).
    time_now_s: f64,
    /// Steps since start: the noise stream index.
    step_index: u64,
    /// Channel values captured when the active fault began.
    fault_held: Option<[f64; 3]>,
    /// References that follow the truth's attitude, for the sensors' quaternion.
    half_angle_refs: HalfAngleRefs,
    /// The options' sensor biases, converted once.
    bias: SensorBias,
    /// `af.aero.alpha_valid_range_rad()`, found once.
    alpha_valid_range_rad: (f64, f64),
}

fn validate_options(o: &PlantOptions) -> Result<(), PlantError> {
    let bad =
        |field: &'static str, reason: String| Err(PlantError::InvalidOption { field, reason });
    let (lo, hi) = PHYSICS_HZ_RANGE;
    if !(o.physics_hz.is_finite() && (lo..=hi).contains(&o.physics_hz)) {
        return bad(
            "physics_hz",
            format!("{} outside [{lo}, {hi}]", o.physics_hz),
        );
    }
    if !(o.computer_delay_s.is_finite()
        && (0.0..=MAX_COMPUTER_DELAY_S).contains(&o.computer_delay_s))
    {
        return bad(
            "computer_delay_s",
            format!("{} outside [0, {MAX_COMPUTER_DELAY_S}]", o.computer_delay_s),
        );
    }
    let n = &o.noise;
    for (field, v) in [
        ("noise.alpha_deg", n.alpha_deg),
        ("noise.beta_deg", n.beta_deg),
        ("noise.airspeed_mps", n.airspeed_mps),
        ("noise.altitude_m", n.altitude_m),
        ("noise.gyro_dps", n.gyro_dps),
        ("noise.attitude_deg", n.attitude_deg),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return bad(
                field,
                format!("standard deviation must be finite and >= 0, got {v}"),
            );
        }
    }
    let finite = [
        ("noise.alpha_bias_deg", n.alpha_bias_deg),
        ("noise.beta_bias_deg", n.beta_bias_deg),
        ("noise.airspeed_bias_mps", n.airspeed_bias_mps),
        ("noise.altitude_bias_m", n.altitude_bias_m),
        (
            "noise.gyro_bias_dps",
            n.gyro_bias_dps[0] + n.gyro_bias_dps[1] + n.gyro_bias_dps[2],
        ),
        ("noise.attitude_bias_deg", n.attitude_bias_deg),
        (
            "wind_ned_mps",
            o.wind_ned_mps[0] + o.wind_ned_mps[1] + o.wind_ned_mps[2],
        ),
    ];
    for (field, v) in finite {
        if !v.is_finite() {
            return bad(field, "must be finite".to_string());
        }
    }
    if let Some(f) = &o.fault {
        if !(f.start_s.is_finite()
            && f.duration_s.is_finite()
            && f.duration_s >= 0.0
            && f.magnitude.is_finite())
        {
            return bad(
                "fault",
                format!("start, duration (>= 0) and magnitude must be finite, got {f:?}"),
            );
        }
    }
    Ok(())
}

fn delay_steps(opts: &PlantOptions) -> usize {
    (opts.computer_delay_s * opts.physics_hz).round() as usize
}

impl Plant {
    /// A plant at trim at `cond`: state, actuators, engine, delay line and sensor filters
    /// all at rest on the trim point.
    ///
    /// # Errors
    /// [`PlantError::InvalidOption`] for an out-of-range option, [`PlantError::Trim`] when
    /// the airframe cannot trim at `cond`.
    pub fn new(
        af: Airframe,
        opts: PlantOptions,
        cond: &TrimCondition,
    ) -> Result<Plant, PlantError> {
        validate_options(&opts)?;
        let trim = trim(&af, cond)?;
        let dt_s = 1.0 / opts.physics_hz;
        let wind = Vector3::from(opts.wind_ned_mps);
        let (model, truth) = match af.kind {
            AirframeKind::SixDof => {
                let a = &af.actuators;
                let c = &trim.commands;
                let mut state = trim_body_state(&trim);
                let attitude = UnitQuaternion::new_unchecked(state.attitude);
                // Trim is air-relative; the aircraft moves with the air mass on top.
                state.velocity_body_mps += attitude.inverse_transform_vector(&wind);
                let body = RigidBody::new(&af);
                let mut plant = SixDofPlant {
                    body,
                    state,
                    elevator: SurfaceActuator::new(
                        a.elevator,
                        a.elevator.norm_to_rad(c.elevator_norm),
                        dt_s,
                    ),
                    aileron: SurfaceActuator::new(
                        a.aileron,
                        a.aileron.norm_to_rad(c.aileron_norm),
                        dt_s,
                    ),
                    rudder: SurfaceActuator::new(
                        a.rudder,
                        a.rudder.norm_to_rad(c.rudder_norm),
                        dt_s,
                    ),
                    engine: Engine::new(af.engine, c.throttle * af.engine.max_thrust_n, dt_s),
                    delay: DelayLine::new(delay_steps(&opts), *c),
                    // Evaluated by `refresh` just below, on the finished plant.
                    air_now: LocalDensity::isa_at(-state.position_ned_m.z),
                    derivative_now: BodyDerivative::default(),
                    // Out of reach until `refresh` and `update_truth` take their own.
                    flow_refs: FlowAngleRefs::new(&af, &Vector3::new(f64::NAN, f64::NAN, f64::NAN)),
                    euler_refs: EulerRefs::unset(),
                    pressure_ref: PressureRatioRef::new(f64::NAN),
                    euler_rad: (f64::NAN, f64::NAN, f64::NAN),
                };
                plant.refresh(&af, wind);
                let mut truth = AircraftState::at_rest(wind);
                plant.update_truth(&mut truth);
                (Model::SixDof(Box::new(plant)), truth)
            }
            AirframeKind::Ideal => {
                let condition = IdealCondition {
                    airspeed_mps: trim.airspeed_mps,
                    theta_rad: trim.theta_rad,
                    phi_rad: 0.0,
                    altitude_m: trim.altitude_m,
                    density_kgm3: isa(trim.altitude_m).density_kgm3,
                    thrust_n: trim.thrust_n,
                };
                let state = IdealState {
                    alpha_rad: trim.alpha_rad,
                    ..Default::default()
                };
                let attitude =
                    UnitQuaternion::from_euler_angles(condition.phi_rad, condition.theta_rad, 0.0);
                let mut plant = IdealPlant {
                    model: IdealModel::new(&af, condition),
                    state,
                    attitude,
                    euler_rad: attitude.euler_angles(),
                    rotation: *attitude.to_rotation_matrix().matrix(),
                    angles: FlowAngles::of(state.alpha_rad, state.beta_rad),
                    refs: FlowSinCosRefs::new(&state),
                    cl_now: 0.0,
                    cl_near: af.aero.packed.cl_interval(state.alpha_rad),
                    wind_body_mps: None,
                    qbar_s_n: 0.5
                        * condition.density_kgm3
                        * condition.airspeed_mps.powi(2)
                        * af.geometry.s_ref_m2,
                    cy_beta_per_rad: af.ideal.map_or(0.0, |i| i.cy_beta_per_rad),
                    reported_quaternion: ([f64::NAN; 3], [f64::NAN; 4]),
                };
                let mut truth = AircraftState::at_rest(wind);
                init_ideal_truth(&mut plant, &mut truth);
                update_ideal_truth(&af, &mut plant, &mut truth, 0.0);
                (Model::Ideal(Box::new(plant)), truth)
            }
        };
        let signals = true_signals_of(&model, &truth);
        let sensors = SensorDynamics::new(&af.sensors, dt_s, &signals);
        let half_angle_refs = HalfAngleRefs::new(truth.euler_rad());
        let mut plant = Plant {
            half_angle_refs,
            alpha_valid_range_rad: af.aero.alpha_valid_range_rad(),
            bias: SensorBias::new(&opts.noise),
            af,
            opts,
            trim,
            model,
            truth,
            sensors,
            dt_s,
            time_base_s: 0.0,
            steps_since_base: 0.0,
            time_now_s: 0.0,
            step_index: 0,
            fault_held: None,
        };
        plant.update_reported_quaternion();
        Ok(plant)
    }

    /// Builds the ideal plant's reported quaternion for the current options (the biases
    /// move the reported angles).
    fn update_reported_quaternion(&mut self) {
        if !matches!(self.model, Model::Ideal(_)) {
            return;
        }
        let mut s = true_signals_of(&self.model, &self.truth);
        self.bias.add_to(&mut s);
        let angles = [s.roll_rad, s.pitch_rad, s.yaw_rad];
        let q = self
            .half_angle_refs
            .quaternion(angles[0], angles[1], angles[2]);
        if let Model::Ideal(p) = &mut self.model {
            p.reported_quaternion = (angles, q);
        }
    }

    /// One physics step of 1/physics_hz with `cmd` arriving at its start.
    pub fn step(&mut self, cmd: &ActuatorCommands) {
        let dt = self.dt_s;
        match &mut self.model {
            Model::SixDof(p) => {
                let applied = p.delay.push(*cmd);
                let wind = self.truth.wind_ned_mps;
                let air = p.air_now;
                // The first stage is `derivative_now` (the forcing at the step's start).
                let (el_mid, el_end) = p.elevator.step_normalised(applied.elevator_norm);
                let (ai_mid, ai_end) = p.aileron.step_normalised(applied.aileron_norm);
                let (ru_mid, ru_end) = p.rudder.step_normalised(applied.rudder_norm);
                let (t_mid, t_end) = p.engine.step(applied.throttle);
                let at = |e, r, ru, t| ForceInputs {
                    effectors: EffectorPositions {
                        elevator_rad: e,
                        aileron_rad: r,
                        rudder_rad: ru,
                    },
                    thrust_n: t,
                    wind_ned_mps: wind,
                    air,
                };
                p.state = p.body.rk4_step_from_near(
                    &self.af,
                    &p.state,
                    &p.derivative_now,
                    &at(el_mid, ai_mid, ru_mid, t_mid),
                    &at(el_end, ai_end, ru_end, t_end),
                    dt,
                    &p.flow_refs,
                );
                p.refresh(&self.af, wind);
                p.update_truth(&mut self.truth);
                self.half_angle_refs.follow(p.euler_rad);
            }
            Model::Ideal(p) => {
                // A NaN input must not poison the state: treat it as no acceleration.
                let u = cmd
                    .omega_dot_stab_radps2
                    .map(|v| if v.is_finite() { v } else { 0.0 });
                p.state = p.model.rk4_step_near(
                    &self.af, &p.state, &p.angles, p.cl_now, &u, dt, &p.refs, &p.cl_near,
                );
            }
        }
        self.steps_since_base += 1.0;
        self.time_now_s = self.time_base_s + self.steps_since_base * self.dt_s;
        self.step_index += 1;
        let time_s = self.time_s();
        if let Model::Ideal(p) = &mut self.model {
            update_ideal_truth(&self.af, p, &mut self.truth, time_s);
        }
        if self.opts.sensor_dynamics && matches!(self.model, Model::SixDof(_)) {
            let signals = true_signals_of(&self.model, &self.truth);
            self.sensors.step(&signals);
        }
        self.update_fault_hold();
    }

    /// Steps for `duration_s` rounded to a whole number of physics steps.
    pub fn advance(&mut self, cmd: &ActuatorCommands, duration_s: f64) {
        let n = (duration_s * self.opts.physics_hz).round().max(0.0) as u64;
        for _ in 0..n {
            self.step(cmd);
        }
    }

    fn active_fault(&self) -> Option<&FaultSpec> {
        self.opts
            .fault
            .as_ref()
            .filter(|f| f.active_at(self.time_s(), self.dt_s))
    }

    fn update_fault_hold(&mut self) {
        match self.active_fault().copied() {
            Some(f) if self.fault_held.is_none() => {
                let s = self.signals_before_fault();
                self.fault_held = Some(channel_values(&s, f.sensor));
            }
            Some(_) => {}
            None => self.fault_held = None,
        }
    }

    fn signals_before_fault(&self) -> SensorSignals {
        let mut s = if self.opts.sensor_dynamics && matches!(self.model, Model::SixDof(_)) {
            self.sensors.output()
        } else {
            true_signals_of(&self.model, &self.truth)
        };
        add_bias_and_noise_with(
            &mut s,
            &self.bias,
            &self.opts.noise,
            self.opts.seed,
            self.step_index,
        );
        s
    }

    /// What the autopilot sees now (dynamics, bias, noise, faults).
    pub fn sensors(&self) -> SensorReadings {
        let (s, fresh, quaternion, accel) = match &self.model {
            // The ideal plant without noise or fault (the same readings as the general
            // path): the truth plus bias, the frozen attitude's quaternion, C_L of the step.
            Model::Ideal(p) if self.opts.fault.is_none() && !self.bias.any_noise() => {
                let mut s = true_signals_of(&self.model, &self.truth);
                self.bias.add_to(&mut s);
                let q = p.quaternion(s.roll_rad, s.pitch_rad, s.yaw_rad);
                (s, true, q, self.ideal_specific_force_mps2(p))
            }
            _ => self.signals_general(),
        };
        let t = &self.truth;
        let v_ned = match &self.model {
            // Ṗ_ned of the derivative at the current state.
            Model::SixDof(p) => p.derivative_now.position_ned_mps,
            Model::Ideal(_) => t
                .attached_derived()
                .map_or_else(|| t.velocity_ned_mps(), |d| d.velocity_ned_mps),
        };
        self.readings(&s, fresh, quaternion, accel, v_ned)
    }

    /// The readings of the signals `s` with the rest of the frame (both sensor paths end
    /// here).
    #[inline(always)]
    fn readings(
        &self,
        s: &SensorSignals,
        fresh: bool,
        quaternion: [f64; 4],
        accel: Vector3<f64>,
        v_ned: Vector3<f64>,
    ) -> SensorReadings {
        let t = &self.truth;
        SensorReadings {
            time_s: self.time_s(),
            alpha_rad: s.alpha_rad,
            beta_rad: s.beta_rad,
            airspeed_mps: s.airspeed_mps,
            altitude_m: s.altitude_m,
            omega_body_radps: s.omega_body_radps,
            roll_rad: s.roll_rad,
            pitch_rad: s.pitch_rad,
            yaw_rad: s.yaw_rad,
            quaternion,
            position_ned_m: t.position_ned_m.into(),
            velocity_ned_mps: v_ned.into(),
            accel_body_mps2: accel.into(),
            mach: s.airspeed_mps / speed_of_sound_mps(t.altitude_m()),
            fresh,
        }
    }

    /// The signals, freshness, quaternion and specific force of [`Plant::sensors`] by the
    /// general path, every stage applied.
    #[inline(always)]
    fn signals_general(&self) -> (SensorSignals, bool, [f64; 4], Vector3<f64>) {
        let mut s = self.signals_before_fault();
        let mut fresh = true;
        if let Some(f) = self.active_fault() {
            let held = self
                .fault_held
                .unwrap_or_else(|| channel_values(&s, f.sensor));
            fresh = apply_fault(&mut s, f, held);
        }
        let q = self
            .half_angle_refs
            .quaternion(s.roll_rad, s.pitch_rad, s.yaw_rad);
        (s, fresh, q, self.specific_force_body_mps2())
    }

    /// [`Plant::sensors`] by the general path (for the test of the ideal plant's fast one).
    #[cfg(test)]
    fn sensors_general(&self) -> SensorReadings {
        let (s, fresh, quaternion, accel) = self.signals_general();
        let t = &self.truth;
        let v_ned = t
            .attached_derived()
            .map_or_else(|| t.velocity_ned_mps(), |d| d.velocity_ned_mps);
        self.readings(&s, fresh, quaternion, accel, v_ned)
    }

    /// The reduced model's specific force: lift, side force and thrust (no drag).
    #[inline]
    fn ideal_specific_force_mps2(&self, p: &IdealPlant) -> Vector3<f64> {
        let c = &p.model.condition;
        let qbar_s = p.qbar_s_n;
        let a = &p.angles;
        let (cx, cz) = body_force_coefficients_sin_cos(p.cl_now, 0.0, a.sin_alpha, a.cos_alpha);
        let cy = p.cy_beta_per_rad * p.state.beta_rad;
        Vector3::new(cx * qbar_s + c.thrust_n, cy * qbar_s, cz * qbar_s) / self.af.mass.mass_kg
    }

    fn body_derivative(&self) -> Option<BodyDerivative> {
        match &self.model {
            Model::SixDof(p) => Some(p.derivative_now),
            Model::Ideal(_) => None,
        }
    }

    #[inline(always)]
    fn specific_force_body_mps2(&self) -> Vector3<f64> {
        match &self.model {
            Model::SixDof(p) => p.derivative_now.specific_force_body_mps2,
            Model::Ideal(p) => {
                // The reduced model has lift, side force and thrust (no drag); the general
                // path computes it from scratch (the fast one from the step's C_L).
                let c = &p.model.condition;
                let qbar_s =
                    0.5 * c.density_kgm3 * c.airspeed_mps.powi(2) * self.af.geometry.s_ref_m2;
                let cl = self.af.aero.packed.cl(p.state.alpha_rad);
                let a = &p.angles;
                let (cx, cz) = body_force_coefficients_sin_cos(cl, 0.0, a.sin_alpha, a.cos_alpha);
                let cy = self.af.ideal.map_or(0.0, |i| i.cy_beta_per_rad) * p.state.beta_rad;
                Vector3::new(cx * qbar_s + c.thrust_n, cy * qbar_s, cz * qbar_s)
                    / self.af.mass.mass_kg
            }
        }
    }

    /// Every state derivative now, named (to check that trim is a fixed point).
    pub fn state_derivative(&self) -> StateDerivative {
        let mut c: Vec<(&'static str, f64)> = Vec::new();
        match &self.model {
            Model::SixDof(p) => {
                if let Some(d) = self.body_derivative() {
                    let v = self.truth.velocity_ned_mps();
                    // Position moves at flight speed; only its vertical rate should vanish at level trim.
                    c.push(("altitude_rate_mps", -d.position_ned_mps.z));
                    c.push(("east_rate_mps", d.position_ned_mps.y - v.y));
                    for (n, x) in ["u_dot", "v_dot", "w_dot"]
                        .into_iter()
                        .zip(d.velocity_body_mps2.iter())
                    {
                        c.push((n, *x));
                    }
                    for (n, x) in ["p_dot", "q_dot", "r_dot"]
                        .into_iter()
                        .zip(d.omega_body_radps2.iter())
                    {
                        c.push((n, *x));
                    }
                    let q = d.attitude_per_s;
                    for (n, x) in ["qw_dot", "qx_dot", "qy_dot", "qz_dot"]
                        .into_iter()
                        .zip([q.w, q.i, q.j, q.k])
                    {
                        c.push((n, x));
                    }
                }
                let next = p.delay.pending().next().copied().unwrap_or_default();
                let a = &self.af.actuators;
                for (name_lag, name_rl, act, target) in [
                    (
                        "elevator_rate",
                        "elevator_rate_limiter",
                        &p.elevator,
                        a.elevator.norm_to_rad(next.elevator_norm),
                    ),
                    (
                        "aileron_rate",
                        "aileron_rate_limiter",
                        &p.aileron,
                        a.aileron.norm_to_rad(next.aileron_norm),
                    ),
                    (
                        "rudder_rate",
                        "rudder_rate_limiter",
                        &p.rudder,
                        a.rudder.norm_to_rad(next.rudder_norm),
                    ),
                ] {
                    c.push((name_lag, act.rate_radps()));
                    c.push((name_rl, (target - act.rate_limited_rad) / self.dt_s));
                }
                c.push((
                    "thrust_rate",
                    (p.engine.commanded_thrust_n(next.throttle) - p.engine.thrust_n)
                        / self.af.engine.tau_s,
                ));
            }
            Model::Ideal(p) => {
                let d = p.model.derivative(&self.af, &p.state, &[0.0; 3]);
                c.push(("p_s_dot", d.p_s_radps));
                c.push(("alpha_dot", d.alpha_rad));
                c.push(("q_s_dot", d.q_s_radps));
                c.push(("beta_dot", d.beta_rad));
                c.push(("r_s_dot", d.r_s_radps));
            }
        }
        StateDerivative { components: c }
    }

    pub fn truth(&self) -> &AircraftState {
        &self.truth
    }

    /// The truth's air data (V_T, α, β): the values of `truth().airspeed_mps()`,
    /// `alpha_rad()` and `beta_rad()`, as the step computed them, without those accessors'
    /// check that the fields still hold the bits they were computed from (the plant keeps
    /// its own truth's values with its fields).
    #[inline]
    pub fn true_air_data(&self) -> (f64, f64, f64) {
        let t = &self.truth;
        match t.attached_derived() {
            Some(d) => (d.airspeed_mps, d.alpha_rad, d.beta_rad),
            None => (t.airspeed_mps(), t.alpha_rad(), t.beta_rad()),
        }
    }

    /// The truth's (roll, pitch, yaw): `truth().euler_rad()` without its check (as
    /// [`Plant::true_air_data`]).
    #[inline]
    pub fn true_euler_rad(&self) -> (f64, f64, f64) {
        let t = &self.truth;
        t.attached_derived()
            .map_or_else(|| t.euler_rad(), |d| d.euler_rad)
    }

    /// The reduced model's state (None for a 6-DOF airframe).
    pub fn ideal_state(&self) -> Option<&IdealState> {
        match &self.model {
            Model::Ideal(p) => Some(&p.state),
            Model::SixDof(_) => None,
        }
    }

    /// Elevator, aileron, rudder actual positions (rad).
    pub fn effector_positions_rad(&self) -> [f64; 3] {
        self.truth.effectors.as_array()
    }

    pub fn trim_point(&self) -> &TrimPoint {
        &self.trim
    }

    pub fn time_s(&self) -> f64 {
        self.time_now_s
    }

    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    pub fn airframe(&self) -> &Airframe {
        &self.af
    }

    pub fn options(&self) -> &PlantOptions {
        &self.opts
    }

    /// Applies new options live (SIM_* changes) without resetting the state. A new
    /// physics rate re-discretises every subsystem; a new delay keeps the commands in
    /// flight (padding with the oldest or dropping the oldest); a new wind acts as a step gust.
    ///
    /// # Errors
    /// [`PlantError::InvalidOption`]; the plant is unchanged on error.
    pub fn set_options(&mut self, opts: PlantOptions) -> Result<(), PlantError> {
        validate_options(&opts)?;
        if opts.physics_hz != self.opts.physics_hz {
            self.time_base_s = self.time_s();
            self.steps_since_base = 0.0;
            self.time_now_s = self.time_base_s;
            self.dt_s = 1.0 / opts.physics_hz;
            self.sensors.set_dt(self.dt_s);
            if let Model::SixDof(p) = &mut self.model {
                for a in [&mut p.elevator, &mut p.aileron, &mut p.rudder] {
                    a.set_dt(self.dt_s);
                }
                p.engine.set_dt(self.dt_s);
            }
        }
        if let Model::SixDof(p) = &mut self.model {
            let n = delay_steps(&opts);
            if n != p.delay.steps() {
                let pending: Vec<ActuatorCommands> = p.delay.pending().copied().collect();
                let oldest = pending.first().copied().unwrap_or(self.trim.commands);
                let mut line = DelayLine::new(0, oldest);
                let kept: Vec<ActuatorCommands> = if n >= pending.len() {
                    std::iter::repeat_n(oldest, n - pending.len())
                        .chain(pending)
                        .collect()
                } else {
                    pending[pending.len() - n..].to_vec()
                };
                if n > 0 {
                    line = DelayLine::new(n, oldest);
                    for c in kept {
                        line.push(c);
                    }
                }
                p.delay = line;
            }
        }
        self.truth.wind_ned_mps = Vector3::from(opts.wind_ned_mps);
        match &mut self.model {
            Model::SixDof(p) => {
                p.refresh(&self.af, self.truth.wind_ned_mps);
                p.update_truth(&mut self.truth);
            }
            // The velocity takes the new wind at the next step; until then the air data
            // are computed from the fields.
            Model::Ideal(p) => {
                set_ideal_wind(p, &self.truth);
                self.truth.clear_derived();
            }
        }
        if opts.sensor_dynamics && !self.opts.sensor_dynamics {
            // Switching the dynamics on starts the filters at rest on the current truth.
            self.sensors
                .reset_to(&true_signals_of(&self.model, &self.truth));
        }
        self.opts = opts;
        self.bias = SensorBias::new(&self.opts.noise);
        self.update_reported_quaternion();
        self.fault_held = None;
        self.update_fault_hold();
        Ok(())
    }

    /// True when α is outside the airframe's real data (e.g. above 30° for gam).
    #[inline]
    pub fn out_of_model(&self) -> bool {
        let (lo, hi) = self.alpha_valid_range_rad;
        let alpha = match &self.model {
            Model::Ideal(p) => p.state.alpha_rad,
            // The truth's α.
            Model::SixDof(p) => p.derivative_now.alpha_rad,
        };
        !(lo..=hi).contains(&alpha)
    }

    /// Which forces act (6-DOF only) — for verification tests such as conservation laws.
    ///
    /// # Errors
    /// [`PlantError::Unsupported`] for the ideal model.
    pub fn set_physics_switches(&mut self, switches: PhysicsSwitches) -> Result<(), PlantError> {
        match &mut self.model {
            Model::SixDof(p) => {
                p.body.switches = switches;
                p.refresh(&self.af, self.truth.wind_ned_mps);
                Ok(())
            }
            Model::Ideal(_) => Err(PlantError::Unsupported {
                kind: AirframeKind::Ideal,
                what: "physics switches",
            }),
        }
    }

    /// Places the 6-DOF rigid body at `state` (position, velocity, attitude, rates; the
    /// effectors, engine and wind keep their own states). Sensor filters restart at rest.
    ///
    /// # Errors
    /// [`PlantError::Unsupported`] for the ideal model.
    pub fn set_body_state(&mut self, state: &AircraftState) -> Result<(), PlantError> {
        match &mut self.model {
            Model::SixDof(p) => {
                p.state = BodyState {
                    position_ned_m: state.position_ned_m,
                    velocity_body_mps: state.velocity_body_mps,
                    attitude: *state.attitude.quaternion(),
                    omega_body_radps: state.omega_body_radps,
                };
                p.refresh(&self.af, self.truth.wind_ned_mps);
                p.update_truth(&mut self.truth);
                self.sensors
                    .reset_to(&true_signals_of(&self.model, &self.truth));
                Ok(())
            }
            Model::Ideal(_) => Err(PlantError::Unsupported {
                kind: AirframeKind::Ideal,
                what: "set_body_state (use the trim condition)",
            }),
        }
    }

    /// Places the reduced model at `state`.
    ///
    /// # Errors
    /// [`PlantError::Unsupported`] for a 6-DOF airframe.
    pub fn set_ideal_state(&mut self, state: &IdealState) -> Result<(), PlantError> {
        match &mut self.model {
            Model::Ideal(p) => {
                p.state = *state;
                update_ideal_truth(&self.af, p, &mut self.truth, self.time_now_s);
                Ok(())
            }
            Model::SixDof(_) => Err(PlantError::Unsupported {
                kind: AirframeKind::SixDof,
                what: "set_ideal_state",
            }),
        }
    }
}

/// The reduced model's frozen part of the truth `t`: its attitude, no effectors, the trim
/// thrust (written once: nothing else writes them on an ideal plant's truth); and the
/// truth's wind in body axes.
fn init_ideal_truth(p: &mut IdealPlant, t: &mut AircraftState) {
    t.attitude = p.attitude;
    t.effectors = EffectorPositions::default();
    t.thrust_n = p.model.condition.thrust_n;
    set_ideal_wind(p, t);
}

/// `p.wind_body_mps` for the truth's wind.
fn set_ideal_wind(p: &mut IdealPlant, t: &AircraftState) {
    let w = t.wind_ned_mps;
    p.wind_body_mps = (w != Vector3::zeros()).then(|| p.attitude.inverse_transform_vector(&w));
}

/// The reduced model seen as an aircraft, written into the truth `t` (which holds the
/// wind, and the frozen part of `init_ideal_truth`): velocity from (V_T, α, β) with the air
/// mass, rates from stability axes, a straight track at V_T. Its air data are the model's
/// own V_T, α, β (what atan2 and asin of that velocity give, to round-off).
#[inline(always)]
fn update_ideal_truth(af: &Airframe, p: &mut IdealPlant, t: &mut AircraftState, time_s: f64) {
    p.angles = p.refs.angles_updating(&p.state);
    p.cl_now = af
        .aero
        .packed
        .cl_updating(&mut p.cl_near, p.state.alpha_rad);
    let c = &p.model.condition;
    let s = &p.state;
    let a = &p.angles;
    let (sa, ca) = (a.sin_alpha, a.cos_alpha);
    let (sb, cb) = (a.sin_beta, a.cos_beta);
    let v_air = Vector3::new(ca * cb, sb, sa * cb) * c.airspeed_mps;
    t.velocity_body_mps = match p.wind_body_mps {
        None => v_air,
        Some(w) => v_air + w,
    };
    t.position_ned_m =
        Vector3::new(c.airspeed_mps * time_s, 0.0, -c.altitude_m) + t.wind_ned_mps * time_s;
    t.omega_body_radps = Vector3::from(s.omega_body_radps_with(sa, ca));
    let v_ned = p.rotation * t.velocity_body_mps;
    // The attitude and wind are those of the last attach, or it was cleared (new wind).
    t.reattach_derived_velocity(
        (c.airspeed_mps, s.alpha_rad, s.beta_rad),
        p.euler_rad,
        v_ned,
    );
}

/// What ideal sensors read: the truth's air data and Euler angles, as the model computed
/// them with the truth `t`.
fn true_signals_of(model: &Model, t: &AircraftState) -> SensorSignals {
    let ((airspeed, alpha, beta), (roll, pitch, yaw)) = match model {
        // (V_T of the truth's velocity, which holds the wind of the last step.)
        Model::Ideal(p) => (
            (
                t.attached_derived()
                    .map_or_else(|| t.airspeed_mps(), |d| d.airspeed_mps),
                p.state.alpha_rad,
                p.state.beta_rad,
            ),
            p.euler_rad,
        ),
        // The derivative at the current state has computed them already.
        Model::SixDof(p) => {
            let d = &p.derivative_now;
            ((d.airspeed_mps, d.alpha_rad, d.beta_rad), p.euler_rad)
        }
    };
    SensorSignals {
        airspeed_mps: airspeed,
        alpha_rad: alpha,
        beta_rad: beta,
        altitude_m: t.altitude_m(),
        omega_body_radps: t.omega_body_radps.into(),
        roll_rad: roll,
        pitch_rad: pitch,
        yaw_rad: yaw,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::options::NoiseOptions;

    fn ideal_plant(opts: PlantOptions) -> Plant {
        let af = Airframe::builtin("ideal").expect("built-in ideal airframe");
        let cond = TrimCondition {
            mach: 0.5,
            altitude_m: 1000.0,
        };
        Plant::new(af, opts, &cond).expect("ideal plant at trim")
    }

    /// The ideal plant's noise-free sensor path (cached C_L, quaternion and force
    /// constants) against the general path that applies every stage: the same readings,
    /// bit for bit, while α, β and the rates move, with and without biases and wind.
    #[test]
    fn ideal_fast_sensor_path_reads_as_the_general_path() {
        let biased = NoiseOptions {
            alpha_bias_deg: 0.2,
            beta_bias_deg: -0.1,
            gyro_bias_dps: [0.1, -0.2, 0.3],
            attitude_bias_deg: 0.5,
            airspeed_bias_mps: 1.0,
            ..NoiseOptions::default()
        };
        for (noise, wind_ned_mps) in [
            (NoiseOptions::default(), [0.0; 3]),
            (biased, [0.0; 3]),
            (NoiseOptions::default(), [3.0, -2.0, 1.0]),
        ] {
            let mut plant = ideal_plant(PlantOptions {
                physics_hz: 10_000.0,
                sensor_dynamics: false,
                noise,
                wind_ned_mps,
                ..PlantOptions::default()
            });
            for k in 0..3_000 {
                let t = k as f64 * 1e-4;
                let cmd = ActuatorCommands {
                    omega_dot_stab_radps2: [
                        2.0 * (7.0 * t).sin(),
                        5.0 * (3.0 * t).cos(),
                        -(4.0 * t).sin(),
                    ],
                    ..ActuatorCommands::default()
                };
                plant.step(&cmd);
                let (fast, general) = (plant.sensors(), plant.sensors_general());
                assert_eq!(
                    fast, general,
                    "step {k}, noise {noise:?}, wind {wind_ned_mps:?}"
                );
            }
            let s = plant.ideal_state().expect("ideal state");
            assert!(s.beta_rad.abs() > 1e-4 && s.p_s_radps.abs() > 1e-3, "{s:?}");
        }
    }

    /// The clock's float step count against the integer one it replaces: time = base +
    /// (steps as f64) × dt to the bit, across a change of the physics rate.
    #[test]
    fn the_float_step_count_keeps_the_integer_counts_time() {
        let mut plant = ideal_plant(PlantOptions {
            physics_hz: 10_000.0,
            ..PlantOptions::default()
        });
        let cmd = ActuatorCommands::default();
        let (mut base_s, mut steps, mut dt_s) = (0.0, 0_u64, 1e-4);
        for k in 0..30_000 {
            if k == 12_345 {
                let opts = PlantOptions {
                    physics_hz: 7_000.0,
                    ..*plant.options()
                };
                plant.set_options(opts).expect("new rate");
                (base_s, steps, dt_s) = (base_s + steps as f64 * dt_s, 0, 1.0 / 7_000.0);
            }
            plant.step(&cmd);
            steps += 1;
            let want = base_s + steps as f64 * dt_s;
            assert_eq!(plant.time_s().to_bits(), want.to_bits(), "step {k}");
        }
    }

    /// The unchecked truth accessors against the checked ones of the truth, on both models,
    /// across steps and a live change of wind (which clears the ideal truth's values).
    #[test]
    fn true_air_data_and_euler_angles_are_the_truths_own() {
        let cond = TrimCondition {
            mach: 0.5,
            altitude_m: 1000.0,
        };
        for name in ["gam", "ideal"] {
            let af = Airframe::builtin(name).expect("built-in airframe");
            let mut plant = Plant::new(af, PlantOptions::default(), &cond).expect("plant");
            let cmd = ActuatorCommands {
                aileron_norm: 0.05,
                omega_dot_stab_radps2: [0.5, 0.2, -0.1],
                ..plant.trim_point().commands
            };
            for k in 0..400 {
                if k == 200 {
                    let opts = PlantOptions {
                        wind_ned_mps: [4.0, -3.0, 1.0],
                        ..*plant.options()
                    };
                    plant.set_options(opts).expect("wind");
                }
                let t = plant.truth();
                let want = (t.airspeed_mps(), t.alpha_rad(), t.beta_rad());
                assert_eq!(plant.true_air_data(), want, "{name} step {k}");
                assert_eq!(plant.true_euler_rad(), t.euler_rad(), "{name} step {k}");
                plant.step(&cmd);
            }
        }
    }

    /// The 6-DOF plant's readings (NED velocity from the step's derivative) against the
    /// general path (from the truth's attached values), in a wind and with lateral inputs.
    #[test]
    fn six_dof_sensor_readings_read_as_the_general_path() {
        let af = Airframe::builtin("gam").expect("built-in gam airframe");
        let cond = TrimCondition {
            mach: 0.5,
            altitude_m: 1000.0,
        };
        let opts = PlantOptions {
            wind_ned_mps: [3.0, -2.0, 1.0],
            ..PlantOptions::default()
        };
        let mut plant = Plant::new(af, opts, &cond).expect("gam plant at trim");
        let trim = plant.trim_point().commands;
        for k in 0..2_000 {
            let t = k as f64 * 1e-3;
            let cmd = ActuatorCommands {
                elevator_norm: trim.elevator_norm + 0.01 * (3.0 * t).sin(),
                aileron_norm: 0.05 * (2.0 * t).sin(),
                rudder_norm: 0.03 * (1.5 * t).cos(),
                ..trim
            };
            plant.step(&cmd);
            assert_eq!(plant.sensors(), plant.sensors_general(), "step {k}");
        }
    }
}
