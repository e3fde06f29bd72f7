//! The autopilot as a [`Driver`]: the same [`Vehicle`] that `backstep sitl`
//! runs (modes, setpoint clamps, failsafes, autothrottle), fed through the
//! same HIL message values (quantised as the seam does, without building
//! the frames), with its telemetry stream recorded as a MAVLink
//! `.tlog` (8-byte big-endian timestamp in µs of simulated time, then the
//! MAVLink 2 frame — the format pymavlink's `mavlogdump.py` reads).

use backstep_sitl::{ActuatorCommands, Airframe, SensorReadings, TrimPoint};

use super::runner::{Driver, DriverStep, FlightMode};
use crate::autopilot::plant_adapter::plant_sample;
use crate::autopilot::plant_adapter::{controller_model, trim_commands};
use crate::autopilot::telemetry::{self, LoopHealth, Scheduler};
use crate::autopilot::vehicle::{Mode, TrimInfo, Vehicle};
use crate::control::Setpoint;
use crate::link::dialect::{self, backstep};
use crate::link::hil;
use crate::params::ParamSet;

pub struct AutopilotDriver {
    vehicle: Vehicle,
    scheduler: Scheduler,
    health: LoopHealth,
    /// time of the vanes' last fresh reading (a dropout holds the frame)
    last_fresh_s: f64,
    tlog: Option<Vec<u8>>,
    sequence: u8,
    /// the scheduler is asked only this often (the fastest SR_* period):
    /// no stream can fall due in between
    telemetry_period_s: f64,
    next_telemetry_s: f64,
}

impl AutopilotDriver {
    /// A vehicle in AERO, armed, at `trim`. `tlog`: record the telemetry.
    ///
    /// # Errors
    /// The airframe cannot serve as the controller's model.
    pub fn new(
        af: &Airframe,
        params: ParamSet,
        trim: &TrimPoint,
        tlog: bool,
    ) -> anyhow::Result<Self> {
        let info = TrimInfo {
            alpha_rad: trim.alpha_rad,
            airspeed_mps: trim.airspeed_mps,
            commands: trim_commands(trim),
            max_thrust_n: af.engine.max_thrust_n,
            engine_tau_s: af.engine.tau_s,
        };
        let scheduler = Scheduler::new(&params);
        Ok(AutopilotDriver {
            vehicle: Vehicle::new(controller_model(af)?, params, info),
            telemetry_period_s: scheduler.fastest_period_s(),
            scheduler,
            health: LoopHealth::default(),
            last_fresh_s: 0.0,
            tlog: tlog.then(|| Vec::with_capacity(1 << 20)),
            sequence: 0,
            next_telemetry_s: 0.0,
        })
    }
}

/// Append one message to a `.tlog` (8-byte big-endian µs, then the frame).
fn log(buf: &mut Vec<u8>, sequence: &mut u8, time_s: f64, msg: &dialect::Msg) {
    let usec = (time_s.max(0.0) * 1e6).round() as u64;
    buf.extend_from_slice(&usec.to_be_bytes());
    buf.extend_from_slice(&dialect::encode_v2(msg, *sequence));
    *sequence = sequence.wrapping_add(1);
}

impl Driver for AutopilotDriver {
    fn step(&mut self, sensors: &SensorReadings, setpoint: Option<&Setpoint>) -> DriverStep<'_> {
        if sensors.fresh {
            self.last_fresh_s = sensors.time_s;
        }
        // the frame's values, quantised as the seam would (hil::quantise_sensors)
        let sample = plant_sample(sensors, self.last_fresh_s);
        let seen = hil::quantise_sensors(&sample, sensors.roll_rad, sensors.pitch_rad);
        if let Some(sp) = setpoint {
            // what a ground station sends: BACKSTEP_SETPOINT, all fields valid
            self.vehicle.on_setpoint(&backstep::BACKSTEP_SETPOINT_DATA {
                time_boot_ms: (sensors.time_s * 1e3).round() as u32,
                alpha_ref: sp.alpha_rad as f32,
                beta_ref: sp.beta_rad as f32,
                p_s_ref: sp.ps_radps as f32,
                target_system: dialect::SYSTEM_ID,
                target_component: dialect::COMPONENT_ID,
                type_mask: 0,
            });
        }
        self.vehicle.step_decoded(&seen, hil::usec(sample.time_s));
        let outbox = self.vehicle.take_outbox();
        if let Some(buf) = &mut self.tlog {
            let r = self.vehicle.last_step();
            let t = r.sensors.time_s;
            for m in &outbox {
                log(buf, &mut self.sequence, t, m);
            }
            if t >= self.next_telemetry_s - 1e-9 {
                self.next_telemetry_s = t + self.telemetry_period_s;
                for id in self.scheduler.due(t) {
                    if let Some(m) = telemetry::build(id, r, &self.vehicle, &self.health) {
                        log(buf, &mut self.sequence, t, &m);
                    }
                }
            }
        }
        step_of(self.vehicle.last_step(), self.vehicle.mode())
    }

    fn take_tlog(&mut self) -> Vec<u8> {
        self.tlog.take().unwrap_or_default()
    }
}

fn step_of(r: &crate::autopilot::vehicle::StepResult, mode: Mode) -> DriverStep<'_> {
    let c = r.commands;
    DriverStep {
        commands: ActuatorCommands {
            elevator_norm: c.elevator_norm,
            aileron_norm: c.aileron_norm,
            rudder_norm: c.rudder_norm,
            throttle: c.throttle,
            omega_dot_stab_radps2: c.omega_dot_stab_radps2,
        },
        mode: match mode {
            Mode::Aero => FlightMode::Aero,
            Mode::Failsafe => FlightMode::Failsafe,
            Mode::Manual => FlightMode::Manual,
        },
        setpoint: r.setpoint,
        control: &r.output,
    }
}
