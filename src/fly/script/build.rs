//! The script's segments → the [`Timeline`] of references over time
//! (`fly/timeline.rs`): each segment's shape checked against the fields it
//! takes, then placed on its signal's clock.

use toml::Spanned;

use super::locate::Ctx;
use super::parse::{RawSegment, RawShape};
use super::ScriptError;
use crate::fly::timeline::{Segment, Shape, Target, Timeline};

/// The timeline of `raw`'s segments; none may start at or after `duration_s`.
pub(super) fn build_timeline(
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

#[cfg(test)]
mod tests {
    use crate::fly::script::parse;
    use crate::fly::timeline::{Shape, Signal, Target};

    const HEAD: &str =
        "airframe = \"gam\"\nduration_s = 6\n[trim]\nmach = 0.5\naltitude_m = 1000\n";

    fn with_segments(segments: &str) -> String {
        format!("{HEAD}{segments}")
    }

    #[test]
    fn segments_land_on_their_signals_clock() {
        let s = parse(
            &with_segments(
                "[[segment]]\nsignal = \"alpha_deg\"\nshape = \"ramp\"\nat_s = 1\nby = 2\nduration_s = 2\n\
                 [[segment]]\nsignal = \"alpha_deg\"\nshape = \"step\"\nto = 4\n\
                 [[segment]]\nsignal = \"ps_dps\"\nshape = \"hold\"\nduration_s = 0.5\n",
            ),
            "t.toml",
        )
        .expect("parses");
        assert_eq!(
            s.timeline.segments(Signal::Alpha),
            [
                (1.0, Shape::Ramp(Target::By(2.0), 2.0)),
                (3.0, Shape::Step(Target::To(4.0))),
            ]
        );
        assert_eq!(s.timeline.segments(Signal::Ps), [(0.0, Shape::Hold(0.5))]);
        assert!(s.timeline.segments(Signal::Beta).is_empty());
    }

    #[test]
    fn a_segment_after_the_run_or_with_a_field_its_shape_does_not_take_is_refused() {
        let late = parse(
            &with_segments(
                "[[segment]]\nsignal = \"beta_deg\"\nshape = \"step\"\nat_s = 6\nto = 1\n",
            ),
            "t.toml",
        )
        .expect_err("starts when the run ends");
        assert_eq!(
            (late.line, late.field.as_str()),
            (9, "segment[0].at_s"),
            "{late}"
        );
        assert!(late.message.contains("after the run ends"), "{late}");
        let unused = parse(
            &with_segments(
                "[[segment]]\nsignal = \"beta_deg\"\nshape = \"step\"\nto = 1\namplitude = 2\n",
            ),
            "t.toml",
        )
        .expect_err("a step has no amplitude");
        assert_eq!(unused.field, "segment[0].amplitude", "{unused}");
        assert!(
            unused.message.contains("not used by a Step segment"),
            "{unused}"
        );
    }
}
