//! A soak (DESIGN.md §4 "Threads and time", §8): one hour simulated at a
//! speedup against an in-process `sitl`, with a ground station that keeps
//! talking (heartbeats, setpoints, PARAM_SETs, reads), twenty TCP clients of
//! which the served ones never read, and the memory and the loop's pace
//! sampled all along. Nothing may grow with the hours flown: the resident
//! memory after the first simulated minutes stays within a bound to the end,
//! the loop keeps its pace (simulated seconds per wall second) from the
//! first quarter to the last,
//! and the vehicle still answers and streams at the end. Figures are printed
//! for docs/mavlink-hardening.md.

mod link_support;

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use backstep::link::dialect::{apm, Msg};
use backstep::params::ParamSet;
use link_support::*;

/// Simulated length of the soak.
const SOAK_S: f64 = 3600.0;
/// Multiple of real time it runs at (an hour in a minute).
const SPEEDUP: f64 = 60.0;
/// TCP clients connected through the soak (the vehicle serves its cap of
/// them and refuses the rest); none of them reads.
const TCP_CLIENTS: usize = 20;
/// Growth of the resident memory allowed from the end of the first tenth to
/// the end: a leak of one byte per control step (400 Hz: 1.4 MB an hour)
/// would take 1.4 MiB, a leaked telemetry frame per step far more. The bound
/// leaves room for allocator noise (arenas of the link's threads).
const RSS_GROWTH_BYTES: u64 = 4 * 1024 * 1024;
/// The loop's pace (simulated seconds per wall second) in the last quarter
/// may fall below that of the first quarter by this fraction at most: on a
/// shared 2-core machine the pace varies with the neighbours' load, a slowing
/// loop (a queue or a table that grows with time) falls further.
const PACE_DROP: f64 = 0.25;

/// This process's resident set size (bytes), from /proc/self/status.
fn rss_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let kib: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .expect("a VmRSS line");
    kib * 1024
}

/// One sample of the soak: wall seconds since its start, steps flown,
/// resident memory, and what the vehicle sent since the last sample.
#[derive(Debug, Clone, Copy)]
struct Sample {
    wall_s: f64,
    steps: u64,
    rss: u64,
    attitudes: usize,
    param_values: usize,
}

#[test]
fn an_hour_at_speedup_grows_neither_memory_nor_step_time() {
    let dir = temp_dir("soak");
    let mut gcs = Gcs::bind();
    let sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(SPEEDUP), Some(SOAK_S));
    let loop_hz = f64::from(ParamSet::defaults().req("LOOP_HZ"));
    let tcp = sitl.tcp_addr.expect("a TCP server");
    let clients: Vec<_> = (0..TCP_CLIENTS)
        .filter_map(|_| std::net::TcpStream::connect(tcp).ok())
        .collect();
    let wall_limit = Duration::from_secs_f64(SOAK_S / SPEEDUP * 3.0 + 30.0);
    let t0 = Instant::now();
    let mut samples = Vec::new();
    let mut n = 0u32;
    while !sitl.is_finished() {
        assert!(
            t0.elapsed() < wall_limit,
            "the soak did not end in {wall_limit:?}"
        );
        gcs.send(heartbeat());
        gcs.send(setpoint(3.0 + (n % 5) as f32, 0.0, 0.0));
        if n.is_multiple_of(10) {
            gcs.send(param_set("ALPHA_MAX", 20.0 + (n % 7) as f32));
        }
        n += 1;
        // drains the telemetry for 100 ms (the socket's own timeout bounds it)
        let (mut attitudes, mut param_values) = (0, 0);
        gcs.collect_for(Duration::from_millis(100), |r| match &r.msg {
            Msg::Std(apm::MavMessage::ATTITUDE(_)) => attitudes += 1,
            Msg::Std(apm::MavMessage::PARAM_VALUE(_)) => param_values += 1,
            _ => {}
        });
        samples.push(Sample {
            wall_s: t0.elapsed().as_secs_f64(),
            steps: sitl.stats.steps.load(Ordering::Relaxed),
            rss: rss_bytes(),
            attitudes,
            param_values,
        });
    }
    let steps = sitl.stats.steps.load(Ordering::Relaxed);
    let overruns = sitl.stats.overruns.load(Ordering::Relaxed);
    let summary = sitl.wait().expect("the soak ends cleanly");
    drop(clients);

    let expected_steps = SOAK_S * loop_hz;
    let at = |fraction: f64| samples[((samples.len() - 1) as f64 * fraction) as usize];
    let pace = |a: Sample, b: Sample| (b.steps - a.steps) as f64 / loop_hz / (b.wall_s - a.wall_s);
    let first_quarter = pace(at(0.0), at(0.25));
    let last_quarter = pace(at(0.75), at(1.0));
    let rss_settled = at(0.1).rss;
    let rss_end = samples.last().expect("samples").rss;
    let rss_max = samples.iter().map(|s| s.rss).max().unwrap_or(0);
    // what the last tenth (before the run's end) still brought
    let tail = &samples[samples.len() * 9 / 10..samples.len() - 1];
    let tail_attitudes: usize = tail.iter().map(|s| s.attitudes).sum();
    let tail_answers: usize = tail.iter().map(|s| s.param_values).sum();
    eprintln!(
        "soak {:.0} s simulated at {SPEEDUP}× in {:.1} s wall: {steps} steps of {expected_steps:.0}, \
         {overruns} late; pace {first_quarter:.1}× (first quarter) → {last_quarter:.1}× (last); \
         RSS {:.1} MiB after a tenth → {:.1} MiB at the end (max {:.1} MiB); {} TCP clients; \
         last tenth: {tail_attitudes} ATTITUDE, {tail_answers} PARAM_VALUE; summary {summary:?}",
        SOAK_S,
        t0.elapsed().as_secs_f64(),
        rss_settled as f64 / 1048576.0,
        rss_end as f64 / 1048576.0,
        rss_max as f64 / 1048576.0,
        TCP_CLIENTS,
    );
    assert!(
        samples.len() >= 20,
        "too few samples to judge the soak: {}",
        samples.len()
    );
    assert!(
        (steps as f64 - expected_steps).abs() <= 0.01 * expected_steps,
        "{steps} steps for {SOAK_S} s at {loop_hz} Hz"
    );
    // Late steps are printed, not bounded: at 60× a step is due every
    // 42 µs, and a step a few µs late (the scheduler, a neighbour's build)
    // counts; the pace above is what shows a loop that cannot keep up.
    assert!(
        last_quarter >= (1.0 - PACE_DROP) * first_quarter,
        "the loop slowed: {first_quarter:.1}× → {last_quarter:.1}×"
    );
    assert!(
        rss_end.saturating_sub(rss_settled) <= RSS_GROWTH_BYTES,
        "resident memory grew by {} bytes",
        rss_end - rss_settled
    );
    assert!(
        tail_attitudes > 0 && tail_answers > 0,
        "the last tenth brought {tail_attitudes} ATTITUDE and {tail_answers} PARAM_VALUE"
    );
}
