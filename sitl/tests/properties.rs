//! Property tests: invariants that must hold for every input, not just the hand-picked
//! ones — effector limits under any command sequence, a unit quaternion through any
//! manoeuvre, the normalised-command mapping, and an airframe parser that answers every
//! mutated file with a result instead of a panic.
//!
//! Seeded and without failure files, so a run is reproducible and leaves nothing behind;
//! the case counts keep the whole file well under 2 s in release.

use backstep_sitl::{
    ActuatorCommands, ActuatorSpec, Airframe, AirframeError, Plant, PlantOptions, TrimCondition,
};
use proptest::prelude::*;
use proptest::test_runner::{RngAlgorithm, RngSeed};
use std::sync::OnceLock;

const M05_1000M: TrimCondition = TrimCondition {
    mach: 0.5,
    altitude_m: 1000.0,
};

/// Position limit allowance (rad) and relative rate-limit allowance: round-off only.
const POSITION_TOL_RAD: f64 = 1e-12;
const RATE_REL_TOL: f64 = 1e-9;
/// The quaternion is renormalised every step; its norm may drift by round-off only.
const QUATERNION_NORM_TOL: f64 = 1e-12;
/// norm → rad → norm (and back) inside the limits: a multiply and a divide of round-off.
const ROUND_TRIP_TOL: f64 = 1e-12;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(0x00b5_7e95),
        ..ProptestConfig::default()
    }
}

/// The trimmed gam plant, built once (trim is the expensive part) and cloned per case.
fn gam_at_trim() -> Plant {
    static PLANT: OnceLock<Plant> = OnceLock::new();
    PLANT
        .get_or_init(|| {
            let af = Airframe::builtin("gam").expect("builtin gam");
            Plant::new(af, PlantOptions::default(), &M05_1000M).expect("gam trims")
        })
        .clone()
}

/// A manoeuvre: normalised (elevator, aileron, rudder) commands, each held for 1–40 steps.
fn manoeuvre() -> impl Strategy<Value = Vec<([f64; 3], u32)>> {
    prop::collection::vec(
        ([-1.0f64..=1.0, -1.0f64..=1.0, -1.0f64..=1.0], 1u32..=40),
        1..12,
    )
}

/// Flies `m` from trim and calls `check` after every step.
fn fly(m: &[([f64; 3], u32)], mut check: impl FnMut(&Plant, &[f64; 3])) {
    let mut plant = gam_at_trim();
    let trim = plant.trim_point().commands;
    let mut previous = plant.effector_positions_rad();
    for &([e, a, r], hold) in m {
        let cmd = ActuatorCommands {
            elevator_norm: e,
            aileron_norm: a,
            rudder_norm: r,
            ..trim
        };
        for _ in 0..hold {
            plant.step(&cmd);
            check(&plant, &previous);
            previous = plant.effector_positions_rad();
        }
    }
}

proptest! {
    #![proptest_config(config(48))]

    #[test]
    fn effectors_stay_within_position_and_rate_limits(m in manoeuvre()) {
        let spec = gam_at_trim().airframe().actuators;
        let specs = [spec.elevator, spec.aileron, spec.rudder];
        let mut worst: Option<String> = None;
        fly(&m, |plant, previous| {
            let now = plant.effector_positions_rad();
            for ((s, p), p0) in specs.iter().zip(now).zip(previous) {
                let rate = (p - p0).abs() / plant.dt_s();
                let in_limits = p >= s.min_rad() - POSITION_TOL_RAD && p <= s.max_rad() + POSITION_TOL_RAD;
                if !in_limits || rate > s.rate_limit_radps() * (1.0 + RATE_REL_TOL) {
                    worst.get_or_insert(format!("{s:?}: position {p} rad, rate {rate} rad/s at t = {}", plant.time_s()));
                }
            }
        });
        prop_assert!(worst.is_none(), "{}", worst.unwrap_or_default());
    }

    #[test]
    fn quaternion_stays_unit_norm_through_any_manoeuvre(m in manoeuvre()) {
        let mut worst = 0.0f64;
        fly(&m, |plant, _| {
            worst = worst.max((plant.truth().attitude.quaternion().norm() - 1.0).abs());
        });
        prop_assert!(worst <= QUATERNION_NORM_TOL, "| |q| - 1 | reached {worst}");
    }
}

fn actuator_spec() -> impl Strategy<Value = ActuatorSpec> {
    // The loader's rules: min <= 0 <= max, min < max (zero deflection reachable).
    (
        -40.0f64..=0.0,
        0.5f64..=40.0,
        0.01f64..=0.5,
        10.0f64..=500.0,
    )
        .prop_map(|(min_deg, max_deg, tau_s, rate_limit_dps)| ActuatorSpec {
            tau_s,
            min_deg,
            max_deg,
            rate_limit_dps,
        })
}

proptest! {
    #![proptest_config(config(512))]

    #[test]
    fn normalised_mapping_round_trips_inside_the_limits(
        spec in actuator_spec(),
        norm in -1.0f64..=1.0,
        frac in 0.0f64..=1.0,
        any_norm in -1e6f64..=1e6,
    ) {
        // Any command lands within the limits.
        let r = spec.norm_to_rad(any_norm);
        prop_assert!(r >= spec.min_rad() && r <= spec.max_rad(), "{r} outside {spec:?}");
        // norm → rad → norm wherever the deflection is not clamped.
        let rad = spec.norm_to_rad(norm);
        if rad > spec.min_rad() && rad < spec.max_rad() {
            let back = spec.rad_to_norm(rad);
            prop_assert!((back - norm).abs() <= ROUND_TRIP_TOL, "{norm} -> {rad} -> {back}");
        }
        // rad → norm → rad for every deflection inside the limits.
        let inside = spec.min_rad() + frac * (spec.max_rad() - spec.min_rad());
        let again = spec.norm_to_rad(spec.rad_to_norm(inside));
        prop_assert!((again - inside).abs() <= ROUND_TRIP_TOL, "{inside} -> {again}");
    }
}

/// One edit of the file's text, by line.
#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    /// Replace the `token`-th number on a line by `with`.
    ReplaceNumber {
        line: usize,
        token: usize,
        with: String,
    },
    /// Drop the last element of an array on a line (a table one node short).
    ShortenArray(usize),
    InsertLine(usize, String),
    DuplicateLine(usize),
}

fn replacement_value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("0".to_string()),
        Just("-1".to_string()),
        Just("1e308".to_string()),
        Just("-1e-300".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("\"text\"".to_string()),
        Just("true".to_string()),
        Just("[]".to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        (-100i64..=100).prop_map(|v| v.to_string()),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    // Line indices are taken modulo the line count when applied.
    prop_oneof![
        any::<usize>().prop_map(Mutation::DeleteLine),
        (any::<usize>(), 0usize..8, replacement_value())
            .prop_map(|(line, token, with)| Mutation::ReplaceNumber { line, token, with }),
        any::<usize>().prop_map(Mutation::ShortenArray),
        (any::<usize>(), "[a-z_.=\\[\\]0-9 \"-]{0,24}")
            .prop_map(|(l, t)| Mutation::InsertLine(l, t)),
        any::<usize>().prop_map(Mutation::DuplicateLine),
    ]
}

/// Byte ranges of the numbers on a line (outside comments).
fn number_spans(line: &str) -> Vec<(usize, usize)> {
    let code = line.split('#').next().unwrap_or("");
    let mut spans = Vec::new();
    let mut start = None;
    for (i, c) in code
        .char_indices()
        .chain(std::iter::once((code.len(), ' ')))
    {
        let part_of_number = c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E');
        match (start, part_of_number) {
            (None, true) => start = Some(i),
            (Some(s), false) => {
                if code[s..i].bytes().any(|b| b.is_ascii_digit()) {
                    spans.push((s, i));
                }
                start = None;
            }
            _ => {}
        }
    }
    spans
}

fn apply(text: &str, mutations: &[Mutation]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for m in mutations {
        if lines.is_empty() {
            break;
        }
        let n = lines.len();
        match m {
            Mutation::DeleteLine(l) => {
                lines.remove(l % n);
            }
            Mutation::ReplaceNumber { line, token, with } => {
                let l = &mut lines[line % n];
                let spans = number_spans(l);
                if let Some(&(s, e)) = spans.get(token % spans.len().max(1)) {
                    l.replace_range(s..e, with);
                }
            }
            Mutation::ShortenArray(l) => {
                let l = &mut lines[l % n];
                if let (Some(comma), Some(close)) = (l.rfind(','), l.rfind(']')) {
                    if comma < close {
                        l.replace_range(comma..close, "");
                    }
                }
            }
            Mutation::InsertLine(l, t) => lines.insert(l % (n + 1), t.clone()),
            Mutation::DuplicateLine(l) => {
                let copy = lines[l % n].clone();
                lines.insert(l % n, copy);
            }
        }
    }
    lines.join("\n")
}

proptest! {
    #![proptest_config(config(160))]

    #[test]
    fn airframe_parser_answers_every_mutation_without_panicking(
        mutations in prop::collection::vec(mutation(), 1..4)
    ) {
        let text = apply(Airframe::builtin_text("gam").expect("builtin gam"), &mutations);
        match Airframe::from_toml_str(&text, "mutated") {
            Ok(af) => {
                // A file that validates must also build a plant or refuse with a reason.
                let _ = Plant::new(af, PlantOptions::default(), &M05_1000M);
            }
            Err(e @ AirframeError::Invalid { .. }) => {
                let field = e.field().unwrap_or_default().to_string();
                prop_assert!(!field.is_empty() && e.to_string().contains(&field), "{e}");
            }
            Err(AirframeError::Parse { message, .. }) => prop_assert!(!message.is_empty()),
            Err(e @ AirframeError::Io { .. }) => prop_assert!(false, "no file was read: {e}"),
        }
    }
}

#[test]
fn mutations_do_reach_the_validator() {
    // The mutation strategy is only useful if it produces both kinds of error and
    // valid files; check it on fixed edits.
    let gam = Airframe::builtin_text("gam").expect("builtin gam");
    let line_of = |key: &str| {
        gam.lines()
            .position(|l| l.starts_with(key))
            .expect("key in gam.toml")
    };
    let mass = line_of("mass_kg");
    let negative = apply(
        gam,
        &[Mutation::ReplaceNumber {
            line: mass,
            token: 0,
            with: "-1".to_string(),
        }],
    );
    let err = Airframe::from_toml_str(&negative, "t").expect_err("negative mass");
    assert_eq!(err.field(), Some("mass.mass_kg"), "{err}");
    let short = apply(gam, &[Mutation::ShortenArray(line_of("cl ="))]);
    let err = Airframe::from_toml_str(&short, "t").expect_err("short table");
    assert_eq!(err.field(), Some("aero.longitudinal.cl"), "{err}");
}
