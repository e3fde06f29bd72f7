//! The flight condition a trim is asked for, and the air it flies in: one definition
//! for the plant's trim and the controller's.

use crate::atmosphere::{isa, Atmosphere};

/// Straight and level at a Mach number and an altitude (ISA, no wind).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimCondition {
    pub mach: f64,
    pub altitude_m: f64,
}

/// The altitudes a trim may be asked for (m).
pub const TRIM_ALTITUDE_RANGE_M: std::ops::RangeInclusive<f64> = -1000.0..=20_000.0;

impl TrimCondition {
    /// The ISA at the condition's altitude and the true airspeed of its Mach number.
    ///
    /// # Errors
    /// A Mach number that is not positive or an altitude outside
    /// [`TRIM_ALTITUDE_RANGE_M`], with what was given.
    pub fn air(&self) -> Result<(Atmosphere, f64), String> {
        if !(self.mach.is_finite() && self.mach > 0.0) {
            return Err(format!("mach must be positive, got {}", self.mach));
        }
        if !(self.altitude_m.is_finite() && TRIM_ALTITUDE_RANGE_M.contains(&self.altitude_m)) {
            return Err(format!(
                "altitude_m must be within -1000..20000 m, got {}",
                self.altitude_m
            ));
        }
        let atm = isa(self.altitude_m);
        Ok((atm, self.mach * atm.speed_of_sound_mps))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_condition_gives_its_air_or_says_what_is_wrong() {
        let (atm, vt) = TrimCondition {
            mach: 0.5,
            altitude_m: 1000.0,
        }
        .air()
        .unwrap();
        assert!((vt - 0.5 * atm.speed_of_sound_mps).abs() < 1e-12);
        for (mach, altitude_m, word) in [
            (0.0, 1000.0, "mach"),
            (f64::NAN, 1000.0, "mach"),
            (0.5, 30_000.0, "altitude_m"),
            (0.5, f64::NAN, "altitude_m"),
        ] {
            let e = TrimCondition { mach, altitude_m }
                .air()
                .expect_err("refused");
            assert!(e.contains(word), "{e}");
        }
    }
}
