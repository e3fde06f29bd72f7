//! The project's trigonometry: every sine, cosine, tangent and inverse that
//! the controller, the plant and the vehicle take, and the Euler-angle ↔
//! quaternion conversions built on them. `clippy.toml` keeps `f64::sin` and
//! its kin out of the project's code (tests may use them: the platform's
//! functions are an independent reference).
//!
//! The functions are libm's (the Rust port of musl's, within 1 ulp), not the
//! platform's: glibc's `sincos` saves, sets and restores the SSE rounding
//! mode on every call (`stmxcsr`/`ldmxcsr`), and that alone cost more than
//! the evaluation — 12 ns a call against libm's 7 ns, 9 % of a `backstep
//! fly` paper run (docs/benchmarks.md). The results agree to the last bit or
//! one below it; the exponential, logarithm and powers stay the platform's,
//! which have no such cost.
//!
//! Euler angles are ZYX (yaw ψ, then pitch θ, then roll φ); quaternions are
//! body-to-NED, `[w, x, y, z]`.

/// (sin x, cos x).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

#[inline]
pub fn tan(x: f64) -> f64 {
    libm::tan(x)
}

/// The angle of (x, y) from the x axis, in (−π, π].
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

#[inline]
pub fn asin(x: f64) -> f64 {
    libm::asin(x)
}

#[inline]
pub fn acos(x: f64) -> f64 {
    libm::acos(x)
}

#[inline]
pub fn atan(x: f64) -> f64 {
    libm::atan(x)
}

/// The quaternion [w, x, y, z] of ZYX Euler angles (roll φ, pitch θ, yaw ψ).
#[inline]
pub fn quaternion_of_euler(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = sin_cos(0.5 * roll);
    let (sp, cp) = sin_cos(0.5 * pitch);
    let (sy, cy) = sin_cos(0.5 * yaw);
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// ZYX Euler angles (roll φ, pitch θ, yaw ψ) of a unit quaternion
/// [w, x, y, z]; at θ = ±90° the roll and yaw share one angle.
#[inline]
pub fn euler_of(q: [f64; 4]) -> (f64, f64, f64) {
    let (roll, pitch) = roll_pitch_of(q);
    let [w, x, y, z] = q;
    let yaw = atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    (roll, pitch, yaw)
}

/// The roll and pitch of [`euler_of`], without its yaw.
#[inline]
pub fn roll_pitch_of(q: [f64; 4]) -> (f64, f64) {
    let [w, x, y, z] = q;
    let roll = atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
    let pitch = asin((2.0 * (w * y - z * x)).clamp(-1.0, 1.0));
    (roll, pitch)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // the platform's functions: the reference
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    /// The functions are the platform's to within an ulp or two, over
    /// the angles a flight meets and well beyond.
    #[test]
    fn the_functions_agree_with_the_platforms() {
        let close = |a: f64, b: f64, what: &str, x: f64| {
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1e-300),
                "{what}({x}): {a} vs {b}"
            );
        };
        for k in -2000..=2000 {
            let x = k as f64 * 0.00731;
            let (s, c) = sin_cos(x);
            close(s, x.sin(), "sin_cos.0", x);
            close(c, x.cos(), "sin_cos.1", x);
            close(sin(x), x.sin(), "sin", x);
            close(cos(x), x.cos(), "cos", x);
            close(tan(x), x.tan(), "tan", x);
            close(atan2(x, 0.37), x.atan2(0.37), "atan2", x);
            close(atan2(-0.2, x), (-0.2f64).atan2(x), "atan2", x);
            let y = (x / 14.7).clamp(-1.0, 1.0);
            close(asin(y), y.asin(), "asin", y);
            close(acos(y), y.acos(), "acos", y);
            close(atan(x), x.atan(), "atan", x);
        }
    }

    /// The conversions are nalgebra's (an independent implementation):
    /// the same rotation, and the angles back.
    #[test]
    fn euler_angles_and_quaternions_round_trip() {
        for (roll, pitch, yaw) in [
            (0.0, 0.0, 0.0),
            (0.3, -0.2, 1.0),
            (-1.2, 0.4, 2.9),
            (2.8, -1.1, -0.7),
            (0.05, 1.3, -3.0),
        ] {
            let q = quaternion_of_euler(roll, pitch, yaw);
            let n = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
            for (a, b) in q.iter().zip([n.w, n.i, n.j, n.k]) {
                assert!((a - b).abs() < 1e-15, "{q:?} vs {n:?}");
            }
            let (r, p, y) = euler_of(q);
            assert!((r - roll).abs() < 1e-12, "roll {r} vs {roll}");
            assert!((p - pitch).abs() < 1e-12, "pitch {p} vs {pitch}");
            assert!((y - yaw).abs() < 1e-12, "yaw {y} vs {yaw}");
            assert_eq!(roll_pitch_of(q), (r, p));
            // and the rotation is the body-to-NED one: body x is the nose
            let nose = n.transform_vector(&Vector3::x());
            assert!((nose.z + pitch.sin()).abs() < 1e-12);
        }
    }
}
