//! Telemetry: which message is due (rates from the SR_* parameters, on
//! simulated time) and how each is built from one control step.

use crate::link::dialect::{apm, backstep, Msg};
use crate::link::streams::{self, Stream};
use crate::params::ParamSet;

use super::vehicle::{Mode, StepResult, Vehicle};

/// Every message the loop streams, by id (the table in `link::streams`).
const STREAMS: [u32; Stream::ALL.len()] = streams::IDS;

/// Whether MAV_CMD_REQUEST_MESSAGE can be answered by the loop.
pub fn can_send(id: u32) -> bool {
    STREAMS.contains(&id)
}

/// Loop health figures for SYS_STATUS.
#[derive(Debug, Clone, Copy, Default)]
pub struct LoopHealth {
    pub overruns: u64,
    /// step compute time over the period, ×1000
    pub load_permille: u16,
    pub dropped_out: u64,
    pub bad_datagrams: u64,
}

/// One of SYS_STATUS's u16 error counters: the field, what it counts, and
/// the count (a u64 total; the field shows 65535 once the total is past it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ErrorCounter {
    pub field: &'static str,
    pub counts: &'static str,
    pub total: u64,
}

impl ErrorCounter {
    /// The field's value: the total, or 65535 once the total is past it.
    pub fn field_value(&self) -> u16 {
        u16::try_from(self.total).unwrap_or(u16::MAX)
    }

    pub fn saturated(&self) -> bool {
        self.total > u64::from(u16::MAX)
    }
}

/// SYS_STATUS's error counters, in the message's field order.
pub fn error_counters(h: &LoopHealth, v: &Vehicle) -> [ErrorCounter; 4] {
    let counter = |field, counts, total| ErrorCounter {
        field,
        counts,
        total,
    };
    [
        counter(
            "errors_comm",
            "datagrams without a valid frame",
            h.bad_datagrams,
        ),
        counter("errors_count1", "control-loop overruns", h.overruns),
        counter(
            "errors_count2",
            "steps the controller held its last good output",
            v.held_steps(),
        ),
        counter("errors_count3", "telemetry messages dropped", h.dropped_out),
    ]
}

/// Says once per counter that a SYS_STATUS field has saturated (it shows
/// 65535 from then on), so that a ground station reading 65535 knows the
/// count went on.
#[derive(Debug, Clone, Default)]
pub struct SaturationReport {
    told: Vec<&'static str>,
}

impl SaturationReport {
    /// The text for each counter that saturated since the last call.
    pub fn news(&mut self, counters: &[ErrorCounter]) -> Vec<String> {
        let mut texts = Vec::new();
        for c in counters {
            if c.saturated() && !self.told.contains(&c.field) {
                self.told.push(c.field);
                texts.push(format!(
                    "SYS_STATUS {} ({}) past 65535: it stays at 65535, total {}",
                    c.field, c.counts, c.total
                ));
            }
        }
        texts
    }
}

/// Each stream's rate and next-due time in simulated seconds. The rates
/// are read from the SR_* parameters when they change ([`Self::set_rates`]),
/// not looked up by name on every call.
#[derive(Debug, Clone)]
pub struct Scheduler {
    rates_hz: [f64; STREAMS.len()],
    next_due_s: [f64; STREAMS.len()],
    /// faster rates the links ask for (MAV_CMD_SET_MESSAGE_INTERVAL); the
    /// link gives each its own share
    requested: streams::RateRequests,
}

impl Scheduler {
    /// Every stream due at once, at the rates `params` sets.
    pub fn new(params: &ParamSet) -> Self {
        let mut s = Self {
            rates_hz: [0.0; STREAMS.len()],
            next_due_s: [0.0; STREAMS.len()],
            requested: streams::RateRequests::default(),
        };
        s.set_rates(params);
        s
    }

    /// New SR_* rates; each stream keeps its next-due time.
    pub fn set_rates(&mut self, params: &ParamSet) {
        for (hz, id) in self.rates_hz.iter_mut().zip(STREAMS) {
            *hz = Stream::from_id(id).map_or(0.0, |s| s.configured_hz(params));
        }
    }

    /// The fastest rates the links ask for; a stream runs at the faster of
    /// its SR_* rate and these.
    pub fn set_requested(&mut self, requested: streams::RateRequests) {
        self.requested = requested;
    }

    fn rate_hz(&self, i: usize) -> f64 {
        let asked = Stream::from_id(STREAMS[i]).and_then(|s| self.requested.get(s));
        asked.map_or(self.rates_hz[i], |hz| hz.max(self.rates_hz[i]))
    }

    /// The shortest period of the streams that run: no stream falls due
    /// between two calls to [`Self::due`] this far apart.
    pub fn fastest_period_s(&self) -> f64 {
        let fastest_hz = (0..STREAMS.len())
            .map(|i| self.rate_hz(i))
            .fold(1.0, f64::max);
        1.0 / fastest_hz
    }

    /// Ids due at `now_s`.
    pub fn due(&mut self, now_s: f64) -> Vec<u32> {
        let mut out = Vec::new();
        for (i, id) in STREAMS.iter().enumerate() {
            let hz = self.rate_hz(i);
            if hz <= 0.0 || !hz.is_finite() {
                continue;
            }
            let period = 1.0 / hz;
            // A stream made faster (0.01 Hz, then 20 Hz) is due at once, not
            // at the next-due time the slow rate set.
            if self.next_due_s[i] - now_s > period {
                self.next_due_s[i] = now_s;
            }
            if now_s >= self.next_due_s[i] {
                out.push(*id);
                // Keep the phase; after a long gap restart from now.
                self.next_due_s[i] = if now_s - self.next_due_s[i] > period {
                    now_s + period
                } else {
                    self.next_due_s[i] + period
                };
            }
        }
        out
    }
}

fn ms(time_s: f64) -> u32 {
    (time_s * 1000.0).round().max(0.0) as u64 as u32
}

fn pwm(norm: f64) -> u16 {
    (1500.0 + 500.0 * norm.clamp(-1.0, 1.0)).round() as u16
}

/// Builds message `id` for step `r`.
pub fn build(id: u32, r: &StepResult, v: &Vehicle, h: &LoopHealth) -> Option<Msg> {
    let d = &r.sensors;
    let t = d.time_s;
    let msg = match Stream::from_id(id)? {
        Stream::Heartbeat => apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: v.custom_mode(),
            mavtype: apm::MavType::MAV_TYPE_FIXED_WING,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_GENERIC,
            base_mode: v.mode_flags(),
            system_status: match (v.mode(), v.armed()) {
                (Mode::Failsafe, _) => apm::MavState::MAV_STATE_CRITICAL,
                (_, true) => apm::MavState::MAV_STATE_ACTIVE,
                (_, false) => apm::MavState::MAV_STATE_STANDBY,
            },
            mavlink_version: 3,
        }),
        Stream::SysStatus => {
            use crate::control::monitor::Sensor;
            use apm::MavSysStatusSensor as S;
            let present = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
                | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                | S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
                | S::MAV_SYS_STATUS_AHRS
                | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION;
            // health: the monitors' latches (docs/faults.md) — air data
            // (the vanes and the airspeed) as DIFFERENTIAL_PRESSURE, the
            // gyros as 3D_GYRO, the attitude as AHRS
            let mut health = present;
            for (sensor, bit) in [
                (
                    Sensor::AlphaVane,
                    S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE,
                ),
                (
                    Sensor::BetaVane,
                    S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE,
                ),
                (
                    Sensor::Airspeed,
                    S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE,
                ),
                (Sensor::Gyro, S::MAV_SYS_STATUS_SENSOR_3D_GYRO),
                (Sensor::Attitude, S::MAV_SYS_STATUS_AHRS),
            ] {
                if !v.sensor_trusted(sensor) {
                    health.remove(bit);
                }
            }
            let [comm, count1, count2, count3] = error_counters(h, v);
            apm::MavMessage::SYS_STATUS(apm::SYS_STATUS_DATA {
                onboard_control_sensors_present: present,
                onboard_control_sensors_enabled: present,
                onboard_control_sensors_health: health,
                load: h.load_permille,
                voltage_battery: u16::MAX,
                current_battery: -1,
                battery_remaining: -1,
                errors_comm: comm.field_value(),
                errors_count1: count1.field_value(),
                errors_count2: count2.field_value(),
                errors_count3: count3.field_value(),
                ..apm::SYS_STATUS_DATA::default()
            })
        }
        Stream::Attitude => apm::MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            time_boot_ms: ms(t),
            roll: d.roll_rad as f32,
            pitch: d.pitch_rad as f32,
            yaw: d.yaw_rad() as f32,
            rollspeed: d.omega_body_radps[0] as f32,
            pitchspeed: d.omega_body_radps[1] as f32,
            yawspeed: d.omega_body_radps[2] as f32,
        }),
        Stream::AoaSsa => apm::MavMessage::AOA_SSA(apm::AOA_SSA_DATA {
            time_usec: (t * 1e6).round().max(0.0) as u64,
            AOA: d.alpha_rad.to_degrees() as f32,
            SSA: d.beta_rad.to_degrees() as f32,
        }),
        Stream::VfrHud => {
            let [vn, ve, vd] = d.velocity_ned_mps;
            apm::MavMessage::VFR_HUD(apm::VFR_HUD_DATA {
                airspeed: d.airspeed_mps as f32,
                groundspeed: vn.hypot(ve) as f32,
                alt: d.altitude_m as f32,
                climb: -vd as f32,
                heading: d.yaw_rad().to_degrees().rem_euclid(360.0).round() as i16,
                throttle: (r.commands.throttle * 100.0).round() as u16,
            })
        }
        Stream::GlobalPositionInt => {
            let [vn, ve, vd] = d.velocity_ned_mps;
            let cm = |v: f64| (v * 100.0).round() as i16;
            apm::MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA {
                time_boot_ms: ms(t),
                lat: (d.lat_deg * 1e7).round() as i32,
                lon: (d.lon_deg * 1e7).round() as i32,
                alt: (d.altitude_m * 1000.0).round() as i32,
                relative_alt: (d.altitude_m * 1000.0).round() as i32,
                vx: cm(vn),
                vy: cm(ve),
                vz: cm(vd),
                hdg: (d.yaw_rad().to_degrees().rem_euclid(360.0) * 100.0).round() as u16,
            })
        }
        Stream::AttitudeTarget => apm::MavMessage::ATTITUDE_TARGET(apm::ATTITUDE_TARGET_DATA {
            time_boot_ms: ms(t),
            q: [1.0, 0.0, 0.0, 0.0],
            // The inner loop commands α, β, p_s, not an attitude: only the
            // roll rate (p_s_ref) and thrust are meaningful here.
            body_roll_rate: r.setpoint.ps_radps as f32,
            body_pitch_rate: 0.0,
            body_yaw_rate: 0.0,
            thrust: r.commands.throttle as f32,
            type_mask: apm::AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
                | apm::AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                | apm::AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
        }),
        Stream::ServoOutputRaw => {
            let c = &r.commands;
            apm::MavMessage::SERVO_OUTPUT_RAW(apm::SERVO_OUTPUT_RAW_DATA {
                time_usec: ((t * 1e6).round().max(0.0) as u64) as u32,
                // ArduPilot plane order: aileron, elevator, throttle, rudder.
                servo1_raw: pwm(c.aileron_norm),
                servo2_raw: pwm(c.elevator_norm),
                servo3_raw: (1000.0 + 1000.0 * c.throttle.clamp(0.0, 1.0)).round() as u16,
                servo4_raw: pwm(c.rudder_norm),
                ..apm::SERVO_OUTPUT_RAW_DATA::default()
            })
        }
        Stream::ControllerState => return Some(Msg::Bs(controller_state(r, v))),
        Stream::MissionCurrent => return Some(v.mission_current()),
        // home is the NED origin, on the ground (hil.rs)
        Stream::HomePosition => apm::MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA {
            latitude: (crate::link::hil::HOME_LAT_DEG * 1e7).round() as i32,
            longitude: (crate::link::hil::HOME_LON_DEG * 1e7).round() as i32,
            q: [1.0, 0.0, 0.0, 0.0],
            time_usec: (t * 1e6).round() as u64,
            ..apm::HOME_POSITION_DATA::default()
        }),
    };
    Some(Msg::Std(msg))
}

/// BACKSTEP_CONTROLLER_STATE from the step and the law's named signals
/// (a field whose signal the law does not publish is NaN).
fn controller_state(r: &StepResult, v: &Vehicle) -> backstep::MavMessage {
    let out = v.output();
    let sig = |name: &str| v.signal(name).unwrap_or(f64::NAN) as f32;
    let f = |x: f64| x as f32;
    backstep::MavMessage::BACKSTEP_CONTROLLER_STATE(backstep::BACKSTEP_CONTROLLER_STATE_DATA {
        time_boot_ms: ms(r.sensors.time_s),
        alpha: f(r.sensors.alpha_rad),
        alpha_hat: sig("alpha_yhat_rad"),
        q_s_hat: sig("qs_hat_radps"),
        beta: f(r.sensors.beta_rad),
        beta_hat: sig("beta_yhat_rad"),
        r_s_hat: -sig("minus_rs_hat_radps"),
        p_s: sig("ps_radps"),
        alpha_ref: sig("alpha_r_rad"),
        beta_ref: sig("beta_r_rad"),
        p_s_ref: f(r.setpoint.ps_radps),
        z1_alpha: sig("alpha_z1_rad"),
        z2_alpha: sig("alpha_z2_radps"),
        z1_beta: sig("beta_z1_rad"),
        z2_beta: sig("beta_z2_radps"),
        u1: f(out.u_stab_radps2[0]),
        u2: f(out.u_stab_radps2[1]),
        u3: f(out.u_stab_radps2[2]),
        elevator: f(r.commands.elevator_norm),
        aileron: f(r.commands.aileron_norm),
        rudder: f(r.commands.rudder_norm),
        throttle: f(r.commands.throttle),
        mode: v.mode() as u8,
        law: v.active_law().code(),
        status: u8::from(matches!(
            out.status,
            crate::control::ControlStatus::HeldLastGood(_)
        )),
    })
}

#[cfg(test)]
mod tests {
    use mavlink::MessageData;

    use super::*;

    #[test]
    fn a_saturated_error_counter_is_told_once_and_its_field_stays_at_the_top() {
        let counter = |field, total| ErrorCounter {
            field,
            counts: "things",
            total,
        };
        let limit = u64::from(u16::MAX);
        let mut report = SaturationReport::default();
        let below = [counter("errors_comm", limit), counter("errors_count1", 3)];
        assert!(report.news(&below).is_empty());
        assert_eq!(below[0].field_value(), u16::MAX);
        let past = [
            counter("errors_comm", limit + 1),
            counter("errors_count1", 3),
        ];
        let news = report.news(&past);
        assert_eq!(news.len(), 1, "{news:?}");
        assert!(news[0].contains("errors_comm") && news[0].contains(&(limit + 1).to_string()));
        assert_eq!(past[0].field_value(), u16::MAX);
        // still past: nothing new; a second counter past: its own text
        let later = [
            counter("errors_comm", 10 * limit),
            counter("errors_count1", limit + 7),
        ];
        let news = report.news(&later);
        assert_eq!(news.len(), 1, "{news:?}");
        assert!(news[0].contains("errors_count1"), "{news:?}");
        assert!(report.news(&later).is_empty());
    }

    /// How many ATTITUDE messages are due in `span_s` of 400 Hz steps from `t0_s`.
    fn attitudes(s: &mut Scheduler, t0_s: f64, span_s: f64) -> usize {
        let steps = (span_s * 400.0).round() as usize;
        (0..steps)
            .filter(|k| {
                s.due(t0_s + *k as f64 / 400.0)
                    .contains(&apm::ATTITUDE_DATA::ID)
            })
            .count()
    }

    #[test]
    fn a_stream_set_very_slow_then_fast_again_is_fast_at_once() {
        let mut p = ParamSet::defaults();
        p.set("SR_ATTITUDE", 20.0).expect("in range");
        let mut s = Scheduler::new(&p);
        assert_eq!(attitudes(&mut s, 0.0, 1.0), 20);
        // 0.01 Hz (the lowest a GCS can ask for with an interval of 100 s)
        p.set("SR_ATTITUDE", 0.01).expect("in range");
        s.set_rates(&p);
        attitudes(&mut s, 1.0, 1.0);
        p.set("SR_ATTITUDE", 20.0).expect("in range");
        s.set_rates(&p);
        let n = attitudes(&mut s, 2.0, 1.0);
        assert!((19..=21).contains(&n), "{n} ATTITUDE in the second after");
    }
}
