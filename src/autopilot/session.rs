//! Starting the pieces: `backstep sitl` (plant + autopilot in one process),
//! `backstep autopilot` (autopilot against a plant on TCP 4560) and
//! `backstep plant` (the plant serving TCP 4560).

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::Context;
use backstep_sitl::{Airframe, TrimCondition};

use crate::link::gcs::{self, GcsConfig, GcsLink};
use crate::link::plant_link::{
    serve_plant, InProcessLink, LinkError, PlantLink, PlantRunSummary, PlantServeConfig,
    TcpPlantClient,
};
use crate::params::ParamSet;

use super::plant_adapter::{
    controller_model, load_airframe, trace_line, SitlPlant, TracedPlant, DEFAULT_TRIM, TRACE_HEADER,
};
use super::runner::{self, RunConfig, RunStats, RunSummary};
use super::vehicle::Vehicle;

/// The active parameter set: the `.parm` file when it exists (a corrupt one
/// is an error, never replaced), the table defaults otherwise. Names the
/// table does not know are skipped with a warning, or with `strict` refuse
/// the file.
///
/// # Errors
/// The file exists but cannot be read or parsed (message names file and line).
pub fn load_params(path: &Path, strict: bool) -> anyhow::Result<ParamSet> {
    if !path.exists() {
        return Ok(ParamSet::defaults());
    }
    if strict {
        ParamSet::load_parm_with(path, crate::params::UnknownNames::Refuse)
            .map(|(p, _)| p)
            .map_err(|e| anyhow::anyhow!("{e} (--strict)"))
    } else {
        ParamSet::load_parm(path).map_err(|e| anyhow::anyhow!("{e}"))
    }
}

/// The vehicle whose controller's model is the airframe file of `af`,
/// with `params`; its trim (FAILSAFE α, trim commands, airspeed target) is
/// that model's at `cond`, whatever plant it flies against.
pub(crate) fn vehicle_for(
    af: &Airframe,
    params: ParamSet,
    cond: &TrimCondition,
) -> anyhow::Result<Vehicle> {
    Vehicle::new(controller_model(af)?, params, cond)
}

/// Options shared by `sitl` and `autopilot`.
#[derive(Debug, Clone)]
pub struct AutopilotOptions {
    pub airframe: String,
    pub parm_path: PathBuf,
    pub run: RunConfig,
    pub udp_bind: SocketAddr,
    pub udp_out: Vec<SocketAddr>,
    pub tcp_bind: Option<SocketAddr>,
    /// refuse a `.parm` file with names the table does not know
    pub strict_params: bool,
    /// MAVLink 2 signing key file (`--signing-key`): 64 hex characters
    pub signing_key: Option<PathBuf>,
}

/// The GCS link's signing: the key from `key_file` (zeros: off), the
/// timestamp kept beside the `.parm` file.
///
/// # Errors
/// The key file cannot be read or does not hold a key.
pub fn signing_setup(
    key_file: Option<&Path>,
    parm_path: &Path,
) -> anyhow::Result<gcs::SigningSetup> {
    let key = match key_file {
        Some(p) => crate::link::signing::SigningKey::load(p)?,
        None => None,
    };
    Ok(gcs::SigningSetup {
        key,
        key_file: key_file.map(Path::to_path_buf),
        timestamp_file: Some(crate::link::signing::timestamp_path(parm_path)),
    })
}

/// A running autopilot (with its GCS link and, for `sitl`, the plant).
pub struct Session {
    pub udp_addr: SocketAddr,
    pub tcp_addr: Option<SocketAddr>,
    pub stats: Arc<RunStats>,
    pub link_stats: Arc<gcs::LinkStats>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<RunSummary, LinkError>>>,
    gcs: Option<GcsLink>,
}

impl Session {
    /// The machine-readable line tests and scripts wait for.
    pub fn listening_line(&self) -> String {
        let tcp = self
            .tcp_addr
            .map_or_else(|| "none".to_string(), |a| a.to_string());
        format!("LISTENING udp={} tcp={tcp}", self.udp_addr)
    }

    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(JoinHandle::is_finished)
    }

    /// Stops the loop and the link; returns how the run went.
    ///
    /// # Errors
    /// The plant link failed during the run.
    pub fn stop(mut self) -> anyhow::Result<RunSummary> {
        self.stop.store(true, Ordering::Relaxed);
        self.join()
    }

    /// Waits for the run to end by itself (duration or link error).
    ///
    /// # Errors
    /// The plant link failed during the run.
    pub fn wait(mut self) -> anyhow::Result<RunSummary> {
        self.join()
    }

    fn join(&mut self) -> anyhow::Result<RunSummary> {
        let r = match self.thread.take() {
            Some(t) => match t.join() {
                Ok(r) => r.map_err(anyhow::Error::from),
                Err(_) => Err(anyhow::anyhow!("control thread panicked")),
            },
            None => Err(anyhow::anyhow!("already stopped")),
        };
        if let Some(g) = self.gcs.take() {
            g.stop();
        }
        r
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if self.thread.is_some() {
            let _ = self.join();
        }
    }
}

fn start_session(
    opts: &AutopilotOptions,
    params: ParamSet,
    mut vehicle: Vehicle,
    make_link: impl FnOnce() -> anyhow::Result<Box<dyn PlantLink>> + Send + 'static,
) -> anyhow::Result<Session> {
    let signing = signing_setup(opts.signing_key.as_deref(), &opts.parm_path)?;
    if signing.key.is_some() {
        tracing::info!("MAVLink 2 signing on: unsigned commands, parameters, missions and setpoints are refused");
    }
    let (link, ports) = gcs::start(
        GcsConfig {
            udp_bind: opts.udp_bind,
            udp_out: opts.udp_out.clone(),
            tcp_bind: opts.tcp_bind,
            parm_path: Some(opts.parm_path.clone()),
            signing,
        },
        params,
    )
    .context("starting the GCS link")?;
    let stop = Arc::new(AtomicBool::new(false));
    let stats = Arc::new(RunStats::default());
    let run_cfg = opts.run;
    let (stop2, stats2) = (stop.clone(), stats.clone());
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<anyhow::Result<()>>();
    let thread = std::thread::Builder::new()
        .name("control".into())
        .spawn(move || {
            let mut plant_link = match make_link() {
                Ok(l) => {
                    let _ = ready_tx.send(Ok(()));
                    l
                }
                Err(e) => {
                    let msg = e.to_string();
                    let _ = ready_tx.send(Err(e));
                    return Err(LinkError::Timeout(msg));
                }
            };
            runner::run(
                plant_link.as_mut(),
                &mut vehicle,
                &ports,
                run_cfg,
                &stop2,
                &stats2,
            )
        })?;
    match ready_rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => {
            let _ = thread.join();
            return Err(e);
        }
        Err(_) => anyhow::bail!("control thread ended before starting"),
    }
    Ok(Session {
        udp_addr: link.udp_addr,
        tcp_addr: link.tcp_addr,
        stats,
        link_stats: link.stats.clone(),
        stop,
        thread: Some(thread),
        gcs: Some(link),
    })
}

/// `backstep sitl`: trims the plant, runs it with the autopilot in one
/// process and serves MAVLink.
///
/// # Errors
/// Bad airframe or parameter file, no trim, a socket that cannot be bound.
pub fn start_sitl(
    opts: &AutopilotOptions,
    seed: Option<u64>,
    trace: Option<&Path>,
) -> anyhow::Result<Session> {
    let af = load_airframe(&opts.airframe)?;
    let params = load_params(&opts.parm_path, opts.strict_params)?;
    let plant = SitlPlant::new(af.clone(), seed, &params, &DEFAULT_TRIM).context("plant")?;
    let plant = TracedPlant::new(plant, trace).context("trace file")?;
    let frame_hz = params.num("LOOP_HZ");
    let vehicle = vehicle_for(&af, params.clone(), &DEFAULT_TRIM)?;
    start_session(opts, params, vehicle, move || {
        Ok(Box::new(InProcessLink::new(plant, frame_hz)) as Box<dyn PlantLink>)
    })
}

/// The parameters and the vehicle of `backstep autopilot`: its model (and
/// so its trim) is the `--airframe` file's, whatever plant answers on TCP.
///
/// # Errors
/// Bad airframe or parameter file, no trim of the model.
fn autopilot_vehicle(opts: &AutopilotOptions) -> anyhow::Result<(ParamSet, Vehicle)> {
    let af = load_airframe(&opts.airframe)?;
    let params = load_params(&opts.parm_path, opts.strict_params)?;
    let vehicle = vehicle_for(&af, params.clone(), &DEFAULT_TRIM)?;
    Ok((params, vehicle))
}

/// `backstep autopilot`: the autopilot against a plant listening on TCP.
///
/// # Errors
/// As [`start_sitl`], or no plant listening within `connect_timeout`.
pub fn start_autopilot(
    opts: &AutopilotOptions,
    plant_addr: SocketAddr,
    connect_timeout: Duration,
    frame_timeout: Duration,
) -> anyhow::Result<Session> {
    let (params, vehicle) = autopilot_vehicle(opts)?;
    start_session(opts, params, vehicle, move || {
        let c = TcpPlantClient::connect(plant_addr, connect_timeout, frame_timeout)?;
        Ok(Box::new(c) as Box<dyn PlantLink>)
    })
}

/// Options of `backstep plant`.
#[derive(Debug, Clone)]
pub struct PlantProcessOptions {
    pub airframe: String,
    pub parm_path: PathBuf,
    pub seed: Option<u64>,
    pub serve: PlantServeConfig,
    pub trace: Option<PathBuf>,
}

/// `backstep plant`: serves the plant on `listener` to one autopilot.
///
/// # Errors
/// Bad airframe or parameters, no trim, no autopilot or no answer in time.
pub fn run_plant(
    listener: &TcpListener,
    opts: &PlantProcessOptions,
) -> anyhow::Result<PlantRunSummary> {
    use std::io::Write;
    let af = load_airframe(&opts.airframe)?;
    let params = load_params(&opts.parm_path, false)?;
    let mut plant = SitlPlant::new(af, opts.seed, &params, &DEFAULT_TRIM).context("plant")?;
    let mut trace = match &opts.trace {
        Some(p) => {
            let mut w = std::io::BufWriter::new(std::fs::File::create(p).context("trace file")?);
            writeln!(w, "{TRACE_HEADER}")?;
            Some(w)
        }
        None => None,
    };
    let mut cfg = opts.serve.clone();
    cfg.frame_hz = params.num("LOOP_HZ");
    let summary = serve_plant(listener, &mut plant, &cfg, |s| {
        if let Some(w) = trace.as_mut() {
            let _ = writeln!(w, "{}", trace_line(s));
        }
    })?;
    if let Some(w) = trace.as_mut() {
        w.flush()?;
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::vehicle::Mode;
    use crate::control::ControllerModel;
    use crate::link::hil;
    use crate::link::plant_link::PlantModel;

    fn options(airframe: &Path, dir: &Path) -> AutopilotOptions {
        AutopilotOptions {
            airframe: airframe.display().to_string(),
            parm_path: dir.join("none.parm"),
            run: RunConfig {
                speedup: None,
                duration_s: None,
            },
            udp_bind: "127.0.0.1:0".parse().expect("addr"),
            udp_out: Vec::new(),
            tcp_bind: None,
            strict_params: false,
            signing_key: None,
        }
    }

    /// `backstep autopilot --airframe FILE` against the built-in GAM plant,
    /// FILE a GAM with 20 % more mass: the vehicle's trim — the α it holds
    /// in FAILSAFE — is the trim of FILE's model, not the plant's.
    #[test]
    fn autopilot_trims_on_its_own_airframe_file_not_the_plant() {
        const SAME_RAD: f64 = 1e-12;
        const DIFFERENT_RAD: f64 = 1e-3;
        let dir = tempfile::tempdir().expect("tempdir");
        let gam = backstep_airframe::Airframe::builtin_text("gam").expect("gam");
        assert!(gam.contains("mass_kg = 9100.0"));
        let heavy_path = dir.path().join("heavy.toml");
        std::fs::write(
            &heavy_path,
            gam.replace("mass_kg = 9100.0", "mass_kg = 10920.0"),
        )
        .expect("write");

        let (_, mut vehicle) =
            autopilot_vehicle(&options(&heavy_path, dir.path())).expect("vehicle");
        let cond = DEFAULT_TRIM;
        let model_alpha = |af: &backstep_airframe::Airframe| {
            ControllerModel::from_airframe(af)
                .expect("model")
                .trim(&cond)
                .expect("trim")
                .alpha_rad
        };
        let heavy = backstep_airframe::Airframe::load(&heavy_path).expect("heavy");
        let gam_alpha = model_alpha(&backstep_airframe::Airframe::builtin("gam").expect("gam"));
        assert!((vehicle.trim().alpha_rad - model_alpha(&heavy)).abs() < SAME_RAD);
        assert!((vehicle.trim().alpha_rad - gam_alpha).abs() > DIFFERENT_RAD);

        // flown against the built-in GAM plant, FAILSAFE holds FILE's trim α
        let plant_af = load_airframe("gam").expect("gam");
        let plant =
            SitlPlant::new(plant_af, Some(1), &ParamSet::defaults(), &DEFAULT_TRIM).expect("plant");
        let plant_alpha = plant.trim_point().alpha_rad;
        assert!((vehicle.trim().alpha_rad - plant_alpha).abs() > DIFFERENT_RAD);
        vehicle.on_request(crate::link::gcs::VehicleRequest::SetMode {
            custom_mode: Mode::Failsafe as u32,
            base_mode: 1,
        });
        let s = plant.sample();
        let seen = hil::quantise_sensors(&s, 0.0, plant.trim_point().theta_rad);
        let held_alpha = vehicle
            .step_decoded(&seen, hil::usec(s.time_s))
            .setpoint
            .alpha_rad;
        assert_eq!(vehicle.mode(), Mode::Failsafe);
        assert!((held_alpha - model_alpha(&heavy)).abs() < SAME_RAD);
    }
}
