//! The plant seam's messages (DESIGN.md §4, "Plant link"): what the plant
//! says (HIL_STATE_QUATERNION + AOA_SSA) and what the autopilot answers
//! (HIL_ACTUATOR_CONTROLS).
//!
//! Both the in-process link and the TCP 4560 link carry exactly these message
//! values, so both quantise the plant's state identically (f32 fields,
//! integer cm/s, mm, degE7) and a run gives the same trajectory either way.

use backstep_airframe::{trig, ActuatorCommands};

use super::dialect::apm;

/// Home of the flat-earth NED frame: Linköping/Malmen (58.4023 N, 15.5257 E),
/// ground at sea level. North/east metres become latitude/longitude by the
/// local radius of a spherical earth.
pub const HOME_LAT_DEG: f64 = 58.4023;
/// See [`HOME_LAT_DEG`].
pub const HOME_LON_DEG: f64 = 15.5257;
const EARTH_RADIUS_M: f64 = 6_371_000.0;
const G0_MPS2: f64 = 9.80665;

/// HIL_ACTUATOR_CONTROLS.controls channel assignment.
pub mod channel {
    /// aileron, normalised −1..1
    pub const AILERON: usize = 0;
    /// elevator, normalised −1..1
    pub const ELEVATOR: usize = 1;
    /// rudder, normalised −1..1
    pub const RUDDER: usize = 2;
    /// throttle 0..1
    pub const THROTTLE: usize = 3;
    /// u1 = ṗ_s command (rad/s², used by the ideal airframe)
    pub const U1: usize = 4;
    /// u2 = q̇_s command (rad/s²)
    pub const U2: usize = 5;
    /// u3 = ṙ_s command (rad/s²)
    pub const U3: usize = 6;
}

/// What the plant's sensors read at one instant, in SI units (the plant
/// crate's `SensorReadings`, reduced to what crosses the seam).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantSample {
    /// simulated time
    pub time_s: f64,
    /// time of the vanes' last fresh reading (≤ `time_s`; lags on dropout)
    pub vane_time_s: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub airspeed_mps: f64,
    /// body rates [p, q, r]
    pub omega_body_radps: [f64; 3],
    /// attitude quaternion [w, x, y, z], body to NED
    pub quaternion: [f64; 4],
    pub position_ned_m: [f64; 3],
    pub velocity_ned_mps: [f64; 3],
    /// specific force in body axes
    pub accel_body_mps2: [f64; 3],
}

/// One sensor frame as it crosses the seam.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFrame {
    pub state: apm::HIL_STATE_QUATERNION_DATA,
    pub vanes: apm::AOA_SSA_DATA,
}

/// `v.round()` (half away from zero) for the integer casts below, without
/// the libm call the baseline x86-64 target makes for it (no SSE4.1 `roundsd`;
/// a dozen per frame). Truncate, then step away from zero when the dropped
/// part is at least one half. Exact for every f64: `v − trunc(v)` is exact,
/// and from 2⁵² up every f64 is already whole. Only the sign of a zero result
/// can differ from `f64::round`, which no integer cast sees.
/// Doubles from 2^52 on are whole.
const WHOLE_FROM: f64 = 4_503_599_627_370_496.0;

fn round_for_cast(v: f64) -> f64 {
    if v.is_nan() || v.abs() >= WHOLE_FROM {
        return v; // whole already, ±∞ or NaN
    }
    let t = (v as i64) as f64;
    let dropped = v - t;
    if dropped >= 0.5 {
        t + 1.0
    } else if dropped <= -0.5 {
        t - 1.0
    } else {
        t
    }
}

/// A frame's `time_usec` for `time_s`: the µs rounded half away from zero;
/// 0 before the start and for a non-finite time.
pub fn usec(time_s: f64) -> u64 {
    if time_s.is_finite() && time_s > 0.0 {
        round_for_cast(time_s * US_PER_S) as u64
    } else {
        0
    }
}

/// Saturating float-to-integer casts (Rust `as` saturates and maps NaN to 0).
fn sat_i16(v: f64) -> i16 {
    round_for_cast(v) as i16
}

fn sat_u16(v: f64) -> u16 {
    round_for_cast(v) as u16
}

fn sat_i32(v: f64) -> i32 {
    round_for_cast(v) as i32
}

// The units of the frames' integer and f32 fields, one conversion each way.
// The frames ([`encode_sensors`], [`decode_sensors`]) and
// [`quantise_sensors`] go through the same ones: one quantisation.
const US_PER_S: f64 = 1e6;
const S_PER_US: f64 = 1e-6;
const CM_PER_M: f64 = 100.0;
const MM_PER_M: f64 = 1000.0;
const DEG_E7_PER_DEG: f64 = 1e7;
const DEG_PER_DEG_E7: f64 = 1e-7;
const MILLI_G_PER_G: f64 = 1000.0;

/// A `time_usec` field as seconds.
fn seconds(time_usec: u64) -> f64 {
    time_usec as f64 * S_PER_US
}

/// A velocity as cm/s (HIL_STATE_QUATERNION vx, vy, vz).
fn cm_s_i16(v_mps: f64) -> i16 {
    sat_i16(v_mps * CM_PER_M)
}

/// An airspeed as cm/s (ind_airspeed, true_airspeed).
fn cm_s_u16(v_mps: f64) -> u16 {
    sat_u16(v_mps * CM_PER_M)
}

fn from_cm_s(v_cms: impl Into<f64>) -> f64 {
    v_cms.into() / CM_PER_M
}

/// An altitude as mm.
fn mm(h_m: f64) -> i32 {
    sat_i32(h_m * MM_PER_M)
}

fn from_mm(h_mm: i32) -> f64 {
    f64::from(h_mm) / MM_PER_M
}

/// A latitude or longitude as degE7.
fn deg_e7(deg: f64) -> i32 {
    sat_i32(deg * DEG_E7_PER_DEG)
}

fn from_deg_e7(v: i32) -> f64 {
    f64::from(v) * DEG_PER_DEG_E7
}

/// A specific force as milli-g.
fn milli_g(a_mps2: f64) -> i16 {
    sat_i16(a_mps2 / G0_MPS2 * MILLI_G_PER_G)
}

/// A vane angle as AOA_SSA carries it: f32 degrees.
fn vane_deg(angle_rad: f64) -> f32 {
    angle_rad.to_degrees() as f32
}

fn from_vane_deg(angle_deg: f32) -> f64 {
    f64::from(angle_deg).to_radians()
}

/// Flat-earth NED position to (lat, lon) in degrees.
pub fn ned_to_lat_lon_deg(north_m: f64, east_m: f64) -> (f64, f64) {
    let lat = HOME_LAT_DEG + (north_m / EARTH_RADIUS_M).to_degrees();
    let lon = HOME_LON_DEG + (east_m / HOME_PARALLEL_RADIUS_M).to_degrees();
    (lat, lon)
}

/// Radius of the home parallel, R·cos(58.4023°) (a test checks the digits):
/// a constant, so a frame costs no cosine.
const HOME_PARALLEL_RADIUS_M: f64 = 3_338_096.376_503_594;

/// Plant side: encode one sample.
pub fn encode_sensors(s: &PlantSample) -> SensorFrame {
    let (lat, lon) = ned_to_lat_lon_deg(s.position_ned_m[0], s.position_ned_m[1]);
    let altitude_m = -s.position_ned_m[2];
    let tas_cms = cm_s_u16(s.airspeed_mps);
    let state = apm::HIL_STATE_QUATERNION_DATA {
        time_usec: usec(s.time_s),
        attitude_quaternion: s.quaternion.map(|v| v as f32),
        rollspeed: s.omega_body_radps[0] as f32,
        pitchspeed: s.omega_body_radps[1] as f32,
        yawspeed: s.omega_body_radps[2] as f32,
        lat: deg_e7(lat),
        lon: deg_e7(lon),
        alt: mm(altitude_m),
        vx: cm_s_i16(s.velocity_ned_mps[0]),
        vy: cm_s_i16(s.velocity_ned_mps[1]),
        vz: cm_s_i16(s.velocity_ned_mps[2]),
        ind_airspeed: tas_cms,
        true_airspeed: tas_cms,
        xacc: milli_g(s.accel_body_mps2[0]),
        yacc: milli_g(s.accel_body_mps2[1]),
        zacc: milli_g(s.accel_body_mps2[2]),
    };
    let vanes = apm::AOA_SSA_DATA {
        time_usec: usec(s.vane_time_s),
        AOA: vane_deg(s.alpha_rad),
        SSA: vane_deg(s.beta_rad),
    };
    SensorFrame { state, vanes }
}

/// What the autopilot reads out of a frame (SI units, f64).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DecodedSensors {
    pub time_s: f64,
    pub vane_time_s: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub omega_body_radps: [f64; 3],
    pub roll_rad: f64,
    pub pitch_rad: f64,
    /// the frame's attitude quaternion [w, x, y, z] (for [`Self::yaw_rad`])
    pub quaternion: [f64; 4],
    pub airspeed_mps: f64,
    pub altitude_m: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub velocity_ned_mps: [f64; 3],
}

impl DecodedSensors {
    /// ZYX yaw ψ. Only telemetry reads it, so it is computed on demand: the
    /// control step needs roll and pitch alone.
    pub fn yaw_rad(&self) -> f64 {
        trig::euler_of(self.quaternion).2
    }
}

/// Autopilot side: decode one frame.
pub fn decode_sensors(f: &SensorFrame) -> DecodedSensors {
    let q = f.state.attitude_quaternion.map(f64::from);
    let (roll_rad, pitch_rad) = trig::roll_pitch_of(q);
    DecodedSensors {
        time_s: seconds(f.state.time_usec),
        vane_time_s: seconds(f.vanes.time_usec),
        alpha_rad: from_vane_deg(f.vanes.AOA),
        beta_rad: from_vane_deg(f.vanes.SSA),
        omega_body_radps: [
            f64::from(f.state.rollspeed),
            f64::from(f.state.pitchspeed),
            f64::from(f.state.yawspeed),
        ],
        roll_rad,
        pitch_rad,
        quaternion: q,
        airspeed_mps: from_cm_s(f.state.true_airspeed),
        altitude_m: from_mm(f.state.alt),
        lat_deg: from_deg_e7(f.state.lat),
        lon_deg: from_deg_e7(f.state.lon),
        velocity_ned_mps: [
            from_cm_s(f.state.vx),
            from_cm_s(f.state.vy),
            from_cm_s(f.state.vz),
        ],
    }
}

/// The values [`decode_sensors`] reads out of [`encode_sensors`]`(s)`, without
/// building the frame. Everything the control step reads crosses the seam's
/// quantisation through the same conversions (µs time, f32 angles and rates,
/// cm/s airspeed, mm altitude), so the law sees what it would see over the
/// link. Roll and pitch are the f32-rounded Euler angles `roll_rad`,
/// `pitch_rad` of the sample's own attitude rather than angles re-derived
/// (two libm calls) from the f32 quaternion: they agree with the frame's to
/// f32 round-off (≈ 1e-7 rad). Position and velocity, which only telemetry
/// reads (and rounds to its own integer fields), are passed at full
/// precision. `backstep fly` reads its plant this way.
pub fn quantise_sensors(s: &PlantSample, roll_rad: f64, pitch_rad: f64) -> DecodedSensors {
    let f32_of = |v: f64| f64::from(v as f32);
    let [p, q, r] = s.omega_body_radps;
    let [qw, qx, qy, qz] = s.quaternion;
    let (lat_deg, lon_deg) = ned_to_lat_lon_deg(s.position_ned_m[0], s.position_ned_m[1]);
    let time_us = usec(s.time_s);
    // a fresh vane reading carries the frame's own time
    let vane_us = if s.vane_time_s == s.time_s {
        time_us
    } else {
        usec(s.vane_time_s)
    };
    DecodedSensors {
        time_s: seconds(time_us),
        vane_time_s: seconds(vane_us),
        alpha_rad: from_vane_deg(vane_deg(s.alpha_rad)),
        beta_rad: from_vane_deg(vane_deg(s.beta_rad)),
        omega_body_radps: [f32_of(p), f32_of(q), f32_of(r)],
        roll_rad: f32_of(roll_rad),
        pitch_rad: f32_of(pitch_rad),
        quaternion: [f32_of(qw), f32_of(qx), f32_of(qy), f32_of(qz)],
        airspeed_mps: from_cm_s(cm_s_u16(s.airspeed_mps)),
        altitude_m: from_mm(mm(-s.position_ned_m[2])),
        lat_deg,
        lon_deg,
        velocity_ned_mps: s.velocity_ned_mps,
    }
}

/// Autopilot side: encode the answer to the frame stamped `time_usec`.
pub fn encode_actuators(
    c: &ActuatorCommands,
    time_usec: u64,
    mode: apm::MavModeFlag,
) -> apm::HIL_ACTUATOR_CONTROLS_DATA {
    let mut controls = [0.0f32; 16];
    controls[channel::AILERON] = c.aileron_norm as f32;
    controls[channel::ELEVATOR] = c.elevator_norm as f32;
    controls[channel::RUDDER] = c.rudder_norm as f32;
    controls[channel::THROTTLE] = c.throttle as f32;
    controls[channel::U1] = c.omega_dot_stab_radps2[0] as f32;
    controls[channel::U2] = c.omega_dot_stab_radps2[1] as f32;
    controls[channel::U3] = c.omega_dot_stab_radps2[2] as f32;
    apm::HIL_ACTUATOR_CONTROLS_DATA {
        time_usec,
        flags: apm::HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
        controls,
        mode,
    }
}

/// The largest |u| the plant takes from a foreign autopilot (rad/s²): far
/// past any aircraft's authority, a bound only against absurd values.
const U_MAX_RADPS2: f64 = 1e6;

/// Plant side: decode the answer. Non-finite values (from a foreign
/// autopilot) become neutral and are flagged: the plant never integrates NaN.
pub fn decode_actuators(m: &apm::HIL_ACTUATOR_CONTROLS_DATA) -> (ActuatorCommands, bool) {
    let mut bad = false;
    let mut get = |i: usize, lo: f64, hi: f64| {
        let v = f64::from(m.controls[i]);
        if v.is_finite() {
            v.clamp(lo, hi)
        } else {
            bad = true;
            0.0
        }
    };
    let c = ActuatorCommands {
        aileron_norm: get(channel::AILERON, -1.0, 1.0),
        elevator_norm: get(channel::ELEVATOR, -1.0, 1.0),
        rudder_norm: get(channel::RUDDER, -1.0, 1.0),
        throttle: get(channel::THROTTLE, 0.0, 1.0),
        omega_dot_stab_radps2: [
            get(channel::U1, -U_MAX_RADPS2, U_MAX_RADPS2),
            get(channel::U2, -U_MAX_RADPS2, U_MAX_RADPS2),
            get(channel::U3, -U_MAX_RADPS2, U_MAX_RADPS2),
        ],
    };
    (c, bad)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> PlantSample {
        let half = 0.3f64 / 2.0;
        PlantSample {
            time_s: 1.25,
            vane_time_s: 1.25,
            alpha_rad: 0.0443,
            beta_rad: -0.01,
            airspeed_mps: 168.2,
            omega_body_radps: [0.1, -0.02, 0.003],
            quaternion: [half.cos(), half.sin(), 0.0, 0.0],
            position_ned_m: [1000.0, -500.0, -1000.0],
            velocity_ned_mps: [168.0, 1.0, -0.5],
            accel_body_mps2: [0.0, 0.0, -9.81],
        }
    }

    #[test]
    fn sensor_frame_round_trip_keeps_f32_precision() {
        let s = sample();
        let d = decode_sensors(&encode_sensors(&s));
        assert!((d.alpha_rad - s.alpha_rad).abs() < 1e-8);
        assert!((d.beta_rad - s.beta_rad).abs() < 1e-8);
        assert!((d.roll_rad - 0.3).abs() < 1e-6);
        assert!(d.pitch_rad.abs() < 1e-6);
        assert!((d.altitude_m - 1000.0).abs() < 1e-3);
        assert!((d.airspeed_mps - 168.2).abs() < 0.006);
        assert!((d.time_s - 1.25).abs() < 1e-9);
        let (lat, lon) = ned_to_lat_lon_deg(1000.0, -500.0);
        assert!((d.lat_deg - lat).abs() < 1e-6 && (d.lon_deg - lon).abs() < 1e-6);
        // 1 km north is 1/111.2 of a degree
        assert!(((lat - HOME_LAT_DEG) * 111_195.0 - 1000.0).abs() < 1.0);
    }

    /// f32 round-off of an angle near π, the largest roll or yaw there is
    const F32_ANGLE_TOL_RAD: f64 = 4e-7;
    /// half a unit of HIL_STATE_QUATERNION's lat/lon (degE7), with round-off
    const DEG_E7: f64 = 0.51e-7;
    /// half a unit of its velocities (cm/s)
    const CM_S: f64 = 0.0051;

    #[test]
    fn quantise_sensors_gives_the_frames_values() {
        // attitudes over the sphere, away from the pitch singularity
        for (k, (roll, pitch, yaw)) in [
            (0.3, 0.0, 0.0),
            (-1.2, 0.4, 2.9),
            (2.8, -1.1, -0.7),
            (0.05, 1.3, 1.0),
        ]
        .into_iter()
        .enumerate()
        {
            let q = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw);
            let s = PlantSample {
                time_s: 1.25 + k as f64 * 0.0123,
                vane_time_s: 1.2,
                quaternion: [q.w, q.i, q.j, q.k],
                alpha_rad: 0.0443 * k as f64,
                ..sample()
            };
            let framed = decode_sensors(&encode_sensors(&s));
            let quick = quantise_sensors(&s, roll, pitch);
            assert!((quick.roll_rad - framed.roll_rad).abs() < F32_ANGLE_TOL_RAD);
            assert!((quick.pitch_rad - framed.pitch_rad).abs() < F32_ANGLE_TOL_RAD);
            // position and velocity within the frame's integer steps
            assert!(
                (quick.lat_deg - framed.lat_deg).abs() <= DEG_E7
                    && (quick.lon_deg - framed.lon_deg).abs() <= DEG_E7
            );
            for i in 0..3 {
                assert!((quick.velocity_ned_mps[i] - framed.velocity_ned_mps[i]).abs() <= CM_S);
            }
            // every other field is the frame's, bit for bit
            let same = DecodedSensors {
                roll_rad: framed.roll_rad,
                pitch_rad: framed.pitch_rad,
                lat_deg: framed.lat_deg,
                lon_deg: framed.lon_deg,
                velocity_ned_mps: framed.velocity_ned_mps,
                ..quick
            };
            assert_eq!(same, framed, "attitude {k}");
        }
    }

    #[test]
    fn home_parallel_radius_is_r_cos_lat() {
        let r = EARTH_RADIUS_M * trig::cos(HOME_LAT_DEG.to_radians());
        assert!((HOME_PARALLEL_RADIUS_M - r).abs() <= 1e-15 * r, "{r}");
    }

    #[test]
    fn round_for_cast_matches_f64_round() {
        let mut values = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.499_999_999_999_999_94,
            -0.499_999_999_999_999_94,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            9.3e18,
            -9.3e18,
            1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        // a deterministic spread over the magnitudes the frames carry
        let mut x = 0x2545_f491_4f6c_dd1d_u64;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let unit = (x >> 11) as f64 / (1u64 << 53) as f64;
            let scale = 10f64.powi((x % 12) as i32);
            values.push((unit - 0.5) * scale);
        }
        for v in values {
            let (ours, std) = (round_for_cast(v), v.round());
            assert!(ours == std || ours.is_nan() && std.is_nan(), "{v:e}");
            assert_eq!(ours as i16, std as i16, "{v:e}");
            assert_eq!(ours as u64, std as u64, "{v:e}");
        }
        assert_eq!(round_for_cast(f64::NAN) as i32, 0);
    }

    /// Half a microsecond, and a hair for the subtraction's round-off.
    const HALF_US: f64 = 0.5 + 1e-6;

    #[test]
    fn usec_rounds_to_the_nearest_microsecond_half_away_from_zero() {
        assert_eq!(usec(1.25), 1_250_000);
        assert_eq!(usec(2.5e-3), 2_500);
        assert_eq!((usec(0.5e-6), usec(1.5e-6)), (1, 2));
        assert_eq!(usec(0.5e-6_f64.next_down()), 0);
        for before_or_undefined in [0.0, -0.0, -1e-3, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(usec(before_or_undefined), 0, "{before_or_undefined}");
        }
        assert_eq!(usec(f64::MAX), u64::MAX, "saturates");
        // steps of the rates flights use, over a long flight: within half a
        // µs of the time, and never running backwards
        for hz in [400.0, 1000.0, 3000.0, 10_000.0, 7.0] {
            let mut last = 0;
            for k in 0..20_000 {
                let t = k as f64 * 997.0 / hz;
                let us = usec(t);
                assert!((us as f64 - t * 1e6).abs() <= HALF_US, "{t:e}");
                assert!(us >= last, "{t:e}");
                last = us;
            }
        }
    }

    #[test]
    fn decoded_yaw_is_the_frames_euler_yaw() {
        let half = 0.2f64 / 2.0;
        let mut s = sample();
        s.quaternion = [half.cos(), 0.0, 0.0, half.sin()];
        let frame = encode_sensors(&s);
        let d = decode_sensors(&frame);
        let q = frame.state.attitude_quaternion.map(f64::from);
        assert_eq!(d.yaw_rad(), trig::euler_of(q).2);
        assert!((d.yaw_rad() - 0.2).abs() < 1e-6);
        assert_eq!((d.roll_rad, d.pitch_rad), {
            let (r, p, _) = trig::euler_of(q);
            (r, p)
        });
    }

    #[test]
    fn actuator_answer_round_trip_and_nan_is_neutralised() {
        let c = ActuatorCommands {
            elevator_norm: -0.25,
            aileron_norm: 0.5,
            rudder_norm: 0.0,
            throttle: 0.625,
            omega_dot_stab_radps2: [1.0, -2.0, 3.0],
        };
        let m = encode_actuators(&c, 5, apm::MavModeFlag::empty());
        let (d, bad) = decode_actuators(&m);
        assert!(!bad);
        assert_eq!(d, c);
        let mut m2 = m.clone();
        m2.controls[channel::ELEVATOR] = f32::NAN;
        let (d2, bad2) = decode_actuators(&m2);
        assert!(bad2);
        assert_eq!(d2.elevator_norm, 0.0);
    }
}
