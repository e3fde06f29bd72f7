//! BACKSTEP_CMD_SEGMENT (src/link/backstep.xml): one timeline segment as a
//! mission item, and a mission as the [`Timeline`] the maneuver scripts
//! build (`fly/timeline.rs`), both ways.
//!
//! Item fields: param1 signal (0 α, 1 β, 2 p_s), param2 shape (0 step,
//! 1 ramp, 2 smooth step, 3 doublet, 4 hold), param3 start (s from the
//! mission start), param4 target or amplitude (deg, deg/s), x (param5) 1 when
//! param4 is a change (`by`) rather than an absolute target (`to`), z
//! (param7) duration (s).

use crate::fly::timeline::{Segment, Shape, Signal, Target, Timeline};
use crate::link::dialect::{apm, backstep};

use super::item::{MissionItem, FRAME_MISSION};

/// The command id of a segment item.
pub const SEGMENT_COMMAND: u16 = backstep::MavCmd::BACKSTEP_CMD_SEGMENT as u16;

/// The most segments a mission holds.
pub const MAX_SEGMENTS: u16 = 64;

/// The longest mission (s): start times and ends beyond it are refused.
pub const MAX_MISSION_S: f64 = 3600.0;

/// |target| and |amplitude| bounds, per signal (deg, deg, deg/s): angles
/// beyond a quarter turn and roll rates beyond two turns a second are no
/// inner-loop reference. The vehicle clamps to ALPHA_MAX etc. as it does
/// for GCS setpoints.
const VALUE_BOUND: [f64; 3] = [90.0, 90.0, 720.0];

/// A mission ready to fly: its timeline and each item's start time (by seq).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MissionPlan {
    pub timeline: Timeline,
    /// The start time of item `seq` (s from the mission start); sorted.
    pub item_start_s: Vec<f64>,
}

impl MissionPlan {
    /// When the last segment ends (s from the mission start).
    pub fn end_s(&self) -> f64 {
        Signal::ALL
            .iter()
            .flat_map(|s| self.timeline.segments(*s))
            .map(|(t, shape)| t + shape.duration_s())
            .fold(0.0, f64::max)
    }

    pub fn is_empty(&self) -> bool {
        self.item_start_s.is_empty()
    }
}

/// Why an item was refused: the MISSION_ACK code and the reason in words.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub result: apm::MavMissionResult,
    pub reason: String,
}

fn refuse(result: apm::MavMissionResult, reason: impl Into<String>) -> Refusal {
    Refusal {
        result,
        reason: reason.into(),
    }
}

fn whole(v: f32, max: u8) -> Option<u8> {
    (v.is_finite() && v.fract() == 0.0 && (0.0..=f32::from(max)).contains(&v)).then_some(v as u8)
}

/// The segment item `it` describes.
///
/// # Errors
/// A command other than BACKSTEP_CMD_SEGMENT (UNSUPPORTED), a frame other
/// than MAV_FRAME_MISSION (UNSUPPORTED_FRAME), a parameter out of its range
/// or not finite (INVALID_PARAMn).
pub fn segment_of(it: &MissionItem) -> Result<Segment, Refusal> {
    use apm::MavMissionResult as R;
    if it.command != SEGMENT_COMMAND {
        return Err(refuse(
            R::MAV_MISSION_UNSUPPORTED,
            format!("command {} is not BACKSTEP_CMD_SEGMENT", it.command),
        ));
    }
    if it.frame != FRAME_MISSION {
        return Err(refuse(
            R::MAV_MISSION_UNSUPPORTED_FRAME,
            format!("frame {} is not MAV_FRAME_MISSION", it.frame),
        ));
    }
    let [p1, p2, p3, p4] = it.params.map(f64::from);
    let signal = match whole(it.params[0], 2) {
        Some(0) => Signal::Alpha,
        Some(1) => Signal::Beta,
        Some(_) => Signal::Ps,
        None => {
            return Err(refuse(
                R::MAV_MISSION_INVALID_PARAM1,
                format!("signal {p1} is not 0, 1 or 2"),
            ))
        }
    };
    let Some(shape_id) = whole(it.params[1], 4) else {
        return Err(refuse(
            R::MAV_MISSION_INVALID_PARAM2,
            format!("shape {p2} is not 0..4"),
        ));
    };
    if !(p3.is_finite() && (0.0..MAX_MISSION_S).contains(&p3)) {
        return Err(refuse(
            R::MAV_MISSION_INVALID_PARAM3,
            format!("start {p3} s is not in 0..{MAX_MISSION_S} s"),
        ));
    }
    let relative = match it.x {
        0 => false,
        1 => true,
        x => {
            return Err(refuse(
                R::MAV_MISSION_INVALID_PARAM5_X,
                format!("relative flag {x} is not 0 or 1"),
            ))
        }
    };
    let bound = VALUE_BOUND[signal.index()];
    let value = || {
        if p4.is_finite() && p4.abs() <= bound {
            Ok(p4)
        } else {
            Err(refuse(
                R::MAV_MISSION_INVALID_PARAM4,
                format!("value {p4} is not within ±{bound}"),
            ))
        }
    };
    let target = || {
        value().map(|v| {
            if relative {
                Target::By(v)
            } else {
                Target::To(v)
            }
        })
    };
    let duration = f64::from(it.z);
    let timed = || {
        if duration.is_finite() && duration > 0.0 && p3 + duration <= MAX_MISSION_S {
            Ok(duration)
        } else {
            Err(refuse(
                R::MAV_MISSION_INVALID_PARAM7,
                format!("duration {duration} s must be > 0 and end by {MAX_MISSION_S} s"),
            ))
        }
    };
    let absolute_only = || {
        if relative {
            Err(refuse(
                R::MAV_MISSION_INVALID_PARAM5_X,
                "a doublet or hold has no relative flag",
            ))
        } else {
            Ok(())
        }
    };
    let shape = match shape_id {
        0 => {
            if duration != 0.0 && !duration.is_nan() {
                return Err(refuse(
                    R::MAV_MISSION_INVALID_PARAM7,
                    format!("a step has no duration, got {duration} s"),
                ));
            }
            Shape::Step(target()?)
        }
        1 => Shape::Ramp(target()?, timed()?),
        2 => Shape::SmoothStep(target()?, timed()?),
        3 => {
            absolute_only()?;
            Shape::Doublet {
                amplitude: value()?,
                duration_s: timed()?,
            }
        }
        _ => {
            absolute_only()?;
            if !(p4 == 0.0 || p4.is_nan()) {
                return Err(refuse(
                    R::MAV_MISSION_INVALID_PARAM4,
                    format!("a hold takes no value, got {p4}"),
                ));
            }
            Shape::Hold(timed()?)
        }
    };
    Ok(Segment {
        signal,
        at_s: Some(p3),
        shape,
    })
}

/// Builds a mission plan item by item, checking each as it arrives.
#[derive(Debug, Clone, Default)]
pub struct PlanBuilder {
    plan: MissionPlan,
}

impl PlanBuilder {
    /// Adds the next item.
    ///
    /// # Errors
    /// As [`segment_of`]; a start before the previous item's or an overlap
    /// with the previous segment on its signal (INVALID_PARAM3).
    pub fn push(&mut self, it: &MissionItem) -> Result<(), Refusal> {
        let seg = segment_of(it)?;
        let start = seg.at_s.unwrap_or(0.0);
        if let Some(prev) = self.plan.item_start_s.last() {
            if start < *prev {
                return Err(refuse(
                    apm::MavMissionResult::MAV_MISSION_INVALID_PARAM3,
                    format!("starts at {start} s, before item {} ({prev} s)", it.seq - 1),
                ));
            }
        }
        self.plan
            .timeline
            .push(seg)
            .map_err(|e| refuse(apm::MavMissionResult::MAV_MISSION_INVALID_PARAM3, e))?;
        self.plan.item_start_s.push(start);
        Ok(())
    }

    pub fn finish(self) -> MissionPlan {
        self.plan
    }
}

/// The plan of `items`, in order.
///
/// # Errors
/// The first refused item's seq and why.
pub fn plan_of(items: &[MissionItem]) -> Result<MissionPlan, (u16, Refusal)> {
    let mut b = PlanBuilder::default();
    for it in items {
        b.push(it).map_err(|r| (it.seq, r))?;
    }
    Ok(b.finish())
}

/// The mission items of `timeline`: one per segment, ordered by start time
/// (segments starting together in signal order α, β, p_s).
pub fn items_of(timeline: &Timeline) -> Vec<MissionItem> {
    let mut segs: Vec<(f64, Signal, Shape)> = Signal::ALL
        .iter()
        .flat_map(|s| timeline.segments(*s).iter().map(|(t, sh)| (*t, *s, *sh)))
        .collect();
    segs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.index().cmp(&b.1.index())));
    segs.iter()
        .enumerate()
        .map(|(seq, (start_s, signal, shape))| {
            let (shape_id, value, relative, duration) = match *shape {
                Shape::Step(t) => (0.0, target_value(t), relative_of(t), 0.0),
                Shape::Ramp(t, d) => (1.0, target_value(t), relative_of(t), d),
                Shape::SmoothStep(t, d) => (2.0, target_value(t), relative_of(t), d),
                Shape::Doublet {
                    amplitude,
                    duration_s,
                } => (3.0, amplitude, 0, duration_s),
                Shape::Hold(d) => (4.0, 0.0, 0, d),
            };
            MissionItem {
                seq: seq as u16,
                command: SEGMENT_COMMAND,
                frame: FRAME_MISSION,
                current: u8::from(seq == 0),
                autocontinue: 1,
                params: [
                    signal.index() as f32,
                    shape_id,
                    *start_s as f32,
                    value as f32,
                ],
                x: relative,
                y: 0,
                z: duration as f32,
            }
        })
        .collect()
}

fn target_value(t: Target) -> f64 {
    match t {
        Target::To(v) | Target::By(v) => v,
    }
}

fn relative_of(t: Target) -> i32 {
    i32::from(matches!(t, Target::By(_)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use apm::MavMissionResult as R;

    /// signal, shape, start, value, relative, duration
    fn seg(p: [f32; 4], x: i32, z: f32) -> MissionItem {
        MissionItem {
            seq: 0,
            command: SEGMENT_COMMAND,
            frame: FRAME_MISSION,
            current: 0,
            autocontinue: 1,
            params: p,
            x,
            y: 0,
            z,
        }
    }

    fn timeline(segs: &[Segment]) -> Timeline {
        let mut t = Timeline::default();
        for s in segs {
            t.push(*s).expect("valid");
        }
        t
    }

    #[test]
    fn a_timeline_becomes_items_and_back_unchanged() {
        let t = timeline(&[
            Segment {
                signal: Signal::Ps,
                at_s: Some(1.0),
                shape: Shape::Doublet {
                    amplitude: 60.0,
                    duration_s: 2.0,
                },
            },
            Segment {
                signal: Signal::Alpha,
                at_s: Some(0.5),
                shape: Shape::Ramp(Target::By(2.0), 1.5),
            },
            Segment {
                signal: Signal::Alpha,
                at_s: None,
                shape: Shape::Step(Target::To(4.0)),
            },
            Segment {
                signal: Signal::Beta,
                at_s: Some(3.0),
                shape: Shape::SmoothStep(Target::To(-2.0), 1.0),
            },
            Segment {
                signal: Signal::Beta,
                at_s: None,
                shape: Shape::Hold(0.5),
            },
        ]);
        let items = items_of(&t);
        let starts: Vec<f32> = items.iter().map(|i| i.params[2]).collect();
        assert_eq!(starts, [0.5, 1.0, 2.0, 3.0, 4.0], "ordered by start");
        assert_eq!(
            items.iter().map(|i| i.seq).collect::<Vec<_>>(),
            [0, 1, 2, 3, 4]
        );
        let plan = plan_of(&items).expect("valid");
        assert_eq!(plan.timeline, t);
        assert_eq!(plan.item_start_s, [0.5, 1.0, 2.0, 3.0, 4.0]);
        assert_eq!(plan.end_s(), 4.5);
    }

    #[test]
    fn each_bad_field_is_refused_with_its_own_code() {
        let good = seg([0.0, 1.0, 1.0, 5.0], 0, 2.0);
        assert!(segment_of(&good).is_ok());
        let cases = [
            (
                MissionItem {
                    command: apm::MavCmd::MAV_CMD_NAV_WAYPOINT as u16,
                    ..good
                },
                R::MAV_MISSION_UNSUPPORTED,
            ),
            (
                MissionItem { frame: 0, ..good },
                R::MAV_MISSION_UNSUPPORTED_FRAME,
            ),
            (
                seg([3.0, 1.0, 1.0, 5.0], 0, 2.0),
                R::MAV_MISSION_INVALID_PARAM1,
            ),
            (
                seg([0.5, 1.0, 1.0, 5.0], 0, 2.0),
                R::MAV_MISSION_INVALID_PARAM1,
            ),
            (
                seg([0.0, 5.0, 1.0, 5.0], 0, 2.0),
                R::MAV_MISSION_INVALID_PARAM2,
            ),
            (
                seg([0.0, 1.0, f32::NAN, 5.0], 0, 2.0),
                R::MAV_MISSION_INVALID_PARAM3,
            ),
            (
                seg([0.0, 1.0, -1.0, 5.0], 0, 2.0),
                R::MAV_MISSION_INVALID_PARAM3,
            ),
            (
                seg([0.0, 1.0, 1.0, f32::NAN], 0, 2.0),
                R::MAV_MISSION_INVALID_PARAM4,
            ),
            (
                seg([0.0, 1.0, 1.0, 95.0], 0, 2.0),
                R::MAV_MISSION_INVALID_PARAM4,
            ),
            (
                seg([0.0, 1.0, 1.0, 5.0], 2, 2.0),
                R::MAV_MISSION_INVALID_PARAM5_X,
            ),
            (
                seg([0.0, 3.0, 1.0, 5.0], 1, 2.0),
                R::MAV_MISSION_INVALID_PARAM5_X,
            ),
            (
                seg([0.0, 1.0, 1.0, 5.0], 0, 0.0),
                R::MAV_MISSION_INVALID_PARAM7,
            ),
            (
                seg([0.0, 1.0, 1.0, 5.0], 0, f32::INFINITY),
                R::MAV_MISSION_INVALID_PARAM7,
            ),
            (
                seg([0.0, 0.0, 1.0, 5.0], 0, 1.0),
                R::MAV_MISSION_INVALID_PARAM7,
            ),
        ];
        for (it, code) in cases {
            let r = segment_of(&it).expect_err("refused");
            assert_eq!(r.result, code, "{it:?}: {}", r.reason);
        }
        // a hold's unused value may be NaN, as MAVLink's "unused" convention has it
        assert!(segment_of(&seg([2.0, 4.0, 1.0, f32::NAN], 0, 1.0)).is_ok());
    }

    #[test]
    fn overlaps_and_out_of_order_starts_are_invalid_param3() {
        let first = seg([2.0, 3.0, 1.0, 60.0], 0, 2.0);
        let overlap = MissionItem {
            seq: 1,
            ..seg([2.0, 0.0, 2.0, 5.0], 0, 0.0)
        };
        let (seq, r) = plan_of(&[first, overlap]).expect_err("overlaps");
        assert_eq!((seq, r.result), (1, R::MAV_MISSION_INVALID_PARAM3));
        // another signal may run at the same time, but not start earlier
        let alpha_later = MissionItem {
            seq: 1,
            ..seg([0.0, 0.0, 2.0, 5.0], 0, 0.0)
        };
        assert!(plan_of(&[first, alpha_later]).is_ok());
        let alpha_earlier = MissionItem {
            seq: 1,
            ..seg([0.0, 0.0, 0.5, 5.0], 0, 0.0)
        };
        let (seq, r) = plan_of(&[first, alpha_earlier]).expect_err("out of order");
        assert_eq!((seq, r.result), (1, R::MAV_MISSION_INVALID_PARAM3));
    }
}
