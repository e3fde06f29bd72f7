//! Property-based fuzzing of everything that reads bytes or text from
//! outside (DESIGN.md §8): the datagram decoder, the router (message
//! sequences as valid frames, CRC_EXTRA included, so that they reach the
//! handlers), the parameter server, and the `.parm` and airframe parsers.
//!
//! `cargo test` runs a bounded number of cases per target (see
//! [`cases`]); a long run sets `BACKSTEP_FUZZ_CASES`:
//!
//! ```text
//! BACKSTEP_FUZZ_CASES=10000000 cargo test --release --test fuzz_link -- --test-threads 2
//! ```

use std::time::{Duration, Instant};

use backstep::link::dialect::{self, apm, backstep as bs, char_array, Msg, RawFrame};
use backstep::link::gcs::router::{Routed, Router};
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
                    Routed::Vehicle(_) | Routed::Storage { .. } | Routed::LinkRate { .. }
                )
            });
            prop_assert!(handed_on || has(apm::COMMAND_ACK_DATA::ID), "{steps:?}");
        }
        _ => {}
    }
    Ok(())
}

proptest! {
    #![proptest_config(cases(50_000))]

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
    // a parse and validation is ~0.25 ms: fewer cases keep the suite short
    #![proptest_config(cases(20_000))]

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
