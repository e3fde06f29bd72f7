//! The aircraft flown departs from its airframe file as the variation
//! options say (SIM_MASS_SCL, SIM_INER_SCL, SIM_CM_OFS, SIM_ACT_TAU_SCL):
//! the trim carries the heavier aircraft's weight, C_m moves by the
//! offset at every α, and the actuators lag by the scaled time constant.
// the platform's trigonometry, an independent reference to the project's
#![allow(clippy::disallowed_methods)]

use backstep_sitl::{
    coefficients, AeroInput, Airframe, AirframeVariation, Plant, PlantOptions, TrimCondition,
};

fn gam() -> Airframe {
    Airframe::builtin("gam").expect("built in")
}

const COND: TrimCondition = TrimCondition {
    mach: 0.5,
    altitude_m: 1000.0,
};

fn plant(variation: AirframeVariation) -> Plant {
    Plant::new(
        gam(),
        PlantOptions {
            variation,
            ..PlantOptions::default()
        },
        &COND,
    )
    .expect("trims")
}

/// The aerodynamic coefficients of `af` at a trim point (no rates, no sideslip).
fn at_trim(af: &Airframe, alpha_rad: f64, elevator_rad: f64) -> backstep_sitl::AeroCoefficients {
    coefficients(
        af,
        &AeroInput {
            alpha_rad,
            beta_rad: 0.0,
            p_hat: 0.0,
            q_hat: 0.0,
            r_hat: 0.0,
            alphadot_hat: 0.0,
            betadot_hat: 0.0,
            elevator_rad,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
        },
    )
}

#[test]
fn a_heavier_aircraft_trims_with_the_lift_of_its_weight() {
    /// Level flight: lift plus the thrust's vertical share carry the
    /// weight; what is left is the trim's residual and the thrust line.
    const TOL: f64 = 0.005;
    const SCALE: f64 = 1.2;
    let heavy = plant(AirframeVariation {
        mass_scale: SCALE,
        ..AirframeVariation::default()
    });
    let file = gam();
    let t = heavy.trim_point();
    let rho = backstep_sitl::isa(t.altitude_m).density_kgm3;
    let qbar_s = 0.5 * rho * t.airspeed_mps * t.airspeed_mps * file.geometry.s_ref_m2;
    let lift = qbar_s * at_trim(&file, t.alpha_rad, t.elevator_rad).cl;
    let carried = lift + t.thrust_n * t.alpha_rad.sin();
    let weight = SCALE * file.mass.mass_kg * file.mass.g_mps2;
    assert!(
        (carried / weight - 1.0).abs() < TOL,
        "carried {carried} N of {weight} N"
    );
    assert!((heavy.airframe().mass.mass_kg / file.mass.mass_kg - SCALE).abs() < 1e-12);
    let iyy = plant(AirframeVariation {
        inertia_scale: 0.8,
        ..AirframeVariation::default()
    })
    .airframe()
    .mass
    .iyy_kgm2;
    assert!((iyy / file.mass.iyy_kgm2 - 0.8).abs() < 1e-12);
}

#[test]
fn the_pitching_moment_moves_by_the_offset_at_every_alpha() {
    const OFFSET: f64 = 0.004;
    /// Round-off of a sum of table terms.
    const TOL: f64 = 1e-12;
    let p = plant(AirframeVariation {
        cm_offset: OFFSET,
        ..AirframeVariation::default()
    });
    let file = gam();
    // on the nodes and between them (the Hermite curve keeps its slopes)
    for alpha_deg in [-4.0, 0.0, 1.3, 5.0, 7.77, 12.5, 20.0] {
        let a = f64::to_radians(alpha_deg);
        let d = at_trim(p.airframe(), a, 0.02).cm - at_trim(&file, a, 0.02).cm;
        assert!((d - OFFSET).abs() < TOL, "α {alpha_deg}°: ΔC_m {d}");
    }
    // and the trim balances it with the elevator: a nose-up offset needs
    // more nose-down elevator (C_m,δe < 0 on gam: trailing edge down)
    let plain = plant(AirframeVariation::default());
    assert!(
        p.trim_point().elevator_rad > plain.trim_point().elevator_rad,
        "{} vs {}",
        p.trim_point().elevator_rad,
        plain.trim_point().elevator_rad
    );
}

#[test]
fn slower_actuators_lag_by_the_scaled_time_constant() {
    const SCALE: f64 = 2.0;
    /// One physics step of 1 ms against a 100 ms time constant, plus the
    /// step's discretisation.
    const TOL_S: f64 = 0.003;
    let p0 = plant(AirframeVariation {
        actuator_tau_scale: SCALE,
        ..AirframeVariation::default()
    });
    let tau = gam().actuators.elevator.tau_s * SCALE;
    let mut p = p0.clone();
    let trim_cmd = p.trim_point().commands;
    let start = p.effector_positions_rad()[0];
    // a small step (well inside the rate limit): a first-order lag
    let mut cmd = trim_cmd;
    let step_norm = 0.01;
    cmd.elevator_norm += step_norm;
    let target = gam()
        .actuators
        .elevator
        .norm_to_rad(trim_cmd.elevator_norm + step_norm);
    let delay = p.options().computer_delay_s;
    let mut t63 = None;
    while p.time_s() < delay + 5.0 * tau {
        p.step(&cmd);
        let e = p.effector_positions_rad()[0];
        if t63.is_none() && (e - start) / (target - start) >= 1.0 - (-1.0f64).exp() {
            t63 = Some(p.time_s() - delay);
        }
    }
    let t63 = t63.expect("reaches 63 %");
    assert!((t63 - tau).abs() < TOL_S, "63 % after {t63} s, τ = {tau} s");
}

#[test]
fn the_aircraft_flown_is_fixed_while_the_plant_runs() {
    let mut p = plant(AirframeVariation::default());
    let changed = PlantOptions {
        variation: AirframeVariation {
            mass_scale: 1.1,
            ..AirframeVariation::default()
        },
        ..*p.options()
    };
    let e = p.set_options(changed).expect_err("refused");
    assert!(e.to_string().contains("restart"), "{e}");
    assert_eq!(p.options().variation, AirframeVariation::default());
}
