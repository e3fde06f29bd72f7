//! The control core on the seed's reduced model (`ideal` airframe, u = ω̇_s
//! applied directly), integrated with RK4 at 4–100 substeps per control step.

use backstep::control::laws::observer_backstepping::SIGNALS;
use backstep::control::{
    ControlGains, ControlOutput, ControlStatus, Controller, ControllerModel, Measurements,
    ObserverBackstepping, Setpoint,
};
use backstep::params::{gains, ParamSet};
use backstep_sitl::{ActuatorCommands, Airframe, IdealState, Plant, PlantOptions, TrimCondition};

const DEG: f64 = std::f64::consts::PI / 180.0;
const PHYSICS_HZ: f64 = 40_000.0;

/// paper.parm's gains (with the table's disturbance estimate OBS_A3).
fn paper_gains(loop_hz: f64, u_max: Option<f32>) -> ControlGains {
    paper_gains_with(loop_hz, u_max, None)
}

/// The seed's own law: paper.parm without the disturbance estimate.
fn seed_gains(loop_hz: f64, u_max: Option<f32>) -> ControlGains {
    paper_gains_with(loop_hz, u_max, Some(0.0))
}

fn paper_gains_with(loop_hz: f64, u_max: Option<f32>, a3: Option<f32>) -> ControlGains {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("params/paper.parm");
    let mut p = ParamSet::load_parm(&path).expect("params/paper.parm loads");
    p.set("LOOP_HZ", loop_hz as f32).unwrap();
    if let Some(a3) = a3 {
        p.set("OBS_A3", a3).unwrap();
    }
    if let Some(u) = u_max {
        for n in ["U_MAX_P", "U_MAX_Q", "U_MAX_R"] {
            p.set(n, u).unwrap();
        }
    }
    gains(&p)
}

/// The law's signal `name` in an output.
fn sig(out: &ControlOutput, name: &str) -> f64 {
    let i = SIGNALS.iter().position(|s| *s == name);
    out.signals[i.unwrap_or_else(|| panic!("the law publishes no {name}"))]
}

struct Sim {
    plant: Plant,
    ctl: Controller<ObserverBackstepping>,
    substeps: usize,
    thrust_n: f64,
}

impl Sim {
    fn new(g: &ControlGains) -> Sim {
        let af = Airframe::builtin("ideal").expect("ideal airframe");
        let shared = backstep_airframe::Airframe::builtin("ideal").expect("ideal airframe");
        let model = ControllerModel::from_airframe(&shared).expect("model");
        let opts = PlantOptions {
            physics_hz: PHYSICS_HZ,
            computer_delay_s: 0.0,
            ..PlantOptions::default()
        };
        let plant = Plant::new(
            af,
            opts,
            &TrimCondition {
                mach: 0.5,
                altitude_m: 1000.0,
            },
        )
        .expect("ideal plant trims");
        let substeps = (PHYSICS_HZ / g.loop_hz).round() as usize;
        assert_eq!(substeps as f64 * g.loop_hz, PHYSICS_HZ);
        let thrust_n = plant.trim_point().thrust_n;
        let mut ctl = Controller::new(model, ObserverBackstepping::new(g));
        let mut sim = Sim {
            plant,
            ctl: ctl.clone(),
            substeps,
            thrust_n,
        };
        ctl.reset(&sim.measure());
        sim.ctl = ctl;
        sim
    }

    fn measure(&self) -> Measurements {
        let s = self.plant.sensors();
        Measurements {
            alpha_rad: s.alpha_rad,
            beta_rad: s.beta_rad,
            omega_body_radps: s.omega_body_radps,
            roll_rad: s.roll_rad,
            pitch_rad: s.pitch_rad,
            airspeed_mps: s.airspeed_mps,
            altitude_m: s.altitude_m,
            thrust_n: self.thrust_n,
        }
    }

    fn truth(&self) -> IdealState {
        *self.plant.ideal_state().expect("ideal model")
    }

    /// One control step; returns the controller's output.
    fn step(&mut self, sp: &Setpoint) -> ControlOutput {
        let out = *self.ctl.step(&self.measure(), sp);
        let cmd = ActuatorCommands {
            omega_dot_stab_radps2: out.u_stab_radps2,
            ..self.plant.trim_point().commands
        };
        for _ in 0..self.substeps {
            self.plant.step(&cmd);
        }
        out
    }
}

/// Quintic smooth step from 0 to 1 over [0, 1].
fn smooth(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
}

/// The seed's scenario: a smooth 2° → 10° α step at 10 kHz with the seed's
/// gains is tracked to better than 0.01°, and the q_s estimate converges.
#[test]
fn seed_gains_at_10_khz_track_a_smooth_alpha_step() {
    let g = paper_gains(10_000.0, None);
    let mut sim = Sim::new(&g);
    let dt = g.dt_s();
    let alpha_cmd = |t: f64| 2.0 * DEG + 8.0 * DEG * smooth((t - 1.0) / 1.0);
    const TRACKING_TOL_DEG: f64 = 0.01;
    // The observer holds y and f(y) over each 100 µs sample while the true
    // ones move (dt/ε = 0.1), which leaves ≈ 2e-4 rad/s of rate error during
    // the step; "negligible" = 0.5 % of the step's largest pitch rate.
    const RATE_ESTIMATE_REL_TOL: f64 = 0.005;
    let mut max_q: f64 = 0.0;
    let mut max_err_deg: f64 = 0.0;
    let mut max_rate_err: f64 = 0.0;
    let n = (4.0 / dt) as usize;
    for k in 0..n {
        let t = k as f64 * dt;
        let sp = Setpoint {
            alpha_rad: alpha_cmd(t),
            ..Setpoint::default()
        };
        let before = sim.truth();
        let out = sim.step(&sp);
        assert_eq!(out.status, ControlStatus::Ok, "t={t}");
        // tracking of the reference the law is given (the prefiltered r)
        let err = (before.alpha_rad - sig(&out, "alpha_r_rad")).abs() / DEG;
        max_err_deg = max_err_deg.max(err);
        if t > 0.1 {
            max_rate_err = max_rate_err.max((sig(&out, "qs_hat_radps") - before.q_s_radps).abs());
        }
        max_q = max_q.max(before.q_s_radps.abs());
    }
    let end = sim.truth();
    assert!(
        max_err_deg < TRACKING_TOL_DEG,
        "max |α − r| = {max_err_deg}°"
    );
    assert!(
        max_rate_err < RATE_ESTIMATE_REL_TOL * max_q,
        "max |q̂_s − q_s| = {max_rate_err} rad/s against a peak q_s of {max_q}"
    );
    assert!(
        (end.alpha_rad / DEG - 10.0).abs() < 0.01,
        "α at the end: {}°",
        end.alpha_rad / DEG
    );
}

/// V2 = ½ z1² + ½ z2² along the sampled trajectory from a 0.5° α offset
/// with the reference at rest, 0.5 s at 10 kHz.
fn v2_from_an_offset(g: &ControlGains) -> Vec<f64> {
    let mut sim = Sim::new(g);
    let alpha_ref = 5.0 * DEG;
    let mut s = sim.truth();
    s.alpha_rad = alpha_ref + 0.5 * DEG;
    sim.plant.set_ideal_state(&s).unwrap();
    let m = sim.measure();
    sim.ctl.reset(&m);
    sim.ctl.law_mut().reset_reference(alpha_ref, 0.0);
    let sp = Setpoint {
        alpha_rad: alpha_ref,
        ..Setpoint::default()
    };
    (0..5_000)
        .map(|_| {
            let out = sim.step(&sp);
            let (z1, z2) = (sig(&out, "alpha_z1_rad"), sig(&out, "alpha_z2_radps"));
            0.5 * (z1 * z1 + z2 * z2)
        })
        .collect()
}

/// The seed's law: once the reference is at rest, V2 never increases along
/// the sampled trajectory, from a 0.5° offset down to the model-mismatch
/// floor.
#[test]
fn lyapunov_function_is_non_increasing_with_a_constant_reference() {
    let v2 = v2_from_an_offset(&seed_gains(10_000.0, Some(1.0e5)));
    // Below this V2 is set by the spline-vs-table mismatch of C_L and
    // round-off, not by the law.
    const V2_FLOOR: f64 = 1e-14;
    const REL_SLACK: f64 = 1e-9;
    for (k, w) in v2.windows(2).enumerate() {
        if w[0] > V2_FLOOR {
            assert!(
                w[1] <= w[0] * (1.0 + REL_SLACK),
                "step {}: V2 rose {} -> {}",
                k + 1,
                w[0],
                w[1]
            );
        }
    }
    assert!(
        v2[0] > 1e-5,
        "the offset must start V2 well above the floor"
    );
    assert!(
        *v2.last().unwrap() < 1e-10,
        "V2 at 0.5 s: {}",
        v2.last().unwrap()
    );
}

/// With the disturbance estimate, V2 alone is not a Lyapunov function while
/// σ̂ settles (the full one adds the observer error, docs/control-law.md):
/// it may rise, boundedly, and then decays to the same floor.
#[test]
fn lyapunov_function_decays_once_the_disturbance_estimate_settles() {
    let g = paper_gains(10_000.0, Some(1.0e5));
    assert!(
        g.observer.a3 > 0.0,
        "paper.parm flies the disturbance estimate"
    );
    let v2 = v2_from_an_offset(&g);
    let peak = v2.iter().copied().fold(0.0, f64::max);
    // σ̂ reacts to the sampling's own disturbance (f held over a sample);
    // its transient must stay of the order of the offset's V2
    const PEAK_FACTOR: f64 = 1e3;
    assert!(
        peak < PEAK_FACTOR * v2[0],
        "V2 peaked at {peak} from {}",
        v2[0]
    );
    let tail = &v2[4_000..];
    let tail_max = tail.iter().copied().fold(0.0, f64::max);
    assert!(tail_max < 1e-10, "V2 over the last 0.1 s up to {tail_max}");
}

/// The seed's gains sampled at 400 Hz: the fast z2 pole (≈ −5400 rad/s) is far
/// beyond what 400 Hz can hold. Without u limits the loop diverges at once;
/// with paper.parm's limits (100 rad/s²) it turns into a bang-bang limit cycle
/// with u pinned on its limits — unstable either way, and detected.
#[test]
fn seed_gains_at_400_hz_are_unstable() {
    let sp = Setpoint {
        alpha_rad: 5.0 * DEG,
        ..Setpoint::default()
    };
    // No limits: exponential divergence from round-off.
    let g = seed_gains(400.0, Some(1.0e5));
    let mut sim = Sim::new(&g);
    const DIVERGED_DEG: f64 = 1.0;
    let mut diverged_at = None;
    for k in 0..400 {
        let t = k as f64 * g.dt_s();
        let before = sim.truth();
        let out = sim.step(&sp);
        let err = (before.alpha_rad - sig(&out, "alpha_r_rad")).abs() / DEG;
        if !err.is_finite() || err > DIVERGED_DEG || out.status != ControlStatus::Ok {
            diverged_at = Some(t);
            break;
        }
    }
    let t = diverged_at.expect("400 Hz with the seed's gains must diverge within 1 s");
    assert!(t < 0.1, "diverged only at {t} s");

    // paper.parm's limits: u2 saturated in most steps, alternating sign.
    let g = seed_gains(400.0, None);
    let mut sim = Sim::new(&g);
    let (mut saturated, mut sign_flips, mut last_u) = (0, 0, 0.0);
    let n = 400;
    for _ in 0..n {
        let out = sim.step(&sp);
        let u = out.u_stab_radps2[1];
        saturated += usize::from(out.u_saturated[1]);
        sign_flips += usize::from(u * last_u < 0.0);
        last_u = u;
    }
    const MOSTLY: f64 = 0.5;
    assert!(
        saturated as f64 > MOSTLY * n as f64,
        "u2 saturated in {saturated}/{n} steps"
    );
    assert!(
        sign_flips as f64 > MOSTLY * n as f64,
        "u2 changed sign {sign_flips}/{n} times"
    );
}

/// β_ref = 0 during a 60°/s p_s step, from a 0.5° sideslip: |β| never grows
/// past its start, returns to 0, and p_s follows its first-order law.
#[test]
fn beta_is_held_during_a_roll_rate_step() {
    let g = paper_gains(10_000.0, None);
    let mut sim = Sim::new(&g);
    let mut s = sim.truth();
    s.beta_rad = 0.5 * DEG;
    sim.plant.set_ideal_state(&s).unwrap();
    let m = sim.measure();
    sim.ctl.reset(&m);
    sim.ctl.law_mut().reset_reference(m.alpha_rad, 0.0);
    let alpha0 = m.alpha_rad;
    let dt = g.dt_s();
    const BETA_BOUND_DEG: f64 = 0.5 + 1e-6;
    const BETA_SETTLED_DEG: f64 = 1e-3;
    let ps_step = 60.0 * DEG;
    let t_step = 0.2;
    let mut max_beta_deg: f64 = 0.0;
    let n = (1.5 / dt) as usize;
    for k in 0..n {
        let t = k as f64 * dt;
        let sp = Setpoint {
            alpha_rad: alpha0,
            beta_rad: 0.0,
            ps_radps: if t >= t_step { ps_step } else { 0.0 },
        };
        sim.step(&sp);
        let st = sim.truth();
        max_beta_deg = max_beta_deg.max(st.beta_rad.abs() / DEG);
        // p_s: one time constant 1/c_ps after the step it has covered 63 %
        let t_after = t + dt - t_step;
        if (t_after - 1.0 / g.c_ps).abs() < dt / 2.0 {
            let frac = st.p_s_radps / ps_step;
            assert!(
                (frac - (1.0 - (-1.0f64).exp())).abs() < 0.01,
                "p_s at 1/c_ps: {frac}"
            );
        }
    }
    let end = sim.truth();
    assert!(max_beta_deg <= BETA_BOUND_DEG, "max |β| = {max_beta_deg}°");
    assert!(
        end.beta_rad.abs() / DEG < BETA_SETTLED_DEG,
        "β at the end: {}°",
        end.beta_rad / DEG
    );
    assert!((end.p_s_radps - ps_step).abs() < 1e-3 * ps_step);
}
