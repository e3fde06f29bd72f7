//! The controller's own model of the airframe (DESIGN.md §2): f_α and f_β
//! with their slopes for the backstepping law, the aerodynamic moment model
//! the allocator inverts, and the drag and engine data its trim needs.
//!
//! It is built from an airframe file but is a separate object, so a study of
//! model mismatch scales it ([`ModelScales`], the MDL_* parameters) without
//! touching the plant. Its tables sit on the shared [`Grid`], node by node:
//! each grid is located once per evaluation, then every table is blended
//! between the two nodes around α with the one [`lerp`] /
//! [`hermite_between`].

use backstep_airframe::{hermite_between, lerp, trig, Grid, GridPoint};
use nalgebra::{Matrix3, Vector3};

use crate::actuator::ActuatorDynamics;
use crate::allocation::ControlEffectiveness;

/// Multipliers on the model for mismatch studies (1 = the airframe file).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelScales {
    pub mass: f64,
    pub lift: f64,
    pub side_force: f64,
    pub inertia: f64,
    pub control: f64,
    /// added to C_m(α) (a CG shift seen as a pitching-moment offset)
    pub cm_offset: f64,
}

impl Default for ModelScales {
    fn default() -> Self {
        Self {
            mass: 1.0,
            lift: 1.0,
            side_force: 1.0,
            inertia: 1.0,
            control: 1.0,
            cm_offset: 0.0,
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

/// The engine as the autothrottle's thrust estimate and the trim see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineModel {
    pub max_thrust_n: f64,
    /// first-order thrust lag
    pub tau_s: f64,
}

/// Longitudinal tables versus α (rad) on one grid, per rad where a
/// derivative. C_L and C_m are cubic Hermite through their node slopes
/// (C¹, so f'(α) is continuous); the others are linear.
#[derive(Debug, Clone, PartialEq)]
pub struct LongitudinalModel {
    pub grid: Grid,
    /// every table's value at each grid node, node by node
    pub nodes: Vec<LongitudinalNode>,
}

/// The longitudinal tables at one grid node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LongitudinalNode {
    pub cl: f64,
    pub cl_alpha_per_rad: f64,
    pub cd: f64,
    pub cm: f64,
    pub cm_alpha_per_rad: f64,
    pub cm_q: f64,
    pub cm_de_per_rad: f64,
    /// elevator lift and drag (the trim's)
    pub cl_de_per_rad: f64,
    pub cd_de_per_rad: f64,
}

/// Lateral tables versus α (rad) on one grid, linear.
#[derive(Debug, Clone, PartialEq)]
pub struct LateralModel {
    pub grid: Grid,
    /// every table's value at each grid node, node by node
    pub nodes: Vec<LateralNode>,
}

/// The lateral tables at one grid node (or interpolated at one α).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LateralNode {
    /// ∂C_Y/∂β; C_Y(β) = C_Yβ(α) β
    pub cy_beta_per_rad: f64,
    pub cl_beta_per_rad: f64,
    pub cl_p: f64,
    pub cl_r: f64,
    pub cn_beta_per_rad: f64,
    pub cn_p: f64,
    pub cn_r: f64,
    pub cl_da_per_rad: f64,
    pub cl_dr_per_rad: f64,
    pub cn_da_per_rad: f64,
    pub cn_dr_per_rad: f64,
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
        let (sin, cos) = trig::sin_cos(angle_rad);
        Self { sin, cos }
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
        Self {
            alpha: SinCos::of(data.alpha_rad),
            beta: SinCos::of(data.beta_rad),
            roll: SinCos::of(data.roll_rad),
            pitch: SinCos::of(data.pitch_rad),
            data,
        }
    }
}

/// Every α-dependent coefficient of the model at one α, evaluated once per
/// step and shared by f_α, f_β, the moment model and the trim.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AeroCoefficients {
    pub cl: f64,
    pub cl_alpha_per_rad: f64,
    pub cd: f64,
    pub cm: f64,
    pub cm_q: f64,
    pub cm_de_per_rad: f64,
    pub cl_de_per_rad: f64,
    pub cd_de_per_rad: f64,
    /// the lateral tables at this α
    pub lateral: LateralNode,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ControllerModel {
    pub name: String,
    pub mass_kg: f64,
    pub s_ref_m2: f64,
    pub b_ref_m: f64,
    pub c_ref_m: f64,
    /// [[Ixx, 0, −Ixz], [0, Iyy, 0], [−Ixz, 0, Izz]]
    pub inertia_kgm2: Matrix3<f64>,
    /// Thrust-line offset below the c.g. (body z, m): pitching moment z·T.
    pub z_thrust_m: f64,
    pub g_mps2: f64,
    pub engine: EngineModel,
    pub longitudinal: LongitudinalModel,
    pub lateral: LateralModel,
    /// elevator, aileron, rudder
    pub surfaces: [SurfaceLimits; 3],
    /// their actuators (none where u reaches the plant directly: the ideal
    /// model)
    pub actuators: Option<[ActuatorDynamics; 3]>,
}

/// Where the C¹ Hermite curves of one grid are evaluated: the located
/// point, the width of its interval and how far beyond the grid's ends the
/// angle lies (zero on the grid), each found once for all the curves.
#[derive(Debug, Clone, Copy)]
struct HermiteAt {
    at: GridPoint,
    width: f64,
    beyond: f64,
}

impl HermiteAt {
    #[inline]
    fn new(grid: &Grid, at: GridPoint, x: f64) -> Self {
        Self {
            at,
            width: grid.spacing(at.index),
            beyond: x - x.clamp(grid.first(), grid.last()),
        }
    }

    /// The curve through the node values `y` with node slopes `m` (value,
    /// slope), continued beyond the grid along its end tangent.
    #[inline]
    fn tangent(&self, y: [f64; 2], m: [f64; 2]) -> (f64, f64) {
        let (v, s) = hermite_between(y, m, self.at.fraction, self.width);
        (v + s * self.beyond, s)
    }
}

impl ControllerModel {
    /// The model with mismatch scales applied.
    pub fn scaled(&self, k: &ModelScales) -> Self {
        let mut m = self.clone();
        m.mass_kg *= k.mass;
        m.inertia_kgm2 *= k.inertia;
        for n in &mut m.longitudinal.nodes {
            n.cl *= k.lift;
            n.cl_alpha_per_rad *= k.lift;
            n.cm_de_per_rad *= k.control;
            n.cm += k.cm_offset;
        }
        for n in &mut m.lateral.nodes {
            n.cy_beta_per_rad *= k.side_force;
            n.cl_da_per_rad *= k.control;
            n.cl_dr_per_rad *= k.control;
            n.cn_da_per_rad *= k.control;
            n.cn_dr_per_rad *= k.control;
        }
        m
    }

    /// Every table at `alpha_rad`: each grid located once, linear tables
    /// held at the grid's ends, C_L and C_m continued along their end
    /// tangents (so f_α keeps a slope beyond the data).
    #[inline]
    pub fn coefficients(&self, alpha_rad: f64) -> AeroCoefficients {
        let lon = &self.longitudinal;
        let lat = &self.lateral;
        let a = lon.grid.locate(alpha_rad);
        let b = lat.grid.locate(alpha_rad);
        let curves = HermiteAt::new(&lon.grid, a, alpha_rad);
        let (l0, l1) = (&lon.nodes[a.index], &lon.nodes[a.index + 1]);
        let (r0, r1) = (&lat.nodes[b.index], &lat.nodes[b.index + 1]);
        let lon_at = |f: fn(&LongitudinalNode) -> f64| lerp(f(l0), f(l1), a.fraction);
        let lat_at = |f: fn(&LateralNode) -> f64| lerp(f(r0), f(r1), b.fraction);
        let (cl, cl_alpha_per_rad) =
            curves.tangent([l0.cl, l1.cl], [l0.cl_alpha_per_rad, l1.cl_alpha_per_rad]);
        let (cm, _) = curves.tangent([l0.cm, l1.cm], [l0.cm_alpha_per_rad, l1.cm_alpha_per_rad]);
        AeroCoefficients {
            cl,
            cl_alpha_per_rad,
            cd: lon_at(|n| n.cd),
            cm,
            cm_q: lon_at(|n| n.cm_q),
            cm_de_per_rad: lon_at(|n| n.cm_de_per_rad),
            cl_de_per_rad: lon_at(|n| n.cl_de_per_rad),
            cd_de_per_rad: lon_at(|n| n.cd_de_per_rad),
            lateral: LateralNode {
                cy_beta_per_rad: lat_at(|n| n.cy_beta_per_rad),
                cl_beta_per_rad: lat_at(|n| n.cl_beta_per_rad),
                cl_p: lat_at(|n| n.cl_p),
                cl_r: lat_at(|n| n.cl_r),
                cn_beta_per_rad: lat_at(|n| n.cn_beta_per_rad),
                cn_p: lat_at(|n| n.cn_p),
                cn_r: lat_at(|n| n.cn_r),
                cl_da_per_rad: lat_at(|n| n.cl_da_per_rad),
                cl_dr_per_rad: lat_at(|n| n.cl_dr_per_rad),
                cn_da_per_rad: lat_at(|n| n.cn_da_per_rad),
                cn_dr_per_rad: lat_at(|n| n.cn_dr_per_rad),
            },
        }
    }

    /// f_α = −p_s tan β + (−L(α) − F_T sin α + m g1)/(m V_T cos β) and
    /// ∂f_α/∂α at the condition's α (seed eq. 6 with g1, not the printed g2).
    #[inline]
    pub fn f_alpha(&self, fc: &FlightCondition) -> (f64, f64) {
        let c = self.coefficients(fc.data.alpha_rad);
        self.f_alpha_at(fc, c.cl, c.cl_alpha_per_rad)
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
        self.f_beta_at(
            fc,
            self.coefficients(fc.data.alpha_rad).lateral.cy_beta_per_rad,
        )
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
        c: &AeroCoefficients,
    ) -> (Vector3<f64>, ControlEffectiveness) {
        let v2 = 2.0 * fc.data.airspeed_mps;
        let (b, cbar) = (self.b_ref_m, self.c_ref_m);
        let p_hat = omega_body_radps[0] * b / v2;
        let q_hat = omega_body_radps[1] * cbar / v2;
        let r_hat = omega_body_radps[2] * b / v2;
        let qs = fc.data.qbar_pa * self.s_ref_m2;
        let (qsb, qsc) = (qs * b, qs * cbar);
        let beta = fc.data.beta_rad;
        let lat = &c.lateral;
        let m0 = Vector3::new(
            qsb * (lat.cl_beta_per_rad * beta + lat.cl_p * p_hat + lat.cl_r * r_hat),
            qsc * (c.cm + c.cm_q * q_hat) + self.z_thrust_m * fc.data.thrust_n,
            qsb * (lat.cn_beta_per_rad * beta + lat.cn_p * p_hat + lat.cn_r * r_hat),
        );
        let eff = ControlEffectiveness {
            l_aileron_nmprad: qsb * lat.cl_da_per_rad,
            l_rudder_nmprad: qsb * lat.cl_dr_per_rad,
            m_elevator_nmprad: qsc * c.cm_de_per_rad,
            n_aileron_nmprad: qsb * lat.cn_da_per_rad,
            n_rudder_nmprad: qsb * lat.cn_dr_per_rad,
        };
        (m0, eff)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gam() -> ControllerModel {
        let af = backstep_airframe::Airframe::builtin("gam").expect("gam");
        ControllerModel::from_airframe(&af).expect("model")
    }

    /// Inside the grid the model's C_L is the airframe's own curve; beyond
    /// it C_L continues along the end tangent with the end slope.
    #[test]
    fn lift_follows_the_airframe_and_its_end_tangent_beyond() {
        const TOL: f64 = 1e-12;
        let af = backstep_airframe::Airframe::builtin("gam").expect("gam");
        let m = gam();
        let g = &m.longitudinal.grid;
        for k in 0..=100 {
            let a = g.first() + (g.last() - g.first()) * k as f64 / 100.0;
            let (cl, slope) = af.aero.longitudinal.cl_and_slope(a);
            let c = m.coefficients(a);
            assert!((c.cl - cl).abs() < TOL && (c.cl_alpha_per_rad - slope).abs() < 1e-9);
        }
        let end = m.coefficients(g.last());
        let beyond = m.coefficients(g.last() + 0.1);
        assert!((beyond.cl - (end.cl + 0.1 * end.cl_alpha_per_rad)).abs() < TOL);
        assert_eq!(beyond.cl_alpha_per_rad, end.cl_alpha_per_rad);
        // the linear tables are held
        assert_eq!(beyond.cm_q, end.cm_q);
    }

    /// ∂f_α/∂α is the derivative of f_α in α (a central difference, at a
    /// fixed attitude), inside the grid and beyond it.
    #[test]
    fn f_alpha_slope_is_its_derivative() {
        const REL_TOL: f64 = 1e-5;
        let m = gam();
        let at = |alpha_rad: f64| {
            FlightCondition::from(FlightData {
                alpha_rad,
                beta_rad: 0.02,
                ps_radps: 0.1,
                airspeed_mps: 170.0,
                roll_rad: 0.1,
                pitch_rad: 0.05,
                thrust_n: 1.0e4,
                qbar_pa: 0.5 * 1.11 * 170.0 * 170.0,
            })
        };
        let h = 1e-6;
        for a in [0.0, 0.05, 0.2, 0.45, 0.7] {
            let fd = (m.f_alpha(&at(a + h)).0 - m.f_alpha(&at(a - h)).0) / (2.0 * h);
            let (_, df) = m.f_alpha(&at(a));
            assert!(
                (fd - df).abs() < REL_TOL * (1.0 + df.abs()),
                "α {a}: {fd} vs {df}"
            );
        }
    }
}
