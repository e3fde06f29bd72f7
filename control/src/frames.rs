//! Stability ↔ body axes (rotation by α about body y; DESIGN.md §2):
//! p_s = p cos α + r sin α, q_s = q, r_s = −p sin α + r cos α.

use backstep_airframe::trig;
use nalgebra::{Matrix3, Vector3};

/// R_bs: stability-axis vector → body-axis vector.
#[inline]
pub fn stab_to_body(alpha_rad: f64) -> Matrix3<f64> {
    let (s, c) = trig::sin_cos(alpha_rad);
    stab_to_body_sc(s, c)
}

/// R_bs from sin α, cos α.
#[inline]
pub fn stab_to_body_sc(sin_alpha: f64, cos_alpha: f64) -> Matrix3<f64> {
    let (s, c) = (sin_alpha, cos_alpha);
    Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)
}

#[inline]
pub fn body_to_stab_rates(alpha_rad: f64, omega_body: &Vector3<f64>) -> Vector3<f64> {
    stab_to_body(alpha_rad).transpose() * omega_body
}

/// [`body_to_stab_rates`] from sin α, cos α, written out (R_bsᵀ ω without
/// its products with zero and one: the same value).
#[inline]
pub fn body_to_stab_rates_sc(
    sin_alpha: f64,
    cos_alpha: f64,
    omega_body: &Vector3<f64>,
) -> Vector3<f64> {
    let (s, c) = (sin_alpha, cos_alpha);
    let w = omega_body;
    Vector3::new(c * w.x + s * w.z, w.y, -s * w.x + c * w.z)
}

#[inline]
pub fn stab_to_body_rates(alpha_rad: f64, omega_stab: &Vector3<f64>) -> Vector3<f64> {
    stab_to_body(alpha_rad) * omega_stab
}

/// ω̇_body = R_bs ω̇_s + Ṙ_bs ω_s, with Ṙ_bs = α̇ ∂R_bs/∂α.
#[inline]
pub fn body_accel_from_stab(
    alpha_rad: f64,
    alpha_dot_radps: f64,
    omega_stab: &Vector3<f64>,
    omega_dot_stab: &Vector3<f64>,
) -> Vector3<f64> {
    let (s, c) = trig::sin_cos(alpha_rad);
    body_accel_from_stab_sc(s, c, alpha_dot_radps, omega_stab, omega_dot_stab)
}

/// [`body_accel_from_stab`] from sin α, cos α, written out: with
/// ∂R_bs/∂α = [[−s, 0, −c], [0, 0, 0], [c, 0, −s]] and the products with
/// zero and one left out (the same value, term for term).
#[inline]
pub fn body_accel_from_stab_sc(
    sin_alpha: f64,
    cos_alpha: f64,
    alpha_dot_radps: f64,
    omega_stab: &Vector3<f64>,
    omega_dot_stab: &Vector3<f64>,
) -> Vector3<f64> {
    let (s, c) = (sin_alpha, cos_alpha);
    let (w, u) = (omega_stab, omega_dot_stab);
    // Ṙ_bs = α̇ ∂R_bs/∂α
    let (s_dot, c_dot) = (s * alpha_dot_radps, c * alpha_dot_radps);
    Vector3::new(
        (c * u.x - s * u.z) + (-s_dot * w.x - c_dot * w.z),
        u.y,
        (s * u.x + c * u.z) + (c_dot * w.x - s_dot * w.z),
    )
}

/// The inverse of [`body_accel_from_stab_sc`]: ω̇_s = R_bsᵀ (ω̇_body − Ṙ_bs ω_s).
#[inline]
pub fn stab_accel_from_body_sc(
    sin_alpha: f64,
    cos_alpha: f64,
    alpha_dot_radps: f64,
    omega_stab: &Vector3<f64>,
    omega_dot_body: &Vector3<f64>,
) -> Vector3<f64> {
    let rotation_rate = body_accel_from_stab_sc(
        sin_alpha,
        cos_alpha,
        alpha_dot_radps,
        omega_stab,
        &Vector3::zeros(),
    );
    body_to_stab_rates_sc(sin_alpha, cos_alpha, &(omega_dot_body - rotation_rate))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stab_accel_from_body_inverts_body_accel_from_stab() {
        let (alpha, alpha_dot) = (0.3_f64, -0.7);
        let (s, c) = alpha.sin_cos();
        let w = Vector3::new(0.4, -0.2, 0.9);
        let u = Vector3::new(3.0, -1.5, 0.25);
        let body = body_accel_from_stab_sc(s, c, alpha_dot, &w, &u);
        let back = stab_accel_from_body_sc(s, c, alpha_dot, &w, &body);
        const TOL: f64 = 1e-12;
        assert!((back - u).norm() < TOL, "{back} vs {u}");
    }

    #[test]
    fn rates_round_trip_and_match_the_scalar_formulas() {
        for k in 0..20 {
            let a = -0.3 + 0.05 * k as f64;
            let w = Vector3::new(0.3, -0.2, 0.7);
            let s = body_to_stab_rates(a, &w);
            assert!((s.x - (w.x * a.cos() + w.z * a.sin())).abs() < 1e-15);
            assert!((s.z - (-w.x * a.sin() + w.z * a.cos())).abs() < 1e-15);
            assert!((stab_to_body_rates(a, &s) - w).norm() < 1e-15);
        }
    }

    /// The written-out forms give the matrix forms' values exactly.
    #[test]
    fn written_out_forms_match_the_matrix_forms_to_the_bit() {
        for k in 0..40 {
            let a = -0.4 + 0.037 * k as f64;
            let (s, c) = a.sin_cos();
            let w = Vector3::new(0.3 - 0.01 * k as f64, -0.2, 0.7 + 0.003 * k as f64);
            let u = Vector3::new(-1.5, 0.25 * k as f64, 3.0);
            let ad = 0.8 - 0.05 * k as f64;
            assert_eq!(
                body_to_stab_rates_sc(s, c, &w),
                stab_to_body_sc(s, c).transpose() * w
            );
            let dr = Matrix3::new(-s, 0.0, -c, 0.0, 0.0, 0.0, c, 0.0, -s) * ad;
            assert_eq!(
                body_accel_from_stab_sc(s, c, ad, &w, &u),
                stab_to_body_sc(s, c) * u + dr * w
            );
        }
    }

    /// d/dt(R_bs(α(t)) ω_s(t)) by central difference equals the formula.
    #[test]
    fn body_acceleration_is_the_time_derivative_of_the_rotated_rates() {
        let alpha = |t: f64| 0.1 + 0.5 * t;
        let ws = |t: f64| Vector3::new(0.2 + t, -0.1 * t, 0.3 - 2.0 * t);
        let t = 0.3;
        let h = 1e-6;
        let fd = (stab_to_body_rates(alpha(t + h), &ws(t + h))
            - stab_to_body_rates(alpha(t - h), &ws(t - h)))
            / (2.0 * h);
        let exact = body_accel_from_stab(alpha(t), 0.5, &ws(t), &Vector3::new(1.0, -0.1, -2.0));
        assert!((fd - exact).norm() < 1e-8, "{fd} vs {exact}");
    }
}
