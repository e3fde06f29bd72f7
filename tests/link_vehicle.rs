//! The vehicle over MAVLink against an in-process `sitl` on free ports:
//! heartbeat, commands, hostile bytes, the setpoint-loss failsafe.

mod link_support;

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use backstep::link::dialect::{self, apm, char_array_str, Msg};
use link_support::*;

const WAIT: Duration = Duration::from_secs(10);

fn heartbeat(r: &dialect::Received) -> Option<apm::HEARTBEAT_DATA> {
    match &r.msg {
        Msg::Std(apm::MavMessage::HEARTBEAT(h)) if r.header.system_id == 1 => Some(h.clone()),
        _ => None,
    }
}

#[test]
fn heartbeat_arrives_from_system_1_as_a_fixed_wing_in_aero() {
    let dir = temp_dir("hb");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    let (hb, header) = gcs
        .wait_for(WAIT, |r| heartbeat(r).map(|h| (h, r.header)))
        .expect("a HEARTBEAT within 10 s");
    assert_eq!(header.component_id, 1);
    assert_eq!(hb.mavtype, apm::MavType::MAV_TYPE_FIXED_WING);
    assert_eq!(hb.custom_mode, 1, "starts in AERO");
    assert!(hb
        .base_mode
        .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
}

#[test]
fn unsupported_command_is_acked_unsupported_and_bad_arguments_denied() {
    let dir = temp_dir("cmd");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    let ack_of = |gcs: &Gcs, c: apm::MavCmd| {
        gcs.wait_for(WAIT, |r| match &r.msg {
            Msg::Std(apm::MavMessage::COMMAND_ACK(a)) if a.command == c => Some(a.result),
            _ => None,
        })
    };
    gcs.send(command(apm::MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7]));
    assert_eq!(
        ack_of(&gcs, apm::MavCmd::MAV_CMD_NAV_TAKEOFF),
        Some(apm::MavResult::MAV_RESULT_UNSUPPORTED)
    );
    gcs.send(command(
        apm::MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(
        ack_of(&gcs, apm::MavCmd::MAV_CMD_DO_SET_MODE),
        Some(apm::MavResult::MAV_RESULT_DENIED)
    );
    gcs.send(command(
        apm::MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        [0.0, f32::NAN, -1.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(
        ack_of(&gcs, apm::MavCmd::MAV_CMD_DO_CHANGE_SPEED),
        Some(apm::MavResult::MAV_RESULT_DENIED)
    );
    gcs.send(command(
        apm::MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        [0.0, 180.0, -1.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(
        ack_of(&gcs, apm::MavCmd::MAV_CMD_DO_CHANGE_SPEED),
        Some(apm::MavResult::MAV_RESULT_ACCEPTED)
    );
    gcs.send(command(
        apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    let caps = gcs
        .wait_for(WAIT, |r| match &r.msg {
            Msg::Std(apm::MavMessage::AUTOPILOT_VERSION(v)) => Some(v.capabilities),
            _ => None,
        })
        .expect("AUTOPILOT_VERSION");
    assert!(
        caps.contains(apm::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
    );
}

#[test]
fn garbage_truncated_frames_and_bad_crcs_do_not_disturb_the_loop() {
    let dir = temp_dir("garbage");
    let mut gcs = Gcs::bind();
    let sitl = start_sitl(&mut gcs, &dir.join("p.parm"), None, None);
    let good = backstep::link::gcs::gcs_frame(&param_read_name("LOOP_HZ"), 1);
    let mut bad_crc = good.clone();
    let n = bad_crc.len();
    bad_crc[n - 1] ^= 0x5a;
    let mut rng = 0x1234_5678_u32;
    let steps_before = sitl.stats.steps.load(Ordering::Relaxed);
    let t0 = Instant::now();
    for i in 0..3000 {
        let len = 1 + (i % 300);
        let junk: Vec<u8> = (0..len)
            .map(|_| {
                rng ^= rng << 13;
                rng ^= rng >> 17;
                rng ^= rng << 5;
                // Plenty of start markers, so the decoder keeps trying.
                if rng.is_multiple_of(7) {
                    0xfd
                } else {
                    (rng >> 8) as u8
                }
            })
            .collect();
        gcs.send_raw(&junk);
        gcs.send_raw(&good[..good.len() / 2]);
        gcs.send_raw(&bad_crc);
    }
    let flood = t0.elapsed();
    // The loop kept stepping through the flood and still answers.
    std::thread::sleep(Duration::from_millis(200));
    let steps_after = sitl.stats.steps.load(Ordering::Relaxed);
    assert!(
        steps_after > steps_before + 100,
        "loop stalled: {steps_before} -> {steps_after} in {flood:?}"
    );
    // UDP may lose a datagram when this test's socket is behind on a lockstep
    // telemetry stream; a ground station retries, and so does this test.
    let answered = (0..5).any(|_| {
        gcs.send(param_read_name("LOOP_HZ"));
        gcs.wait_for(Duration::from_secs(2), |r| param_value_of(r, "LOOP_HZ"))
            .is_some()
    });
    assert!(answered, "no answer to a parameter read after the flood");
    let hb = gcs
        .wait_for(WAIT, heartbeat)
        .expect("heartbeat after the flood");
    assert_eq!(hb.custom_mode, 1, "still AERO: no failsafe, no mode change");
    // The kernel may drop part of a 9000-datagram burst; what arrived was seen
    // and rejected, not absorbed silently.
    let rejected = sitl.link_stats.bad_datagrams.load(Ordering::Relaxed);
    assert!(rejected > 100, "only {rejected} hostile datagrams counted");
}

#[test]
fn a_setpoint_stream_that_stops_triggers_failsafe() {
    let dir = temp_dir("fs");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(2.0), None);
    // Stream for two seconds (wall), then go silent.
    let mut modes = Vec::new();
    let end = Instant::now() + Duration::from_secs(2);
    while Instant::now() < end {
        gcs.send(setpoint(4.0, 0.0, 0.0));
        gcs.collect_for(Duration::from_millis(20), |r| {
            if let Some(h) = heartbeat(r) {
                modes.push(h.custom_mode);
            }
        });
    }
    assert!(!modes.is_empty(), "heartbeats while streaming");
    assert!(
        modes.iter().all(|&m| m == 1),
        "streaming keeps AERO: {modes:?}"
    );
    let mut text = None;
    let hb = gcs.wait_for(WAIT, |r| {
        if let Msg::Std(apm::MavMessage::STATUSTEXT(s)) = &r.msg {
            let t = char_array_str(&s.text).unwrap_or_default();
            if t.contains("setpoint stream lost") {
                text = Some(t);
            }
        }
        heartbeat(r).filter(|h| h.custom_mode == 2)
    });
    let hb = hb.expect("HEARTBEAT in FAILSAFE after the stream stopped");
    assert_eq!(hb.system_status, apm::MavState::MAV_STATE_CRITICAL);
    assert!(text.is_some(), "a STATUSTEXT says why");
}

#[test]
fn a_tcp_client_that_never_reads_stalls_neither_the_loop_nor_other_clients() {
    let dir = temp_dir("slow");
    let mut gcs = Gcs::bind();
    let sitl = start_sitl(&mut gcs, &dir.join("p.parm"), None, None);
    let tcp = sitl.tcp_addr.expect("tcp server");
    // Connects, asks for the parameter list over and over, never reads.
    let mut silent = std::net::TcpStream::connect(tcp).expect("connect");
    let list = backstep::link::gcs::gcs_frame(
        &Msg::Std(apm::MavMessage::PARAM_REQUEST_LIST(
            apm::PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
            },
        )),
        0,
    );
    for _ in 0..50 {
        use std::io::Write;
        let _ = silent.write_all(&list);
    }
    let s0 = sitl.stats.steps.load(Ordering::Relaxed);
    std::thread::sleep(Duration::from_millis(1500));
    let s1 = sitl.stats.steps.load(Ordering::Relaxed);
    assert!(
        s1 > s0 + 1000,
        "loop stalled behind a silent TCP client: {s0} -> {s1}"
    );
    // A second TCP client and the UDP client are still served.
    let other = std::net::TcpStream::connect(tcp).expect("connect 2");
    other
        .set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let mut reader = mavlink::MavlinkReader::new(other.try_clone().expect("clone"));
    let deadline = Instant::now() + WAIT;
    let mut got_hb = false;
    while Instant::now() < deadline && !got_hb {
        if let Ok(Some(r)) = dialect::read_one(&mut reader) {
            got_hb = heartbeat(&r).is_some();
        }
    }
    assert!(got_hb, "second TCP client got no HEARTBEAT");
    assert!(
        gcs.wait_for(WAIT, heartbeat).is_some(),
        "UDP client starved"
    );
    drop(silent);
}
