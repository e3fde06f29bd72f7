//! Plant step timing (DESIGN.md §7 budget: ≤ 2 µs median for the realistic plant).
//! Run from the workspace root: `cargo bench --bench plant`.

use backstep_sitl::{ActuatorCommands, Airframe, NoiseOptions, Plant, PlantOptions, TrimCondition};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

const M05_1000M: TrimCondition = TrimCondition {
    mach: 0.5,
    altitude_m: 1000.0,
};

fn plant(name: &str, opts: PlantOptions) -> Plant {
    let af = Airframe::builtin(name).expect("builtin airframe");
    Plant::new(af, opts, &M05_1000M).expect("plant at trim")
}

fn bench_plant(c: &mut Criterion) {
    // Realistic plant: RK4 6-DOF, aero tables, actuators + delay, engine, ADMIRE sensor filters.
    let mut gam = plant("gam", PlantOptions::default());
    let trim = gam.trim_point().commands;
    // A small command wiggle keeps the actuators and rate limiters working.
    let mut up = false;
    c.bench_function("plant step (gam 6-DOF, sensors on)", |b| {
        b.iter(|| {
            up = !up;
            let wiggle = if up { 1e-3 } else { -1e-3 };
            let cmd = ActuatorCommands {
                elevator_norm: trim.elevator_norm + wiggle,
                ..trim
            };
            gam.step(black_box(&cmd));
        })
    });

    let noisy = PlantOptions {
        noise: NoiseOptions {
            alpha_deg: 0.1,
            beta_deg: 0.1,
            gyro_dps: 0.1,
            ..Default::default()
        },
        ..Default::default()
    };
    let gam_noisy = plant("gam", noisy);
    c.bench_function("plant sensors() read (gam, noise on)", |b| {
        b.iter(|| black_box(gam_noisy.sensors()))
    });

    let mut ideal = plant(
        "ideal",
        PlantOptions {
            physics_hz: 10_000.0,
            ..Default::default()
        },
    );
    let cmd = ActuatorCommands {
        omega_dot_stab_radps2: [0.0, 1e-3, 0.0],
        ..ideal.trim_point().commands
    };
    c.bench_function("plant step (ideal 5-state, 10 kHz)", |b| {
        b.iter(|| ideal.step(black_box(&cmd)))
    });
}

criterion_group!(benches, bench_plant);
criterion_main!(benches);
