//! Every shipped maneuver script flies to the verdict its `expect` names,
//! and a flight leaves the outputs `backstep fly` promises.

use std::path::{Path, PathBuf};

use backstep::fly::cli::{fly_file, Outputs};
use backstep::fly::trace::Signal;
use backstep::fly::Expect;

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/maneuvers")
        .join(name)
}

/// Fly a script and assert its verdict is the one it expects.
fn flies_as_expected(name: &str) -> backstep::fly::report::Outcome {
    let (outcome, _, _) =
        fly_file(&script(name), None, Outputs::NONE, &mut |_| {}).expect("script flies");
    assert!(
        outcome.as_expected(),
        "{name}: expected to {:?}, got:\n{}",
        outcome.expect,
        backstep::fly::report::table(&outcome)
    );
    outcome
}

#[test]
fn paper_tracks_and_estimates_within_a_hundredth_of_a_degree() {
    let o = flies_as_expected("paper.toml");
    assert_eq!(o.expect, Expect::Pass);
    for r in o.results.iter().filter(|r| r.unit == "deg") {
        assert!(r.measured <= 0.01, "{}: {} deg", r.name, r.measured);
    }
}

#[test]
fn paper_at_400_hz_fails_and_says_it_diverged() {
    let o = flies_as_expected("paper-400hz.toml");
    assert_eq!(o.expect, Expect::Fail);
    let d = o.divergence.expect("the seed's gains diverge at 400 Hz");
    assert!(
        d.t_s < 1.0,
        "diverges within the first second, not at {}",
        d.t_s
    );
    assert!(d.what.contains("u2"), "{}", d.what);
}

#[test]
fn alpha_steps() {
    flies_as_expected("alpha-steps.toml");
}

#[test]
fn roll_doublet() {
    flies_as_expected("roll-doublet.toml");
}

#[test]
fn high_alpha() {
    flies_as_expected("high-alpha.toml");
}

#[test]
fn noise_and_delay() {
    flies_as_expected("noise-and-delay.toml");
}

#[test]
fn failsafe() {
    flies_as_expected("failsafe.toml");
}

/// The speed bleeds to 68 m/s at α 20° in a 90°/s roll: after the roll
/// |β| settles and no surface command stays at its limit for more than
/// 0.5 s (the script's criteria; the limit one is checked to be there).
#[test]
fn speed_bleed_ends_without_a_limit_cycle() {
    let o = flies_as_expected("speed-bleed.toml");
    assert_eq!(o.expect, Expect::Pass);
    let at_limit = o
        .results
        .iter()
        .find(|r| r.kind == backstep::fly::script::CriterionKind::SurfaceAtLimit)
        .expect("the script bounds the time a surface stays at a limit");
    assert!(at_limit.max <= 0.5, "{at_limit:?}");
}

/// The controller's model wrong, the plant gam: each script's criteria (no
/// steady α error after 2 s, today's rise and overshoot) pass.
fn mismatch(name: &str) -> backstep::fly::report::Outcome {
    let o = flies_as_expected(name);
    assert_eq!(o.expect, Expect::Pass);
    o
}

/// The largest steady α error of a script flown with `overrides` (deg).
fn steady_error_deg(name: &str, overrides: &[(String, f32)]) -> f64 {
    let setup = backstep::fly::cli::load(&script(name), overrides).expect("script loads");
    let flight =
        backstep::fly::runner::fly(&setup, Outputs::NONE.keep(), &mut |_| {}).expect("flies");
    let o = backstep::fly::report::Outcome::judge(&setup, &flight);
    o.results
        .iter()
        .filter(|r| r.name.starts_with("steady α error"))
        .map(|r| r.measured)
        .fold(0.0, f64::max)
}

/// It is the disturbance estimate that removes the steady error: without
/// it (OBS_A3 0) a pitching-moment offset and an effectiveness error leave
/// several times the 0.1° bound.
#[test]
fn without_the_disturbance_estimate_the_model_error_stays() {
    const BOUND_DEG: f64 = 0.1;
    let off = [("OBS_A3".to_string(), 0.0_f32)];
    for name in ["mismatch-cm.toml", "mismatch-control.toml"] {
        let without = steady_error_deg(name, &off);
        let with = steady_error_deg(name, &[]);
        assert!(with <= BOUND_DEG, "{name}: {with}° with the estimate");
        assert!(
            without > 3.0 * BOUND_DEG,
            "{name}: only {without}° without it"
        );
    }
}

#[test]
fn mismatch_lift_low() {
    mismatch("mismatch-lift-low.toml");
}

#[test]
fn mismatch_lift_high() {
    mismatch("mismatch-lift-high.toml");
}

#[test]
fn mismatch_inertia() {
    mismatch("mismatch-inertia.toml");
}

#[test]
fn mismatch_control() {
    mismatch("mismatch-control.toml");
}

#[test]
fn mismatch_cm() {
    mismatch("mismatch-cm.toml");
}

/// A fault script flies to its end and its verdict: no divergence, which
/// includes a held surface command and a non-finite actuator command.
fn flies_as_expected_with_a_fault(name: &str) {
    let o = flies_as_expected(name);
    assert!(o.divergence.is_none(), "{name}: {:?}", o.divergence);
}

#[test]
fn fault_airspeed_drift() {
    flies_as_expected_with_a_fault("fault-airspeed-drift.toml");
}

#[test]
fn fault_airspeed_nan() {
    flies_as_expected_with_a_fault("fault-airspeed-nan.toml");
}

#[test]
fn fault_airspeed_spike() {
    flies_as_expected_with_a_fault("fault-airspeed-spike.toml");
}

#[test]
fn fault_airspeed_stuck() {
    flies_as_expected_with_a_fault("fault-airspeed-stuck.toml");
}

#[test]
fn fault_alpha_drift() {
    flies_as_expected_with_a_fault("fault-alpha-drift.toml");
}

#[test]
fn fault_alpha_dropout() {
    flies_as_expected_with_a_fault("fault-alpha-dropout.toml");
}

#[test]
fn fault_alpha_nan() {
    flies_as_expected_with_a_fault("fault-alpha-nan.toml");
}

#[test]
fn fault_alpha_spike() {
    flies_as_expected_with_a_fault("fault-alpha-spike.toml");
}

#[test]
fn fault_alpha_stuck() {
    flies_as_expected_with_a_fault("fault-alpha-stuck.toml");
}

#[test]
fn fault_attitude_nan() {
    flies_as_expected_with_a_fault("fault-attitude-nan.toml");
}

#[test]
fn fault_beta_drift() {
    flies_as_expected_with_a_fault("fault-beta-drift.toml");
}

#[test]
fn fault_beta_dropout() {
    flies_as_expected_with_a_fault("fault-beta-dropout.toml");
}

#[test]
fn fault_beta_nan() {
    flies_as_expected_with_a_fault("fault-beta-nan.toml");
}

#[test]
fn fault_beta_spike() {
    flies_as_expected_with_a_fault("fault-beta-spike.toml");
}

#[test]
fn fault_beta_stuck() {
    flies_as_expected_with_a_fault("fault-beta-stuck.toml");
}

#[test]
fn fault_gyro_q_spike() {
    flies_as_expected_with_a_fault("fault-gyro-q-spike.toml");
}

#[test]
fn fault_gyro_q_stuck() {
    flies_as_expected_with_a_fault("fault-gyro-q-stuck.toml");
}

#[test]
fn every_shipped_script_has_a_test_here() {
    let tested = [
        "alpha-steps.toml",
        "failsafe.toml",
        "fault-airspeed-drift.toml",
        "fault-airspeed-nan.toml",
        "fault-airspeed-spike.toml",
        "fault-airspeed-stuck.toml",
        "fault-alpha-drift.toml",
        "fault-alpha-dropout.toml",
        "fault-alpha-nan.toml",
        "fault-alpha-spike.toml",
        "fault-alpha-stuck.toml",
        "fault-attitude-nan.toml",
        "fault-beta-drift.toml",
        "fault-beta-dropout.toml",
        "fault-beta-nan.toml",
        "fault-beta-spike.toml",
        "fault-beta-stuck.toml",
        "fault-gyro-q-spike.toml",
        "fault-gyro-q-stuck.toml",
        "high-alpha.toml",
        "mismatch-cm.toml",
        "mismatch-control.toml",
        "mismatch-inertia.toml",
        "mismatch-lift-high.toml",
        "mismatch-lift-low.toml",
        "noise-and-delay.toml",
        "paper-400hz.toml",
        "paper.toml",
        "roll-doublet.toml",
        "speed-bleed.toml",
        "turbulence.toml",
    ];
    let mut shipped: Vec<String> = std::fs::read_dir(script(""))
        .expect("tests/maneuvers")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    shipped.sort();
    assert_eq!(
        shipped, tested,
        "a new script needs its test in tests/fly_scripts.rs"
    );
}

#[test]
fn a_flight_writes_csv_summary_tlog_and_plots() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (outcome, setup, flight) = fly_file(
        &script("roll-doublet.toml"),
        Some(dir.path()),
        Outputs::ALL,
        &mut |_| {},
    )
    .expect("flies");

    let csv = std::fs::read_to_string(dir.path().join("run.csv")).expect("run.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    for col in [
        "t_s",
        "alpha_r_rad",
        "alpha_rdot_radps",
        "alpha_rddot_radps2",
        "alpha_y_rad",
        "alpha_yhat_rad",
        "qs_hat_radps",
        "alpha_f_radps",
        "alpha_fprime_1ps",
        "alpha_z1_rad",
        "beta_z2_radps",
        "u1_radps2",
        "elevator_pos_rad",
    ] {
        assert!(header.contains(&col), "column {col} missing");
    }
    assert_eq!(lines.count(), flight.steps, "one row per control step");
    // the criteria's trace, built during the flight, holds the records' values
    let tr = &flight.trace;
    assert_eq!(tr.len(), flight.records.len());
    for s in [Signal::Ps, Signal::Beta, Signal::CmdPs] {
        assert!(tr.columns.contains(s), "roll-doublet judges p_s and β");
    }
    // the law's β is the sensed one after the link's float32 quantisation
    const QUANTISATION_RAD: f64 = 1e-6;
    let beta_y = flight
        .signal_names
        .iter()
        .position(|n| *n == "beta_y_rad")
        .expect("the law publishes beta_y_rad");
    for (i, r) in flight.records.iter().enumerate() {
        assert_eq!(tr.get(Signal::Time)[i], r.t_s);
        assert_eq!(tr.get(Signal::CmdPs)[i], r.cmd[2]);
        assert!((tr.get(Signal::Beta)[i] - r.law[beta_y]).abs() < QUANTISATION_RAD);
    }

    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("summary.json")).expect("summary"),
    )
    .expect("valid JSON");
    assert_eq!(summary["pass"], serde_json::json!(outcome.passed()));
    assert_eq!(
        summary["criteria"].as_array().map(Vec::len),
        Some(setup.script.criteria.len())
    );
    let params = summary["parameters"].as_object().expect("parameters");
    assert_eq!(
        params.len(),
        setup.params.len(),
        "every parameter value is listed"
    );
    assert!(summary["speed"]["x_real_time"]
        .as_f64()
        .is_some_and(|x| x > 1.0));

    // .tlog: 8-byte big-endian µs timestamp, then a MAVLink 2 frame (0xFD)
    let tlog = std::fs::read(dir.path().join("telemetry.tlog")).expect("tlog");
    let mut at = 0;
    let mut frames = 0;
    let mut last_t = 0u64;
    while at < tlog.len() {
        let t = u64::from_be_bytes(tlog[at..at + 8].try_into().expect("8 bytes"));
        assert!(t >= last_t, "timestamps never go back");
        last_t = t;
        assert_eq!(tlog[at + 8], 0xFD, "MAVLink 2 magic at frame {frames}");
        let payload_len = usize::from(tlog[at + 9]);
        at += 8 + 10 + payload_len + 2;
        frames += 1;
    }
    assert_eq!(at, tlog.len(), "the log ends on a frame boundary");
    assert!(frames > 100, "{frames} frames");

    for png in ["references.png", "estimates.png", "controls.png"] {
        let p = dir.path().join(png);
        let bytes = std::fs::read(&p).unwrap_or_default();
        // a machine without fonts skips plots with a warning; where they are
        // written they are PNGs
        if !bytes.is_empty() {
            assert_eq!(&bytes[1..4], b"PNG", "{png}");
        }
    }
}

#[test]
fn a_bad_script_names_file_line_and_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("bad.toml");
    std::fs::write(
        &p,
        "airframe = \"gam\"\nduration_s = 5\n[trim]\nmach = 0.5\naltitude_m = 1000\n\n[[segment]]\nsignal = \"alpha_deg\"\nshape = \"ramp\"\nto = 5\nduration_s = -1\n",
    )
    .expect("write");
    let err = fly_file(&p, None, Outputs::NONE, &mut |_| {})
        .expect_err("refused")
        .to_string();
    assert!(err.contains("bad.toml:11: segment[0].duration_s"), "{err}");
}

/// Moderate turbulence and a gust: the criteria hold, and the turbulence acts —
/// holding 12° the error is far above the calm flight's 0.03°, so the plant
/// options cannot have been dropped on the way.
#[test]
fn turbulence() {
    let o = flies_as_expected("turbulence.toml");
    let holding = o
        .results
        .iter()
        .find(|r| r.name.contains("holding 12"))
        .expect("the 12° hold criterion");
    assert!(
        holding.measured > 0.2,
        "α error holding 12° in moderate turbulence: {} deg",
        holding.measured
    );
}

/// run.csv's surface commands are what the vehicle sent the actuators: across
/// the law change of an attitude failure (NORMAL → DIRECT) they move by no
/// more than the bumpless slew (FD_SLEW per control step) until FD_SLEW_S has
/// passed, however far apart the two laws' own commands are. A slow slew
/// (5°/s) makes the difference plain: the laws move the surfaces faster.
#[test]
fn the_logged_surface_command_is_the_slewed_one_across_a_law_change() {
    use backstep::fly::runner::{fly, Keep};
    let setup = backstep::fly::cli::load(
        &script("fault-attitude-nan.toml"),
        &[("FD_SLEW".to_string(), 5.0)],
    )
    .expect("loads");
    let keep = Keep {
        records: true,
        tlog: false,
    };
    let flight = fly(&setup, keep, &mut |_| {}).expect("flies");
    let r = &flight.records;
    let change = (1..r.len())
        .find(|&k| r[k].active_law != r[k - 1].active_law)
        .expect("the attitude failure changes the law");
    let dt = 1.0 / setup.loop_hz;
    let step_rad = f64::from(setup.params.req("FD_SLEW")).to_radians() * dt;
    let slew_steps = (f64::from(setup.params.req("FD_SLEW_S")) / dt).floor() as usize;
    // the slew is exact to rounding: normalised commands, back to radians
    const ROUNDING_RAD: f64 = 1e-9;
    let mut largest = 0.0_f64;
    for k in change..(change + slew_steps).min(r.len()) {
        for i in 0..3 {
            let jump = (r[k].surf_cmd[i] - r[k - 1].surf_cmd[i]).abs();
            largest = largest.max(jump);
            assert!(
                jump <= step_rad + ROUNDING_RAD,
                "t {:.4} s, surface {i}: the logged command moved {:.4}° in one step \
                 (slew {:.4}°)",
                r[k].t_s,
                jump.to_degrees(),
                step_rad.to_degrees()
            );
        }
    }
    assert!(largest > 0.0, "the surfaces moved across the law change");
}
