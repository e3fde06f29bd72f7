//! `backstep compare`: every registered law flies alpha-steps and
//! roll-doublet on gam at 400 Hz and passes every criterion (the
//! MIL-F-8785C Level 1 roll criteria, the α rise time and overshoot), and
//! the table names every law and every criterion.

use std::path::PathBuf;

use backstep::control::laws::LAWS;
use backstep::fly::compare::{compare, parse_laws, table};

fn script(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("tests/maneuvers/{name}.toml"))
}

#[test]
fn every_law_passes_alpha_steps_and_roll_doublet() {
    let laws = parse_laws("all").expect("all");
    assert_eq!(laws.len(), LAWS.len());
    assert!(laws.len() >= 4, "the three baselines are registered");
    let all = compare(&[script("alpha-steps"), script("roll-doublet")], &laws).expect("flies");
    for s in &all {
        for run in &s.runs {
            let failed: Vec<String> = run
                .outcome
                .results
                .iter()
                .filter(|r| !r.pass)
                .map(|r| format!("{} = {} {}", r.name, r.measured, r.unit))
                .collect();
            assert!(run.passed(), "{} on {}: {failed:?}", run.law, s.name);
        }
    }
    let md = table(&all, true);
    for law in LAWS {
        assert!(md.contains(law.name), "{} missing from the table", law.name);
    }
    for r in &all[1].runs[0].outcome.results {
        assert!(
            md.contains(&r.name.replace('|', "\\|")),
            "{} missing",
            r.name
        );
    }
    assert!(
        md.contains("surface-rate RMS")
            && md.contains("max |β| in rolls".replace('|', "\\|").as_str())
    );
}

#[test]
fn laws_are_named_or_refused() {
    let two = parse_laws("pid, indi").expect("two");
    assert_eq!(
        two.iter().map(|l| l.name).collect::<Vec<_>>(),
        ["pid", "indi"]
    );
    let e = parse_laws("pid,lqr").expect_err("unknown");
    assert!(
        e.contains("lqr") && e.contains("observer-backstepping"),
        "{e}"
    );
    assert!(parse_laws(" , ").is_err());
}
