//! The controller's air density: the ISA at the measured altitude (the
//! controller's own model of the air, as [`crate::model`] is its own model
//! of the airframe).
//!
//! The density varies on the scale of kilometres (|ρ″/ρ| ≤ 2.5·10⁻⁸ /m² in
//! the ISA's troposphere and above it), the aircraft moves centimetres per
//! control step. So the ISA is evaluated at a reference altitude h0 and the
//! density taken along its tangent, ρ(h0) + ρ′(h0) (h − h0), while the
//! aircraft stays within [`REFERENCE_SPAN_M`] of h0 and on the same side of
//! the tropopause (where ρ′ has a kink); past either, the reference moves to
//! the aircraft. The tangent's error, ½ |ρ″| (h − h0)², is then below
//! 1.3·10⁻⁶ of ρ: far inside the model's own accuracy, and one evaluation of
//! the ISA (a `powf`) serves thousands of steps instead of one.

use backstep_airframe::atmosphere::TROPOPAUSE_M;
use backstep_airframe::{density_gradient_kgm4, isa};

/// How far the aircraft may move from the reference altitude before the
/// ISA is evaluated again (m).
pub const REFERENCE_SPAN_M: f64 = 10.0;

/// The ISA density near a reference altitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirDensity {
    altitude_m: f64,
    density_kgm3: f64,
    gradient_kgm4: f64,
}

impl Default for AirDensity {
    /// No reference yet: the first altitude sets it.
    fn default() -> Self {
        Self {
            altitude_m: f64::NAN,
            density_kgm3: f64::NAN,
            gradient_kgm4: f64::NAN,
        }
    }
}

impl AirDensity {
    /// The density at `altitude_m` (kg/m³), moving the reference there when
    /// the aircraft has left its span.
    #[inline]
    pub fn at(&mut self, altitude_m: f64) -> f64 {
        let near = (altitude_m - self.altitude_m).abs() <= REFERENCE_SPAN_M
            && (altitude_m <= TROPOPAUSE_M) == (self.altitude_m <= TROPOPAUSE_M);
        if !near {
            let a = isa(altitude_m);
            *self = Self {
                altitude_m,
                density_kgm3: a.density_kgm3,
                gradient_kgm4: density_gradient_kgm4(&a, altitude_m),
            };
        }
        self.density_kgm3 + self.gradient_kgm4 * (altitude_m - self.altitude_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bound of the module's doc, with a margin for round-off.
    const DENSITY_REL_TOL: f64 = 1.5e-6;

    /// Over a climb from below sea level to the stratosphere and back, in
    /// uneven steps, the density stays within the tolerance of the ISA's,
    /// and is the ISA's exactly wherever the reference moved.
    #[test]
    fn the_tangent_density_stays_on_the_isa() {
        let mut air = AirDensity::default();
        let mut h = -300.0;
        let mut worst: f64 = 0.0;
        for k in 0..20_000 {
            let step = 0.9 + 0.8 * ((k as f64) * 0.37).sin();
            h += if k < 10_000 { step } else { -step };
            let exact = isa(h).density_kgm3;
            let rho = air.at(h);
            worst = worst.max(((rho - exact) / exact).abs());
        }
        assert!(worst < DENSITY_REL_TOL, "worst relative error {worst:e}");
        // a jump of a kilometre moves the reference: the ISA's own value
        assert_eq!(air.at(5000.0), isa(5000.0).density_kgm3);
        // across the tropopause, too
        air.at(TROPOPAUSE_M - 1.0);
        assert_eq!(
            air.at(TROPOPAUSE_M + 1.0),
            isa(TROPOPAUSE_M + 1.0).density_kgm3
        );
    }
}
