//! The lockstep runner: each control step reads the plant's sensors, asks the
//! [`Driver`] for commands and advances the plant physics_hz / loop_hz steps.
//! Time is the plant's; nothing here reads a clock except the caller's
//! progress callback.
//!
//! The [`Driver`] is the one seam between this runner and whatever flies the
//! aircraft: the autopilot's vehicle logic (modes, failsafes, autothrottle,
//! telemetry) in [`super::autopilot_driver`].

use std::path::{Path, PathBuf};

use backstep_airframe::{trig, ActuatorCommands};
use backstep_sitl::{
    Airframe, FaultKind, FaultSpec, GustAxis, GustSpec, NoiseOptions, Plant, PlantOptions,
    SensorChannel, SensorReadings, TrimCondition, TrimPoint, TurbulenceLevel, TurbulenceSpec,
};

use super::metrics::{columns_of_all, TrimValues};
use super::record::Record;
use super::script::{FaultSensor, FaultType, GustAxisToml, Script, TurbulenceLevelToml};
use super::trace::{Signal, Trace, TraceRecorder, SIGNALS};
use crate::autopilot::vehicle::{custom_mode, Mode};
use crate::control::monitor::MonitorOutput;
use crate::control::reversion::ActiveLaw;
use crate::control::{ControlOutput, ControlStatus, Setpoint};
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
}

/// Resolve a script's files (relative to the script's folder) and options.
/// Parameters come from, in order: the table defaults, the script's `.parm`
/// file, its `[param_overrides]`, its `[rates]` and `[plant]` tables, and
/// last `cli` (name, value) pairs, e.g. `backstep fly --set` for sweeps.
///
/// # Errors
/// A parameter file or airframe that cannot be read, a bad combination of
/// rates, a plant option or parameter out of range.
pub fn setup(script: Script, cli: &[(String, f32)]) -> Result<Setup, SetupError> {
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
    if let Some(name) = &script.controller {
        let law =
            crate::control::laws::by_name(name).map_err(|e| bad("controller", e.to_string()))?;
        params
            .set("CTRL_LAW", law.code as f32)
            .map_err(|e| bad("controller", e.to_string()))?;
    }
    if let Some(hz) = script.loop_hz {
        params
            .set("LOOP_HZ", hz as f32)
            .map_err(|e| bad("rates.loop_hz", e.to_string()))?;
    }
    let mut loop_hz = f64::from(params.req("LOOP_HZ"));

    let airframe = match Airframe::builtin(&script.airframe) {
        Some(af) => af,
        None => {
            let p = dir.join(&script.airframe);
            Airframe::load(&p).map_err(|e| SetupError::Airframe(e.to_string()))?
        }
    };

    // the parameter set's SIM_* values (file, inline overrides), then the
    // script's [rates] and [plant] tables on top
    let mut o = crate::params::plant_options(&params);
    o.physics_hz = script.physics_hz.unwrap_or(o.physics_hz.max(loop_hz));
    if o.physics_hz < loop_hz && cli.is_empty() {
        return Err(bad(
            "rates.physics_hz",
            format!(
                "physics rate {} Hz is below the loop rate {loop_hz} Hz",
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
                FaultSensor::PitchGyro => SensorChannel::PitchGyro,
            },
            kind: match f.kind {
                FaultType::Stuck => FaultKind::Stuck,
                FaultType::Spike => FaultKind::Spike,
                FaultType::Nan => FaultKind::Nan,
                FaultType::Dropout => FaultKind::Dropout,
                FaultType::Drift => FaultKind::Drift,
            },
            start_s: f.start_s,
            duration_s: f.duration_s,
            magnitude: f.magnitude,
        });
    }
    if let Some(t) = p.turbulence {
        o.turbulence = Some(TurbulenceSpec {
            level: match t.level {
                TurbulenceLevelToml::Light => TurbulenceLevel::Light,
                TurbulenceLevelToml::Moderate => TurbulenceLevel::Moderate,
                TurbulenceLevelToml::Severe => TurbulenceLevel::Severe,
            },
            intensity_scale: t.intensity_scale,
        });
    }
    if let Some(g) = p.gust {
        o.gust = Some(GustSpec {
            axis: match g.axis {
                GustAxisToml::BodyX => GustAxis::BodyX,
                GustAxisToml::BodyY => GustAxis::BodyY,
                GustAxisToml::BodyZ => GustAxis::BodyZ,
                GustAxisToml::North => GustAxis::North,
                GustAxisToml::East => GustAxis::East,
                GustAxisToml::Down => GustAxis::Down,
            },
            start_s: g.start_s,
            length_m: g.length_m,
            magnitude_mps: g.magnitude_mps,
        });
    }
    // the plant options are parameters too (SIM_*): keep the set in step so
    // that summary.json lists what the plant really used
    for (_, spec, _) in ParamSet::defaults().iter() {
        if let Some(v) = backstep_sitl::sim_option_value(&o, spec.name) {
            params
                .set(spec.name, v as f32)
                .map_err(|e| bad("plant", e.to_string()))?;
        }
    }
    let trim = TrimCondition {
        mach: script.trim.mach,
        altitude_m: script.trim.altitude_m,
    };
    if !cli.is_empty() {
        for (name, value) in cli {
            params.set(name, *value).map_err(|e| SetupError::Script {
                file: "--set".to_string(),
                line: 0,
                field: name.clone(),
                message: e.to_string(),
            })?;
        }
        o = crate::params::plant_options(&params);
        loop_hz = f64::from(params.req("LOOP_HZ"));
        if o.physics_hz < loop_hz {
            return Err(bad(
                "SIM_PHYS_HZ",
                format!(
                    "physics rate {} Hz is below the loop rate {loop_hz} Hz",
                    o.physics_hz
                ),
            ));
        }
    }
    crate::params::control_law(&params).map_err(|e| bad("CTRL_LAW", e.to_string()))?;
    Ok(Setup {
        params,
        params_file,
        airframe,
        plant_options: o,
        trim,
        loop_hz,
        script,
    })
}

/// One control step's result from a driver (the law's output lent by it
/// until its next step).
#[derive(Debug, Clone, Copy)]
pub struct DriverStep<'a> {
    pub commands: ActuatorCommands,
    pub control: &'a ControlOutput,
    pub mode: Mode,
    /// the law the healthy sensors allow
    pub law: ActiveLaw,
    /// the sensor monitors' result (`None` for a driver without them)
    pub monitor: Option<MonitorOutput>,
    /// the sensors failed (latched): bit `Sensor::index` for each
    pub failed: u8,
    /// the setpoint the law was given (the script's, or the failsafe's)
    pub setpoint: Setpoint,
}

/// The seam between the lockstep runner and whatever flies the aircraft.
pub trait Driver {
    /// One control step. `setpoint` is `None` when no new setpoint arrived
    /// this step (between two of the stream's, or after it stopped).
    fn step(&mut self, sensors: &SensorReadings, setpoint: Option<&Setpoint>) -> DriverStep<'_>;

    /// The names of the law's signals in [`ControlOutput::signals`].
    fn signal_names(&self) -> &'static [&'static str];

    /// The telemetry recorded so far as `.tlog` bytes (empty if none).
    fn take_tlog(&mut self) -> Vec<u8> {
        Vec::new()
    }
}

/// The driver a flight uses: the autopilot's vehicle logic, its trim the
/// controller model's at the script's trim condition.
///
/// # Errors
/// The airframe cannot serve as the controller's model, or the model has
/// no trim there.
pub fn default_driver(setup: &Setup, tlog: bool) -> Result<Box<dyn Driver>, SetupError> {
    super::autopilot_driver::AutopilotDriver::new(
        &setup.airframe,
        setup.params.clone(),
        &setup.trim,
        tlog,
    )
    .map(|d| Box::new(d) as Box<dyn Driver>)
    .map_err(|e| SetupError::Airframe(format!("{e:#}")))
}

/// Why a flight stopped early.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    pub t_s: f64,
    pub what: String,
}

/// What a flight keeps besides the criteria's [`Trace`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Keep {
    /// every control step's [`Record`] (run.csv); without it only an evenly
    /// thinned set for the plots is kept
    pub records: bool,
    /// the autopilot's telemetry as a `.tlog`
    pub tlog: bool,
}

impl Keep {
    pub const ALL: Keep = Keep {
        records: true,
        tlog: true,
    };
}

/// Records kept at an even stride that doubles whenever the buffer fills,
/// so that any flight length leaves between `cap / 2` and `cap` of them
/// (plus the last): enough for a plot, little memory.
#[derive(Debug, Clone)]
struct Thinned {
    cap: usize,
    stride: usize,
    seen: usize,
    /// the next step to keep (a multiple of the stride): no division per step
    next: usize,
    kept: Vec<Record>,
}

impl Thinned {
    fn new(cap: usize) -> Self {
        Self {
            cap: cap.max(2),
            stride: 1,
            seen: 0,
            next: 0,
            kept: super::resident_vec(cap.max(2)),
        }
    }

    /// Whether this step (the next one counted) is to be kept: if so, hand
    /// its record to [`Self::keep`].
    fn take(&mut self) -> bool {
        let k = self.seen;
        self.seen += 1;
        if k < self.next {
            return false;
        }
        // k is a multiple of the stride
        if self.kept.len() == self.cap {
            let mut i = 0;
            self.kept.retain(|_| {
                i += 1;
                i % 2 == 1
            });
            self.stride *= 2;
            if !k.is_multiple_of(self.stride) {
                // an odd multiple of the old stride: the next even one
                self.next = k + self.stride / 2;
                return false;
            }
        }
        self.next = k + self.stride;
        true
    }

    fn keep(&mut self, r: Record) {
        self.kept.push(r);
    }

    /// The kept records, ending with `last` (the flight's last step).
    fn finish(mut self, last: Option<Record>) -> Vec<Record> {
        if let Some(l) = last {
            if self.kept.last().is_none_or(|k| k.t_s < l.t_s) {
                self.kept.push(l);
            }
        }
        self.kept
    }
}

/// Records kept for the plots when not every step is kept (about
/// [`super::plot`]'s points per series).
const PLOT_RECORDS: usize = 4096;

/// A flown script.
#[derive(Debug, Clone)]
pub struct Flight {
    /// every control step ([`Keep::records`]), else empty
    pub records: Vec<Record>,
    /// without [`Keep::records`], an evenly thinned set for the plots
    pub thinned: Vec<Record>,
    /// the signals the script's criteria read, every control step
    pub trace: Trace,
    /// control steps flown
    pub steps: usize,
    pub divergence: Option<Divergence>,
    pub trim: TrimPoint,
    /// simulated seconds flown
    pub sim_s: f64,
    /// wall-clock seconds of the lockstep loop alone
    pub wall_s: f64,
    /// the autopilot's telemetry as `.tlog` bytes (empty when not asked for)
    pub tlog: Vec<u8>,
    /// the names of the law's signals in each [`Record::law`]
    pub signal_names: &'static [&'static str],
}

impl Flight {
    /// The records the plots draw: every step's, or the thinned set.
    pub fn plot_records(&self) -> &[Record] {
        if self.records.is_empty() {
            &self.thinned
        } else {
            &self.records
        }
    }

    pub fn trim_values(&self) -> TrimValues {
        TrimValues {
            alpha_rad: self.trim.alpha_rad,
            pitch_rad: self.trim.theta_rad,
            airspeed_mps: self.trim.airspeed_mps,
        }
    }
}

/// A law-provided [`Signal`] the law publishes: where it sits in the
/// law's signals, and the sign it is taken with.
#[derive(Debug, Clone, Copy)]
struct LawSource {
    signal: Signal,
    index: usize,
    sign: f64,
}

/// The law-provided signals the law publishes, resolved once per flight by
/// name (those it does not publish stay NaN in the trace).
fn law_sources(names: &[&str]) -> Vec<LawSource> {
    Signal::ALL
        .into_iter()
        .filter_map(|signal| {
            let (name, sign) = signal.law_source()?;
            let index = names.iter().position(|n| *n == name)?;
            Some(LawSource {
                signal,
                index,
                sign,
            })
        })
        .collect()
}

/// Append one control step to the criteria's trace: what the sensors read,
/// what the vehicle commanded and what the law published. The
/// stability-axis rates are the controller's, resolved from the same
/// sample ([`ControlOutput::omega_stab_radps`]).
fn push_trace(
    t: &mut TraceRecorder,
    law: &[LawSource],
    s: &SensorReadings,
    out: &DriverStep,
    air: &TrueAir,
) {
    t.push(trace_row(law, s, out, air));
}

/// One control step's row of the trace, one store per signal (a `match`
/// on each signal of the list, mapped over it, cost a call and a jump per
/// signal): the law's signals where [`Signal::law_source`] names them
/// (NaN for a law that does not publish the name), every other signal
/// from the sample, the command and the vehicle.
fn trace_row(
    law: &[LawSource],
    s: &SensorReadings,
    out: &DriverStep,
    air: &TrueAir,
) -> [f64; SIGNALS] {
    let c = out.control;
    let mut row = [f64::NAN; SIGNALS];
    for l in law {
        row[l.signal.index()] = l.sign * c.signals[l.index];
    }
    let [ps, qs, rs] = c.omega_stab_radps;
    let [u1, u2, u3] = c.u_stab_radps2;
    let [elevator, aileron, rudder] = c.surfaces_rad;
    let mut set = |sig: Signal, v: f64| row[sig.index()] = v;
    set(Signal::Time, s.time_s);
    set(Signal::CmdAlpha, out.setpoint.alpha_rad);
    set(Signal::CmdBeta, out.setpoint.beta_rad);
    set(Signal::CmdPs, out.setpoint.ps_radps);
    set(Signal::Alpha, s.alpha_rad);
    set(Signal::Beta, s.beta_rad);
    set(Signal::Ps, ps);
    set(Signal::Qs, qs);
    set(Signal::Rs, rs);
    set(Signal::Roll, s.roll_rad);
    set(Signal::Pitch, s.pitch_rad);
    set(Signal::Airspeed, s.airspeed_mps);
    set(Signal::U1, u1);
    set(Signal::U2, u2);
    set(Signal::U3, u3);
    set(Signal::Elevator, elevator);
    set(Signal::Aileron, aileron);
    set(Signal::Rudder, rudder);
    set(Signal::Mode, f64::from(custom_mode(out.mode, out.law)));
    set(Signal::Law, f64::from(out.law.code()));
    set(Signal::Failed, f64::from(out.failed));
    set(Signal::AlphaTrue, air.alpha_rad);
    set(Signal::BetaTrue, air.beta_rad);
    if let Some(m) = &out.monitor {
        set(Signal::ResAlpha, m.residuals.alpha_rad);
        set(Signal::ResBeta, m.residuals.beta_rad);
        set(Signal::ResGyro, m.residuals.gyro_rad);
    }
    row
}

/// A law pinned at a limit this long (every step saturated, or chattering
/// between the two limits) has lost the aircraft.
pub const SATURATED_DIVERGENCE_S: f64 = 0.5;

/// Counts how long each axis of u has been saturated without a break.
#[derive(Debug, Clone, Default)]
struct SaturationWatch {
    since_s: [Option<f64>; 3],
}

impl SaturationWatch {
    fn check(&mut self, t: f64, out: &ControlOutput, limits: &[f64; 3]) -> Option<String> {
        const AXES: [&str; 3] = ["u1 (roll)", "u2 (pitch)", "u3 (yaw)"];
        for i in 0..3 {
            if out.u_saturated[i] {
                let since = *self.since_s[i].get_or_insert(t);
                if t - since >= SATURATED_DIVERGENCE_S {
                    return Some(format!(
                        "{} pinned at its limit ±{} rad/s² for {SATURATED_DIVERGENCE_S} s (since t = {since:.4} s): \
                         the loop is unstable at this sampling rate or has lost control authority",
                        AXES[i], limits[i]
                    ));
                }
            } else {
                self.since_s[i] = None;
            }
        }
        None
    }
}

/// The plant's true air data at one step, each computed once (an atan2 or
/// an asin apiece): the record and the divergence checks both read them.
#[derive(Debug, Clone, Copy)]
struct TrueAir {
    alpha_rad: f64,
    beta_rad: f64,
    airspeed_mps: f64,
}

impl TrueAir {
    fn of(plant: &Plant) -> Self {
        let (airspeed_mps, alpha_rad, beta_rad) = plant.true_air_data();
        Self {
            alpha_rad,
            beta_rad,
            airspeed_mps,
        }
    }
}

/// Which failure ends a flight, if any, after this step.
fn check_divergence(
    plant: &Plant,
    air: &TrueAir,
    s: &SensorReadings,
    out: &DriverStep,
    fault_scripted: bool,
) -> Option<String> {
    let c = &out.commands;
    if !(c.elevator_norm + c.aileron_norm + c.rudder_norm + c.throttle).is_finite() {
        return Some("a non-finite actuator command".to_string());
    }
    let out = out.control;
    let truth = plant.truth();
    let a = air.alpha_rad;
    let w = &truth.omega_body_radps;
    // a finite sum clears all five at once (one that overflows is settled
    // term by term)
    let sum = a + air.beta_rad + w.x + w.y + w.z;
    if !sum.is_finite()
        && ![a, air.beta_rad, w.x, w.y, w.z]
            .iter()
            .all(|v| v.is_finite())
    {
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
    if air.beta_rad.abs() > crate::control::MAX_BETA_RAD {
        return Some(format!(
            "|β| = {:.1}° beyond the model's range",
            air.beta_rad.to_degrees()
        ));
    }
    let vanes_finite = s.alpha_rad.is_finite() && s.beta_rad.is_finite();
    if !(fault_scripted || vanes_finite) {
        return Some("a sensor reads non-finite".to_string());
    }
    // a failed sensor has its stand-in: holding the last command on a
    // statically unstable airframe loses it, whatever the fault
    if let ControlStatus::HeldLastGood(why) = &out.status {
        return Some(format!("the controller held its last good command ({why})"));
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
pub fn fly(setup: &Setup, keep: Keep, progress: &mut dyn FnMut(f64)) -> Result<Flight, SetupError> {
    let mut plant = Plant::new(setup.airframe.clone(), setup.plant_options, &setup.trim)
        .map_err(|e| SetupError::Plant(e.to_string()))?;
    let trim = *plant.trim_point();
    let mut driver = default_driver(setup, keep.tlog)?;
    let signal_names = driver.signal_names();
    let law = law_sources(signal_names);
    let script = &setup.script;
    let timeline = script
        .timeline
        .compile([trim.alpha_rad.to_degrees(), 0.0, 0.0]);
    let dt = 1.0 / setup.loop_hz;
    let steps = (script.duration_s * setup.loop_hz).round() as usize + 1;
    let fault_scripted = setup.plant_options.fault.is_some();
    let mut records = super::resident_vec(if keep.records { steps } else { 0 });
    let mut thinned = Thinned::new(if keep.records { 0 } else { PLOT_RECORDS });
    let mut trace = TraceRecorder::new(steps, columns_of_all(&script.criteria));
    let mut last = None;
    let mut divergence = None;
    let mut saturation = SaturationWatch::default();
    let u_limits = crate::params::gains(&setup.params).u_max_radps2;
    let progress_every = (setup.loop_hz as usize).max(1);
    let mut next_progress = 0;
    let sp_period_s = 1.0 / script.setpoint_rate_hz;
    let mut next_send_s = 0.0;
    let wall = std::time::Instant::now();
    for k in 0..steps {
        let s = plant.sensors();
        // the plant's clock: with a physics rate that is not a multiple of
        // the loop rate (1 kHz / 400 Hz) control steps are 2 or 3 physics
        // steps apart (`Plant::advance_to`, as in the autopilot's own plant
        // adapter)
        let t = s.time_s;
        let streaming = script.setpoints_stop_s.is_none_or(|stop| t < stop);
        // the stream a ground station sends: the timeline sampled at its rate
        let send = streaming && t >= next_send_s - 1e-9;
        let sp = if send {
            next_send_s += sp_period_s;
            let [a, b, p] = timeline.at(t);
            Some(Setpoint {
                alpha_rad: a,
                beta_rad: b,
                ps_radps: p,
            })
        } else {
            None
        };
        let out = driver.step(&s, sp.as_ref());
        let air = TrueAir::of(&plant);
        push_trace(&mut trace, &law, &s, &out, &air);
        if let Some(what) = check_divergence(&plant, &air, &s, &out, fault_scripted)
            .or_else(|| saturation.check(t, out.control, &u_limits))
        {
            divergence = Some(Divergence { t_s: t, what });
        }
        let final_step = divergence.is_some() || k + 1 == steps;
        // the full record (truth, effectors) only where it is kept; every
        // step's goes straight into the buffer (a copy of it held aside each
        // step had cost a quarter of the records' time)
        if keep.records {
            records.push(record(t, &plant, &air, &s, &out));
            if final_step {
                last = records.last().copied();
            }
        } else {
            let kept = thinned.take();
            if kept || final_step {
                let rec = record(t, &plant, &air, &s, &out);
                if kept {
                    thinned.keep(rec);
                }
                last = Some(rec);
            }
        }
        if final_step {
            break;
        }
        plant.advance_to(&out.commands, (k + 1) as f64 * dt);
        if k == next_progress {
            next_progress += progress_every;
            progress(t);
        }
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let sim_s = last.map_or(0.0, |r| r.t_s);
    let thinned = if keep.records {
        Vec::new()
    } else {
        thinned.finish(last)
    };
    Ok(Flight {
        steps: trace.len(),
        records,
        thinned,
        trace: trace.finish(),
        divergence,
        trim,
        sim_s,
        wall_s,
        tlog: driver.take_tlog(),
        signal_names,
    })
}

fn record(t: f64, plant: &Plant, air: &TrueAir, s: &SensorReadings, out: &DriverStep) -> Record {
    let truth = plant.truth();
    let (roll, pitch, _) = plant.true_euler_rad();
    let c = &out.control;
    let w = truth.omega_body_radps;
    // AircraftState::omega_stab_radps, on the α already at hand
    let (sin_a, cos_a) = trig::sin_cos(air.alpha_rad);
    let ws = [w.x * cos_a + w.z * sin_a, w.y, -w.x * sin_a + w.z * cos_a];
    Record {
        t_s: t,
        mode: f64::from(custom_mode(out.mode, out.law)),
        active_law: f64::from(out.law.code()),
        failed: f64::from(out.failed),
        residuals: out.monitor.map_or([f64::NAN; 5], |m| {
            let r = m.residuals;
            [
                r.alpha_rad,
                r.beta_rad,
                r.airspeed_mps,
                r.gyro_rad,
                r.gyro_observer_radps,
            ]
        }),
        limits: out.monitor.map_or([f64::NAN; 3], |m| {
            let l = m.limits;
            [l.alpha_rad, l.beta_rad, l.airspeed_mps]
        }),
        held: f64::from(u8::from(matches!(c.status, ControlStatus::HeldLastGood(_)))),
        cmd: [
            out.setpoint.alpha_rad,
            out.setpoint.beta_rad,
            out.setpoint.ps_radps,
        ],
        law: c.signals,
        alpha_true: air.alpha_rad,
        beta_true: air.beta_rad,
        omega_body_true: [w.x, w.y, w.z],
        omega_stab_true: ws,
        roll_true: roll,
        pitch_true: pitch,
        airspeed_true: air.airspeed_mps,
        altitude_true: truth.altitude_m(),
        omega_body_meas: s.omega_body_radps,
        roll_meas: s.roll_rad,
        pitch_meas: s.pitch_rad,
        airspeed_meas: s.airspeed_mps,
        u: c.u_stab_radps2,
        // what the vehicle sent the actuators (the law's command after the
        // bumpless slew of a law change), not the law's own
        surf_cmd: {
            let a = &plant.airframe().actuators;
            let k = &out.commands;
            [
                a.elevator.norm_to_rad(k.elevator_norm),
                a.aileron.norm_to_rad(k.aileron_norm),
                a.rudder.norm_to_rad(k.rudder_norm),
            ]
        },
        surf_pos: plant.effector_positions_rad(),
        throttle: out.commands.throttle,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t_s: f64) -> Record {
        Record {
            t_s,
            ..Record::default()
        }
    }

    /// Every signal that no law provides is recorded from the step (none
    /// is left at its NaN fill), and the law's come from its signals by
    /// name, with their sign.
    #[test]
    fn a_trace_row_records_every_signal() {
        let sensors = SensorReadings {
            time_s: 1.5,
            alpha_rad: 0.1,
            beta_rad: 0.01,
            airspeed_mps: 170.0,
            altitude_m: 1000.0,
            omega_body_radps: [0.1, 0.2, 0.3],
            roll_rad: 0.2,
            pitch_rad: 0.05,
            yaw_rad: 0.0,
            quaternion: [1.0, 0.0, 0.0, 0.0],
            position_ned_m: [0.0; 3],
            velocity_ned_mps: [0.0; 3],
            accel_body_mps2: [0.0; 3],
            mach: 0.5,
            fresh: true,
        };
        let mut control = ControlOutput::neutral();
        control.signals[1] = 0.25;
        let step = DriverStep {
            commands: ActuatorCommands::default(),
            control: &control,
            mode: Mode::Aero,
            law: ActiveLaw::Alternate,
            failed: 1,
            monitor: Some(MonitorOutput {
                verdicts: Default::default(),
                residuals: crate::control::monitor::Residuals::default(),
                limits: crate::control::monitor::AirDataLimits {
                    alpha_rad: 0.4,
                    beta_rad: 0.4,
                    airspeed_mps: 10.0,
                },
                synthesis: crate::control::monitor::AirSynthesis {
                    alpha_rad: 0.1,
                    beta_rad: 0.0,
                    airspeed_mps: 170.0,
                },
                attitude_rad: [0.2, 0.05],
            }),
            setpoint: Setpoint {
                alpha_rad: 0.1,
                beta_rad: 0.0,
                ps_radps: 0.0,
            },
        };
        let names = ["unrelated", "minus_rs_hat_radps"];
        let air = TrueAir {
            alpha_rad: 0.11,
            beta_rad: 0.0,
            airspeed_mps: 170.0,
        };
        let row = trace_row(&law_sources(&names), &sensors, &step, &air);
        for sig in Signal::ALL {
            let v = row[sig.index()];
            match sig {
                Signal::RsHat => assert_eq!(v, -0.25),
                _ if sig.law_source().is_some() => assert!(v.is_nan(), "{sig:?}"),
                _ => assert!(v.is_finite(), "{sig:?} not recorded"),
            }
        }
        assert_eq!(row[Signal::Time.index()], 1.5);
        assert_eq!(row[Signal::Airspeed.index()], 170.0);
        assert_eq!(row[Signal::AlphaTrue.index()], 0.11);
        // the law's code in the sub-mode byte of the one mode code
        assert_eq!(row[Signal::Mode.index()], 1.0 + 256.0);
        assert_eq!(row[Signal::Law.index()], 1.0);
    }

    /// The countdown in `Thinned::take` keeps exactly the steps that the
    /// plain rule does: k is kept when it is a multiple of the stride, after
    /// the stride doubled on a full buffer.
    #[test]
    fn thinned_keeps_the_multiples_of_its_stride() {
        for cap in [2usize, 3, 8, 64] {
            let mut th = Thinned::new(cap);
            let (mut stride, mut kept) = (1usize, Vec::<usize>::new());
            for k in 0..5000 {
                let plain = if k % stride == 0 {
                    if kept.len() == cap {
                        let mut i = 0;
                        kept.retain(|_| {
                            i += 1;
                            i % 2 == 1
                        });
                        stride *= 2;
                    }
                    k % stride == 0
                } else {
                    false
                };
                if plain {
                    kept.push(k);
                }
                assert_eq!(th.take(), plain, "cap {cap}, step {k}");
                if plain {
                    th.keep(at(k as f64));
                }
            }
        }
    }

    #[test]
    fn thinned_records_are_evenly_spaced_bounded_and_end_with_the_last() {
        const CAP: usize = 64;
        for n in [1usize, 5, CAP - 1, CAP, CAP + 1, 1000, 4099] {
            let mut th = Thinned::new(CAP);
            for k in 0..n {
                if th.take() {
                    th.keep(at(k as f64));
                }
            }
            let kept = th.finish(Some(at((n - 1) as f64)));
            let times: Vec<usize> = kept.iter().map(|r| r.t_s as usize).collect();
            assert_eq!(times.first(), Some(&0), "n = {n}");
            assert_eq!(
                times.last(),
                Some(&(n - 1)),
                "n = {n}: ends with the last step"
            );
            assert!(kept.len() <= CAP + 1, "n = {n}: {} kept", kept.len());
            if n >= CAP {
                assert!(kept.len() > CAP / 2, "n = {n}: {} kept", kept.len());
            } else {
                assert_eq!(kept.len(), n, "short flights keep every step");
            }
            // one stride between all kept points but the appended last one
            let body = &times[..times.len() - 1];
            if body.len() >= 2 {
                let stride = body[1] - body[0];
                assert!(body.windows(2).all(|w| w[1] - w[0] == stride), "n = {n}");
                assert!(n - 1 - body[body.len() - 1] <= stride, "n = {n}");
            }
        }
    }
}
