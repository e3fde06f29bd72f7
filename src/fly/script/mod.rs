//! The maneuver script: a TOML file that names the airframe, the parameters,
//! the trim, the rates, the plant options, a timeline of setpoint segments and
//! the pass criteria (DESIGN.md §6). Pure: [`parse`] takes the text and the
//! file's name; reading files is the caller's business.
//!
//! - [`parse`] (`parse.rs`): the TOML text → a validated [`Script`];
//! - `build.rs`: the script's segments → the [`Timeline`] of references;
//! - `locate.rs`: where in the text an error lies (line and field).
//!
//! Every error names the file, the line and the field:
//! `tests/maneuvers/x.toml:12: segment[2].duration_s: must be > 0`.
//!
//! Units: the script is written for people, so angles are in degrees and
//! rates in degrees per second; the suffix of each field says which
//! (`alpha_deg`, `ps_dps`). Everything past parsing is SI.

mod build;
pub(crate) mod locate;
mod parse;

use std::fmt;

use serde::Deserialize;

use super::timeline::Timeline;

pub use parse::parse;

/// A script error: where and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptError {
    pub file: String,
    /// 1-based; 0 when the file could not be read.
    pub line: usize,
    /// Dotted path of the offending field (`trim.mach`, `segment[2].to`).
    pub field: String,
    pub message: String,
}

impl fmt::Display for ScriptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.field.is_empty()) {
            (0, _) => write!(f, "{}: {}", self.file, self.message),
            (l, true) => write!(f, "{}:{}: {}", self.file, l, self.message),
            (l, false) => write!(f, "{}:{}: {}: {}", self.file, l, self.field, self.message),
        }
    }
}

impl std::error::Error for ScriptError {}

/// What the test suite expects of a script: its criteria all pass, or (for a
/// script that documents a limit) at least one fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Expect {
    Pass,
    Fail,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimSpec {
    pub mach: f64,
    pub altitude_m: f64,
}

/// Sensor noise and bias (display units, as the plant's SIM_NOISE_* options).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSpec {
    pub alpha_deg: f64,
    pub beta_deg: f64,
    pub airspeed_mps: f64,
    pub altitude_m: f64,
    pub gyro_dps: f64,
    pub attitude_deg: f64,
    pub alpha_bias_deg: f64,
    pub beta_bias_deg: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultSensor {
    Alpha,
    Beta,
    Airspeed,
    Altitude,
    Gyro,
    Attitude,
    /// the pitch-rate gyro alone
    #[serde(rename = "pitch_gyro")]
    PitchGyro,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultType {
    Stuck,
    Spike,
    Nan,
    Dropout,
    /// `magnitude` per second since the start
    Drift,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpecToml {
    pub sensor: FaultSensor,
    pub kind: FaultType,
    pub start_s: f64,
    pub duration_s: f64,
    #[serde(default)]
    pub magnitude: f64,
}

/// MIL-F-8785C's turbulence intensities (SIM_TURB 1..3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceLevelToml {
    Light,
    Moderate,
    Severe,
}

/// `[plant.turbulence]`: Dryden turbulence at the trim altitude (SIM_TURB,
/// SIM_TURB_SCALE).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurbulenceSpecToml {
    pub level: TurbulenceLevelToml,
    /// multiplies the spec's intensities
    #[serde(default = "unit_scale")]
    pub intensity_scale: f64,
}

fn unit_scale() -> f64 {
    1.0
}

/// The axis of a 1 − cos gust (SIM_GUST_AXIS 1..6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GustAxisToml {
    BodyX,
    BodyY,
    BodyZ,
    North,
    East,
    Down,
}

/// `[plant.gust]`: a discrete 1 − cos gust (SIM_GUST_*): the air's velocity
/// along `axis` rises to `magnitude_mps` over `length_m` flown after
/// `start_s` and falls back over as much again.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GustSpecToml {
    pub axis: GustAxisToml,
    pub start_s: f64,
    pub length_m: f64,
    pub magnitude_mps: f64,
}

/// Plant options (SIM_* in the parameter table); unset fields keep the
/// plant's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantSpec {
    pub seed: Option<u64>,
    pub sensor_dynamics: Option<bool>,
    pub computer_delay_s: Option<f64>,
    pub wind_ned_mps: Option<[f64; 3]>,
    pub noise: Option<NoiseSpec>,
    pub fault: Option<FaultSpecToml>,
    pub turbulence: Option<TurbulenceSpecToml>,
    pub gust: Option<GustSpecToml>,
}

/// The kind of a pass criterion; every criterion is an upper bound `max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CriterionKind {
    /// max |y − r| over the window, r the prefiltered reference the law
    /// tracks (α, β) or the command (p_s). deg or deg/s.
    TrackingError,
    /// Overshoot of the response past the commanded change in the window, %.
    Overshoot,
    /// 10–90 % rise time of the response to the change commanded at `from_s`, s.
    RiseTime,
    /// Time from `from_s` until p_s reaches 63.2 % of the commanded change, s.
    RollTimeConstant,
    /// max |x − about| over the window (deg, deg/s, m/s).
    MaxAbs,
    /// max |u_axis| (rad/s²).
    MaxU,
    /// max |y − ŷ| (α, β: deg) or |η̂2 − η2| (q_s, r_s: deg/s).
    EstimationError,
    /// Time from `from_s` until the vehicle is in FAILSAFE, s.
    FailsafeDelay,
    /// Time from `from_s` (or, with `after_change`, from when the true
    /// value the sensor measures has moved that much since `from_s`)
    /// until the monitors fail the sensor, s.
    DetectionDelay,
    /// The longest time a surface command stays at one of its limits
    /// without a break (switching between the two limits counts as staying
    /// there), s.
    SurfaceAtLimit,
}

impl CriterionKind {
    pub fn name(self) -> &'static str {
        match self {
            CriterionKind::TrackingError => "tracking_error",
            CriterionKind::Overshoot => "overshoot",
            CriterionKind::RiseTime => "rise_time",
            CriterionKind::RollTimeConstant => "roll_time_constant",
            CriterionKind::MaxAbs => "max_abs",
            CriterionKind::MaxU => "max_u",
            CriterionKind::EstimationError => "estimation_error",
            CriterionKind::FailsafeDelay => "failsafe_delay",
            CriterionKind::DetectionDelay => "detection_delay",
            CriterionKind::SurfaceAtLimit => "surface_at_limit",
        }
    }
}

/// A quantity a criterion looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    Alpha,
    Beta,
    Ps,
    Roll,
    Pitch,
    Airspeed,
    /// the pitch-rate estimate q̂_s against the gyros
    QS,
    /// the yaw-rate estimate r̂_s against the gyros
    RS,
    /// u1 (roll acceleration command)
    P,
    /// u2
    Q,
    /// u3
    R,
    /// the flight mode
    Mode,
    /// the plant's true α, β (not what the vanes say)
    AlphaTrue,
    BetaTrue,
    /// the sensors the monitors fail (detection_delay)
    AlphaVane,
    BetaVane,
    AirspeedSensor,
    Gyro,
    /// the surface commands (surface_at_limit): all three, or one
    Surfaces,
    Elevator,
    Aileron,
    Rudder,
}

impl Quantity {
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Alpha => "alpha",
            Quantity::Beta => "beta",
            Quantity::Ps => "ps",
            Quantity::Roll => "roll",
            Quantity::Pitch => "pitch",
            Quantity::Airspeed => "airspeed",
            Quantity::QS => "q_s",
            Quantity::RS => "r_s",
            Quantity::P => "p",
            Quantity::Q => "q",
            Quantity::R => "r",
            Quantity::Mode => "mode",
            Quantity::AlphaTrue => "alpha_true",
            Quantity::BetaTrue => "beta_true",
            Quantity::AlphaVane => "alpha_vane",
            Quantity::BetaVane => "beta_vane",
            Quantity::AirspeedSensor => "airspeed_sensor",
            Quantity::Gyro => "gyro",
            Quantity::Surfaces => "surfaces",
            Quantity::Elevator => "elevator",
            Quantity::Aileron => "aileron",
            Quantity::Rudder => "rudder",
        }
    }
}

/// What `max_abs` measures from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum About {
    #[default]
    Zero,
    /// the trim value (α, pitch, airspeed of the trim point)
    Trim,
    /// the raw command at each sample (α, β)
    Command,
}

#[derive(Debug, Clone, PartialEq)]
pub struct CriterionSpec {
    pub name: String,
    pub kind: CriterionKind,
    pub quantity: Quantity,
    pub from_s: f64,
    /// `None`: the end of the run.
    pub to_s: Option<f64>,
    pub about: About,
    /// detection_delay: the clock starts when the true value has moved
    /// this much (display units) since `from_s`
    pub after_change: Option<f64>,
    pub max: f64,
    pub line: usize,
}

/// A whole script, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    pub file: String,
    pub name: String,
    pub description: String,
    pub expect: Expect,
    /// a built-in airframe name, or a path relative to the script's folder
    pub airframe: String,
    /// `.parm` file, relative to the script's folder
    pub params: Option<String>,
    /// inline parameter overrides, applied after the file (name, value, line)
    pub param_overrides: Vec<(String, f32, usize)>,
    /// the control law's registry name (`None`: the parameters' CTRL_LAW)
    pub controller: Option<String>,
    pub trim: TrimSpec,
    pub duration_s: f64,
    /// LOOP_HZ override
    pub loop_hz: Option<f64>,
    pub physics_hz: Option<f64>,
    pub plant: PlantSpec,
    /// sim time after which the setpoint stream stops (failsafe tests)
    pub setpoints_stop_s: Option<f64>,
    /// how often the setpoint is sent, as a ground station streams it (Hz)
    pub setpoint_rate_hz: f64,
    pub timeline: Timeline,
    pub criteria: Vec<CriterionSpec>,
}

/// A ground station's usual setpoint stream rate (Hz): each setpoint is the
/// timeline's value when it is sent, held by the vehicle until the next.
pub const DEFAULT_SETPOINT_RATE_HZ: f64 = 100.0;

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "t"
airframe = "gam"
params = "../../params/default.parm"
duration_s = 6

[param_overrides]
BS_C_ALPHA = 7

[trim]
mach = 0.5
altitude_m = 1000

[rates]
loop_hz = 400
physics_hz = 1000

[plant]
seed = 3
[plant.noise]
alpha_deg = 0.05
[plant.turbulence]
level = "moderate"
[plant.gust]
axis = "body_z"
start_s = 2
length_m = 30
magnitude_mps = -4

[[segment]]
signal = "alpha_deg"
shape = "smooth_step"
at_s = 1
to = 10
duration_s = 1

[[segment]]
signal = "ps_dps"
shape = "doublet"
at_s = 3
amplitude = 30
duration_s = 2

[[criterion]]
kind = "tracking_error"
signal = "alpha"
from_s = 0.5
max = 0.5
"#;

    #[test]
    fn a_good_script_parses() {
        let s = parse(GOOD, "good.toml").expect("parses");
        assert_eq!(s.name, "t");
        assert_eq!(s.expect, Expect::Pass);
        assert_eq!(s.param_overrides, vec![("BS_C_ALPHA".to_string(), 7.0, 8)]);
        assert_eq!(s.loop_hz, Some(400.0));
        assert_eq!(s.plant.seed, Some(3));
        assert_eq!(s.plant.noise.map(|n| n.alpha_deg), Some(0.05));
        assert_eq!(
            s.plant.turbulence,
            Some(TurbulenceSpecToml {
                level: TurbulenceLevelToml::Moderate,
                intensity_scale: 1.0
            })
        );
        assert_eq!(s.plant.gust.map(|g| g.axis), Some(GustAxisToml::BodyZ));
        assert_eq!(s.criteria.len(), 1);
        assert_eq!(s.criteria[0].line, 44);
    }

    fn err(text: &str) -> ScriptError {
        parse(text, "bad.toml").expect_err("must be refused")
    }

    #[test]
    fn a_wrong_type_names_line_and_field() {
        let e = err(&GOOD.replace("mach = 0.5", "mach = \"fast\""));
        assert_eq!((e.line, e.field.as_str()), (11, "trim.mach"), "{e}");
        assert!(e.to_string().starts_with("bad.toml:11: trim.mach: "), "{e}");
    }

    #[test]
    fn an_unknown_field_names_line_and_field() {
        let e = err(&GOOD.replace("amplitude = 30", "amplitud = 30"));
        assert_eq!(e.line, 41, "{e}");
        assert_eq!(e.field, "segment[1].amplitud", "{e}");
        assert!(e.message.contains("unknown field"), "{e}");
    }

    #[test]
    fn a_missing_field_is_named() {
        let e = err(&GOOD.replace("altitude_m = 1000\n", ""));
        assert_eq!(e.field, "trim.altitude_m", "{e}");
        assert!(e.message.contains("missing field"), "{e}");
    }

    #[test]
    fn a_bad_value_names_its_segment() {
        let e = err(&GOOD.replace("to = 10\nduration_s = 1", "to = 10\nduration_s = -1"));
        assert_eq!(e.field, "segment[0].duration_s", "{e}");
        assert_eq!(e.line, 35, "{e}");
    }

    #[test]
    fn a_bad_parameter_override_is_refused_with_its_line() {
        let e = err(&GOOD.replace("BS_C_ALPHA = 7", "BS_C_ALPHA = -7"));
        assert_eq!(
            (e.line, e.field.as_str()),
            (8, "param_overrides.BS_C_ALPHA"),
            "{e}"
        );
        let e = err(&GOOD.replace("BS_C_ALPHA = 7", "NO_SUCH = 7"));
        assert!(e.message.contains("unknown parameter"), "{e}");
    }

    #[test]
    fn a_criterion_on_the_wrong_signal_is_refused() {
        let e = err(&GOOD.replace("kind = \"tracking_error\"", "kind = \"roll_time_constant\""));
        assert_eq!(e.field, "criterion[0].signal", "{e}");
    }

    #[test]
    fn a_surface_at_limit_criterion_names_surfaces() {
        let text = GOOD.replace("kind = \"tracking_error\"", "kind = \"surface_at_limit\"");
        let e = err(&text);
        assert_eq!(e.field, "criterion[0].signal", "{e}");
        assert!(
            e.message.contains("surfaces, elevator, aileron, rudder"),
            "{e}"
        );
        for q in ["surfaces", "rudder"] {
            let s = parse(
                &text.replace("signal = \"alpha\"", &format!("signal = \"{q}\"")),
                "good.toml",
            )
            .expect("parses");
            assert_eq!(s.criteria[0].kind, CriterionKind::SurfaceAtLimit);
            assert_eq!(s.criteria[0].quantity.name(), q);
        }
    }

    #[test]
    fn overlapping_segments_are_refused() {
        let e = err(&GOOD
            .replace("at_s = 3", "at_s = 1.5")
            .replace("ps_dps", "alpha_deg"));
        assert_eq!(e.field, "segment[1].at_s", "{e}");
        assert!(e.message.contains("before"), "{e}");
    }

    #[test]
    fn bad_turbulence_and_gust_fields_are_refused_with_their_line() {
        let e = err(&GOOD.replace("level = \"moderate\"", "level = \"extreme\""));
        assert_eq!(e.line, 23, "{e}");
        assert!(e.message.contains("unknown variant"), "{e}");
        let e = err(&GOOD.replace("length_m = 30", "length_m = 0"));
        assert_eq!(
            (e.line, e.field.as_str()),
            (27, "plant.gust.length_m"),
            "{e}"
        );
        let e = err(&GOOD.replace(
            "level = \"moderate\"",
            "level = \"moderate\"\nintensity_scale = -1",
        ));
        assert_eq!(e.field, "plant.turbulence.intensity_scale", "{e}");
        let e = err(&GOOD.replace("axis = \"body_z\"", "axis = \"up\""));
        assert!(e.message.contains("unknown variant"), "{e}");
    }

    #[test]
    fn syntax_errors_have_a_line() {
        let e = err("name = \"x\"\nairframe = gam\n");
        assert_eq!(e.line, 2, "{e}");
    }
}
