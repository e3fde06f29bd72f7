//! The paper reproduction recomputed from its own log: run.csv holds, for
//! each control step, every input of the α law (r, ṙ, r̈, y, ŷ, η̂2, f, f′,
//! σ̂) as the law used it, printed to round-trip precision, so the design's
//! formulas (DESIGN.md §2, with §9's u = u_bs − σ̂) applied to those
//! columns give the logged u2.

use std::collections::HashMap;
use std::path::Path;

use backstep::fly::cli::{fly_file, Outputs};

/// |u2 recomputed − u2 logged| allowed (rad/s²): the formulas are the law's,
/// evaluated on the values it used, so only rounding order can differ.
const U2_TOL_RADPS2: f64 = 1e-6;

#[test]
fn u2_recomputed_from_run_csv_is_the_logged_u2() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    let outputs = Outputs {
        csv: true,
        plots: false,
        tlog: false,
        summary: false,
    };
    let (_, setup, _) = fly_file(
        &root.join("tests/maneuvers/paper.toml"),
        Some(dir.path()),
        outputs,
        &mut |_| {},
    )
    .expect("paper.toml flies");
    let p = &setup.params;
    let (c, kappa) = (p.num("BS_C_ALPHA"), p.num("BS_KAPPA"));
    let (gamma, eps) = (p.num("OBS_GAMMA"), p.num("OBS_EPS"));
    let k02 = gamma / (eps * eps);
    let u_max = p.num("U_MAX_Q");

    let csv = std::fs::read_to_string(dir.path().join("run.csv")).expect("run.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col: HashMap<&str, usize> = header.iter().enumerate().map(|(i, n)| (*n, i)).collect();
    let at = |name: &str| *col.get(name).unwrap_or_else(|| panic!("no column {name}"));
    let [r, r_dot, r_ddot, y, y_hat, eta2_hat, f, f_prime, sigma_hat, u2, held] = [
        "alpha_r_rad",
        "alpha_rdot_radps",
        "alpha_rddot_radps2",
        "alpha_y_rad",
        "alpha_yhat_rad",
        "qs_hat_radps",
        "alpha_f_radps",
        "alpha_fprime_1ps",
        "alpha_sigma_hat_radps2",
        "u2_radps2",
        "held",
    ]
    .map(at);
    let mut rows = 0;
    let mut worst = 0.0_f64;
    let mut sigma_seen = 0.0_f64;
    for line in lines {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.parse().expect("a number"))
            .collect();
        if v[held] != 0.0 {
            continue;
        }
        let z1 = v[y] - v[r];
        let lambda1 = -(v[f] - v[r_dot]) - c * z1;
        let z2 = v[eta2_hat] - lambda1;
        let dl = -v[f_prime] - c;
        let mu2 = k02 * (v[y] - v[y_hat]) - dl * (v[eta2_hat] + v[f]) - c * v[r_dot] - v[r_ddot];
        let u = (-mu2 - v[sigma_hat] - (1.0 + kappa * dl * dl) * z2 - z1).clamp(-u_max, u_max);
        worst = worst.max((u - v[u2]).abs());
        sigma_seen = sigma_seen.max(v[sigma_hat].abs());
        rows += 1;
    }
    assert!(rows > 90_000, "{rows} rows");
    // the term is exercised: σ̂ moves (the ideal plant's trim transient and
    // the sampling leave a small disturbance), by more than the tolerance
    assert!(
        p.num("OBS_A3") > 0.0,
        "the reproduction flies the disturbance estimate"
    );
    assert!(
        sigma_seen > 100.0 * U2_TOL_RADPS2,
        "σ̂ never exceeded {sigma_seen} rad/s²: the replay would not check its term"
    );
    assert!(worst <= U2_TOL_RADPS2, "u2 differs by up to {worst} rad/s²");
}
