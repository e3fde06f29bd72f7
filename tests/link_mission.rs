//! A maneuver uploaded as a mission and flown in AUTO, against an
//! in-process `sitl` on free ports: the whole path from the ground
//! station's MISSION_COUNT to MISSION_ITEM_REACHED and the return to AERO.

mod link_support;

use std::time::Duration;

use backstep::fly::timeline::{Segment, Shape, Signal, Target, Timeline};
use backstep::link::dialect::{apm, char_array_str, Msg};
use backstep::link::mission::{items_of, MissionItem};
use link_support::*;

const WAIT: Duration = Duration::from_secs(10);
/// How close α_ref comes to the mission's step target (deg): the
/// reference prefilter's settling at the end of a 1.5 s hold.
const REF_TOL_DEG: f32 = 0.2;

/// α to 5° at 0.5 s, a ±20°/s roll doublet at 1 s over 1 s: over at 2 s.
fn maneuver() -> Vec<MissionItem> {
    let mut t = Timeline::default();
    for (signal, at_s, shape) in [
        (Signal::Alpha, 0.5, Shape::Step(Target::To(5.0))),
        (
            Signal::Ps,
            1.0,
            Shape::Doublet {
                amplitude: 20.0,
                duration_s: 1.0,
            },
        ),
    ] {
        t.push(Segment {
            signal,
            at_s: Some(at_s),
            shape,
        })
        .expect("valid");
    }
    items_of(&t)
}

fn mission_count(n: u16) -> Msg {
    Msg::Std(apm::MavMessage::MISSION_COUNT(apm::MISSION_COUNT_DATA {
        count: n,
        target_system: 1,
        target_component: 1,
        mission_type: apm::MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }))
}

fn upload(gcs: &mut Gcs, items: &[MissionItem]) -> apm::MavMissionResult {
    gcs.send(mission_count(items.len() as u16));
    loop {
        let next = gcs.wait_for(WAIT, |r| match &r.msg {
            Msg::Std(apm::MavMessage::MISSION_REQUEST_INT(q)) => Some(Ok(q.seq)),
            Msg::Std(apm::MavMessage::MISSION_ACK(a)) => Some(Err(a.mavtype)),
            _ => None,
        });
        match next.expect("a request or an ACK") {
            Ok(seq) => gcs.send(items[usize::from(seq)].to_msg((1, 1))),
            Err(result) => return result,
        }
    }
}

fn set_mode(gcs: &mut Gcs, mode: u32) -> Option<apm::MavResult> {
    gcs.send(command(
        apm::MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    gcs.wait_for(WAIT, |r| match &r.msg {
        Msg::Std(apm::MavMessage::COMMAND_ACK(a))
            if a.command == apm::MavCmd::MAV_CMD_DO_SET_MODE =>
        {
            Some(a.result)
        }
        _ => None,
    })
}

#[test]
fn a_mission_flown_in_auto_reaches_each_item_then_holds_in_aero() {
    let dir = temp_dir("auto");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(2.0), None);
    assert_eq!(
        set_mode(&mut gcs, 3),
        Some(apm::MavResult::MAV_RESULT_DENIED),
        "no mission yet"
    );
    let items = maneuver();
    assert_eq!(
        upload(&mut gcs, &items),
        apm::MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_eq!(
        set_mode(&mut gcs, 3),
        Some(apm::MavResult::MAV_RESULT_ACCEPTED)
    );

    let mut reached = Vec::new();
    let mut modes = Vec::new();
    let mut alpha_ref_at_end_deg = None;
    let mut complete = false;
    let back_in_aero = gcs.wait_for(WAIT, |r| {
        match &r.msg {
            Msg::Std(apm::MavMessage::MISSION_ITEM_REACHED(m)) => reached.push(m.seq),
            Msg::Std(apm::MavMessage::STATUSTEXT(s)) => {
                complete |= char_array_str(&s.text).is_some_and(|t| t.contains("mission complete"));
            }
            Msg::Std(apm::MavMessage::HEARTBEAT(h)) if r.header.system_id == 1 => {
                modes.push(h.custom_mode);
                if h.custom_mode == 1 && modes.contains(&3) {
                    return Some(());
                }
            }
            Msg::Bs(backstep::link::dialect::backstep::MavMessage::BACKSTEP_CONTROLLER_STATE(
                c,
            )) => alpha_ref_at_end_deg = Some(c.alpha_ref.to_degrees()),
            _ => {}
        }
        None
    });
    assert!(back_in_aero.is_some(), "AUTO then AERO: {modes:?}");
    assert_eq!(reached, [0, 1], "every item reached once, in order");
    assert!(complete, "a STATUSTEXT says the mission is complete");
    // AERO holds the last references: no stream expected, no failsafe
    let mut later = Vec::new();
    let mut states = Vec::new();
    gcs.collect_for(Duration::from_millis(1500), |r| match &r.msg {
        Msg::Std(apm::MavMessage::HEARTBEAT(h)) => later.push(h.custom_mode),
        Msg::Std(apm::MavMessage::MISSION_CURRENT(m)) => states.push((m.seq, m.mission_state)),
        _ => {}
    });
    assert!(
        !later.is_empty() && later.iter().all(|m| *m == 1),
        "{later:?}"
    );
    // the flown mission reads as complete at its last item (MISSION_CURRENT, 1 Hz)
    assert!(
        !states.is_empty()
            && states
                .iter()
                .all(|s| *s == (1, apm::MissionState::MISSION_STATE_COMPLETE)),
        "{states:?}"
    );
    let a = alpha_ref_at_end_deg.expect("controller state telemetry");
    assert!(
        (a - 5.0).abs() < REF_TOL_DEG,
        "α_ref {a}° held at the step's 5°"
    );
}
