//! The control thread: one sensor frame -> one control step -> one answer,
//! on a monotonic schedule of simulated time (real time × speedup, or
//! lockstep). Network input arrives through the non-blocking [`ControlPorts`];
//! telemetry leaves the same way.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::link::dialect::apm;
use crate::link::gcs::ControlPorts;
use crate::link::param_server::statustext;
use crate::link::plant_link::{LinkError, Pacer, PlantLink};

use super::telemetry::{self, LoopHealth, SaturationReport, Scheduler};
use super::vehicle::Vehicle;

/// How the loop is paced.
#[derive(Debug, Clone, Copy)]
pub struct RunConfig {
    /// `None`: lockstep (as fast as plant and autopilot go); `Some(x)`: x × real time.
    pub speedup: Option<f64>,
    /// Stop after this much simulated time.
    pub duration_s: Option<f64>,
}

/// What the terminal status line and the tests read.
#[derive(Debug, Clone, Default)]
pub struct StatusSnapshot {
    pub time_s: f64,
    pub mode: Option<&'static str>,
    pub armed: bool,
    pub alpha_deg: f64,
    pub beta_deg: f64,
    pub ps_dps: f64,
    pub airspeed_mps: f64,
    pub altitude_m: f64,
    pub steps: u64,
    pub overruns: u64,
}

/// Counters shared with the outside.
#[derive(Debug, Default)]
pub struct RunStats {
    pub steps: AtomicU64,
    pub overruns: AtomicU64,
    pub latency_count: AtomicU64,
    pub latency_sum_ns: AtomicU64,
    pub latency_max_ns: AtomicU64,
    pub status: Mutex<StatusSnapshot>,
}

impl RunStats {
    fn record_latency(&self, d: Duration) {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.latency_count.fetch_add(1, Ordering::Relaxed);
        self.latency_sum_ns.fetch_add(ns, Ordering::Relaxed);
        self.latency_max_ns.fetch_max(ns, Ordering::Relaxed);
    }

    /// (count, mean, max) of setpoint-arrival -> actuator-command latency.
    pub fn latency(&self) -> (u64, Duration, Duration) {
        let n = self.latency_count.load(Ordering::Relaxed);
        let sum = self.latency_sum_ns.load(Ordering::Relaxed);
        let max = self.latency_max_ns.load(Ordering::Relaxed);
        let mean = sum.checked_div(n).unwrap_or(0);
        (n, Duration::from_nanos(mean), Duration::from_nanos(max))
    }

    pub fn snapshot(&self) -> StatusSnapshot {
        match self.status.lock() {
            Ok(s) => s.clone(),
            Err(p) => p.into_inner().clone(),
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub steps: u64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
}

impl RunSummary {
    /// Simulated seconds per wall second.
    pub fn speed(&self) -> f64 {
        if self.wall_time_s > 0.0 {
            self.sim_time_s / self.wall_time_s
        } else {
            f64::INFINITY
        }
    }
}

/// Runs the loop until `stop`, the duration, or a link error.
///
/// # Errors
/// The plant link failed (timeout, closed, I/O).
pub fn run(
    link: &mut dyn PlantLink,
    vehicle: &mut Vehicle,
    ports: &ControlPorts,
    cfg: RunConfig,
    stop: &AtomicBool,
    stats: &RunStats,
) -> Result<RunSummary, LinkError> {
    let paced = cfg.speedup.is_some() && !link.remote_paced();
    let mut pacer = Pacer::new(if paced { cfg.speedup } else { None });
    let mut sched = Scheduler::new(vehicle.params());
    let started = Instant::now();
    let mut health = LoopHealth::default();
    let mut saturation = SaturationReport::default();
    let mut busy_ns_avg = 0.0f64;
    let mut last_overrun_report_s = f64::NEG_INFINITY;
    let mut reported_overruns = 0u64;
    let mut last_status = Instant::now() - Duration::from_secs(1);
    let mut steps = 0u64;
    let mut sim_time_s = 0.0;
    link.apply_params(vehicle.params());
    while !stop.load(Ordering::Relaxed) {
        let frame = link.recv_sensors()?;
        let t_s = frame.state.time_usec as f64 * 1e-6;
        sim_time_s = t_s;
        let loop_hz = vehicle.loop_hz();
        if cfg.duration_s.is_some_and(|d| t_s >= d - 0.5 / loop_hz) {
            break;
        }
        let work_start = Instant::now();

        // Network input, between two steps (never waits).
        if let Some(p) = ports.inbox.take_params() {
            if let Some(at_s) = link.apply_params(&p) {
                // where a ground station's maneuver meets `backstep fly`'s
                // noise: that of a flight started at this time
                let text = format!(
                    "noise of SIM_SEED {} from t = {at_s:.4} s",
                    p.num("SIM_SEED")
                );
                tracing::info!("{text}");
                for m in statustext(apm::MavSeverity::MAV_SEVERITY_INFO, &text) {
                    ports.send_reply(m);
                }
            }
            sched.set_rates(&p);
            vehicle.apply_params(p);
        }
        if let Some(r) = ports.inbox.take_link_rates() {
            sched.set_requested(r);
        }
        let setpoint = ports.inbox.take_setpoint();
        if let Some(sp) = &setpoint {
            vehicle.on_setpoint(&sp.data);
        }
        if let Some(m) = ports.inbox.take_manual() {
            vehicle.on_manual(m);
        }
        if let Some(plan) = ports.inbox.take_mission() {
            vehicle.on_mission(plan);
        }
        while let Ok(req) = ports.requests.try_recv() {
            vehicle.on_request(req);
        }

        let result = *vehicle.step(&frame);
        if let Some(sp) = &setpoint {
            stats.record_latency(sp.received.elapsed());
        }
        link.send_actuators(&vehicle.answer(&result))?;
        steps += 1;
        stats.steps.store(steps, Ordering::Relaxed);

        for m in vehicle.take_outbox() {
            ports.send_reply(m);
        }
        health.dropped_out = ports.stats.dropped_out.load(Ordering::Relaxed);
        health.bad_datagrams = ports.stats.bad_datagrams.load(Ordering::Relaxed);
        for text in saturation.news(&telemetry::error_counters(&health, vehicle)) {
            tracing::warn!("{text}");
            for m in statustext(apm::MavSeverity::MAV_SEVERITY_WARNING, &text) {
                ports.send_reply(m);
            }
        }
        let mut ids = sched.due(t_s);
        ids.extend(vehicle.take_requested());
        for id in ids {
            if let Some(m) = telemetry::build(id, &result, vehicle, &health) {
                ports.send(m);
            }
        }

        let busy = work_start.elapsed().as_secs_f64();
        busy_ns_avg += (busy - busy_ns_avg) * 0.01;
        health.load_permille = (busy_ns_avg * loop_hz * 1000.0).min(65_535.0) as u16;

        if last_status.elapsed() > Duration::from_millis(100) {
            last_status = Instant::now();
            if let Ok(mut s) = stats.status.lock() {
                *s = StatusSnapshot {
                    time_s: t_s,
                    mode: Some(vehicle.mode().name()),
                    armed: vehicle.armed(),
                    alpha_deg: result.sensors.alpha_rad.to_degrees(),
                    beta_deg: result.sensors.beta_rad.to_degrees(),
                    ps_dps: crate::control::frames::body_to_stab_rates(
                        result.sensors.alpha_rad,
                        &result.sensors.omega_body_radps.into(),
                    )
                    .x
                    .to_degrees(),
                    airspeed_mps: result.sensors.airspeed_mps,
                    altitude_m: result.sensors.altitude_m,
                    steps,
                    overruns: health.overruns,
                };
            }
        }

        // Monotonic schedule: the next frame is due at its simulated time.
        let late_s = pacer.wait_until(t_s + 1.0 / loop_hz);
        if late_s > 0.0 {
            health.overruns += 1;
            stats.overruns.store(health.overruns, Ordering::Relaxed);
            if t_s - last_overrun_report_s >= 5.0 {
                last_overrun_report_s = t_s;
                let new = health.overruns - reported_overruns;
                reported_overruns = health.overruns;
                // named after the parameter to change: a LOOP_HZ this
                // machine cannot keep shows as steps late at every report
                let text = format!(
                    "LOOP_HZ {loop_hz} not kept: {new} late steps (total {}), last {:.2} ms late",
                    health.overruns,
                    late_s * 1e3
                );
                tracing::warn!("{text}");
                for m in statustext(apm::MavSeverity::MAV_SEVERITY_WARNING, &text) {
                    ports.send_reply(m);
                }
            }
        }
    }
    Ok(RunSummary {
        steps,
        sim_time_s,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}
