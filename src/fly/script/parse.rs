//! The script's TOML text → a validated [`Script`]: the raw serde types,
//! each field's checks and the pass criteria. Segments become the timeline
//! in `build.rs`.

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

use super::build::build_timeline;
use super::locate::{line_of, toml_error, Ctx};
use super::{
    About, CriterionKind, CriterionSpec, Expect, FaultSpecToml, GustSpecToml, NoiseSpec, PlantSpec,
    Quantity, Script, ScriptError, TrimSpec, TurbulenceSpecToml, DEFAULT_SETPOINT_RATE_HZ,
};
use crate::fly::timeline::Signal;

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
    turbulence: Option<Spanned<TurbulenceSpecToml>>,
    gust: Option<Spanned<GustSpecToml>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStream {
    stop_s: Option<Spanned<f64>>,
    rate_hz: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSegment {
    pub signal: Signal,
    pub shape: RawShape,
    pub at_s: Option<f64>,
    pub to: Option<f64>,
    pub by: Option<f64>,
    pub duration_s: Option<f64>,
    pub amplitude: Option<f64>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawShape {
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
    after_change: Option<f64>,
    max: f64,
}

/// Parse and validate a script. `file` names it in errors.
///
/// # Errors
/// The first problem found, with its line and field.
pub fn parse(text: &str, file: &str) -> Result<Script, ScriptError> {
    let raw: RawScript = toml::from_str(text).map_err(|e| toml_error(text, file, &e))?;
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
    if let Some(t) = &raw.plant.turbulence {
        let s = t.get_ref().intensity_scale;
        if !(s.is_finite() && s >= 0.0) {
            return Err(cx.at(
                t.span(),
                "plant.turbulence.intensity_scale",
                format!("must be finite and ≥ 0, got {s}"),
            ));
        }
    }
    if let Some(g) = &raw.plant.gust {
        let r = g.get_ref();
        let checks = [
            (
                "start_s",
                r.start_s,
                r.start_s.is_finite() && r.start_s >= 0.0,
                "≥ 0",
            ),
            (
                "length_m",
                r.length_m,
                r.length_m.is_finite() && r.length_m > 0.0,
                "> 0",
            ),
            (
                "magnitude_mps",
                r.magnitude_mps,
                r.magnitude_mps.is_finite(),
                "finite",
            ),
        ];
        for (name, v, ok, what) in checks {
            if !ok {
                return Err(cx.at(
                    g.span(),
                    format!("plant.gust.{name}"),
                    format!("must be {what}, got {v}"),
                ));
            }
        }
    }
    let plant = PlantSpec {
        seed: raw.plant.seed,
        sensor_dynamics: raw.plant.sensor_dynamics,
        computer_delay_s,
        wind_ned_mps: raw.plant.wind_ned_mps,
        noise: raw.plant.noise.map(|n| n.into_inner()),
        fault: raw.plant.fault,
        turbulence: raw.plant.turbulence.map(|t| t.into_inner()),
        gust: raw.plant.gust.map(|g| g.into_inner()),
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
        K::MaxAbs => &[
            Q::Alpha,
            Q::Beta,
            Q::Ps,
            Q::Roll,
            Q::Pitch,
            Q::Airspeed,
            Q::AlphaTrue,
            Q::BetaTrue,
        ],
        K::MaxU => &[Q::P, Q::Q, Q::R],
        K::EstimationError => &[Q::Alpha, Q::Beta, Q::QS, Q::RS],
        K::FailsafeDelay => &[Q::Mode],
        K::DetectionDelay => &[Q::AlphaVane, Q::BetaVane, Q::AirspeedSensor, Q::Gyro],
        K::SurfaceAtLimit => &[Q::Surfaces, Q::Elevator, Q::Aileron, Q::Rudder],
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
    if r.about != About::Zero && !matches!(r.kind, K::MaxAbs) {
        return Err(cx.at(span, f("about"), "only a max_abs criterion takes `about`"));
    }
    let commanded = [Q::Alpha, Q::Beta, Q::AlphaTrue, Q::BetaTrue];
    if r.about == About::Command && !commanded.contains(&r.signal) {
        return Err(cx.at(
            span,
            f("about"),
            "`about = \"command\"` applies to alpha, beta, alpha_true, beta_true",
        ));
    }
    if let Some(c) = r.after_change {
        let vane = matches!(r.signal, Q::AlphaVane | Q::BetaVane);
        if !(r.kind == K::DetectionDelay && vane) {
            return Err(cx.at(
                span,
                f("after_change"),
                "only a detection_delay criterion on a vane takes `after_change`",
            ));
        }
        if !(c.is_finite() && c > 0.0) {
            return Err(cx.at(span, f("after_change"), format!("must be > 0, got {c}")));
        }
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
        after_change: r.after_change,
        max: r.max,
        line: line_of(cx.text, span.start),
    })
}
