//! Plant behaviour seen through its public API: actuators, sensors, determinism,
//! faults, live options, and the ideal airframe.
// the platform's trigonometry, an independent reference to the project's
#![allow(clippy::disallowed_methods)]

use backstep_sitl::{
    ActuatorCommands, Airframe, FaultKind, FaultSpec, NoiseOptions, Plant, PlantOptions,
    SensorChannel, TrimCondition,
};

const M05_1000M: TrimCondition = TrimCondition {
    mach: 0.5,
    altitude_m: 1000.0,
};

fn gam_plant(opts: PlantOptions) -> Plant {
    Plant::new(Airframe::builtin("gam").expect("gam"), opts, &M05_1000M).expect("plant")
}

/// Surface rate check allowance (relative, round-off).
const RATE_REL_TOL: f64 = 1e-9;
const POSITION_TOL_RAD: f64 = 1e-12;

#[test]
fn actuators_respect_rate_and_position_limits_in_the_plant() {
    let mut plant = gam_plant(PlantOptions::default());
    let af = plant.airframe().clone();
    let specs = [
        af.actuators.elevator,
        af.actuators.aileron,
        af.actuators.rudder,
    ];
    let trim = plant.trim_point().commands;
    let mut prev = plant.effector_positions_rad();
    let mut max_rate = [0.0_f64; 3];
    let mut reached = [false; 3];
    for k in 0..1600 {
        // Full-scale square wave on every surface (800 ms half period: the 100 °/s rudder needs 0.6 s for 60°).
        let sign = if (k / 800) % 2 == 0 { 1.0 } else { -1.0 };
        let cmd = ActuatorCommands {
            elevator_norm: sign,
            aileron_norm: -sign,
            rudder_norm: sign,
            ..trim
        };
        plant.step(&cmd);
        let pos = plant.effector_positions_rad();
        for i in 0..3 {
            assert!(
                pos[i] <= specs[i].max_rad() + POSITION_TOL_RAD
                    && pos[i] >= specs[i].min_rad() - POSITION_TOL_RAD
            );
            max_rate[i] = max_rate[i].max(((pos[i] - prev[i]) / plant.dt_s()).abs());
            reached[i] |= (pos[i].abs() - specs[i].full_scale_rad()).abs() < 0.05_f64.to_radians();
        }
        prev = pos;
    }
    for i in 0..3 {
        assert!(
            max_rate[i] <= specs[i].rate_limit_radps() * (1.0 + RATE_REL_TOL),
            "surface {i}: {}",
            max_rate[i]
        );
        assert!(
            max_rate[i] > 0.9 * specs[i].rate_limit_radps(),
            "surface {i} was rate limited"
        );
        assert!(reached[i], "surface {i} reached its position limit");
    }
}

#[test]
fn computer_delay_holds_commands_for_its_duration() {
    let mut plant = gam_plant(PlantOptions::default());
    let trim = plant.trim_point().commands;
    let e0 = plant.effector_positions_rad()[0];
    let cmd = ActuatorCommands {
        elevator_norm: trim.elevator_norm + 0.1,
        ..trim
    };
    // 20 ms at 1 kHz = 20 steps during which the surface must not move.
    for _ in 0..20 {
        plant.step(&cmd);
        assert_eq!(plant.effector_positions_rad()[0], e0);
    }
    plant.step(&cmd);
    assert!(plant.effector_positions_rad()[0] > e0);
}

fn noisy_options(seed: u64) -> PlantOptions {
    PlantOptions {
        seed,
        noise: NoiseOptions {
            alpha_deg: 0.1,
            beta_deg: 0.1,
            airspeed_mps: 0.5,
            altitude_m: 1.0,
            gyro_dps: 0.2,
            attitude_deg: 0.1,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn fly(opts: PlantOptions) -> Vec<backstep_sitl::SensorReadings> {
    let mut plant = gam_plant(opts);
    let trim = plant.trim_point().commands;
    (0..1000)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let cmd = ActuatorCommands {
                elevator_norm: trim.elevator_norm + 0.01 * (6.0 * t).sin(),
                aileron_norm: 0.02 * (3.0 * t).sin(),
                ..trim
            };
            plant.step(&cmd);
            plant.sensors()
        })
        .collect()
}

#[test]
fn same_seed_gives_bit_identical_trajectories_and_a_different_seed_different_noise() {
    let a = fly(noisy_options(42));
    let b = fly(noisy_options(42));
    let c = fly(noisy_options(43));
    // Bit-identical: compare the bits, so even NaN-free equality is exact.
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(format!("{x:?}"), format!("{y:?}"));
    }
    let differing = a
        .iter()
        .zip(&c)
        .filter(|(x, y)| x.alpha_rad != y.alpha_rad)
        .count();
    assert!(
        differing > 990,
        "different seed, different noise ({differing} of 1000 differ)"
    );
    // Noise does not feed back into the truth: positions agree across seeds.
    assert_eq!(
        a.last().map(|s| s.position_ned_m),
        c.last().map(|s| s.position_ned_m)
    );
}

#[test]
fn sensor_noise_has_its_configured_spread() {
    let mut plant = gam_plant(PlantOptions {
        sensor_dynamics: false,
        ..noisy_options(3)
    });
    let trim = *plant.trim_point();
    let n = 4000;
    let mut sum2 = 0.0;
    for _ in 0..n {
        plant.step(&trim.commands);
        sum2 += (plant.sensors().alpha_rad - plant.truth().alpha_rad()).powi(2);
    }
    let std_deg = (sum2 / n as f64).sqrt().to_degrees();
    // 4000 samples: the std estimate is within ~3 % (1σ ≈ 1.1 %).
    assert!((std_deg - 0.1).abs() < 0.004, "{std_deg}");
}

#[test]
fn air_data_sensor_lags_alpha_with_its_time_constant() {
    let mut plant = gam_plant(PlantOptions::default());
    let trim = plant.trim_point().commands;
    // Pitch the airframe up with the elevator; the vane reading trails the true α.
    let cmd = ActuatorCommands {
        elevator_norm: trim.elevator_norm - 0.05,
        ..trim
    };
    plant.advance(&cmd, 0.3);
    let s = plant.sensors();
    let truth = plant.truth().alpha_rad();
    assert!(truth > plant.trim_point().alpha_rad + 0.001);
    assert!(s.alpha_rad < truth, "the 20 ms lag trails a rising alpha");
    // With dynamics off, the reading is the truth.
    let mut opts = *plant.options();
    opts.sensor_dynamics = false;
    plant.set_options(opts).expect("valid");
    assert_eq!(plant.sensors().alpha_rad, plant.truth().alpha_rad());
}

fn with_fault(kind: FaultKind, sensor: SensorChannel) -> Plant {
    gam_plant(PlantOptions {
        fault: Some(FaultSpec {
            sensor,
            kind,
            start_s: 0.1,
            duration_s: 0.1,
            magnitude: 5.0,
        }),
        ..Default::default()
    })
}

#[test]
fn faults_act_in_their_window_only() {
    let elevator_up = |p: &Plant| ActuatorCommands {
        elevator_norm: p.trim_point().commands.elevator_norm - 0.05,
        ..p.trim_point().commands
    };

    let mut p = with_fault(FaultKind::Spike, SensorChannel::Alpha);
    p.advance(&elevator_up(&p), 0.15);
    let s = p.sensors();
    let mut clean = p.clone();
    clean.set_options(PlantOptions::default()).expect("valid");
    assert!((s.alpha_rad - clean.sensors().alpha_rad - 5.0_f64.to_radians()).abs() < 1e-12);
    p.advance(&elevator_up(&p), 0.1);
    let mut clean = p.clone();
    clean.set_options(PlantOptions::default()).expect("valid");
    assert_eq!(
        p.sensors().alpha_rad,
        clean.sensors().alpha_rad,
        "over after the window"
    );

    let mut p = with_fault(FaultKind::Stuck, SensorChannel::Gyro);
    p.advance(&elevator_up(&p), 0.1);
    let stuck = p.sensors().omega_body_radps;
    p.advance(&elevator_up(&p), 0.05);
    assert_eq!(p.sensors().omega_body_radps, stuck);
    assert_ne!(p.truth().omega_body_radps.y, stuck[1]);

    let mut p = with_fault(FaultKind::Nan, SensorChannel::Airspeed);
    p.advance(&elevator_up(&p), 0.12);
    assert!(p.sensors().airspeed_mps.is_nan() && p.sensors().mach.is_nan());
    assert!(p.sensors().alpha_rad.is_finite());

    let mut p = with_fault(FaultKind::Dropout, SensorChannel::Attitude);
    p.advance(&elevator_up(&p), 0.09);
    assert!(p.sensors().fresh);
    p.advance(&elevator_up(&p), 0.02);
    let held = p.sensors();
    assert!(!held.fresh);
    p.advance(&elevator_up(&p), 0.05);
    assert!(!p.sensors().fresh);
    assert_eq!(p.sensors().pitch_rad, held.pitch_rad);
    p.advance(&elevator_up(&p), 0.1);
    assert!(p.sensors().fresh);
}

#[test]
fn live_options_change_without_resetting_state() {
    let mut plant = gam_plant(PlantOptions::default());
    let trim = plant.trim_point().commands;
    plant.advance(&trim, 0.5);
    let before = *plant.truth();
    let t = plant.time_s();
    let mut opts = *plant.options();
    opts.computer_delay_s = 0.05;
    opts.physics_hz = 2000.0;
    opts.wind_ned_mps = [0.0, 5.0, 0.0];
    plant.set_options(opts).expect("valid options");
    assert_eq!(plant.truth().position_ned_m, before.position_ned_m);
    assert_eq!(plant.time_s(), t);
    plant.step(&trim);
    assert!((plant.time_s() - (t + 0.0005)).abs() < 1e-12);
    // Invalid options are refused and change nothing.
    let mut bad = *plant.options();
    bad.physics_hz = 1.0;
    assert!(plant.set_options(bad).is_err());
    assert_eq!(plant.options().physics_hz, 2000.0);
    bad = *plant.options();
    bad.noise.alpha_deg = -1.0;
    let err = plant.set_options(bad).expect_err("negative std");
    assert!(err.to_string().contains("noise.alpha_deg"), "{err}");
}

#[test]
fn ideal_airframe_flies_the_reduced_model_behind_the_same_api() {
    let af = Airframe::builtin("ideal").expect("ideal");
    let opts = PlantOptions {
        physics_hz: 10_000.0,
        ..Default::default()
    };
    let mut plant = Plant::new(af, opts, &M05_1000M).expect("ideal plant");
    let trim = *plant.trim_point();
    // Surfaces and throttle are ignored; u = ω̇_s is applied directly (no delay, no lag).
    let cmd = ActuatorCommands {
        elevator_norm: 1.0,
        omega_dot_stab_radps2: [1.0, 0.0, 0.0],
        ..trim.commands
    };
    plant.advance(&cmd, 0.5);
    let s = plant.ideal_state().copied().expect("ideal state");
    assert!(
        (s.p_s_radps - 0.5).abs() < 1e-12,
        "p_s = ∫u1 dt = 0.5, got {}",
        s.p_s_radps
    );
    let r = plant.sensors();
    // Sensor body rates from stability axes: p = p_s cos α − r_s sin α.
    let expected_p = s.p_s_radps * s.alpha_rad.cos() - s.r_s_radps * s.alpha_rad.sin();
    assert!((r.omega_body_radps[0] - expected_p).abs() < 1e-12);
    assert_eq!(
        r.alpha_rad, s.alpha_rad,
        "no sensor dynamics on the ideal model"
    );
    assert_eq!(plant.effector_positions_rad(), [0.0; 3]);
    assert_eq!(r.airspeed_mps, trim.airspeed_mps, "V_T constant");
    // Pitch: u2 = 0 holds q_s = 0 and trim α.
    let mut plant =
        Plant::new(Airframe::builtin("ideal").expect("ideal"), opts, &M05_1000M).expect("plant");
    plant.advance(&trim.commands, 1.0);
    let s = plant.ideal_state().copied().expect("ideal state");
    assert!((s.alpha_rad - trim.alpha_rad).abs() < 1e-12);
}

/// Round-off allowance between the plant's own air data and Euler angles and the same
/// quantities computed from the truth's fields (angles in rad, speeds in m/s).
const DERIVED_TOL: f64 = 1e-12;

#[test]
fn true_air_data_and_euler_angles_are_those_of_the_truth() {
    for name in ["gam", "ideal"] {
        let opts = PlantOptions {
            wind_ned_mps: [3.0, -4.0, 1.0],
            ..Default::default()
        };
        let mut plant =
            Plant::new(Airframe::builtin(name).expect(name), opts, &M05_1000M).expect("plant");
        // A rolling, sideslipping pull-up, so that every angle moves.
        let cmd = ActuatorCommands {
            elevator_norm: plant.trim_point().commands.elevator_norm - 0.05,
            aileron_norm: 0.2,
            rudder_norm: 0.1,
            omega_dot_stab_radps2: [2.0, 0.5, 0.3],
            ..plant.trim_point().commands
        };
        for _ in 0..5 {
            plant.advance(&cmd, 0.1);
            let t = plant.truth();
            let (roll, pitch, yaw) = t.euler_rad();
            let from_fields = [
                t.airspeed_mps(),
                t.alpha_rad(),
                t.beta_rad(),
                roll,
                pitch,
                yaw,
            ];
            let (v, a, b) = plant.true_air_data();
            let (r, p, y) = plant.true_euler_rad();
            for (k, (got, want)) in [v, a, b, r, p, y].iter().zip(from_fields).enumerate() {
                assert!(
                    (got - want).abs() < DERIVED_TOL * want.abs().max(1.0),
                    "{name} #{k}: {got} vs {want}"
                );
            }
        }
    }
}

/// The vane noise a reading carries (sensor dynamics off: reading − truth).
fn vane_noise_rad(p: &Plant) -> [f64; 2] {
    let (s, t) = (p.sensors(), p.truth());
    [s.alpha_rad - t.alpha_rad(), s.beta_rad - t.beta_rad()]
}

/// A new seed set live restarts the noise: from that step on the readings
/// carry the noise that a plant started with the seed draws from its first
/// step — what a flight started then reads (a ground station's maneuver and
/// `backstep fly`'s meet on it), not the seed's noise that far into it.
#[test]
fn a_new_seed_restarts_the_noise_a_plant_started_with_it_draws() {
    // two differences of round-off-sized truths
    const SAME_NOISE_RAD: f64 = 1e-12;
    let opts = |seed| PlantOptions {
        sensor_dynamics: false,
        ..noisy_options(seed)
    };
    let mut flying = gam_plant(opts(1));
    let trim = flying.trim_point().commands;
    flying.advance(&trim, 1.234);
    let seeded_at_s = flying.time_s();
    flying.set_options(opts(7)).expect("valid");
    assert_eq!(flying.seeded_at_s(), seeded_at_s);
    let mut fresh = gam_plant(opts(7));
    assert_eq!(fresh.seeded_at_s(), 0.0);
    for step in 0..500 {
        let (a, b) = (vane_noise_rad(&flying), vane_noise_rad(&fresh));
        for (x, y) in a.iter().zip(&b) {
            assert!(
                (x - y).abs() < SAME_NOISE_RAD,
                "step {step} after the new seed: noise {a:?}, a plant started with it {b:?}"
            );
        }
        flying.step(&trim);
        fresh.step(&trim);
    }
    // the same seed again is no new seed: the noise goes on
    let before = fresh.clone();
    fresh.set_options(opts(7)).expect("valid");
    assert_eq!(fresh.seeded_at_s(), 0.0);
    assert_eq!(vane_noise_rad(&fresh), vane_noise_rad(&before));
}

/// Frame-by-frame driving reads, at frame k of a loop of f Hz, the physics
/// step nearest k/f, the earlier one at a tie: 400 Hz frames on 1 kHz
/// physics read steps 0, 2, 5, 7, 10, …
#[test]
fn a_frame_reads_the_nearest_physics_step_the_earlier_at_a_tie() {
    for loop_hz in [400u64, 300, 250, 1000] {
        let mut plant = gam_plant(PlantOptions::default());
        let trim = plant.trim_point().commands;
        let physics_hz = plant.options().physics_hz as u64;
        for k in 1..=2000u64 {
            plant.advance_to(&trim, k as f64 / loop_hz as f64);
            // round(p/q), ties down, in integers
            let (p, q) = (physics_hz * k, loop_hz);
            let nearest = (2 * p + q - 1) / (2 * q);
            let step = plant.time_s() * physics_hz as f64;
            assert!(
                (step - nearest as f64).abs() < 1e-6,
                "{loop_hz} Hz frame {k}: step {step}, nearest {nearest}"
            );
        }
    }
}
