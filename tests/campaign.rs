//! `backstep campaign`: shards are slices of one case list, a seed gives
//! the same rows, a case's values come from (seed, index) alone, the
//! command printed for a failing case re-flies it, and bad files are
//! refused with their line.

use std::path::{Path, PathBuf};
use std::process::Command;

use backstep::campaign::draw::case;
use backstep::campaign::file::{self, Campaign};
use backstep::campaign::results::{Table, Verdict};
use backstep::campaign::{fly_case, summary};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A small campaign over both shipped maneuvers: model errors, noise,
/// bias, delay, the aircraft's own mass and pitching moment, seeds. The
/// delay reaches far enough (up to 0.12 s) that some cases fail.
fn campaign_text(cases: usize) -> String {
    let m = root().join("tests/maneuvers");
    format!(
        r#"
name = "test"
seed = 99
cases = {cases}
scripts = ["{}", "{}"]

[[dispersion]]
param = "MDL_CL_SCL"
dist = "normal"
mean = 1.0
sd = 0.1
clamp = true

[[dispersion]]
param = "SIM_DELAY"
dist = "uniform"
min = 0.01
max = 0.12

[[dispersion]]
param = "SIM_NOISE_ALPHA"
dist = "uniform"
min = 0.0
max = 0.1

[[dispersion]]
param = "SIM_MASS_SCL"
dist = "normal"
mean = 1.0
sd = 0.05
clamp = true

[[dispersion]]
param = "SIM_CM_OFS"
dist = "uniform"
min = -0.005
max = 0.005

[[dispersion]]
param = "SIM_SEED"
dist = "uniform"
min = 1
max = 1000000
"#,
        m.join("alpha-steps.toml").display(),
        m.join("roll-doublet.toml").display()
    )
}

fn write_campaign(dir: &Path, cases: usize) -> PathBuf {
    let p = dir.join("c.toml");
    std::fs::write(&p, campaign_text(cases)).expect("campaign written");
    p
}

fn parse(cases: usize) -> Campaign {
    file::parse(&campaign_text(cases), "c.toml", &mut |p| {
        std::fs::read_to_string(p).map_err(|e| e.to_string())
    })
    .expect("the test campaign parses")
}

/// Run the binary; (exit code, stdout, stderr).
fn backstep(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(args)
        .output()
        .expect("backstep runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn run(file: &Path, out: &Path, extra: &[&str]) -> Table {
    let mut args = vec![
        "campaign",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = backstep(&args);
    assert!(
        code == 0 || code == 1,
        "exit {code}\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
    assert!(stdout.contains("cases/s"), "{stdout}");
    Table::read_parquet(&out.join("results.parquet")).expect("results.parquet reads")
}

const CASES: usize = 6;

#[test]
fn shards_together_are_the_unsharded_run_and_a_seed_gives_the_same_rows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = write_campaign(dir.path(), CASES);
    let whole = run(&file, &dir.path().join("whole"), &[]);
    assert_eq!(whole.rows.len(), CASES);
    let indices: Vec<u64> = whole.rows.iter().map(|r| r.case).collect();
    assert_eq!(
        indices,
        (0..CASES as u64).collect::<Vec<_>>(),
        "sorted by case"
    );
    assert!(
        whole.rows.iter().all(|r| r.verdict != Verdict::Error),
        "every case flies: {:?}",
        whole.rows.iter().map(|r| &r.error).collect::<Vec<_>>()
    );

    let first = run(&file, &dir.path().join("s1"), &["--shard", "1/2"]);
    let second = run(
        &file,
        &dir.path().join("s2"),
        &["--shard", "2/2", "--jobs", "1"],
    );
    assert_eq!(first.rows.len() + second.rows.len(), CASES);
    assert_eq!(first.criteria, whole.criteria);
    assert_eq!(first.dispersions, whole.dispersions);
    let merged: Vec<_> = first.rows.iter().chain(&second.rows).cloned().collect();
    assert_eq!(
        merged, whole.rows,
        "the shards in order are the whole run, row for row"
    );

    let again = run(&file, &dir.path().join("again"), &["--jobs", "1"]);
    assert_eq!(
        again, whole,
        "the same seed, the same rows (whatever the jobs)"
    );
    let summary = std::fs::read_to_string(dir.path().join("whole/summary.md")).expect("summary.md");
    assert!(summary.contains("pass rate"), "{summary}");
}

#[test]
fn a_case_depends_on_seed_and_index_alone() {
    let (ten, hundred) = (parse(10), parse(100));
    for i in [0, 3, 7, 9] {
        assert_eq!(case(&ten, i), case(&hundred, i), "case {i}");
    }
    assert_ne!(case(&ten, 7).values, case(&ten, 8).values);
    // flown, case 7 is the same row in both
    let r10 = fly_case(&ten, &case(&ten, 7));
    let r100 = fly_case(&hundred, &case(&hundred, 7));
    assert_eq!(r10, r100);
    assert_eq!(r10.case, 7);
    assert_eq!(
        r10.script, "roll-doublet",
        "odd cases fly the second script"
    );
}

/// The command the summary prints for a failing case flies it alone: its
/// criteria measure what the campaign measured, and it writes run.csv.
#[test]
fn the_printed_command_re_flies_a_failing_case() {
    let c = parse(40);
    // the first failing case, searched from the start (the delay's upper
    // range fails the α steps' overshoot)
    let (row, index) = (0..40)
        .map(|i| (fly_case(&c, &case(&c, i)), i))
        .find(|(r, _)| r.verdict == Verdict::Fail)
        .expect("some case of 40 fails");
    let dir = tempfile::tempdir().expect("tempdir");
    let t = backstep::campaign::table(&c, vec![row.clone()]);
    let cmd = summary::fly_command(&c, &t, &row, dir.path());
    let words: Vec<&str> = cmd.split_whitespace().collect();
    assert_eq!(&words[..2], ["backstep", "fly"], "{cmd}");
    let (code, stdout, stderr) = backstep(&words[1..]);
    assert_eq!(code, 1, "the case fails alone too\n{stdout}\n{stderr}");
    let case_dir = dir.path().join("refly").join(format!("case-{index}"));
    let flown = std::fs::read_dir(&case_dir)
        .expect("the case's folder")
        .next()
        .expect("one script folder")
        .expect("entry")
        .path();
    assert!(flown.join("run.csv").is_file(), "run.csv written");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(flown.join("summary.json")).expect("summary.json"),
    )
    .expect("json");
    let measured: Vec<Option<f64>> = json["criteria"]
        .as_array()
        .expect("criteria")
        .iter()
        .map(|k| k["measured"].as_f64())
        .collect();
    let offset = t
        .criteria
        .iter()
        .position(|k| k.script == row.script)
        .expect("the script's columns");
    let campaign: Vec<Option<f64>> = row.criteria[offset..offset + measured.len()]
        .iter()
        .map(|v| v.filter(|x| x.is_finite()))
        .collect();
    // the same flight: the same figures to round-off (a criterion computed
    // from the trace the campaign keeps and from run.csv's may differ in the
    // last digit)
    const SAME_FLIGHT_REL: f64 = 1e-9;
    assert_eq!(measured.len(), campaign.len(), "{cmd}");
    for (alone, in_campaign) in measured.iter().zip(&campaign) {
        match (alone, in_campaign) {
            (Some(a), Some(b)) => assert!(
                (a - b).abs() <= SAME_FLIGHT_REL * a.abs().max(b.abs()).max(1.0),
                "{cmd}: {a} alone, {b} in the campaign"
            ),
            (a, b) => assert_eq!(a, b, "{cmd}"),
        }
    }
}

#[test]
fn bad_campaign_files_are_refused_with_their_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases = [
        (
            "\"SIM_DELAY\"",
            "\"SIM_DELAYED\"",
            "unknown parameter `SIM_DELAYED`",
        ),
        (
            "max = 0.12",
            "max = 0.9",
            "dispersion[1].max: SIM_DELAY: 0.9 outside",
        ),
        ("sd = 0.1", "sd = -1", "dispersion[0].sd: must be"),
        (
            "dist = \"uniform\"\nmin = 0.01",
            "dist = \"lognormal\"\nmin = 0.01",
            "unknown variant `lognormal`",
        ),
    ];
    for (from, to, message) in cases {
        let text = campaign_text(4).replacen(from, to, 1);
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, &text).expect("written");
        let (code, _, stderr) = backstep(&[
            "campaign",
            p.to_str().unwrap(),
            "--out",
            dir.path().join("out").to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{to}: {stderr}");
        assert!(stderr.contains(message), "{to}: {stderr}");
        let line = text
            .lines()
            .position(|l| to.lines().next().is_some_and(|t| l.contains(t)))
            .map(|i| i + 1)
            .expect("the changed line");
        let shown = format!("bad.toml:{line}:");
        assert!(
            stderr.contains(&shown),
            "{to}: expected {shown} in {stderr}"
        );
    }
    let (code, _, stderr) = backstep(&[
        "campaign",
        "no/such/campaign.toml",
        "--out",
        dir.path().join("out").to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("no/such/campaign.toml"), "{stderr}");
    let good = write_campaign(dir.path(), 4);
    let (code, _, stderr) = backstep(&[
        "campaign",
        good.to_str().unwrap(),
        "--shard",
        "3/2",
        "--out",
        dir.path().join("out").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("1 ≤ I ≤ N"), "{stderr}");
}
