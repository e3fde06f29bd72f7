//! The lockstep runner: each control step reads the plant's sensors, asks the
//! [`Driver`] for commands and advances the plant physics_hz / loop_hz steps.
//! Time is the plant's; nothing here reads a clock except the caller's
//! progress callback.
//!
//! The driver is the one seam between this runner and whatever flies the
//! aircraft: today [`DirectDriver`] (the control law alone, with trim
//! throttle and a minimal setpoint-loss hold); the autopilot runner replaces
//! it behind the same trait.

use std::path::{Path, PathBuf};

use backstep_sitl::{
    ActuatorCommands, Airframe, FaultKind, FaultSpec, NoiseOptions, Plant, PlantOptions, SensorChannel,
    SensorReadings, TrimCondition, TrimPoint,
};
use nalgebra::Vector3;

use super::criteria::{Trace, TrimValues};
use super::record::{ChannelRecord, Record};
use super::script::{FaultSensor, FaultType, Script};
use crate::control::{
    frames, ControlOutput, ControlStatus, Controller, ControllerModel, Measurements, Setpoint,
};
use crate::params::ParamSet;

/// Why a flight could not start (the script's data, not the flight).
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("{0}")]
    Params(#[from] crate::params::ParmError),
    #[error("{file}:{line}: {field}: {message}")]
    Script {
        file: String,
        line: usize,
        field: String,
        message: String,
    },
    #[error("{0}")]
    Airframe(String),
    #[error("{0}")]
    Plant(String),
}

/// Everything a flight needs, resolved from a script.
#[derive(Debug, Clone)]
pub struct Setup {
    pub script: Script,
    pub params: ParamSet,
    /// where the parameters came from (file, then inline overrides)
    pub params_file: Option<PathBuf>,
    pub airframe: Airframe,
    pub plant_options: PlantOptions,
    pub trim: TrimCondition,
    pub loop_hz: f64,
    /// physics steps per control step
    pub substeps: usize,
}

/// Resolve a script's files (relative to the script's folder) and options.
///
/// # Errors
/// A parameter file or airframe that cannot be read, a bad combination of
/// rates, a plant option out of range.
pub fn setup(script: Script) -> Result<Setup, SetupError> {
    let dir = Path::new(&script.file)
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let bad = |field: &str, message: String| SetupError::Script {
        file: script.file.clone(),
        line: 0,
        field: field.to_string(),
        message,
    };
    let params_file = script.params.as_ref().map(|p| dir.join(p));
    let mut params = match &params_file {
        Some(p) => ParamSet::load_parm(p)?,
        None => ParamSet::defaults(),
    };
    for (name, value, line) in &script.param_overrides {
        params.set(name, *value).map_err(|e| SetupError::Script {
            file: script.file.clone(),
            line: *line,
            field: format!("param_overrides.{name}"),
            message: e.to_string(),
        })?;
    }
    if let Some(hz) = script.loop_hz {
        params
            .set("LOOP_HZ", hz as f32)
            .map_err(|e| bad("rates.loop_hz", e.to_string()))?;
    }
    let loop_hz = f64::from(params.req("LOOP_HZ"));

    let airframe = match Airframe::builtin(&script.airframe) {
        Some(af) => af,
        None => {
            let p = dir.join(&script.airframe);
            Airframe::load(&p).map_err(|e| SetupError::Airframe(e.to_string()))?
        }
    };

    let mut o = PlantOptions {
        physics_hz: script.physics_hz.unwrap_or(loop_hz.max(PlantOptions::default().physics_hz)),
        ..PlantOptions::default()
    };
    let ratio = o.physics_hz / loop_hz;
    let substeps = ratio.round();
    if substeps < 1.0 || (ratio - substeps).abs() > 1e-9 {
        return Err(bad(
            "rates.physics_hz",
            format!(
                "physics rate {} Hz must be a whole multiple of the loop rate {loop_hz} Hz",
                o.physics_hz
            ),
        ));
    }
    let p = &script.plant;
    if let Some(s) = p.seed {
        o.seed = s;
    }
    if let Some(d) = p.sensor_dynamics {
        o.sensor_dynamics = d;
    }
    if let Some(d) = p.computer_delay_s {
        o.computer_delay_s = d;
    }
    if let Some(w) = p.wind_ned_mps {
        o.wind_ned_mps = w;
    }
    if let Some(n) = p.noise {
        o.noise = NoiseOptions {
            alpha_deg: n.alpha_deg,
            beta_deg: n.beta_deg,
            airspeed_mps: n.airspeed_mps,
            altitude_m: n.altitude_m,
            gyro_dps: n.gyro_dps,
            attitude_deg: n.attitude_deg,
            alpha_bias_deg: n.alpha_bias_deg,
            beta_bias_deg: n.beta_bias_deg,
            ..NoiseOptions::default()
        };
    }
    if let Some(f) = p.fault {
        o.fault = Some(FaultSpec {
            sensor: match f.sensor {
                FaultSensor::Alpha => SensorChannel::Alpha,
                FaultSensor::Beta => SensorChannel::Beta,
                FaultSensor::Airspeed => SensorChannel::Airspeed,
                FaultSensor::Altitude => SensorChannel::Altitude,
                FaultSensor::Gyro => SensorChannel::Gyro,
                FaultSensor::Attitude => SensorChannel::Attitude,
            },
            kind: match f.kind {
                FaultType::Stuck => FaultKind::Stuck,
                FaultType::Spike => FaultKind::Spike,
                FaultType::Nan => FaultKind::Nan,
                FaultType::Dropout => FaultKind::Dropout,
            },
            start_s: f.start_s,
            duration_s: f.duration_s,
            magnitude: f.magnitude,
        });
    }
    let trim = TrimCondition {
        mach: script.trim.mach,
        altitude_m: script.trim.altitude_m,
    };
    Ok(Setup {
        params,
        params_file,
        airframe,
        plant_options: o,
        trim,
        loop_hz,
        substeps: substeps as usize,
        script,
    })
}

/// What flies the aircraft in AERO mode, or holds it in FAILSAFE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    Aero,
    Failsafe,
}

impl FlightMode {
    pub fn code(self) -> f64 {
        match self {
            FlightMode::Aero => 0.0,
            FlightMode::Failsafe => 1.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            FlightMode::Aero => "AERO",
            FlightMode::Failsafe => "FAILSAFE",
        }
    }
}

/// One control step's result from a driver.
#[derive(Debug, Clone)]
pub struct DriverStep {
    pub commands: ActuatorCommands,
    pub control: ControlOutput,
    pub mode: FlightMode,
    /// the setpoint the law was given (the script's, or the failsafe's)
    pub setpoint: Setpoint,
}

/// The seam between the lockstep runner and whatever flies the aircraft.
pub trait Driver {
    /// One control step. `setpoint` is `None` when no new setpoint arrived
    /// (the stream has stopped).
    fn step(&mut self, sensors: &SensorReadings, setpoint: Option<&Setpoint>) -> DriverStep;
}

/// The control law driven directly: trim throttle, and when the setpoint
/// stream stops for FS_SP_TIMEOUT, trim α, β = 0 and wings level.
#[derive(Debug, Clone)]
pub struct DirectDriver {
    controller: Controller,
    trim: TrimPoint,
    /// the autopilot's estimate of the thrust (trim throttle is held)
    thrust_n: f64,
    started: bool,
    last_sp: Setpoint,
    last_sp_time_s: f64,
    sp_timeout_s: f64,
    mode: FlightMode,
}

/// Wings-level gain of the setpoint-loss hold: p_s_ref = −K φ (1/s).
const FAILSAFE_ROLL_GAIN_PER_S: f64 = 1.5;
/// Largest roll-rate command of the hold (rad/s).
const FAILSAFE_MAX_PS_RADPS: f64 = 0.5;

impl DirectDriver {
    pub fn new(model: ControllerModel, params: &ParamSet, trim: &TrimPoint) -> Self {
        let gains = crate::params::gains(params);
        DirectDriver {
            controller: Controller::new(model, &gains),
            trim: *trim,
            thrust_n: trim.thrust_n,
            started: false,
            last_sp: Setpoint {
                alpha_rad: trim.alpha_rad,
                beta_rad: 0.0,
                ps_radps: 0.0,
            },
            last_sp_time_s: 0.0,
            sp_timeout_s: f64::from(params.req("FS_SP_TIMEOUT")),
            mode: FlightMode::Aero,
        }
    }
}

/// The controller's inputs from the sensors.
pub fn measurements(s: &SensorReadings, thrust_n: f64) -> Measurements {
    Measurements {
        alpha_rad: s.alpha_rad,
        beta_rad: s.beta_rad,
        omega_body_radps: s.omega_body_radps,
        roll_rad: s.roll_rad,
        pitch_rad: s.pitch_rad,
        airspeed_mps: s.airspeed_mps,
        altitude_m: s.altitude_m,
        thrust_n,
    }
}

impl Driver for DirectDriver {
    fn step(&mut self, sensors: &SensorReadings, setpoint: Option<&Setpoint>) -> DriverStep {
        let m = measurements(sensors, self.thrust_n);
        if !self.started {
            self.controller.reset(&m);
            self.started = true;
            self.last_sp_time_s = sensors.time_s;
        }
        if let Some(sp) = setpoint {
            self.last_sp = *sp;
            self.last_sp_time_s = sensors.time_s;
            self.mode = FlightMode::Aero;
        } else if sensors.time_s - self.last_sp_time_s >= self.sp_timeout_s {
            self.mode = FlightMode::Failsafe;
        }
        let sp = match self.mode {
            FlightMode::Aero => self.last_sp,
            FlightMode::Failsafe => Setpoint {
                alpha_rad: self.trim.alpha_rad,
                beta_rad: 0.0,
                ps_radps: (-FAILSAFE_ROLL_GAIN_PER_S * sensors.roll_rad)
                    .clamp(-FAILSAFE_MAX_PS_RADPS, FAILSAFE_MAX_PS_RADPS),
            },
        };
        let control = self.controller.step(&m, &sp);
        let [e, a, r] = control.surfaces_norm;
        DriverStep {
            commands: ActuatorCommands {
                elevator_norm: e,
                aileron_norm: a,
                rudder_norm: r,
                throttle: self.trim.throttle,
                omega_dot_stab_radps2: control.u_stab_radps2,
            },
            control,
            mode: self.mode,
            setpoint: sp,
        }
    }
}

/// Why a flight stopped early.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    pub t_s: f64,
    pub what: String,
}

/// A flown script.
#[derive(Debug, Clone)]
pub struct Flight {
    pub records: Vec<Record>,
    pub divergence: Option<Divergence>,
    pub trim: TrimPoint,
    /// simulated seconds flown
    pub sim_s: f64,
    /// wall-clock seconds of the lockstep loop alone
    pub wall_s: f64,
}

impl Flight {
    pub fn trim_values(&self) -> TrimValues {
        TrimValues {
            alpha_rad: self.trim.alpha_rad,
            pitch_rad: self.trim.theta_rad,
            airspeed_mps: self.trim.airspeed_mps,
        }
    }

    /// The criteria's view of the records.
    pub fn trace(&self) -> Trace {
        let mut t = Trace::with_capacity(self.records.len());
        for r in &self.records {
            t.t_s.push(r.t_s);
            for i in 0..3 {
                t.cmd[i].push(r.cmd[i]);
                t.u[i].push(r.u[i]);
            }
            t.r_alpha.push(r.alpha.r);
            t.r_beta.push(r.beta.r);
            t.alpha.push(r.alpha.y);
            t.beta.push(r.beta.y);
            t.ps.push(r.ps);
            t.roll.push(r.roll_meas);
            t.pitch.push(r.pitch_meas);
            t.airspeed.push(r.airspeed_meas);
            let stab = frames::body_to_stab_rates(r.alpha.y, &Vector3::from(r.omega_body_meas));
            t.qs.push(stab.y);
            t.rs.push(stab.z);
            t.alpha_hat.push(r.alpha.y_hat);
            t.beta_hat.push(r.beta.y_hat);
            t.qs_hat.push(r.alpha.rate_hat);
            t.rs_hat.push(-r.beta.rate_hat);
        }
        t
    }
}

/// Which failure ends a flight, if any, after this step.
fn check_divergence(plant: &Plant, s: &SensorReadings, out: &ControlOutput, fault_scripted: bool) -> Option<String> {
    let truth = plant.truth();
    let a = truth.alpha_rad();
    if !(a.is_finite() && truth.beta_rad().is_finite() && truth.omega_body_radps.iter().all(|v| v.is_finite())) {
        return Some("the plant state is not finite".to_string());
    }
    if plant.out_of_model() {
        let (lo, hi) = plant.airframe().aero.alpha_valid_range_rad();
        return Some(format!(
            "α = {:.1}° left the airframe's data ({:.0}..{:.0}°)",
            a.to_degrees(),
            lo.to_degrees(),
            hi.to_degrees()
        ));
    }
    if truth.beta_rad().abs() > crate::control::MAX_BETA_RAD {
        return Some(format!("|β| = {:.1}° beyond the model's range", truth.beta_rad().to_degrees()));
    }
    if !fault_scripted {
        if !(s.alpha_rad.is_finite() && s.beta_rad.is_finite()) {
            return Some("a sensor reads non-finite".to_string());
        }
        if let ControlStatus::HeldLastGood(why) = &out.status {
            return Some(format!("the controller held its last good command ({why})"));
        }
    }
    None
}

/// Fly a set-up script. `progress(sim_s)` is called every control step
/// between `progress_every` steps; it may look at the clock, the runner
/// does not (beyond timing the whole loop).
///
/// # Errors
/// The plant cannot be built (trim fails) or the airframe cannot be a
/// controller model.
pub fn fly(
    setup: &Setup,
    driver: Option<Box<dyn Driver>>,
    progress: &mut dyn FnMut(f64),
) -> Result<Flight, SetupError> {
    let mut plant = Plant::new(setup.airframe.clone(), setup.plant_options, &setup.trim)
        .map_err(|e| SetupError::Plant(e.to_string()))?;
    let trim = *plant.trim_point();
    let mut driver: Box<dyn Driver> = match driver {
        Some(d) => d,
        None => {
            let model = ControllerModel::from_airframe(&setup.airframe)
                .map_err(|e| SetupError::Airframe(e.to_string()))?;
            Box::new(DirectDriver::new(model, &setup.params, &trim))
        }
    };
    let script = &setup.script;
    let timeline = script.timeline.compile([trim.alpha_rad.to_degrees(), 0.0, 0.0]);
    let dt = 1.0 / setup.loop_hz;
    let steps = (script.duration_s * setup.loop_hz).round() as usize + 1;
    let fault_scripted = setup.plant_options.fault.is_some();
    let mut records = Vec::with_capacity(steps);
    let mut divergence = None;
    let progress_every = (setup.loop_hz as usize).max(1);
    let wall = std::time::Instant::now();
    for k in 0..steps {
        let t = k as f64 * dt;
        let s = plant.sensors();
        let [a, b, p] = timeline.at(t);
        let streaming = script.setpoints_stop_s.is_none_or(|stop| t < stop);
        let sp = Setpoint {
            alpha_rad: a,
            beta_rad: b,
            ps_radps: p,
        };
        let out = driver.step(&s, streaming.then_some(&sp));
        records.push(record(t, &plant, &s, &out));
        if let Some(what) = check_divergence(&plant, &s, &out.control, fault_scripted) {
            divergence = Some(Divergence { t_s: t, what });
            break;
        }
        if k + 1 == steps {
            break;
        }
        for _ in 0..setup.substeps {
            plant.step(&out.commands);
        }
        if k % progress_every == 0 {
            progress(t);
        }
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let sim_s = records.last().map_or(0.0, |r| r.t_s);
    Ok(Flight {
        records,
        divergence,
        trim,
        sim_s,
        wall_s,
    })
}

fn channel(t: &crate::control::ChannelTelemetry) -> ChannelRecord {
    ChannelRecord {
        r: t.r,
        r_dot: t.r_dot,
        r_ddot: t.r_ddot,
        y: t.y,
        y_hat: t.y_hat,
        rate_hat: t.rate_hat,
        f: t.f,
        f_prime: t.f_prime,
        z1: t.z1,
        z2: t.z2,
    }
}

fn record(t: f64, plant: &Plant, s: &SensorReadings, out: &DriverStep) -> Record {
    let truth = plant.truth();
    let (roll, pitch, _) = truth.euler_rad();
    let c = &out.control;
    let w = truth.omega_body_radps;
    let ws = truth.omega_stab_radps();
    let mut alpha = channel(&c.telemetry.alpha);
    let mut beta = channel(&c.telemetry.beta);
    // the law's telemetry is from the step it computed; a held step keeps the
    // old one, so show the measurement that was refused
    alpha.y = s.alpha_rad;
    beta.y = s.beta_rad;
    Record {
        t_s: t,
        mode: out.mode.code(),
        held: f64::from(u8::from(matches!(c.status, ControlStatus::HeldLastGood(_)))),
        cmd: [out.setpoint.alpha_rad, out.setpoint.beta_rad, out.setpoint.ps_radps],
        alpha,
        beta,
        ps: c.telemetry.ps_radps,
        alpha_true: truth.alpha_rad(),
        beta_true: truth.beta_rad(),
        omega_body_true: [w.x, w.y, w.z],
        omega_stab_true: [ws.x, ws.y, ws.z],
        roll_true: roll,
        pitch_true: pitch,
        airspeed_true: truth.airspeed_mps(),
        altitude_true: truth.altitude_m(),
        omega_body_meas: s.omega_body_radps,
        roll_meas: s.roll_rad,
        pitch_meas: s.pitch_rad,
        airspeed_meas: s.airspeed_mps,
        u: c.u_stab_radps2,
        surf_cmd: c.surfaces_rad,
        surf_pos: plant.effector_positions_rad(),
        throttle: out.commands.throttle,
    }
}
