//! Floods with bounds (DESIGN.md §4 "Threads and time", §8): setpoints at
//! 10 kHz and PARAM_SETs at 1 kHz, with TCP clients past the cap and TCP
//! clients that never read, against an in-process `sitl` in real time. The
//! control loop keeps its rate and the setpoint-to-actuator latency stays
//! within a period or two; figures are printed for docs/mavlink-hardening.md.

mod link_support;

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use backstep::params::ParamSet;
use link_support::*;

/// How long the flood lasts.
const FLOOD: Duration = Duration::from_secs(10);
/// The setpoint rate of the flood (one frame per datagram).
const SETPOINT_HZ: u32 = 10_000;
/// The PARAM_SET rate of the flood (one frame per datagram).
const PARAM_SET_HZ: u32 = 1_000;
/// The senders' pacing: each tick's messages go at its start.
const TICK: Duration = Duration::from_millis(1);
/// Steps the loop may miss of LOOP_HZ × FLOOD on a shared 2-core machine.
const STEP_SHORTFALL: f64 = 0.05;
/// Late steps allowed, as a fraction of all steps. A step counts as late
/// when its frame is due before the last one finished, by any margin: on a
/// 2-core machine shared with builds a quiet run already has some (the
/// quiet second before the flood is printed for comparison).
const OVERRUN_FRACTION: f64 = 0.10;
/// Mean setpoint-arrival → actuator-command latency allowed.
const LATENCY_MEAN: Duration = Duration::from_millis(5);

#[test]
fn setpoint_and_param_set_floods_leave_the_loop_its_rate() {
    let dir = temp_dir("flood");
    let mut gcs = Gcs::bind();
    let sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    let loop_hz = f64::from(ParamSet::defaults().req("LOOP_HZ"));
    let tcp = sitl.tcp_addr.expect("a TCP server");
    // 12 TCP clients: 8 served (none of them ever reads), 4 refused
    let clients: Vec<_> = (0..12)
        .filter_map(|_| std::net::TcpStream::connect(tcp).ok())
        .collect();
    // a quiet second, for comparison
    std::thread::sleep(Duration::from_millis(500));
    let (q_steps, q_over) = (
        sitl.stats.steps.load(Ordering::Relaxed),
        sitl.stats.overruns.load(Ordering::Relaxed),
    );
    std::thread::sleep(Duration::from_secs(1));
    let quiet_steps = sitl.stats.steps.load(Ordering::Relaxed) - q_steps;
    let quiet_over = sitl.stats.overruns.load(Ordering::Relaxed) - q_over;
    let steps0 = sitl.stats.steps.load(Ordering::Relaxed);
    let over0 = sitl.stats.overruns.load(Ordering::Relaxed);
    let t0 = Instant::now();
    let vehicle = gcs.vehicle;
    let ((setpoints, setpoint_span), (sets, set_span)) = std::thread::scope(|s| {
        let params = s.spawn(|| {
            let mut g = Gcs::bind();
            g.vehicle = vehicle;
            paced(t0, PARAM_SET_HZ, |n| {
                g.send(param_set("ALPHA_MAX", 10.0 + (n % 13) as f32));
            })
        });
        let sent = paced(t0, SETPOINT_HZ, |_| gcs.send(setpoint(2.0, 0.0, 0.0)));
        (sent, params.join().expect("param thread"))
    });
    let wall = t0.elapsed().as_secs_f64();
    let setpoint_hz = setpoints as f64 / setpoint_span.as_secs_f64();
    let set_hz = sets as f64 / set_span.as_secs_f64();
    let steps = sitl.stats.steps.load(Ordering::Relaxed) - steps0;
    let overruns = sitl.stats.overruns.load(Ordering::Relaxed) - over0;
    let (count, mean, max) = sitl.stats.latency();
    eprintln!(
        "flood {wall:.1} s: {setpoints} setpoints ({:.1}/s), {sets} PARAM_SET ({:.1}/s), {} TCP clients; \
         {steps} steps ({:.0} Hz of {loop_hz}), {overruns} overruns, \
         latency over {count} setpoints: mean {mean:?}, max {max:?} \
         (quiet second before: {quiet_steps} steps, {quiet_over} overruns)",
        setpoint_hz,
        set_hz,
        clients.len(),
        steps as f64 / wall,
    );
    assert!(
        setpoint_hz >= f64::from(SETPOINT_HZ) && set_hz >= f64::from(PARAM_SET_HZ),
        "the senders fell short: {setpoint_hz:.0} setpoints/s, {set_hz:.0} PARAM_SET/s"
    );
    assert!(
        steps as f64 >= (1.0 - STEP_SHORTFALL) * loop_hz * FLOOD.as_secs_f64(),
        "the loop fell behind: {steps} steps"
    );
    assert!(
        (overruns as f64) <= OVERRUN_FRACTION * steps as f64,
        "{overruns} late steps of {steps}"
    );
    assert!(mean <= LATENCY_MEAN, "mean latency {mean:?}");
    drop(clients);
    sitl.stop().expect("clean stop");
}

/// Sends `hz` messages a second for [`FLOOD`] from `start`: each tick's
/// share at the tick's start, against absolute deadlines, so a late wake-up
/// is caught up and the count never falls behind `hz` × time. Returns the
/// number sent and when the last one was (the rate is their ratio).
fn paced(start: Instant, hz: u32, mut send: impl FnMut(u64)) -> (u64, Duration) {
    let per_tick = u64::from(hz) * TICK.as_nanos() as u64 / 1_000_000_000;
    let ticks = (FLOOD.as_nanos() / TICK.as_nanos()) as u64;
    let (mut n, mut last) = (0u64, Duration::ZERO);
    loop {
        let tick = (start.elapsed().as_nanos() / TICK.as_nanos()) as u64;
        if tick >= ticks {
            return (n, last);
        }
        while n < (tick + 1) * per_tick {
            send(n);
            n += 1;
        }
        last = start.elapsed();
        let next = start + TICK * u32::try_from(tick + 1).expect("ticks fit");
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
}
