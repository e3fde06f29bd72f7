//! One full controller step: two observers, two prefilters, the α, β and
//! p_s laws and the 3×3 allocation, on the `gam` model at a trimmed
//! condition with the default (realistic) gains.
//!
//! `controller_step` repeats one sample (as in the ideal model's paper
//! scenario, whose attitude is frozen). After some 50 000 repeats the β prefilter, commanded to
//! 0, settles into a limit cycle of subnormal numbers (r ≈ 1e−322), whose
//! microcode assists then dominate its time; no `fly` script runs long
//! enough to get there.
//!
//! `controller_step_moving` changes every angle, the airspeed, the altitude
//! and the setpoints at every step, as in flight with the 6-DOF plant: no
//! value repeats, and nothing decays into subnormals.
// the platform's trigonometry, an independent reference to the project's
#![allow(clippy::disallowed_methods)]

use criterion::{black_box, criterion_group, criterion_main, Criterion};

use backstep::control::{ControlLaw, Controller, ControllerModel, Measurements, Setpoint};
use backstep::params::ParamSet;
use backstep_airframe::Airframe;

fn trim() -> Measurements {
    Measurements {
        alpha_rad: 0.0444,
        beta_rad: 0.001,
        omega_body_radps: [0.01, 0.002, -0.003],
        roll_rad: 0.02,
        pitch_rad: 0.0444,
        airspeed_mps: 168.2,
        altitude_m: 1000.0,
        thrust_n: 10_300.0,
    }
}

/// The controller as the vehicle runs it: the law CTRL_LAW names, boxed
/// behind the seam.
fn controller() -> Controller<Box<dyn ControlLaw>> {
    let af = Airframe::builtin("gam").expect("built-in gam airframe");
    let model = ControllerModel::from_airframe(&af).expect("gam makes a valid model");
    let params = ParamSet::defaults();
    let law = backstep::params::control_law(&params).expect("default law");
    Controller::new(model, (law.build)(&params).expect("law builds"))
}

const SETPOINT: Setpoint = Setpoint {
    alpha_rad: 0.1,
    beta_rad: 0.0,
    ps_radps: 0.5,
};

fn controller_step(c: &mut Criterion) {
    let mut ctl = controller();
    let m = trim();
    ctl.reset(&m);
    c.bench_function("controller_step", |b| {
        b.iter(|| black_box(ctl.step(black_box(&m), black_box(&SETPOINT)).u_stab_radps2))
    });
}

fn controller_step_moving(c: &mut Criterion) {
    let mut ctl = controller();
    let base = trim();
    // 256 samples of a slow manoeuvre around trim: no two share an angle,
    // an airspeed, an altitude or a setpoint
    let samples: Vec<(Measurements, Setpoint)> = (0..256)
        .map(|k| {
            let t = k as f64 / 256.0 * std::f64::consts::TAU;
            let m = Measurements {
                alpha_rad: base.alpha_rad + 0.05 * t.sin(),
                beta_rad: base.beta_rad + 0.01 * (2.0 * t).sin(),
                roll_rad: base.roll_rad + 0.3 * (3.0 * t).sin(),
                pitch_rad: base.pitch_rad + 0.04 * (t + 0.3).sin(),
                airspeed_mps: base.airspeed_mps + 2.0 * t.cos(),
                altitude_m: base.altitude_m + 10.0 * t.sin() + 1e-3 * k as f64,
                ..base
            };
            let sp = Setpoint {
                alpha_rad: SETPOINT.alpha_rad + 0.03 * (t + 1.0).sin(),
                beta_rad: 0.005 * (2.0 * t + 0.5).sin(),
                ps_radps: SETPOINT.ps_radps * t.cos(),
            };
            (m, sp)
        })
        .collect();
    ctl.reset(&samples[0].0);
    let mut k = 0;
    c.bench_function("controller_step_moving", |b| {
        b.iter(|| {
            k = (k + 1) % samples.len();
            let (m, sp) = &samples[k];
            black_box(ctl.step(black_box(m), black_box(sp)).u_stab_radps2)
        })
    });
}

criterion_group!(benches, controller_step, controller_step_moving);
criterion_main!(benches);
