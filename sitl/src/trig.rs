//! Angles, sines and cosines near a reference value that libm computed.
//!
//! The plant needs α, β, the Euler angles and the reduced model's sin/cos of α and β many
//! times per step, at values that differ from one evaluation to the next by a fraction of
//! a degree (RK4 stages, consecutive steps). Near a reference angle θ0 the exact identities
//!
//!   atan2(y, x) = θ0 + atan(t),  t = (y x0 − x y0) / (x x0 + y y0)   (θ0 = atan2(y0, x0)),
//!   sin(θ0 + d) = sin θ0 cos d + cos θ0 sin d,  cos(θ0 + d) = cos θ0 cos d − sin θ0 sin d
//!
//! leave a small argument t or d, for which the Taylor series of atan, sin and cos are
//! summed up to the first term below 2⁻⁶⁰ of the result (see the range constants): the
//! truncation is far below round-off, so the results equal libm's to a few ulp (checked by
//! the tests against libm). Small angles themselves need no reference: atan2(y, x) =
//! atan(y/x) and sin x, cos x come straight from the series, with libm's relative accuracy
//! near zero. Outside the range, or for non-finite inputs, libm is called. A reference is
//! an accelerator only: which one is in use changes the last bits, never the value beyond
//! round-off.

/// Largest |t| summed by the series of atan: the first omitted term, t¹³/13, is below
/// 2⁻⁶⁵ |t| (1/32 ≈ 1.8°).
const ATAN_MAX_TAN: f64 = 1.0 / 32.0;
/// Past this |t| an updating call takes a new reference, so that the evaluations around it
/// (within a step of motion) stay inside [`ATAN_MAX_TAN`].
const ATAN_REREF_TAN: f64 = 1.0 / 64.0;
/// References this close to ±π are not used: θ0 + atan(t) must not cross atan2's cut.
const ATAN_MAX_REF_RAD: f64 = 3.0;
/// Largest |d| summed by the series of sin and cos: the first omitted terms, d¹¹/11! and
/// d¹⁰/10!, are below 2⁻⁶¹ of sin d and 2⁻⁶¹ of cos d (1/16 ≈ 3.6°).
const SIN_COS_MAX_RAD: f64 = 1.0 / 16.0;
/// Past this |d| an updating call takes a new reference.
const SIN_COS_REREF_RAD: f64 = 1.0 / 32.0;

/// atan(t) for |t| ≤ [`ATAN_MAX_TAN`]: t − t³/3 + t⁵/5 − … − t¹¹/11.
#[inline]
fn atan_small(t: f64) -> f64 {
    let t2 = t * t;
    let p = 1.0 / 9.0 - t2 / 11.0;
    let p = 1.0 / 7.0 - t2 * p;
    let p = 1.0 / 5.0 - t2 * p;
    let p = 1.0 / 3.0 - t2 * p;
    t - t * t2 * p
}

/// (sin d, cos d) for |d| ≤ [`SIN_COS_MAX_RAD`]: sin to d⁹/9!, cos to d⁸/8!.
#[inline]
fn sin_cos_small(d: f64) -> (f64, f64) {
    let d2 = d * d;
    let s = 1.0 / 120.0 - d2 * (1.0 / 5040.0 - d2 * (1.0 / 362_880.0));
    let s = d - d * d2 * (1.0 / 6.0 - d2 * s);
    let c = 1.0 / 24.0 - d2 * (1.0 / 720.0 - d2 * (1.0 / 40_320.0));
    let c = 1.0 - d2 * (0.5 - d2 * c);
    (s, c)
}

/// y/x when the direction (x, y) is within [`ATAN_MAX_TAN`] of the +x axis (the plain form
/// of [`small_atan`], which the tests compare it with).
#[cfg(test)]
fn small_tan(y: f64, x: f64) -> Option<f64> {
    // False for NaN.
    (x > 0.0 && y.abs() <= ATAN_MAX_TAN * x).then(|| y / x)
}

/// atan(y/x) by the series when the direction (x, y) is within [`ATAN_MAX_TAN`] of the +x
/// axis. An angle of exactly zero (β, roll and yaw in symmetric flight) skips the division
/// and the series, whose value for t = ±0 is +0.
#[inline]
fn small_atan(y: f64, x: f64) -> Option<f64> {
    // False for NaN, as in `small_tan`.
    if x > 0.0 && y.abs() <= ATAN_MAX_TAN * x {
        Some(if y == 0.0 { 0.0 } else { atan_small(y / x) })
    } else {
        None
    }
}

/// Largest |x − θ0| for [`rotated_sin_cos`]: its series stop at d⁵/5! and d⁴/4!, the first
/// omitted terms below 2⁻⁷² of sin d and 2⁻⁶⁹ of cos d.
const ROTATION_MAX_RAD: f64 = 1.0 / 1024.0;

/// (sin x, cos x) from the sine and cosine of a nearby angle θ0 (within
/// [`ROTATION_MAX_RAD`], as an RK4 stage is of its step's start), by the addition theorem.
#[inline(always)]
pub(crate) fn rotated_sin_cos(theta0: f64, sin0: f64, cos0: f64, x: f64) -> Option<(f64, f64)> {
    if x == theta0 {
        // An angle that did not move (β held at 0 in symmetric flight): the rotation by
        // d = 0 is the identity (the same values, up to the sign of a zero).
        return Some((sin0, cos0));
    }
    let d = x - theta0;
    (d.abs() <= ROTATION_MAX_RAD).then(|| {
        let d2 = d * d;
        let sd = d - d * d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0));
        let cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0));
        (sin0 * cd + cos0 * sd, cos0 * cd - sin0 * sd)
    })
}

/// A direction (x0, y0) and its angle θ0 (libm's), for the angles of nearby directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AngleRef {
    x: f64,
    y: f64,
    angle_rad: f64,
    /// θ0 is finite and clear of ±π.
    usable: bool,
}

impl AngleRef {
    /// The reference atan2(y, x).
    pub(crate) fn new(y: f64, x: f64) -> AngleRef {
        AngleRef::with_angle(y, x, y.atan2(x))
    }

    /// A reference whose angle the caller computed (the same angle as atan2(y, x), by a
    /// formula of its own: asin(y / r) for β and pitch).
    pub(crate) fn with_angle(y: f64, x: f64, angle_rad: f64) -> AngleRef {
        AngleRef {
            x,
            y,
            angle_rad,
            usable: angle_rad.abs() <= ATAN_MAX_REF_RAD,
        }
    }

    /// The angle of the reference itself.
    #[cfg(test)]
    pub(crate) fn angle_rad(&self) -> f64 {
        self.angle_rad
    }

    /// tan(θ − θ0) for the direction (x, y), if θ is within reach of the series.
    #[inline]
    fn tan_from(&self, y: f64, x: f64, max_tan: f64) -> Option<f64> {
        let num = y * self.x - x * self.y;
        let den = x * self.x + y * self.y;
        // Also false for NaN, and for den ≤ 0 (θ more than 90° away or a zero vector).
        (self.usable && den > 0.0 && num.abs() <= max_tan * den).then(|| num / den)
    }

    /// atan2(y, x) as atan(y/x) for a small angle or θ0 + atan(t) near the reference; None
    /// further away (the caller evaluates it its own way).
    #[inline]
    pub(crate) fn near(&self, y: f64, x: f64) -> Option<f64> {
        if let Some(a) = small_atan(y, x) {
            return Some(a);
        }
        self.tan_from(y, x, ATAN_MAX_TAN)
            .map(|t| self.angle_rad + atan_small(t))
    }

    /// atan2(y, x): [`AngleRef::near`], or libm further away.
    #[cfg(test)]
    pub(crate) fn atan2(&self, y: f64, x: f64) -> f64 {
        self.near(y, x).unwrap_or_else(|| y.atan2(x))
    }

    /// [`AngleRef::near`], taking (x, y) as the new reference once it has moved half way
    /// to the end of the reach (`angle_of` computes the new reference's angle the caller's
    /// way, and is the result then).
    #[inline]
    pub(crate) fn near_updating(&mut self, y: f64, x: f64, angle_of: impl FnOnce() -> f64) -> f64 {
        if let Some(a) = small_atan(y, x) {
            return a;
        }
        match self.tan_from(y, x, ATAN_REREF_TAN) {
            Some(t) => self.angle_rad + atan_small(t),
            None => {
                *self = AngleRef::with_angle(y, x, angle_of());
                self.angle_rad
            }
        }
    }
}

/// An angle with its sine and cosine (libm's), for sines and cosines of nearby angles
/// (the plant's, and the controller's α, β and Euler angles from one sample to the next).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinCosRef {
    angle_rad: f64,
    sin: f64,
    cos: f64,
}

impl SinCosRef {
    pub fn new(angle_rad: f64) -> SinCosRef {
        let (sin, cos) = angle_rad.sin_cos();
        SinCosRef {
            angle_rad,
            sin,
            cos,
        }
    }

    /// (sin, cos) of `angle_rad + d`, `d` within the series' reach.
    #[inline]
    fn rotate(&self, d: f64) -> (f64, f64) {
        let (sd, cd) = sin_cos_small(d);
        (self.sin * cd + self.cos * sd, self.cos * cd - self.sin * sd)
    }

    /// (sin x, cos x): the series for a small x, the addition theorem near the reference,
    /// libm further away.
    #[inline]
    pub fn sin_cos(&self, x: f64) -> (f64, f64) {
        if x == self.angle_rad {
            // The reference itself (a frozen or held angle): libm's own values.
            return (self.sin, self.cos);
        }
        if x.abs() <= SIN_COS_MAX_RAD {
            return sin_cos_small(x);
        }
        // x − θ0 is exact for nearby x of the same sign (Sterbenz).
        let d = x - self.angle_rad;
        if d.abs() <= SIN_COS_MAX_RAD {
            self.rotate(d)
        } else {
            x.sin_cos()
        }
    }

    /// [`SinCosRef::sin_cos`], taking x as the new reference once it has moved away.
    #[inline]
    pub fn sin_cos_updating(&mut self, x: f64) -> (f64, f64) {
        if x == self.angle_rad {
            return (self.sin, self.cos);
        }
        if x.abs() <= SIN_COS_MAX_RAD {
            return sin_cos_small(x);
        }
        let d = x - self.angle_rad;
        if d.abs() <= SIN_COS_REREF_RAD {
            self.rotate(d)
        } else {
            self.renew(x)
        }
    }

    /// Takes x as the new reference (libm's sine and cosine, returned), out of line: a
    /// reference lasts many samples, and the call's register spills stay off the hot path.
    #[cold]
    #[inline(never)]
    fn renew(&mut self, x: f64) -> (f64, f64) {
        *self = SinCosRef::new(x);
        (self.sin, self.cos)
    }

    /// Takes x as the new reference if it has moved away (no result wanted now).
    #[inline]
    pub(crate) fn follow(&mut self, x: f64) {
        let far = |d: f64| d.is_nan() || d.abs() > SIN_COS_REREF_RAD;
        if x.abs() > SIN_COS_MAX_RAD && far(x - self.angle_rad) {
            *self = SinCosRef::new(x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Agreement with libm, in ulp of the result (libm itself is within about one ulp).
    const MAX_ULP: f64 = 4.0;

    fn ulp(x: f64) -> f64 {
        let x = x.abs();
        if x == 0.0 {
            f64::MIN_POSITIVE
        } else {
            f64::from_bits(x.to_bits() + 1) - x
        }
    }

    /// `abs_floor`: an absolute allowance on top (the addition theorem's round-off is
    /// absolute, ~2⁻⁵³, where sin or cos passes through zero away from the origin).
    fn assert_close(got: f64, want: f64, abs_floor: f64, what: &str) {
        assert!(
            (got - want).abs() <= MAX_ULP * ulp(want) + abs_floor,
            "{what}: {got:e} vs libm {want:e} ({} ulp)",
            (got - want).abs() / ulp(want)
        );
    }

    /// Absolute allowance of the addition theorem (a few units of 2⁻⁵⁶ ≈ 1.4e-17).
    const SIN_COS_ABS_TOL: f64 = 4.0 / (1u64 << 56) as f64;

    /// A reproducible stream of numbers in [−1, 1).
    fn uniform(seed: u64) -> impl Iterator<Item = f64> {
        let mut s = seed;
        std::iter::from_fn(move || {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            Some((s >> 11) as f64 / (1u64 << 52) as f64 - 1.0)
        })
    }

    /// The small-angle path's shortcut for a zero angle gives the series' own value (+0 for
    /// either zero), and elsewhere the series of y/x.
    #[test]
    fn a_zero_angle_is_the_series_value_of_zero() {
        for x in [1e-300, 0.5, 1.0, 180.0, 1e300] {
            for y in [0.0, -0.0, 1e-3 * x, -0.02 * x] {
                let want = small_tan(y, x).map(|t| atan_small(t).to_bits());
                assert_eq!(small_atan(y, x).map(f64::to_bits), want, "{y} / {x}");
                let r = AngleRef::new(0.3, 1.0);
                assert_eq!(r.near(y, x).map(f64::to_bits), want, "{y} / {x}");
            }
            assert_eq!(small_atan(0.0, x), Some(0.0));
            assert_eq!(
                small_atan(-0.0, x).map(f64::to_bits),
                Some(0.0_f64.to_bits())
            );
        }
        for (y, x) in [(0.0, 0.0), (0.0, -1.0), (f64::NAN, 1.0), (0.0, f64::NAN)] {
            assert_eq!(small_atan(y, x), None, "{y} / {x}");
        }
    }

    #[test]
    fn series_match_libm_over_their_whole_range() {
        for (k, x) in uniform(1).take(20_000).enumerate() {
            let t = x * ATAN_MAX_TAN;
            assert_close(atan_small(t), t.atan(), 0.0, &format!("atan #{k}"));
            let d = x * SIN_COS_MAX_RAD;
            let (s, c) = sin_cos_small(d);
            assert_close(s, d.sin(), 0.0, &format!("sin #{k}"));
            assert_close(c, d.cos(), 0.0, &format!("cos #{k}"));
        }
        // The ends of the range, where truncation is largest.
        for t in [ATAN_MAX_TAN, -ATAN_MAX_TAN] {
            assert_close(atan_small(t), t.atan(), 0.0, "atan at the end of the range");
            let (s, c) = sin_cos_small(t * 2.0);
            assert_close(s, (t * 2.0).sin(), 0.0, "sin at the end of the range");
            assert_close(c, (t * 2.0).cos(), 0.0, "cos at the end of the range");
        }
    }

    #[test]
    fn angles_near_a_reference_match_atan2() {
        let mut r = uniform(2);
        for k in 0..20_000 {
            // References all round the circle, clear of the cut, and directions near them.
            let theta0 = r.next().unwrap() * ATAN_MAX_REF_RAD;
            let len0 = 1.0 + 200.0 * r.next().unwrap().abs();
            let reference = AngleRef::new(len0 * theta0.sin(), len0 * theta0.cos());
            let theta = theta0 + 0.03 * r.next().unwrap();
            let len = 1.0 + 200.0 * r.next().unwrap().abs();
            let (y, x) = (len * theta.sin(), len * theta.cos());
            let what = format!("#{k} θ0 {theta0}");
            assert_close(reference.atan2(y, x), y.atan2(x), 0.0, &what);
        }
    }

    #[test]
    fn small_rotations_of_a_sine_and_cosine_match_libm() {
        let mut r = uniform(4);
        for k in 0..20_000 {
            let x0 = 4.0 * r.next().unwrap();
            let (s0, c0) = x0.sin_cos();
            let x = x0 + ROTATION_MAX_RAD * r.next().unwrap();
            let (s, c) = rotated_sin_cos(x0, s0, c0, x).expect("within reach");
            assert_close(s, x.sin(), SIN_COS_ABS_TOL, &format!("sin #{k} x0 {x0}"));
            assert_close(c, x.cos(), SIN_COS_ABS_TOL, &format!("cos #{k} x0 {x0}"));
        }
        assert!(rotated_sin_cos(0.0, 0.0, 1.0, 2.0 * ROTATION_MAX_RAD).is_none());
        // An angle that did not move keeps its reference's values.
        let x0 = 0.3_f64;
        let (s0, c0) = x0.sin_cos();
        assert_eq!(rotated_sin_cos(x0, s0, c0, x0), Some((s0, c0)));
        assert!(rotated_sin_cos(0.0, 0.0, 1.0, f64::NAN).is_none());
    }

    #[test]
    fn far_or_degenerate_directions_fall_back_to_atan2() {
        let reference = AngleRef::new(0.1, 1.0);
        for (y, x) in [
            (1.0, 0.2),
            (-1.0, -1.0),
            (0.0, -1.0),
            (0.0, 0.0),
            (f64::NAN, 1.0),
        ] {
            let (got, want) = (reference.atan2(y, x), f64::atan2(y, x));
            assert!(
                got.to_bits() == want.to_bits(),
                "({y}, {x}): {got} vs {want}"
            );
        }
        // Near the cut at ±π the reference is not used, whichever side the direction is on.
        let near_pi = AngleRef::new(1e-3, -1.0);
        assert_eq!(near_pi.atan2(-1e-3, -1.0), f64::atan2(-1e-3, -1.0));
        // An updating call re-references far away, and the reference's own angle is exact.
        let mut moving = AngleRef::new(0.0, 1.0);
        let a = moving.near_updating(0.5, 1.0, || f64::atan2(0.5, 1.0));
        assert_eq!(a, f64::atan2(0.5, 1.0));
        assert_eq!(moving.angle_rad(), a);
    }

    #[test]
    fn sines_and_cosines_near_a_reference_match_libm() {
        let mut r = uniform(3);
        for k in 0..20_000 {
            let x0 = 4.0 * r.next().unwrap();
            let reference = SinCosRef::new(x0);
            let x = x0 + SIN_COS_MAX_RAD * r.next().unwrap();
            let (s, c) = reference.sin_cos(x);
            assert_close(s, x.sin(), SIN_COS_ABS_TOL, &format!("sin #{k} x0 {x0}"));
            assert_close(c, x.cos(), SIN_COS_ABS_TOL, &format!("cos #{k} x0 {x0}"));
        }
        // At the reference itself: libm's own bits.
        let reference = SinCosRef::new(0.7);
        assert_eq!(reference.sin_cos(0.7), 0.7_f64.sin_cos());
        // Far away, and NaN: libm.
        assert_eq!(reference.sin_cos(2.0), 2.0_f64.sin_cos());
        assert!(reference.sin_cos(f64::NAN).0.is_nan());
    }
}
