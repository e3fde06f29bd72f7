//! The control laws, one file each, and the registry that names them: the
//! parameter `CTRL_LAW` holds a law's code, a maneuver script's
//! `controller` field its name. Adding a law is its file here, its
//! parameter rows in the parameter table and one line in [`LAWS`].

pub mod direct;
pub mod full_state_backstepping;
pub mod indi;
pub mod observer_backstepping;
pub mod pid;
#[cfg(test)]
mod test_support;

use crate::law::{required, ControlLaw, LawError, ParamSource};
use crate::reference::PrefilterGains;

/// The gains every law shares with the shell around it: the |u| limits
/// (U_MAX_P/Q/R, rad/s²), the reference prefilter (REF_WN, REF_ZETA) and
/// the loop rate (LOOP_HZ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SharedGains {
    pub u_max_radps2: [f64; 3],
    pub prefilter: PrefilterGains,
    pub loop_hz: f64,
}

impl SharedGains {
    /// The shared rows of the parameter table, for the law `law`.
    ///
    /// # Errors
    /// [`LawError::MissingParam`] for a row the table lacks.
    pub fn from_params(p: &dyn ParamSource, law: &'static str) -> Result<Self, LawError> {
        let v = |name: &'static str| required(p, law, name);
        Ok(Self {
            u_max_radps2: [v("U_MAX_P")?, v("U_MAX_Q")?, v("U_MAX_R")?],
            prefilter: PrefilterGains {
                wn_radps: v("REF_WN")?,
                zeta: v("REF_ZETA")?,
            },
            loop_hz: v("LOOP_HZ")?,
        })
    }
}

/// How the registry builds a law from the parameter table.
pub type BuildLaw = fn(&dyn ParamSource) -> Result<Box<dyn ControlLaw>, LawError>;

/// One registered law: its name, its `CTRL_LAW` code and how to build it
/// from the parameter table.
#[derive(Debug, Clone, Copy)]
pub struct LawSpec {
    pub name: &'static str,
    pub code: u32,
    pub build: BuildLaw,
}

/// Every law CTRL_LAW can select: the laws that track α, β and p_s.
/// [`direct`] is not among them: it tracks no air data, and the vehicle
/// reverts to it when no air data can be trusted ([`crate::reversion`]).
#[rustfmt::skip]
pub const LAWS: &[LawSpec] = &[
    LawSpec { name: observer_backstepping::NAME, code: 0, build: observer_backstepping::build },
    LawSpec { name: full_state_backstepping::NAME, code: 1, build: full_state_backstepping::build },
    LawSpec { name: pid::NAME, code: 2, build: pid::build },
    LawSpec { name: indi::NAME, code: 3, build: indi::build },
];

fn known() -> String {
    LAWS.iter()
        .map(|l| format!("{} = {}", l.code, l.name))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The law called `name`.
///
/// # Errors
/// [`LawError::UnknownName`], listing the known ones.
pub fn by_name(name: &str) -> Result<&'static LawSpec, LawError> {
    LAWS.iter()
        .find(|l| l.name == name)
        .ok_or_else(|| LawError::UnknownName(name.to_string(), known()))
}

/// The law with `CTRL_LAW` code `code`.
///
/// # Errors
/// [`LawError::UnknownCode`], listing the known ones.
pub fn by_code(code: f64) -> Result<&'static LawSpec, LawError> {
    LAWS.iter()
        .find(|l| f64::from(l.code) == code)
        .ok_or_else(|| LawError::UnknownCode(code, known()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_codes_are_unique_and_unknown_ones_are_refused() {
        for (i, a) in LAWS.iter().enumerate() {
            for b in &LAWS[i + 1..] {
                assert!(a.name != b.name && a.code != b.code, "{a:?} vs {b:?}");
            }
            assert_eq!(by_name(a.name).map(|l| l.code).ok(), Some(a.code));
            assert_eq!(
                by_code(f64::from(a.code)).map(|l| l.name).ok(),
                Some(a.name)
            );
        }
        let e = by_name("lqr").expect_err("not registered");
        assert!(e.to_string().contains("observer-backstepping"), "{e}");
        assert!(by_code(99.0).is_err());
    }
}
