//! Protocol edges against an in-process `sitl` on free ports (DESIGN.md §4,
//! §8): commands outside the crate's `MavCmd`, commands for someone else,
//! the parameter protocol's corners, MAVLink 1 clients and the link state.

mod link_support;

use std::collections::BTreeMap;
use std::net::UdpSocket;
use std::time::Duration;

use backstep::link::dialect::{apm, char_array, char_array_str, Msg};
use backstep::params;
use link_support::*;
use mavlink::{MAVLinkV1MessageRaw, MavHeader};
use num_traits::FromPrimitive;

const WAIT: Duration = Duration::from_secs(10);
/// Long enough for an answer that should not come.
const QUIET: Duration = Duration::from_millis(600);
/// A command id no dialect of the crate defines.
const UNKNOWN_CMD: u16 = 39_999;

/// (command, result, target_system, target_component) of a COMMAND_ACK.
fn ack_fields(raw: &mavlink::MAVLinkMessageRaw) -> Option<(u16, u8, u8, u8)> {
    if raw.message_id() != 77 {
        return None;
    }
    let mut p = [0u8; 10];
    let n = raw.payload().len().min(10);
    p[..n].copy_from_slice(&raw.payload()[..n]);
    Some((u16::from_le_bytes([p[0], p[1]]), p[2], p[8], p[9]))
}

#[test]
fn commands_outside_mavcmd_get_unsupported_and_others_commands_are_ignored() {
    assert!(apm::MavCmd::from_u16(UNKNOWN_CMD).is_none());
    let dir = temp_dir("rawcmd");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);

    // COMMAND_LONG, then COMMAND_INT, with an unknown id: UNSUPPORTED, the
    // id as sent, addressed to the sender (255/190).
    for (what, msg) in [
        ("COMMAND_LONG", command_long_raw(UNKNOWN_CMD, 1, 1, 1.0)),
        ("COMMAND_INT", command_int_raw(UNKNOWN_CMD, 1, 0, 0)),
    ] {
        gcs.send(msg);
        let ack = wait_raw(&gcs, WAIT, |r| ack_fields(r).filter(|a| a.0 == UNKNOWN_CMD));
        assert_eq!(
            ack,
            Some((
                UNKNOWN_CMD,
                apm::MavResult::MAV_RESULT_UNSUPPORTED as u8,
                255,
                190
            )),
            "{what}"
        );
    }

    // A known command in a COMMAND_INT with an invalid frame: DENIED.
    let takeoff = apm::MavCmd::MAV_CMD_NAV_TAKEOFF as u16;
    gcs.send(command_int_raw(takeoff, 1, 1, 250));
    let ack = wait_raw(&gcs, WAIT, |r| ack_fields(r).filter(|a| a.0 == takeoff));
    assert_eq!(
        ack.map(|a| a.1),
        Some(apm::MavResult::MAV_RESULT_DENIED as u8)
    );

    // Addressed to another system or component: no ACK, known or not.
    let other = UNKNOWN_CMD - 1;
    gcs.send(command_long_raw(other, 2, 1, 0.0));
    gcs.send(command_long_raw(other, 1, 7, 0.0));
    gcs.send(command_int_raw(other, 9, 0, 0));
    gcs.send(command(apm::MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]).retarget(3, 1));
    let stray = wait_raw(&gcs, QUIET, |r| {
        ack_fields(r).filter(|a| a.0 == other || a.0 == apm::MavCmd::MAV_CMD_NAV_LAND as u16)
    });
    assert_eq!(stray, None, "a command for someone else was answered");
}

trait Retarget {
    fn retarget(self, system: u8, component: u8) -> Msg;
}

impl Retarget for Msg {
    fn retarget(self, system: u8, component: u8) -> Msg {
        match self {
            Msg::Std(apm::MavMessage::COMMAND_LONG(mut c)) => {
                c.target_system = system;
                c.target_component = component;
                Msg::Std(apm::MavMessage::COMMAND_LONG(c))
            }
            m => m,
        }
    }
}

/// Every PARAM_VALUE / PARAM_ERROR within `d` (stopping once `done`).
fn param_answers(gcs: &Gcs, d: Duration, mut done: impl FnMut(&[Msg]) -> bool) -> Vec<Msg> {
    let mut got = Vec::new();
    let _ = gcs.wait_for(d, |r| {
        if matches!(
            r.msg,
            Msg::Std(apm::MavMessage::PARAM_VALUE(_) | apm::MavMessage::PARAM_ERROR(_))
        ) {
            got.push(r.msg.clone());
        }
        done(&got).then_some(())
    });
    got
}

fn errors(msgs: &[Msg]) -> Vec<(String, apm::MavParamError, u8, u8)> {
    msgs.iter()
        .filter_map(|m| match m {
            Msg::Std(apm::MavMessage::PARAM_ERROR(e)) => Some((
                char_array_str(&e.param_id).unwrap_or_default(),
                e.error,
                e.target_system,
                e.target_component,
            )),
            _ => None,
        })
        .collect()
}

fn values(msgs: &[Msg]) -> Vec<(String, f32)> {
    msgs.iter()
        .filter_map(|m| match m {
            Msg::Std(apm::MavMessage::PARAM_VALUE(v)) => Some((
                char_array_str(&v.param_id).unwrap_or_default(),
                v.param_value,
            )),
            _ => None,
        })
        .collect()
}

#[test]
fn parameter_protocol_corners() {
    let dir = temp_dir("paramcorners");
    let parm = dir.join("p.parm");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &parm, Some(1.0), None);

    // Read by name (index −1) of an unknown name: PARAM_ERROR, no PARAM_VALUE.
    gcs.send(param_read_name("NO_SUCH_PARAM"));
    let got = param_answers(&gcs, QUIET, |_| false);
    assert_eq!(
        errors(&got),
        vec![(
            "NO_SUCH_PARAM".to_string(),
            apm::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
            255,
            190
        )]
    );
    assert!(values(&got).is_empty(), "{got:?}");

    // A 16-char name (no NUL): read whole, not cut to a 15-char prefix that
    // exists; echoed whole in the PARAM_ERROR.
    let long = "FS_SENS_TIMEOUTX";
    assert_eq!(long.len(), 16);
    assert!(params::index_of("FS_SENS_TIMEOUT").is_some());
    let bytes = char_array::<16>(long);
    assert!(!bytes[..].contains(&0));
    gcs.send(param_set(long, 1.0));
    let got = param_answers(&gcs, QUIET, |_| false);
    assert_eq!(
        errors(&got).first().map(|e| (e.0.clone(), e.1)),
        Some((
            long.to_string(),
            apm::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST
        ))
    );
    assert!(values(&got).is_empty(), "{got:?}");

    // PARAM_SET with a type other than REAL32: refused with the type error,
    // the unchanged value answered; also for a type byte no MAV_PARAM_TYPE
    // has (the typed decode fails on it).
    let name = "ALPHA_MAX";
    let old = params::specs()[params::index_of(name).expect("in table")].default;
    let int32 = apm::MavParamType::MAV_PARAM_TYPE_INT32 as u8;
    for (ty, code) in [
        (int32, apm::MavParamError::MAV_PARAM_ERROR_TYPE_MISMATCH),
        (0, apm::MavParamError::MAV_PARAM_ERROR_TYPE_UNSUPPORTED),
        (200, apm::MavParamError::MAV_PARAM_ERROR_TYPE_UNSUPPORTED),
    ] {
        gcs.send(param_set_raw(name, old + 1.0, ty));
        let got = param_answers(&gcs, WAIT, |g| {
            !errors(g).is_empty() && !values(g).is_empty()
        });
        assert_eq!(
            errors(&got).first().map(|e| e.1),
            Some(code),
            "type {ty}: {got:?}"
        );
        assert_eq!(values(&got), vec![(name.to_string(), old)], "type {ty}");
    }
    gcs.send(param_read_name(name));
    assert_eq!(gcs.wait_for(WAIT, |r| param_value_of(r, name)), Some(old));
    assert!(!parm.exists(), "a refused set wrote the parameter file");
}

#[test]
fn a_burst_of_list_requests_is_one_list_and_crowds_out_nothing() {
    let dir = temp_dir("listburst");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    let list = Msg::Std(apm::MavMessage::PARAM_REQUEST_LIST(
        apm::PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        },
    ));
    // One datagram: 300 list requests, then a command that must be answered.
    let mut datagram = Vec::new();
    for seq in 0..300u32 {
        datagram.extend(backstep::link::gcs::gcs_frame(&list, seq as u8));
    }
    datagram.extend(backstep::link::gcs::gcs_frame(
        &command(apm::MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7]),
        44,
    ));
    gcs.send_raw(&datagram);
    let n = params::specs().len();
    let mut times: BTreeMap<u16, u32> = BTreeMap::new();
    let mut acked = false;
    gcs.collect_for(Duration::from_secs(2), |r| match &r.msg {
        Msg::Std(apm::MavMessage::PARAM_VALUE(v)) => {
            assert_eq!(usize::from(v.param_count), n);
            *times.entry(v.param_index).or_default() += 1;
        }
        Msg::Std(apm::MavMessage::COMMAND_ACK(a))
            if a.command == apm::MavCmd::MAV_CMD_NAV_TAKEOFF =>
        {
            acked = true;
        }
        _ => {}
    });
    assert!(acked, "the COMMAND_ACK was crowded out by the list burst");
    assert_eq!(times.len(), n, "the list is complete");
    assert!(
        times.values().all(|&t| t == 1),
        "the burst streamed the list more than once: {times:?}"
    );

    // A later request (a client retrying) gets the list again.
    std::thread::sleep(Duration::from_millis(300));
    gcs.send(list);
    let mut again = 0;
    let _ = gcs.wait_for(WAIT, |r| {
        if matches!(r.msg, Msg::Std(apm::MavMessage::PARAM_VALUE(_))) {
            again += 1;
        }
        (again == n).then_some(())
    });
    assert_eq!(again, n);
}

fn v1_frame(msg: &apm::MavMessage, seq: u8) -> Vec<u8> {
    let mut raw = MAVLinkV1MessageRaw::new();
    raw.serialize_message(
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: seq,
        },
        msg,
    );
    raw.raw_bytes().to_vec()
}

#[test]
fn a_mavlink1_client_is_answered_in_mavlink2_and_counted_on_the_link() {
    let dir = temp_dir("mav1");
    let mut gcs = Gcs::bind();
    let sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    // A client that is not in udp_out and speaks MAVLink 1 only.
    let client = UdpSocket::bind("127.0.0.1:0").expect("bind");
    client
        .set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let hb = apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        mavtype: apm::MavType::MAV_TYPE_GCS,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..apm::HEARTBEAT_DATA::default()
    });
    let list = apm::MavMessage::PARAM_REQUEST_LIST(apm::PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    });
    let frame = v1_frame(&hb, 0);
    assert_eq!(frame[0], 0xFE, "a MAVLink 1 frame");
    client.send_to(&frame, sitl.udp_addr).expect("send");
    client
        .send_to(&v1_frame(&list, 1), sitl.udp_addr)
        .expect("send");
    let n = params::specs().len();
    let mut values = 0;
    let mut heartbeat_v2 = false;
    let deadline = std::time::Instant::now() + WAIT;
    let mut buf = [0u8; 65536];
    while std::time::Instant::now() < deadline && !(heartbeat_v2 && values == n) {
        if let Ok((len, _)) = client.recv_from(&mut buf) {
            for r in backstep::link::dialect::decode_datagram(&buf[..len]).0 {
                assert_eq!(r.version, mavlink::MavlinkVersion::V2);
                match r.msg {
                    Msg::Std(apm::MavMessage::PARAM_VALUE(_)) => values += 1,
                    Msg::Std(apm::MavMessage::HEARTBEAT(_)) => heartbeat_v2 = true,
                    _ => {}
                }
            }
        }
    }
    assert!(heartbeat_v2, "the MAVLink 1 client gets no telemetry");
    assert_eq!(
        values, n,
        "the MAVLink 1 PARAM_REQUEST_LIST is not answered"
    );

    // Link state: this client and `gcs` (once it says something) are seen;
    // a TCP client too.
    gcs.send(Msg::Std(hb.clone()));
    let mut tcp = std::net::TcpStream::connect(sitl.tcp_addr.expect("tcp server")).expect("tcp");
    std::io::Write::write_all(&mut tcp, &backstep::link::gcs::gcs_frame(&Msg::Std(hb), 0))
        .expect("tcp write");
    let mut seen = 0;
    let deadline = std::time::Instant::now() + WAIT;
    while std::time::Instant::now() < deadline && seen != 3 {
        std::thread::sleep(Duration::from_millis(20));
        seen = sitl.link_stats.gcs_seen();
    }
    assert_eq!(seen, 3, "UDP v1 client + UDP gcs + TCP client");
    // Silent for longer than the window: none left.
    drop(tcp);
    let deadline = std::time::Instant::now() + backstep::link::gcs::GCS_SEEN_WINDOW * 2;
    while std::time::Instant::now() < deadline && seen != 0 {
        std::thread::sleep(Duration::from_millis(50));
        seen = sitl.link_stats.gcs_seen();
    }
    assert_eq!(
        seen, 0,
        "ground stations silent for the window still counted"
    );
}
