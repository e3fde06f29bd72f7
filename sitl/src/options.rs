//! Plant options a user tunes (noise, seed, faults, delay, wind, turbulence, gusts,
//! rates) and their
//! one declarative table [`SIM_OPTIONS`], from which the autopilot publishes SIM_*
//! MAVLink parameters without keeping a second list.

use backstep_airframe::Airframe;

/// Per-sensor white-noise standard deviations and constant biases (display units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoiseOptions {
    pub alpha_deg: f64,
    pub beta_deg: f64,
    pub airspeed_mps: f64,
    pub altitude_m: f64,
    pub gyro_dps: f64,
    pub attitude_deg: f64,
    pub alpha_bias_deg: f64,
    pub beta_bias_deg: f64,
    pub airspeed_bias_mps: f64,
    pub altitude_bias_m: f64,
    /// p, q, r.
    pub gyro_bias_dps: [f64; 3],
    /// Added to roll and pitch.
    pub attitude_bias_deg: f64,
}

impl NoiseOptions {
    pub fn any_noise(&self) -> bool {
        [
            self.alpha_deg,
            self.beta_deg,
            self.airspeed_mps,
            self.altitude_m,
            self.gyro_dps,
            self.attitude_deg,
        ]
        .iter()
        .any(|&s| s != 0.0)
    }
}

/// The sensor a fault acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorChannel {
    Alpha,
    Beta,
    Airspeed,
    Altitude,
    /// All three gyro axes.
    Gyro,
    /// Roll, pitch and yaw (and the quaternion built from them).
    Attitude,
    /// The pitch-rate gyro (q) alone.
    PitchGyro,
}

impl SensorChannel {
    pub const ALL: [SensorChannel; 7] = [
        SensorChannel::Alpha,
        SensorChannel::Beta,
        SensorChannel::Airspeed,
        SensorChannel::Altitude,
        SensorChannel::Gyro,
        SensorChannel::Attitude,
        SensorChannel::PitchGyro,
    ];
    /// Parameter code (SIM_FAULT_SENS): 1..=7.
    pub fn code(self) -> u32 {
        match self {
            SensorChannel::Alpha => 1,
            SensorChannel::Beta => 2,
            SensorChannel::Airspeed => 3,
            SensorChannel::Altitude => 4,
            SensorChannel::Gyro => 5,
            SensorChannel::Attitude => 6,
            SensorChannel::PitchGyro => 7,
        }
    }
    pub fn from_code(code: u32) -> Option<SensorChannel> {
        SensorChannel::ALL.into_iter().find(|c| c.code() == code)
    }
}

/// What a fault does to its channel while active.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// Holds the value read when the fault started.
    Stuck,
    /// Adds `magnitude` (display units: deg, deg/s, m/s, m).
    Spike,
    /// Reads NaN.
    Nan,
    /// Holds the channel at its last value and marks the frame not fresh.
    Dropout,
    /// Adds `magnitude` per second since the fault began (display units
    /// per second: deg/s for angles, deg/s² for gyros, m/s², m/s).
    Drift,
}

impl FaultKind {
    pub const ALL: [FaultKind; 5] = [
        FaultKind::Stuck,
        FaultKind::Spike,
        FaultKind::Nan,
        FaultKind::Dropout,
        FaultKind::Drift,
    ];
    /// Parameter code (SIM_FAULT_TYPE): 1..=5 (0 = no fault).
    pub fn code(self) -> u32 {
        match self {
            FaultKind::Stuck => 1,
            FaultKind::Spike => 2,
            FaultKind::Nan => 3,
            FaultKind::Dropout => 4,
            FaultKind::Drift => 5,
        }
    }
    pub fn from_code(code: u32) -> Option<FaultKind> {
        FaultKind::ALL.into_iter().find(|k| k.code() == code)
    }
}

/// One injected sensor fault, active for `start_s <= t < start_s + duration_s`
/// (at least one physics step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    pub sensor: SensorChannel,
    pub kind: FaultKind,
    pub start_s: f64,
    pub duration_s: f64,
    /// Spike size in display units (deg for angles, deg/s for gyros, m/s,
    /// m), or a drift's rate in the same units per second; unused otherwise.
    pub magnitude: f64,
}

pub use crate::turbulence::{GustAxis, GustSpec, TurbulenceLevel, TurbulenceSpec};

/// How the aircraft flown departs from its airframe file: the physical
/// dispersions of a robustness campaign. The plant flies the file's airframe
/// with these applied ([`AirframeVariation::apply`]); the controller's model
/// keeps the file's (its own errors are the MDL_* parameters). `Default`:
/// the file's aircraft.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirframeVariation {
    /// Scale on the mass (SIM_MASS_SCL).
    pub mass_scale: f64,
    /// Scale on the whole inertia tensor (SIM_INER_SCL).
    pub inertia_scale: f64,
    /// Added to the pitching-moment coefficient C_m at every α (SIM_CM_OFS):
    /// a c.g. or trim-change error.
    pub cm_offset: f64,
    /// Scale on every surface actuator's time constant (SIM_ACT_TAU_SCL):
    /// above 1, a slower actuator (bandwidth 1/τ divided by it).
    pub actuator_tau_scale: f64,
}

impl Default for AirframeVariation {
    fn default() -> Self {
        AirframeVariation {
            mass_scale: 1.0,
            inertia_scale: 1.0,
            cm_offset: 0.0,
            actuator_tau_scale: 1.0,
        }
    }
}

impl AirframeVariation {
    /// The airframe with the variation applied.
    pub fn apply(&self, mut af: Airframe) -> Airframe {
        let m = &mut af.mass;
        m.mass_kg *= self.mass_scale;
        for i in [
            &mut m.ixx_kgm2,
            &mut m.iyy_kgm2,
            &mut m.izz_kgm2,
            &mut m.ixz_kgm2,
        ] {
            *i *= self.inertia_scale;
        }
        // a constant added to the node values leaves the Hermite slopes,
        // so C_m(α) moves by exactly the offset between the nodes too
        for node in &mut af.aero.longitudinal.nodes {
            node.cm += self.cm_offset;
        }
        let a = &mut af.actuators;
        for act in [&mut a.elevator, &mut a.aileron, &mut a.rudder] {
            act.tau_s *= self.actuator_tau_scale;
        }
        af
    }
}

/// Plant configuration. `Default` = noiseless, 20 ms delay, sensor dynamics on, 1 kHz,
/// still air.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantOptions {
    /// RK4 rate (Hz); ≥ 10 kHz for the paper runs on the ideal model.
    pub physics_hz: f64,
    pub seed: u64,
    /// ADMIRE sensor transfer functions on (true) or truth + noise (false).
    pub sensor_dynamics: bool,
    pub noise: NoiseOptions,
    /// Pure computer delay on every actuator command (ADMIRE: 0.02 s), rounded to whole physics steps.
    pub computer_delay_s: f64,
    /// Constant wind (NED, m/s, the velocity of the air mass).
    pub wind_ned_mps: [f64; 3],
    pub fault: Option<FaultSpec>,
    /// Dryden turbulence (6-DOF only), seeded from `seed` on its own stream.
    pub turbulence: Option<TurbulenceSpec>,
    /// A discrete 1 − cos gust (6-DOF only).
    pub gust: Option<GustSpec>,
    /// The aircraft flown against its airframe file (mass, inertia, C_m, actuators).
    pub variation: AirframeVariation,
}

impl Default for PlantOptions {
    fn default() -> Self {
        PlantOptions {
            physics_hz: 1000.0,
            seed: 1,
            sensor_dynamics: true,
            noise: NoiseOptions::default(),
            computer_delay_s: 0.02,
            wind_ned_mps: [0.0; 3],
            fault: None,
            turbulence: None,
            gust: None,
            variation: AirframeVariation::default(),
        }
    }
}

/// One tunable option, as the autopilot publishes it (a REAL32 MAVLink parameter).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptionSpec {
    /// ≤ 16 characters.
    pub name: &'static str,
    pub default: f64,
    pub min: f64,
    pub max: f64,
    pub units: &'static str,
    pub description: &'static str,
}

const fn opt(
    name: &'static str,
    default: f64,
    min: f64,
    max: f64,
    units: &'static str,
    description: &'static str,
) -> SimOptionSpec {
    SimOptionSpec {
        name,
        default,
        min,
        max,
        units,
        description,
    }
}

/// Largest integer a REAL32 parameter carries exactly (seed range).
const F32_EXACT_INT: f64 = 16_777_215.0;

/// Every tunable plant option. Order is stable (append only) so parameter indices never move.
pub const SIM_OPTIONS: &[SimOptionSpec] = &[
    opt(
        "SIM_SEED",
        1.0,
        0.0,
        F32_EXACT_INT,
        "",
        "Seed of the sensor-noise and turbulence RNG (same seed, same noise; a new seed restarts both)",
    ),
    opt(
        "SIM_PHYS_HZ",
        1000.0,
        100.0,
        100_000.0,
        "Hz",
        "Physics (RK4) rate",
    ),
    opt(
        "SIM_SENS_DYN",
        1.0,
        0.0,
        1.0,
        "",
        "ADMIRE sensor dynamics on (1) or off (0)",
    ),
    opt(
        "SIM_DELAY",
        0.02,
        0.0,
        0.5,
        "s",
        "Computer delay on actuator commands",
    ),
    opt(
        "SIM_NOISE_ALPHA",
        0.0,
        0.0,
        10.0,
        "deg",
        "Alpha vane noise std",
    ),
    opt(
        "SIM_NOISE_BETA",
        0.0,
        0.0,
        10.0,
        "deg",
        "Beta vane noise std",
    ),
    opt("SIM_NOISE_TAS", 0.0, 0.0, 50.0, "m/s", "Airspeed noise std"),
    opt("SIM_NOISE_ALT", 0.0, 0.0, 100.0, "m", "Altitude noise std"),
    opt(
        "SIM_NOISE_GYRO",
        0.0,
        0.0,
        50.0,
        "deg/s",
        "Gyro noise std (each axis)",
    ),
    opt(
        "SIM_NOISE_ATT",
        0.0,
        0.0,
        10.0,
        "deg",
        "Attitude (roll, pitch, yaw) noise std",
    ),
    opt("SIM_BIAS_ALPHA", 0.0, -10.0, 10.0, "deg", "Alpha vane bias"),
    opt("SIM_BIAS_BETA", 0.0, -10.0, 10.0, "deg", "Beta vane bias"),
    opt("SIM_BIAS_TAS", 0.0, -50.0, 50.0, "m/s", "Airspeed bias"),
    opt("SIM_BIAS_ALT", 0.0, -500.0, 500.0, "m", "Altitude bias"),
    opt(
        "SIM_BIAS_GYRO_X",
        0.0,
        -50.0,
        50.0,
        "deg/s",
        "Roll-rate gyro bias",
    ),
    opt(
        "SIM_BIAS_GYRO_Y",
        0.0,
        -50.0,
        50.0,
        "deg/s",
        "Pitch-rate gyro bias",
    ),
    opt(
        "SIM_BIAS_GYRO_Z",
        0.0,
        -50.0,
        50.0,
        "deg/s",
        "Yaw-rate gyro bias",
    ),
    opt(
        "SIM_BIAS_ATT",
        0.0,
        -10.0,
        10.0,
        "deg",
        "Roll and pitch bias",
    ),
    opt(
        "SIM_WIND_N",
        0.0,
        -100.0,
        100.0,
        "m/s",
        "Wind towards north",
    ),
    opt("SIM_WIND_E", 0.0, -100.0, 100.0, "m/s", "Wind towards east"),
    opt("SIM_WIND_D", 0.0, -100.0, 100.0, "m/s", "Wind downwards"),
    opt(
        "SIM_FAULT_SENS",
        0.0,
        0.0,
        7.0,
        "",
        "Faulted sensor: 0 none, 1 alpha, 2 beta, 3 airspeed, 4 altitude, 5 gyro, 6 attitude, 7 pitch-rate gyro",
    ),
    opt(
        "SIM_FAULT_TYPE",
        0.0,
        0.0,
        5.0,
        "",
        "Fault: 0 none, 1 stuck, 2 spike, 3 NaN, 4 dropout, 5 drift",
    ),
    opt(
        "SIM_FAULT_START",
        0.0,
        0.0,
        1.0e6,
        "s",
        "Fault start (sim time)",
    ),
    opt("SIM_FAULT_DUR", 1.0, 0.0, 1.0e6, "s", "Fault duration"),
    opt(
        "SIM_FAULT_MAG",
        0.0,
        -1000.0,
        1000.0,
        "deg|deg/s|m/s|m (per s: drift)",
        "Spike size in the sensor's display units; a drift's rate in them per second",
    ),
    opt(
        "SIM_TURB",
        0.0,
        0.0,
        3.0,
        "",
        "Dryden turbulence (MIL-F-8785C) at the flight's altitude: 0 off, 1 light, 2 moderate, 3 severe",
    ),
    opt(
        "SIM_TURB_SCALE",
        1.0,
        0.0,
        10.0,
        "",
        "Multiplier on the turbulence intensities (1 = the spec's)",
    ),
    opt(
        "SIM_GUST_AXIS",
        0.0,
        0.0,
        6.0,
        "",
        "1-cos gust axis: 0 none, 1 body x, 2 body y, 3 body z, 4 north, 5 east, 6 down",
    ),
    opt(
        "SIM_GUST_START",
        0.0,
        0.0,
        1.0e6,
        "s",
        "Gust start (sim time)",
    ),
    opt(
        "SIM_GUST_LEN",
        100.0,
        1.0,
        1.0e4,
        "m",
        "Gust length d_m: distance flown to the peak (the pulse lasts 2 d_m)",
    ),
    opt(
        "SIM_GUST_MAG",
        0.0,
        -100.0,
        100.0,
        "m/s",
        "Gust peak V_m: air velocity along the axis (+z body lowers alpha)",
    ),
    opt(
        "SIM_MASS_SCL",
        1.0,
        0.5,
        2.0,
        "",
        "Scale on the flown aircraft's mass (the controller's model keeps the file's)",
    ),
    opt(
        "SIM_INER_SCL",
        1.0,
        0.5,
        2.0,
        "",
        "Scale on the flown aircraft's inertia tensor",
    ),
    opt(
        "SIM_CM_OFS",
        0.0,
        -0.1,
        0.1,
        "",
        "Offset added to the flown aircraft's pitching-moment coefficient C_m",
    ),
    opt(
        "SIM_ACT_TAU_SCL",
        1.0,
        0.2,
        5.0,
        "",
        "Scale on every surface actuator's time constant (above 1: slower)",
    ),
];

/// Why a SIM_* value was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimOptionError {
    #[error("unknown plant option {0:?}")]
    Unknown(String),
    #[error("{name}: {value} is not finite")]
    NotFinite { name: String, value: f64 },
    #[error("{name}: {value} outside [{min}, {max}]")]
    OutOfRange {
        name: String,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("{name}: {value} must be a whole number")]
    NotInteger { name: String, value: f64 },
}

/// Index of a SIM_* name in [`SIM_OPTIONS`].
pub fn sim_option_index(name: &str) -> Option<usize> {
    SIM_OPTIONS.iter().position(|o| o.name == name)
}

/// Values of every SIM_* option, aligned with [`SIM_OPTIONS`]. Unlike [`PlantOptions`]
/// it keeps the fault, turbulence and gust fields while none is selected, so a user can
/// set up a fault's (or a gust's) start, duration and magnitude first and arm it last.
#[derive(Debug, Clone, PartialEq)]
pub struct SimParamSet {
    values: Vec<f64>,
}

impl Default for SimParamSet {
    fn default() -> Self {
        SimParamSet {
            values: SIM_OPTIONS.iter().map(|o| o.default).collect(),
        }
    }
}

impl SimParamSet {
    /// The values that describe `opts`.
    pub fn from_options(opts: &PlantOptions) -> SimParamSet {
        let mut s = SimParamSet::default();
        let n = &opts.noise;
        let mut put = |name: &str, v: f64| {
            if let Some(i) = sim_option_index(name) {
                s.values[i] = v;
            }
        };
        put("SIM_SEED", opts.seed as f64);
        put("SIM_PHYS_HZ", opts.physics_hz);
        put("SIM_SENS_DYN", if opts.sensor_dynamics { 1.0 } else { 0.0 });
        put("SIM_DELAY", opts.computer_delay_s);
        put("SIM_NOISE_ALPHA", n.alpha_deg);
        put("SIM_NOISE_BETA", n.beta_deg);
        put("SIM_NOISE_TAS", n.airspeed_mps);
        put("SIM_NOISE_ALT", n.altitude_m);
        put("SIM_NOISE_GYRO", n.gyro_dps);
        put("SIM_NOISE_ATT", n.attitude_deg);
        put("SIM_BIAS_ALPHA", n.alpha_bias_deg);
        put("SIM_BIAS_BETA", n.beta_bias_deg);
        put("SIM_BIAS_TAS", n.airspeed_bias_mps);
        put("SIM_BIAS_ALT", n.altitude_bias_m);
        put("SIM_BIAS_GYRO_X", n.gyro_bias_dps[0]);
        put("SIM_BIAS_GYRO_Y", n.gyro_bias_dps[1]);
        put("SIM_BIAS_GYRO_Z", n.gyro_bias_dps[2]);
        put("SIM_BIAS_ATT", n.attitude_bias_deg);
        put("SIM_WIND_N", opts.wind_ned_mps[0]);
        put("SIM_WIND_E", opts.wind_ned_mps[1]);
        put("SIM_WIND_D", opts.wind_ned_mps[2]);
        if let Some(f) = &opts.fault {
            put("SIM_FAULT_SENS", f.sensor.code() as f64);
            put("SIM_FAULT_TYPE", f.kind.code() as f64);
            put("SIM_FAULT_START", f.start_s);
            put("SIM_FAULT_DUR", f.duration_s);
            put("SIM_FAULT_MAG", f.magnitude);
        }
        if let Some(t) = &opts.turbulence {
            put("SIM_TURB", t.level.code() as f64);
            put("SIM_TURB_SCALE", t.intensity_scale);
        }
        if let Some(g) = &opts.gust {
            put("SIM_GUST_AXIS", g.axis.code() as f64);
            put("SIM_GUST_START", g.start_s);
            put("SIM_GUST_LEN", g.length_m);
            put("SIM_GUST_MAG", g.magnitude_mps);
        }
        let a = &opts.variation;
        put("SIM_MASS_SCL", a.mass_scale);
        put("SIM_INER_SCL", a.inertia_scale);
        put("SIM_CM_OFS", a.cm_offset);
        put("SIM_ACT_TAU_SCL", a.actuator_tau_scale);
        s
    }

    pub fn get(&self, name: &str) -> Option<f64> {
        sim_option_index(name).map(|i| self.values[i])
    }

    /// Value by table index (for PARAM_REQUEST_READ by index).
    pub fn get_index(&self, index: usize) -> Option<f64> {
        self.values.get(index).copied()
    }

    /// Validates and stores one value; on error nothing changes.
    ///
    /// # Errors
    /// Unknown name, non-finite value, out of the table's range, or a fractional value
    /// for an integer option (seed, switches, fault codes).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SimOptionError> {
        let i = sim_option_index(name).ok_or_else(|| SimOptionError::Unknown(name.to_string()))?;
        let spec = &SIM_OPTIONS[i];
        if !value.is_finite() {
            return Err(SimOptionError::NotFinite {
                name: name.to_string(),
                value,
            });
        }
        if value < spec.min || value > spec.max {
            return Err(SimOptionError::OutOfRange {
                name: name.to_string(),
                value,
                min: spec.min,
                max: spec.max,
            });
        }
        let integer = matches!(
            name,
            "SIM_SEED"
                | "SIM_SENS_DYN"
                | "SIM_FAULT_SENS"
                | "SIM_FAULT_TYPE"
                | "SIM_TURB"
                | "SIM_GUST_AXIS"
        );
        if integer && value.fract() != 0.0 {
            return Err(SimOptionError::NotInteger {
                name: name.to_string(),
                value,
            });
        }
        self.values[i] = value;
        Ok(())
    }

    /// The plant options these values describe.
    pub fn to_options(&self) -> PlantOptions {
        let v = |name: &str| self.get(name).unwrap_or(0.0);
        let fault = match (
            SensorChannel::from_code(v("SIM_FAULT_SENS") as u32),
            FaultKind::from_code(v("SIM_FAULT_TYPE") as u32),
        ) {
            (Some(sensor), Some(kind)) => Some(FaultSpec {
                sensor,
                kind,
                start_s: v("SIM_FAULT_START"),
                duration_s: v("SIM_FAULT_DUR"),
                magnitude: v("SIM_FAULT_MAG"),
            }),
            _ => None,
        };
        PlantOptions {
            physics_hz: v("SIM_PHYS_HZ"),
            seed: v("SIM_SEED") as u64,
            sensor_dynamics: v("SIM_SENS_DYN") != 0.0,
            noise: NoiseOptions {
                alpha_deg: v("SIM_NOISE_ALPHA"),
                beta_deg: v("SIM_NOISE_BETA"),
                airspeed_mps: v("SIM_NOISE_TAS"),
                altitude_m: v("SIM_NOISE_ALT"),
                gyro_dps: v("SIM_NOISE_GYRO"),
                attitude_deg: v("SIM_NOISE_ATT"),
                alpha_bias_deg: v("SIM_BIAS_ALPHA"),
                beta_bias_deg: v("SIM_BIAS_BETA"),
                airspeed_bias_mps: v("SIM_BIAS_TAS"),
                altitude_bias_m: v("SIM_BIAS_ALT"),
                gyro_bias_dps: [
                    v("SIM_BIAS_GYRO_X"),
                    v("SIM_BIAS_GYRO_Y"),
                    v("SIM_BIAS_GYRO_Z"),
                ],
                attitude_bias_deg: v("SIM_BIAS_ATT"),
            },
            computer_delay_s: v("SIM_DELAY"),
            wind_ned_mps: [v("SIM_WIND_N"), v("SIM_WIND_E"), v("SIM_WIND_D")],
            fault,
            turbulence: TurbulenceLevel::from_code(v("SIM_TURB") as u32).map(|level| {
                TurbulenceSpec {
                    level,
                    intensity_scale: v("SIM_TURB_SCALE"),
                }
            }),
            gust: GustAxis::from_code(v("SIM_GUST_AXIS") as u32).map(|axis| GustSpec {
                axis,
                start_s: v("SIM_GUST_START"),
                length_m: v("SIM_GUST_LEN"),
                magnitude_mps: v("SIM_GUST_MAG"),
            }),
            variation: AirframeVariation {
                mass_scale: v("SIM_MASS_SCL"),
                inertia_scale: v("SIM_INER_SCL"),
                cm_offset: v("SIM_CM_OFS"),
                actuator_tau_scale: v("SIM_ACT_TAU_SCL"),
            },
        }
    }
}

/// Applies one `NAME = value` to `opts` (convenience over [`SimParamSet`]; fault fields
/// set while no fault is selected are not kept — use a `SimParamSet` for that).
///
/// # Errors
/// As [`SimParamSet::set`]; `opts` is unchanged on error.
pub fn apply_sim_option(
    opts: &mut PlantOptions,
    name: &str,
    value: f64,
) -> Result<(), SimOptionError> {
    let mut set = SimParamSet::from_options(opts);
    set.set(name, value)?;
    *opts = set.to_options();
    Ok(())
}

/// The value of one SIM_* option in `opts`.
pub fn sim_option_value(opts: &PlantOptions, name: &str) -> Option<f64> {
    SimParamSet::from_options(opts).get(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// MAVLink parameter ids hold 16 characters.
    const MAVLINK_PARAM_NAME_LEN: usize = 16;

    #[test]
    fn table_defaults_are_the_default_options_and_names_fit_mavlink() {
        assert_eq!(SimParamSet::default().to_options(), PlantOptions::default());
        for (i, o) in SIM_OPTIONS.iter().enumerate() {
            assert!(o.name.len() <= MAVLINK_PARAM_NAME_LEN, "{}", o.name);
            assert!(o.min <= o.default && o.default <= o.max, "{}", o.name);
            assert_eq!(sim_option_index(o.name), Some(i), "duplicate {}", o.name);
        }
    }

    #[test]
    fn options_round_trip_through_the_parameter_set() {
        let mut opts = PlantOptions::default();
        apply_sim_option(&mut opts, "SIM_NOISE_ALPHA", 0.1).expect("in range");
        apply_sim_option(&mut opts, "SIM_WIND_E", -5.0).expect("in range");
        let mut set = SimParamSet::from_options(&opts);
        set.set("SIM_FAULT_START", 2.0).expect("in range");
        set.set("SIM_FAULT_MAG", 5.0).expect("in range");
        assert_eq!(
            set.to_options().fault,
            None,
            "not armed until a sensor and a type are set"
        );
        set.set("SIM_FAULT_SENS", 1.0).expect("in range");
        set.set("SIM_FAULT_TYPE", 2.0).expect("in range");
        let back = set.to_options();
        assert_eq!(back.noise.alpha_deg, 0.1);
        assert_eq!(back.wind_ned_mps, [0.0, -5.0, 0.0]);
        let f = back.fault.expect("armed");
        assert_eq!(
            (f.sensor, f.kind, f.start_s, f.magnitude),
            (SensorChannel::Alpha, FaultKind::Spike, 2.0, 5.0)
        );
        assert_eq!(SimParamSet::from_options(&back), set);
    }

    #[test]
    fn bad_values_are_refused_and_change_nothing() {
        let mut opts = PlantOptions::default();
        assert!(matches!(
            apply_sim_option(&mut opts, "SIM_NOPE", 1.0),
            Err(SimOptionError::Unknown(_))
        ));
        assert!(matches!(
            apply_sim_option(&mut opts, "SIM_DELAY", f64::NAN),
            Err(SimOptionError::NotFinite { .. })
        ));
        assert!(matches!(
            apply_sim_option(&mut opts, "SIM_DELAY", 9.0),
            Err(SimOptionError::OutOfRange { .. })
        ));
        assert!(matches!(
            apply_sim_option(&mut opts, "SIM_SEED", 1.5),
            Err(SimOptionError::NotInteger { .. })
        ));
        assert_eq!(opts, PlantOptions::default());
    }

    #[test]
    fn turbulence_and_gust_options_round_trip_and_arm_last() {
        let mut set = SimParamSet::default();
        set.set("SIM_GUST_START", 3.0).expect("in range");
        set.set("SIM_GUST_LEN", 40.0).expect("in range");
        set.set("SIM_GUST_MAG", -5.0).expect("in range");
        set.set("SIM_TURB_SCALE", 0.5).expect("in range");
        let calm = set.to_options();
        assert_eq!((calm.gust, calm.turbulence), (None, None), "not armed yet");
        set.set("SIM_GUST_AXIS", 3.0).expect("in range");
        set.set("SIM_TURB", 2.0).expect("in range");
        let o = set.to_options();
        assert_eq!(
            o.turbulence,
            Some(TurbulenceSpec {
                level: TurbulenceLevel::Moderate,
                intensity_scale: 0.5
            })
        );
        assert_eq!(
            o.gust,
            Some(GustSpec {
                axis: GustAxis::BodyZ,
                start_s: 3.0,
                length_m: 40.0,
                magnitude_mps: -5.0
            })
        );
        assert_eq!(SimParamSet::from_options(&o), set);
        assert!(matches!(
            set.set("SIM_TURB", 1.5),
            Err(SimOptionError::NotInteger { .. })
        ));
        assert!(matches!(
            set.set("SIM_TURB", 4.0),
            Err(SimOptionError::OutOfRange { .. })
        ));
        assert!(matches!(
            set.set("SIM_GUST_LEN", 0.0),
            Err(SimOptionError::OutOfRange { .. })
        ));
    }
}
