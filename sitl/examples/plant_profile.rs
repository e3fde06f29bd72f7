//! A fixed workload for instruction-count profiling of the plant (valgrind/callgrind):
//! `cargo build --release --example plant_profile -p backstep-sitl`, then
//! `valgrind --tool=callgrind target/release/examples/plant_profile [STEPS] [gam|quiet|turbulent|ideal]`.
//! gam (the default): one simulated second is 1000 steps and 400 noisy `sensors()` reads
//! (the autopilot's 400 Hz frame), as `backstep fly` runs it. quiet: the same without
//! noise (as the maneuver scripts fly gam). turbulent: quiet in moderate Dryden
//! turbulence (SIM_TURB = 2). ideal: the reduced model at 10 kHz with a
//! (noise-free) read every step, as the paper script runs it.

use backstep_sitl::{
    ActuatorCommands, Airframe, NoiseOptions, Plant, PlantOptions, TrimCondition, TurbulenceLevel,
    TurbulenceSpec,
};
use std::hint::black_box;

const CONTROL_HZ: u64 = 400;

fn main() {
    let mut args = std::env::args().skip(1);
    let steps: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let mode = args.next().unwrap_or_default();
    let ideal = mode == "ideal";
    let (name, opts) = if ideal {
        let opts = PlantOptions {
            physics_hz: 10_000.0,
            sensor_dynamics: false,
            ..Default::default()
        };
        ("ideal", opts)
    } else if mode == "turbulent" {
        let opts = PlantOptions {
            turbulence: Some(TurbulenceSpec {
                level: TurbulenceLevel::Moderate,
                intensity_scale: 1.0,
            }),
            ..Default::default()
        };
        ("gam", opts)
    } else if mode == "quiet" {
        // gam without noise, as the maneuver scripts fly it.
        ("gam", PlantOptions::default())
    } else {
        let opts = PlantOptions {
            noise: NoiseOptions {
                alpha_deg: 0.1,
                beta_deg: 0.1,
                gyro_dps: 0.1,
                ..Default::default()
            },
            ..Default::default()
        };
        ("gam", opts)
    };
    let physics_hz = opts.physics_hz as u64;
    let af = Airframe::builtin(name).expect("builtin airframe");
    let cond = TrimCondition {
        mach: 0.5,
        altitude_m: 1000.0,
    };
    let mut plant = Plant::new(af, opts, &cond).expect("plant at trim");
    let trim = plant.trim_point().commands;
    let at_trim = *plant.truth();
    let at_trim_ideal = plant.ideal_state().copied();
    let mut frames = 0u64;
    let started = std::time::Instant::now();
    for k in 0..steps {
        // The open-loop airframe is pitch-unstable; restart from trim every simulated
        // second so a long run keeps flying the same regime.
        if k > 0 && k % physics_hz == 0 {
            match at_trim_ideal {
                Some(s) => plant.set_ideal_state(&s).expect("ideal plant"),
                None => plant.set_body_state(&at_trim).expect("6-DOF plant"),
            }
        }
        // A small elevator doublet keeps the actuators and rate limiters working (and a
        // pitch-acceleration doublet the ideal model).
        let up = (k * 5 / physics_hz).is_multiple_of(2);
        let wiggle = if up { 1e-3 } else { -1e-3 };
        let cmd = ActuatorCommands {
            elevator_norm: trim.elevator_norm + wiggle,
            omega_dot_stab_radps2: [0.0, 100.0 * wiggle, 0.0],
            ..trim
        };
        plant.step(black_box(&cmd));
        let read = ideal || (k + 1) * CONTROL_HZ / physics_hz != k * CONTROL_HZ / physics_hz;
        if read {
            black_box(plant.sensors());
            frames += 1;
        }
    }
    let elapsed_s = started.elapsed().as_secs_f64();
    let t = plant.truth();
    println!(
        "{name}: {steps} steps, {frames} sensor frames in {:.3} s ({:.3} us per step): \
         alpha {:.6} rad, V {:.4} m/s",
        elapsed_s,
        elapsed_s * 1e6 / steps as f64,
        t.alpha_rad(),
        t.airspeed_mps()
    );
}
