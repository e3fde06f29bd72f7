//! The sensor monitors raise no false alarm: every shipped realistic
//! maneuver, flown as shipped and with 20 seeds of sensor noise (0.1° on
//! the vanes, 0.2°/s on the gyros), ends with every sensor trusted and on
//! the NORMAL law, and every residual stays below its threshold. The
//! smallest margin (threshold − the largest |residual|, as a fraction of
//! the threshold) is printed (`cargo test --release --test fault_monitors
//! -- --nocapture`).

use std::path::Path;

use backstep::fly::cli::load;
use backstep::fly::runner::{fly, Keep};
use backstep::params::ParamSet;

/// The realistic scripts (the gam 6-DOF plant with its sensor dynamics);
/// paper*.toml fly the reduced model, whose attitude is not the integral
/// of its rates.
const REALISTIC: [&str; 5] = [
    "alpha-steps.toml",
    "roll-doublet.toml",
    "high-alpha.toml",
    "noise-and-delay.toml",
    "failsafe.toml",
];
const SEEDS: u64 = 20;
const VANE_NOISE_DEG: f64 = 0.1;
const GYRO_NOISE_DPS: f64 = 0.2;

/// The thresholds of the residuals run.csv records, in its units (rad,
/// m/s), from the parameters the flight used.
fn thresholds(p: &ParamSet) -> [(&'static str, f64); 4] {
    let deg = |n: &str| p.num(n).to_radians();
    [
        ("alpha vane", deg("FD_A_RES")),
        ("beta vane", deg("FD_B_RES")),
        ("airspeed", p.num("FD_V_RES")),
        ("gyro", deg("FD_G_RES")),
    ]
}

#[test]
fn no_false_detection_on_realistic_maneuvers_with_and_without_noise() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/maneuvers");
    let mut worst: Option<(f64, String)> = None;
    for name in REALISTIC {
        // as shipped (seed 0: the script's own noise, if any), then 20 seeds
        for seed in 0..=SEEDS {
            let mut setup = load(&dir.join(name), &[]).expect("script loads");
            if seed > 0 {
                let o = &mut setup.plant_options;
                o.seed = seed;
                o.noise.alpha_deg = o.noise.alpha_deg.max(VANE_NOISE_DEG);
                o.noise.beta_deg = o.noise.beta_deg.max(VANE_NOISE_DEG);
                o.noise.gyro_dps = o.noise.gyro_dps.max(GYRO_NOISE_DPS);
            }
            let keep = Keep {
                records: true,
                tlog: false,
            };
            let flight = fly(&setup, keep, &mut |_| {}).expect("flies");
            let what = format!("{name}, seed {seed}");
            assert!(
                flight.divergence.is_none(),
                "{what}: {:?}",
                flight.divergence
            );
            let failed = flight.records.iter().find(|r| r.failed != 0.0);
            assert!(
                failed.is_none(),
                "{what}: false detection at t = {} s (failed sensors {})",
                failed.map_or(0.0, |r| r.t_s),
                failed.map_or(0.0, |r| r.failed)
            );
            let limits = thresholds(&setup.params);
            for (i, (sensor, limit)) in limits.iter().enumerate() {
                // run.csv's residuals: α, β, airspeed, gyro (pitch), …
                let peak = flight
                    .records
                    .iter()
                    .map(|r| r.residuals[i].abs())
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max);
                assert!(peak < *limit, "{what}: {sensor} residual {peak} ≥ {limit}");
                let margin = 1.0 - peak / limit;
                if worst.as_ref().is_none_or(|(m, _)| margin < *m) {
                    worst = Some((
                        margin,
                        format!("{sensor} on {what}: {peak:.3e} of {limit:.3e}"),
                    ));
                }
            }
        }
    }
    let (margin, at) = worst.expect("flown");
    println!(
        "smallest margin: {:.0} % of the threshold ({at})",
        100.0 * margin
    );
}
