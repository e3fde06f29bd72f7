//! The bodies of `backstep sitl`, `backstep plant` and `backstep autopilot`
//! (main.rs only dispatches).

use std::io::IsTerminal;
use std::net::{SocketAddr, TcpListener};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use clap::Args;

use crate::link::plant_link::{PlantServeConfig, DEFAULT_PLANT_PORT};

use crate::link::gcs::LinkStats;

use super::runner::{RunConfig, StatusSnapshot};
use super::session::{self, AutopilotOptions, PlantProcessOptions, Session};

/// Pacing shared by the commands.
#[derive(Debug, Clone, Args)]
pub struct PacingArgs {
    /// Run at this multiple of real time (simulated time drives every timer).
    #[arg(long, default_value_t = 1.0, value_parser = positive_f64)]
    pub speedup: f64,
    /// Advance only as fast as the autopilot answers (no sleeping).
    #[arg(long)]
    pub lockstep: bool,
    /// Stop after this many simulated seconds.
    #[arg(long, value_parser = positive_f64)]
    pub duration: Option<f64>,
}

impl PacingArgs {
    fn run_config(&self) -> RunConfig {
        RunConfig {
            speedup: (!self.lockstep).then_some(self.speedup),
            duration_s: self.duration,
        }
    }
}

/// The autopilot's airframe, parameters and GCS endpoints.
#[derive(Debug, Clone, Args)]
pub struct VehicleArgs {
    /// Airframe: built-in `gam` or `ideal`, or a TOML file.
    #[arg(long, default_value = "gam")]
    pub airframe: String,
    /// The active parameter file (.parm): loaded at start when it exists,
    /// rewritten on every accepted PARAM_SET.
    #[arg(long, default_value = "backstep.parm")]
    pub params: PathBuf,
    /// Local UDP address for the GCS link (port 0: any free port).
    #[arg(long, default_value = "0.0.0.0:0")]
    pub udp_bind: SocketAddr,
    /// UDP peers that always get telemetry (repeatable); every peer that
    /// sends to us gets it too.
    #[arg(long, default_values_t = vec![SocketAddr::from(([127, 0, 0, 1], 14550))])]
    pub udp_out: Vec<SocketAddr>,
    /// TCP server port for ground stations (0: any free port).
    #[arg(long, default_value_t = 5760)]
    pub tcp_port: u16,
    /// TCP server bind address.
    #[arg(long, default_value = "0.0.0.0")]
    pub tcp_host: std::net::IpAddr,
    /// Refuse a parameter file with names the table does not know (they
    /// are skipped with a warning otherwise).
    #[arg(long)]
    pub strict: bool,
    /// MAVLink 2 signing key: a file holding the 32-byte secret as 64 hex
    /// characters (all zeros: signing off). With a key, unsigned or wrongly
    /// signed commands, parameter and mission messages and setpoints are
    /// refused and every frame sent is signed; SETUP_SIGNING over a signed
    /// link replaces the key and rewrites this file.
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
}

impl VehicleArgs {
    fn options(&self, run: RunConfig) -> AutopilotOptions {
        AutopilotOptions {
            airframe: self.airframe.clone(),
            parm_path: self.params.clone(),
            run,
            udp_bind: self.udp_bind,
            udp_out: self.udp_out.clone(),
            tcp_bind: Some(SocketAddr::new(self.tcp_host, self.tcp_port)),
            strict_params: self.strict,
            signing_key: self.signing_key.clone(),
        }
    }
}

/// `backstep sitl`
#[derive(Debug, Clone, Args)]
pub struct SitlArgs {
    #[command(flatten)]
    pub vehicle: VehicleArgs,
    #[command(flatten)]
    pub pacing: PacingArgs,
    /// Seed of the plant's noise (overrides the plant default).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write every plant sample to this CSV.
    #[arg(long)]
    pub trace: Option<PathBuf>,
}

/// `backstep autopilot`
#[derive(Debug, Clone, Args)]
pub struct AutopilotArgs {
    #[command(flatten)]
    pub vehicle: VehicleArgs,
    /// Address of the plant (`backstep plant` or an external simulator).
    #[arg(long, default_value_t = SocketAddr::from(([127, 0, 0, 1], DEFAULT_PLANT_PORT)))]
    pub plant: SocketAddr,
    /// Longest wait for the plant to accept the connection (s).
    #[arg(long, default_value_t = 10.0, value_parser = positive_f64)]
    pub connect_timeout: f64,
    /// Longest wait for a sensor frame (s).
    #[arg(long, default_value_t = 5.0, value_parser = positive_f64)]
    pub frame_timeout: f64,
}

/// `backstep plant`
#[derive(Debug, Clone, Args)]
pub struct PlantArgs {
    /// Airframe: built-in `gam` or `ideal`, or a TOML file.
    #[arg(long, default_value = "gam")]
    pub airframe: String,
    /// Parameter file: SIM_* options and LOOP_HZ (the frame rate).
    #[arg(long, default_value = "backstep.parm")]
    pub params: PathBuf,
    /// TCP address to listen on for the autopilot.
    #[arg(long, default_value_t = SocketAddr::from(([127, 0, 0, 1], DEFAULT_PLANT_PORT)))]
    pub listen: SocketAddr,
    #[command(flatten)]
    pub pacing: PacingArgs,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Longest wait for an actuator answer (s).
    #[arg(long, default_value_t = 5.0, value_parser = positive_f64)]
    pub answer_timeout: f64,
    /// Longest wait for the autopilot to connect (s).
    #[arg(long, default_value_t = 60.0, value_parser = positive_f64)]
    pub accept_timeout: f64,
    /// Write every plant sample to this CSV.
    #[arg(long)]
    pub trace: Option<PathBuf>,
}

fn positive_f64(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a positive number")),
    }
}

/// The stop flag the supervisor polls. Ctrl-C keeps its default action
/// (end the process); the flag is for callers that embed the commands.
fn stop_flag() -> Arc<AtomicBool> {
    Arc::new(AtomicBool::new(false))
}

fn print_connect_help(s: &Session, args: &VehicleArgs) {
    println!("{}", s.listening_line());
    println!("backstep: MAVLink vehicle up (system 1, component 1).");
    for peer in &args.udp_out {
        println!(
            "  telemetry to udp {peer}: mavproxy.py --master=udpin:0.0.0.0:{}   pymavlink: mavutil.mavlink_connection('udpin:0.0.0.0:{}')",
            peer.port(),
            peer.port()
        );
    }
    if let Some(t) = s.tcp_addr {
        println!(
            "  tcp server {t}: mavproxy.py --master=tcp:127.0.0.1:{}   pymavlink: mavutil.mavlink_connection('tcp:127.0.0.1:{}')",
            t.port(),
            t.port()
        );
    }
    println!(
        "  parameters: {} (rewritten on every accepted PARAM_SET)",
        args.params.display()
    );
}

/// The live status line: time, mode, α, β, p_s, airspeed, height and the
/// link state (ground stations heard from in the last few seconds, frames
/// in/out, drops).
pub fn status_line(s: &StatusSnapshot, link: &LinkStats) -> String {
    format!(
        " t {:8.2} s  {:8}{}  α {:6.2}°  β {:6.2}°  p_s {:7.2}°/s  V {:6.1} m/s  h {:7.1} m  link {} GCS ({} in/{} out, {} dropped, {} refused by signing)  overruns {}",
        s.time_s,
        s.mode.unwrap_or("-"),
        if s.armed { "" } else { " (disarmed)" },
        s.alpha_deg,
        s.beta_deg,
        s.ps_dps,
        s.airspeed_mps,
        s.altitude_m,
        link.gcs_seen(),
        link.frames_in.load(Ordering::Relaxed),
        link.frames_out.load(Ordering::Relaxed),
        link.dropped_out.load(Ordering::Relaxed),
        link.signing_refused.load(Ordering::Relaxed),
        s.overruns
    )
}

fn supervise(session: Session, stop: &AtomicBool) -> anyhow::Result<()> {
    let tty = std::io::stderr().is_terminal();
    while !session.is_finished() && !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(250));
        if tty {
            let s = session.stats.snapshot();
            eprint!("\r{}   ", status_line(&s, &session.link_stats));
        }
    }
    if tty {
        eprintln!();
    }
    let stats = session.stats.clone();
    let summary = session.stop()?;
    let (n, mean, max) = stats.latency();
    println!(
        "backstep: {} steps, {:.2} s simulated in {:.2} s wall ({:.1}x real time); setpoint->actuator latency over {n} setpoints: mean {:.3} ms, max {:.3} ms",
        summary.steps,
        summary.sim_time_s,
        summary.wall_time_s,
        summary.speed(),
        mean.as_secs_f64() * 1e3,
        max.as_secs_f64() * 1e3
    );
    Ok(())
}

/// `backstep sitl`
///
/// # Errors
/// Start-up failures (files, trim, sockets) and plant-link failures.
pub fn sitl(args: &SitlArgs) -> anyhow::Result<()> {
    let stop = stop_flag();
    let opts = args.vehicle.options(args.pacing.run_config());
    let session = session::start_sitl(&opts, args.seed, args.trace.as_deref())?;
    print_connect_help(&session, &args.vehicle);
    supervise(session, &stop)
}

/// `backstep autopilot`
///
/// # Errors
/// Start-up failures and plant-link failures (timeouts are reported clearly).
pub fn autopilot(args: &AutopilotArgs) -> anyhow::Result<()> {
    let stop = stop_flag();
    let opts = args.vehicle.options(RunConfig {
        speedup: None,
        duration_s: None,
    });
    let session = session::start_autopilot(
        &opts,
        args.plant,
        Duration::from_secs_f64(args.connect_timeout),
        Duration::from_secs_f64(args.frame_timeout),
    )?;
    print_connect_help(&session, &args.vehicle);
    match supervise(session, &stop) {
        // The plant ending its run is the normal end of an autopilot run.
        Err(e) if e.to_string().contains("closed the plant link") => {
            println!("backstep: plant closed the link; autopilot done");
            Ok(())
        }
        r => r,
    }
}

/// `backstep plant`
///
/// # Errors
/// Start-up failures, no autopilot in time, an answer timeout.
pub fn plant(args: &PlantArgs) -> anyhow::Result<()> {
    let listener = TcpListener::bind(args.listen)?;
    println!("LISTENING plant={}", listener.local_addr()?);
    let opts = PlantProcessOptions {
        airframe: args.airframe.clone(),
        parm_path: args.params.clone(),
        seed: args.seed,
        serve: PlantServeConfig {
            frame_hz: 400.0, // replaced by LOOP_HZ from the parameter file
            speedup: (!args.pacing.lockstep).then_some(args.pacing.speedup),
            duration_s: args.pacing.duration,
            answer_timeout: Duration::from_secs_f64(args.answer_timeout),
            accept_timeout: Duration::from_secs_f64(args.accept_timeout),
        },
        trace: args.trace.clone(),
    };
    let s = session::run_plant(&listener, &opts)?;
    println!(
        "backstep plant: {} frames, {:.2} s simulated in {:.2} s wall ({:.1}x real time)",
        s.frames,
        s.sim_time_s,
        s.wall_time_s,
        if s.wall_time_s > 0.0 {
            s.sim_time_s / s.wall_time_s
        } else {
            f64::INFINITY
        }
    );
    Ok(())
}

#[cfg(test)]
mod status_tests {
    use super::*;

    #[test]
    fn status_line_shows_mode_angles_and_link_state() {
        let s = StatusSnapshot {
            time_s: 1.5,
            mode: Some("AERO"),
            armed: true,
            alpha_deg: 4.25,
            beta_deg: -0.5,
            ps_dps: 12.0,
            ..StatusSnapshot::default()
        };
        let link = LinkStats::default();
        link.gcs_seen.store(2, Ordering::Relaxed);
        link.frames_in.store(17, Ordering::Relaxed);
        link.signing_refused.store(3, Ordering::Relaxed);
        let line = status_line(&s, &link);
        for part in [
            "AERO",
            "α   4.25°",
            "β  -0.50°",
            "p_s   12.00°/s",
            "link 2 GCS",
            "17 in",
            "3 refused by signing",
        ] {
            assert!(line.contains(part), "{part:?} missing from {line:?}");
        }
        link.gcs_seen.store(0, Ordering::Relaxed);
        assert!(status_line(&s, &link).contains("link 0 GCS"));
    }
}
