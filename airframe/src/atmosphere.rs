//! International Standard Atmosphere, computed exactly as ADMIRE's `admire_main.c` does
//! (g = 9.81 m/s², R = 287 J/(kg K), γ = 1.4), so the trim figures in `gam_m05.toml`
//! are reproduced to the printed digits.

/// Gas constant of air used by ADMIRE (J/(kg K)).
pub const R_AIR_JPKGK: f64 = 287.0;
/// Gravity used by the ISA pressure law (ADMIRE's value).
pub const G_ISA_MPS2: f64 = 9.81;
/// Ratio of specific heats.
pub const GAMMA_AIR: f64 = 1.4;
/// Sea-level temperature (K).
pub const T0_K: f64 = 288.15;
/// Sea-level pressure (Pa).
pub const P0_PA: f64 = 101_325.0;
/// Troposphere lapse rate (K/m).
pub const LAPSE_KPM: f64 = 0.0065;
/// Tropopause altitude (m); above it the ISA is isothermal (used up to 20 km and beyond, unchanged).
pub const TROPOPAUSE_M: f64 = 11_000.0;

/// Air properties at one altitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Atmosphere {
    pub temperature_k: f64,
    pub pressure_pa: f64,
    pub density_kgm3: f64,
    pub speed_of_sound_mps: f64,
}

/// ISA at a geometric altitude (flat earth: geometric = geopotential).
pub fn isa(altitude_m: f64) -> Atmosphere {
    let exponent = G_ISA_MPS2 / (R_AIR_JPKGK * LAPSE_KPM);
    let (temperature_k, pressure_pa) = if altitude_m <= TROPOPAUSE_M {
        let t = isa_temperature_k(altitude_m);
        (t, P0_PA * (t / T0_K).powf(exponent))
    } else {
        let t11 = T0_K - LAPSE_KPM * TROPOPAUSE_M;
        let p11 = P0_PA * (t11 / T0_K).powf(exponent);
        (
            t11,
            p11 * (-G_ISA_MPS2 * (altitude_m - TROPOPAUSE_M) / (R_AIR_JPKGK * t11)).exp(),
        )
    };
    Atmosphere {
        temperature_k,
        pressure_pa,
        density_kgm3: pressure_pa / (R_AIR_JPKGK * temperature_k),
        speed_of_sound_mps: speed_of_sound_at_mps(temperature_k),
    }
}

/// ISA temperature at `altitude_m` (the lapse rate, then isothermal above the tropopause).
#[inline]
fn isa_temperature_k(altitude_m: f64) -> f64 {
    T0_K - LAPSE_KPM * altitude_m.min(TROPOPAUSE_M)
}

#[inline]
fn speed_of_sound_at_mps(temperature_k: f64) -> f64 {
    (GAMMA_AIR * R_AIR_JPKGK * temperature_k).sqrt()
}

/// [`isa`]'s speed of sound alone (same bits): it depends on the temperature only.
#[inline]
pub fn speed_of_sound_mps(altitude_m: f64) -> f64 {
    speed_of_sound_at_mps(isa_temperature_k(altitude_m))
}

/// dρ/dh of the ISA (kg/m⁴), `a` = `isa(altitude_m)`: ρ ∝ T^(n − 1) with n = g/(R L)
/// below the tropopause, ρ ∝ e^(−g h/(R T)) above it.
pub fn density_gradient_kgm4(a: &Atmosphere, altitude_m: f64) -> f64 {
    if altitude_m <= TROPOPAUSE_M {
        let n = G_ISA_MPS2 / (R_AIR_JPKGK * LAPSE_KPM);
        -a.density_kgm3 * (n - 1.0) * LAPSE_KPM / a.temperature_k
    } else {
        -a.density_kgm3 * G_ISA_MPS2 / (R_AIR_JPKGK * a.temperature_k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn density_gradient_matches_a_finite_difference() {
        for h in [0.0, 1000.0, 10_000.0, 15_000.0] {
            let fd = (isa(h + 0.5).density_kgm3 - isa(h - 0.5).density_kgm3) / 1.0;
            assert!((density_gradient_kgm4(&isa(h), h) - fd).abs() < 1e-9, "{h}");
        }
    }

    /// The shared data file prints these to 5–6 significant digits.
    const PRINTED_REL_TOL: f64 = 1e-5;

    #[test]
    fn isa_at_1000_m_matches_the_shared_meta_block() {
        let a = isa(1000.0);
        let rel = |x: f64, y: f64| ((x - y) / y).abs();
        assert!(rel(a.temperature_k, 281.650) < PRINTED_REL_TOL);
        assert!(rel(a.pressure_pa, 89868.9) < PRINTED_REL_TOL);
        assert!(rel(a.density_kgm3, 1.11178) < PRINTED_REL_TOL);
        assert!(rel(a.speed_of_sound_mps, 336.403) < PRINTED_REL_TOL);
    }

    #[test]
    fn speed_of_sound_alone_has_the_bits_of_the_full_isa() {
        for h in [-500.0, 0.0, 1000.0, 10_999.0, 11_000.0, 15_000.0, f64::NAN] {
            assert_eq!(
                speed_of_sound_mps(h).to_bits(),
                isa(h).speed_of_sound_mps.to_bits(),
                "{h}"
            );
        }
    }

    #[test]
    fn isa_is_continuous_at_the_tropopause() {
        let below = isa(TROPOPAUSE_M - 1e-6);
        let above = isa(TROPOPAUSE_M + 1e-6);
        assert!((below.density_kgm3 - above.density_kgm3).abs() < 1e-9);
    }
}
