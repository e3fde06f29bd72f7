//! A fixed workload for instruction-count profiling of the plant (valgrind/callgrind):
//! `cargo build --release --example plant_profile -p backstep-sitl`, then
//! `valgrind --tool=callgrind target/release/examples/plant_profile [STEPS]`.
//! One simulated second is 1000 gam steps and 400 noisy `sensors()` reads (the
//! autopilot's 400 Hz frame), as `backstep fly` runs it.

use backstep_sitl::{ActuatorCommands, Airframe, NoiseOptions, Plant, PlantOptions, TrimCondition};
use std::hint::black_box;

const PHYSICS_HZ: u64 = 1000;
const CONTROL_HZ: u64 = 400;

fn main() {
    let steps: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    let af = Airframe::builtin("gam").expect("builtin gam");
    let opts = PlantOptions {
        noise: NoiseOptions {
            alpha_deg: 0.1,
            beta_deg: 0.1,
            gyro_dps: 0.1,
            ..Default::default()
        },
        ..Default::default()
    };
    let cond = TrimCondition {
        mach: 0.5,
        altitude_m: 1000.0,
    };
    let mut plant = Plant::new(af, opts, &cond).expect("plant at trim");
    let trim = plant.trim_point().commands;
    let at_trim = *plant.truth();
    let mut frames = 0u64;
    let started = std::time::Instant::now();
    for k in 0..steps {
        // The open-loop airframe is pitch-unstable; restart from trim every simulated
        // second so a long run keeps flying the same regime.
        if k > 0 && k % PHYSICS_HZ == 0 {
            plant.set_body_state(&at_trim).expect("6-DOF plant");
        }
        // A small elevator doublet keeps the actuators and rate limiters working.
        let wiggle = if (k / 200) % 2 == 0 { 1e-3 } else { -1e-3 };
        let cmd = ActuatorCommands {
            elevator_norm: trim.elevator_norm + wiggle,
            ..trim
        };
        plant.step(black_box(&cmd));
        if (k + 1) * CONTROL_HZ / PHYSICS_HZ != k * CONTROL_HZ / PHYSICS_HZ {
            black_box(plant.sensors());
            frames += 1;
        }
    }
    let elapsed_s = started.elapsed().as_secs_f64();
    let t = plant.truth();
    println!(
        "{steps} steps, {frames} sensor frames in {:.3} s ({:.3} us per simulated ms): \
         alpha {:.6} rad, V {:.4} m/s",
        elapsed_s,
        elapsed_s * 1e6 / steps as f64,
        t.alpha_rad(),
        t.airspeed_mps()
    );
}
