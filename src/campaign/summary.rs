//! What a campaign's results say: the pass rate (overall and per script),
//! each criterion's percentiles, the failure rate against each dispersed
//! parameter, the worst cases, and for every failing case the `backstep
//! fly` command that re-flies it alone. Pure: text out.

use std::fmt::Write as _;
use std::path::Path;

use super::file::Campaign;
use super::results::{Row, Table, Verdict};

/// The `p`-th percentile (0 < p ≤ 100) of sorted values, nearest rank: the
/// smallest value with at least p % of the values at or below it.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Cases by verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counts {
    pub pass: usize,
    pub fail: usize,
    pub error: usize,
}

impl Counts {
    pub fn of<'a>(rows: impl Iterator<Item = &'a Row>) -> Counts {
        let mut c = Counts::default();
        for r in rows {
            match r.verdict {
                Verdict::Pass => c.pass += 1,
                Verdict::Fail => c.fail += 1,
                Verdict::Error => c.error += 1,
            }
        }
        c
    }

    pub fn total(&self) -> usize {
        self.pass + self.fail + self.error
    }

    /// Passing cases over all cases (errors count as not passing), %.
    pub fn pass_rate(&self) -> f64 {
        if self.total() == 0 {
            f64::NAN
        } else {
            100.0 * self.pass as f64 / self.total() as f64
        }
    }
}

/// One criterion's figures over the cases that flew its script.
#[derive(Debug, Clone, PartialEq)]
pub struct CriterionStats {
    pub column: String,
    pub unit: String,
    pub bound: f64,
    pub n: usize,
    /// cases whose value is above the bound (or does not exist)
    pub over: usize,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub max: f64,
}

/// One bin of a dispersed parameter's values.
#[derive(Debug, Clone, PartialEq)]
pub struct Bin {
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
    /// cases in the bin that did not pass
    pub failed: usize,
}

impl Bin {
    /// Cases in the bin that did not pass, %.
    pub fn failure_rate(&self) -> f64 {
        100.0 * self.failed as f64 / self.n as f64
    }
}

/// How the failures of one script's cases follow one dispersed parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivity {
    pub script: String,
    pub param: String,
    pub bins: Vec<Bin>,
    /// the largest minus the smallest failure rate of its bins (points of %)
    pub spread: f64,
    /// that difference over its standard error (the two-proportion z
    /// statistic, pooled): how far it stands above chance. The largest of
    /// several bins' differences is ~2.3 on average from chance alone
    /// with five bins; 0 where nothing failed or everything did.
    pub z: f64,
}

/// At most this many distinct values, each drawn twice or more on average,
/// get a bin each; otherwise the values are put into [`QUANTILE_BINS`] bins
/// of equal count.
const DISTINCT_BINS: usize = 8;
const QUANTILE_BINS: usize = 5;

/// The bins of (value, failed) points sorted by value.
fn bins(pts: &[(f64, bool)]) -> Vec<Bin> {
    let mut distinct: Vec<f64> = pts.iter().map(|p| p.0).collect();
    distinct.dedup();
    // a bin per value where the values are few and repeat (a choice, a
    // small whole-number range), else equal-count bins
    let few = distinct.len() <= DISTINCT_BINS && 2 * distinct.len() <= pts.len();
    let groups: Vec<&[(f64, bool)]> = if few {
        pts.chunk_by(|a, b| a.0 == b.0).collect()
    } else {
        (0..QUANTILE_BINS)
            .map(|i| &pts[pts.len() * i / QUANTILE_BINS..pts.len() * (i + 1) / QUANTILE_BINS])
            .filter(|g| !g.is_empty())
            .collect()
    };
    groups
        .iter()
        .map(|g| Bin {
            lo: g[0].0,
            hi: g[g.len() - 1].0,
            n: g.len(),
            failed: g.iter().filter(|p| p.1).count(),
        })
        .collect()
}

/// (spread in points of %, z) between the bins of the highest and the
/// lowest failure rate.
fn spread_z(bins: &[Bin]) -> (f64, f64) {
    let by_rate = |a: &&Bin, b: &&Bin| a.failure_rate().total_cmp(&b.failure_rate());
    let (Some(hi), Some(lo)) = (bins.iter().max_by(by_rate), bins.iter().min_by(by_rate)) else {
        return (0.0, 0.0);
    };
    let spread = hi.failure_rate() - lo.failure_rate();
    let (n1, n2) = (hi.n as f64, lo.n as f64);
    let pooled = (hi.failed + lo.failed) as f64 / (n1 + n2);
    let se = (pooled * (1.0 - pooled) * (1.0 / n1 + 1.0 / n2)).sqrt();
    let z = if se > 0.0 { spread / 100.0 / se } else { 0.0 };
    (spread, z)
}

/// Failure rates in bins of each dispersed parameter, script by script
/// (the scripts' own failure rates differ too much to mix them), the
/// strongest dependence (largest z) first.
pub fn sensitivities(t: &Table) -> Vec<Sensitivity> {
    let mut scripts: Vec<&str> = t.rows.iter().map(|r| r.script.as_str()).collect();
    scripts.sort_unstable();
    scripts.dedup();
    let mut out = Vec::new();
    for script in scripts {
        for (k, d) in t.dispersions.iter().enumerate() {
            let mut pts: Vec<(f64, bool)> = t
                .rows
                .iter()
                .filter(|r| r.script == script)
                .filter_map(|r| r.values[k].map(|v| (v, r.verdict != Verdict::Pass)))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let bins = bins(&pts);
            let (spread, z) = spread_z(&bins);
            out.push(Sensitivity {
                script: script.to_string(),
                param: d.param.clone(),
                bins,
                spread,
                z,
            });
        }
    }
    out.sort_by(|a, b| b.z.total_cmp(&a.z).then(b.spread.total_cmp(&a.spread)));
    out
}

/// Each criterion's percentiles over the cases that measured it.
pub fn criterion_stats(t: &Table) -> Vec<CriterionStats> {
    t.criteria
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let mut v: Vec<f64> = t.rows.iter().filter_map(|r| r.criteria[k]).collect();
            // a figure that does not exist (NaN) ranks as the worst
            for x in &mut v {
                if x.is_nan() {
                    *x = f64::INFINITY;
                }
            }
            v.sort_by(f64::total_cmp);
            CriterionStats {
                column: c.column(),
                unit: c.unit.clone(),
                bound: c.bound,
                n: v.len(),
                over: v.iter().filter(|x| **x > c.bound).count(),
                p50: percentile(&v, 50.0),
                p90: percentile(&v, 90.0),
                p99: percentile(&v, 99.0),
                max: v.last().copied().unwrap_or(f64::NAN),
            }
        })
        .collect()
}

/// The flown cases that did not pass, worst first (by measured / bound of
/// their worst criterion; a diverged flight is the worst).
pub fn worst(t: &Table) -> Vec<&Row> {
    let mut v: Vec<&Row> = t
        .rows
        .iter()
        .filter(|r| r.verdict == Verdict::Fail)
        .collect();
    v.sort_by(|a, b| {
        b.worst_ratio
            .unwrap_or(0.0)
            .total_cmp(&a.worst_ratio.unwrap_or(0.0))
            .then(a.case.cmp(&b.case))
    });
    v
}

/// A word for a shell, quoted when it needs to be.
fn shell_word(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./=:+,".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The `backstep fly` command that re-flies `row`'s case alone, writing
/// its run.csv, plots and summary under `out/refly/case-INDEX`.
pub fn fly_command(c: &Campaign, t: &Table, row: &Row, out: &Path) -> String {
    let path = c
        .scripts
        .iter()
        .find(|(_, s)| s.name == row.script)
        .map(|(p, _)| p.display().to_string())
        .unwrap_or_else(|| row.script.clone());
    let dir = out.join("refly").join(format!("case-{}", row.case));
    let mut cmd = format!(
        "backstep fly {} --out {}",
        shell_word(&path),
        shell_word(&dir.display().to_string())
    );
    for (d, v) in t.dispersions.iter().zip(&row.values) {
        if let Some(v) = v {
            // the value is a REAL32's decimal: it parses back to the same REAL32
            let _ = write!(cmd, " --set {}={v}", d.param);
        }
    }
    cmd
}

fn num(v: f64) -> String {
    if v.is_nan() {
        "—".to_string()
    } else if v.is_infinite() {
        "∞".to_string()
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

/// What the flying cost, for the last lines of the summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Speed {
    pub jobs: usize,
    pub cases: usize,
    pub wall_s: f64,
    pub sim_s: f64,
    /// the process's CPU time while flying (None where it cannot be read)
    pub cpu_s: Option<f64>,
}

impl Speed {
    pub fn text(&self) -> String {
        let mut s = format!(
            "{} cases in {:.2} s with {} jobs: {:.1} cases/s",
            self.cases,
            self.wall_s,
            self.jobs,
            self.cases as f64 / self.wall_s
        );
        match self.cpu_s {
            Some(cpu) => {
                let _ = write!(
                    s,
                    "; {:.0} s simulated in {:.2} CPU-seconds: {:.0} simulated seconds per CPU-second",
                    self.sim_s,
                    cpu,
                    self.sim_s / cpu
                );
            }
            None => {
                let _ = write!(
                    s,
                    "; {:.0} s simulated (CPU time not available here)",
                    self.sim_s
                );
            }
        }
        s
    }
}

/// The summary as Markdown (summary.md); `worst_n` worst cases are listed
/// in full, and every failing case's command at the end.
pub fn markdown(c: &Campaign, t: &Table, out: &Path, range: &str, speed: Option<&Speed>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Campaign `{}`\n", c.name);
    if !c.description.is_empty() {
        let _ = writeln!(s, "{}\n", c.description);
    }
    let _ = writeln!(
        s,
        "File `{}`, seed {}, {} cases ({range}); scripts: {}. Dispersed: {}.\n",
        c.file,
        c.seed,
        c.cases,
        c.scripts
            .iter()
            .map(|(_, s)| format!("`{}`", s.name))
            .collect::<Vec<_>>()
            .join(", "),
        if t.dispersions.is_empty() {
            "nothing".to_string()
        } else {
            t.dispersions
                .iter()
                .map(|d| format!("`{}`", d.param))
                .collect::<Vec<_>>()
                .join(", ")
        }
    );
    s.push_str("## Verdicts\n\n| script | cases | pass | fail | error | pass rate |\n|---|---:|---:|---:|---:|---:|\n");
    let mut line = |name: &str, k: Counts| {
        let _ = writeln!(
            s,
            "| {name} | {} | {} | {} | {} | {:.1} % |",
            k.total(),
            k.pass,
            k.fail,
            k.error,
            k.pass_rate()
        );
    };
    for (_, script) in &c.scripts {
        line(
            &script.name,
            Counts::of(t.rows.iter().filter(|r| r.script == script.name)),
        );
    }
    line("**all**", Counts::of(t.rows.iter()));

    s.push_str("\n## Criteria\n\nPercentiles (nearest rank) over the cases that flew the script; ∞: the figure does not exist (e.g. a response that never reaches 90 %).\n\n| criterion | unit | bound | cases | over the bound | p50 | p90 | p99 | max |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for k in criterion_stats(t) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            k.column,
            k.unit,
            num(k.bound),
            k.n,
            k.over,
            num(k.p50),
            num(k.p90),
            num(k.p99),
            num(k.max)
        );
    }

    let sens = sensitivities(t);
    if !sens.is_empty() {
        s.push_str("\n## Failures by dispersion\n\nScript by script, the failure rate (fail or error) in bins of each dispersed value (five equal-count bins, or one per value where there are few). The spread is the largest minus the smallest bin's rate, z that difference over its standard error: the largest of five bins' differences is about 2.3 from chance alone, so a z well above 3 says the failures follow the parameter. The strongest first.\n\n| script | parameter | z | spread | bins: value range → failure rate (cases) |\n|---|---|---:|---:|---|\n");
        for x in &sens {
            let bins: Vec<String> = x
                .bins
                .iter()
                .map(|b| {
                    let r = if b.lo == b.hi {
                        num(b.lo)
                    } else {
                        format!("{}–{}", num(b.lo), num(b.hi))
                    };
                    format!("{r} → {:.1} % ({})", b.failure_rate(), b.n)
                })
                .collect();
            let _ = writeln!(
                s,
                "| {} | `{}` | {:.1} | {:.1} | {} |",
                x.script,
                x.param,
                x.z,
                x.spread,
                bins.join("; ")
            );
        }
    }

    let w = worst(t);
    if !w.is_empty() {
        s.push_str("\n## Worst cases\n\n| case | script | worst criterion | measured / bound |");
        for d in &t.dispersions {
            let _ = write!(s, " {} |", d.param);
        }
        s.push_str("\n|---:|---|---|---:|");
        s.push_str(&"---:|".repeat(t.dispersions.len()));
        s.push('\n');
        for r in w.iter().take(WORST_LISTED) {
            let _ = write!(
                s,
                "| {} | {} | {} | {} |",
                r.case,
                r.script,
                r.divergence
                    .as_deref()
                    .map(|d| format!("diverged ({d})"))
                    .or_else(|| r.worst_criterion.clone())
                    .unwrap_or_default(),
                num(r.worst_ratio.unwrap_or(f64::NAN))
            );
            for v in &r.values {
                let _ = write!(s, " {} |", v.map_or("—".to_string(), |v| v.to_string()));
            }
            s.push('\n');
        }
        let _ = writeln!(
            s,
            "\n## Re-fly a failing case\n\nEach command flies one case alone, as the campaign flew it, and writes its run.csv, plots and summary.json under `{}`. Every failing case, worst first:\n\n```sh",
            out.join("refly").display()
        );
        for r in &w {
            let _ = writeln!(s, "{}", fly_command(c, t, r, out));
        }
        s.push_str("```\n");
    }
    let errors: Vec<&Row> = t
        .rows
        .iter()
        .filter(|r| r.verdict == Verdict::Error)
        .collect();
    if !errors.is_empty() {
        s.push_str("\n## Cases not flown\n\n| case | script | why |\n|---:|---|---|\n");
        for r in errors {
            let _ = writeln!(
                s,
                "| {} | {} | {} |",
                r.case,
                r.script,
                r.error.as_deref().unwrap_or("").replace('|', "\\|")
            );
        }
    }
    if let Some(sp) = speed {
        let _ = writeln!(s, "\n## Speed\n\n{}.", sp.text());
    }
    s
}

/// How many (script, parameter) dependences the console lists.
const SENSITIVITIES_SHOWN: usize = 5;

/// How many worst cases the tables list.
pub const WORST_LISTED: usize = 10;

/// The console's summary: verdicts, each criterion's percentiles, the
/// parameters the failures follow most, the worst cases with their commands.
pub fn console(c: &Campaign, t: &Table, out: &Path) -> String {
    let mut s = String::new();
    let all = Counts::of(t.rows.iter());
    let _ = writeln!(
        s,
        "campaign {}: {} cases, {} pass, {} fail, {} not flown: pass rate {:.1} %",
        c.name,
        all.total(),
        all.pass,
        all.fail,
        all.error,
        all.pass_rate()
    );
    for (_, script) in &c.scripts {
        let k = Counts::of(t.rows.iter().filter(|r| r.script == script.name));
        let _ = writeln!(
            s,
            "  {:<24} {:>6} cases  pass rate {:.1} %",
            script.name,
            k.total(),
            k.pass_rate()
        );
    }
    let stats = criterion_stats(t);
    let w = stats
        .iter()
        .map(|k| k.column.chars().count())
        .max()
        .unwrap_or(9)
        .max(9);
    let _ = writeln!(
        s,
        "\n  {:<w$} {:>8} {:>6} {:>10} {:>10} {:>10} {:>10}",
        "criterion", "bound", "over", "p50", "p90", "p99", "max"
    );
    for k in &stats {
        let _ = writeln!(
            s,
            "  {:<w$} {:>8} {:>6} {:>10} {:>10} {:>10} {:>10}  {}",
            k.column,
            num(k.bound),
            k.over,
            num(k.p50),
            num(k.p90),
            num(k.p99),
            num(k.max),
            k.unit
        );
    }
    let sens = sensitivities(t);
    if !sens.is_empty() {
        s.push_str("\n  failures against the dispersions (z: the highest minus the lowest bin's failure rate over its standard error; ~2.3 from chance):\n");
    }
    for x in sens
        .iter()
        .filter(|x| x.spread > 0.0)
        .take(SENSITIVITIES_SHOWN)
    {
        let hi = x
            .bins
            .iter()
            .max_by(|a, b| a.failure_rate().total_cmp(&b.failure_rate()))
            .expect("a spread needs bins");
        let lo = x
            .bins
            .iter()
            .min_by(|a, b| a.failure_rate().total_cmp(&b.failure_rate()))
            .expect("a spread needs bins");
        let _ = writeln!(
            s,
            "  {:<16} {:<20} z {:>5.1}: {:.1} % fail at {}–{}, {:.1} % at {}–{}",
            x.script,
            x.param,
            x.z,
            hi.failure_rate(),
            num(hi.lo),
            num(hi.hi),
            lo.failure_rate(),
            num(lo.lo),
            num(lo.hi)
        );
    }
    let worst = worst(t);
    if !worst.is_empty() {
        let _ = writeln!(s, "\n  worst cases (all {} in summary.md):", worst.len());
        for r in worst.iter().take(5) {
            let _ = writeln!(
                s,
                "  case {} ({}, {} = {}):\n    {}",
                r.case,
                r.script,
                r.worst_criterion.as_deref().unwrap_or(""),
                num(r.worst_ratio.unwrap_or(f64::NAN)),
                fly_command(c, t, r, out)
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::results::DispersionColumn;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), 50.0);
        assert_eq!(percentile(&v, 90.0), 90.0);
        assert_eq!(percentile(&v, 99.0), 99.0);
        assert_eq!(percentile(&v, 100.0), 100.0);
        assert_eq!(percentile(&[3.0], 50.0), 3.0);
        assert!(percentile(&[], 50.0).is_nan());
    }

    fn row(case: u64, v: f64, verdict: Verdict) -> Row {
        Row {
            case,
            script: "s".to_string(),
            values: vec![Some(v), Some(1.0)],
            verdict,
            worst_ratio: Some(if verdict == Verdict::Pass { 0.5 } else { 2.0 }),
            worst_criterion: None,
            divergence: None,
            error: None,
            sim_s: 1.0,
            criteria: vec![],
        }
    }

    #[test]
    fn failures_that_follow_a_parameter_are_found() {
        // failures at the top fifth of `A`; `B` constant
        let rows: Vec<Row> = (0..100)
            .map(|i| {
                row(
                    i,
                    i as f64,
                    if i >= 80 {
                        Verdict::Fail
                    } else {
                        Verdict::Pass
                    },
                )
            })
            .collect();
        let t = Table {
            dispersions: ["A", "B"]
                .map(|p| DispersionColumn {
                    param: p.to_string(),
                    units: "-".to_string(),
                })
                .to_vec(),
            criteria: vec![],
            rows,
        };
        let s = sensitivities(&t);
        assert_eq!(s[0].param, "A");
        assert_eq!(s[0].bins.len(), QUANTILE_BINS);
        assert_eq!(s[0].spread, 100.0);
        assert_eq!(s[0].bins[4].failure_rate(), 100.0);
        assert_eq!((s[0].bins[4].lo, s[0].bins[4].hi), (80.0, 99.0));
        // 20 of 20 against 0 of 20: pooled p = 1/2, se = sqrt(1/4 · 2/20)
        let z = 1.0 / (0.25f64 * 0.1).sqrt();
        assert!((s[0].z - z).abs() < 1e-12, "{}", s[0].z);
        assert_eq!(s[1].param, "B");
        assert_eq!(s[1].bins.len(), 1, "one value, one bin");
        assert_eq!((s[1].spread, s[1].z), (0.0, 0.0));
        assert_eq!(worst(&t).len(), 20);
    }

    #[test]
    fn shell_words_are_quoted_when_needed() {
        assert_eq!(
            shell_word("tests/maneuvers/a.toml"),
            "tests/maneuvers/a.toml"
        );
        assert_eq!(shell_word("a b"), "'a b'");
        assert_eq!(shell_word("it's"), "'it'\\''s'");
    }
}
