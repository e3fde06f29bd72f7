//! Trim: matches the shared ADMIRE figures, is a fixed point, and fails clearly.
// the platform's trigonometry, an independent reference to the project's
#![allow(clippy::disallowed_methods)]

use backstep_sitl::{trim, Airframe, Plant, PlantOptions, TrimCondition, TrimError};

const M05_1000M: TrimCondition = TrimCondition {
    mach: 0.5,
    altitude_m: 1000.0,
};

/// gam_m05.toml [trim] and the tolerances.
const TRIM_ALPHA_DEG: f64 = 2.54;
const TRIM_ALPHA_TOL_DEG: f64 = 0.05;
const TRIM_ELEVATOR_DEG: f64 = -0.47;
const TRIM_ELEVATOR_TOL_DEG: f64 = 0.05;
const TRIM_THRUST_N: f64 = 10_300.0;
const TRIM_THRUST_REL_TOL: f64 = 0.03;

fn gam() -> Airframe {
    Airframe::builtin("gam").expect("builtin gam airframe")
}

#[test]
fn trim_at_mach_05_1000m_matches_the_admire_figures() {
    let t = trim(&gam(), &M05_1000M).expect("gam trims at M0.5/1000 m");
    println!(
        "trim: alpha {:.4} deg, elevator {:.4} deg, thrust {:.1} N, throttle {:.4}, V {:.3} m/s",
        t.alpha_rad.to_degrees(),
        t.elevator_rad.to_degrees(),
        t.thrust_n,
        t.throttle,
        t.airspeed_mps
    );
    assert!((t.alpha_rad.to_degrees() - TRIM_ALPHA_DEG).abs() <= TRIM_ALPHA_TOL_DEG);
    assert!((t.elevator_rad.to_degrees() - TRIM_ELEVATOR_DEG).abs() <= TRIM_ELEVATOR_TOL_DEG);
    assert!(((t.thrust_n - TRIM_THRUST_N) / TRIM_THRUST_N).abs() <= TRIM_THRUST_REL_TOL);
    assert_eq!(t.theta_rad, t.alpha_rad, "level flight: gamma = 0");
    assert!(t.throttle > 0.0 && t.throttle < 1.0);
}

/// Newton stops at 1e-12 m/s² (rad/s²); allow a little round-off around it.
const FIXED_POINT_TOL: f64 = 1e-10;

#[test]
fn every_state_derivative_vanishes_at_trim() {
    for name in ["gam", "ideal"] {
        let af = Airframe::builtin(name).expect("builtin");
        let plant = Plant::new(af, PlantOptions::default(), &M05_1000M).expect("plant at trim");
        let d = plant.state_derivative();
        assert!(d.components.len() >= 5);
        for (component, value) in &d.components {
            assert!(
                value.abs() < FIXED_POINT_TOL,
                "{name}: {component} = {value:e} at trim"
            );
        }
    }
}

/// How far α may wander from trim in the open-loop hold below. Round-off (~1e-16 rad)
/// grows as e^{1.40 t}; after 5 s that is ~1e-13 — orders of magnitude under this bound,
/// which is in turn far under anything visible (1e-3°).
const HOLD_ALPHA_TOL_RAD: f64 = 1e-9;
const HOLD_DURATION_S: f64 = 5.0;

#[test]
fn open_loop_from_trim_stays_at_trim_until_round_off_grows() {
    let af = gam();
    let mut plant = Plant::new(af, PlantOptions::default(), &M05_1000M).expect("plant at trim");
    let t = *plant.trim_point();
    let alt0 = plant.truth().altitude_m();
    let mut max_dev: f64 = 0.0;
    let n = (HOLD_DURATION_S / plant.dt_s()).round() as usize;
    for _ in 0..n {
        plant.step(&t.commands);
        max_dev = max_dev.max((plant.truth().alpha_rad() - t.alpha_rad).abs());
    }
    println!("max |alpha - trim| over {HOLD_DURATION_S} s: {max_dev:e} rad");
    assert!(max_dev < HOLD_ALPHA_TOL_RAD);
    assert!((plant.truth().altitude_m() - alt0).abs() < 1e-4);
    assert!((plant.truth().airspeed_mps() - t.airspeed_mps).abs() < 1e-6);
    // The sensors, at rest on trim, read trim.
    let s = plant.sensors();
    assert!((s.alpha_rad - t.alpha_rad).abs() < HOLD_ALPHA_TOL_RAD);
    assert!((s.pitch_rad - t.theta_rad).abs() < HOLD_ALPHA_TOL_RAD);
    assert!(s.fresh);
}

#[test]
fn no_trim_reports_why_with_numbers() {
    let af = gam();
    // Too slow: C_L needed exceeds anything in the data.
    let err = trim(
        &af,
        &TrimCondition {
            mach: 0.1,
            altitude_m: 1000.0,
        },
    )
    .expect_err("no lift at M0.1");
    assert!(matches!(err, TrimError::NoLiftSolution { .. }), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("C_L") && msg.contains("no lift"), "{msg}");

    // A weak engine saturates the throttle.
    let mut weak = af.clone();
    weak.engine.max_thrust_n = 5000.0;
    let err = trim(&weak, &M05_1000M).expect_err("5 kN cannot hold M0.5");
    assert!(matches!(err, TrimError::ThrottleSaturated { .. }), "{err}");
    assert!(err.to_string().contains("5000"), "{err}");

    // A tiny elevator range saturates the elevator.
    let mut stiff = af.clone();
    stiff.actuators.elevator.min_deg = -0.1;
    let err = trim(&stiff, &M05_1000M).expect_err("elevator limit -0.1 deg");
    assert!(matches!(err, TrimError::ElevatorSaturated { .. }), "{err}");

    let err = trim(
        &af,
        &TrimCondition {
            mach: f64::NAN,
            altitude_m: 0.0,
        },
    )
    .expect_err("NaN Mach");
    assert!(matches!(err, TrimError::InvalidCondition(_)));
}

#[test]
fn ideal_trim_is_level_flight_with_drag_balanced_thrust() {
    let af = Airframe::builtin("ideal").expect("builtin ideal");
    let t = trim(&af, &M05_1000M).expect("ideal trims");
    let atm = backstep_sitl::isa(M05_1000M.altitude_m);
    let qbar_s = 0.5 * atm.density_kgm3 * t.airspeed_mps.powi(2) * af.geometry.s_ref_m2;
    let lift = qbar_s * af.aero.cl(t.alpha_rad);
    let weight = af.mass.mass_kg * af.mass.g_mps2;
    // The documented rule: L(α) + F_T sin α = m g, θ = α, no elevator (no pitching moment
    // in the reduced model, so α is the lift-only value, ~2.38° instead of gam's 2.54°).
    assert!(((lift + t.thrust_n * t.alpha_rad.sin() - weight) / weight).abs() < 1e-12);
    assert!(
        (t.alpha_rad.to_degrees() - 2.38).abs() < 0.01,
        "{}",
        t.alpha_rad.to_degrees()
    );
    assert_eq!(t.theta_rad, t.alpha_rad);
    assert_eq!(t.elevator_rad, 0.0);
}
