//! The plant: one airframe (6-DOF or ideal), its sensors and options, advanced in fixed
//! physics steps. Pure: no clock, no I/O; time is the count of steps taken.

use crate::ideal::{Ideal, IdealCondition, IdealState};
use crate::options::{FaultSpec, PlantOptions};
use crate::sensors::{
    add_noise, apply_fault, channel_values, SensorBias, SensorDynamics, SensorSignals,
};
use crate::six_dof::{BodyState, PhysicsSwitches, SixDof};
use crate::state::{AirData, AircraftState};
use crate::trim::{trim, TrimCondition, TrimError, TrimPoint};
use crate::turbulence::{Disturbances, TurbulenceError};
use backstep_airframe::{isa, speed_of_sound_mps, trig, ActuatorCommands, Airframe, AirframeKind};
use nalgebra::{UnitQuaternion, Vector3};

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
    #[error("turbulence: {0}")]
    Turbulence(#[from] TurbulenceError),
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

/// The equations of motion the airframe's kind selects.
#[derive(Debug, Clone, PartialEq)]
enum Model {
    SixDof(Box<SixDof>),
    Ideal(Box<Ideal>),
}

impl Model {
    /// The truth's air data as the model computed them for its current state.
    fn air_data(&self) -> (f64, f64, f64) {
        match self {
            Model::SixDof(m) => {
                let a: &AirData = &m.derivative_now.air;
                (a.airspeed_mps, a.alpha_rad, a.beta_rad)
            }
            Model::Ideal(m) => (
                m.model.condition.airspeed_mps,
                m.state.alpha_rad,
                m.state.beta_rad,
            ),
        }
    }

    fn euler_rad(&self) -> (f64, f64, f64) {
        match self {
            Model::SixDof(m) => m.euler_rad,
            Model::Ideal(m) => m.euler_rad,
        }
    }

    fn specific_force_body_mps2(&self) -> Vector3<f64> {
        match self {
            Model::SixDof(m) => m.derivative_now.specific_force_body_mps2,
            Model::Ideal(m) => m.specific_force_body_mps2(),
        }
    }

    /// Whether the sensors' transfer functions act (the reduced model has none).
    fn has_sensor_dynamics(&self) -> bool {
        matches!(self, Model::SixDof(_))
    }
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
    /// The options' sensor biases in SI units.
    bias: SensorBias,
    dt_s: f64,
    /// Time at the last physics-rate change, and steps since (exact time without drift).
    time_base_s: f64,
    steps_since_base: u64,
    /// Physics steps since the sensor-noise sequence started (the plant's
    /// start or the last new seed): the noise stream index.
    noise_step: u64,
    /// Plant time the seed took effect at (0, or the last new seed): where
    /// the noise and turbulence sequences started.
    seeded_at_s: f64,
    /// Channel values captured when the active fault began.
    fault_held: Option<[f64; 3]>,
    /// `af.aero.alpha_valid_range_rad()`.
    alpha_valid_range_rad: (f64, f64),
    /// Turbulence and gusts (6-DOF only); `None` when both are off.
    disturbances: Option<Box<Disturbances>>,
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
        ("noise.gyro_bias_dps", n.gyro_bias_dps.iter().sum()),
        ("noise.attitude_bias_deg", n.attitude_bias_deg),
        ("wind_ned_mps", o.wind_ned_mps.iter().sum()),
    ];
    for (field, v) in finite {
        if !v.is_finite() {
            return bad(field, "must be finite".to_string());
        }
    }
    if let Some(t) = &o.turbulence {
        if !(t.intensity_scale.is_finite() && t.intensity_scale >= 0.0) {
            return bad(
                "turbulence.intensity_scale",
                format!("must be finite and >= 0, got {}", t.intensity_scale),
            );
        }
    }
    if let Some(g) = &o.gust {
        if !(g.start_s.is_finite()
            && g.length_m.is_finite()
            && g.length_m > 0.0
            && g.magnitude_mps.is_finite())
        {
            return bad(
                "gust",
                format!("start, length (> 0) and magnitude must be finite, got {g:?}"),
            );
        }
    }
    let a = &o.variation;
    for (field, v) in [
        ("variation.mass_scale", a.mass_scale),
        ("variation.inertia_scale", a.inertia_scale),
        ("variation.actuator_tau_scale", a.actuator_tau_scale),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return bad(field, format!("must be finite and > 0, got {v}"));
        }
    }
    if !a.cm_offset.is_finite() {
        return bad("variation.cm_offset", "must be finite".to_string());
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

/// The reduced model flies at a frozen airspeed and flow angles that are its states:
/// it has no air-relative velocity for turbulence to perturb, so it refuses it rather
/// than ignoring it.
fn refuse_disturbances_on_ideal(af: &Airframe, o: &PlantOptions) -> Result<(), PlantError> {
    if af.kind == AirframeKind::Ideal && (o.turbulence.is_some() || o.gust.is_some()) {
        return Err(PlantError::Unsupported {
            kind: AirframeKind::Ideal,
            what: "turbulence and gusts (SIM_TURB, SIM_GUST_AXIS): the reduced model has no \
                   air-relative velocity to perturb; fly a 6-DOF airframe",
        });
    }
    Ok(())
}

/// The disturbance model `o` asks for, at `altitude_m`.
fn build_disturbances(
    af: &Airframe,
    o: &PlantOptions,
    altitude_m: f64,
) -> Result<Option<Box<Disturbances>>, PlantError> {
    Ok(Disturbances::new(
        o.turbulence,
        o.gust,
        altitude_m,
        af.geometry.b_ref_m,
        o.seed,
    )?
    .map(Box::new))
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
        refuse_disturbances_on_ideal(&af, &opts)?;
        // the aircraft flown: the file's, departing from it as the options say
        let af = opts.variation.apply(af);
        let trim = trim(&af, cond)?;
        let disturbances = build_disturbances(&af, &opts, trim.altitude_m)?;
        let dt_s = 1.0 / opts.physics_hz;
        let wind = Vector3::from(opts.wind_ned_mps);
        let mut model = match af.kind {
            AirframeKind::SixDof => Model::SixDof(Box::new(SixDof::new(
                &af,
                &trim,
                delay_steps(&opts),
                dt_s,
                wind,
            ))),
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
                Model::Ideal(Box::new(Ideal::new(&af, condition, state)))
            }
        };
        if let (Model::SixDof(m), Some(d)) = (&mut model, &disturbances) {
            m.disturbance = Some(d.now());
            m.refresh(&af, wind);
        }
        let mut plant = Plant {
            disturbances,
            sensors: SensorDynamics::new(&af.sensors, dt_s, &SensorSignals::default()),
            alpha_valid_range_rad: af.aero.alpha_valid_range_rad(),
            bias: SensorBias::new(&opts.noise),
            af,
            opts,
            trim,
            model,
            truth: AircraftState::at_rest(wind),
            dt_s,
            time_base_s: 0.0,
            steps_since_base: 0,
            noise_step: 0,
            seeded_at_s: 0.0,
            fault_held: None,
        };
        plant.update_truth();
        plant.sensors.reset_to(&plant.true_signals());
        plant.update_fault_hold();
        Ok(plant)
    }

    /// One physics step of 1/physics_hz with `cmd` arriving at its start.
    pub fn step(&mut self, cmd: &ActuatorCommands) {
        let wind = self.truth.wind_ned_mps;
        match &mut self.model {
            Model::SixDof(m) => {
                let disturbance_end = self.disturbances.as_mut().map(|d| {
                    d.advance(
                        m.derivative_now.air.airspeed_mps,
                        self.dt_s,
                        self.time_base_s + (self.steps_since_base + 1) as f64 * self.dt_s,
                        &UnitQuaternion::new_unchecked(m.state.attitude),
                    )
                });
                m.step(&self.af, cmd, wind, disturbance_end, self.dt_s);
            }
            Model::Ideal(m) => m.step(&self.af, &cmd.omega_dot_stab_radps2, self.dt_s),
        }
        self.steps_since_base += 1;
        self.noise_step += 1;
        self.update_truth();
        if self.opts.sensor_dynamics && self.model.has_sensor_dynamics() {
            let signals = self.true_signals();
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

    /// Physics steps with `cmd` up to the frame time `until_s`: to the step nearest it,
    /// the earlier one at a tie (a frame half-way between two steps, as 400 Hz frames on
    /// 1 kHz physics are every other frame). Every frame-by-frame driver of the plant
    /// steps it so, so that a frame reads the same physics step (and its noise) whoever
    /// drives it.
    pub fn advance_to(&mut self, cmd: &ActuatorCommands, until_s: f64) {
        // ties within a millionth of a step count as ties (the frame times are sums
        // and quotients that round)
        const TIE_STEPS: f64 = 1e-6;
        let steps = ((until_s - self.time_s()) / self.dt_s - 0.5 - TIE_STEPS).ceil();
        for _ in 0..(steps.max(0.0) as u64) {
            self.step(cmd);
        }
    }

    fn update_truth(&mut self) {
        let wind = self.truth.wind_ned_mps;
        self.truth = match &self.model {
            Model::SixDof(m) => m.truth(wind),
            Model::Ideal(m) => m.truth(wind, self.time_s()),
        };
    }

    /// What perfect sensors would read: the truth's air data, altitude, rates and Euler
    /// angles.
    fn true_signals(&self) -> SensorSignals {
        let (airspeed_mps, alpha_rad, beta_rad) = self.model.air_data();
        let (roll_rad, pitch_rad, yaw_rad) = self.model.euler_rad();
        SensorSignals {
            airspeed_mps,
            alpha_rad,
            beta_rad,
            altitude_m: self.truth.altitude_m(),
            omega_body_radps: self.truth.omega_body_radps.into(),
            roll_rad,
            pitch_rad,
            yaw_rad,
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
                self.fault_held = Some(channel_values(&self.signals_before_fault(), f.sensor));
            }
            Some(_) => {}
            None => self.fault_held = None,
        }
    }

    /// The sensor signals after their dynamics, bias and noise.
    fn signals_before_fault(&self) -> SensorSignals {
        let mut s = if self.opts.sensor_dynamics && self.model.has_sensor_dynamics() {
            self.sensors.output()
        } else {
            self.true_signals()
        };
        self.bias.add_to(&mut s);
        add_noise(&mut s, &self.opts.noise, self.opts.seed, self.noise_step);
        s
    }

    /// What the autopilot sees now: truth → sensor dynamics → bias and noise → fault.
    pub fn sensors(&self) -> SensorReadings {
        let mut s = self.signals_before_fault();
        let mut fresh = true;
        if let Some(f) = self.active_fault() {
            let held = self
                .fault_held
                .unwrap_or_else(|| channel_values(&s, f.sensor));
            fresh = apply_fault(&mut s, f, held, self.time_s() - f.start_s);
        }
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
            quaternion: trig::quaternion_of_euler(s.roll_rad, s.pitch_rad, s.yaw_rad),
            position_ned_m: t.position_ned_m.into(),
            velocity_ned_mps: t.velocity_ned_mps().into(),
            accel_body_mps2: self.model.specific_force_body_mps2().into(),
            mach: s.airspeed_mps / speed_of_sound_mps(t.altitude_m()),
            fresh,
        }
    }

    /// Every state derivative now, named (to check that trim is a fixed point).
    pub fn state_derivative(&self) -> StateDerivative {
        StateDerivative {
            components: match &self.model {
                Model::SixDof(m) => m.state_derivative(&self.af, self.dt_s),
                Model::Ideal(m) => m.state_derivative(),
            },
        }
    }

    pub fn truth(&self) -> &AircraftState {
        &self.truth
    }

    /// The truth's air data (V_T, α, β) as the model computed them this step (equal to
    /// `truth().airspeed_mps()`, `alpha_rad()`, `beta_rad()` to round-off).
    pub fn true_air_data(&self) -> (f64, f64, f64) {
        self.model.air_data()
    }

    /// The truth's (roll, pitch, yaw), as the model computed them this step.
    pub fn true_euler_rad(&self) -> (f64, f64, f64) {
        self.model.euler_rad()
    }

    /// The reduced model's state (None for a 6-DOF airframe).
    pub fn ideal_state(&self) -> Option<&IdealState> {
        match &self.model {
            Model::Ideal(m) => Some(&m.state),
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
        self.time_base_s + self.steps_since_base as f64 * self.dt_s
    }

    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Plant time the current seed took effect at: 0, or the step of the last new seed
    /// ([`Self::set_options`]). The noise and the turbulence are those a plant started
    /// with this seed draws, counted from then.
    pub fn seeded_at_s(&self) -> f64 {
        self.seeded_at_s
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
    /// A new seed restarts the sensor noise and the turbulence where a plant started with
    /// that seed starts them: from this step on the readings carry the noise such a plant
    /// draws from its first step ([`Self::seeded_at_s`] says when).
    ///
    /// # Errors
    /// [`PlantError::InvalidOption`], or a new [`crate::AirframeVariation`] (the aircraft
    /// flown is fixed when the plant starts and trims); the plant is unchanged on error.
    pub fn set_options(&mut self, opts: PlantOptions) -> Result<(), PlantError> {
        validate_options(&opts)?;
        refuse_disturbances_on_ideal(&self.af, &opts)?;
        if opts.variation != self.opts.variation {
            return Err(PlantError::InvalidOption {
                field: "variation",
                reason: "the aircraft flown (SIM_MASS_SCL, SIM_INER_SCL, SIM_CM_OFS, \
                         SIM_ACT_TAU_SCL) is set when the plant starts: restart it to change them"
                    .to_string(),
            });
        }
        let disturbances_changed = opts.turbulence != self.opts.turbulence
            || opts.gust != self.opts.gust
            || opts.seed != self.opts.seed;
        if opts.seed != self.opts.seed {
            self.noise_step = 0;
            self.seeded_at_s = self.time_s();
        }
        if disturbances_changed {
            // Rebuilt at the current altitude, the turbulence restarting in its
            // stationary distribution (a jump, like a new wind) and the gust waiting for
            // its start time again.
            self.disturbances = build_disturbances(&self.af, &opts, self.truth.altitude_m())?;
            if let Model::SixDof(m) = &mut self.model {
                m.disturbance = self.disturbances.as_ref().map(|d| d.now());
            }
        }
        if opts.physics_hz != self.opts.physics_hz {
            self.time_base_s = self.time_s();
            self.steps_since_base = 0;
            self.dt_s = 1.0 / opts.physics_hz;
            self.sensors.set_dt(self.dt_s);
            if let Model::SixDof(m) = &mut self.model {
                m.set_dt(self.dt_s);
            }
        }
        let wind = Vector3::from(opts.wind_ned_mps);
        if let Model::SixDof(m) = &mut self.model {
            let n = delay_steps(&opts);
            if n != m.delay.steps() {
                m.delay = m.delay.resized(n, self.trim.commands);
            }
            m.refresh(&self.af, wind);
        }
        self.truth.wind_ned_mps = wind;
        self.update_truth();
        if opts.sensor_dynamics && !self.opts.sensor_dynamics {
            // Switching the dynamics on starts the filters at rest on the current truth.
            self.sensors.reset_to(&self.true_signals());
        }
        self.opts = opts;
        self.bias = SensorBias::new(&self.opts.noise);
        self.fault_held = None;
        self.update_fault_hold();
        Ok(())
    }

    /// Turbulence and gusts acting now (zero when off).
    pub fn disturbance(&self) -> crate::state::AirDisturbance {
        self.truth.disturbance
    }

    /// The turbulence generator, when turbulence is on.
    pub fn turbulence(&self) -> Option<&crate::turbulence::Dryden> {
        self.disturbances.as_ref().and_then(|d| d.turbulence())
    }

    /// True when α is outside the airframe's real data (e.g. above 30° for gam).
    pub fn out_of_model(&self) -> bool {
        let (lo, hi) = self.alpha_valid_range_rad;
        !(lo..=hi).contains(&self.model.air_data().1)
    }

    /// Which forces act (6-DOF only) — for verification tests such as conservation laws.
    ///
    /// # Errors
    /// [`PlantError::Unsupported`] for the ideal model.
    pub fn set_physics_switches(&mut self, switches: PhysicsSwitches) -> Result<(), PlantError> {
        match &mut self.model {
            Model::SixDof(m) => {
                m.body.switches = switches;
                m.refresh(&self.af, self.truth.wind_ned_mps);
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
            Model::SixDof(m) => {
                m.state = BodyState {
                    position_ned_m: state.position_ned_m,
                    velocity_body_mps: state.velocity_body_mps,
                    attitude: *state.attitude.quaternion(),
                    omega_body_radps: state.omega_body_radps,
                };
                m.refresh(&self.af, self.truth.wind_ned_mps);
                self.update_truth();
                self.sensors.reset_to(&self.true_signals());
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
            Model::Ideal(m) => {
                m.set_state(&self.af, *state);
                self.update_truth();
                Ok(())
            }
            Model::SixDof(_) => Err(PlantError::Unsupported {
                kind: AirframeKind::SixDof,
                what: "set_ideal_state",
            }),
        }
    }
}
