//! The autopilot as a [`Driver`]: the same [`Vehicle`] that `backstep sitl`
//! runs (modes, setpoint clamps, failsafes, autothrottle), fed through the
//! same HIL message values (quantised as the seam does, without building
//! the frames), with its telemetry stream recorded as a MAVLink
//! `.tlog` (8-byte big-endian timestamp in µs of simulated time, then the
//! MAVLink 2 frame — the format pymavlink's `mavlogdump.py` reads).

use backstep_sitl::{Airframe, SensorReadings, TrimCondition};

use super::runner::{Driver, DriverStep};
use crate::autopilot::plant_adapter::plant_sample;
use crate::autopilot::telemetry::{self, LoopHealth, Scheduler};
use crate::autopilot::vehicle::Vehicle;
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
    /// the telemetry as it is logged, (simulated time, message): framed into
    /// `.tlog` bytes after the flight ([`Driver::take_tlog`]), as run.csv is
    /// formatted after it, so that the loop does not serialise and checksum
    /// each message
    tlog: Option<Vec<(f64, dialect::Msg)>>,
    /// the scheduler is asked only this often (the fastest SR_* period):
    /// no stream can fall due in between
    telemetry_period_s: f64,
    next_telemetry_s: f64,
}

impl AutopilotDriver {
    /// A vehicle in AERO, armed, its controller's model `af`'s, trimmed on
    /// that model at `cond`. `tlog`: record the telemetry.
    ///
    /// # Errors
    /// The airframe cannot serve as the controller's model, CTRL_LAW names
    /// no law, or the model has no trim at `cond`.
    pub fn new(
        af: &Airframe,
        params: ParamSet,
        cond: &TrimCondition,
        tlog: bool,
    ) -> anyhow::Result<Self> {
        let scheduler = Scheduler::new(&params);
        Ok(AutopilotDriver {
            vehicle: crate::autopilot::session::vehicle_for(af, params, cond)?,
            telemetry_period_s: scheduler.fastest_period_s(),
            scheduler,
            health: LoopHealth::default(),
            last_fresh_s: 0.0,
            tlog: tlog.then(Vec::new),
            next_telemetry_s: 0.0,
        })
    }
}

/// Messages as a `.tlog`: each one's 8-byte big-endian µs, then its MAVLink 2
/// frame, numbered in order from sequence 0.
fn tlog_bytes(log: &[(f64, dialect::Msg)]) -> Vec<u8> {
    let mut buf = Vec::with_capacity(log.len() * 64);
    for (k, (time_s, msg)) in log.iter().enumerate() {
        let usec = (time_s.max(0.0) * 1e6).round() as u64;
        buf.extend_from_slice(&usec.to_be_bytes());
        buf.extend_from_slice(&dialect::encode_v2(msg, k as u8));
    }
    buf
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
        if let Some(log) = &mut self.tlog {
            let r = self.vehicle.last_step();
            let t = r.sensors.time_s;
            if !outbox.is_empty() {
                log.extend(outbox.into_iter().map(|m| (t, m)));
            }
            if t >= self.next_telemetry_s - 1e-9 {
                self.next_telemetry_s = t + self.telemetry_period_s;
                for id in self.scheduler.due(t) {
                    if let Some(m) = telemetry::build(id, r, &self.vehicle, &self.health) {
                        log.push((t, m));
                    }
                }
            }
        }
        step_of(&self.vehicle)
    }

    fn signal_names(&self) -> &'static [&'static str] {
        self.vehicle.signal_names()
    }

    fn take_tlog(&mut self) -> Vec<u8> {
        self.tlog
            .take()
            .map(|log| tlog_bytes(&log))
            .unwrap_or_default()
    }
}

fn step_of(v: &Vehicle) -> DriverStep<'_> {
    let r = v.last_step();
    DriverStep {
        commands: r.commands,
        mode: v.mode(),
        law: v.active_law(),
        monitor: v.monitored().copied(),
        failed: v.failed_mask(),
        setpoint: r.setpoint,
        control: v.output(),
    }
}
