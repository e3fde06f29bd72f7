//! The sensor monitors raise no false alarm: every shipped realistic
//! maneuver, flown as shipped and with 20 seeds of sensor noise (0.1° on
//! the vanes, 0.2°/s on the gyros), ends with every sensor trusted and on
//! the NORMAL law, and every residual stays below its threshold. The
//! smallest margin (threshold − the largest |residual|, as a fraction of
//! the threshold) is printed (`cargo test --profile release-tests --test fault_monitors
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

/// A script flown with every control step's record kept.
fn fly_recorded(setup: &backstep::fly::runner::Setup) -> backstep::fly::runner::Flight {
    let keep = Keep {
        records: true,
        tlog: false,
    };
    fly(setup, keep, &mut |_| {}).expect("flies")
}

fn assert_no_sensor_failed(flight: &backstep::fly::runner::Flight, what: &str) {
    let failed = flight.records.iter().find(|r| r.failed != 0.0);
    assert!(
        failed.is_none(),
        "{what}: false detection at t = {} s (failed sensors {})",
        failed.map_or(0.0, |r| r.t_s),
        failed.map_or(0.0, |r| r.failed)
    );
}

fn assert_flown_to_the_end(flight: &backstep::fly::runner::Flight, what: &str) {
    assert!(
        flight.divergence.is_none(),
        "{what}: {:?}",
        flight.divergence
    );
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
            let flight = fly_recorded(&setup);
            let what = format!("{name}, seed {seed}");
            assert_flown_to_the_end(&flight, &what);
            assert_no_sensor_failed(&flight, &what);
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

/// Seeds of turbulence flown per level below.
const TURBULENCE_SEEDS: u32 = 40;

/// Light and moderate turbulence (MIL-F-8785C at 1000 m) is wind that the
/// vanes and the pitot feel and the inertial synthesis does not: the
/// residuals reach several degrees. With the default FD_* parameters the
/// thresholds follow the turbulence, and no sensor is failed over
/// `TURBULENCE_SEEDS` seeds of each level of tests/maneuvers/turbulence.toml
/// (α steps to 12° and a 5 m/s vertical gust). The smallest margin is
/// printed.
#[test]
fn no_false_detection_in_light_and_moderate_turbulence() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/maneuvers/turbulence.toml");
    let defaults = ParamSet::defaults();
    let mut worst: Option<(f64, String)> = None;
    for (level, name) in [(1.0, "light"), (2.0, "moderate")] {
        for seed in 1..=TURBULENCE_SEEDS {
            let set = [
                ("SIM_TURB".to_string(), level),
                ("SIM_SEED".to_string(), seed as f32),
            ];
            let setup = load(&path, &set).expect("script loads");
            for row in ["FD_A_RES", "FD_B_RES", "FD_V_RES", "FD_TURB_K"] {
                assert_eq!(setup.params.num(row), defaults.num(row), "{row} as shipped");
            }
            let flight = fly_recorded(&setup);
            let what = format!("{name} turbulence, seed {seed}");
            assert_no_sensor_failed(&flight, &what);
            for (i, sensor) in ["alpha vane", "beta vane", "airspeed"].iter().enumerate() {
                // run.csv's α, β, airspeed residuals and their thresholds
                let peak = flight
                    .records
                    .iter()
                    .map(|r| r.residuals[i].abs() / r.limits[i])
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max);
                let margin = 1.0 - peak;
                if worst.as_ref().is_none_or(|(m, _)| margin < *m) {
                    worst = Some((margin, format!("{sensor} on {what}")));
                }
            }
        }
    }
    let (margin, at) = worst.expect("flown");
    println!(
        "turbulence: smallest margin {:.0} % of the threshold ({at})",
        100.0 * margin
    );
}

/// A failed vane in moderate turbulence is still found and the flight
/// goes on to its end on what is left: the α vane reading NaN (next
/// step) and the β vane stuck (its residual grows with the true β's
/// excursions; within 3 s) during the maneuvers of their fault scripts,
/// with the turbulence of five seeds added.
#[test]
fn a_vane_fault_in_moderate_turbulence_is_found() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/maneuvers");
    // (script, the sensor's failed bit, the latest detection after the
    // fault at 3 s)
    for (script, bit, within_s) in [
        ("fault-alpha-nan.toml", 1.0, 1.0 / 400.0),
        ("fault-beta-stuck.toml", 2.0, 3.0),
    ] {
        for seed in 1..=5 {
            let set = [
                ("SIM_TURB".to_string(), 2.0),
                ("SIM_SEED".to_string(), seed as f32),
            ];
            let setup = load(&dir.join(script), &set).expect("script loads");
            let flight = fly_recorded(&setup);
            let what = format!("{script}, moderate turbulence, seed {seed}");
            assert_flown_to_the_end(&flight, &what);
            let first = flight
                .records
                .iter()
                .find(|r| r.failed != 0.0)
                .unwrap_or_else(|| panic!("{what}: not found"));
            assert_eq!(first.failed, bit, "{what}: the faulty vane alone");
            let after = first.t_s - 3.0;
            assert!(
                (0.0..=within_s).contains(&after),
                "{what}: found {after} s after the fault"
            );
        }
    }
}
