//! Mode AUTO's clock: the uploaded mission's timeline flown from the moment
//! AUTO is entered (mission time 0), each item reached as its start time
//! passes, the flight over when its last segment has ended. Pure: the
//! vehicle passes the simulated time in.

use crate::fly::timeline::Compiled;
use crate::link::dialect::{apm, Msg};
use crate::link::mission::MissionPlan;

/// A mission being flown.
#[derive(Debug, Clone)]
pub struct AutoFlight {
    references: Compiled,
    item_start_s: Vec<f64>,
    end_s: f64,
    /// simulated time at mission time 0
    origin_s: f64,
    /// items reached so far (the current item is the next one)
    reached: usize,
}

/// One step of AUTO.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoStep {
    /// [α_ref (rad), β_ref (rad), p_s_ref (rad/s)]
    pub references: [f64; 3],
    /// MISSION_ITEM_REACHED / MISSION_CURRENT for the items reached this step
    pub messages: Vec<Msg>,
    /// the last segment has ended
    pub done: bool,
}

impl AutoFlight {
    /// Starts `plan` at `now_s` from `initial` (deg, deg, deg/s: the
    /// references held when AUTO is entered), at item `from_item`'s start
    /// time (0: the mission's start).
    pub fn start(plan: &MissionPlan, initial: [f64; 3], now_s: f64, from_item: u16) -> Self {
        let item = usize::from(from_item).min(plan.item_start_s.len().saturating_sub(1));
        let skip_s = if item == 0 {
            0.0
        } else {
            plan.item_start_s[item]
        };
        Self {
            references: plan.timeline.compile(initial),
            item_start_s: plan.item_start_s.clone(),
            end_s: plan.end_s(),
            origin_s: now_s - skip_s,
            reached: item,
        }
    }

    /// MISSION_CURRENT for the item being flown to.
    pub fn current(&self) -> Msg {
        let total = self.item_start_s.len();
        let state = if self.reached >= total {
            apm::MissionState::MISSION_STATE_COMPLETE
        } else {
            apm::MissionState::MISSION_STATE_ACTIVE
        };
        mission_current(
            self.reached.min(total.saturating_sub(1)) as u16,
            total as u16,
            state,
        )
    }

    /// The references at `now_s` and the items reached by then.
    pub fn step(&mut self, now_s: f64) -> AutoStep {
        let t = now_s - self.origin_s;
        let mut messages = Vec::new();
        while self.item_start_s.get(self.reached).is_some_and(|s| t >= *s) {
            messages.push(Msg::Std(apm::MavMessage::MISSION_ITEM_REACHED(
                apm::MISSION_ITEM_REACHED_DATA {
                    seq: self.reached as u16,
                },
            )));
            self.reached += 1;
            messages.push(self.current());
        }
        AutoStep {
            references: self.references.at(t),
            messages,
            done: t >= self.end_s && self.reached >= self.item_start_s.len(),
        }
    }
}

/// MISSION_CURRENT of item `seq` of `total`.
pub fn mission_current(seq: u16, total: u16, mission_state: apm::MissionState) -> Msg {
    Msg::Std(apm::MavMessage::MISSION_CURRENT(
        apm::MISSION_CURRENT_DATA {
            seq,
            total,
            mission_state,
            ..apm::MISSION_CURRENT_DATA::default()
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fly::timeline::{Segment, Shape, Signal, Target};

    fn plan() -> MissionPlan {
        let mut p = MissionPlan::default();
        for (signal, at, shape) in [
            (Signal::Alpha, 1.0, Shape::Step(Target::To(5.0))),
            (
                Signal::Ps,
                2.0,
                Shape::Doublet {
                    amplitude: 30.0,
                    duration_s: 2.0,
                },
            ),
        ] {
            p.timeline
                .push(Segment {
                    signal,
                    at_s: Some(at),
                    shape,
                })
                .expect("valid");
            p.item_start_s.push(at);
        }
        p
    }

    fn reached(s: &AutoStep) -> Vec<u16> {
        s.messages
            .iter()
            .filter_map(|m| match m {
                Msg::Std(apm::MavMessage::MISSION_ITEM_REACHED(r)) => Some(r.seq),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn items_are_reached_as_their_start_passes_on_the_mission_clock() {
        let entered_s = 10.0;
        let mut a = AutoFlight::start(&plan(), [2.0, 0.0, 0.0], entered_s, 0);
        let s = a.step(entered_s + 0.5);
        assert!(reached(&s).is_empty());
        assert!(
            (s.references[0] - 2f64.to_radians()).abs() < 1e-12,
            "initial α held"
        );
        let s = a.step(entered_s + 1.0);
        assert_eq!(reached(&s), [0]);
        assert!((s.references[0] - 5f64.to_radians()).abs() < 1e-12);
        assert_eq!(reached(&a.step(entered_s + 2.5)), [1]);
        assert!(!a.step(entered_s + 3.9).done);
        let s = a.step(entered_s + 4.0);
        assert!(s.done && reached(&s).is_empty());
        assert_eq!(s.references[2], 0.0, "the doublet is over");
    }

    #[test]
    fn starting_at_an_item_skips_to_its_start_time() {
        let mut a = AutoFlight::start(&plan(), [2.0, 0.0, 0.0], 0.0, 1);
        let s = a.step(0.0);
        assert_eq!(reached(&s), [1]);
        assert!((s.references[0] - 5f64.to_radians()).abs() < 1e-12);
    }
}
