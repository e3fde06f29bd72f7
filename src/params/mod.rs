//! Parameters: the declarative table ([`table`]), a validated value set
//! ([`ParamSet`]) and the ArduPilot/MAVProxy `.parm` file format ([`parm`]).
//!
//! Every parameter is a MAVLink REAL32; its MAVLink index is its position in
//! [`specs`], fixed for the life of the program.

pub mod cli;
pub mod parm;
pub mod table;

use std::sync::OnceLock;

pub use parm::{ParmError, ParmErrorKind, SkippedName, UnknownNames};
pub use table::{ParamSpec, CONTROL_PARAMS};

/// Every parameter the vehicle exposes, in MAVLink index order: the
/// autopilot's own table followed by the plant's SIM_* options.
pub fn specs() -> &'static [ParamSpec] {
    static ALL: OnceLock<Vec<ParamSpec>> = OnceLock::new();
    ALL.get_or_init(|| {
        let mut all: Vec<ParamSpec> = CONTROL_PARAMS.to_vec();
        all.extend(sim_specs());
        all
    })
}

/// SIM_* options whose values must be whole numbers (seed, switch, codes).
const SIM_INTEGER_OPTIONS: &[&str] = &[
    "SIM_SEED",
    "SIM_SENS_DYN",
    "SIM_FAULT_SENS",
    "SIM_FAULT_TYPE",
    "SIM_TURB",
    "SIM_GUST_AXIS",
];

/// The plant's tunable options (`backstep_sitl::SIM_OPTIONS`) as parameters.
fn sim_specs() -> Vec<ParamSpec> {
    backstep_sitl::options::SIM_OPTIONS
        .iter()
        .map(|o| ParamSpec {
            name: o.name,
            default: o.default as f32,
            min: o.min as f32,
            max: o.max as f32,
            units: if o.units.is_empty() { "-" } else { o.units },
            description: o.description,
            integer: SIM_INTEGER_OPTIONS.contains(&o.name),
        })
        .collect()
}

/// The plant options described by the SIM_* parameters of `p`.
pub fn plant_options(p: &ParamSet) -> backstep_sitl::PlantOptions {
    let mut sim = backstep_sitl::options::SimParamSet::default();
    for (_, spec, value) in p.iter().filter(|(_, s, _)| s.name.starts_with("SIM_")) {
        // Every value in a ParamSet passed the same range and integer checks
        // (a test holds the two tables equal); should they ever part, the
        // plant keeps its default for the option, and says so.
        if let Err(e) = sim.set(spec.name, decimal_f64(value)) {
            tracing::error!(
                "{} = {value} refused by the plant ({e}); its default stays",
                spec.name
            );
        }
    }
    sim.to_options()
}

/// MAVLink index of a parameter name (exact, case-sensitive as MAVLink is).
pub fn index_of(name: &str) -> Option<usize> {
    specs().iter().position(|s| s.name == name)
}

/// Why a value was refused. `Display` is one line, fit for a STATUSTEXT.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// (the name as received; shown escaped, so that it stays one line)
    #[error("unknown parameter {}", crate::link::log::escaped(.0))]
    Unknown(String),
    #[error("{name}: value {value} is not finite")]
    NotFinite { name: &'static str, value: f32 },
    #[error("{name}: {value} outside {min}..{max} {units}")]
    OutOfRange {
        name: &'static str,
        value: f32,
        min: f32,
        max: f32,
        units: &'static str,
    },
    #[error("{name}: {value} is not an integer")]
    NotInteger { name: &'static str, value: f32 },
}

/// One value per entry of [`specs`], always valid.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    values: Vec<f32>,
}

impl Default for ParamSet {
    fn default() -> Self {
        Self::defaults()
    }
}

impl ParamSet {
    /// Every parameter at its table default.
    pub fn defaults() -> ParamSet {
        ParamSet {
            values: specs().iter().map(|s| s.default).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Value at a MAVLink index.
    ///
    /// # Panics
    /// If `index >= self.len()`; indices from outside go through [`Self::get_index`].
    pub fn value(&self, index: usize) -> f32 {
        self.values[index]
    }

    /// Value at a MAVLink index, `None` when out of range.
    pub fn get_index(&self, index: usize) -> Option<f32> {
        self.values.get(index).copied()
    }

    pub fn get(&self, name: &str) -> Option<f32> {
        index_of(name).map(|i| self.values[i])
    }

    /// A parameter the code itself names: a missing name is a programming
    /// error caught by the table tests, so this falls back to nothing.
    ///
    /// # Panics
    /// If `name` is not in the table.
    pub fn req(&self, name: &str) -> f32 {
        match self.get(name) {
            Some(v) => v,
            None => panic!("parameter {name} is not in the table"),
        }
    }

    /// A parameter the code itself names, as the f64 a person means by it
    /// ([`decimal_f64`]); every set holds every parameter of the table, so
    /// this is the table's default unless it was set.
    ///
    /// # Panics
    /// If `name` is not in the table (a programming error the table tests
    /// catch).
    pub fn num(&self, name: &str) -> f64 {
        decimal_f64(self.req(name))
    }

    /// Validate without applying: known name, finite, in range, integral
    /// where required. Returns the MAVLink index.
    ///
    /// # Errors
    /// The reason the value would be refused.
    pub fn check(name: &str, value: f32) -> Result<usize, ParamError> {
        let index = index_of(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        let spec = &specs()[index];
        if !value.is_finite() {
            return Err(ParamError::NotFinite {
                name: spec.name,
                value,
            });
        }
        if value < spec.min || value > spec.max {
            return Err(ParamError::OutOfRange {
                name: spec.name,
                value,
                min: spec.min,
                max: spec.max,
                units: spec.units,
            });
        }
        if spec.integer && value.fract() != 0.0 {
            return Err(ParamError::NotInteger {
                name: spec.name,
                value,
            });
        }
        Ok(index)
    }

    /// Set one value; on error the set is unchanged.
    ///
    /// # Errors
    /// See [`Self::check`].
    pub fn set(&mut self, name: &str, value: f32) -> Result<usize, ParamError> {
        let index = Self::check(name, value)?;
        self.values[index] = value;
        Ok(index)
    }

    /// (index, spec, value) for every parameter in index order.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &'static ParamSpec, f32)> + '_ {
        specs()
            .iter()
            .zip(self.values.iter())
            .enumerate()
            .map(|(i, (s, v))| (i, s, *v))
    }
}

/// The f64 a person means by a REAL32 value: the nearest f64 to its shortest
/// decimal form (0.02f32 gives 0.02, not 0.0199999995529).
pub fn decimal_f64(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(f64::from(v))
}

impl crate::control::ParamSource for ParamSet {
    fn param(&self, name: &str) -> Option<f64> {
        self.get(name).map(decimal_f64)
    }
}

/// The observer-backstepping law's gains from a parameter set.
///
/// # Panics
/// If the table lacks one of the law's parameters (the table tests catch it).
pub fn gains(p: &ParamSet) -> crate::control::ControlGains {
    match crate::control::ControlGains::from_params(p) {
        Ok(g) => g,
        Err(e) => panic!("{e}"),
    }
}

/// The mismatch scales on the controller's model (MDL_*).
pub fn model_scales(p: &ParamSet) -> crate::control::ModelScales {
    crate::control::ModelScales {
        mass: p.num("MDL_MASS_SCL"),
        lift: p.num("MDL_CL_SCL"),
        side_force: p.num("MDL_CY_SCL"),
        inertia: p.num("MDL_INER_SCL"),
        control: p.num("MDL_CTRL_SCL"),
        cm_offset: p.num("MDL_CM_OFS"),
    }
}

/// The law `CTRL_LAW` names.
///
/// # Errors
/// A code no law is registered under.
pub fn control_law(
    p: &ParamSet,
) -> Result<&'static crate::control::LawSpec, crate::control::LawError> {
    crate::control::laws::by_code(p.num("CTRL_LAW"))
}

/// The parameter table as Markdown (the README's copy is checked against it).
pub fn markdown_table() -> String {
    let mut out = String::from(
        "| index | name | default | min | max | units | description |\n|---:|---|---:|---:|---:|---|---|\n",
    );
    for (i, s) in specs().iter().enumerate() {
        out.push_str(&format!(
            "| {i} | `{}` | {} | {} | {} | {} | {} |\n",
            s.name,
            s.default,
            s.min,
            s.max,
            s.units,
            s.description.replace('|', "\\|")
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_fit_mavlink() {
        let mut seen = std::collections::HashSet::new();
        for s in specs() {
            assert!(s.name.len() <= 16, "{} is longer than 16 chars", s.name);
            assert!(s.name.is_ascii(), "{} is not ASCII", s.name);
            assert!(seen.insert(s.name), "{} appears twice", s.name);
        }
    }

    #[test]
    fn sim_parameters_validate_as_the_plant_does() {
        use backstep_sitl::options::{SimOptionError, SimParamSet, SIM_OPTIONS};
        for o in SIM_OPTIONS {
            let spec = &specs()[index_of(o.name).expect("every SIM option is a parameter")];
            let half = o.min + 0.5;
            let plant_says_integer = matches!(
                SimParamSet::default().set(o.name, half),
                Err(SimOptionError::NotInteger { .. })
            );
            assert_eq!(spec.integer, plant_says_integer, "{}", o.name);
        }
        let opts = plant_options(&ParamSet::defaults());
        assert_eq!(opts, backstep_sitl::PlantOptions::default());
    }

    /// Every registered law builds from the table's defaults (the table
    /// holds each law's rows), and the default CTRL_LAW is a known law.
    #[test]
    fn every_law_builds_from_the_table() {
        let p = ParamSet::defaults();
        for law in crate::control::LAWS {
            let built = (law.build)(&p).expect("the table holds the law's parameters");
            assert_eq!(built.name(), law.name);
        }
        assert!(control_law(&p).is_ok());
    }

    #[test]
    fn a_sim_value_the_plant_refuses_is_reported_not_dropped() {
        let i = index_of("SIM_SEED").expect("in the table");
        let mut bad = ParamSet::defaults();
        bad.values[i] = 0.5; // not an integer: no ParamSet::set lets it in
        let log = crate::link::log::captured(|| {
            let _ = plant_options(&bad);
        });
        assert!(
            log.contains("SIM_SEED") && log.contains("ERROR"),
            "nothing said: {log:?}"
        );
    }

    #[test]
    fn defaults_are_valid_values() {
        for s in specs() {
            assert!(
                ParamSet::check(s.name, s.default).is_ok(),
                "default of {} is refused by its own range",
                s.name
            );
            assert!(s.min <= s.max, "{}: min > max", s.name);
            assert!(!s.description.is_empty() && !s.units.is_empty());
        }
    }

    #[test]
    fn refused_values_leave_the_set_unchanged() {
        let mut p = ParamSet::defaults();
        let before = p.clone();
        assert!(matches!(
            p.set("BS_C_ALPHA", f32::NAN),
            Err(ParamError::NotFinite { .. })
        ));
        assert!(matches!(
            p.set("BS_C_ALPHA", f32::INFINITY),
            Err(ParamError::NotFinite { .. })
        ));
        assert!(matches!(
            p.set("BS_C_ALPHA", -1.0),
            Err(ParamError::OutOfRange { .. })
        ));
        assert!(matches!(
            p.set("LOOP_HZ", 400.5),
            Err(ParamError::NotInteger { .. })
        ));
        assert!(matches!(p.set("NO_SUCH", 1.0), Err(ParamError::Unknown(_))));
        assert_eq!(p, before);
        assert!(p.set("BS_C_ALPHA", 7.5).is_ok());
        assert_eq!(p.get("BS_C_ALPHA"), Some(7.5));
    }
}
