//! The campaign file (TOML) → a validated [`Campaign`]: the seed, the
//! number of cases, the maneuver scripts and the dispersions. Pure: the
//! caller reads the files ([`load`] does both, for the command line).
//!
//! ```toml
//! name = "example"
//! seed = 2026
//! cases = 1000
//! scripts = ["../maneuvers/alpha-steps.toml", "../maneuvers/roll-doublet.toml"]
//!
//! [[dispersion]]
//! param = "MDL_CL_SCL"      # any parameter of the table, SIM_* plant options included
//! dist = "normal"
//! mean = 1.0
//! sd = 0.1
//! clamp = true              # draws outside the parameter's range are clamped to it
//! ```
//!
//! Every error names the file, the line and the field, as a script's do.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::fly::script::locate::{line_of, toml_error, Ctx};
use crate::fly::script::{self, Script, ScriptError};
use crate::params::{self, ParamSet, ParamSpec};

/// How a dispersed value is drawn.
#[derive(Debug, Clone, PartialEq)]
pub enum Distribution {
    /// Uniform on `[min, max)`; for an integer parameter, each whole number
    /// of `min..=max` equally likely.
    Uniform { min: f64, max: f64 },
    /// Normal; `clamp`: a draw outside the parameter's range is moved to the
    /// nearest end of it (otherwise such a case is not flown: an error row).
    Normal { mean: f64, sd: f64, clamp: bool },
    /// One of the values, each equally likely.
    Choice { values: Vec<f64> },
}

/// One dispersed parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Dispersion {
    /// the parameter table's name (SIM_* plant options included)
    pub param: &'static str,
    pub dist: Distribution,
    /// 1-based line of its `[[dispersion]]` entry
    pub line: usize,
}

impl Dispersion {
    /// The parameter's row in the table.
    pub fn spec(&self) -> &'static ParamSpec {
        let i = params::index_of(self.param).expect("validated at parse time");
        &params::specs()[i]
    }
}

/// A validated campaign; its scripts are parsed and checked too.
#[derive(Debug, Clone)]
pub struct Campaign {
    pub file: String,
    pub name: String,
    pub description: String,
    pub seed: u64,
    pub cases: usize,
    /// (the path the script is read from, the script); case `i` flies
    /// script `i mod scripts.len()`
    pub scripts: Vec<(PathBuf, Script)>,
    pub dispersions: Vec<Dispersion>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCampaign {
    name: Option<String>,
    #[serde(default)]
    description: String,
    seed: Spanned<i64>,
    cases: Spanned<i64>,
    scripts: Spanned<Vec<Spanned<String>>>,
    #[serde(default)]
    dispersion: Vec<Spanned<RawDispersion>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum DistKind {
    Uniform,
    Normal,
    Choice,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDispersion {
    param: String,
    dist: DistKind,
    min: Option<f64>,
    max: Option<f64>,
    mean: Option<f64>,
    sd: Option<f64>,
    clamp: Option<bool>,
    values: Option<Vec<f64>>,
}

/// The largest case count a campaign file may ask for (a row is kept in
/// memory per case until the results are written).
pub const MAX_CASES: i64 = 10_000_000;

/// Parse and validate a campaign. `file` names it in errors; `read_script`
/// reads a script's text from its resolved path (relative paths in
/// `scripts` are relative to the campaign file's folder, as a script's own
/// `params` is relative to the script's folder).
///
/// # Errors
/// The first problem found, with its line and field; a script's own error
/// names the script's file.
pub fn parse(
    text: &str,
    file: &str,
    read_script: &mut dyn FnMut(&Path) -> Result<String, String>,
) -> Result<Campaign, ScriptError> {
    let raw: RawCampaign = toml::from_str(text).map_err(|e| toml_error(text, file, &e))?;
    let cx = Ctx { file, text };
    let at = |span: std::ops::Range<usize>, field: &str, msg: String| ScriptError {
        file: file.to_string(),
        line: line_of(text, span.start),
        field: field.to_string(),
        message: msg,
    };
    let seed = u64::try_from(*raw.seed.get_ref())
        .map_err(|_| at(raw.seed.span(), "seed", "must be ≥ 0".to_string()))?;
    let cases = *raw.cases.get_ref();
    if !(1..=MAX_CASES).contains(&cases) {
        return Err(at(
            raw.cases.span(),
            "cases",
            format!("must be within 1..={MAX_CASES}, got {cases}"),
        ));
    }
    if raw.scripts.get_ref().is_empty() {
        return Err(at(
            raw.scripts.span(),
            "scripts",
            "must name at least one maneuver script".to_string(),
        ));
    }
    let dir = Path::new(file)
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let mut scripts = Vec::new();
    for (i, s) in raw.scripts.get_ref().iter().enumerate() {
        let field = format!("scripts[{i}]");
        let path = dir.join(s.get_ref());
        let script_text = read_script(&path)
            .map_err(|e| at(s.span(), &field, format!("{}: {e}", path.display())))?;
        let parsed = script::parse(&script_text, &path.display().to_string())?;
        if scripts
            .iter()
            .any(|(_, o): &(PathBuf, Script)| o.name == parsed.name)
        {
            return Err(at(
                s.span(),
                &field,
                format!("a second script named `{}`", parsed.name),
            ));
        }
        scripts.push((path, parsed));
    }

    let mut dispersions = Vec::new();
    let mut seen = BTreeSet::new();
    for (i, d) in raw.dispersion.iter().enumerate() {
        let disp = dispersion(&cx, i, d)?;
        if !seen.insert(disp.param) {
            return Err(cx.at(
                d.span(),
                format!("dispersion[{i}].param"),
                format!("{} is dispersed twice", disp.param),
            ));
        }
        dispersions.push(disp);
    }
    let name = raw.name.unwrap_or_else(|| {
        Path::new(file)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| file.to_string())
    });
    Ok(Campaign {
        file: file.to_string(),
        name,
        description: raw.description,
        seed,
        cases: cases as usize,
        scripts,
        dispersions,
    })
}

/// Read and validate a campaign file and its scripts.
///
/// # Errors
/// A file that cannot be read, or any problem [`parse`] finds.
pub fn load(path: &Path) -> Result<Campaign, ScriptError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScriptError {
        file: path.display().to_string(),
        line: 0,
        field: String::new(),
        message: e.to_string(),
    })?;
    parse(&text, &path.display().to_string(), &mut |p| {
        std::fs::read_to_string(p).map_err(|e| e.to_string())
    })
}

/// One `[[dispersion]]` entry, checked against its parameter's row.
fn dispersion(
    cx: &Ctx<'_>,
    i: usize,
    d: &Spanned<RawDispersion>,
) -> Result<Dispersion, ScriptError> {
    let span = d.span();
    let r = d.get_ref();
    let f = |name: &str| format!("dispersion[{i}].{name}");
    let err = |name: &str, msg: String| cx.at(span.clone(), f(name), msg);
    let index = params::index_of(&r.param).ok_or_else(|| {
        err(
            "param",
            format!(
                "unknown parameter `{}` (the table's names: `backstep params`)",
                r.param
            ),
        )
    })?;
    let spec = &params::specs()[index];
    // a field that the distribution does not take is an error, not ignored
    let given: [(&str, bool); 6] = [
        ("min", r.min.is_some()),
        ("max", r.max.is_some()),
        ("mean", r.mean.is_some()),
        ("sd", r.sd.is_some()),
        ("clamp", r.clamp.is_some()),
        ("values", r.values.is_some()),
    ];
    let (takes, kind): (&[&str], &str) = match r.dist {
        DistKind::Uniform => (&["min", "max"], "uniform"),
        DistKind::Normal => (&["mean", "sd", "clamp"], "normal"),
        DistKind::Choice => (&["values"], "choice"),
    };
    if let Some((name, _)) = given.iter().find(|(n, g)| *g && !takes.contains(n)) {
        return Err(err(
            name,
            format!("a {kind} dispersion takes {} only", takes.join(", ")),
        ));
    }
    let need = |name: &str, v: Option<f64>| {
        v.ok_or_else(|| err(name, format!("a {kind} dispersion needs `{name}`")))
    };
    // a value the parameter accepts (range, whole number)
    let check = |name: &str, v: f64| {
        ParamSet::check(spec.name, v as f32)
            .map(|_| ())
            .map_err(|e| err(name, e.to_string()))
    };
    let dist = match r.dist {
        DistKind::Uniform => {
            let (min, max) = (need("min", r.min)?, need("max", r.max)?);
            check("min", min)?;
            check("max", max)?;
            if min >= max {
                return Err(err(
                    "max",
                    format!("must be above min ({min}), got {max} (a fixed value is a parameter override, not a dispersion)"),
                ));
            }
            Distribution::Uniform { min, max }
        }
        DistKind::Normal => {
            if spec.integer {
                return Err(err(
                    "dist",
                    format!(
                        "{} takes whole numbers: disperse it with uniform or choice",
                        spec.name
                    ),
                ));
            }
            let (mean, sd) = (need("mean", r.mean)?, need("sd", r.sd)?);
            check("mean", mean)?;
            if !(sd.is_finite() && sd > 0.0) {
                return Err(err("sd", format!("must be a finite number > 0, got {sd}")));
            }
            Distribution::Normal {
                mean,
                sd,
                clamp: r.clamp.unwrap_or(false),
            }
        }
        DistKind::Choice => {
            let values = r.values.clone().unwrap_or_default();
            if values.is_empty() {
                return Err(err("values", "must list at least one value".to_string()));
            }
            for v in &values {
                check("values", *v)?;
            }
            Distribution::Choice { values }
        }
    };
    Ok(Dispersion {
        param: spec.name,
        dist,
        line: line_of(cx.text, span.start),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCRIPT: &str = r#"
name = "s"
airframe = "gam"
duration_s = 2
[trim]
mach = 0.5
altitude_m = 1000
"#;

    const GOOD: &str = r#"
seed = 7
cases = 20
scripts = ["s.toml"]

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
max = 0.04

[[dispersion]]
param = "SIM_SEED"
dist = "choice"
values = [1, 2, 3]
"#;

    fn parse_text(text: &str) -> Result<Campaign, ScriptError> {
        parse(text, "dir/c.toml", &mut |p| {
            if p == Path::new("dir/s.toml") {
                Ok(SCRIPT.to_string())
            } else {
                Err("no such file".to_string())
            }
        })
    }

    fn err(text: &str) -> ScriptError {
        parse_text(text).expect_err("must be refused")
    }

    #[test]
    fn a_good_campaign_parses() {
        let c = parse_text(GOOD).expect("parses");
        assert_eq!((c.name.as_str(), c.seed, c.cases), ("c", 7, 20));
        assert_eq!(c.scripts.len(), 1);
        assert_eq!(c.scripts[0].0, Path::new("dir/s.toml"));
        assert_eq!(c.dispersions.len(), 3);
        assert_eq!(c.dispersions[1].param, "SIM_DELAY");
        assert_eq!(c.dispersions[1].line, 13);
        assert_eq!(
            c.dispersions[0].dist,
            Distribution::Normal {
                mean: 1.0,
                sd: 0.1,
                clamp: true
            }
        );
    }

    #[test]
    fn an_unknown_parameter_is_named_with_its_line() {
        let e = err(&GOOD.replace("\"SIM_DELAY\"", "\"SIM_DELAI\""));
        assert_eq!(
            (e.line, e.field.as_str()),
            (14, "dispersion[1].param"),
            "{e}"
        );
        assert!(e.message.contains("unknown parameter `SIM_DELAI`"), "{e}");
    }

    #[test]
    fn values_outside_the_parameter_range_are_refused() {
        // SIM_DELAY's range is 0..0.5 s
        let e = err(&GOOD.replace("max = 0.04", "max = 0.9"));
        assert_eq!((e.line, e.field.as_str()), (17, "dispersion[1].max"), "{e}");
        assert!(e.message.contains("outside"), "{e}");
        let e = err(&GOOD.replace("values = [1, 2, 3]", "values = [1, 2.5]"));
        assert_eq!(e.field, "dispersion[2].values", "{e}");
        assert!(e.message.contains("not an integer"), "{e}");
    }

    #[test]
    fn bad_distributions_are_refused() {
        let e = err(&GOOD.replace("sd = 0.1", "sd = 0"));
        assert_eq!((e.line, e.field.as_str()), (10, "dispersion[0].sd"), "{e}");
        let e = err(&GOOD.replace("min = 0.01", "min = 0.05"));
        assert_eq!(e.field, "dispersion[1].max", "{e}");
        let e = err(&GOOD.replace("min = 0.01\n", ""));
        assert_eq!(e.field, "dispersion[1].min", "{e}");
        assert!(e.message.contains("needs `min`"), "{e}");
        let e = err(&GOOD.replace("clamp = true", "min = 0.5"));
        assert_eq!(e.field, "dispersion[0].min", "{e}");
        assert!(e.message.contains("takes mean, sd, clamp only"), "{e}");
        let e = err(&GOOD.replace("dist = \"uniform\"", "dist = \"triangular\""));
        assert_eq!(e.line, 15, "{e}");
        let e = err(&GOOD.replace(
            "\"SIM_SEED\"\ndist = \"choice\"\nvalues = [1, 2, 3]",
            "\"SIM_DELAY\"\ndist = \"choice\"\nvalues = [0.01, 0.02]",
        ));
        assert!(e.message.contains("dispersed twice"), "{e}");
        let e = err(&GOOD.replace("\"SIM_SEED\"", "\"LOOP_HZ\"").replace(
            "dist = \"choice\"\nvalues = [1, 2, 3]",
            "dist = \"normal\"\nmean = 400\nsd = 10",
        ));
        assert!(e.message.contains("whole numbers"), "{e}");
    }

    #[test]
    fn bad_top_level_fields_are_refused() {
        let e = err(&GOOD.replace("cases = 20", "cases = 0"));
        assert_eq!((e.line, e.field.as_str()), (3, "cases"), "{e}");
        let e = err(&GOOD.replace("seed = 7", "seed = -1"));
        assert_eq!((e.line, e.field.as_str()), (2, "seed"), "{e}");
        let e = err(&GOOD.replace("scripts = [\"s.toml\"]", "scripts = [\"nope.toml\"]"));
        assert_eq!((e.line, e.field.as_str()), (4, "scripts[0]"), "{e}");
        assert!(e.message.contains("no such file"), "{e}");
        let e = err(&GOOD.replace("seed = 7", "sead = 7"));
        assert!(e.message.contains("unknown field"), "{e}");
        let e = err(&GOOD.replace("cases = 20\n", ""));
        assert_eq!(e.field, "cases", "{e}");
    }

    #[test]
    fn a_bad_script_is_reported_in_the_script() {
        let e = parse(GOOD, "dir/c.toml", &mut |_| Ok("name = 3\n".to_string()))
            .expect_err("bad script");
        assert_eq!(e.file, "dir/s.toml", "{e}");
    }
}
