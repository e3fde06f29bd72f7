use mavlink::MessageData;

use super::item::FRAME_MISSION;
use super::*;

/// The ground station the tests speak as (system, component).
const GCS: (u8, u8) = (255, 190);
const OTHER_GCS: (u8, u8) = (254, 1);
const MISSION: MissionType = MissionType::MAV_MISSION_TYPE_MISSION;

/// A p_s doublet at 1 s, an α smooth step at 3.5 s, a p_s doublet at 5.5 s
/// (the roll-doublet maneuver).
fn maneuver() -> Vec<MissionItem> {
    let seg = |seq: u16, p: [f32; 4], z: f32| MissionItem {
        seq,
        command: SEGMENT_COMMAND,
        frame: FRAME_MISSION,
        current: 0,
        autocontinue: 1,
        params: p,
        x: 0,
        y: 0,
        z,
    };
    vec![
        seg(0, [2.0, 3.0, 1.0, 60.0], 2.0),
        seg(1, [0.0, 2.0, 3.5, 8.0], 1.0),
        seg(2, [2.0, 3.0, 5.5, 60.0], 2.0),
    ]
}

fn count(n: u16, mission_type: MissionType) -> Msg {
    Msg::Std(apm::MavMessage::MISSION_COUNT(apm::MISSION_COUNT_DATA {
        count: n,
        target_system: 1,
        target_component: 1,
        mission_type,
        opaque_id: 0,
    }))
}

fn item_msg(it: &MissionItem) -> Msg {
    it.to_msg((1, 1))
}

fn replies(out: &[MissionOut]) -> Vec<&apm::MavMessage> {
    out.iter()
        .filter_map(|o| match o {
            MissionOut::Reply(Msg::Std(m)) => Some(m),
            _ => None,
        })
        .collect()
}

fn the_ack(out: &[MissionOut]) -> apm::MISSION_ACK_DATA {
    replies(out)
        .into_iter()
        .find_map(|m| match m {
            apm::MavMessage::MISSION_ACK(a) => Some(a.clone()),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no MISSION_ACK in {out:?}"))
}

fn requested(out: &[MissionOut]) -> Option<u16> {
    replies(out).into_iter().find_map(|m| match m {
        apm::MavMessage::MISSION_REQUEST_INT(r) => {
            assert_eq!((r.target_system, r.target_component), GCS);
            Some(r.seq)
        }
        _ => None,
    })
}

/// Uploads `items` as the protocol asks, answering each request; returns
/// the last steps (the ACK and the plan).
fn upload(s: &mut MissionServer, items: &[MissionItem], now: Instant) -> Vec<MissionOut> {
    let mut out = s
        .handle(&count(items.len() as u16, MISSION), GCS, now)
        .expect("a mission message");
    while let Some(seq) = requested(&out) {
        out = s
            .handle(&item_msg(&items[usize::from(seq)]), GCS, now)
            .expect("a mission message");
    }
    out
}

/// Downloads the mission as a ground station does.
fn download(s: &mut MissionServer, now: Instant) -> Vec<MissionItem> {
    let list = Msg::Std(apm::MavMessage::MISSION_REQUEST_LIST(
        apm::MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MISSION,
        },
    ));
    let out = s.handle(&list, GCS, now).expect("a mission message");
    let [apm::MavMessage::MISSION_COUNT(c)] = replies(&out)[..] else {
        panic!("one MISSION_COUNT expected, got {out:?}")
    };
    assert_eq!((c.target_system, c.target_component), GCS);
    assert_eq!(c.opaque_id, s.opaque_id());
    (0..c.count)
        .map(|seq| {
            let req = Msg::Std(apm::MavMessage::MISSION_REQUEST_INT(
                apm::MISSION_REQUEST_INT_DATA {
                    seq,
                    target_system: 1,
                    target_component: 1,
                    mission_type: MISSION,
                },
            ));
            let out = s.handle(&req, GCS, now).expect("a mission message");
            let [MissionOut::Reply(m)] = out.as_slice() else {
                panic!("one item expected, got {out:?}")
            };
            let r = ReceivedItem::from_msg(m).expect("a MISSION_ITEM_INT");
            assert_eq!((r.target_system, r.target_component), GCS);
            r.item
        })
        .collect()
}

#[test]
fn an_uploaded_mission_is_acked_handed_on_and_read_back_identical() {
    let mut s = MissionServer::default();
    let now = Instant::now();
    let out = upload(&mut s, &maneuver(), now);
    let a = the_ack(&out);
    assert_eq!(a.mavtype, Result_::MAV_MISSION_ACCEPTED);
    assert_eq!((a.target_system, a.target_component), GCS);
    assert_ne!(a.opaque_id, 0);
    let plan = out
        .iter()
        .find_map(|o| match o {
            MissionOut::Plan(p) => Some(p.clone()),
            _ => None,
        })
        .expect("the plan for the control loop");
    assert_eq!(plan.item_start_s, [1.0, 3.5, 5.5]);
    assert_eq!(plan.end_s(), 7.5);
    assert_eq!(download(&mut s, now), maneuver());
}

#[test]
fn a_legacy_request_is_answered_with_mission_item_int() {
    let mut s = MissionServer::default();
    let now = Instant::now();
    upload(&mut s, &maneuver(), now);
    #[allow(deprecated)]
    let req = Msg::Std(apm::MavMessage::MISSION_REQUEST(
        apm::MISSION_REQUEST_DATA {
            seq: 1,
            target_system: 1,
            target_component: 1,
            mission_type: MISSION,
        },
    ));
    let out = s.handle(&req, GCS, now).expect("a mission message");
    let [MissionOut::Reply(m)] = out.as_slice() else {
        panic!("one item expected, got {out:?}")
    };
    assert_eq!(m.message_id(), apm::MISSION_ITEM_INT_DATA::ID);
    assert_eq!(
        ReceivedItem::from_msg(m).map(|r| r.item),
        Some(maneuver()[1])
    );
}

#[test]
fn bad_missions_are_refused_with_their_code_and_the_previous_mission_kept() {
    let mut s = MissionServer::default();
    let now = Instant::now();
    upload(&mut s, &maneuver(), now);
    let id = s.opaque_id();
    let with = |i: usize, f: &dyn Fn(&mut MissionItem)| {
        let mut m = maneuver();
        f(&mut m[i]);
        m
    };
    let cases: Vec<(Vec<MissionItem>, Result_)> = vec![
        (
            with(1, &|it| {
                it.command = apm::MavCmd::MAV_CMD_NAV_WAYPOINT as u16
            }),
            Result_::MAV_MISSION_UNSUPPORTED,
        ),
        (
            with(1, &|it| it.params[3] = f32::NAN),
            Result_::MAV_MISSION_INVALID_PARAM4,
        ),
        (
            with(0, &|it| it.params[0] = f32::NAN),
            Result_::MAV_MISSION_INVALID_PARAM1,
        ),
        // the first doublet lasts into the second
        (
            with(0, &|it| it.z = 5.0),
            Result_::MAV_MISSION_INVALID_PARAM3,
        ),
        // the last item starts before the one before it
        (
            with(2, &|it| it.params[2] = 3.0),
            Result_::MAV_MISSION_INVALID_PARAM3,
        ),
        (
            with(2, &|it| it.z = f32::NAN),
            Result_::MAV_MISSION_INVALID_PARAM7,
        ),
    ];
    for (items, code) in cases {
        let out = upload(&mut s, &items, now);
        assert_eq!(the_ack(&out).mavtype, code, "{items:?}");
        assert!(
            !out.iter().any(|o| matches!(o, MissionOut::Plan(_))),
            "no new plan"
        );
        assert_eq!(s.opaque_id(), id);
        assert_eq!(download(&mut s, now), maneuver(), "previous mission kept");
    }
    // too many items: refused at the count
    let out = s
        .handle(&count(MAX_SEGMENTS + 1, MISSION), GCS, now)
        .expect("a mission message");
    assert_eq!(the_ack(&out).mavtype, Result_::MAV_MISSION_NO_SPACE);
    assert_eq!(requested(&out), None);
    assert_eq!(download(&mut s, now), maneuver());
}

#[test]
fn an_item_out_of_sequence_ends_the_upload_and_a_copy_is_ignored() {
    let mut s = MissionServer::default();
    let now = Instant::now();
    upload(&mut s, &maneuver(), now);
    let items = maneuver();
    let out = s.handle(&count(3, MISSION), GCS, now).expect("handled");
    assert_eq!(requested(&out), Some(0));
    let out = s.handle(&item_msg(&items[0]), GCS, now).expect("handled");
    assert_eq!(requested(&out), Some(1));
    // item 0 again: a copy, ignored
    assert!(s
        .handle(&item_msg(&items[0]), GCS, now)
        .expect("handled")
        .is_empty());
    // item 2 before 1: the upload ends
    let out = s.handle(&item_msg(&items[2]), GCS, now).expect("handled");
    assert_eq!(the_ack(&out).mavtype, Result_::MAV_MISSION_INVALID_SEQUENCE);
    let out = s.handle(&item_msg(&items[1]), GCS, now).expect("handled");
    assert_eq!(the_ack(&out).mavtype, Result_::MAV_MISSION_INVALID_SEQUENCE);
    assert_eq!(download(&mut s, now), maneuver());
}

#[test]
fn an_interrupted_upload_is_re_requested_then_cancelled_keeping_the_mission() {
    let mut s = MissionServer::default();
    let t0 = Instant::now();
    upload(&mut s, &maneuver(), t0);
    let mut new = maneuver();
    new[0].params[3] = 30.0;
    s.handle(&count(3, MISSION), GCS, t0).expect("handled");
    let out = s.handle(&item_msg(&new[0]), GCS, t0).expect("handled");
    assert_eq!(requested(&out), Some(1));
    // the ground station goes quiet
    assert!(s.tick(t0 + ITEM_TIMEOUT / 2).is_empty(), "not yet overdue");
    let mut t = t0;
    for _ in 0..ITEM_RETRIES {
        t += ITEM_TIMEOUT;
        assert_eq!(requested(&s.tick(t)), Some(1), "asked again");
    }
    t += ITEM_TIMEOUT;
    let out = s.tick(t);
    assert_eq!(
        the_ack(&out).mavtype,
        Result_::MAV_MISSION_OPERATION_CANCELLED
    );
    assert!(s.tick(t + ITEM_TIMEOUT).is_empty(), "no upload any more");
    assert_eq!(download(&mut s, t), maneuver(), "previous mission kept");
}

#[test]
fn a_second_ground_station_cannot_upload_over_the_first() {
    let mut s = MissionServer::default();
    let now = Instant::now();
    s.handle(&count(3, MISSION), GCS, now).expect("handled");
    let out = s
        .handle(&count(1, MISSION), OTHER_GCS, now)
        .expect("handled");
    let a = the_ack(&out);
    assert_eq!(a.mavtype, Result_::MAV_MISSION_DENIED);
    assert_eq!((a.target_system, a.target_component), OTHER_GCS);
    // the first one's upload goes on
    let out = s
        .handle(&item_msg(&maneuver()[0]), GCS, now)
        .expect("handled");
    assert_eq!(requested(&out), Some(1));
}

#[test]
fn fence_and_rally_are_empty_and_refuse_points() {
    let mut s = MissionServer::default();
    let now = Instant::now();
    for t in [
        MissionType::MAV_MISSION_TYPE_FENCE,
        MissionType::MAV_MISSION_TYPE_RALLY,
    ] {
        let list = Msg::Std(apm::MavMessage::MISSION_REQUEST_LIST(
            apm::MISSION_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: t,
            },
        ));
        let out = s.handle(&list, GCS, now).expect("handled");
        let [apm::MavMessage::MISSION_COUNT(c)] = replies(&out)[..] else {
            panic!("a MISSION_COUNT expected, got {out:?}")
        };
        assert_eq!((c.count, c.mission_type), (0, t));
        let out = s.handle(&count(2, t), GCS, now).expect("handled");
        assert_eq!(
            (the_ack(&out).mavtype, the_ack(&out).mission_type),
            (Result_::MAV_MISSION_UNSUPPORTED, t)
        );
        let out = s.handle(&count(0, t), GCS, now).expect("handled");
        assert_eq!(the_ack(&out).mavtype, Result_::MAV_MISSION_ACCEPTED);
    }
}

#[test]
#[allow(deprecated)] // MISSION_SET_CURRENT: still what MAVProxy sends
fn clear_all_empties_the_mission_and_set_current_checks_the_item() {
    let mut s = MissionServer::default();
    let now = Instant::now();
    upload(&mut s, &maneuver(), now);
    let set = |seq| {
        Msg::Std(apm::MavMessage::MISSION_SET_CURRENT(
            apm::MISSION_SET_CURRENT_DATA {
                seq,
                target_system: 1,
                target_component: 1,
            },
        ))
    };
    assert_eq!(
        s.handle(&set(2), GCS, now).expect("handled"),
        [MissionOut::SetCurrent(2)]
    );
    assert!(s
        .handle(&set(3), GCS, now)
        .expect("handled")
        .iter()
        .all(|o| matches!(
            o,
            MissionOut::Reply(Msg::Std(apm::MavMessage::STATUSTEXT(_)))
        )));
    let clear = Msg::Std(apm::MavMessage::MISSION_CLEAR_ALL(
        apm::MISSION_CLEAR_ALL_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MissionType::MAV_MISSION_TYPE_ALL,
        },
    ));
    let out = s.handle(&clear, GCS, now).expect("handled");
    assert_eq!(the_ack(&out).mavtype, Result_::MAV_MISSION_ACCEPTED);
    assert!(out.contains(&MissionOut::Plan(MissionPlan::default())));
    assert!(download(&mut s, now).is_empty());
    assert_eq!(s.opaque_id(), 0);
}

#[test]
fn messages_for_another_vehicle_are_not_ours() {
    let mut s = MissionServer::default();
    let mut c = count(3, MISSION);
    if let Msg::Std(apm::MavMessage::MISSION_COUNT(d)) = &mut c {
        d.target_system = 7;
    }
    assert!(s.handle(&c, GCS, Instant::now()).is_none());
    let foreign = maneuver()[0].to_msg((7, 1));
    assert!(s.handle(&foreign, GCS, Instant::now()).is_none());
}
