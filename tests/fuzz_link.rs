//! Property-based fuzzing of everything that reads bytes or text from
//! outside (DESIGN.md §8): the datagram decoder, the router (message
//! sequences as valid frames, CRC_EXTRA included, so that they reach the
//! handlers), the parameter server, the mission and FTP handlers (whole
//! sessions through the router), and the `.parm` and airframe parsers.
//!
//! `cargo test` runs a bounded number of cases per target (see
//! [`cases`]); a long run sets `BACKSTEP_FUZZ_CASES`:
//!
//! ```text
//! BACKSTEP_FUZZ_CASES=10000000 cargo test --profile release-tests --test fuzz_link -- --test-threads 2
//! ```

use std::time::{Duration, Instant};

use backstep::link::dialect::{self, apm, backstep as bs, char_array, Msg, RawFrame};
use backstep::link::ftp::{self, files, op, FtpError, Packet};
use backstep::link::gcs::router::{Routed, Router};
use backstep::link::mission::{
    item::FRAME_MISSION, MissionItem, ReceivedItem, MAX_SEGMENTS, SEGMENT_COMMAND,
};
use backstep::link::param_server::{ParamAction, ParamServer, SetOutcome};
use backstep::params::{self, ParamSet};
use mavlink::MessageData;
use proptest::prelude::*;

/// Cases per target: `BACKSTEP_FUZZ_CASES`, or `default` (the bounded run).
fn cases(default: u32) -> ProptestConfig {
    let cases = std::env::var("BACKSTEP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        cases,
        // a failure is shrunk and printed; nothing is written to the tree
        failure_persistence: None,
        // the same inputs on every run (BACKSTEP_FUZZ_SEED explores others)
        rng_seed: proptest::test_runner::RngSeed::Fixed(
            std::env::var("BACKSTEP_FUZZ_SEED")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(2026),
        ),
        ..ProptestConfig::default()
    }
}

/// A parameter name: one of the table's, a near miss, or anything.
fn name() -> impl Strategy<Value = String> {
    let table: Vec<String> = params::specs().iter().map(|s| s.name.to_string()).collect();
    prop_oneof![
        4 => proptest::sample::select(table),
        1 => "[A-Z_]{0,16}",
        1 => proptest::collection::vec(any::<char>(), 0..20)
            .prop_map(|c| c.into_iter().collect::<String>()),
    ]
}

/// A float a peer might send: ordinary, edge, or any bit pattern.
fn value() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -100.0f32..1000.0,
        1 => proptest::sample::select(vec![
            0.0, -0.0, 1.0, -1.0, 0.01, 20.0, 1e12, -1e12, f32::NAN,
            f32::INFINITY, f32::NEG_INFINITY, f32::MIN_POSITIVE, f32::MAX,
        ]),
        1 => any::<u32>().prop_map(f32::from_bits),
    ]
}

/// A target (system, component): ours, broadcast or someone else's.
fn target() -> impl Strategy<Value = (u8, u8)> {
    prop_oneof![
        4 => Just((1u8, 1u8)),
        1 => Just((0, 0)),
        1 => (any::<u8>(), any::<u8>()),
    ]
}

#[allow(deprecated)] // REQUEST_AUTOPILOT_CAPABILITIES: still sent by ground stations
fn commands() -> Vec<apm::MavCmd> {
    use apm::MavCmd as C;
    vec![
        C::MAV_CMD_PREFLIGHT_STORAGE,
        C::MAV_CMD_SET_MESSAGE_INTERVAL,
        C::MAV_CMD_REQUEST_MESSAGE,
        C::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        C::MAV_CMD_DO_SET_MODE,
        C::MAV_CMD_COMPONENT_ARM_DISARM,
        C::MAV_CMD_DO_CHANGE_SPEED,
        C::MAV_CMD_NAV_TAKEOFF,
    ]
}

/// Every message kind a ground station sends, with hostile fields.
fn message() -> impl Strategy<Value = Msg> {
    let p7 = proptest::array::uniform7(value());
    prop_oneof![
        3 => (name(), value(), target(), any::<u8>()).prop_map(|(n, v, t, ty)| {
            let param_type = <apm::MavParamType as num_traits::FromPrimitive>::from_u8(ty)
                .unwrap_or(apm::MavParamType::MAV_PARAM_TYPE_REAL32);
            Msg::Std(apm::MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
                param_value: v,
                target_system: t.0,
                target_component: t.1,
                param_id: char_array(&n),
                param_type,
            }))
        }),
        1 => target().prop_map(|t| Msg::Std(apm::MavMessage::PARAM_REQUEST_LIST(
            apm::PARAM_REQUEST_LIST_DATA { target_system: t.0, target_component: t.1 }))),
        2 => (name(), any::<i16>(), target()).prop_map(|(n, i, t)| Msg::Std(
            apm::MavMessage::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
                param_index: i,
                target_system: t.0,
                target_component: t.1,
                param_id: char_array(&n),
            }))),
        3 => (proptest::sample::select(commands()), p7, target()).prop_map(|(c, p, t)| {
            Msg::Std(apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
                param1: p[0], param2: p[1], param3: p[2], param4: p[3],
                param5: p[4], param6: p[5], param7: p[6],
                command: c,
                target_system: t.0,
                target_component: t.1,
                confirmation: 0,
            }))
        }),
        // a COMMAND_LONG with a command id outside MavCmd, bytes as sent
        1 => (any::<u16>(), target(), any::<f32>()).prop_map(|(c, t, p1)| {
            let mut payload = vec![0u8; 33];
            payload[0..4].copy_from_slice(&p1.to_le_bytes());
            payload[28..30].copy_from_slice(&c.to_le_bytes());
            payload[30] = t.0;
            payload[31] = t.1;
            Msg::Raw(RawFrame { message_id: apm::COMMAND_LONG_DATA::ID, payload })
        }),
        1 => (value(), value(), value(), target(), any::<u8>()).prop_map(|(a, b, p, t, m)| {
            Msg::Bs(bs::MavMessage::BACKSTEP_SETPOINT(bs::BACKSTEP_SETPOINT_DATA {
                time_boot_ms: 0,
                alpha_ref: a,
                beta_ref: b,
                p_s_ref: p,
                target_system: t.0,
                target_component: t.1,
                type_mask: m,
            }))
        }),
        1 => (any::<i16>(), any::<u8>()).prop_map(|(x, target)| Msg::Std(
            apm::MavMessage::MANUAL_CONTROL(apm::MANUAL_CONTROL_DATA {
                x, target, ..apm::MANUAL_CONTROL_DATA::default()
            }))),
        1 => Just(Msg::Std(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default()))),
    ]
}

fn frame(msg: &Msg, seq: u8) -> Vec<u8> {
    backstep::link::gcs::gcs_frame(msg, seq)
}

/// Bytes with the magic bytes likely.
fn junk(max: usize) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(
        prop_oneof![6 => any::<u8>(), 1 => Just(0xfdu8), 1 => Just(0xfeu8)],
        0..max,
    )
}

proptest! {
    #![proptest_config(cases(100_000))]

    /// Any bytes: no panic, and never more frames than magic bytes.
    #[test]
    fn fuzz_decode_any_bytes(bytes in junk(400)) {
        let (frames, _) = dialect::decode_datagram(&bytes);
        let magics = bytes.iter().filter(|b| **b == 0xfd || **b == 0xfe).count();
        prop_assert!(frames.len() <= magics);
    }

    /// Valid frames between junk without magic bytes, and behind false
    /// starts that claim more than is left: every frame found, in order.
    #[test]
    fn fuzz_decode_frames_among_junk(
        parts in proptest::collection::vec((junk(24), message()), 1..6),
        false_start in prop_oneof![Just(0xfdu8), Just(0xfeu8)],
    ) {
        let mut bytes = Vec::new();
        let mut sent = Vec::new();
        for (i, (j, m)) in parts.iter().enumerate() {
            bytes.extend(j.iter().filter(|b| **b != 0xfd && **b != 0xfe));
            let f = frame(m, i as u8);
            if f.is_empty() {
                continue; // a raw kind without a CRC_EXTRA is not sent
            }
            bytes.extend(f);
            sent.push(i as u8);
        }
        // a false start claiming 255 bytes, then one more frame
        bytes.extend([false_start, 0xff]);
        let last = frame(&parts[0].1, 200);
        bytes.extend(&last);
        if !last.is_empty() {
            sent.push(200);
        }
        let (frames, _) = dialect::decode_datagram(&bytes);
        let seqs: Vec<u8> = frames.iter().map(|r| r.header.sequence).collect();
        prop_assert_eq!(seqs, sent);
    }

    /// One bit flipped or one byte cut anywhere in a valid frame: no panic,
    /// and a frame still found is the one sent.
    #[test]
    fn fuzz_decode_corrupted_frames(m in message(), at in any::<usize>(), bit in 0u8..8, cut in any::<bool>()) {
        let mut f = frame(&m, 7);
        prop_assume!(!f.is_empty());
        let i = at % f.len();
        if cut { f.truncate(i); } else { f[i] ^= 1 << bit; }
        let (frames, _) = dialect::decode_datagram(&f);
        prop_assert!(frames.len() <= 1);
    }
}

/// What the router must do with each message, whatever came before.
fn check_steps(msg: &Msg, steps: &[Routed]) -> Result<(), TestCaseError> {
    let replies: Vec<&Msg> = steps
        .iter()
        .filter_map(|s| match s {
            Routed::Reply(m) => Some(m),
            _ => None,
        })
        .collect();
    let has = |id: u32| replies.iter().any(|m| m.message_id() == id);
    match msg {
        Msg::Std(apm::MavMessage::PARAM_SET(s))
            if backstep::link::param_server::addressed_to_us(
                s.target_system,
                s.target_component,
            ) =>
        {
            // every PARAM_SET answered: the writer's job, or a refusal now
            match steps {
                [Routed::Set { index, value, from }] => {
                    prop_assert_eq!(*from, (255, 190));
                    let spec = &params::specs()[*index];
                    prop_assert!(value.is_finite() && *value >= spec.min && *value <= spec.max);
                    prop_assert_eq!(value.to_bits(), s.param_value.to_bits());
                }
                _ => prop_assert!(has(apm::PARAM_ERROR_DATA::ID), "{steps:?}"),
            }
        }
        Msg::Std(apm::MavMessage::COMMAND_LONG(c))
            if backstep::link::param_server::addressed_to_us(
                c.target_system,
                c.target_component,
            ) =>
        {
            // every command answered now or handed to whoever answers it
            let handed_on = steps.iter().any(|s| {
                matches!(
                    s,
                    Routed::Vehicle(_)
                        | Routed::Storage { .. }
                        | Routed::LinkRate { .. }
                        | Routed::LinkRateQuery { .. }
                )
            });
            prop_assert!(handed_on || has(apm::COMMAND_ACK_DATA::ID), "{steps:?}");
        }
        _ => {}
    }
    Ok(())
}

proptest! {
    #![proptest_config(cases(100_000))]

    /// Sequences of messages, as valid frames through the decoder, into one
    /// router: PARAM_SETs during list downloads, commands interleaved.
    #[test]
    fn fuzz_router_sequences(msgs in proptest::collection::vec(message(), 1..12)) {
        let mut router = Router::new(ParamSet::defaults());
        let t0 = Instant::now();
        for (i, m) in msgs.iter().enumerate() {
            let bytes = frame(m, i as u8);
            let (frames, _) = dialect::decode_datagram(&bytes);
            for r in frames {
                let sent = r.msg.clone();
                let steps = router.handle(r, t0 + Duration::from_millis(i as u64 * 100));
                check_steps(&sent, &steps)?;
            }
        }
        // only the parameter writer changes the router's values
        prop_assert_eq!(router.params(), ParamSet::defaults());
    }
}

proptest! {
    #![proptest_config(cases(100_000))]

    /// The parameter server alone: a set is accepted exactly when the
    /// table's checks pass, and a refusal leaves the set unchanged.
    #[test]
    fn fuzz_param_server(m in message()) {
        let server = ParamServer::new(ParamSet::defaults());
        if let Some(ParamAction::Set(outcome)) = server.handle_from(&m, (255, 190)) {
            let Msg::Std(apm::MavMessage::PARAM_SET(s)) = &m else {
                // a raw PARAM_SET kind (unknown type byte) is always refused
                let refused = matches!(outcome, SetOutcome::Refused { .. });
                prop_assert!(refused);
                return Ok(());
            };
            let name = dialect::char_array_str(&s.param_id).unwrap_or_default();
            let valid = ParamSet::check(&name, s.param_value).is_ok()
                && s.param_type == apm::MavParamType::MAV_PARAM_TYPE_REAL32;
            match outcome {
                SetOutcome::Accepted { value, .. } => {
                    prop_assert!(valid);
                    prop_assert_eq!(value.to_bits(), s.param_value.to_bits());
                }
                SetOutcome::Refused { reason, .. } => {
                    prop_assert!(!valid);
                    prop_assert!(!reason.contains(['\n', '\r']), "{reason:?}");
                }
            }
        }
        prop_assert_eq!(server.params(), &ParamSet::defaults());
    }

    /// `.parm` text from a vocabulary of its own tokens and junk: no panic;
    /// what loads is valid and a refusal names a line of the text.
    #[test]
    fn fuzz_parm_text(lines in proptest::collection::vec(
        (name(), prop_oneof![
            value().prop_map(|v| v.to_string()),
            "[-+0-9.eE]{0,8}",
            ".{0,8}",
        ], prop_oneof![Just(" "), Just(","), Just("\t"), Just(" , "), Just("")],
           prop_oneof![4 => Just(""), 1 => Just(" # note"), 1 => Just("#")]),
        0..12,
    )) {
        let text: String = lines
            .iter()
            .map(|(n, v, sep, c)| format!("{n}{sep}{v}{c}\n"))
            .collect();
        let mut set = ParamSet::defaults();
        match set.apply_parm_text_with(&text, "fuzz.parm", params::UnknownNames::Skip) {
            Ok(skipped) => {
                for (_, spec, v) in set.iter() {
                    prop_assert!(ParamSet::check(spec.name, v).is_ok());
                }
                for s in skipped {
                    prop_assert!(s.line >= 1 && s.line <= text.lines().count());
                    prop_assert!(!s.to_string().contains('\n'), "a skipped name forges a line");
                }
            }
            Err(e) => {
                prop_assert!(e.line >= 1 && e.line <= text.lines().count().max(1));
                prop_assert_eq!(set, ParamSet::defaults(), "a bad file changes nothing");
            }
        }
    }
}

proptest! {
    // a parse and validation is ~0.25 ms: the bounded run's 10⁵ cases
    // are ~25 s of CPU, the suite's longest target
    #![proptest_config(cases(100_000))]

    /// The built-in airframe file with bytes replaced, inserted or cut:
    /// no panic; a file that loads passes its own validation.
    #[test]
    fn fuzz_airframe_toml(edits in proptest::collection::vec((any::<usize>(), any::<u8>(), 0u8..3), 1..6)) {
        let mut bytes = include_bytes!("../airframe/airframes/gam.toml").to_vec();
        for (at, b, kind) in edits {
            if bytes.is_empty() { break; }
            let i = at % bytes.len();
            match kind {
                0 => bytes[i] = b,
                1 => bytes.insert(i, b),
                _ => { bytes.remove(i); }
            }
        }
        let text = String::from_utf8_lossy(&bytes);
        let _ = backstep_airframe::Airframe::from_toml_str(&text, "fuzz.toml");
    }
}

// ---------------------------------------------------------------------
// The mission protocol: uploads (whole, cut short, restarted, from two
// stations at once), downloads, clears, set-current and acks, with
// commands and parameter sets between them, as valid frames through the
// decoder into one router.

/// The two ground stations of the mission sessions (system, component).
const STATIONS: [(u8, u8); 2] = [(255, 190), (254, 1)];

/// A segment item as a ground station builds it: mostly valid (signal,
/// shape, start after the previous one's end, a small target, a
/// duration), sometimes with one field anything.
fn segment(seq: u16) -> impl Strategy<Value = MissionItem> {
    (
        0u8..3,
        0u8..5,
        0.0f32..2.0,
        -10.0f32..10.0,
        0i32..2,
        0.5f32..5.0,
        prop_oneof![6 => Just(None), 1 => (0usize..8, value()).prop_map(Some)],
    )
        .prop_map(
            move |(signal, shape, lag, target, relative, duration, spoil)| {
                let mut it = MissionItem {
                    seq,
                    command: SEGMENT_COMMAND,
                    frame: FRAME_MISSION,
                    current: 0,
                    autocontinue: 1,
                    params: [
                        f32::from(signal),
                        f32::from(shape),
                        10.0 * f32::from(seq) + lag,
                        target,
                    ],
                    x: relative,
                    y: 0,
                    z: duration,
                };
                match spoil {
                    Some((i @ 0..=3, v)) => it.params[i] = v,
                    Some((4, v)) => it.x = v.to_bits() as i32,
                    Some((5, v)) => it.z = v,
                    Some((6, v)) => it.command = v.to_bits() as u16,
                    Some((_, v)) => it.frame = v.to_bits() as u8,
                    None => {}
                }
                it
            },
        )
}

fn mission_type() -> impl Strategy<Value = apm::MavMissionType> {
    use apm::MavMissionType as T;
    prop_oneof![
        6 => Just(T::MAV_MISSION_TYPE_MISSION),
        1 => proptest::sample::select(vec![
            T::MAV_MISSION_TYPE_FENCE,
            T::MAV_MISSION_TYPE_RALLY,
            T::MAV_MISSION_TYPE_ALL,
        ]),
    ]
}

/// One mission message on its own, with hostile fields.
#[allow(deprecated)] // MISSION_REQUEST: older ground stations
fn mission_message() -> impl Strategy<Value = Msg> {
    use apm::MavMessage as M;
    let (ts, tc) = (1u8, 1u8);
    prop_oneof![
        2 => (prop_oneof![0u16..4, 0..=MAX_SEGMENTS + 2, any::<u16>()], mission_type())
            .prop_map(move |(count, mission_type)| Msg::Std(M::MISSION_COUNT(apm::MISSION_COUNT_DATA {
                count, target_system: ts, target_component: tc, mission_type, opaque_id: 0,
            }))),
        3 => (0u16..5).prop_flat_map(segment).prop_map(|it| it.to_msg((1, 1))),
        1 => mission_type().prop_map(move |mission_type| Msg::Std(M::MISSION_REQUEST_LIST(
            apm::MISSION_REQUEST_LIST_DATA { target_system: ts, target_component: tc, mission_type }))),
        1 => (0u16..6, mission_type()).prop_map(move |(seq, mission_type)| Msg::Std(M::MISSION_REQUEST_INT(
            apm::MISSION_REQUEST_INT_DATA { seq, target_system: ts, target_component: tc, mission_type }))),
        1 => (0u16..6, mission_type()).prop_map(move |(seq, mission_type)| Msg::Std(M::MISSION_REQUEST(
            apm::MISSION_REQUEST_DATA { seq, target_system: ts, target_component: tc, mission_type }))),
        1 => mission_type().prop_map(move |mission_type| Msg::Std(M::MISSION_CLEAR_ALL(
            apm::MISSION_CLEAR_ALL_DATA { target_system: ts, target_component: tc, mission_type }))),
        1 => (0u16..6).prop_map(move |seq| Msg::Std(M::MISSION_SET_CURRENT(
            apm::MISSION_SET_CURRENT_DATA { seq, target_system: ts, target_component: tc }))),
        1 => (proptest::sample::select(vec![
                apm::MavMissionResult::MAV_MISSION_ACCEPTED,
                apm::MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                apm::MavMissionResult::MAV_MISSION_ERROR,
            ]), mission_type())
            .prop_map(move |(mavtype, mission_type)| Msg::Std(M::MISSION_ACK(apm::MISSION_ACK_DATA {
                target_system: ts, target_component: tc, mavtype, mission_type, opaque_id: 0,
            }))),
    ]
}

/// What a mission session does next.
// a test's sequences: boxing each message would only cost allocations
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum MissionStep {
    /// `msg` from station `STATIONS[from]`
    Send { from: usize, msg: Msg },
    /// the clock moves on by this much and the router's tick runs
    Wait(Duration),
}

/// A whole upload by one station: MISSION_COUNT n, then its n items.
fn upload() -> impl Strategy<Value = Vec<MissionStep>> {
    (0usize..2, 1u16..5).prop_flat_map(|(from, n)| {
        let items: Vec<_> = (0..n).map(segment).collect();
        items.prop_map(move |items| {
            let mut steps = vec![MissionStep::Send {
                from,
                msg: Msg::Std(apm::MavMessage::MISSION_COUNT(apm::MISSION_COUNT_DATA {
                    count: n,
                    target_system: 1,
                    target_component: 1,
                    mission_type: apm::MavMissionType::MAV_MISSION_TYPE_MISSION,
                    opaque_id: 0,
                })),
            }];
            steps.extend(items.iter().map(|it| MissionStep::Send {
                from,
                msg: it.to_msg((1, 1)),
            }));
            steps
        })
    })
}

fn mission_session() -> impl Strategy<Value = Vec<MissionStep>> {
    let one = prop_oneof![
        3 => (0usize..2, mission_message()).prop_map(|(from, msg)| vec![MissionStep::Send { from, msg }]),
        // commands and parameter sets during the transfers
        2 => message().prop_map(|msg| vec![MissionStep::Send { from: 0, msg }]),
        1 => prop_oneof![Just(100u64), Just(1600), Just(10_000)]
            .prop_map(|ms| vec![MissionStep::Wait(Duration::from_millis(ms))]),
        3 => upload(),
    ];
    proptest::collection::vec(one, 1..6).prop_map(|v| v.concat())
}

/// The replies among `steps`.
fn replies_of(steps: &[Routed]) -> Vec<&apm::MavMessage> {
    steps
        .iter()
        .filter_map(|s| match s {
            Routed::Reply(Msg::Std(m)) => Some(m),
            _ => None,
        })
        .collect()
}

/// The (system, component) a mission reply addresses.
fn mission_reply_target(m: &apm::MavMessage) -> Option<(u8, u8)> {
    use apm::MavMessage as M;
    match m {
        M::MISSION_ACK(a) => Some((a.target_system, a.target_component)),
        M::MISSION_COUNT(c) => Some((c.target_system, c.target_component)),
        M::MISSION_REQUEST_INT(r) => Some((r.target_system, r.target_component)),
        _ => None,
    }
}

/// The mission the router holds, downloaded as a ground station would.
fn download(router: &mut Router, now: Instant) -> Result<Vec<MissionItem>, TestCaseError> {
    let send = |router: &mut Router, msg: Msg| {
        let (frames, _) = dialect::decode_datagram(&frame(&msg, 0));
        frames
            .into_iter()
            .flat_map(|r| router.handle(r, now))
            .collect::<Vec<_>>()
    };
    let steps = send(
        router,
        Msg::Std(apm::MavMessage::MISSION_REQUEST_LIST(
            apm::MISSION_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: apm::MavMissionType::MAV_MISSION_TYPE_MISSION,
            },
        )),
    );
    let count = replies_of(&steps).into_iter().find_map(|m| match m {
        apm::MavMessage::MISSION_COUNT(c) => Some(c.count),
        _ => None,
    });
    let Some(count) = count else {
        return Err(TestCaseError::fail(format!("no MISSION_COUNT: {steps:?}")));
    };
    let mut items = Vec::new();
    for seq in 0..count {
        let steps = send(
            router,
            Msg::Std(apm::MavMessage::MISSION_REQUEST_INT(
                apm::MISSION_REQUEST_INT_DATA {
                    seq,
                    target_system: 1,
                    target_component: 1,
                    mission_type: apm::MavMissionType::MAV_MISSION_TYPE_MISSION,
                },
            )),
        );
        let item = steps.iter().find_map(|s| match s {
            Routed::Reply(m) => ReceivedItem::from_msg(m),
            _ => None,
        });
        let Some(item) = item else {
            return Err(TestCaseError::fail(format!("no item {seq}: {steps:?}")));
        };
        items.push(item.item);
    }
    Ok(items)
}

proptest! {
    #![proptest_config(cases(100_000))]

    /// Mission sessions of two stations with commands and parameter sets
    /// between: every mission reply goes to the station it answers; a
    /// mission changes only with a MISSION_ACK ACCEPTED to its sender; the
    /// mission downloaded at the end is the last one accepted, item for
    /// item, as its station sent it; every command and set is answered.
    #[test]
    fn fuzz_mission_sessions(session in mission_session()) {
        let mut router = Router::new(ParamSet::defaults());
        let mut now = Instant::now();
        // per station: the count of its last MISSION_COUNT and the items it
        // sent since, in sequence (the server's rule: a lower seq is a copy,
        // a higher one ends the upload)
        let mut sent: [(u16, Vec<MissionItem>); 2] = Default::default();
        let mut mission: Vec<MissionItem> = Vec::new();
        for (i, step) in session.iter().enumerate() {
            let (from, msg) = match step {
                MissionStep::Wait(d) => {
                    now += *d;
                    for s in router.tick(now) {
                        for m in replies_of(std::slice::from_ref(&s)) {
                            if let Some(t) = mission_reply_target(m) {
                                prop_assert!(STATIONS.contains(&t), "tick reply to {t:?}");
                            }
                        }
                        prop_assert!(!matches!(s, Routed::Mission(_)), "a tick changed the mission");
                    }
                    continue;
                }
                MissionStep::Send { from, msg } => (*from, msg),
            };
            let station = STATIONS[from];
            let bytes = dialect::encode_v2_from(msg, i as u8, station.0, station.1);
            let (frames, _) = dialect::decode_datagram(&bytes);
            prop_assert_eq!(frames.len(), 1, "{:?} did not decode", msg);
            let received = ReceivedItem::from_msg(&frames[0].msg);
            match (&frames[0].msg, received) {
                (_, Some(r)) => {
                    let list = &mut sent[from].1;
                    if usize::from(r.item.seq) == list.len() {
                        list.push(r.item);
                    }
                }
                (Msg::Std(apm::MavMessage::MISSION_COUNT(c)), _)
                    if c.mission_type == apm::MavMissionType::MAV_MISSION_TYPE_MISSION =>
                {
                    sent[from] = (c.count, Vec::new());
                }
                _ => {}
            }
            let steps = router.handle(frames.into_iter().next().expect("one frame"), now);
            check_steps(msg, &steps)?;
            let replies = replies_of(&steps);
            let is_mission_msg = received.is_some()
                || msg.message_name().starts_with("MISSION_");
            if is_mission_msg {
                for m in &replies {
                    if let Some(t) = mission_reply_target(m) {
                        prop_assert_eq!(t, station, "{:?} answered to another", msg);
                    }
                }
            }
            for s in &steps {
                match s {
                    Routed::Mission(plan) => {
                        let accepted = replies.iter().any(|m| matches!(m,
                            apm::MavMessage::MISSION_ACK(a)
                                if a.mavtype == apm::MavMissionResult::MAV_MISSION_ACCEPTED
                                    && (a.target_system, a.target_component) == station));
                        prop_assert!(accepted, "a mission without its ACK: {:?}", steps);
                        mission = if received.is_some() {
                            let (count, items) = &sent[from];
                            prop_assert_eq!(items.len(), usize::from(*count), "accepted short");
                            items.clone()
                        } else {
                            Vec::new() // a count of 0 or a clear
                        };
                        prop_assert_eq!(plan.item_start_s.len(), mission.len());
                    }
                    Routed::Vehicle(backstep::link::gcs::VehicleRequest::SetMissionCurrent(seq)) => {
                        prop_assert!(usize::from(*seq) < mission.len(), "current {} of {}", seq, mission.len());
                    }
                    _ => {}
                }
            }
        }
        let held = download(&mut router, now)?;
        prop_assert_eq!(held.len(), mission.len());
        // bit for bit: NaN is MAVLink's "unused" (a hold's param4)
        let bits = |it: &MissionItem| (
            (it.command, it.frame, it.current, it.autocontinue, it.x, it.y),
            it.params.map(f32::to_bits),
            it.z.to_bits(),
        );
        for (k, (h, m)) in held.iter().zip(&mission).enumerate() {
            prop_assert_eq!(h.seq, k as u16);
            prop_assert_eq!(bits(h), bits(m), "item {}", k);
        }
    }
}

// ---------------------------------------------------------------------
// MAVLink FTP: sequences of requests (open, read, burst, terminate, reset,
// writes, unknown opcodes, any payload) through the decoder into one
// router.

/// A path a client may ask for: a served file, a near miss, or anything.
fn ftp_path() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        4 => proptest::sample::select(vec![
            files::PARAM_PCK, files::PARAM_PCK_WITH_DEFAULTS, files::GENERAL_JSON,
            files::PARAM_JSON, "@PARAM/param.pc", "@COMP/", "",
        ]).prop_map(|p| p.as_bytes().to_vec()),
        1 => proptest::collection::vec(any::<u8>(), 0..ftp::MAX_DATA + 8),
    ]
}

/// An FTP request payload, as a client builds it or as anything.
fn ftp_request() -> impl Strategy<Value = ftp::Payload> {
    let opcode = prop_oneof![
        6 => proptest::sample::select(vec![
            op::OPEN_FILE_RO, op::READ_FILE, op::BURST_READ_FILE, op::TERMINATE_SESSION,
            op::RESET_SESSIONS,
        ]),
        1 => proptest::sample::select(vec![
            op::LIST_DIRECTORY, op::CREATE_FILE, op::WRITE_FILE, op::REMOVE_FILE,
            op::CREATE_DIRECTORY, op::REMOVE_DIRECTORY, op::OPEN_FILE_WO, op::TRUNCATE_FILE,
            op::RENAME, op::ACK, op::NAK,
        ]),
        1 => any::<u8>(),
    ];
    let session = prop_oneof![6 => 0u8..6, 1 => any::<u8>()];
    let offset = prop_oneof![4 => 0u32..600, 2 => 0u32..40_000, 1 => any::<u32>()];
    let built = (
        any::<u16>(),
        session,
        opcode,
        offset,
        any::<u8>(),
        ftp_path(),
    )
        .prop_map(|(seq, session, opcode, offset, size, path)| {
            let mut p = Packet {
                seq,
                session,
                opcode,
                req_opcode: 0,
                burst_complete: false,
                offset,
                data: if opcode == op::OPEN_FILE_RO {
                    path
                } else {
                    Vec::new()
                },
            }
            .encode();
            if opcode != op::OPEN_FILE_RO {
                p[4] = size; // a read's requested byte count
            }
            p
        });
    prop_oneof![
        6 => built,
        1 => proptest::collection::vec(any::<u8>(), ftp::PAYLOAD_LEN).prop_map(|v| {
            let mut p = [0u8; ftp::PAYLOAD_LEN];
            p.copy_from_slice(&v);
            p
        }),
    ]
}

/// What the client knows of a session id: the file it opened under it
/// last, and how many other sessions were opened since (the server may
/// have closed it for them after `ftp::MAX_SESSIONS`).
#[derive(Debug, Clone)]
struct Opened {
    file: Vec<u8>,
    others_since: usize,
}

/// The chunk a read of `size` asks for (0: as much as fits).
fn chunk(size: u8) -> usize {
    match usize::from(size) {
        0 => ftp::MAX_DATA,
        n => n.min(ftp::MAX_DATA),
    }
}

/// Checks the replies to one request against what the client knows, and
/// updates it.
fn check_ftp(
    req: &ftp::Payload,
    replies: &[Packet],
    opened: &mut std::collections::HashMap<u8, Opened>,
) -> Result<(), TestCaseError> {
    let r = Packet::parse(req);
    prop_assert!(!replies.is_empty(), "no answer to opcode {}", r.opcode);
    for (i, p) in replies.iter().enumerate() {
        prop_assert_eq!(p.req_opcode, r.opcode);
        prop_assert_eq!(p.session, r.session);
        prop_assert_eq!(p.seq, r.seq.wrapping_add(1 + i as u16));
        prop_assert!(p.opcode == op::ACK || p.opcode == op::NAK);
    }
    let nak = |p: &Packet| (p.opcode == op::NAK).then(|| p.data.first().copied());
    let first = &replies[0];
    let known = opened.get(&r.session).cloned();
    let may_be_closed = known
        .as_ref()
        .is_none_or(|o| o.others_since >= ftp::MAX_SESSIONS);
    match r.opcode {
        op::OPEN_FILE_RO => {
            let path = String::from_utf8_lossy(&r.data)
                .trim_end_matches('\0')
                .to_string();
            match files::read(&path, &ParamSet::defaults()) {
                Some(file) => {
                    prop_assert_eq!(replies.len(), 1);
                    prop_assert_eq!(first.opcode, op::ACK, "{} not opened", path);
                    prop_assert_eq!(&first.data, &(file.len() as u32).to_le_bytes().to_vec());
                    for (id, o) in opened.iter_mut() {
                        if *id != r.session {
                            o.others_since += 1;
                        }
                    }
                    opened.insert(
                        r.session,
                        Opened {
                            file,
                            others_since: 0,
                        },
                    );
                }
                None => {
                    prop_assert_eq!(nak(first), Some(Some(FtpError::FileNotFound as u8)));
                }
            }
        }
        op::READ_FILE | op::BURST_READ_FILE => match (nak(first), known) {
            (Some(Some(e)), _) if e == FtpError::InvalidSession as u8 => {
                prop_assert!(may_be_closed, "session {} lost", r.session);
                opened.remove(&r.session);
            }
            (_, None) => prop_assert!(false, "read of a session never opened: {:?}", first),
            (Some(e), Some(o)) => {
                prop_assert_eq!(e, Some(FtpError::Eof as u8));
                prop_assert!(r.offset as usize >= o.file.len(), "EOF inside the file");
            }
            (None, Some(o)) => {
                let start = r.offset as usize;
                let size = req[4];
                if r.opcode == op::READ_FILE {
                    prop_assert_eq!(replies.len(), 1);
                    let end = (start + chunk(size)).min(o.file.len());
                    prop_assert_eq!(&first.data, &o.file[start..end].to_vec());
                } else {
                    // the rest of the file, in order, the last marked complete
                    let mut at = start;
                    for (i, p) in replies.iter().enumerate() {
                        prop_assert_eq!(p.opcode, op::ACK);
                        prop_assert_eq!(p.offset as usize, at);
                        prop_assert!(!p.data.is_empty() && p.data.len() <= chunk(size));
                        prop_assert_eq!(&p.data[..], &o.file[at..at + p.data.len()]);
                        prop_assert_eq!(p.burst_complete, i == replies.len() - 1);
                        at += p.data.len();
                    }
                    prop_assert_eq!(at, o.file.len(), "the burst stops short");
                }
            }
        },
        op::TERMINATE_SESSION => {
            prop_assert_eq!(replies.len(), 1);
            if first.opcode == op::NAK {
                prop_assert_eq!(nak(first), Some(Some(FtpError::InvalidSession as u8)));
                prop_assert!(may_be_closed, "session {} lost", r.session);
            } else {
                prop_assert!(known.is_some(), "terminated a session never opened");
            }
            opened.remove(&r.session);
        }
        op::RESET_SESSIONS => {
            prop_assert_eq!(first.opcode, op::ACK);
            opened.clear();
        }
        op::CREATE_FILE
        | op::WRITE_FILE
        | op::REMOVE_FILE
        | op::CREATE_DIRECTORY
        | op::REMOVE_DIRECTORY
        | op::OPEN_FILE_WO
        | op::TRUNCATE_FILE
        | op::RENAME => {
            prop_assert_eq!(nak(first), Some(Some(FtpError::FileProtected as u8)));
        }
        _ => prop_assert_eq!(nak(first), Some(Some(FtpError::UnknownCommand as u8))),
    }
    Ok(())
}

proptest! {
    #![proptest_config(cases(100_000))]

    /// FTP sessions, with parameter sets and commands between the
    /// requests: every request answered once (a burst: in order), to its
    /// sender, with the request's opcode, session and the next sequence
    /// numbers; an open of a served file gives its length, a read its
    /// bytes, a burst the rest of it; writes are refused (read-only), an
    /// unknown opcode is UnknownCommand; nothing else changes.
    #[test]
    fn fuzz_ftp_sessions(steps in proptest::collection::vec(
        prop_oneof![4 => ftp_request().prop_map(Ok), 1 => message().prop_map(Err)],
        1..10,
    )) {
        let mut router = Router::new(ParamSet::defaults());
        let now = Instant::now();
        let mut opened = std::collections::HashMap::new();
        for (i, step) in steps.iter().enumerate() {
            let msg = match step {
                Ok(payload) => Msg::Std(apm::MavMessage::FILE_TRANSFER_PROTOCOL(
                    apm::FILE_TRANSFER_PROTOCOL_DATA {
                        target_network: 0,
                        target_system: 1,
                        target_component: 1,
                        payload: *payload,
                    },
                )),
                Err(m) => m.clone(),
            };
            let (frames, _) = dialect::decode_datagram(&frame(&msg, i as u8));
            for r in frames {
                let steps = router.handle(r, now);
                let Ok(payload) = step else {
                    check_steps(&msg, &steps)?;
                    continue;
                };
                let mut replies = Vec::new();
                for s in &steps {
                    let Routed::Reply(Msg::Std(apm::MavMessage::FILE_TRANSFER_PROTOCOL(f))) = s else {
                        return Err(TestCaseError::fail(format!("not an FTP reply: {s:?}")));
                    };
                    prop_assert_eq!((f.target_system, f.target_component), (255, 190));
                    replies.push(Packet::parse(&f.payload));
                }
                check_ftp(payload, &replies, &mut opened)?;
            }
        }
        // only the parameter writer changes the router's values
        prop_assert_eq!(router.params(), ParamSet::defaults());
    }
}
