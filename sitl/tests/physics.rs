//! Physical facts of the 6-DOF plant: conservation laws with aero and thrust off,
//! principal-axis rotation, and the open-loop pitch divergence rate.
// the platform's trigonometry, an independent reference to the project's
#![allow(clippy::disallowed_methods)]

use backstep_sitl::{Airframe, PhysicsSwitches, Plant, PlantOptions, TrimCondition};
use nalgebra::{Matrix3, SymmetricEigen, UnitQuaternion, Vector3};

const M05_1000M: TrimCondition = TrimCondition {
    mach: 0.5,
    altitude_m: 1000.0,
};
const CONSERVATION_DURATION_S: f64 = 10.0;
/// RK4 at 1 kHz with |ω| ~ 1 rad/s: truncation ~1e-15 per step; round-off dominates.
const ENERGY_REL_TOL: f64 = 1e-9;
const ANGULAR_MOMENTUM_REL_TOL: f64 = 1e-9;
/// A principal-axis spin may leave the axis only by round-off.
const PRINCIPAL_AXIS_TOL_RAD: f64 = 1e-9;

fn inertia(af: &Airframe) -> Matrix3<f64> {
    af.mass.inertia_tensor_kgm2()
}

fn free_body_plant(omega_body_radps: Vector3<f64>) -> Plant {
    let af = Airframe::builtin("gam").expect("builtin gam");
    let mut plant = Plant::new(af, PlantOptions::default(), &M05_1000M).expect("plant");
    plant
        .set_physics_switches(PhysicsSwitches {
            aerodynamics: false,
            thrust: false,
            gravity: true,
        })
        .expect("6-DOF");
    let mut s = *plant.truth();
    s.velocity_body_mps = Vector3::new(150.0, 12.0, -25.0);
    s.attitude = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
    s.omega_body_radps = omega_body_radps;
    plant.set_body_state(&s).expect("6-DOF");
    plant
}

#[test]
fn energy_and_angular_momentum_are_conserved_without_aero_and_thrust() {
    let mut plant = free_body_plant(Vector3::new(0.8, -0.5, 1.1));
    let af = plant.airframe().clone();
    let i = inertia(&af);
    let (m, g) = (af.mass.mass_kg, af.mass.g_mps2);
    let energy = |p: &Plant| {
        let s = p.truth();
        let w = s.omega_body_radps;
        0.5 * m * s.velocity_body_mps.norm_squared()
            + 0.5 * w.dot(&(i * w))
            + m * g * s.altitude_m()
    };
    let momentum = |p: &Plant| {
        let s = p.truth();
        s.attitude.transform_vector(&(i * s.omega_body_radps))
    };
    let (e0, h0) = (energy(&plant), momentum(&plant));
    let cmd = plant.trim_point().commands;
    plant.advance(&cmd, CONSERVATION_DURATION_S);
    let (e1, h1) = (energy(&plant), momentum(&plant));
    let e_err = ((e1 - e0) / e0).abs();
    let h_err = (h1 - h0).norm() / h0.norm();
    println!(
        "10 s free flight: energy rel. error {e_err:e}, angular momentum rel. error {h_err:e}"
    );
    assert!(e_err < ENERGY_REL_TOL, "energy drift {e_err:e}");
    assert!(
        h_err < ANGULAR_MOMENTUM_REL_TOL,
        "angular momentum drift {h_err:e}"
    );
    // It really tumbled and fell: the test is not trivially static.
    assert!(plant.truth().altitude_m() < 1000.0 - 100.0);
}

#[test]
fn pure_rotation_about_a_principal_axis_stays_there() {
    let af = Airframe::builtin("gam").expect("builtin gam");
    let eig = SymmetricEigen::new(inertia(&af));
    for k in 0..3 {
        // The y axis is exactly principal (no Ixy, Iyz); use it exactly, because it is the
        // intermediate axis (Ixx' < Iyy < Izz'), where any round-off in an eigenvector grows
        // at ~0.75 |ω| 1/s — physics, not an integration error. The x–z axes come from the
        // eigen decomposition (Ixz tilts them by ~1.8°).
        let axis = if (eig.eigenvalues[k] - af.mass.iyy_kgm2).abs() < 1e-6 {
            Vector3::y()
        } else {
            eig.eigenvectors.column(k).into_owned()
        };
        let mut plant = free_body_plant(axis * 2.0);
        let cmd = plant.trim_point().commands;
        plant.advance(&cmd, CONSERVATION_DURATION_S);
        let w = plant.truth().omega_body_radps;
        let off_axis_rad = (w.normalize().cross(&axis)).norm().asin();
        println!(
            "principal axis {k} (I = {:.0}): off-axis {off_axis_rad:e} rad",
            eig.eigenvalues[k]
        );
        assert!(
            off_axis_rad < PRINCIPAL_AXIS_TOL_RAD,
            "axis {k}: {off_axis_rad:e}"
        );
        assert!((w.norm() - 2.0).abs() < 1e-9);
    }
}

/// gam_m05.toml [trim.short_period]: unstable real root +1.4040 1/s (time to double 0.494 s).
const SHORT_PERIOD_ROOT_PER_S: f64 = 1.4040;
const SHORT_PERIOD_REL_TOL: f64 = 0.15;

#[test]
fn open_loop_pitch_divergence_grows_at_the_unstable_short_period_root() {
    let af = Airframe::builtin("gam").expect("builtin gam");
    let mut plant = Plant::new(af, PlantOptions::default(), &M05_1000M).expect("plant");
    let trim = *plant.trim_point();
    // Small α disturbance at constant attitude (a vertical gust-like velocity change).
    let mut s = *plant.truth();
    let disturbance_rad = 1e-4;
    let vt = s.airspeed_mps();
    let a = trim.alpha_rad + disturbance_rad;
    s.velocity_body_mps = Vector3::new(vt * a.cos(), 0.0, vt * a.sin());
    plant.set_body_state(&s).expect("6-DOF");
    // Skip 1 s so the stable root (−4.3 1/s) has died out, then fit the growth over 2 s.
    let (t1, t2) = (1.0, 3.0);
    plant.advance(&trim.commands, t1);
    let d1 = plant.truth().alpha_rad() - trim.alpha_rad;
    plant.advance(&trim.commands, t2 - t1);
    let d2 = plant.truth().alpha_rad() - trim.alpha_rad;
    let rate = (d2 / d1).ln() / (t2 - t1);
    println!(
        "open-loop alpha divergence: {rate:.4} 1/s (time to double {:.3} s); data root {SHORT_PERIOD_ROOT_PER_S}",
        std::f64::consts::LN_2 / rate
    );
    assert!(d2 > d1 && d1 > 0.0, "nose-up disturbance diverges nose-up");
    assert!(
        ((rate - SHORT_PERIOD_ROOT_PER_S) / SHORT_PERIOD_ROOT_PER_S).abs() < SHORT_PERIOD_REL_TOL
    );
}

#[test]
fn out_of_model_is_reported_above_the_data() {
    let af = Airframe::builtin("gam").expect("builtin gam");
    let mut plant = Plant::new(af, PlantOptions::default(), &M05_1000M).expect("plant");
    assert!(!plant.out_of_model());
    let mut s = *plant.truth();
    let a = 35.0_f64.to_radians();
    s.velocity_body_mps = Vector3::new(a.cos(), 0.0, a.sin()) * 150.0;
    plant.set_body_state(&s).expect("6-DOF");
    assert!(plant.out_of_model());
}
