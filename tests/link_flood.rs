//! Floods with bounds (DESIGN.md §4 "Threads and time", §8): setpoints at
//! 10 kHz and PARAM_SETs at 1 kHz, with TCP clients past the cap and TCP
//! clients that never read, against an in-process `sitl` in real time. The
//! control loop keeps its rate and the setpoint-to-actuator latency stays
//! within a period or two; figures are printed for docs/mavlink-hardening.md.

mod link_support;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use backstep::params::ParamSet;
use link_support::*;

/// How long the flood lasts.
const FLOOD: Duration = Duration::from_secs(10);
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
    let stop = AtomicBool::new(false);
    let steps0 = sitl.stats.steps.load(Ordering::Relaxed);
    let over0 = sitl.stats.overruns.load(Ordering::Relaxed);
    let t0 = Instant::now();
    let vehicle = gcs.vehicle;
    let (setpoints, sets) = std::thread::scope(|s| {
        let params = s.spawn(|| {
            let mut g = Gcs::bind();
            g.vehicle = vehicle;
            let mut n = 0u32;
            while !stop.load(Ordering::Relaxed) {
                g.send(param_set("ALPHA_MAX", 10.0 + (n % 13) as f32));
                n += 1;
                std::thread::sleep(Duration::from_millis(1));
            }
            n
        });
        let mut n = 0u64;
        let start = Instant::now();
        while start.elapsed() < FLOOD {
            // 10 per millisecond: 10 kHz
            for _ in 0..10 {
                gcs.send(setpoint(2.0, 0.0, 0.0));
                n += 1;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        stop.store(true, Ordering::Relaxed);
        (n, params.join().expect("param thread"))
    });
    let wall = t0.elapsed().as_secs_f64();
    let steps = sitl.stats.steps.load(Ordering::Relaxed) - steps0;
    let overruns = sitl.stats.overruns.load(Ordering::Relaxed) - over0;
    let (count, mean, max) = sitl.stats.latency();
    eprintln!(
        "flood {wall:.1} s: {:.0} setpoints/s, {:.0} PARAM_SET/s, {} TCP clients; \
         {steps} steps ({:.0} Hz of {loop_hz}), {overruns} overruns, \
         latency over {count} setpoints: mean {mean:?}, max {max:?} \
         (quiet second before: {quiet_steps} steps, {quiet_over} overruns)",
        setpoints as f64 / wall,
        f64::from(sets) / wall,
        clients.len(),
        steps as f64 / wall,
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
