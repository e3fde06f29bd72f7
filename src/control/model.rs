//! The controller's own model of the airframe (DESIGN.md §2): f_α and f_β
//! with their slopes for the backstepping law, and the aerodynamic moment
//! model the allocator inverts.
//!
//! It is built from an airframe file but is a separate object, so a study of
//! model mismatch scales it ([`ModelScales`], the MDL_* parameters) without
//! touching the plant.

use nalgebra::{Matrix3, Vector3};

use super::allocation::ControlEffectiveness;
use super::table::{GridTables, Spline, Table};

/// Multipliers on the model for mismatch studies (1 = the airframe file).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelScales {
    pub mass: f64,
    pub lift: f64,
    pub side_force: f64,
    pub inertia: f64,
    pub control: f64,
}

impl Default for ModelScales {
    fn default() -> Self {
        Self {
            mass: 1.0,
            lift: 1.0,
            side_force: 1.0,
            inertia: 1.0,
            control: 1.0,
        }
    }
}

/// Position limits of one effector and the deflection that normalised ±1
/// stands for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceLimits {
    pub min_rad: f64,
    pub max_rad: f64,
    /// deflection = normalised × `norm_scale_rad`
    pub norm_scale_rad: f64,
}

/// Body-axis moment coefficients versus α (radians) at zero deflection,
/// and the control derivatives (per radian). Longitudinal and lateral data
/// each share one α grid, so each is one interval search per step.
#[derive(Debug, Clone, PartialEq)]
pub struct MomentModel {
    /// C_m(α), C¹ like the airframe's own curve
    pub cm: Spline,
    /// [C_mq, C_mδe]
    pub longitudinal: GridTables<2>,
    /// [C_lβ, C_lp, C_lr, C_nβ, C_np, C_nr, C_lδa, C_lδr, C_nδa, C_nδr]
    pub lateral: GridTables<10>,
}

impl MomentModel {
    /// Scale on the control derivatives only (MDL_CTRL_SCL).
    pub fn with_control_scale(&self, k: f64) -> Self {
        Self {
            cm: self.cm.clone(),
            longitudinal: self.longitudinal.scaled(&[1.0, k]),
            lateral: self
                .lateral
                .scaled(&[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, k, k, k, k]),
        }
    }
}

/// Sine and cosine of one angle, computed once per step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinCos {
    pub sin: f64,
    pub cos: f64,
}

impl SinCos {
    #[inline]
    pub fn of(angle_rad: f64) -> Self {
        let (sin, cos) = angle_rad.sin_cos();
        Self { sin, cos }
    }
}

/// Sines and cosines of an angle that moves little from one sample to the
/// next (α, β, the Euler angles): libm's at a reference angle, and near it
/// the addition theorem with short series, equal
/// to libm's to a few ulp. The reference follows the angle; an angle held at
/// the reference (a sensor slower than the loop, the ideal model's frozen
/// attitude) gets libm's values themselves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinCosNear(SinCosRef);

impl Default for SinCosNear {
    fn default() -> Self {
        // no reference yet: the first angle becomes one
        Self(SinCosRef::new(f64::NAN))
    }
}

impl SinCosNear {
    /// `SinCos::of(angle_rad)` to a few ulp.
    #[inline]
    pub fn of(&mut self, angle_rad: f64) -> SinCos {
        let (sin, cos) = self.0.sin_cos_updating(angle_rad);
        SinCos { sin, cos }
    }
}

/// Largest |d| summed by the series of sin and cos: the first omitted terms, d¹¹/11! and
/// d¹⁰/10!, are below 2⁻⁶¹ of sin d and 2⁻⁶¹ of cos d (1/16 ≈ 3.6°).
const SIN_COS_MAX_RAD: f64 = 1.0 / 16.0;
/// Past this |d| from the reference a new reference is taken.
const SIN_COS_REREF_RAD: f64 = 1.0 / 32.0;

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

/// A reference angle and libm's sine and cosine of it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SinCosRef {
    angle_rad: f64,
    sin: f64,
    cos: f64,
}

impl SinCosRef {
    fn new(angle_rad: f64) -> SinCosRef {
        let (sin, cos) = angle_rad.sin_cos();
        SinCosRef {
            angle_rad,
            sin,
            cos,
        }
    }

    /// (sin x, cos x): the series for a small x, the addition theorem near the
    /// reference, a new reference (libm) further away.
    #[inline]
    fn sin_cos_updating(&mut self, x: f64) -> (f64, f64) {
        if x == self.angle_rad {
            return (self.sin, self.cos);
        }
        if x.abs() <= SIN_COS_MAX_RAD {
            return sin_cos_small(x);
        }
        let d = x - self.angle_rad;
        if d.abs() <= SIN_COS_REREF_RAD {
            let (sd, cd) = sin_cos_small(d);
            (self.sin * cd + self.cos * sd, self.cos * cd - self.sin * sd)
        } else {
            self.renew(x)
        }
    }

    #[cold]
    #[inline(never)]
    fn renew(&mut self, x: f64) -> (f64, f64) {
        *self = SinCosRef::new(x);
        (self.sin, self.cos)
    }
}

/// The measured part of a [`FlightCondition`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightData {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub ps_radps: f64,
    pub airspeed_mps: f64,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub thrust_n: f64,
    pub qbar_pa: f64,
}

/// Everything f_α, f_β and the moment model need at one sample: the data,
/// with the sines and cosines of α, β, θ and φ evaluated once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightCondition {
    pub data: FlightData,
    pub alpha: SinCos,
    pub beta: SinCos,
    pub roll: SinCos,
    pub pitch: SinCos,
}

impl From<FlightData> for FlightCondition {
    #[inline]
    fn from(data: FlightData) -> Self {
        Self::with_alpha(data, SinCos::of(data.alpha_rad))
    }
}

impl FlightCondition {
    /// The condition for `data`, with sin α and cos α already evaluated.
    #[inline]
    pub fn with_alpha(data: FlightData, alpha: SinCos) -> Self {
        Self {
            alpha,
            beta: SinCos::of(data.beta_rad),
            roll: SinCos::of(data.roll_rad),
            pitch: SinCos::of(data.pitch_rad),
            data,
        }
    }
}

/// Every α-dependent coefficient of the model at one α: the tables
/// evaluated once per step and shared by f_α, f_β and the moment model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AeroCoefficients {
    /// C_L(α)
    pub cl: f64,
    /// ∂C_L/∂α (per radian)
    pub cl_alpha_per_rad: f64,
    /// C_Yβ(α) (per radian)
    pub cy_beta_per_rad: f64,
    /// C_m(α) at zero deflection
    pub cm: f64,
    /// [C_mq, C_mδe], as [`MomentModel::longitudinal`]
    pub longitudinal: [f64; 2],
    /// [C_lβ, C_lp, C_lr, C_nβ, C_np, C_nr, C_lδa, C_lδr, C_nδa, C_nδr], as
    /// [`MomentModel::lateral`]
    pub lateral: [f64; 10],
}

#[derive(Debug, Clone, PartialEq)]
pub struct ControllerModel {
    pub mass_kg: f64,
    pub s_ref_m2: f64,
    pub b_ref_m: f64,
    pub c_ref_m: f64,
    /// [[Ixx, 0, −Ixz], [0, Iyy, 0], [−Ixz, 0, Izz]]
    pub inertia_kgm2: Matrix3<f64>,
    /// Thrust-line offset below the c.g. (body z, m): pitching moment z·T.
    pub z_thrust_m: f64,
    pub g_mps2: f64,
    /// C_L(α), α in radians; C¹ so that f'(α) is continuous.
    pub cl: Spline,
    /// ∂C_Y/∂β versus α (per radian); C_Y(β) = C_Yβ(α) β.
    pub cy_beta: Table,
    pub moments: MomentModel,
    /// elevator, aileron, rudder
    pub surfaces: [SurfaceLimits; 3],
}

impl ControllerModel {
    /// The model with mismatch scales applied.
    pub fn scaled(&self, k: &ModelScales) -> Self {
        let mut m = self.clone();
        m.mass_kg *= k.mass;
        m.inertia_kgm2 *= k.inertia;
        m.cl = self.cl.scaled(k.lift);
        m.cy_beta = self.cy_beta.scaled(k.side_force);
        m.moments = self.moments.with_control_scale(k.control);
        m
    }

    /// Every table at `alpha_rad`, one table at a time (the reference for
    /// the controller's compiled tables, [`super::coefficients`]).
    pub fn coefficients(&self, alpha_rad: f64) -> AeroCoefficients {
        let (cl, cl_alpha_per_rad) = self.cl.eval(alpha_rad);
        AeroCoefficients {
            cl,
            cl_alpha_per_rad,
            cy_beta_per_rad: self.cy_beta.eval(alpha_rad),
            cm: self.moments.cm.eval(alpha_rad).0,
            longitudinal: self.moments.longitudinal.eval(alpha_rad),
            lateral: self.moments.lateral.eval(alpha_rad),
        }
    }

    /// f_α = −p_s tan β + (−L(α) − F_T sin α + m g1)/(m V_T cos β) and
    /// ∂f_α/∂α at the condition's α (seed eq. 6 with g1, not the printed g2).
    #[inline]
    pub fn f_alpha(&self, fc: &FlightCondition) -> (f64, f64) {
        let (cl, cl_alpha) = self.cl.eval(fc.data.alpha_rad);
        self.f_alpha_at(fc, cl, cl_alpha)
    }

    /// [`Self::f_alpha`] with C_L and ∂C_L/∂α already evaluated at the
    /// condition's α.
    #[inline]
    pub fn f_alpha_at(&self, fc: &FlightCondition, cl: f64, cl_alpha_per_rad: f64) -> (f64, f64) {
        let (sa, ca) = (fc.alpha.sin, fc.alpha.cos);
        let (sb, cb) = (fc.beta.sin, fc.beta.cos);
        let (st, ct) = (fc.pitch.sin, fc.pitch.cos);
        let cp = fc.roll.cos;
        let g1 = self.g_mps2 * (ca * ct * cp + sa * st);
        let dg1 = self.g_mps2 * (-sa * ct * cp + ca * st);
        let qs = fc.data.qbar_pa * self.s_ref_m2;
        // the reciprocals do not wait for α's long chain (tables, sines):
        // multiplications at its end instead of divisions
        let inv_den = 1.0 / (self.mass_kg * fc.data.airspeed_mps * cb);
        let f = -fc.data.ps_radps * sb / cb
            + (-qs * cl - fc.data.thrust_n * sa + self.mass_kg * g1) * inv_den;
        let df = (-qs * cl_alpha_per_rad - fc.data.thrust_n * ca + self.mass_kg * dg1) * inv_den;
        (f, df)
    }

    /// f_β = (Y(β) − F_T cos α sin β + m g2)/(m V_T) and ∂f_β/∂β at the
    /// condition's β (seed eq. 8 with g2, not the printed g3).
    #[inline]
    pub fn f_beta(&self, fc: &FlightCondition) -> (f64, f64) {
        self.f_beta_at(fc, self.cy_beta.eval(fc.data.alpha_rad))
    }

    /// [`Self::f_beta`] with C_Yβ already evaluated at the condition's α.
    #[inline]
    pub fn f_beta_at(&self, fc: &FlightCondition, cy_beta_per_rad: f64) -> (f64, f64) {
        let cyb = cy_beta_per_rad;
        let (sb, cb) = (fc.beta.sin, fc.beta.cos);
        let (sa, ca) = (fc.alpha.sin, fc.alpha.cos);
        let (st, ct) = (fc.pitch.sin, fc.pitch.cos);
        let (sp, cp) = (fc.roll.sin, fc.roll.cos);
        let g2 = self.g_mps2 * (cb * ct * sp + sb * ca * st - sa * sb * ct * cp);
        let dg2 = self.g_mps2 * (-sb * ct * sp + cb * ca * st - sa * cb * ct * cp);
        let qs = fc.data.qbar_pa * self.s_ref_m2;
        let inv_den = 1.0 / (self.mass_kg * fc.data.airspeed_mps);
        let f = (qs * cyb * fc.data.beta_rad - fc.data.thrust_n * ca * sb + self.mass_kg * g2)
            * inv_den;
        let df = (qs * cyb - fc.data.thrust_n * ca * cb + self.mass_kg * dg2) * inv_den;
        (f, df)
    }

    /// Body-axis aerodynamic + thrust moment (N·m) at zero deflection, with
    /// body rates `omega_body_radps` = [p, q, r], and ∂M/∂δ (N·m per rad;
    /// columns elevator, aileron, rudder).
    #[inline]
    pub fn moments(
        &self,
        fc: &FlightCondition,
        omega_body_radps: &[f64; 3],
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let c = self.coefficients(fc.data.alpha_rad);
        let (m0, eff) = self.moments_at(fc, omega_body_radps, &c);
        (m0, eff.matrix())
    }

    /// [`Self::moments`] from coefficients already evaluated at the
    /// condition's α, with ∂M/∂δ as its five structural non-zeros.
    #[inline]
    pub fn moments_at(
        &self,
        fc: &FlightCondition,
        omega_body_radps: &[f64; 3],
        coefficients: &AeroCoefficients,
    ) -> (Vector3<f64>, ControlEffectiveness) {
        let cm = coefficients.cm;
        let [cm_q, cm_de] = coefficients.longitudinal;
        let [cl_b, cl_p, cl_r, cn_b, cn_p, cn_r, cl_da, cl_dr, cn_da, cn_dr] = coefficients.lateral;
        let v2 = 2.0 * fc.data.airspeed_mps;
        let (b, c) = (self.b_ref_m, self.c_ref_m);
        let p_hat = omega_body_radps[0] * b / v2;
        let q_hat = omega_body_radps[1] * c / v2;
        let r_hat = omega_body_radps[2] * b / v2;
        let qs = fc.data.qbar_pa * self.s_ref_m2;
        let (qsb, qsc) = (qs * b, qs * c);
        let m0 = Vector3::new(
            qsb * (cl_b * fc.data.beta_rad + cl_p * p_hat + cl_r * r_hat),
            qsc * (cm + cm_q * q_hat) + self.z_thrust_m * fc.data.thrust_n,
            qsb * (cn_b * fc.data.beta_rad + cn_p * p_hat + cn_r * r_hat),
        );
        let eff = ControlEffectiveness {
            l_aileron_nmprad: qsb * cl_da,
            l_rudder_nmprad: qsb * cl_dr,
            m_elevator_nmprad: qsc * cm_de,
            n_aileron_nmprad: qsb * cn_da,
            n_rudder_nmprad: qsb * cn_dr,
        };
        (m0, eff)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ulp of agreement with libm the near-reference sines and cosines keep
    /// (libm itself is within about one).
    const NEAR_MAX_ULP: f64 = 4.0;

    /// Along a moving angle (small steps, jumps, sign changes, a held
    /// stretch) every sine and cosine is libm's to a few ulp.
    #[test]
    fn near_sines_and_cosines_are_libms_to_a_few_ulp() {
        let mut near = SinCosNear::default();
        let mut angles: Vec<f64> = (0..20_000).map(|k| 0.4 * (k as f64 * 3e-4).sin()).collect();
        angles.extend([0.3, 0.3, 0.3, -0.0, 0.0, 1.2, -1.2, -1.2, 2.9, 0.3, 1e-9]);
        angles.extend((0..2_000).map(|k| -0.2 + k as f64 * 1e-4));
        for a in angles {
            let got = near.of(a);
            let want = SinCos::of(a);
            for (g, w) in [(got.sin, want.sin), (got.cos, want.cos)] {
                let ulp = (w.abs().max(f64::MIN_POSITIVE)).next_up() - w.abs();
                assert!(
                    (g - w).abs() <= NEAR_MAX_ULP * ulp,
                    "at {a}: {g} vs libm {w}"
                );
            }
        }
    }
}
