//! The maneuver script: a TOML file that names the airframe, the parameters,
//! the trim, the rates, the plant options, a timeline of setpoint segments and
//! the pass criteria (DESIGN.md §6). Pure: [`parse`] takes the text and the
//! file's name; reading files is the caller's business.
//!
//! Every error names the file, the line and the field:
//! `tests/maneuvers/x.toml:12: segment[2].duration_s: must be > 0`.
//!
//! Units: the script is written for people, so angles are in degrees and
//! rates in degrees per second; the suffix of each field says which
//! (`alpha_deg`, `ps_dps`). Everything past parsing is SI.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;

use serde::Deserialize;
use toml::Spanned;

use super::timeline::{Segment, Shape, Signal, Target, Timeline};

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
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultType {
    Stuck,
    Spike,
    Nan,
    Dropout,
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

// ---------------------------------------------------------------- raw TOML

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScript {
    name: Option<String>,
    #[serde(default)]
    description: String,
    #[serde(default = "default_expect")]
    expect: Expect,
    airframe: Spanned<String>,
    params: Option<String>,
    #[serde(default)]
    param_overrides: BTreeMap<String, Spanned<f64>>,
    controller: Option<String>,
    trim: RawTrim,
    duration_s: Spanned<f64>,
    #[serde(default)]
    rates: RawRates,
    #[serde(default)]
    plant: RawPlant,
    #[serde(default)]
    setpoint_stream: RawStream,
    #[serde(default)]
    segment: Vec<Spanned<RawSegment>>,
    #[serde(default)]
    criterion: Vec<Spanned<RawCriterion>>,
}

fn default_expect() -> Expect {
    Expect::Pass
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrim {
    mach: Spanned<f64>,
    altitude_m: Spanned<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRates {
    loop_hz: Option<Spanned<f64>>,
    physics_hz: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlant {
    seed: Option<u64>,
    sensor_dynamics: Option<bool>,
    computer_delay_s: Option<Spanned<f64>>,
    wind_ned_mps: Option<[f64; 3]>,
    noise: Option<Spanned<NoiseSpec>>,
    fault: Option<FaultSpecToml>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStream {
    stop_s: Option<Spanned<f64>>,
    rate_hz: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegment {
    signal: Signal,
    shape: RawShape,
    at_s: Option<f64>,
    to: Option<f64>,
    by: Option<f64>,
    duration_s: Option<f64>,
    amplitude: Option<f64>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum RawShape {
    Step,
    Ramp,
    SmoothStep,
    Doublet,
    Hold,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCriterion {
    name: Option<String>,
    kind: CriterionKind,
    signal: Quantity,
    #[serde(default)]
    from_s: f64,
    to_s: Option<f64>,
    #[serde(default)]
    about: About,
    max: f64,
}

// ---------------------------------------------------------------- parsing

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The dotted field path at a byte offset, read from the text: the key on
/// that line (if any) under the nearest `[table]` / `[[array]]` header.
fn field_at(text: &str, offset: usize) -> String {
    let line_no = line_of(text, offset);
    let mut table = String::new();
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut key = String::new();
    for (i, raw) in text.lines().enumerate() {
        if i + 1 > line_no {
            break;
        }
        let l = raw.split('#').next().unwrap_or("").trim();
        if let Some(name) = l.strip_prefix("[[").and_then(|s| s.strip_suffix("]]")) {
            let name = name.trim().to_string();
            let n = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{n}]");
            *n += 1;
            key.clear();
        } else if let Some(name) = l.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
            table = name.trim().to_string();
            key.clear();
        } else if i + 1 == line_no {
            if let Some((k, _)) = l.split_once('=') {
                key = k.trim().to_string();
            }
        }
    }
    match (table.is_empty(), key.is_empty()) {
        (true, _) => key,
        (false, true) => table,
        (false, false) => format!("{table}.{key}"),
    }
}

struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    /// An error at the line of `field`'s key inside `span` (a table), or at
    /// the span's start when the key is not written there.
    fn at(
        &self,
        span: Range<usize>,
        field: impl Into<String>,
        msg: impl Into<String>,
    ) -> ScriptError {
        let field = field.into();
        let key = field.rsplit('.').next().unwrap_or("");
        let body = self.text.get(span.clone()).unwrap_or("");
        let mut offset = span.start;
        let mut pos = 0;
        for l in body.split_inclusive('\n') {
            let rest = l.trim_start().strip_prefix(key).map(str::trim_start);
            if !key.is_empty() && rest.is_some_and(|r| r.starts_with('=')) {
                offset = span.start + pos;
                break;
            }
            pos += l.len();
        }
        ScriptError {
            file: self.file.to_string(),
            line: line_of(self.text, offset),
            field,
            message: msg.into(),
        }
    }

    fn positive(&self, v: &Spanned<f64>, field: &str) -> Result<f64, ScriptError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.at(
                v.span(),
                field,
                format!("must be a finite number > 0, got {x}"),
            ))
        }
    }
}

/// Parse and validate a script. `file` names it in errors.
///
/// # Errors
/// The first problem found, with its line and field.
pub fn parse(text: &str, file: &str) -> Result<Script, ScriptError> {
    let raw: RawScript = toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let message = e.message().trim().to_string();
        let field = missing_field(&message)
            .map(|m| {
                let table = field_at(text, span.start);
                if table.is_empty() {
                    m
                } else {
                    format!("{table}.{m}")
                }
            })
            .unwrap_or_else(|| field_at(text, span.start));
        ScriptError {
            file: file.to_string(),
            line: if span == (0..0) {
                1
            } else {
                line_of(text, span.start)
            },
            field,
            message,
        }
    })?;
    let cx = Ctx { file, text };

    let duration_s = cx.positive(&raw.duration_s, "duration_s")?;
    let trim = TrimSpec {
        mach: cx.positive(&raw.trim.mach, "trim.mach")?,
        altitude_m: {
            let h = *raw.trim.altitude_m.get_ref();
            if !(h.is_finite() && (-500.0..=20_000.0).contains(&h)) {
                return Err(cx.at(
                    raw.trim.altitude_m.span(),
                    "trim.altitude_m",
                    format!("must be within -500..20000 m, got {h}"),
                ));
            }
            h
        },
    };
    let loop_hz = raw
        .rates
        .loop_hz
        .as_ref()
        .map(|v| cx.positive(v, "rates.loop_hz"))
        .transpose()?;
    let physics_hz = raw
        .rates
        .physics_hz
        .as_ref()
        .map(|v| cx.positive(v, "rates.physics_hz"))
        .transpose()?;

    let mut param_overrides = Vec::new();
    for (name, v) in &raw.param_overrides {
        let value = *v.get_ref() as f32;
        let field = format!("param_overrides.{name}");
        crate::params::ParamSet::check(name, value)
            .map_err(|e| cx.at(v.span(), &field, e.to_string()))?;
        param_overrides.push((name.clone(), value, line_of(text, v.span().start)));
    }

    if raw.airframe.get_ref().trim().is_empty() {
        return Err(cx.at(raw.airframe.span(), "airframe", "must name an airframe"));
    }

    let computer_delay_s = match &raw.plant.computer_delay_s {
        Some(v) if !(v.get_ref().is_finite() && *v.get_ref() >= 0.0) => {
            return Err(cx.at(v.span(), "plant.computer_delay_s", "must be ≥ 0"));
        }
        Some(v) => Some(*v.get_ref()),
        None => None,
    };
    if let Some(n) = &raw.plant.noise {
        let s = n.get_ref();
        let all = [
            s.alpha_deg,
            s.beta_deg,
            s.airspeed_mps,
            s.altitude_m,
            s.gyro_dps,
            s.attitude_deg,
        ];
        if all.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(cx.at(n.span(), "plant.noise", "standard deviations must be ≥ 0"));
        }
    }
    let plant = PlantSpec {
        seed: raw.plant.seed,
        sensor_dynamics: raw.plant.sensor_dynamics,
        computer_delay_s,
        wind_ned_mps: raw.plant.wind_ned_mps,
        noise: raw.plant.noise.map(|n| n.into_inner()),
        fault: raw.plant.fault,
    };
    let setpoints_stop_s = raw
        .setpoint_stream
        .stop_s
        .as_ref()
        .map(|v| cx.positive(v, "setpoint_stream.stop_s"))
        .transpose()?;

    let setpoint_rate_hz = raw
        .setpoint_stream
        .rate_hz
        .as_ref()
        .map(|v| cx.positive(v, "setpoint_stream.rate_hz"))
        .transpose()?
        .unwrap_or(DEFAULT_SETPOINT_RATE_HZ);
    let timeline = build_timeline(&cx, &raw.segment, duration_s)?;

    let mut criteria = Vec::new();
    for (i, c) in raw.criterion.iter().enumerate() {
        criteria.push(build_criterion(&cx, i, c, duration_s)?);
    }

    let name = raw.name.unwrap_or_else(|| {
        std::path::Path::new(file)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| file.to_string())
    });
    Ok(Script {
        file: file.to_string(),
        name,
        description: raw.description,
        expect: raw.expect,
        airframe: raw.airframe.into_inner(),
        params: raw.params,
        param_overrides,
        controller: raw.controller,
        trim,
        duration_s,
        loop_hz,
        physics_hz,
        plant,
        setpoints_stop_s,
        setpoint_rate_hz,
        timeline,
        criteria,
    })
}

fn missing_field(message: &str) -> Option<String> {
    let rest = message.strip_prefix("missing field `")?;
    Some(rest.split('`').next()?.to_string())
}

fn build_timeline(
    cx: &Ctx<'_>,
    raw: &[Spanned<RawSegment>],
    duration_s: f64,
) -> Result<Timeline, ScriptError> {
    let mut timeline = Timeline::default();
    for (i, s) in raw.iter().enumerate() {
        let span = s.span();
        let r = s.get_ref();
        let f = |name: &str| format!("segment[{i}].{name}");
        let need = |v: Option<f64>, name: &str| {
            v.ok_or_else(|| {
                cx.at(
                    span.clone(),
                    f(name),
                    format!("a {:?} segment needs `{name}`", r.shape),
                )
            })
        };
        let duration = |required: bool| -> Result<f64, ScriptError> {
            match r.duration_s {
                Some(d) if d.is_finite() && d > 0.0 => Ok(d),
                Some(d) => Err(cx.at(
                    span.clone(),
                    f("duration_s"),
                    format!("must be > 0, got {d}"),
                )),
                None if required => Err(cx.at(
                    span.clone(),
                    f("duration_s"),
                    format!("a {:?} segment needs `duration_s`", r.shape),
                )),
                None => Ok(0.0),
            }
        };
        let target = || -> Result<Target, ScriptError> {
            match (r.to, r.by) {
                (Some(_), Some(_)) => {
                    Err(cx.at(span.clone(), f("by"), "give `to` or `by`, not both"))
                }
                (Some(v), None) if v.is_finite() => Ok(Target::To(v)),
                (None, Some(v)) if v.is_finite() => Ok(Target::By(v)),
                (None, None) => Err(cx.at(
                    span.clone(),
                    f("to"),
                    format!(
                        "a {:?} segment needs `to` (absolute) or `by` (relative)",
                        r.shape
                    ),
                )),
                _ => Err(cx.at(span.clone(), f("to"), "must be finite")),
            }
        };
        let unused = |name: &str, v: Option<f64>| {
            if v.is_some() {
                Err(cx.at(
                    span.clone(),
                    f(name),
                    format!("not used by a {:?} segment", r.shape),
                ))
            } else {
                Ok(())
            }
        };
        let shape = match r.shape {
            RawShape::Step => {
                unused("duration_s", r.duration_s)?;
                unused("amplitude", r.amplitude)?;
                Shape::Step(target()?)
            }
            RawShape::Ramp => {
                unused("amplitude", r.amplitude)?;
                Shape::Ramp(target()?, duration(true)?)
            }
            RawShape::SmoothStep => {
                unused("amplitude", r.amplitude)?;
                Shape::SmoothStep(target()?, duration(true)?)
            }
            RawShape::Doublet => {
                unused("to", r.to)?;
                unused("by", r.by)?;
                let a = need(r.amplitude, "amplitude")?;
                if !a.is_finite() {
                    return Err(cx.at(span.clone(), f("amplitude"), "must be finite"));
                }
                Shape::Doublet {
                    amplitude: a,
                    duration_s: duration(true)?,
                }
            }
            RawShape::Hold => {
                unused("to", r.to)?;
                unused("by", r.by)?;
                unused("amplitude", r.amplitude)?;
                Shape::Hold(duration(true)?)
            }
        };
        if let Some(t) = r.at_s {
            if !(t.is_finite() && t >= 0.0) {
                return Err(cx.at(span.clone(), f("at_s"), format!("must be ≥ 0, got {t}")));
            }
        }
        let seg = Segment {
            signal: r.signal,
            at_s: r.at_s,
            shape,
        };
        match timeline.push(seg) {
            Ok(start) if start >= duration_s => {
                return Err(cx.at(
                    span,
                    f("at_s"),
                    format!("starts at {start} s, after the run ends (duration_s = {duration_s})"),
                ));
            }
            Ok(_) => {}
            Err(e) => return Err(cx.at(span, f("at_s"), e)),
        }
    }
    Ok(timeline)
}

fn build_criterion(
    cx: &Ctx<'_>,
    i: usize,
    c: &Spanned<RawCriterion>,
    duration_s: f64,
) -> Result<CriterionSpec, ScriptError> {
    use CriterionKind as K;
    use Quantity as Q;
    let span = c.span();
    let r = c.get_ref();
    let f = |name: &str| format!("criterion[{i}].{name}");
    let ok_signals: &[Quantity] = match r.kind {
        K::TrackingError | K::Overshoot | K::RiseTime => &[Q::Alpha, Q::Beta, Q::Ps],
        K::RollTimeConstant => &[Q::Ps],
        K::MaxAbs => &[Q::Alpha, Q::Beta, Q::Ps, Q::Roll, Q::Pitch, Q::Airspeed],
        K::MaxU => &[Q::P, Q::Q, Q::R],
        K::EstimationError => &[Q::Alpha, Q::Beta, Q::QS, Q::RS],
        K::FailsafeDelay => &[Q::Mode],
    };
    if !ok_signals.contains(&r.signal) {
        let names: Vec<&str> = ok_signals.iter().map(|q| q.name()).collect();
        return Err(cx.at(
            span,
            f("signal"),
            format!(
                "`{}` does not apply to a {} criterion (use one of {})",
                r.signal.name(),
                r.kind.name(),
                names.join(", ")
            ),
        ));
    }
    if r.about == About::Trim && !matches!(r.kind, K::MaxAbs) {
        return Err(cx.at(span, f("about"), "only a max_abs criterion takes `about`"));
    }
    if !(r.max.is_finite() && r.max >= 0.0) {
        return Err(cx.at(
            span,
            f("max"),
            format!("must be a finite bound ≥ 0, got {}", r.max),
        ));
    }
    if !(r.from_s.is_finite() && r.from_s >= 0.0 && r.from_s < duration_s) {
        return Err(cx.at(
            span,
            f("from_s"),
            format!(
                "must be within 0..duration_s ({duration_s}), got {}",
                r.from_s
            ),
        ));
    }
    if let Some(t) = r.to_s {
        if !(t.is_finite() && t > r.from_s && t <= duration_s) {
            return Err(cx.at(
                span,
                f("to_s"),
                format!(
                    "must be within from_s..duration_s ({}..{duration_s}), got {t}",
                    r.from_s
                ),
            ));
        }
    }
    if matches!(r.kind, K::Overshoot | K::RiseTime | K::RollTimeConstant) && r.from_s <= 0.0 {
        return Err(cx.at(
            span,
            f("from_s"),
            "a step-response criterion needs `from_s`: the time the step is commanded",
        ));
    }
    let name = r.name.clone().unwrap_or_else(|| {
        let window = match r.to_s {
            Some(t) => format!("{}–{} s", r.from_s, t),
            None => format!("{} s–end", r.from_s),
        };
        format!("{} {} ({window})", r.kind.name(), r.signal.name())
    });
    Ok(CriterionSpec {
        name,
        kind: r.kind,
        quantity: r.signal,
        from_s: r.from_s,
        to_s: r.to_s,
        about: r.about,
        max: r.max,
        line: line_of(cx.text, span.start),
    })
}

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
        assert_eq!(s.criteria.len(), 1);
        assert_eq!(s.criteria[0].line, 37);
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
        assert_eq!(e.line, 34, "{e}");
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
        assert_eq!(e.line, 28, "{e}");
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
    fn overlapping_segments_are_refused() {
        let e = err(&GOOD
            .replace("at_s = 3", "at_s = 1.5")
            .replace("ps_dps", "alpha_deg"));
        assert_eq!(e.field, "segment[1].at_s", "{e}");
        assert!(e.message.contains("before"), "{e}");
    }

    #[test]
    fn syntax_errors_have_a_line() {
        let e = err("name = \"x\"\nairframe = gam\n");
        assert_eq!(e.line, 2, "{e}");
    }
}
