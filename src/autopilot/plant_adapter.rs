//! The built-in SITL plant (`backstep_sitl`) behind the [`PlantModel`] seam,
//! and the controller's model built from the same airframe file.

use backstep_airframe::ActuatorCommands;
use backstep_sitl::{
    Airframe, Plant, PlantError, PlantOptions, SensorReadings, TrimCondition, TrimPoint,
};
use std::cell::{Cell, RefCell};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::control::ControllerModel;
use crate::link::hil::PlantSample;
use crate::link::plant_link::PlantModel;
use crate::params::ParamSet;

/// The trim condition `backstep sitl` starts at (DESIGN.md §3).
pub const DEFAULT_TRIM: TrimCondition = TrimCondition {
    mach: 0.5,
    altitude_m: 1000.0,
};

/// Loads a built-in airframe by name (`gam`, `ideal`) or a TOML file by path.
///
/// # Errors
/// Unknown name, unreadable or invalid file.
pub fn load_airframe(name_or_path: &str) -> anyhow::Result<Airframe> {
    if let Some(af) = Airframe::builtin(name_or_path) {
        return Ok(af);
    }
    let path = std::path::Path::new(name_or_path);
    if path.exists() {
        return Ok(Airframe::load(path)?);
    }
    anyhow::bail!("unknown airframe {name_or_path:?} (built-in: gam, ideal; or a .toml path)")
}

/// The plant options a parameter set asks for (its SIM_* values), with the
/// command line's seed, when given, in place of SIM_SEED.
pub fn plant_options(params: &ParamSet, seed: Option<u64>) -> PlantOptions {
    let mut opts = crate::params::plant_options(params);
    if let Some(s) = seed {
        opts.seed = s;
    }
    opts
}

/// The SITL plant, stepped at its physics rate up to each frame time.
pub struct SitlPlant {
    plant: Plant,
    seed: Option<u64>,
    /// Time of the vanes' last fresh reading (a dropout holds the frame).
    last_fresh_s: Cell<f64>,
}

impl SitlPlant {
    /// A plant at trim.
    ///
    /// # Errors
    /// Invalid options or no trim at `cond`.
    pub fn new(
        af: Airframe,
        seed: Option<u64>,
        params: &ParamSet,
        cond: &TrimCondition,
    ) -> Result<Self, PlantError> {
        let opts = plant_options(params, seed);
        Ok(Self {
            plant: Plant::new(af, opts, cond)?,
            seed,
            last_fresh_s: Cell::new(0.0),
        })
    }

    pub fn trim_point(&self) -> &TrimPoint {
        self.plant.trim_point()
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }
}

impl PlantModel for SitlPlant {
    fn sample(&self) -> PlantSample {
        let s = self.plant.sensors();
        // A held (dropout) frame carries the time it was last fresh.
        if s.fresh {
            self.last_fresh_s.set(s.time_s);
        }
        plant_sample(&s, self.last_fresh_s.get())
    }

    fn advance(&mut self, cmd: &ActuatorCommands, until_s: f64) {
        // whole physics steps up to the frame time, as `backstep fly` steps
        // its plant (self-correcting when the frame period is not a multiple
        // of the physics step)
        self.plant.advance_to(cmd, until_s);
    }

    fn apply_params(&mut self, params: &ParamSet) -> Option<f64> {
        let opts = plant_options(params, self.seed);
        if opts == *self.plant.options() {
            return None;
        }
        let reseeded = opts.seed != self.plant.options().seed;
        match self.plant.set_options(opts) {
            Ok(()) => reseeded.then(|| self.plant.seeded_at_s()),
            Err(e) => {
                tracing::warn!("SIM_* options refused by the plant: {e}");
                None
            }
        }
    }
}

/// A plant that writes every sample it reports to a CSV trace (the same
/// format as `backstep plant --trace`, so runs can be compared line by line).
pub struct TracedPlant<P: PlantModel> {
    inner: P,
    out: RefCell<Option<BufWriter<File>>>,
}

impl<P: PlantModel> TracedPlant<P> {
    /// # Errors
    /// The trace file cannot be created.
    pub fn new(inner: P, path: Option<&Path>) -> std::io::Result<Self> {
        let out = match path {
            Some(p) => {
                let mut w = BufWriter::new(File::create(p)?);
                writeln!(w, "{}", TRACE_HEADER)?;
                Some(w)
            }
            None => None,
        };
        Ok(Self {
            inner,
            out: RefCell::new(out),
        })
    }
}

impl<P: PlantModel> PlantModel for TracedPlant<P> {
    fn sample(&self) -> PlantSample {
        let s = self.inner.sample();
        if let Some(w) = self.out.borrow_mut().as_mut() {
            let _ = writeln!(w, "{}", trace_line(&s));
        }
        s
    }

    fn advance(&mut self, cmd: &ActuatorCommands, until_s: f64) {
        self.inner.advance(cmd, until_s);
    }

    fn apply_params(&mut self, params: &ParamSet) -> Option<f64> {
        self.inner.apply_params(params)
    }
}

impl<P: PlantModel> Drop for TracedPlant<P> {
    fn drop(&mut self) {
        if let Some(w) = self.out.borrow_mut().as_mut() {
            let _ = w.flush();
        }
    }
}

/// Columns of a trace.
pub const TRACE_HEADER: &str =
    "time_s,alpha_rad,beta_rad,p_radps,q_radps,r_radps,qw,qx,qy,qz,airspeed_mps,north_m,east_m,down_m";

/// One trace line (Rust's float formatting round-trips exactly).
pub fn trace_line(s: &PlantSample) -> String {
    let [p, q, r] = s.omega_body_radps;
    let [qw, qx, qy, qz] = s.quaternion;
    let [n, e, d] = s.position_ned_m;
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        s.time_s, s.alpha_rad, s.beta_rad, p, q, r, qw, qx, qy, qz, s.airspeed_mps, n, e, d
    )
}

/// The controller's own model of the airframe file `af`.
///
/// # Errors
/// The file's tables cannot serve as the model's.
pub fn controller_model(af: &Airframe) -> anyhow::Result<ControllerModel> {
    Ok(ControllerModel::from_airframe(af)?)
}

/// The seam's sensor frame for a plant reading; `vane_time_s` is when the
/// vanes were last fresh (a dropout holds the frame).
pub fn plant_sample(s: &SensorReadings, vane_time_s: f64) -> PlantSample {
    PlantSample {
        time_s: s.time_s,
        vane_time_s,
        alpha_rad: s.alpha_rad,
        beta_rad: s.beta_rad,
        airspeed_mps: s.airspeed_mps,
        omega_body_radps: s.omega_body_radps,
        quaternion: s.quaternion,
        position_ned_m: s.position_ned_m,
        velocity_ned_mps: s.velocity_ned_mps,
        accel_body_mps2: s.accel_body_mps2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::dialect::apm;
    use crate::link::hil;
    use crate::link::plant_link::{InProcessLink, PlantLink};

    const LOOP_HZ: f64 = 400.0;

    /// The default parameters with vane noise on its own (no sensor
    /// dynamics: a reading is truth + noise) and `seed`.
    fn noisy(seed: f32) -> ParamSet {
        let mut p = ParamSet::defaults();
        for (name, v) in [
            ("SIM_SEED", seed),
            ("SIM_NOISE_ALPHA", 0.05),
            ("SIM_NOISE_BETA", 0.05),
            ("SIM_SENS_DYN", 0.0),
        ] {
            p.set(name, v).expect(name);
        }
        p
    }

    fn vane_noise_rad(p: &Plant) -> [f64; 2] {
        let (s, t) = (p.sensors(), p.truth());
        [s.alpha_rad - t.alpha_rad(), s.beta_rad - t.beta_rad()]
    }

    /// A ground station that sets a new SIM_SEED on a flying sitl — on
    /// whichever frame it lands, one half-way between physics steps or not —
    /// gets from there the frames of a flight started with that seed (a
    /// fresh plant stepped frame by frame, as `backstep fly` steps it): the
    /// same time into the flight and the same vane noise at each.
    #[test]
    fn a_new_seed_mid_flight_gives_the_frames_of_a_flight_started_with_it() {
        const SAME_TIME_S: f64 = 1e-9;
        // differences of round-off-sized truths
        const SAME_NOISE_RAD: f64 = 1e-12;
        let af = Airframe::builtin("gam").expect("gam");
        for frames_before in [487u64, 488] {
            let plant =
                SitlPlant::new(af.clone(), None, &noisy(1.0), &DEFAULT_TRIM).expect("plant");
            let trim = plant.trim_point().commands;
            let answer = hil::encode_actuators(&trim, 0, apm::MavModeFlag::empty());
            let mut link = InProcessLink::new(plant, LOOP_HZ);
            for _ in 0..frames_before {
                link.send_actuators(&answer).expect("in process");
            }
            let at_s = link
                .apply_params(&noisy(7.0))
                .expect("a new seed restarts the noise");
            assert!(at_s > 1.0, "restarted at {at_s} s");
            let mut fresh = Plant::new(af.clone(), plant_options(&noisy(7.0), None), &DEFAULT_TRIM)
                .expect("plant");
            for k in 0..800u64 {
                let flying = link.plant().plant();
                let into_s = flying.time_s() - at_s;
                assert!(
                    (into_s - fresh.time_s()).abs() < SAME_TIME_S,
                    "after frame {frames_before}, frame {k}: {into_s} s in, fresh {} s",
                    fresh.time_s()
                );
                let (a, b) = (vane_noise_rad(flying), vane_noise_rad(&fresh));
                for (x, y) in a.iter().zip(&b) {
                    assert!(
                        (x - y).abs() < SAME_NOISE_RAD,
                        "after frame {frames_before}, frame {k}: noise {a:?}, fresh {b:?}"
                    );
                }
                link.send_actuators(&answer).expect("in process");
                fresh.advance_to(&trim, (k + 1) as f64 / LOOP_HZ);
            }
        }
    }
}
