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

/// The troposphere's pressure ratio p/p0 = (T/T0)^n (n = g/(R L)) near a reference
/// temperature whose power libm computed: (T/T0)^n = (T_ref/T0)^n (1 + ε)^n with
/// ε = (T − T_ref)/T_ref, the binomial series summed while |ε| ≤ 2⁻¹³ (an altitude change
/// of about 5 m), where its first omitted term, C(n, 5) ε⁵ < 10⁻¹⁹, is far below
/// round-off. The plant re-evaluates the ISA at every step's new altitude, a few
/// centimetres from the last, and saves the `powf` (equal to round-off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PressureRatioRef {
    temperature_k: f64,
    ratio: f64,
}

/// Largest |ε| for which [`PressureRatioRef`] sums the series.
const PRESSURE_RATIO_MAX_EPS: f64 = 1.0 / 8192.0;
/// n = g / (R L), the troposphere's pressure exponent.
const PRESSURE_EXPONENT: f64 = G_ISA_MPS2 / (R_AIR_JPKGK * LAPSE_KPM);
/// Binomial coefficients C(n, k) of the series, k = 1 … 4.
const BINOMIAL_1: f64 = PRESSURE_EXPONENT;
const BINOMIAL_2: f64 = BINOMIAL_1 * (PRESSURE_EXPONENT - 1.0) / 2.0;
const BINOMIAL_3: f64 = BINOMIAL_2 * (PRESSURE_EXPONENT - 2.0) / 3.0;
const BINOMIAL_4: f64 = BINOMIAL_3 * (PRESSURE_EXPONENT - 3.0) / 4.0;

impl PressureRatioRef {
    pub(crate) fn new(temperature_k: f64) -> PressureRatioRef {
        PressureRatioRef {
            temperature_k,
            ratio: (temperature_k / T0_K).powf(PRESSURE_EXPONENT),
        }
    }

    /// (T/T0)^n, taking T as the new reference when it is out of the series' reach.
    #[inline]
    fn ratio_updating(&mut self, temperature_k: f64) -> f64 {
        // Exact (Sterbenz) for nearby temperatures.
        let eps = (temperature_k - self.temperature_k) / self.temperature_k;
        if eps.abs() <= PRESSURE_RATIO_MAX_EPS {
            let series = 1.0
                + eps * (BINOMIAL_1 + eps * (BINOMIAL_2 + eps * (BINOMIAL_3 + eps * BINOMIAL_4)));
            self.ratio * series
        } else {
            *self = PressureRatioRef::new(temperature_k);
            self.ratio
        }
    }
}

/// [`isa`] with the troposphere's pressure ratio evaluated near `r` (equal to round-off).
pub(crate) fn isa_near(altitude_m: f64, r: &mut PressureRatioRef) -> Atmosphere {
    if altitude_m.is_nan() || altitude_m > TROPOPAUSE_M {
        return isa(altitude_m);
    }
    let temperature_k = isa_temperature_k(altitude_m);
    let pressure_pa = P0_PA * r.ratio_updating(temperature_k);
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

/// [`isa`]'s speed of sound alone (same bits): it depends on the temperature only, so it
/// skips the pressure's `powf` — the sensors compute Mach with it every frame.
#[inline]
pub fn speed_of_sound_mps(altitude_m: f64) -> f64 {
    speed_of_sound_at_mps(isa_temperature_k(altitude_m))
}

/// dρ/dh of the ISA at `altitude_m` (kg/m⁴), for a first-order density model over
/// one physics step (saves the `powf` of [`isa`] in every RK4 stage).
pub fn isa_density_gradient_kgm4(altitude_m: f64) -> f64 {
    density_gradient_kgm4(&isa(altitude_m), altitude_m)
}

/// dρ/dh from an already computed [`isa`] at `altitude_m`.
pub(crate) fn density_gradient_kgm4(a: &Atmosphere, altitude_m: f64) -> f64 {
    if altitude_m <= TROPOPAUSE_M {
        // ρ ∝ T^(n − 1), n = g/(R L), dT/dh = −L.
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
            assert!((isa_density_gradient_kgm4(h) - fd).abs() < 1e-9, "{h}");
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
    fn isa_near_a_reference_matches_the_isa_to_round_off() {
        // Relative agreement with `isa` (powf), a few ulp.
        const REL_TOL: f64 = 1e-15;
        let mut r = PressureRatioRef::new(isa_temperature_k(1000.0));
        // A climb and a descent in small steps (the series), then jumps (new references),
        // and the tropopause (no reference).
        let path = (0..2000)
            .map(|k| 1000.0 + 0.37 * k as f64)
            .chain((0..2000).map(|k| 1740.0 - 0.61 * k as f64))
            .chain([5000.0, -200.0, 10_999.9, 11_000.0, 12_000.0]);
        for h in path {
            let (near, exact) = (isa_near(h, &mut r), isa(h));
            let rel = |a: f64, b: f64| ((a - b) / b).abs();
            assert!(rel(near.pressure_pa, exact.pressure_pa) < REL_TOL, "{h} m");
            assert!(
                rel(near.density_kgm3, exact.density_kgm3) < REL_TOL,
                "{h} m"
            );
            assert_eq!(near.temperature_k, exact.temperature_k);
        }
    }

    #[test]
    fn isa_is_continuous_at_the_tropopause() {
        let below = isa(TROPOPAUSE_M - 1e-6);
        let above = isa(TROPOPAUSE_M + 1e-6);
        assert!((below.density_kgm3 - above.density_kgm3).abs() < 1e-9);
    }
}
