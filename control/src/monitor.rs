//! Sensor monitors: for every sensor a law uses, whether it can be
//! trusted at this sample, and the residuals that say so (docs/faults.md).
//!
//! Each sensor has its own checks, each with its own threshold and
//! persistence time (the FD_* rows of the parameter table):
//!
//! - **non-finite** (at once), **out of range** (a reading beyond the
//!   sensor's travel), **stale** (no fresh vane reading for FS_SENS_TIMEOUT);
//! - **analytical redundancy for the vanes**: α and β synthesised from the
//!   attitude, the NED inertial velocity and the wind estimate
//!   ([`AirSynthesis`]); a stuck, drifting, biased or spiking vane parts
//!   from its synthesised twin;
//! - **thresholds that follow the turbulence**: a gust is wind the vanes
//!   and the pitot feel and the synthesis does not, so each air-data
//!   threshold is at least FD_TURB_K times the rms of the fast part of the
//!   *other* air-data residuals (the gusts' ω⁻² tail, which a stuck,
//!   drifting or biased sensor lacks); no sensor's fault raises its own
//!   threshold ([`AirDataLimits`]);
//! - **gyro against attitude**: the pitch attitude propagated from the
//!   gyros (washed out toward the measured attitude) parts from the
//!   measured pitch when a gyro sticks or spikes. The gyro is blamed: the
//!   observer's q̂_s, the third source, peaks too far in a maneuver to
//!   arbitrate (its disagreement with the gyro is published, not judged).
//!
//! The sensors lag differently (the airframe's `[sensors]` transfer
//! functions: vanes, gyros and attitude): the synthesis leads the measured
//! roll and pitch by FD_ATT_LAG along the gyros' Euler rates, and its α, β
//! are lagged by FD_VANE_LAG before they are compared with the vanes, so
//! that a steady pitch rate leaves no residual; the gyro-propagated pitch
//! is compared with the measured pitch led by FD_ATT_LAG − FD_GYRO_LAG.
//! Beyond FD_PITCH_GATE of pitch the Euler angles the attitude sensor
//! filters approach their singularity (roll and heading flip at 90°): the
//! residual checks pause there (their filters and the propagated pitch
//! restart past it) and the wind estimate holds.
//!
//! The wind estimate is the inertial velocity minus the air velocity the
//! vanes and the airspeed sensor measure, the mean of its first second,
//! then low-passed over FD_WIND_TAU while all air data is healthy, frozen
//! the moment any of it is not. The vane and airspeed residuals are judged
//! from the end of that first second.
//!
//! Pure arithmetic on the sample: no allocation, no clock.

use crate::law::{required, LawError, ParamSource};
use crate::model::SinCos;
use crate::MIN_AIRSPEED_MPS;
use backstep_airframe::trig;

const NAME: &str = "sensor monitors";

/// Why a sensor is not trusted at this sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    NonFinite,
    OutOfRange,
    Stale,
    /// its residual against the analytical redundancy stayed beyond its
    /// threshold for its persistence time
    Residual,
}

impl Fault {
    pub fn name(self) -> &'static str {
        match self {
            Fault::NonFinite => "not finite",
            Fault::OutOfRange => "out of range",
            Fault::Stale => "stale",
            Fault::Residual => "residual",
        }
    }
}

/// The sensors the monitors watch, in one order (reports, latches).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sensor {
    AlphaVane,
    BetaVane,
    Airspeed,
    Gyro,
    Attitude,
}

impl Sensor {
    pub const ALL: [Sensor; 5] = [
        Sensor::AlphaVane,
        Sensor::BetaVane,
        Sensor::Airspeed,
        Sensor::Gyro,
        Sensor::Attitude,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Sensor::AlphaVane => "alpha vane",
            Sensor::BetaVane => "beta vane",
            Sensor::Airspeed => "airspeed",
            Sensor::Gyro => "gyro",
            Sensor::Attitude => "attitude",
        }
    }

    #[inline]
    pub fn index(self) -> usize {
        self as usize
    }
}

/// One threshold and how long it must be exceeded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Threshold {
    pub limit: f64,
    pub persist_s: f64,
}

/// The monitors' parameters (FD_* rows, FS_SENS_TIMEOUT, LOOP_HZ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorGains {
    /// vane α residual |α − α_syn| (rad)
    pub alpha: Threshold,
    /// vane β residual |β − β_syn| (rad)
    pub beta: Threshold,
    /// airspeed residual |V − V_syn| (m/s)
    pub airspeed: Threshold,
    /// pitch from the gyros against the measured pitch (rad)
    pub gyro: Threshold,
    /// first-order lags of the sensors (s): attitude (roll, pitch),
    /// gyros, vanes
    pub attitude_lag_s: f64,
    pub gyro_lag_s: f64,
    pub vane_lag_s: f64,
    /// largest |α|, |β| a vane reads (rad)
    pub vane_max_rad: f64,
    /// largest |p|, |q|, |r| a gyro reads (rad/s)
    pub gyro_max_radps: f64,
    /// no fresh vane reading for this long: stale (s)
    pub stale_s: f64,
    /// time constant of the residual filters (s)
    pub residual_tau_s: f64,
    /// washout of the gyro-propagated pitch toward the measured one (s)
    pub gyro_washout_s: f64,
    /// beyond this |pitch| the residual checks pause (rad)
    pub pitch_gate_rad: f64,
    /// time constant of the wind estimate (s)
    pub wind_tau_s: f64,
    /// the turbulence schedule of the air-data thresholds
    pub turbulence: TurbulenceSchedule,
    pub loop_hz: f64,
}

/// How the air-data thresholds follow the turbulence (FD_TURB_*): each
/// residual's high-frequency part (what is left after a low-pass over
/// `high_pass_s`), in m/s, has its mean square taken over `power_tau_s`;
/// a sensor's threshold is the larger of its own and `k` times the rms
/// of the *other* air-data sensors' parts (docs/faults.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurbulenceSchedule {
    /// threshold per rms of the gusts' high-frequency part (0: fixed
    /// thresholds)
    pub k: f64,
    /// the low-pass whose remainder is the high-frequency part (s)
    pub high_pass_s: f64,
    /// the mean square's time constant (s)
    pub power_tau_s: f64,
}

impl MonitorGains {
    /// The monitors' rows of the parameter table.
    ///
    /// # Errors
    /// A parameter is not in the table.
    pub fn from_params(p: &dyn ParamSource) -> Result<Self, LawError> {
        let v = |name: &'static str| required(p, NAME, name);
        let deg = |name: &'static str| v(name).map(f64::to_radians);
        let t = |limit: f64, persist: &'static str| -> Result<Threshold, LawError> {
            Ok(Threshold {
                limit,
                persist_s: v(persist)?,
            })
        };
        Ok(Self {
            alpha: t(deg("FD_A_RES")?, "FD_A_PERSIST")?,
            beta: t(deg("FD_B_RES")?, "FD_B_PERSIST")?,
            airspeed: t(v("FD_V_RES")?, "FD_V_PERSIST")?,
            gyro: t(deg("FD_G_RES")?, "FD_G_PERSIST")?,
            attitude_lag_s: v("FD_ATT_LAG")?,
            gyro_lag_s: v("FD_GYRO_LAG")?,
            vane_lag_s: v("FD_VANE_LAG")?,
            vane_max_rad: deg("FD_VANE_MAX")?,
            gyro_max_radps: deg("FD_GYRO_MAX")?,
            stale_s: v("FS_SENS_TIMEOUT")?,
            residual_tau_s: v("FD_RES_TAU")?,
            gyro_washout_s: v("FD_G_WASHOUT")?,
            pitch_gate_rad: deg("FD_PITCH_GATE")?,
            wind_tau_s: v("FD_WIND_TAU")?,
            turbulence: TurbulenceSchedule {
                k: v("FD_TURB_K")?,
                high_pass_s: v("FD_TURB_HP")?,
                power_tau_s: v("FD_TURB_TAU")?,
            },
            loop_hz: v("LOOP_HZ")?,
        })
    }
}

/// What the monitors read at one sample (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorInput {
    /// time since the vanes' last fresh reading
    pub vane_age_s: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub airspeed_mps: f64,
    /// gyros [p, q, r], body axes
    pub omega_body_radps: [f64; 3],
    pub roll_rad: f64,
    pub pitch_rad: f64,
    /// attitude quaternion [w, x, y, z], body to NED
    pub quaternion: [f64; 4],
    /// inertial velocity, NED
    pub velocity_ned_mps: [f64; 3],
    /// the observer's q̂_s of the last step (NaN where the law has none)
    pub qs_hat_radps: f64,
}

/// α, β and V_T synthesised from the attitude (led by its lag), the
/// inertial velocity and the wind estimate (NaN where an input is not
/// finite): the present values, which ALTERNATE flies on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirSynthesis {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub airspeed_mps: f64,
}

/// The monitors' residuals at this sample, filtered as they are judged.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Residuals {
    /// α vane − α synthesised (rad)
    pub alpha_rad: f64,
    /// β vane − β synthesised (rad)
    pub beta_rad: f64,
    /// airspeed − airspeed synthesised (m/s)
    pub airspeed_mps: f64,
    /// measured pitch − pitch propagated from the gyros (rad)
    pub gyro_rad: f64,
    /// gyro q − the observer's q̂_s (rad/s)
    pub gyro_observer_radps: f64,
}

/// The air-data thresholds in force at this sample, scheduled on the
/// turbulence (NaN past the pitch gate, where nothing is judged).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirDataLimits {
    /// on |α vane − α synthesised| (rad)
    pub alpha_rad: f64,
    /// on |β vane − β synthesised| (rad)
    pub beta_rad: f64,
    /// on |airspeed − airspeed synthesised| (m/s)
    pub airspeed_mps: f64,
}

impl AirDataLimits {
    fn not_judged() -> Self {
        Self {
            alpha_rad: f64::NAN,
            beta_rad: f64::NAN,
            airspeed_mps: f64::NAN,
        }
    }

    /// The threshold of an air-data sensor (NaN for another).
    pub fn of(&self, s: Sensor) -> f64 {
        match s {
            Sensor::AlphaVane => self.alpha_rad,
            Sensor::BetaVane => self.beta_rad,
            Sensor::Airspeed => self.airspeed_mps,
            Sensor::Gyro | Sensor::Attitude => f64::NAN,
        }
    }
}

/// This sample's verdicts: per sensor, the fault if it is not trusted.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Verdicts {
    pub faults: [Option<Fault>; Sensor::ALL.len()],
}

impl Verdicts {
    pub fn of(&self, s: Sensor) -> Option<Fault> {
        self.faults[s.index()]
    }

    /// Whether α, β and the airspeed are all trusted.
    pub fn air_data_ok(&self) -> bool {
        [Sensor::AlphaVane, Sensor::BetaVane, Sensor::Airspeed]
            .iter()
            .all(|s| self.of(*s).is_none())
    }
}

/// The monitors' result at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorOutput {
    pub verdicts: Verdicts,
    pub residuals: Residuals,
    /// the air-data thresholds the residuals were judged against
    pub limits: AirDataLimits,
    pub synthesis: AirSynthesis,
    /// [roll, pitch] (rad): the measured attitude while it is healthy,
    /// carried on by the gyros' Euler rates from the last healthy sample
    /// while it is not (NaN before any healthy sample)
    pub attitude_rad: [f64; 2],
}

/// The wind estimate starts as the mean of this long's samples (s), then
/// low-passes over FD_WIND_TAU.
const WIND_START_S: f64 = 1.0;

/// A first-order low-pass at the loop rate. It starts as the running
/// mean of its samples (gain 1/n) over its first `start` samples, so that
/// its first sample's noise does not linger for τ.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LowPass {
    /// 1 − e^(−dt/τ)
    k: f64,
    y: f64,
    /// samples taken since the start
    n: u32,
    /// how many samples the running mean lasts
    start: u32,
}

impl LowPass {
    /// Over τ, starting as the mean of its first `start_s` (at most τ).
    fn new(tau_s: f64, dt_s: f64, start_s: f64) -> Self {
        Self {
            start: (start_s.min(tau_s) / dt_s).ceil().max(1.0) as u32,
            k: if tau_s > 0.0 {
                1.0 - (-dt_s / tau_s).exp()
            } else {
                1.0
            },
            y: 0.0,
            n: 0,
        }
    }

    /// Filtered `x`; a non-finite `x` leaves the state as it was (and
    /// answers NaN), so a NaN sample does not poison the filter.
    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        if !x.is_finite() {
            return f64::NAN;
        }
        self.n = self.n.saturating_add(1);
        let k = if self.n <= self.start {
            self.k.max(1.0 / f64::from(self.n))
        } else {
            self.k
        };
        self.y += k * (x - self.y);
        self.y
    }

    fn reset(&mut self) {
        self.n = 0;
        self.y = 0.0;
    }
}

/// Time a condition has held, against its persistence.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Persistence {
    held_s: f64,
}

impl Persistence {
    /// Whether `exceeded` has now held for `t.persist_s`.
    #[inline]
    fn step(&mut self, exceeded: bool, dt_s: f64, persist_s: f64) -> bool {
        self.held_s = if exceeded { self.held_s + dt_s } else { 0.0 };
        exceeded && self.held_s >= persist_s - 0.5 * dt_s
    }
}

/// The air-data sensors whose thresholds the turbulence schedules, in
/// [`Sensor`]'s order.
const AIR_DATA: [Sensor; 3] = [Sensor::AlphaVane, Sensor::BetaVane, Sensor::Airspeed];

/// The gusts one air-data residual shows: the mean square (m²/s²) of its
/// high-frequency part. A gust's angle is a Dryden process with a
/// high-frequency tail (Φ ∝ ω⁻²); a stuck, drifting or biased sensor
/// adds nothing there, and a residual beyond its threshold does not feed
/// it, so a fault inflates no threshold through it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct GustPower {
    /// the residual's low-frequency part, over FD_TURB_HP
    slow: LowPass,
    /// the mean square of the rest, over FD_TURB_TAU
    power: LowPass,
    /// the last mean square; 0 before any sample
    mean_square: f64,
}

impl GustPower {
    fn new(s: &TurbulenceSchedule, dt_s: f64) -> Self {
        Self {
            slow: LowPass::new(s.high_pass_s, dt_s, s.high_pass_s),
            power: LowPass::new(s.power_tau_s, dt_s, s.power_tau_s),
            mean_square: 0.0,
        }
    }

    /// One residual sample, in its units, and what one unit is in m/s
    /// (the airspeed for an angle, 1 for the airspeed); a non-finite one
    /// leaves the estimate as it was.
    #[inline]
    fn step(&mut self, residual: f64, mps_per_unit: f64) {
        let fast = (residual - self.slow.step(residual)) * mps_per_unit;
        let ms = self.power.step(fast * fast);
        if ms.is_finite() {
            self.mean_square = ms;
        }
    }
}

/// The body-to-NED rotation of ZYX Euler angles, by rows, the heading
/// given by its sine and cosine.
#[inline]
fn rotation_euler(roll: f64, pitch: f64, heading: SinCos) -> [[f64; 3]; 3] {
    let (sf, cf) = trig::sin_cos(roll);
    let (st, ct) = trig::sin_cos(pitch);
    let SinCos { sin: sp, cos: cp } = heading;
    [
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ]
}

/// The sine and cosine of the ZYX yaw ψ of a body-to-NED quaternion
/// [w, x, y, z]: the quaternion gives cos θ (sin ψ, cos ψ) = (2(wz + xy),
/// 1 − 2(y² + z²)), so no angle is formed; at θ = ±90°, where ψ is not
/// defined, ψ = 0.
#[inline]
fn heading_of(q: [f64; 4]) -> SinCos {
    let [w, x, y, z] = q;
    let (a, b) = (2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    let n = (a * a + b * b).sqrt();
    if n > 0.0 {
        SinCos {
            sin: a / n,
            cos: b / n,
        }
    } else {
        SinCos { sin: 0.0, cos: 1.0 }
    }
}

/// The Euler rates (φ̇, θ̇) of body rates `w` at roll φ, pitch θ.
#[inline]
fn euler_rates(w: [f64; 3], roll: f64, pitch: f64) -> (f64, f64) {
    let (sf, cf) = trig::sin_cos(roll);
    let [p, q, r] = w;
    let theta_dot = q * cf - r * sf;
    let phi_dot = p + trig::tan(pitch) * (q * sf + r * cf);
    (phi_dot, theta_dot)
}

/// The air velocity in body axes of airspeed `v` at α, β.
#[inline]
fn air_velocity_body(v: f64, alpha: f64, beta: f64) -> [f64; 3] {
    let (sa, ca) = trig::sin_cos(alpha);
    let (sb, cb) = trig::sin_cos(beta);
    [v * ca * cb, v * sb, v * sa * cb]
}

/// α, β, V_T of an air velocity in body axes.
#[inline]
fn air_data_of(vb: [f64; 3]) -> AirSynthesis {
    let v = (vb[0] * vb[0] + vb[1] * vb[1] + vb[2] * vb[2]).sqrt();
    AirSynthesis {
        alpha_rad: trig::atan2(vb[2], vb[0]),
        beta_rad: trig::asin((vb[1] / v).clamp(-1.0, 1.0)),
        airspeed_mps: v,
    }
}

/// Every sensor monitor, with the wind estimate and the filters they share.
#[derive(Debug, Clone, PartialEq)]
pub struct Monitors {
    gains: MonitorGains,
    dt_s: f64,
    /// the wind estimate (NED, m/s); `None` before the first sample with
    /// healthy air data
    wind_ned_mps: Option<[f64; 3]>,
    wind: [LowPass; 3],
    res_alpha: LowPass,
    res_beta: LowPass,
    res_airspeed: LowPass,
    /// the synthesis lagged as the vanes lag
    vane_alpha: LowPass,
    vane_beta: LowPass,
    res_gyro_observer: LowPass,
    res_gyro: LowPass,
    /// the gusts the α, β and airspeed residuals show ([`AIR_DATA`]'s
    /// order)
    gusts: [GustPower; 3],
    /// which of them lend their gusts to the others' thresholds: the
    /// sensors not failed at the last sample
    gusts_lent: [bool; 3],
    /// pitch propagated from the gyros, washed out toward the measured one
    theta_gyro_rad: Option<f64>,
    /// [roll, pitch]: measured, or carried on by the gyros
    attitude_rad: [f64; 2],
    persist: [Persistence; Sensor::ALL.len()],
}

impl Monitors {
    pub fn new(gains: MonitorGains) -> Self {
        let dt_s = 1.0 / gains.loop_hz;
        let res = LowPass::new(gains.residual_tau_s, dt_s, gains.residual_tau_s);
        let wind = LowPass::new(gains.wind_tau_s, dt_s, WIND_START_S);
        let vane = LowPass::new(gains.vane_lag_s, dt_s, gains.vane_lag_s);
        Self {
            vane_alpha: vane,
            vane_beta: vane,
            gains,
            dt_s,
            wind_ned_mps: None,
            wind: [wind; 3],
            res_alpha: res,
            res_beta: res,
            res_airspeed: res,
            res_gyro_observer: res,
            res_gyro: res,
            gusts: [GustPower::new(&gains.turbulence, dt_s); 3],
            gusts_lent: [true; 3],
            theta_gyro_rad: None,
            attitude_rad: [f64::NAN; 2],
            persist: [Persistence::default(); Sensor::ALL.len()],
        }
    }

    /// New parameters between two steps; the wind estimate and the
    /// propagated pitch are kept, the filters restart at the next sample.
    pub fn set_gains(&mut self, gains: MonitorGains) {
        if gains != self.gains {
            let wind = self.wind_ned_mps;
            let theta = self.theta_gyro_rad;
            let gusts = (self.gusts, self.gusts_lent);
            let same_gusts =
                gains.turbulence == self.gains.turbulence && gains.loop_hz == self.gains.loop_hz;
            *self = Self::new(gains);
            self.wind_ned_mps = wind;
            self.theta_gyro_rad = theta;
            if same_gusts {
                // the turbulence is still there: its estimate goes on
                (self.gusts, self.gusts_lent) = gusts;
            }
        }
    }

    /// Whether the wind estimate has completed its starting mean
    /// ([`WIND_START_S`]).
    fn wind_settled(&self) -> bool {
        self.wind[0].n >= self.wind[0].start
    }

    /// The wind estimate (NED, m/s), frozen while the air data is not
    /// trusted.
    pub fn wind_ned_mps(&self) -> Option<[f64; 3]> {
        self.wind_ned_mps
    }

    /// The attitude led by its lag along the gyros' Euler rates, as a
    /// body-to-NED rotation (yaw has no sensor lag to lead).
    #[inline]
    fn led_rotation(&self, x: &MonitorInput, euler_dot: (f64, f64)) -> [[f64; 3]; 3] {
        let lead = self.gains.attitude_lag_s;
        let (phi_dot, theta_dot) = euler_dot;
        rotation_euler(
            x.roll_rad + lead * phi_dot,
            x.pitch_rad + lead * theta_dot,
            heading_of(x.quaternion),
        )
    }

    /// α, β, V_T from the attitude, the inertial velocity and the wind
    /// estimate.
    #[inline]
    pub fn synthesise(&self, x: &MonitorInput) -> AirSynthesis {
        let euler_dot = euler_rates(x.omega_body_radps, x.roll_rad, x.pitch_rad);
        self.synthesise_at(x, &self.led_rotation(x, euler_dot))
    }

    /// [`Self::synthesise`] with the sample's led rotation `r`.
    #[inline]
    fn synthesise_at(&self, x: &MonitorInput, r: &[[f64; 3]; 3]) -> AirSynthesis {
        let w = self.wind_ned_mps.unwrap_or([f64::NAN; 3]);
        let v = x.velocity_ned_mps;
        let air = [v[0] - w[0], v[1] - w[1], v[2] - w[2]];
        // body = Rᵀ · NED
        let vb = [0, 1, 2].map(|j| r[0][j] * air[0] + r[1][j] * air[1] + r[2][j] * air[2]);
        air_data_of(vb)
    }

    /// One sample's verdicts. `air_data_trusted` says whether the air
    /// data is flown on (the vehicle's latched view): the wind estimate
    /// follows the vanes only while it is, and freezes the moment it is
    /// not.
    pub fn step(&mut self, x: &MonitorInput, air_data_trusted: bool) -> MonitorOutput {
        let g = self.gains;
        let dt = self.dt_s;
        // the sample's Euler rates and led attitude, for the synthesis, the
        // gyro check and the wind estimate alike
        let euler_dot = euler_rates(x.omega_body_radps, x.roll_rad, x.pitch_rad);
        let led = self.led_rotation(x, euler_dot);
        let syn = self.synthesise_at(x, &led);
        let mut faults = [None; Sensor::ALL.len()];
        let mut residuals = Residuals::default();

        // --- the vanes and the airspeed
        let vane = |angle: f64, stale: bool| {
            if !angle.is_finite() {
                Some(Fault::NonFinite)
            } else if stale {
                Some(Fault::Stale)
            } else if angle.abs() > g.vane_max_rad {
                Some(Fault::OutOfRange)
            } else {
                None
            }
        };
        let stale = x.vane_age_s > g.stale_s;
        faults[Sensor::AlphaVane.index()] = vane(x.alpha_rad, stale);
        faults[Sensor::BetaVane.index()] = vane(x.beta_rad, stale);
        faults[Sensor::Airspeed.index()] = if !x.airspeed_mps.is_finite() {
            Some(Fault::NonFinite)
        } else if x.airspeed_mps < MIN_AIRSPEED_MPS {
            Some(Fault::OutOfRange)
        } else {
            None
        };
        // --- the attitude and the gyros
        let q = x.quaternion;
        let norm2 = q.iter().map(|v| v * v).sum::<f64>();
        let attitude_finite =
            norm2.is_finite() && x.roll_rad.is_finite() && x.pitch_rad.is_finite();
        faults[Sensor::Attitude.index()] = if !attitude_finite {
            Some(Fault::NonFinite)
        } else if (norm2 - 1.0).abs() > 1e-3 {
            Some(Fault::OutOfRange)
        } else {
            None
        };
        self.attitude_rad = if faults[Sensor::Attitude.index()].is_none() {
            [x.roll_rad, x.pitch_rad]
        } else {
            let [roll, pitch] = self.attitude_rad;
            let (phi_dot, theta_dot) = euler_rates(x.omega_body_radps, roll, pitch);
            [roll + dt * phi_dot, pitch + dt * theta_dot]
        };
        let [p, qb, r] = x.omega_body_radps;
        let gyro_finite = (p + qb + r).is_finite();
        faults[Sensor::Gyro.index()] = if !gyro_finite {
            Some(Fault::NonFinite)
        } else if [p, qb, r].iter().any(|w| w.abs() > g.gyro_max_radps) {
            Some(Fault::OutOfRange)
        } else {
            None
        };

        // --- the residuals, below the pitch gate
        if x.pitch_rad.abs() > g.pitch_gate_rad {
            return self.paused(faults, residuals, syn);
        }
        // the vanes and the airspeed against the synthesis
        let alpha_lagged = self.vane_alpha.step(syn.alpha_rad);
        let beta_lagged = self.vane_beta.step(syn.beta_rad);
        residuals.alpha_rad = self.res_alpha.step(x.alpha_rad - alpha_lagged);
        residuals.beta_rad = self.res_beta.step(x.beta_rad - beta_lagged);
        residuals.airspeed_mps = self.res_airspeed.step(x.airspeed_mps - syn.airspeed_mps);
        // the gusts are measured from the first sample, the residuals
        // judged only once the wind estimate has settled
        let raw = [
            residuals.alpha_rad,
            residuals.beta_rad,
            residuals.airspeed_mps,
        ];
        if !self.wind_settled() {
            // the synthesis is as good as the wind estimate: no verdict
            // on it before its starting mean is complete
            residuals.alpha_rad = f64::NAN;
            residuals.beta_rad = f64::NAN;
            residuals.airspeed_mps = f64::NAN;
        }
        // an angle's residual in m/s of gust: times the airspeed
        let airspeed = if faults[Sensor::Airspeed.index()].is_none() {
            x.airspeed_mps
        } else {
            syn.airspeed_mps
        };
        let mps_per_unit = [airspeed, airspeed, 1.0];
        let limits = self.air_data_limits(mps_per_unit);
        let judged = [
            residuals.alpha_rad,
            residuals.beta_rad,
            residuals.airspeed_mps,
        ];
        let persist = [g.alpha.persist_s, g.beta.persist_s, g.airspeed.persist_s];
        for (i, sensor) in AIR_DATA.into_iter().enumerate() {
            // a NaN residual (no synthesis) is no evidence either way
            let exceeded = judged[i].abs() > limits.of(sensor);
            let persisted = self.persist[sensor.index()].step(exceeded, dt, persist[i]);
            if persisted && faults[sensor.index()].is_none() {
                faults[sensor.index()] = Some(Fault::Residual);
            }
            // a residual beyond its threshold is a fault's evidence, not
            // the turbulence's: it does not feed the gust estimate
            if !exceeded && faults[sensor.index()].is_none() {
                self.gusts[i].step(raw[i], mps_per_unit[i]);
            }
            self.gusts_lent[i] = faults[sensor.index()].is_none();
        }

        // the gyros against the attitude
        residuals.gyro_observer_radps = self.res_gyro_observer.step(qb - x.qs_hat_radps);
        residuals.gyro_rad = match (gyro_finite && attitude_finite, self.theta_gyro_rad) {
            (true, Some(theta_g)) => {
                let (_, theta_dot) = euler_dot;
                // the measured pitch, brought to the gyros' lag
                let pitch = x.pitch_rad + (g.attitude_lag_s - g.gyro_lag_s) * theta_dot;
                let next =
                    theta_g + dt * (theta_dot + (pitch - theta_g) / g.gyro_washout_s.max(dt));
                self.theta_gyro_rad = Some(next);
                self.res_gyro.step(pitch - next)
            }
            (true, None) => {
                self.theta_gyro_rad = Some(x.pitch_rad);
                0.0
            }
            (false, _) => f64::NAN,
        };
        let exceeded = residuals.gyro_rad.abs() > g.gyro.limit;
        if self.persist[Sensor::Gyro.index()].step(exceeded, dt, g.gyro.persist_s) {
            faults[Sensor::Gyro.index()].get_or_insert(Fault::Residual);
        }

        let verdicts = Verdicts { faults };
        self.follow_wind(x, &led, air_data_trusted && verdicts.air_data_ok());
        MonitorOutput {
            verdicts,
            residuals,
            limits,
            synthesis: syn,
            attitude_rad: self.attitude_rad,
        }
    }

    /// The air-data thresholds of this sample: each sensor's own
    /// (FD_A_RES, FD_B_RES, FD_V_RES), or FD_TURB_K times the rms gust
    /// the *other* air-data sensors not failed show, the larger. No
    /// sensor's fault can raise its own threshold.
    fn air_data_limits(&self, mps_per_unit: [f64; 3]) -> AirDataLimits {
        let g = &self.gains;
        let own = [g.alpha.limit, g.beta.limit, g.airspeed.limit];
        let [alpha_rad, beta_rad, airspeed_mps] = [0, 1, 2].map(|i| {
            let (sum, n) = (0..3)
                .filter(|&j| j != i && self.gusts_lent[j])
                .fold((0.0, 0.0), |(sum, n), j| {
                    (sum + self.gusts[j].mean_square, n + 1.0)
                });
            let scheduled = g.turbulence.k * (sum / n).sqrt() / mps_per_unit[i];
            // none lent, or no airspeed to scale by (NaN): the own threshold
            own[i].max(scheduled)
        });
        AirDataLimits {
            alpha_rad,
            beta_rad,
            airspeed_mps,
        }
    }

    /// Past the pitch gate: the non-finite, stale and range verdicts
    /// stand, the residuals are not judged (NaN) and restart after it.
    fn paused(
        &mut self,
        faults: [Option<Fault>; Sensor::ALL.len()],
        mut residuals: Residuals,
        syn: AirSynthesis,
    ) -> MonitorOutput {
        for f in [
            &mut self.vane_alpha,
            &mut self.vane_beta,
            &mut self.res_alpha,
            &mut self.res_beta,
            &mut self.res_airspeed,
            &mut self.res_gyro_observer,
            &mut self.res_gyro,
        ] {
            f.reset();
        }
        for gust in &mut self.gusts {
            // the turbulence's estimate holds; its high-pass restarts
            gust.slow.reset();
        }
        for (i, sensor) in AIR_DATA.into_iter().enumerate() {
            self.gusts_lent[i] = faults[sensor.index()].is_none();
        }
        self.persist = [Persistence::default(); Sensor::ALL.len()];
        self.theta_gyro_rad = None;
        residuals.alpha_rad = f64::NAN;
        residuals.beta_rad = f64::NAN;
        residuals.airspeed_mps = f64::NAN;
        residuals.gyro_rad = f64::NAN;
        residuals.gyro_observer_radps = f64::NAN;
        MonitorOutput {
            verdicts: Verdicts { faults },
            residuals,
            limits: AirDataLimits::not_judged(),
            synthesis: syn,
            attitude_rad: self.attitude_rad,
        }
    }

    /// The wind estimate follows the inertial velocity minus the measured
    /// air velocity while the air data is trusted.
    fn follow_wind(&mut self, x: &MonitorInput, r: &[[f64; 3]; 3], trusted: bool) {
        if trusted {
            let vb = air_velocity_body(x.airspeed_mps, x.alpha_rad, x.beta_rad);
            let v = x.velocity_ned_mps;
            let w = [0, 1, 2].map(|i| {
                let air_ned = r[i][0] * vb[0] + r[i][1] * vb[1] + r[i][2] * vb[2];
                self.wind[i].step(v[i] - air_ned)
            });
            if w.iter().all(|c| c.is_finite()) {
                self.wind_ned_mps = Some(w);
            }
        }
        // untrusted: the estimate (and its filters) hold until the air
        // data is trusted again
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    /// The body-to-NED rotation of a quaternion [w, x, y, z], by rows.
    fn rotation(q: [f64; 4]) -> [[f64; 3]; 3] {
        let [w, x, y, z] = q;
        [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ]
    }

    fn gains() -> MonitorGains {
        let t = |limit: f64, persist_s: f64| Threshold { limit, persist_s };
        MonitorGains {
            alpha: t(0.4 * DEG, 0.05),
            beta: t(0.4 * DEG, 0.05),
            airspeed: t(5.0, 0.2),
            gyro: t(0.3 * DEG, 0.02),
            attitude_lag_s: 0.0,
            gyro_lag_s: 0.0,
            vane_lag_s: 0.0,
            vane_max_rad: 60.0 * DEG,
            gyro_max_radps: 400.0 * DEG,
            stale_s: 0.05,
            residual_tau_s: 0.05,
            gyro_washout_s: 2.0,
            pitch_gate_rad: 70.0 * DEG,
            wind_tau_s: 60.0,
            turbulence: TurbulenceSchedule {
                k: 30.0,
                high_pass_s: 0.3,
                power_tau_s: 2.0,
            },
            loop_hz: 400.0,
        }
    }

    /// Steady flight at α, β, pitch θ, heading ψ, in a wind: the sample the
    /// sensors would read, the inertial velocity built from the definitions
    /// (body air velocity rotated by the ZYX attitude, plus the wind).
    fn flight(alpha: f64, beta: f64, theta: f64, psi: f64, wind: [f64; 3]) -> MonitorInput {
        let (half_t, half_p) = (theta / 2.0, psi / 2.0);
        // ψ about z, then θ about y (φ = 0)
        let q = [
            half_p.cos() * half_t.cos(),
            -half_p.sin() * half_t.sin(),
            half_p.cos() * half_t.sin(),
            half_p.sin() * half_t.cos(),
        ];
        let v = 170.0;
        let vb = air_velocity_body(v, alpha, beta);
        let r = rotation(q);
        let vn = [0, 1, 2].map(|i| r[i][0] * vb[0] + r[i][1] * vb[1] + r[i][2] * vb[2] + wind[i]);
        MonitorInput {
            vane_age_s: 0.0,
            alpha_rad: alpha,
            beta_rad: beta,
            airspeed_mps: v,
            omega_body_radps: [0.0; 3],
            roll_rad: 0.0,
            pitch_rad: theta,
            quaternion: q,
            velocity_ned_mps: vn,
            qs_hat_radps: 0.0,
        }
    }

    /// With the wind known, the synthesis returns the α, β, V the flight
    /// was built with, at any heading.
    #[test]
    fn the_heading_of_a_quaternion_is_its_yaw() {
        // a ZYX quaternion built from the angles, independently of heading_of
        for yaw_deg in [-179.0, -120.0, -45.0, 0.0, 30.0, 90.0, 150.0, 180.0] {
            for (roll_deg, pitch_deg) in [(0.0, 0.0), (60.0, 10.0), (-170.0, -45.0), (20.0, 85.0)] {
                let half = |a: f64| (0.5 * a * DEG).sin_cos();
                let ((sf, cf), (st, ct), (sp, cp)) =
                    (half(roll_deg), half(pitch_deg), half(yaw_deg));
                let q = [
                    cf * ct * cp + sf * st * sp,
                    sf * ct * cp - cf * st * sp,
                    cf * st * cp + sf * ct * sp,
                    cf * ct * sp - sf * st * cp,
                ];
                let h = heading_of(q);
                let (s, c) = (yaw_deg * DEG).sin_cos();
                assert!(
                    (h.sin - s).abs() < 1e-12 && (h.cos - c).abs() < 1e-12,
                    "ψ {yaw_deg}°, φ {roll_deg}°, θ {pitch_deg}°: {h:?}"
                );
            }
        }
    }

    #[test]
    fn the_synthesis_inverts_the_kinematics() {
        let wind = [8.0, -5.0, 1.0];
        let mut m = Monitors::new(gains());
        let x0 = flight(0.05, 0.0, 0.05, 0.0, wind);
        m.step(&x0, true);
        let w = m.wind_ned_mps().expect("estimated");
        for (a, b) in w.iter().zip(wind) {
            assert!((a - b).abs() < 1e-9, "{w:?} vs {wind:?}");
        }
        for (alpha, beta, theta, psi) in [(0.1, 0.02, 0.3, 1.0), (-0.05, -0.04, -0.2, -2.5)] {
            let s = m.synthesise(&flight(alpha, beta, theta, psi, wind));
            assert!((s.alpha_rad - alpha).abs() < 1e-9, "{s:?}");
            assert!((s.beta_rad - beta).abs() < 1e-9, "{s:?}");
            assert!((s.airspeed_mps - 170.0).abs() < 1e-9, "{s:?}");
        }
    }

    /// A non-finite vane is failed at once; a stale one once its age
    /// passes the limit; healthy sensors raise nothing.
    #[test]
    fn non_finite_and_stale_vanes_are_failed_at_once() {
        let mut m = Monitors::new(gains());
        let mut x = flight(0.05, 0.0, 0.05, 0.0, [0.0; 3]);
        assert_eq!(m.step(&x, true).verdicts, Verdicts::default());
        x.alpha_rad = f64::NAN;
        let v = m.step(&x, true).verdicts;
        assert_eq!(v.of(Sensor::AlphaVane), Some(Fault::NonFinite));
        assert_eq!(v.of(Sensor::BetaVane), None);
        x.alpha_rad = 0.05;
        x.vane_age_s = 0.06;
        let v = m.step(&x, true).verdicts;
        assert_eq!(v.of(Sensor::AlphaVane), Some(Fault::Stale));
        assert_eq!(v.of(Sensor::BetaVane), Some(Fault::Stale));
    }

    /// A vane stuck while the aircraft pitches: the residual grows with
    /// the true α's change and fails the vane after the persistence; the
    /// wind estimate froze when the air data stopped being trusted.
    #[test]
    fn a_stuck_vane_parts_from_its_synthesis() {
        let g = gains();
        let mut m = Monitors::new(g);
        let stuck = 0.05;
        let dt = 1.0 / g.loop_hz;
        let mut failed_at = None;
        // 1.5 s steady (the wind estimate settles), then the vane sticks
        // while the true α (and θ) ramp at 4°/s from the stuck value
        let onset = 1.5;
        for k in 0..1000 {
            let t = k as f64 * dt;
            let alpha = stuck + 4.0 * DEG * (t - onset).max(0.0);
            let mut x = flight(alpha, 0.0, alpha, 0.0, [3.0, 0.0, 0.0]);
            x.alpha_rad = stuck;
            let v = m.step(&x, failed_at.is_none()).verdicts;
            if failed_at.is_none() && v.of(Sensor::AlphaVane) == Some(Fault::Residual) {
                failed_at = Some(t - onset);
            }
        }
        let t = failed_at.expect("the stuck vane is found");
        // the filtered residual passes 0.4° about τ after the true α has
        // moved 0.4°, then persists 0.05 s
        let expect = 0.4 / 4.0 + g.residual_tau_s + g.alpha.persist_s;
        assert!(
            (t - expect).abs() < 0.03,
            "found at {t} s, expected ≈ {expect}"
        );
        // the estimate does not follow the stuck vane (a 4°/s ramp over a
        // second would pull it by metres per second)
        let w = m.wind_ned_mps().expect("estimated");
        assert!((w[0] - 3.0).abs() < 0.05 && w[2].abs() < 0.05, "{w:?}");
    }

    /// A steady pull-up at 10°/s with the attitude sensor lagging 32 ms
    /// (and the vanes 20 ms): led and lagged as the sensors are, the
    /// synthesis leaves no residual; without the compensation the lag
    /// alone shows as 10°/s × 32 ms ≈ 0.3°.
    #[test]
    fn the_sensor_lags_are_compensated() {
        let lag = 0.032;
        let vane_lag = 0.02;
        let rate = 10.0 * DEG;
        let residual_after = |att: f64, vane: f64| {
            let mut g = gains();
            g.attitude_lag_s = att;
            g.vane_lag_s = vane;
            let mut m = Monitors::new(g);
            let dt = 1.0 / g.loop_hz;
            let alpha = 0.1;
            let mut last = 0.0;
            for k in 0..1200 {
                let t = k as f64 * dt;
                // level, then from 1 s the flight path turning up at
                // `rate`, α constant: θ = α + γ
                let gamma = |t: f64| rate * (t - 1.0).max(0.0);
                let mut x = flight(alpha, 0.0, alpha + gamma(t), 0.0, [0.0; 3]);
                let theta_seen = alpha + gamma(t - lag);
                let half = theta_seen / 2.0;
                x.pitch_rad = theta_seen;
                x.quaternion = [half.cos(), 0.0, half.sin(), 0.0];
                x.omega_body_radps = [0.0, if t > 1.0 { rate } else { 0.0 }, 0.0];
                // the vane lags too, but α is constant
                // the wind known from the level first second, then frozen
                // (a wind estimate left to follow would absorb a steady bias)
                last = m.step(&x, t < 1.0).residuals.alpha_rad;
            }
            last
        };
        let compensated = residual_after(lag, vane_lag);
        assert!(compensated.abs() < 0.01 * DEG, "{} deg", compensated / DEG);
        let raw = residual_after(0.0, 0.0);
        assert!(
            (raw.abs() - rate * lag).abs() < 0.02 * DEG,
            "{} deg",
            raw / DEG
        );
    }

    /// Gusts on the β vane and the airspeed (a 4 Hz flutter of 0.5° and of
    /// 1.5 m/s: high-frequency turbulence) raise the α threshold above its
    /// floor, to no more than FD_TURB_K times their unfiltered rms; the α
    /// residual, calm, stays below it.
    #[test]
    fn gusts_on_the_other_sensors_raise_a_threshold() {
        let g = gains();
        let mut m = Monitors::new(g);
        let dt = 1.0 / g.loop_hz;
        let (beta_amp, v_amp) = (0.5 * DEG, 1.5);
        let w = 2.0 * std::f64::consts::PI * 4.0;
        let mut last = None;
        for k in 0..2000 {
            let t = k as f64 * dt;
            let mut x = flight(0.05, 0.0, 0.05, 0.0, [0.0; 3]);
            x.beta_rad += beta_amp * (w * t).sin();
            x.airspeed_mps += v_amp * (w * t).cos();
            let out = m.step(&x, true);
            assert_eq!(out.verdicts, Verdicts::default(), "at {t} s");
            last = Some(out.limits);
        }
        let limits = last.expect("stepped");
        // the gusts in m/s: β × V and the airspeed's own, each of rms
        // amplitude/√2; the α threshold is K × the rms of the two
        let v = 170.0;
        let rms = ((v * beta_amp).powi(2) / 2.0 + v_amp.powi(2) / 2.0) / 2.0;
        let ceiling = g.turbulence.k * rms.sqrt() / v;
        assert!(
            limits.alpha_rad > 3.0 * g.alpha.limit && limits.alpha_rad < ceiling,
            "α threshold {} deg (floor {}, ceiling {})",
            limits.alpha_rad / DEG,
            g.alpha.limit / DEG,
            ceiling / DEG
        );
    }

    /// A drifting α vane cannot raise its own threshold: in still air it
    /// is found when it would be with fixed thresholds (FD_TURB_K = 0),
    /// its threshold at the floor until then.
    #[test]
    fn a_fault_does_not_raise_its_own_threshold() {
        let found = |k: f64| {
            let mut g = gains();
            g.turbulence.k = k;
            let mut m = Monitors::new(g);
            let dt = 1.0 / g.loop_hz;
            let onset = 1.5;
            for n in 0..2000 {
                let t = n as f64 * dt;
                let mut x = flight(0.05, 0.0, 0.05, 0.0, [2.0, 1.0, 0.0]);
                x.alpha_rad += 0.5 * DEG * (t - onset).max(0.0);
                let out = m.step(&x, true);
                if out.verdicts.of(Sensor::AlphaVane).is_some() {
                    return t - onset;
                }
                if t > 1.0 {
                    assert_eq!(out.limits.alpha_rad, g.alpha.limit, "at {t} s");
                }
            }
            panic!("the drift is not found");
        };
        let scheduled = found(30.0);
        let fixed = found(0.0);
        assert!(scheduled < 1.0, "found after {scheduled} s");
        assert!(
            (scheduled - fixed).abs() < 0.5 / 400.0,
            "{scheduled} vs {fixed}"
        );
    }

    /// A gyro stuck at zero while the aircraft pitches up at 5°/s: the
    /// gyro-propagated pitch parts from the measured one.
    #[test]
    fn a_stuck_gyro_is_failed() {
        let g = gains();
        let mut m = Monitors::new(g);
        let dt = 1.0 / g.loop_hz;
        let rate = 5.0 * DEG;
        let mut blamed = None;
        for k in 0..200 {
            let t = k as f64 * dt;
            let theta = 0.05 + rate * t;
            let mut x = flight(0.05, 0.0, theta, 0.0, [0.0; 3]);
            x.omega_body_radps = [0.0, 0.0, 0.0];
            x.qs_hat_radps = rate;
            let v = m.step(&x, true).verdicts;
            if blamed.is_none() && v.of(Sensor::Gyro).is_some() {
                blamed = Some((t, v.of(Sensor::Attitude)));
            }
        }
        let (t, attitude) = blamed.expect("found");
        assert_eq!(attitude, None, "the attitude is not blamed");
        // 0.3° of pitch at 5°/s, the residual filter, then the persistence
        assert!(
            t < 0.3 / 5.0 + g.residual_tau_s + g.gyro.persist_s + 0.02,
            "found at {t} s"
        );
    }
}
