//! A careless or hostile peer against an in-process `sitl` on free ports
//! (DESIGN.md §8): strangers crowding the UDP peers, stream rates pushed to
//! their limits, PARAM_SET bursts, false start bytes.

mod link_support;

use std::time::Duration;

use backstep::link::dialect::{apm, Msg};
use backstep::params::ParamSet;
use link_support::*;
use mavlink::MessageData;

const WAIT: Duration = Duration::from_secs(10);

fn interval(id: u32, interval_us: f32) -> Msg {
    command(
        apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// Drops what `gcs` has received and not read.
fn drain(gcs: &Gcs) {
    let mut buf = [0u8; 65536];
    gcs.sock.set_nonblocking(true).expect("nonblocking");
    while gcs.sock.recv_from(&mut buf).is_ok() {}
    gcs.sock.set_nonblocking(false).expect("blocking");
}

/// ATTITUDE messages `gcs` receives in the next `d`.
fn attitudes(gcs: &Gcs, d: Duration) -> usize {
    drain(gcs);
    let mut n = 0;
    gcs.collect_for(d, |r| {
        if matches!(r.msg, Msg::Std(apm::MavMessage::ATTITUDE(_))) {
            n += 1;
        }
    });
    n
}

/// A second ground station on the same vehicle, learned from its frames.
fn second_gcs(first: &Gcs) -> Gcs {
    let mut g = Gcs::bind();
    g.vehicle = first.vehicle;
    g.send(heartbeat());
    g
}

#[test]
fn the_configured_station_keeps_its_telemetry_when_strangers_crowd_in() {
    let dir = temp_dir("crowd");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    let strangers: Vec<Gcs> = (0..24).map(|_| second_gcs(&gcs)).collect();
    std::thread::sleep(Duration::from_millis(300));
    let n = attitudes(&gcs, Duration::from_secs(1));
    assert!(n >= 10, "the configured station got {n} ATTITUDE in 1 s");
    // the newest strangers are served too
    let last = strangers.last().expect("strangers");
    assert!(attitudes(last, Duration::from_secs(1)) >= 10);
}

#[test]
fn stream_rates_recover_and_message_intervals_are_the_requesting_links_alone() {
    let dir = temp_dir("rates");
    let parm = dir.join("p.parm");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &parm, Some(1.0), None);
    let sr = ParamSet::defaults().req("SR_ATTITUDE");
    assert_eq!(sr, 20.0, "the figures below assume SR_ATTITUDE 20");

    // PARAM_SET 0.01, then 20: back at 20 Hz at once
    for v in [0.01, 20.0] {
        gcs.send(param_set("SR_ATTITUDE", v));
        let echoed = gcs.wait_for(WAIT, |r| param_value_of(r, "SR_ATTITUDE"));
        assert_eq!(echoed, Some(v));
        std::thread::sleep(Duration::from_millis(200));
    }
    let n = attitudes(&gcs, Duration::from_secs(1));
    assert!(
        (15..=25).contains(&n),
        "{n} ATTITUDE in 1 s after SR 0.01 → 20"
    );

    // SET_MESSAGE_INTERVAL 10¹² µs, then 50 000 µs: 20 Hz at once
    let id = apm::ATTITUDE_DATA::ID;
    gcs.send(interval(id, 1e12));
    std::thread::sleep(Duration::from_millis(300));
    gcs.send(interval(id, 50_000.0));
    std::thread::sleep(Duration::from_millis(100));
    let n = attitudes(&gcs, Duration::from_secs(1));
    assert!(
        (15..=25).contains(&n),
        "{n} ATTITUDE in 1 s after 10¹² µs → 50 ms"
    );

    // a second station stops ATTITUDE for itself: the first keeps it
    let other = second_gcs(&gcs);
    let mut other = other;
    other.send(interval(id, -1.0));
    std::thread::sleep(Duration::from_millis(300));
    let (mine, theirs) = std::thread::scope(|s| {
        let h = s.spawn(|| attitudes(&other, Duration::from_secs(1)));
        (
            attitudes(&gcs, Duration::from_secs(1)),
            h.join().expect("join"),
        )
    });
    assert!(mine >= 15, "the first station got {mine}");
    assert_eq!(theirs, 0, "the station that stopped ATTITUDE got {theirs}");
    // a faster request is served to its link only
    other.send(interval(id, 10_000.0)); // 100 Hz
    std::thread::sleep(Duration::from_millis(300));
    let (mine, theirs) = std::thread::scope(|s| {
        let h = s.spawn(|| attitudes(&other, Duration::from_secs(1)));
        (
            attitudes(&gcs, Duration::from_secs(1)),
            h.join().expect("join"),
        )
    });
    assert!((15..=25).contains(&mine), "the first station got {mine}");
    assert!(theirs >= 80, "the 100 Hz station got {theirs}");

    // no parameter changed and nothing was saved
    gcs.send(param_read_name("SR_ATTITUDE"));
    assert_eq!(
        gcs.wait_for(WAIT, |r| param_value_of(r, "SR_ATTITUDE")),
        Some(20.0)
    );
    let saved = ParamSet::load_parm(&parm).expect("the file loads");
    assert_eq!(saved.get("SR_ATTITUDE"), Some(20.0));
}

/// The MESSAGE_INTERVAL answer for message `id` that `g` receives.
fn interval_answer(g: &Gcs, id: u32) -> Option<i32> {
    g.wait_for(WAIT, |r| match &r.msg {
        Msg::Std(apm::MavMessage::MESSAGE_INTERVAL(m)) if u32::from(m.message_id) == id => {
            Some(m.interval_us)
        }
        _ => None,
    })
}

#[test]
#[allow(deprecated)] // GET_MESSAGE_INTERVAL: superseded by REQUEST_MESSAGE, still sent
fn a_message_interval_query_answers_the_asking_links_own_rate_to_it_alone() {
    let dir = temp_dir("interval-query");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    let attitude = apm::ATTITUDE_DATA::ID;
    let get = |id: u32| {
        command(
            apm::MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL,
            [id as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    };
    let mut stopped = second_gcs(&gcs);
    let mut fresh = second_gcs(&gcs);
    gcs.send(interval(attitude, 25_000.0)); // 40 Hz, for the first station
    stopped.send(interval(attitude, -1.0));
    std::thread::sleep(Duration::from_millis(300));
    drain(&gcs);
    drain(&stopped);
    drain(&fresh);

    gcs.send(get(attitude));
    assert_eq!(interval_answer(&gcs, attitude), Some(25_000));
    stopped.send(get(attitude));
    assert_eq!(interval_answer(&stopped, attitude), Some(-1));
    // no request: SR_ATTITUDE's 20 Hz
    let sr_us = (1e6 / f64::from(ParamSet::defaults().req("SR_ATTITUDE"))).round() as i32;
    fresh.send(get(attitude));
    assert_eq!(interval_answer(&fresh, attitude), Some(sr_us));
    // HEARTBEAT's fixed 1 Hz; PARAM_VALUE is no stream
    let heartbeat = apm::HEARTBEAT_DATA::ID;
    fresh.send(get(heartbeat));
    assert_eq!(interval_answer(&fresh, heartbeat), Some(1_000_000));
    let param_value = apm::PARAM_VALUE_DATA::ID;
    fresh.send(get(param_value));
    assert_eq!(interval_answer(&fresh, param_value), Some(0));
    // REQUEST_MESSAGE of MESSAGE_INTERVAL, which supersedes the query
    fresh.send(command(
        apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [
            apm::MESSAGE_INTERVAL_DATA::ID as f32,
            attitude as f32,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
    ));
    assert_eq!(interval_answer(&fresh, attitude), Some(sr_us));
    let acked = fresh.wait_for(WAIT, |r| match &r.msg {
        Msg::Std(apm::MavMessage::COMMAND_ACK(a))
            if a.command == apm::MavCmd::MAV_CMD_REQUEST_MESSAGE =>
        {
            Some(a.result)
        }
        _ => None,
    });
    assert_eq!(acked, Some(apm::MavResult::MAV_RESULT_ACCEPTED));
    // the first station saw none of the others' answers
    let mut foreign = Vec::new();
    gcs.collect_for(Duration::from_millis(300), |r| {
        if let Msg::Std(apm::MavMessage::MESSAGE_INTERVAL(m)) = &r.msg {
            foreign.push(m.interval_us);
        }
    });
    assert!(foreign.is_empty(), "answers to other links: {foreign:?}");
}

#[test]
fn a_burst_of_param_sets_is_all_answered_and_the_file_agrees() {
    let dir = temp_dir("burst");
    let parm = dir.join("p.parm");
    let mut gcs = Gcs::bind();
    let sitl = start_sitl(&mut gcs, &parm, Some(1.0), None);
    // 400 sets in 50 datagrams of 8, answers read as they come (a reader
    // that falls behind loses datagrams in its own socket buffer)
    let value = |i: usize| 10.0 + (i % 7) as f32;
    let reader = gcs.sock.try_clone().expect("clone");
    let mut listener = Gcs::bind();
    listener.sock = reader;
    let answers = std::thread::scope(|s| {
        let h = s.spawn(|| {
            let mut answers = Vec::new();
            let _ = listener.wait_for(Duration::from_secs(20), |r| {
                if let Some(v) = param_value_of(r, "ALPHA_MAX") {
                    answers.push(v);
                }
                (answers.len() >= 400).then_some(())
            });
            answers
        });
        for d in 0..50 {
            let mut datagram = Vec::new();
            for k in 0..8 {
                let i = d * 8 + k;
                let m = param_set("ALPHA_MAX", value(i));
                datagram.extend(backstep::link::gcs::gcs_frame(&m, i as u8));
            }
            gcs.send_raw(&datagram);
        }
        h.join().expect("reader")
    });
    let dropped = sitl
        .link_stats
        .dropped_out
        .load(std::sync::atomic::Ordering::Relaxed);
    assert_eq!(
        answers.len(),
        400,
        "every PARAM_SET answered ({dropped} dropped on send)"
    );
    let last = value(399);
    assert_eq!(answers.last(), Some(&last));
    let saved = ParamSet::load_parm(&parm).expect("the file loads");
    assert_eq!(saved.get("ALPHA_MAX"), Some(last));
    gcs.send(param_read_name("ALPHA_MAX"));
    assert_eq!(
        gcs.wait_for(WAIT, |r| param_value_of(r, "ALPHA_MAX")),
        Some(last)
    );
}

#[test]
fn a_frame_behind_a_false_start_byte_is_answered() {
    let dir = temp_dir("resync");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    let mut datagram = vec![0xfd, 0xf0, 0x00];
    datagram.extend(backstep::link::gcs::gcs_frame(
        &param_read_name("LOOP_HZ"),
        0,
    ));
    gcs.send_raw(&datagram);
    assert_eq!(
        gcs.wait_for(WAIT, |r| param_value_of(r, "LOOP_HZ")),
        ParamSet::defaults().get("LOOP_HZ")
    );
}

#[test]
fn a_loop_rate_the_loop_cannot_keep_is_reported() {
    let dir = temp_dir("loophz");
    let parm = dir.join("p.parm");
    let mut p = ParamSet::defaults();
    p.set("LOOP_HZ", 20_000.0).expect("in the table's range");
    p.save_parm_atomic(&parm).expect("save");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &parm, Some(1.0), None);
    let text = gcs.wait_for(WAIT, |r| match &r.msg {
        Msg::Std(apm::MavMessage::STATUSTEXT(t)) => {
            backstep::link::dialect::char_array_str(&t.text).filter(|s| s.contains("LOOP_HZ"))
        }
        _ => None,
    });
    assert!(text.is_some(), "no STATUSTEXT about LOOP_HZ");
}
