//! One full controller step: two observers, two prefilters, the α, β and
//! p_s laws and the 3×3 allocation, on the `gam` model at a trimmed
//! condition with the default (realistic) gains.

use criterion::{black_box, criterion_group, criterion_main, Criterion};

use backstep::control::{Controller, ControllerModel, Measurements, Setpoint};
use backstep::params::{gains, ParamSet};
use backstep_sitl::Airframe;

fn controller_step(c: &mut Criterion) {
    let af = Airframe::builtin("gam").expect("built-in gam airframe");
    let model = ControllerModel::from_airframe(&af).expect("gam makes a valid model");
    let mut ctl = Controller::new(model, &gains(&ParamSet::defaults()));
    let m = Measurements {
        alpha_rad: 0.0444,
        beta_rad: 0.001,
        omega_body_radps: [0.01, 0.002, -0.003],
        roll_rad: 0.02,
        pitch_rad: 0.0444,
        airspeed_mps: 168.2,
        altitude_m: 1000.0,
        thrust_n: 10_300.0,
    };
    let sp = Setpoint {
        alpha_rad: 0.1,
        beta_rad: 0.0,
        ps_radps: 0.5,
    };
    ctl.reset(&m);
    c.bench_function("controller_step", |b| {
        b.iter(|| black_box(ctl.step(black_box(&m), black_box(&sp))))
    });
}

criterion_group!(benches, controller_step);
criterion_main!(benches);
