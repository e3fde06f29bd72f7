//! The control core against the plant's own aerodynamic model, and its
//! behaviour on bad input.

use nalgebra::Vector3;

use backstep::control::{
    Allocator, ControlStatus, Controller, ControllerModel, DirectInverse, FlightCondition,
    FlightData, Measurements, ObserverBackstepping, Setpoint,
};
use backstep::params::{gains, ParamSet};
use backstep_sitl::{aero, isa, AeroInput, Airframe};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn gam() -> (Airframe, ControllerModel) {
    let af = Airframe::builtin("gam").expect("gam");
    let shared = backstep_airframe::Airframe::builtin("gam").expect("gam");
    let model = ControllerModel::from_airframe(&shared).expect("model");
    (af, model)
}

/// The plant's body moment (N·m) for deflections `d` (rad): aerodynamic
/// coefficients from the sitl crate plus the thrust-line moment.
fn plant_moment(af: &Airframe, fc: &FlightCondition, w: &[f64; 3], d: &[f64; 3]) -> Vector3<f64> {
    let v2 = 2.0 * fc.data.airspeed_mps;
    let g = &af.geometry;
    let c = aero::coefficients(
        af,
        &AeroInput {
            alpha_rad: fc.data.alpha_rad,
            beta_rad: fc.data.beta_rad,
            p_hat: w[0] * g.b_ref_m / v2,
            q_hat: w[1] * g.c_ref_m / v2,
            r_hat: w[2] * g.b_ref_m / v2,
            alphadot_hat: 0.0,
            betadot_hat: 0.0,
            elevator_rad: d[0],
            aileron_rad: d[1],
            rudder_rad: d[2],
        },
    );
    let qs = fc.data.qbar_pa * g.s_ref_m2;
    Vector3::new(
        qs * g.b_ref_m * c.cl_roll,
        qs * g.c_ref_m * c.cm + (af.engine.thrust_line_z_m - g.z_cg_m) * fc.data.thrust_n,
        qs * g.b_ref_m * c.cn,
    )
}

/// Unsaturated deflections, fed back through the plant's moment model,
/// reproduce the moment they were allocated for.
#[test]
fn allocated_deflections_reproduce_the_required_moment() {
    let (af, model) = gam();
    const REL_TOL: f64 = 1e-9;
    for (alpha_deg, beta_deg) in [(2.5, 0.0), (8.0, 2.0), (15.0, -3.0), (22.0, 1.0)] {
        let v = 168.2;
        let fc = FlightCondition::from(FlightData {
            alpha_rad: alpha_deg * DEG,
            beta_rad: beta_deg * DEG,
            ps_radps: 0.3,
            airspeed_mps: v,
            roll_rad: 0.1,
            pitch_rad: 0.05,
            thrust_n: 10_300.0,
            qbar_pa: 0.5 * isa(1000.0).density_kgm3 * v * v,
        });
        let w = [0.3, -0.05, 0.02];
        let required = Vector3::new(2.0e4, -3.0e4, 5.0e3);
        let (aero0, effectiveness) = model.moments(&fc, &w);
        let (d, clamped) =
            DirectInverse.allocate(&(required - aero0), &effectiveness, &model.surfaces);
        assert!(!clamped, "α {alpha_deg}°: {d:?} saturated");
        let got = plant_moment(&af, &fc, &w, &d);
        assert!(
            (got - required).norm() <= REL_TOL * required.norm(),
            "α {alpha_deg}°: plant moment {got} for required {required}"
        );
    }
}

fn trim_measurements() -> Measurements {
    Measurements {
        alpha_rad: 2.54 * DEG,
        beta_rad: 0.0,
        omega_body_radps: [0.0; 3],
        roll_rad: 0.0,
        pitch_rad: 2.54 * DEG,
        airspeed_mps: 168.2,
        altitude_m: 1000.0,
        thrust_n: 10_300.0,
    }
}

/// NaN α, infinite airspeed, NaN setpoints: the command stays finite, the
/// last good one is held and reported, and the next good sample continues
/// from an uncorrupted state.
#[test]
fn non_finite_inputs_never_reach_the_output() {
    let (_, model) = gam();
    let mut ctl = Controller::new(
        model,
        ObserverBackstepping::new(&gains(&ParamSet::defaults())),
    );
    let good = trim_measurements();
    ctl.reset(&good);
    let sp = Setpoint {
        alpha_rad: 4.0 * DEG,
        ..Setpoint::default()
    };
    for _ in 0..10 {
        assert_eq!(ctl.step(&good, &sp).status, ControlStatus::Ok);
    }
    let last_good = *ctl.step(&good, &sp);
    let estimates = ctl.law().estimates();
    let bad_inputs = [
        Measurements {
            alpha_rad: f64::NAN,
            ..good
        },
        Measurements {
            airspeed_mps: f64::INFINITY,
            ..good
        },
        Measurements {
            omega_body_radps: [0.0, f64::NEG_INFINITY, 0.0],
            ..good
        },
        Measurements {
            airspeed_mps: 0.0,
            ..good
        },
    ];
    for bad in bad_inputs {
        let out = ctl.step(&bad, &sp);
        assert!(
            matches!(out.status, ControlStatus::HeldLastGood(_)),
            "{bad:?}"
        );
        assert_eq!(out.surfaces_norm, last_good.surfaces_norm);
        assert_eq!(out.u_stab_radps2, last_good.u_stab_radps2);
        assert_eq!(
            ctl.law().estimates(),
            estimates,
            "a bad sample must not move the observers"
        );
    }
    let nan_sp = Setpoint {
        alpha_rad: f64::NAN,
        ..sp
    };
    assert!(matches!(
        ctl.step(&good, &nan_sp).status,
        ControlStatus::HeldLastGood(_)
    ));
    let out = ctl.step(&good, &sp);
    assert_eq!(out.status, ControlStatus::Ok);
    assert!(out
        .surfaces_norm
        .iter()
        .all(|v| v.is_finite() && v.abs() <= 1.0));
}

/// A change of ε or of the loop rate recomputes the discretisation at once;
/// other gains leave it untouched.
#[test]
fn retuning_recomputes_the_discretisation_only_when_needed() {
    use backstep::control::observer::{Disturbance, Observer};
    const EST: Disturbance = Disturbance::Estimate;
    let (_, model) = gam();
    let g = gains(&ParamSet::defaults());
    let mut ctl = Controller::new(model, ObserverBackstepping::new(&g));
    let before = *ctl.law().observers().0.discretisation(EST);

    let mut g2 = g;
    g2.c_alpha *= 2.0;
    ctl.law_mut().set_gains(&g2);
    assert_eq!(*ctl.law().observers().0.discretisation(EST), before);

    let mut g3 = g2;
    g3.observer.eps_s = 0.01;
    ctl.law_mut().set_gains(&g3);
    let expected = *Observer::new(g3.observer, g3.dt_s()).discretisation(EST);
    assert_ne!(expected, before);
    assert_eq!(*ctl.law().observers().0.discretisation(EST), expected);
    assert_eq!(*ctl.law().observers().1.discretisation(EST), expected);

    let mut g4 = g3;
    g4.loop_hz = 1000.0;
    ctl.law_mut().set_gains(&g4);
    let expected = *Observer::new(g4.observer, 1.0 / 1000.0).discretisation(EST);
    assert_eq!(*ctl.law().observers().0.discretisation(EST), expected);
}
