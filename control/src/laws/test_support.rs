//! What the laws' unit tests share: the gam model at Mach 0.5 / 1000 m and
//! one law step on a hand-made measurement (the shell's evaluation of the
//! model, without the shell).

use backstep_airframe::isa;
use nalgebra::Vector3;

use crate::frames;
use crate::law::{ControlLaw, LawCommand, LawInput};
use crate::model::{ControllerModel, FlightCondition, FlightData, SinCos};
use crate::{Measurements, Setpoint};

pub const DEG: f64 = std::f64::consts::PI / 180.0;

pub fn gam() -> ControllerModel {
    let af = backstep_airframe::Airframe::builtin("gam").expect("gam");
    ControllerModel::from_airframe(&af).expect("model")
}

/// Level trim at Mach 0.5 / 1000 m, wings level.
pub fn trim() -> Measurements {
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

pub fn condition(m: &Measurements) -> FlightCondition {
    let rho = isa(m.altitude_m).density_kgm3;
    let ws = frames::body_to_stab_rates(m.alpha_rad, &Vector3::from(m.omega_body_radps));
    FlightCondition {
        data: FlightData {
            alpha_rad: m.alpha_rad,
            beta_rad: m.beta_rad,
            ps_radps: ws.x,
            airspeed_mps: m.airspeed_mps,
            roll_rad: m.roll_rad,
            pitch_rad: m.pitch_rad,
            thrust_n: m.thrust_n,
            qbar_pa: 0.5 * rho * m.airspeed_mps * m.airspeed_mps,
        },
        alpha: SinCos::of(m.alpha_rad),
        beta: SinCos::of(m.beta_rad),
        roll: SinCos::of(m.roll_rad),
        pitch: SinCos::of(m.pitch_rad),
    }
}

/// One compute + commit of `law` at `m`; the command and the signals.
pub fn step(
    law: &mut dyn ControlLaw,
    model: &ControllerModel,
    m: &Measurements,
    sp: &Setpoint,
) -> (LawCommand, Vec<f64>) {
    let fc = condition(m);
    let c = model.coefficients(m.alpha_rad);
    let ws = frames::body_to_stab_rates(m.alpha_rad, &Vector3::from(m.omega_body_radps));
    let x = LawInput {
        measurements: m,
        model,
        condition: &fc,
        coefficients: &c,
        omega_stab_radps: ws,
    };
    let mut sig = vec![0.0; law.signals().len()];
    let cmd = law.compute(&x, sp, &mut sig);
    law.commit(sp);
    (cmd, sig)
}

/// The law's signal `name` in `sig`.
pub fn signal(law: &dyn ControlLaw, sig: &[f64], name: &str) -> f64 {
    sig[law.signals().iter().position(|s| *s == name).expect(name)]
}

/// The reduced pitch channel the backstepping design assumes:
/// α̇ = f_α(α) + q_s, q̇_s = u2 + `d` (a constant unmodelled pitch acceleration), the
/// other states held at trim; `law`, engaged at trim, flies it for `t_s` at
/// 400 Hz from trim + `offset_rad` toward the α setpoint, `each` sees every
/// step's time, measurement, u and signals.
pub fn fly_pitch(
    law: &mut dyn ControlLaw,
    offset_rad: f64,
    alpha_cmd_rad: f64,
    d_radps2: f64,
    t_s: f64,
    mut each: impl FnMut(f64, &Measurements, &[f64; 3], &[f64]),
) -> Measurements {
    let model = gam();
    let mut m = trim();
    law.reset(&m);
    m.alpha_rad += offset_rad;
    let sp = Setpoint {
        alpha_rad: alpha_cmd_rad,
        beta_rad: 0.0,
        ps_radps: 0.0,
    };
    let dt = 1.0 / 400.0;
    let mut qs = 0.0;
    let n = (t_s / dt).round() as usize;
    for k in 0..n {
        m.omega_body_radps =
            frames::stab_to_body_rates(m.alpha_rad, &Vector3::new(0.0, qs, 0.0)).into();
        let (cmd, sig) = step(law, &model, &m, &sp);
        let LawCommand::StabAccel { u_radps2: u, .. } = cmd else {
            panic!("a ω̇ law")
        };
        each(k as f64 * dt, &m, &u, &sig);
        let fc = condition(&m);
        let (f, _) = model.f_alpha(&fc);
        m.alpha_rad += dt * (f + qs);
        qs += dt * (u[1] + d_radps2);
    }
    m
}
