//! Bad airframe files fail with a message that names the field.

use backstep_airframe::{Airframe, AirframeError, AirframeKind};

fn gam_text() -> String {
    Airframe::builtin_text("gam")
        .expect("builtin gam")
        .to_string()
}

/// Replaces the first line starting with `key =` by `replacement` (or drops it if empty).
fn edit_line(text: &str, key: &str, replacement: &str) -> String {
    let mut done = false;
    text.lines()
        .filter_map(|l| {
            if !done && l.starts_with(&format!("{key} =")) {
                done = true;
                (!replacement.is_empty()).then(|| replacement.to_string())
            } else {
                Some(l.to_string())
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn error_of(text: &str) -> AirframeError {
    Airframe::from_toml_str(text, "test.toml").expect_err("bad file must be refused")
}

#[test]
fn builtins_load_and_are_of_their_kind() {
    let gam = Airframe::builtin("gam").expect("gam");
    let ideal = Airframe::builtin("ideal").expect("ideal");
    assert_eq!(gam.kind, AirframeKind::SixDof);
    assert_eq!(ideal.kind, AirframeKind::Ideal);
    // "Using the same C_L(α)": the ideal file carries gam's table.
    assert_eq!(gam.aero.cl_table(), ideal.aero.cl_table());
    assert_eq!(gam.mass.mass_kg, 9100.0);
    assert_eq!(gam.mass.ixz_kgm2, 2500.0);
    assert_eq!(gam.actuators.elevator.rate_limit_dps, 150.0);
}

#[test]
fn load_reads_a_file_and_reports_a_missing_one() {
    let dir = std::env::temp_dir().join(format!("backstep-airframe-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("gam.toml");
    std::fs::write(&path, gam_text()).expect("write");
    let af = Airframe::load(&path).expect("loads");
    assert_eq!(af.name, "gam");
    let missing = dir.join("nope.toml");
    let err = Airframe::load(&missing).expect_err("missing file");
    assert!(
        matches!(err, AirframeError::Io { .. }) && err.to_string().contains("nope.toml"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_table_is_named() {
    let err = error_of(&edit_line(&gam_text(), "cm", ""));
    let msg = err.to_string();
    assert!(msg.contains("missing field `cm`"), "{msg}");
    assert!(msg.contains("test.toml"), "{msg}");
    // A whole block missing.
    let text = gam_text();
    let cut = text.find("[aero.lateral]").expect("lateral block");
    let msg = error_of(&text[..cut]).to_string();
    assert!(msg.contains("missing field `lateral`"), "{msg}");
}

#[test]
fn non_monotonic_alpha_grid_is_named_with_its_index() {
    let bad = "alpha_deg = [-10.0, -7.5, -5.0, -2.5, -2.5, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0, 22.5, \
               25.0, 27.5, 30.0, 32.5, 35.0, 37.5, 40.0, 42.5, 45.0, 47.5, 50.0, 52.5, 55.0, 57.5, 60.0]";
    let err = error_of(&edit_line(&gam_text(), "alpha_deg", bad));
    assert_eq!(err.field(), Some("aero.longitudinal.alpha_deg"));
    let msg = err.to_string();
    assert!(
        msg.contains("aero.longitudinal.alpha_deg: not strictly increasing at index 4"),
        "{msg}"
    );
}

#[test]
fn negative_inertia_is_named() {
    let err = error_of(&edit_line(&gam_text(), "ixx_kgm2", "ixx_kgm2 = -21000.0"));
    assert_eq!(err.field(), Some("mass.ixx_kgm2"));
    assert!(err.to_string().contains("must be positive"), "{err}");
    let err = error_of(&edit_line(&gam_text(), "ixz_kgm2", "ixz_kgm2 = 60000.0"));
    assert_eq!(err.field(), Some("mass.ixz_kgm2"), "{err}");
}

#[test]
fn other_bad_values_are_named() {
    let cases = [
        ("cd", "cd = [0.1, 0.2]", "aero.longitudinal.cd"),
        ("mass_kg", "mass_kg = 0.0", "mass.mass_kg"),
        ("max_thrust_n", "max_thrust_n = -1.0", "engine.max_thrust_n"),
        ("tau_s", "tau_s = 0.0", "engine.tau_s"),
    ];
    for (key, line, field) in cases {
        let err = error_of(&edit_line(&gam_text(), key, line));
        assert_eq!(err.field(), Some(field), "{err}");
        assert!(err.to_string().contains(field), "{err}");
    }
    // Unknown keys (typos) are refused, not ignored.
    let err = error_of(&gam_text().replace("mass_kg =", "mass_kgs ="));
    assert!(err.to_string().contains("mass_kgs"), "{err}");
    // An ideal airframe without its [ideal] block.
    let ideal = Airframe::builtin_text("ideal")
        .expect("ideal")
        .replace("[ideal]", "")
        .replace("cy_beta_per_rad = -0.6708\n", "");
    let err = error_of(&ideal);
    assert!(err.to_string().contains("ideal"), "{err}");
}
