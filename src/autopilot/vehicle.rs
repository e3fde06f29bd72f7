//! The vehicle logic around the control law: modes, arming, setpoint
//! validation, failsafes and the autothrottle. Time is the plant's simulated
//! time carried by each sensor frame; nothing here reads a clock or a socket.

use anyhow::Context;
use backstep_airframe::ActuatorCommands;

use crate::control::laws::direct::{Direct, DirectGains};
use crate::control::monitor::{MonitorGains, MonitorInput, MonitorOutput, Monitors, Sensor};
use crate::control::reversion::{ActiveLaw, Event, Events, Reversion};
use crate::control::{
    ControlLaw, ControlOutput, ControlStatus, Controller, ControllerModel, Measurements, Setpoint,
    TrimCondition, MAX_SIGNALS,
};
use crate::link::dialect::{apm, backstep, Msg};
use crate::link::gcs::{ack, VehicleRequest};
use crate::link::hil::{self, DecodedSensors, SensorFrame};
use crate::link::param_server::statustext;
use crate::params::{self, ParamSet};

use super::auto::{mission_current, AutoFlight};
use super::autothrottle::Autothrottle;
use crate::link::mission::MissionPlan;

/// Flight modes: the low byte of HEARTBEAT.custom_mode (the second byte
/// is the active law, [`SUB_MODE_SHIFT`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Effectors from MANUAL_CONTROL around trim, no stabilisation.
    Manual = 0,
    /// Track the GCS setpoints (α, β, p_s).
    Aero = 1,
    /// Hold trim α, β = 0, wings level, trim throttle.
    Failsafe = 2,
    /// Fly the uploaded mission's timeline (`autopilot::auto`), then AERO
    /// holding its last references.
    Auto = 3,
}

/// HEARTBEAT.custom_mode = mode | law << SUB_MODE_SHIFT: the second byte
/// is the sub-mode, the law the vehicle flies (0 NORMAL, 1 ALTERNATE,
/// 2 DIRECT; [`ActiveLaw`]). One code: run.csv's `mode` column is the same
/// number. SET_MODE reads the low byte alone.
pub const SUB_MODE_SHIFT: u32 = 8;

/// The custom_mode of `mode` flying `law`.
pub fn custom_mode(mode: Mode, law: ActiveLaw) -> u32 {
    mode as u32 | u32::from(law.code()) << SUB_MODE_SHIFT
}

impl Mode {
    /// The mode of a custom_mode (its low byte; the sub-mode is the
    /// vehicle's, not the ground station's, to choose).
    pub fn from_custom(v: u32) -> Option<Mode> {
        match v & 0xff {
            0 => Some(Mode::Manual),
            1 => Some(Mode::Aero),
            2 => Some(Mode::Failsafe),
            3 => Some(Mode::Auto),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Mode::Manual => "MANUAL",
            Mode::Aero => "AERO",
            Mode::Failsafe => "FAILSAFE",
            Mode::Auto => "AUTO",
        }
    }
}

/// The law's signal the gyro's q is replaced by when the gyro is failed.
const QS_HAT: &str = "qs_hat_radps";

/// Wings-level gain in FAILSAFE: p_s_ref = −K φ (1/s).
const WINGS_LEVEL_GAIN_PER_S: f64 = 2.0;
/// Airspeed targets MAV_CMD_DO_CHANGE_SPEED accepts (m/s).
const SPEED_RANGE_MPS: (f64, f64) = (50.0, 400.0);

/// Trim and engine facts the vehicle logic needs, from the controller's
/// own model ([`ControllerModel::trim`]), never from the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimInfo {
    pub alpha_rad: f64,
    pub airspeed_mps: f64,
    pub commands: ActuatorCommands,
    pub max_thrust_n: f64,
    pub engine_tau_s: f64,
}

/// The values the vehicle logic reads from its parameters, converted once
/// when the parameters change instead of looked up by name every step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Limits {
    alpha_min_rad: f64,
    alpha_max_rad: f64,
    beta_max_rad: f64,
    ps_max_rad: f64,
    sp_timeout_s: f64,
    /// surface rate limit across a law transition (rad/s)
    slew_radps: f64,
    /// how long after a transition it applies (s)
    slew_s: f64,
    recover_s: f64,
    loop_hz: f64,
    /// the control period 1 / LOOP_HZ
    dt_s: f64,
}

impl Limits {
    fn of(p: &ParamSet) -> Self {
        let deg = |name: &str| p.num(name).to_radians();
        let loop_hz = p.num("LOOP_HZ");
        Self {
            alpha_min_rad: deg("ALPHA_MIN"),
            alpha_max_rad: deg("ALPHA_MAX"),
            beta_max_rad: deg("BETA_MAX"),
            ps_max_rad: deg("PS_MAX"),
            sp_timeout_s: p.num("FS_SP_TIMEOUT"),
            slew_radps: deg("FD_SLEW"),
            slew_s: p.num("FD_SLEW_S"),
            recover_s: p.num("FD_RECOVER_S"),
            loop_hz,
            dt_s: 1.0 / loop_hz,
        }
    }
}

/// One step's result. The law's full output (u, surfaces, telemetry) of
/// the same step is [`Vehicle::output`], which lends the controller's own
/// copy rather than this struct keeping a second one.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepResult {
    pub sensors: DecodedSensors,
    pub commands: ActuatorCommands,
    /// The setpoint the controller tracked this step.
    pub setpoint: Setpoint,
    /// the sensor frame's stamp, which the HIL answer repeats
    /// ([`Vehicle::answer`])
    pub time_usec: u64,
}

/// Modes, failsafes, setpoints and the controller.
pub struct Vehicle {
    params: ParamSet,
    /// derived from `params`, kept in step by [`Self::apply_params`]
    limits: Limits,
    controller: Controller<Box<dyn ControlLaw>>,
    /// the CTRL_LAW code of the law flying
    law_code: f64,
    trim: TrimInfo,
    mode: Mode,
    armed: bool,
    setpoint: Setpoint,
    /// Stream deadline (sim s); `None` while no stream is expected.
    sp_deadline_s: Option<f64>,
    clamp_reported: bool,
    nan_reported: bool,
    manual: Option<apm::MANUAL_CONTROL_DATA>,
    autothrottle: Autothrottle,
    failsafe_reason: Option<String>,
    sensors_ok: bool,
    started: bool,
    /// Re-start observers and prefilters on the next good frame (bumpless
    /// entry from MANUAL).
    pending_reset: bool,
    now_s: f64,
    held_steps: u64,
    held_reported: bool,
    outbox: Vec<Msg>,
    requested: Vec<u32>,
    /// the last step's result, which [`Self::step`] lends out
    last: StepResult,
    /// the DIRECT law, flown when no air data can be trusted
    direct: Controller<Direct>,
    /// the output of a DIRECT step as [`Self::output`] lends it: the
    /// flying law's signal names do not apply, its signals are NaN
    direct_shown: ControlOutput,
    monitors: Monitors,
    reversion: Reversion,
    /// the monitors' result of the last step
    monitored: Option<MonitorOutput>,
    /// where the flying law publishes q̂_s (the gyro's stand-in)
    qs_hat_index: Option<usize>,
    /// surfaces move at most FD_SLEW until then (sim s), after a law
    /// transition
    slew_until_s: f64,
    /// the last good altitude (a non-finite one is replaced by it)
    altitude_m: f64,
    /// the uploaded mission, flown in AUTO
    mission: MissionPlan,
    /// the mission being flown (AUTO)
    auto: Option<AutoFlight>,
    /// the item AUTO starts at (MISSION_SET_CURRENT)
    mission_item: u16,
    /// the last AUTO flight flew the mission to its end: MISSION_CURRENT
    /// says COMPLETE until a new mission, a new current item or the next AUTO
    mission_complete: bool,
}

impl Vehicle {
    /// The vehicle flying the law `CTRL_LAW` names on `model`, with the
    /// trim of that model at `cond` as its FAILSAFE and MANUAL reference.
    ///
    /// # Errors
    /// An unknown CTRL_LAW, or no trim of the model at `cond`.
    pub fn new(
        model: ControllerModel,
        params: ParamSet,
        cond: &TrimCondition,
    ) -> anyhow::Result<Self> {
        let t = model
            .trim(cond)
            .with_context(|| format!("trimming the controller's model {}", model.name))?;
        let trim = TrimInfo {
            alpha_rad: t.alpha_rad,
            airspeed_mps: t.airspeed_mps,
            commands: t.commands,
            max_thrust_n: model.engine.max_thrust_n,
            engine_tau_s: model.engine.tau_s,
        };
        let spec = params::control_law(&params)?;
        let direct = Direct::new(DirectGains::from_params(&params)?);
        let mut direct = Controller::new(model.clone(), direct);
        let mut controller = Controller::new(model, (spec.build)(&params)?);
        controller.set_model_scales(&params::model_scales(&params));
        direct.set_model_scales(&params::model_scales(&params));
        let monitors = Monitors::new(MonitorGains::from_params(&params)?);
        Ok(Self {
            qs_hat_index: controller.signal_index(QS_HAT),
            direct,
            direct_shown: ControlOutput::neutral(),
            monitors,
            reversion: Reversion::new(params.num("FD_RECOVER_S")),
            monitored: None,
            slew_until_s: f64::NEG_INFINITY,
            altitude_m: cond.altitude_m,
            autothrottle: Autothrottle::new(&trim, &params),
            law_code: f64::from(spec.code),
            setpoint: Setpoint {
                alpha_rad: trim.alpha_rad,
                beta_rad: 0.0,
                ps_radps: 0.0,
            },
            limits: Limits::of(&params),
            params,
            controller,
            trim,
            mode: Mode::Aero,
            armed: true,
            sp_deadline_s: None,
            clamp_reported: false,
            nan_reported: false,
            manual: None,
            failsafe_reason: None,
            sensors_ok: true,
            started: false,
            pending_reset: false,
            now_s: 0.0,
            held_steps: 0,
            held_reported: false,
            outbox: Vec::new(),
            requested: Vec::new(),
            last: StepResult {
                commands: trim.commands,
                ..StepResult::default()
            },
            mission: MissionPlan::default(),
            auto: None,
            mission_item: 0,
            mission_complete: false,
        })
    }

    /// The trim the vehicle holds in FAILSAFE (the controller model's).
    pub fn trim(&self) -> &TrimInfo {
        &self.trim
    }

    /// The name of the law flying.
    pub fn law_name(&self) -> &'static str {
        self.controller.law().name()
    }

    /// The law's signal names, the order of [`ControlOutput::signals`].
    pub fn signal_names(&self) -> &'static [&'static str] {
        self.controller.signal_names()
    }

    /// The last step's value of the law's signal `name` (`None` when the
    /// law does not publish it).
    pub fn signal(&self, name: &str) -> Option<f64> {
        self.controller
            .signal_index(name)
            .map(|i| self.output().signals[i])
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn armed(&self) -> bool {
        self.armed
    }

    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// The control loop's rate, LOOP_HZ.
    pub fn loop_hz(&self) -> f64 {
        self.limits.loop_hz
    }

    pub fn failsafe_reason(&self) -> Option<&str> {
        self.failsafe_reason.as_deref()
    }

    /// Whether every monitored sensor is trusted.
    pub fn sensors_ok(&self) -> bool {
        self.sensors_ok
    }

    /// Whether the monitors trust `s` (not latched failed).
    pub fn sensor_trusted(&self, s: Sensor) -> bool {
        self.reversion.trusted(s)
    }

    /// The sensors failed (latched): bit [`Sensor::index`] set for each.
    pub fn failed_mask(&self) -> u8 {
        Sensor::ALL
            .iter()
            .filter(|s| !self.reversion.trusted(**s))
            .fold(0, |m, s| m | 1 << s.index())
    }

    /// The law the healthy sensors allow, flying now.
    pub fn active_law(&self) -> ActiveLaw {
        self.reversion.law()
    }

    /// HEARTBEAT.custom_mode: the mode and, in its second byte, the law.
    pub fn custom_mode(&self) -> u32 {
        custom_mode(self.mode, self.reversion.law())
    }

    /// The monitors' result of the last step (`None` before the first).
    pub fn monitored(&self) -> Option<&MonitorOutput> {
        self.monitored.as_ref()
    }

    pub fn held_steps(&self) -> u64 {
        self.held_steps
    }

    pub fn airspeed_target_mps(&self) -> f64 {
        self.autothrottle.target_mps()
    }

    /// Messages (STATUSTEXT, COMMAND_ACK) produced since the last call.
    pub fn take_outbox(&mut self) -> Vec<Msg> {
        std::mem::take(&mut self.outbox)
    }

    /// Message ids requested by MAV_CMD_REQUEST_MESSAGE since the last call.
    pub fn take_requested(&mut self) -> Vec<u32> {
        std::mem::take(&mut self.requested)
    }

    fn say(&mut self, severity: apm::MavSeverity, text: &str) {
        tracing::info!("{text}");
        self.outbox.extend(statustext(severity, text));
    }

    /// New parameters between two steps: gains (and the observer's
    /// discretisation, when ε, γ, a1 or LOOP_HZ changed) apply at once.
    pub fn apply_params(&mut self, p: ParamSet) {
        let code = p.num("CTRL_LAW");
        if code != self.law_code {
            match params::control_law(&p).and_then(|spec| (spec.build)(&p)) {
                Ok(law) => {
                    *self.controller.law_mut() = law;
                    self.qs_hat_index = self.controller.signal_index(QS_HAT);
                    self.law_code = code;
                    self.pending_reset = true;
                    let text = format!("control law {}", self.controller.law().name());
                    self.say(apm::MavSeverity::MAV_SEVERITY_INFO, &text);
                }
                Err(e) => {
                    let text = format!("CTRL_LAW refused: {e}");
                    self.say(apm::MavSeverity::MAV_SEVERITY_WARNING, &text);
                }
            }
        }
        if let Err(e) = self.controller.law_mut().set_params(&p) {
            let text = format!("gains refused: {e}");
            self.say(apm::MavSeverity::MAV_SEVERITY_WARNING, &text);
        }
        if let Err(e) = self.direct.law_mut().set_params(&p) {
            let text = format!("DIRECT gains refused: {e}");
            self.say(apm::MavSeverity::MAV_SEVERITY_WARNING, &text);
        }
        match MonitorGains::from_params(&p) {
            Ok(g) => self.monitors.set_gains(g),
            Err(e) => {
                let text = format!("monitor parameters refused: {e}");
                self.say(apm::MavSeverity::MAV_SEVERITY_WARNING, &text);
            }
        }
        self.reversion.set_recover_s(p.num("FD_RECOVER_S"));
        self.controller.set_model_scales(&params::model_scales(&p));
        self.direct.set_model_scales(&params::model_scales(&p));
        self.autothrottle.set_gains(&p);
        self.limits = Limits::of(&p);
        self.params = p;
    }

    /// A BACKSTEP_SETPOINT from the GCS.
    pub fn on_setpoint(&mut self, sp: &backstep::BACKSTEP_SETPOINT_DATA) {
        let mask = sp.type_mask;
        let pick = |bit: u8, new: f32, old: f64| {
            if mask & (1 << bit) != 0 {
                old
            } else {
                f64::from(new)
            }
        };
        let raw = Setpoint {
            alpha_rad: pick(0, sp.alpha_ref, self.setpoint.alpha_rad),
            beta_rad: pick(1, sp.beta_ref, self.setpoint.beta_rad),
            ps_radps: pick(2, sp.p_s_ref, self.setpoint.ps_radps),
        };
        if ![raw.alpha_rad, raw.beta_rad, raw.ps_radps]
            .iter()
            .all(|v| v.is_finite())
        {
            if !self.nan_reported {
                self.nan_reported = true;
                self.say(
                    apm::MavSeverity::MAV_SEVERITY_WARNING,
                    "setpoint refused: not finite",
                );
            }
            return;
        }
        self.nan_reported = false;
        let l = self.limits;
        let clamped = Setpoint {
            alpha_rad: raw
                .alpha_rad
                .clamp(l.alpha_min_rad, l.alpha_max_rad.max(l.alpha_min_rad)),
            beta_rad: raw.beta_rad.clamp(-l.beta_max_rad, l.beta_max_rad),
            ps_radps: raw.ps_radps.clamp(-l.ps_max_rad, l.ps_max_rad),
        };
        if clamped != raw {
            if !self.clamp_reported {
                self.clamp_reported = true;
                let text = format!(
                    "setpoint clamped: a {:.1}->{:.1} b {:.1}->{:.1} ps {:.0}->{:.0} deg",
                    raw.alpha_rad.to_degrees(),
                    clamped.alpha_rad.to_degrees(),
                    raw.beta_rad.to_degrees(),
                    clamped.beta_rad.to_degrees(),
                    raw.ps_radps.to_degrees(),
                    clamped.ps_radps.to_degrees()
                );
                self.say(apm::MavSeverity::MAV_SEVERITY_WARNING, &text);
            }
        } else {
            self.clamp_reported = false;
        }
        self.setpoint = clamped;
        if self.mode == Mode::Aero {
            self.sp_deadline_s = Some(self.now_s + self.limits.sp_timeout_s);
        }
    }

    /// MISSION_CURRENT: the item flown to in AUTO, else the one AUTO
    /// starts at.
    pub fn mission_current(&self) -> Msg {
        if let Some(flight) = &self.auto {
            return flight.current();
        }
        let total = self.mission.item_start_s.len() as u16;
        if total == 0 {
            return mission_current(0, 0, apm::MissionState::MISSION_STATE_NO_MISSION);
        }
        if self.mission_complete {
            return mission_current(total - 1, total, apm::MissionState::MISSION_STATE_COMPLETE);
        }
        mission_current(
            self.mission_item,
            total,
            apm::MissionState::MISSION_STATE_NOT_STARTED,
        )
    }

    /// A new mission (uploaded or cleared): AUTO flies it from its next
    /// entry; a flight in progress goes on with the mission it started.
    pub fn on_mission(&mut self, plan: MissionPlan) {
        self.mission = plan;
        self.mission_item = 0;
        self.mission_complete = false;
    }

    pub fn on_manual(&mut self, m: apm::MANUAL_CONTROL_DATA) {
        self.manual = Some(m);
    }

    /// A command or SET_MODE from the GCS; the ACK goes to the outbox.
    pub fn on_request(&mut self, req: VehicleRequest) {
        use apm::MavCmd as C;
        use apm::MavResult as R;
        match req {
            VehicleRequest::SetMode { custom_mode, .. } => {
                if let Some(m) = Mode::from_custom(custom_mode) {
                    let _ = self.set_mode(m);
                }
            }
            VehicleRequest::SetMissionCurrent(seq) => self.set_mission_item(seq),
            VehicleRequest::Command {
                command,
                params: p,
                from,
            } => {
                let result = match command {
                    C::MAV_CMD_DO_SET_MODE => match integral(p[1]).and_then(Mode::from_custom) {
                        Some(m) => self.set_mode(m),
                        None => R::MAV_RESULT_DENIED,
                    },
                    C::MAV_CMD_COMPONENT_ARM_DISARM => match integral(p[0]) {
                        Some(1) => {
                            self.armed = true;
                            self.say(apm::MavSeverity::MAV_SEVERITY_INFO, "armed");
                            R::MAV_RESULT_ACCEPTED
                        }
                        Some(0) => {
                            self.armed = false;
                            self.say(
                                apm::MavSeverity::MAV_SEVERITY_WARNING,
                                "disarmed: effectors held at trim",
                            );
                            R::MAV_RESULT_ACCEPTED
                        }
                        _ => R::MAV_RESULT_DENIED,
                    },
                    C::MAV_CMD_DO_CHANGE_SPEED => self.change_speed(p),
                    // the operator's reset of the sensor monitors' latches
                    C::MAV_CMD_USER_1 => {
                        self.reset_monitors();
                        R::MAV_RESULT_ACCEPTED
                    }
                    // the whole mission, from its start (first and last
                    // item 0: the defaults)
                    C::MAV_CMD_MISSION_START => {
                        self.mission_item = 0;
                        self.set_mode(Mode::Auto)
                    }
                    C::MAV_CMD_REQUEST_MESSAGE => match integral(p[0]) {
                        Some(id) if super::telemetry::can_send(id) => {
                            self.requested.push(id);
                            R::MAV_RESULT_ACCEPTED
                        }
                        _ => R::MAV_RESULT_DENIED,
                    },
                    _ => R::MAV_RESULT_UNSUPPORTED,
                };
                self.outbox.push(ack(command, result, from));
            }
        }
    }

    fn change_speed(&mut self, p: [f32; 7]) -> apm::MavResult {
        let speed_type = integral(p[0]);
        let speed = f64::from(p[1]);
        if speed_type != Some(0) && speed_type != Some(1) {
            return apm::MavResult::MAV_RESULT_DENIED;
        }
        if speed == -1.0 || speed == -2.0 {
            return apm::MavResult::MAV_RESULT_ACCEPTED; // "no change"
        }
        if !(speed.is_finite() && (SPEED_RANGE_MPS.0..=SPEED_RANGE_MPS.1).contains(&speed)) {
            return apm::MavResult::MAV_RESULT_DENIED;
        }
        self.autothrottle.set_target(speed);
        self.say(
            apm::MavSeverity::MAV_SEVERITY_INFO,
            &format!("airspeed target {speed:.1} m/s"),
        );
        apm::MavResult::MAV_RESULT_ACCEPTED
    }

    /// MISSION_SET_CURRENT: in AUTO the mission clock jumps to the item's
    /// start; otherwise the next AUTO starts there.
    fn set_mission_item(&mut self, seq: u16) {
        let total = self.mission.item_start_s.len();
        if usize::from(seq) >= total {
            return;
        }
        self.mission_item = seq;
        self.mission_complete = false;
        if self.mode == Mode::Auto {
            let initial = self.setpoint_script_units();
            self.auto = Some(AutoFlight::start(&self.mission, initial, self.now_s, seq));
        }
        let state = if self.mode == Mode::Auto {
            apm::MissionState::MISSION_STATE_ACTIVE
        } else {
            apm::MissionState::MISSION_STATE_NOT_STARTED
        };
        self.outbox.push(mission_current(seq, total as u16, state));
    }

    /// The setpoint in the timeline's units (deg, deg, deg/s).
    fn setpoint_script_units(&self) -> [f64; 3] {
        [
            self.setpoint.alpha_rad.to_degrees(),
            self.setpoint.beta_rad.to_degrees(),
            self.setpoint.ps_radps.to_degrees(),
        ]
    }

    fn set_mode(&mut self, m: Mode) -> apm::MavResult {
        if m == Mode::Auto && self.mission.is_empty() {
            self.say(
                apm::MavSeverity::MAV_SEVERITY_WARNING,
                "AUTO refused: no mission",
            );
            return apm::MavResult::MAV_RESULT_DENIED;
        }
        if matches!(m, Mode::Aero | Mode::Auto) && self.reversion.law() == ActiveLaw::Direct {
            self.say(
                apm::MavSeverity::MAV_SEVERITY_WARNING,
                "AERO refused: no air data (law DIRECT)",
            );
            return apm::MavResult::MAV_RESULT_DENIED;
        }
        if m == self.mode {
            return apm::MavResult::MAV_RESULT_ACCEPTED;
        }
        let from = self.mode;
        self.mode = m;
        match m {
            Mode::Aero => {
                // A commanded AERO expects a stream: it starts with the trim
                // hold and must see a setpoint within FS_SP_TIMEOUT.
                self.setpoint = self.hold_setpoint(0.0);
                self.sp_deadline_s = Some(self.now_s + self.limits.sp_timeout_s);
                self.failsafe_reason = None;
                self.autothrottle.reset();
            }
            Mode::Failsafe => {
                self.failsafe_reason = Some("commanded".into());
                self.sp_deadline_s = None;
            }
            Mode::Manual => self.sp_deadline_s = None,
            Mode::Auto => {
                // references from the timeline, none from a stream; the
                // mission starts from what AERO held (trim after MANUAL or
                // FAILSAFE)
                if from != Mode::Aero {
                    self.setpoint = self.hold_setpoint(0.0);
                }
                self.sp_deadline_s = None;
                self.failsafe_reason = None;
                let initial = self.setpoint_script_units();
                let flight =
                    AutoFlight::start(&self.mission, initial, self.now_s, self.mission_item);
                self.outbox.push(flight.current());
                self.auto = Some(flight);
                self.mission_complete = false;
            }
        }
        if m != Mode::Auto {
            self.auto = None;
        }
        self.pending_reset = from == Mode::Manual;
        self.say(
            apm::MavSeverity::MAV_SEVERITY_INFO,
            &format!("mode {} -> {}", from.name(), m.name()),
        );
        apm::MavResult::MAV_RESULT_ACCEPTED
    }

    /// AUTO's references at `now_s`, limited as GCS setpoints are; when the
    /// mission is over, AERO holds the last of them (no setpoint stream is
    /// expected until a ground station starts one).
    fn auto_setpoint(&mut self, now_s: f64) -> Setpoint {
        let Some(flight) = &mut self.auto else {
            return self.setpoint;
        };
        let step = flight.step(now_s);
        self.outbox.extend(step.messages);
        let [alpha_rad, beta_rad, ps_radps] = step.references;
        let l = self.limits;
        self.setpoint = Setpoint {
            alpha_rad: alpha_rad.clamp(l.alpha_min_rad, l.alpha_max_rad.max(l.alpha_min_rad)),
            beta_rad: beta_rad.clamp(-l.beta_max_rad, l.beta_max_rad),
            ps_radps: ps_radps.clamp(-l.ps_max_rad, l.ps_max_rad),
        };
        if step.done {
            self.auto = None;
            self.mission_item = 0;
            self.mission_complete = true;
            self.mode = Mode::Aero;
            self.sp_deadline_s = None;
            self.say(
                apm::MavSeverity::MAV_SEVERITY_INFO,
                "mission complete: mode AUTO -> AERO, holding the last references",
            );
        }
        self.setpoint
    }

    fn hold_setpoint(&self, roll_rad: f64) -> Setpoint {
        let ps_max = self.limits.ps_max_rad;
        Setpoint {
            alpha_rad: self.trim.alpha_rad,
            beta_rad: 0.0,
            ps_radps: (-WINGS_LEVEL_GAIN_PER_S * roll_rad).clamp(-ps_max, ps_max),
        }
    }

    fn enter_failsafe(&mut self, reason: &str) {
        if self.mode != Mode::Failsafe {
            let from = self.mode;
            self.mode = Mode::Failsafe;
            self.sp_deadline_s = None;
            self.failsafe_reason = Some(reason.to_string());
            self.say(
                apm::MavSeverity::MAV_SEVERITY_CRITICAL,
                &format!("FAILSAFE ({} -> FAILSAFE): {reason}", from.name()),
            );
        }
    }

    /// The last step's q̂_s from the flying law (NaN where it publishes
    /// none, or in DIRECT).
    fn qs_hat(&self) -> f64 {
        self.qs_hat_index
            .map_or(f64::NAN, |i| self.output().signals[i])
    }

    /// The operator's reset (MAV_CMD_USER_1): every failed sensor is
    /// trusted again, the law follows the next sample's verdicts.
    fn reset_monitors(&mut self) {
        self.reversion.reset();
        self.say(
            apm::MavSeverity::MAV_SEVERITY_INFO,
            "sensor monitors reset by the operator",
        );
    }

    /// STATUSTEXT for this step's events: one CRITICAL per law
    /// transition, naming its causes; one CRITICAL per sensor failed
    /// without a transition; an INFO per sensor trusted again.
    fn report(&mut self, events: &Events) {
        let mut causes = String::new();
        let mut law_change = None;
        for e in events.iter() {
            match e {
                Event::Failed(s, f) => {
                    let sep = if causes.is_empty() { "" } else { ", " };
                    causes.push_str(&format!("{sep}{} {}", s.name(), f.name()));
                }
                Event::Recovered(s) => {
                    let text = format!("{} trusted again", s.name());
                    self.say(apm::MavSeverity::MAV_SEVERITY_INFO, &text);
                }
                Event::Law { to, .. } => law_change = Some(to),
            }
        }
        let critical = apm::MavSeverity::MAV_SEVERITY_CRITICAL;
        match law_change {
            Some(to) => {
                let why = if causes.is_empty() {
                    "sensors trusted"
                } else {
                    &causes
                };
                let text = format!("law {}: {why}", to.name());
                self.say(critical, &text);
            }
            None if !causes.is_empty() => {
                let text = format!("failed: {causes}");
                self.say(critical, &text);
            }
            None => {}
        }
    }

    /// What the law is given: the trusted sensors, and for a failed one
    /// its stand-in — the synthesised α, β, V_T in ALTERNATE, the trim α
    /// and β = 0 in DIRECT (which tracks neither), the observer's q̂_s for
    /// a failed gyro's q (0 for a non-finite p or r, no stand-in for
    /// them), the attitude carried on by the gyros for a failed attitude,
    /// the last good altitude for a non-finite one.
    fn measurements(&mut self, d: &DecodedSensors, mon: &MonitorOutput) -> Measurements {
        let r = &self.reversion;
        let syn = &mon.synthesis;
        let pick = |s: Sensor, measured: f64, synthesised: f64| {
            if r.trusted(s) {
                measured
            } else {
                synthesised
            }
        };
        let (alpha_rad, beta_rad) = match r.law() {
            ActiveLaw::Normal => (d.alpha_rad, d.beta_rad),
            ActiveLaw::Alternate => (
                pick(Sensor::AlphaVane, d.alpha_rad, syn.alpha_rad),
                pick(Sensor::BetaVane, d.beta_rad, syn.beta_rad),
            ),
            ActiveLaw::Direct => (self.trim.alpha_rad, 0.0),
        };
        let airspeed_mps = if r.trusted(Sensor::Airspeed) {
            d.airspeed_mps
        } else if syn.airspeed_mps.is_finite() {
            syn.airspeed_mps
        } else {
            self.trim.airspeed_mps
        };
        let mut omega = d.omega_body_radps;
        if !r.trusted(Sensor::Gyro) {
            let q_hat = self.qs_hat();
            // q_body = q_s: the observer's estimate stands in for the gyro
            omega[1] = if q_hat.is_finite() { q_hat } else { 0.0 };
            for i in [0, 2] {
                if !omega[i].is_finite() {
                    omega[i] = 0.0;
                }
            }
        }
        let finite_or = |v: f64, or: f64| if v.is_finite() { v } else { or };
        // a failed attitude: carried on by the gyros from its last healthy
        // sample (wings level and the trim pitch before any)
        let [roll, pitch] = if r.trusted(Sensor::Attitude) {
            [d.roll_rad, d.pitch_rad]
        } else {
            mon.attitude_rad
        };
        if d.altitude_m.is_finite() {
            self.altitude_m = d.altitude_m;
        }
        Measurements {
            alpha_rad,
            beta_rad,
            omega_body_radps: omega,
            roll_rad: finite_or(roll, 0.0),
            pitch_rad: finite_or(pitch, self.trim.alpha_rad),
            airspeed_mps,
            altitude_m: self.altitude_m,
            thrust_n: self.autothrottle.thrust_estimate_n(),
        }
    }

    /// One control step on one sensor frame.
    pub fn step(&mut self, frame: &SensorFrame) -> &StepResult {
        self.step_decoded(&hil::decode_sensors(frame), frame.state.time_usec)
    }

    /// The last step's result (before the first step, the trim commands
    /// at time 0).
    pub fn last_step(&self) -> &StepResult {
        &self.last
    }

    /// The flying law's output of the last step (before the first step,
    /// the neutral output). In DIRECT, DIRECT's, with the flying law's
    /// signals NaN.
    pub fn output(&self) -> &ControlOutput {
        if self.reversion.law() == ActiveLaw::Direct {
            &self.direct_shown
        } else {
            self.controller.output()
        }
    }

    /// One control step on sensor values already read out of a frame (or
    /// quantised as one, [`hil::quantise_sensors`]); `time_usec` stamps the
    /// answer.
    pub fn step_decoded(&mut self, d: &DecodedSensors, time_usec: u64) -> &StepResult {
        self.last.sensors = *d;
        self.last.time_usec = time_usec;
        self.now_s = d.time_s;
        let dt = self.limits.dt_s;

        // the monitors, then the law the trusted sensors allow
        let x = MonitorInput {
            vane_age_s: d.time_s - d.vane_time_s,
            alpha_rad: d.alpha_rad,
            beta_rad: d.beta_rad,
            airspeed_mps: d.airspeed_mps,
            omega_body_radps: d.omega_body_radps,
            roll_rad: d.roll_rad,
            pitch_rad: d.pitch_rad,
            quaternion: d.quaternion,
            velocity_ned_mps: d.velocity_ned_mps,
            qs_hat_radps: self.qs_hat(),
        };
        let mon = self.monitors.step(&x, self.reversion.air_data_trusted());
        let from_law = self.reversion.law();
        let synthesis_ok = [
            mon.synthesis.alpha_rad,
            mon.synthesis.beta_rad,
            mon.synthesis.airspeed_mps,
        ]
        .iter()
        .all(|v| v.is_finite());
        let events = self
            .reversion
            .step(&mon.verdicts, synthesis_ok, d.time_s, dt);
        self.monitored = Some(mon);
        self.sensors_ok = Sensor::ALL.iter().all(|s| self.reversion.trusted(*s));
        if !events.is_empty() {
            self.report(&events);
        }
        let law = self.reversion.law();
        if law != from_law {
            self.slew_until_s = d.time_s + self.limits.slew_s;
        }
        if law == ActiveLaw::Direct && self.mode != Mode::Failsafe {
            self.enter_failsafe("no air data (law DIRECT)");
        }
        if self.mode == Mode::Aero && self.sp_deadline_s.is_some_and(|t| d.time_s > t) {
            let text = format!("setpoint stream lost for {:.2} s", self.limits.sp_timeout_s);
            self.enter_failsafe(&text);
        }

        let m = self.measurements(d, &mon);
        if !self.started || self.pending_reset {
            // a new law or an entry from MANUAL starts at the measurement
            self.controller.reset(&m);
            self.direct.reset(&m);
            self.started = true;
            self.pending_reset = false;
        } else if law != from_law {
            // the law taking over starts at the measurement; NORMAL and
            // ALTERNATE are one law on other inputs, whose states go on
            match law {
                ActiveLaw::Direct => self.direct.reset(&m),
                _ if from_law == ActiveLaw::Direct => self.controller.reset(&m),
                _ => {}
            }
        }
        let sp = match (law, self.mode) {
            // no air data: the trim pitch and wings level, whatever the mode
            (ActiveLaw::Direct, _) | (_, Mode::Failsafe) => self.hold_setpoint(m.roll_rad),
            (_, Mode::Aero) => self.setpoint,
            (_, Mode::Auto) => self.auto_setpoint(d.time_s),
            (_, Mode::Manual) => Setpoint {
                alpha_rad: m.alpha_rad,
                beta_rad: m.beta_rad,
                ps_radps: 0.0,
            },
        };
        let output = if law == ActiveLaw::Direct {
            self.direct_shown = *self.direct.step(&m, &sp);
            self.direct_shown.signals = [f64::NAN; MAX_SIGNALS];
            &self.direct_shown
        } else {
            self.controller.step(&m, &sp)
        };
        let (status, surfaces_norm, u_stab) =
            (output.status, output.surfaces_norm, output.u_stab_radps2);
        if let ControlStatus::HeldLastGood(reason) = status {
            self.held_steps += 1;
            if !self.held_reported {
                self.held_reported = true;
                let text = format!("controller holding last good output: {reason}");
                self.say(apm::MavSeverity::MAV_SEVERITY_WARNING, &text);
            }
        } else {
            self.held_reported = false;
        }

        let throttle = match self.mode {
            Mode::Aero | Mode::Auto if self.armed => self.autothrottle.step(m.airspeed_mps, dt),
            _ => {
                self.autothrottle.reset();
                self.trim.commands.throttle
            }
        };
        let commands = if !self.armed {
            self.trim.commands
        } else if self.mode == Mode::Manual {
            self.manual_commands()
        } else {
            let surfaces = self.slewed(surfaces_norm, d.time_s);
            ActuatorCommands {
                elevator_norm: surfaces[0],
                aileron_norm: surfaces[1],
                rudder_norm: surfaces[2],
                throttle,
                omega_dot_stab_radps2: u_stab,
            }
        };
        self.autothrottle.track_thrust(commands.throttle);
        self.last.commands = commands;
        self.last.setpoint = sp;
        &self.last
    }

    /// The surfaces (elevator, aileron, rudder, normalised) after a law
    /// transition: each moves at most FD_SLEW from the last applied
    /// command per step, for FD_SLEW_S, so that a switch does not jump
    /// the surfaces.
    fn slewed(&self, surfaces_norm: [f64; 3], now_s: f64) -> [f64; 3] {
        if now_s >= self.slew_until_s {
            return surfaces_norm;
        }
        let c = &self.last.commands;
        let last = [c.elevator_norm, c.aileron_norm, c.rudder_norm];
        let limits = &self.controller.model().surfaces;
        let step_rad = self.limits.slew_radps * self.limits.dt_s;
        std::array::from_fn(|i| {
            let max = step_rad / limits[i].norm_scale_rad;
            last[i] + (surfaces_norm[i] - last[i]).clamp(-max, max)
        })
    }

    /// The HIL answer to the frame of step `r`: its commands with the mode
    /// flags, stamped with the frame's time.
    pub fn answer(&self, r: &StepResult) -> apm::HIL_ACTUATOR_CONTROLS_DATA {
        hil::encode_actuators(&r.commands, r.time_usec, self.mode_flags())
    }

    fn manual_commands(&self) -> ActuatorCommands {
        let t = self.trim.commands;
        match &self.manual {
            None => t,
            Some(m) => {
                let s = |v: i16| (f64::from(v) / 1000.0).clamp(-1.0, 1.0);
                ActuatorCommands {
                    elevator_norm: (t.elevator_norm + s(m.x)).clamp(-1.0, 1.0),
                    aileron_norm: (t.aileron_norm + s(m.y)).clamp(-1.0, 1.0),
                    rudder_norm: (t.rudder_norm + s(m.r)).clamp(-1.0, 1.0),
                    throttle: s(m.z).clamp(0.0, 1.0),
                    omega_dot_stab_radps2: [0.0; 3],
                }
            }
        }
    }

    /// HEARTBEAT.base_mode for the current state.
    pub fn mode_flags(&self) -> apm::MavModeFlag {
        let mut f = apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if self.armed {
            f |= apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        f |= match self.mode {
            Mode::Manual => apm::MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
            Mode::Aero => {
                apm::MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                    | apm::MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
            }
            Mode::Failsafe => apm::MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED,
            Mode::Auto => {
                apm::MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                    | apm::MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
            }
        };
        f
    }
}

fn integral(v: f32) -> Option<u32> {
    (v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= 1e6).then_some(v as u32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use backstep_sitl::{Airframe, TrimCondition};

    fn vehicle() -> Vehicle {
        let af = Airframe::builtin("gam").expect("built-in gam");
        let cond = TrimCondition {
            mach: 0.5,
            altitude_m: 1000.0,
        };
        crate::autopilot::session::vehicle_for(&af, ParamSet::defaults(), &cond).expect("vehicle")
    }

    /// The COMMAND_ACKs in the outbox: (command, result, target system, target component).
    fn acks(v: &mut Vehicle) -> Vec<(apm::MavCmd, apm::MavResult, u8, u8)> {
        v.take_outbox()
            .into_iter()
            .filter_map(|m| match m {
                Msg::Std(apm::MavMessage::COMMAND_ACK(a)) => {
                    Some((a.command, a.result, a.target_system, a.target_component))
                }
                _ => None,
            })
            .collect()
    }

    /// Each command's ACK is addressed to the system and component that sent
    /// it (COMMAND_ACK's target_system / target_component), whatever the result.
    #[test]
    fn command_acks_address_the_sender() {
        use apm::MavCmd as C;
        use apm::MavResult as R;
        let mut v = vehicle();
        let arm = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for (command, params, from, result) in [
            (
                C::MAV_CMD_COMPONENT_ARM_DISARM,
                arm,
                (255, 190),
                R::MAV_RESULT_ACCEPTED,
            ),
            (
                C::MAV_CMD_COMPONENT_ARM_DISARM,
                [7.0; 7],
                (254, 0),
                R::MAV_RESULT_DENIED,
            ),
            (
                C::MAV_CMD_NAV_TAKEOFF,
                [0.0; 7],
                (42, 17),
                R::MAV_RESULT_UNSUPPORTED,
            ),
        ] {
            v.on_request(VehicleRequest::Command {
                command,
                params,
                from,
            });
            assert_eq!(
                acks(&mut v),
                vec![(command, result, from.0, from.1)],
                "{command:?} from {from:?}"
            );
        }
    }

    /// Level flight at the trim, as the sensors read it: α = θ = trim α,
    /// wings level, heading north, the inertial velocity along the flight
    /// path.
    fn level(v: &Vehicle, t_s: f64) -> DecodedSensors {
        let trim = *v.trim();
        let a = trim.alpha_rad;
        DecodedSensors {
            time_s: t_s,
            vane_time_s: t_s,
            alpha_rad: a,
            beta_rad: 0.0,
            omega_body_radps: [0.0; 3],
            roll_rad: 0.0,
            pitch_rad: a,
            quaternion: [(a / 2.0).cos(), 0.0, (a / 2.0).sin(), 0.0],
            airspeed_mps: trim.airspeed_mps,
            altitude_m: 1000.0,
            lat_deg: 0.0,
            lon_deg: 0.0,
            velocity_ned_mps: [trim.airspeed_mps, 0.0, 0.0],
        }
    }

    /// The CRITICAL STATUSTEXTs in the outbox.
    fn criticals(v: &mut Vehicle) -> Vec<String> {
        v.take_outbox()
            .into_iter()
            .filter_map(|m| match m {
                Msg::Std(apm::MavMessage::STATUSTEXT(t))
                    if t.severity == apm::MavSeverity::MAV_SEVERITY_CRITICAL =>
                {
                    let b: Vec<u8> = t.text.iter().copied().take_while(|c| *c != 0).collect();
                    Some(String::from_utf8_lossy(&b).into_owned())
                }
                _ => None,
            })
            .collect()
    }

    fn sys_status(v: &Vehicle) -> apm::SYS_STATUS_DATA {
        use crate::autopilot::telemetry::{build, LoopHealth};
        use mavlink::MessageData;
        match build(
            apm::SYS_STATUS_DATA::ID,
            v.last_step(),
            v,
            &LoopHealth::default(),
        ) {
            Some(Msg::Std(apm::MavMessage::SYS_STATUS(s))) => s,
            other => panic!("{other:?}"),
        }
    }

    /// A vane that reads NaN: one CRITICAL STATUSTEXT, ALTERNATE in the
    /// sub-mode byte of custom_mode, the air-data health bit cleared, a
    /// finite command every step; latched while the vane is healthy again,
    /// until MAV_CMD_USER_1 resets the monitors.
    #[test]
    fn a_failed_vane_reverts_reports_and_resets() {
        use apm::MavSysStatusSensor as S;
        let mut v = vehicle();
        let dt = 1.0 / v.loop_hz();
        let mut t = 0.0;
        // one rate-limit step of the elevator (FD_SLEW for one period),
        // normalised
        let slew = v.params().num("FD_SLEW").to_radians() * dt
            / v.controller.model().surfaces[0].norm_scale_rad;
        let mut fly = |v: &mut Vehicle, n: usize, nan: bool| {
            for _ in 0..n {
                t += dt;
                let mut d = level(v, t);
                if nan {
                    d.alpha_rad = f64::NAN;
                }
                let before = v.last_step().commands.elevator_norm;
                let law = v.active_law();
                let c = v.step_decoded(&d, hil::usec(t)).commands;
                assert!(c.elevator_norm.is_finite() && c.throttle.is_finite());
                assert!(!matches!(v.output().status, ControlStatus::HeldLastGood(_)));
                if v.active_law() != law {
                    let jump = (c.elevator_norm - before).abs();
                    assert!(jump <= slew * (1.0 + 1e-9), "bump {jump} > {slew}");
                }
            }
        };
        // the wind estimate's first second, healthy
        fly(&mut v, 500, false);
        assert!(criticals(&mut v).is_empty(), "no false alarm at the trim");
        assert_eq!(v.custom_mode(), Mode::Aero as u32);
        let healthy = sys_status(&v).onboard_control_sensors_health;
        assert!(healthy.contains(S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE));

        fly(&mut v, 40, true);
        assert_eq!(
            criticals(&mut v),
            vec!["law ALTERNATE: alpha vane not finite"]
        );
        assert_eq!(v.active_law(), ActiveLaw::Alternate);
        assert_eq!(v.custom_mode(), Mode::Aero as u32 | 1 << SUB_MODE_SHIFT);
        assert_eq!(Mode::from_custom(v.custom_mode()), Some(Mode::Aero));
        let s = sys_status(&v);
        assert!(s
            .onboard_control_sensors_present
            .contains(S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE));
        assert!(!s
            .onboard_control_sensors_health
            .contains(S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE));
        assert!(s
            .onboard_control_sensors_health
            .contains(S::MAV_SYS_STATUS_SENSOR_3D_GYRO | S::MAV_SYS_STATUS_AHRS));

        // healthy again: still latched (FD_RECOVER_S = 0)
        fly(&mut v, 400, false);
        assert_eq!(v.active_law(), ActiveLaw::Alternate);
        v.on_request(VehicleRequest::Command {
            command: apm::MavCmd::MAV_CMD_USER_1,
            params: [0.0; 7],
            from: (255, 190),
        });
        fly(&mut v, 1, false);
        assert_eq!(v.active_law(), ActiveLaw::Normal);
        assert_eq!(criticals(&mut v), vec!["law NORMAL: sensors trusted"]);
        assert!(sys_status(&v)
            .onboard_control_sensors_health
            .contains(S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE));
    }
}
