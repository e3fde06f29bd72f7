//! From u = ω̇_s to surface deflections (DESIGN.md §2): ω̇_body from the
//! stability-axis command, the required moment M = I ω̇ + ω × I ω, minus the
//! model's moment at zero deflection, solved through the square 3×3
//! effectiveness matrix and clamped to the surface limits.
//!
//! [`Allocator`] is the seam where a weighted least-squares allocator for
//! more effectors can replace [`DirectInverse`].

use nalgebra::{Matrix3, Vector3};

use super::model::SurfaceLimits;

/// Deflections for a required control moment.
pub trait Allocator {
    /// `moment_nm`: the moment the surfaces must add; `effectiveness`:
    /// ∂M/∂δ (N·m/rad). Returns deflections (rad) within `limits`, and
    /// whether any was clamped.
    fn allocate(
        &self,
        moment_nm: &Vector3<f64>,
        effectiveness: &Matrix3<f64>,
        limits: &[SurfaceLimits; 3],
    ) -> ([f64; 3], bool);
}

/// Solve B δ = M exactly, then clamp each axis.
#[derive(Debug, Clone, Copy, Default)]
pub struct DirectInverse;

impl Allocator for DirectInverse {
    fn allocate(
        &self,
        moment_nm: &Vector3<f64>,
        effectiveness: &Matrix3<f64>,
        limits: &[SurfaceLimits; 3],
    ) -> ([f64; 3], bool) {
        // a singular matrix commands nothing rather than something arbitrary
        let delta = solve3(effectiveness, moment_nm).unwrap_or_else(Vector3::zeros);
        let mut out = [0.0; 3];
        let mut clamped = false;
        for i in 0..3 {
            let v = if delta[i].is_finite() { delta[i] } else { 0.0 };
            out[i] = v.clamp(limits[i].min_rad, limits[i].max_rad);
            clamped |= out[i] != v;
        }
        (out, clamped)
    }
}

/// B x = m by Cramer's rule (the 3×3 is solved every step: closed form, no
/// pivoting loop). `None` when B is singular to working precision.
#[inline]
pub fn solve3(b: &Matrix3<f64>, m: &Vector3<f64>) -> Option<Vector3<f64>> {
    let c0 = b.column(0).into_owned();
    let c1 = b.column(1).into_owned();
    let c2 = b.column(2).into_owned();
    let det = c0.dot(&c1.cross(&c2));
    let scale = b.abs().max();
    if !det.is_finite() || det.abs() <= f64::EPSILON * scale * scale * scale {
        return None;
    }
    Some(Vector3::new(
        m.dot(&c1.cross(&c2)) / det,
        c0.dot(&m.cross(&c2)) / det,
        c0.dot(&c1.cross(m)) / det,
    ))
}

/// M = I ω̇ + ω × I ω (Euler's equations, body axes).
#[inline]
pub fn required_moment(
    inertia: &Matrix3<f64>,
    omega_body: &Vector3<f64>,
    omega_dot_body: &Vector3<f64>,
) -> Vector3<f64> {
    inertia * omega_dot_body + omega_body.cross(&(inertia * omega_body))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> [SurfaceLimits; 3] {
        let l = SurfaceLimits {
            min_rad: -0.5,
            max_rad: 0.5,
            norm_scale_rad: 0.5,
        };
        [l; 3]
    }

    #[test]
    fn unsaturated_deflections_reproduce_the_moment() {
        let b = Matrix3::new(1.0e3, 2.0e5, 1.0e4, -4.0e5, 0.0, 0.0, 0.0, 5.0e4, -8.0e4);
        let m = Vector3::new(1.0e4, -2.0e4, 3.0e3);
        let (d, clamped) = DirectInverse.allocate(&m, &b, &limits());
        assert!(!clamped);
        let back = b * Vector3::from(d);
        assert!((back - m).norm() < 1e-9 * m.norm());
    }

    #[test]
    fn saturation_is_reported_and_respected() {
        let b = Matrix3::identity() * 1.0e3;
        let m = Vector3::new(1.0e6, 0.0, -1.0e6);
        let (d, clamped) = DirectInverse.allocate(&m, &b, &limits());
        assert!(clamped);
        assert_eq!(d, [0.5, 0.0, -0.5]);
    }

    #[test]
    fn cramer_matches_a_general_inverse() {
        let b = Matrix3::new(2.0, -1.0, 0.5, 0.3, 4.0, -2.0, 1.0, 0.2, 3.0);
        let m = Vector3::new(1.0, -2.0, 0.5);
        let x = solve3(&b, &m).unwrap();
        let y = b.try_inverse().unwrap() * m;
        assert!((x - y).norm() < 1e-14);
        assert!(solve3(
            &Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 1.0),
            &m
        )
        .is_none());
    }

    #[test]
    fn a_singular_matrix_gives_no_nan() {
        let (d, _) =
            DirectInverse.allocate(&Vector3::new(1.0, 1.0, 1.0), &Matrix3::zeros(), &limits());
        assert!(d.iter().all(|v| v.is_finite()));
    }
}
