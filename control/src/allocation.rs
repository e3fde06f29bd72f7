//! From u = ω̇_s to surface deflections (DESIGN.md §2): ω̇_body from the
//! stability-axis command, the required moment M = I ω̇ + ω × I ω, minus the
//! model's moment at zero deflection, solved through the square 3×3
//! effectiveness matrix and clamped to the surface limits.
//!
//! [`Allocator`] is the seam where a weighted least-squares allocator for
//! more effectors can replace [`DirectInverse`].

use nalgebra::{Matrix3, Vector3};

use crate::model::SurfaceLimits;

/// ∂M/∂δ (N·m/rad) with the structure of the controller's model: the
/// elevator moves pitch only, aileron and rudder roll and yaw only.
///
/// ```text
///     ⎡ 0    L_δa  L_δr ⎤
/// B = ⎢ M_δe 0     0    ⎥   (rows roll, pitch, yaw; columns δe, δa, δr)
///     ⎣ 0    N_δa  N_δr ⎦
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlEffectiveness {
    pub l_aileron_nmprad: f64,
    pub l_rudder_nmprad: f64,
    pub m_elevator_nmprad: f64,
    pub n_aileron_nmprad: f64,
    pub n_rudder_nmprad: f64,
}

impl ControlEffectiveness {
    /// The full 3×3 B.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            0.0,
            self.l_aileron_nmprad,
            self.l_rudder_nmprad,
            self.m_elevator_nmprad,
            0.0,
            0.0,
            0.0,
            self.n_aileron_nmprad,
            self.n_rudder_nmprad,
        )
    }
}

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

    /// [`Self::allocate`] for an effectiveness with the model's structure
    /// (what the controller calls every step); by default through the full
    /// matrix.
    fn allocate_structured(
        &self,
        moment_nm: &Vector3<f64>,
        effectiveness: &ControlEffectiveness,
        limits: &[SurfaceLimits; 3],
    ) -> ([f64; 3], bool) {
        self.allocate(moment_nm, &effectiveness.matrix(), limits)
    }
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
        clamp_to_limits(solve3(effectiveness, moment_nm), limits)
    }

    #[inline]
    fn allocate_structured(
        &self,
        moment_nm: &Vector3<f64>,
        effectiveness: &ControlEffectiveness,
        limits: &[SurfaceLimits; 3],
    ) -> ([f64; 3], bool) {
        clamp_to_limits(solve3_structured(effectiveness, moment_nm), limits)
    }
}

/// Each deflection clamped to its limits (a non-finite one, or all of them
/// for a singular matrix, commands nothing rather than something arbitrary),
/// and whether any was clamped.
#[inline]
pub(crate) fn clamp_to_limits(
    delta: Option<Vector3<f64>>,
    limits: &[SurfaceLimits; 3],
) -> ([f64; 3], bool) {
    let delta = delta.unwrap_or_else(Vector3::zeros);
    let mut out = [0.0; 3];
    let mut clamped = false;
    for i in 0..3 {
        let v = if delta[i].is_finite() { delta[i] } else { 0.0 };
        let (min, max) = (limits[i].min_rad, limits[i].max_rad);
        // v.clamp(min, max) for the min ≤ max an airframe has, without
        // clamp's check of its bounds; v is finite here: clamped exactly
        // when it lies outside
        let (below, above) = (v < min, v > max);
        out[i] = if below {
            min
        } else if above {
            max
        } else {
            v
        };
        clamped |= below || above;
    }
    (out, clamped)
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

/// [`solve3`] for the model's structure: Cramer's rule with the structural
/// zeros dropped. With columns c0 = (0, M_δe, 0), c1 = (L_δa, 0, N_δa),
/// c2 = (L_δr, 0, N_δr), every product with a zero vanishes and what is left
/// are the same roundings in the same order:
///
/// ```text
/// k   = (c1 × c2)_y = N_δa L_δr − L_δa N_δr,      det = M_δe k
/// δe  = m_y k / det
/// δa  = M_δe (m_z L_δr − m_x N_δr) / det
/// δr  = M_δe (N_δa m_x − L_δa m_z) / det
/// ```
///
/// so for finite B the result is [`solve3`]'s to the bit (up to the sign of
/// a zero), at a fifth of the work.
#[inline]
pub fn solve3_structured(b: &ControlEffectiveness, m: &Vector3<f64>) -> Option<Vector3<f64>> {
    let (l_a, l_r) = (b.l_aileron_nmprad, b.l_rudder_nmprad);
    let m_e = b.m_elevator_nmprad;
    let (n_a, n_r) = (b.n_aileron_nmprad, b.n_rudder_nmprad);
    let k = n_a * l_r - l_a * n_r;
    let det = m_e * k;
    // max |B_ij|; a NaN entry makes det NaN, refused before scale matters,
    // so a plain comparison does (f64::max would also sort out NaNs)
    let max = |a: f64, b: f64| if b > a { b } else { a };
    let scale = max(
        max(max(l_a.abs(), l_r.abs()), max(m_e.abs(), n_a.abs())),
        n_r.abs(),
    );
    if !det.is_finite() || det.abs() <= f64::EPSILON * scale * scale * scale {
        return None;
    }
    Some(Vector3::new(
        m.y * k / det,
        m_e * (m.z * l_r - m.x * n_r) / det,
        m_e * (n_a * m.x - l_a * m.z) / det,
    ))
}

/// The inertia tensor as the allocation multiplies by it every step: an
/// airframe symmetric about its x–z plane (I_xy = I_yz = 0, as
/// `inertia_tensor_kgm2` gives it) with the four zeros left out of the
/// products, which leaves the same values; any other tensor in full.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inertia {
    /// entries (0,0), (0,2), (1,1), (2,0), (2,2) of
    /// [[I_xx, 0, −I_xz], [0, I_yy, 0], [−I_xz, 0, I_zz]] (kg·m²)
    PlaneSymmetric {
        xx_kgm2: f64,
        xz_kgm2: f64,
        yy_kgm2: f64,
        zx_kgm2: f64,
        zz_kgm2: f64,
    },
    General(Matrix3<f64>),
}

impl Inertia {
    pub fn new(inertia_kgm2: &Matrix3<f64>) -> Self {
        let i = inertia_kgm2;
        if [i[(0, 1)], i[(1, 0)], i[(1, 2)], i[(2, 1)]] == [0.0; 4] {
            Self::PlaneSymmetric {
                xx_kgm2: i[(0, 0)],
                xz_kgm2: i[(0, 2)],
                yy_kgm2: i[(1, 1)],
                zx_kgm2: i[(2, 0)],
                zz_kgm2: i[(2, 2)],
            }
        } else {
            Self::General(*i)
        }
    }

    /// I v, each row summed left to right as the matrix product does.
    #[inline]
    pub fn mul(&self, v: &Vector3<f64>) -> Vector3<f64> {
        match *self {
            Self::PlaneSymmetric {
                xx_kgm2,
                xz_kgm2,
                yy_kgm2,
                zx_kgm2,
                zz_kgm2,
            } => Vector3::new(
                xx_kgm2 * v.x + xz_kgm2 * v.z,
                yy_kgm2 * v.y,
                zx_kgm2 * v.x + zz_kgm2 * v.z,
            ),
            Self::General(i) => i * v,
        }
    }

    /// [`required_moment`] with this tensor.
    #[inline]
    pub fn required_moment(
        &self,
        omega_body: &Vector3<f64>,
        omega_dot_body: &Vector3<f64>,
    ) -> Vector3<f64> {
        self.mul(omega_dot_body) + omega_body.cross(&self.mul(omega_body))
    }
}

impl Inertia {
    /// ω̇ from Euler's equations, I ω̇ = M − ω × I ω: the inverse of
    /// [`Self::required_moment`] (zero for a singular tensor, which a
    /// validated airframe does not have).
    #[inline]
    pub fn angular_accel(
        &self,
        omega_body: &Vector3<f64>,
        moment_nm: &Vector3<f64>,
    ) -> Vector3<f64> {
        let rhs = moment_nm - omega_body.cross(&self.mul(omega_body));
        let matrix = match *self {
            Self::PlaneSymmetric {
                xx_kgm2,
                xz_kgm2,
                yy_kgm2,
                zx_kgm2,
                zz_kgm2,
            } => Matrix3::new(
                xx_kgm2, 0.0, xz_kgm2, 0.0, yy_kgm2, 0.0, zx_kgm2, 0.0, zz_kgm2,
            ),
            Self::General(i) => i,
        };
        solve3(&matrix, &rhs).unwrap_or_else(Vector3::zeros)
    }
}

/// The inverse of the allocation at one sample: the ω̇_s that given
/// surface positions produce, by the controller's model (its moment at zero
/// deflection, its effectiveness, its inertia, the rotation of the
/// stability axes at the law's α̇).
#[derive(Debug, Clone, Copy)]
pub struct SurfaceEffect {
    pub aero_nm: Vector3<f64>,
    pub effectiveness: ControlEffectiveness,
    pub inertia: Inertia,
    pub omega_body_radps: Vector3<f64>,
    pub omega_stab_radps: Vector3<f64>,
    pub sin_alpha: f64,
    pub cos_alpha: f64,
    pub alpha_dot_radps: f64,
}

impl SurfaceEffect {
    /// ω̇_s (rad/s²) with the surfaces at `surfaces_rad`.
    #[inline]
    pub fn stab_accel(&self, surfaces_rad: &[f64; 3]) -> [f64; 3] {
        let moment = self.aero_nm + self.effectiveness.matrix() * Vector3::from(*surfaces_rad);
        let omega_dot_body = self.inertia.angular_accel(&self.omega_body_radps, &moment);
        crate::frames::stab_accel_from_body_sc(
            self.sin_alpha,
            self.cos_alpha,
            self.alpha_dot_radps,
            &self.omega_stab_radps,
            &omega_dot_body,
        )
        .into()
    }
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

    /// The structured Cramer solve is the general one with its zero terms
    /// left out: the same result to the bit, singular cases included.
    #[test]
    fn structured_solve_is_the_general_solve_to_the_bit() {
        let mut cases = Vec::new();
        for k in 0..200 {
            let v = |a: f64, b: f64| (a * (k as f64 + b)).sin() * 10f64.powi(k % 7 - 2);
            let e = ControlEffectiveness {
                l_aileron_nmprad: 2.0e5 * v(0.37, 0.1),
                l_rudder_nmprad: 1.0e4 * v(1.13, 0.7),
                m_elevator_nmprad: -4.0e5 * v(0.71, 0.3),
                n_aileron_nmprad: 5.0e3 * v(2.03, 0.9),
                n_rudder_nmprad: -8.0e4 * v(0.53, 0.2),
            };
            let m = Vector3::new(
                1.0e4 * v(0.3, 1.0),
                -2.0e4 * v(0.9, 2.0),
                3.0e3 * v(1.7, 3.0),
            );
            cases.push((e, m));
        }
        // singular: no elevator, parallel aileron and rudder columns, zero
        let zero = ControlEffectiveness::default();
        let parallel = ControlEffectiveness {
            l_aileron_nmprad: 1.0,
            l_rudder_nmprad: 2.0,
            m_elevator_nmprad: 3.0,
            n_aileron_nmprad: 4.0,
            n_rudder_nmprad: 8.0,
        };
        let no_elevator = ControlEffectiveness {
            m_elevator_nmprad: 0.0,
            ..parallel
        };
        for e in [zero, parallel, no_elevator] {
            cases.push((e, Vector3::new(1.0, 2.0, 3.0)));
        }
        for (e, m) in cases {
            let general = solve3(&e.matrix(), &m);
            let structured = solve3_structured(&e, &m);
            assert_eq!(general, structured, "{e:?}, {m}");
        }
        assert!(solve3_structured(&parallel, &Vector3::x()).is_none());
    }

    /// The plane-symmetric products are the matrix products' values.
    #[test]
    fn inertia_without_its_zeros_gives_the_matrix_moment() {
        let symmetric = Matrix3::new(2.1e4, 0.0, -1.3e3, 0.0, 8.1e4, 0.0, -1.3e3, 0.0, 9.9e4);
        let general = Matrix3::new(2.1e4, 5.0, -1.3e3, 5.0, 8.1e4, -7.0, -1.3e3, -7.0, 9.9e4);
        assert!(matches!(
            Inertia::new(&symmetric),
            Inertia::PlaneSymmetric { .. }
        ));
        assert!(matches!(Inertia::new(&general), Inertia::General(_)));
        for k in 0..50 {
            let t = k as f64;
            let w = Vector3::new((0.3 * t).sin(), -(0.7 * t).cos(), 0.1 * t - 2.0);
            let wd = Vector3::new(3.0 - 0.2 * t, (1.1 * t).sin() * 40.0, -(0.5 * t).cos());
            for i in [symmetric, general] {
                assert_eq!(
                    Inertia::new(&i).required_moment(&w, &wd),
                    required_moment(&i, &w, &wd)
                );
            }
        }
    }

    /// ω̇ from a moment is the ω̇ that moment was required for.
    #[test]
    fn angular_accel_inverts_the_required_moment() {
        let symmetric = Matrix3::new(2.1e4, 0.0, -1.3e3, 0.0, 8.1e4, 0.0, -1.3e3, 0.0, 9.9e4);
        let general = Matrix3::new(2.1e4, 5.0, -1.3e3, 5.0, 8.1e4, -7.0, -1.3e3, -7.0, 9.9e4);
        let w = Vector3::new(0.8, -0.3, 0.5);
        let wd = Vector3::new(4.0, -2.5, 1.25);
        const REL_TOL: f64 = 1e-12;
        for i in [symmetric, general] {
            let inertia = Inertia::new(&i);
            let m = required_moment(&i, &w, &wd);
            let back = inertia.angular_accel(&w, &m);
            assert!((back - wd).norm() < REL_TOL * wd.norm(), "{back} vs {wd}");
        }
    }

    #[test]
    fn a_singular_matrix_gives_no_nan() {
        let (d, _) =
            DirectInverse.allocate(&Vector3::new(1.0, 1.0, 1.0), &Matrix3::zeros(), &limits());
        assert!(d.iter().all(|v| v.is_finite()));
    }
}
