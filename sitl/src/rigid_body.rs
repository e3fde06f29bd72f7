//! 6-DOF rigid-body equations (flat earth, full inertia tensor with Ixz) and the
//! forces acting on the GAM airframe: gravity, aerodynamics, thrust along body x.
//!
//! Body axes about the c.g.:
//!   v̇ = F/m − ω × v + Rᵀ g,   ω̇ = I⁻¹ (M − ω × I ω),   q̇ = ½ q ⊗ (0, ω),   ṗ_ned = R v.
//! The α̇ and β̇ aerodynamic terms make the force depend on the velocity derivative; the
//! dependence is linear, so it is solved in closed form instead of being neglected
//! (the short-period root depends on C_mα̇, gam_m05.toml [trim.short_period]).

use crate::aero::{body_force_coefficients_sin_cos, AeroInput, RowInterval};
use crate::airframe::Airframe;
use crate::atmosphere::{density_gradient_kgm4, isa, isa_near, PressureRatioRef};
use crate::state::EffectorPositions;
use crate::trig::AngleRef;
use nalgebra::{Matrix3, Quaternion, Vector3};

/// Below this airspeed the aerodynamic model (which divides by V) is switched off.
const MIN_AERO_AIRSPEED_MPS: f64 = 1.0;

/// Which forces act — the verification tests switch aerodynamics and thrust off to check
/// the rigid body's conservation laws. All on in normal use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhysicsSwitches {
    pub aerodynamics: bool,
    pub thrust: bool,
    pub gravity: bool,
}

impl Default for PhysicsSwitches {
    fn default() -> Self {
        PhysicsSwitches {
            aerodynamics: true,
            thrust: true,
            gravity: true,
        }
    }
}

/// The integrated rigid-body state (quaternion kept raw inside RK4, normalised after).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    pub position_ned_m: Vector3<f64>,
    pub velocity_body_mps: Vector3<f64>,
    pub attitude: Quaternion<f64>,
    pub omega_body_radps: Vector3<f64>,
}

/// Time derivative of a [`BodyState`], plus the by-products sensors and tests use.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyDerivative {
    pub position_ned_mps: Vector3<f64>,
    pub velocity_body_mps2: Vector3<f64>,
    pub attitude_per_s: Quaternion<f64>,
    pub omega_body_radps2: Vector3<f64>,
    pub alphadot_radps: f64,
    pub betadot_radps: f64,
    /// Air data of the state (V_T, α = atan2(w, u), β = asin(v / V_T), air-relative),
    /// by-products the air-data sensors read instead of recomputing them.
    pub airspeed_mps: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    /// The air-relative velocity (u, v, w) in body axes they come from.
    pub air_velocity_body_mps: Vector3<f64>,
    /// Non-gravitational acceleration (what an accelerometer at the c.g. reads).
    pub specific_force_body_mps2: Vector3<f64>,
}

impl BodyState {
    #[inline]
    fn plus(&self, d: &BodyDerivative, h: f64) -> BodyState {
        BodyState {
            position_ned_m: self.position_ned_m + d.position_ned_mps * h,
            velocity_body_mps: self.velocity_body_mps + d.velocity_body_mps2 * h,
            attitude: self.attitude + d.attitude_per_s * h,
            omega_body_radps: self.omega_body_radps + d.omega_body_radps2 * h,
        }
    }
}

/// The weighted sum of RK4's stage derivatives, k1 + 2 k2 + 2 k3 + k4, as it accumulates:
/// position, velocity, attitude (w, i, j, k) and body rates, component by component.
#[derive(Debug, Clone, Copy)]
struct Increment([f64; 13]);

impl Increment {
    #[inline(always)]
    fn components(d: &BodyDerivative) -> [f64; 13] {
        let (p, v, q, w) = (
            &d.position_ned_mps,
            &d.velocity_body_mps2,
            &d.attitude_per_s,
            &d.omega_body_radps2,
        );
        [
            p.x, p.y, p.z, v.x, v.y, v.z, q.w, q.i, q.j, q.k, w.x, w.y, w.z,
        ]
    }

    #[inline(always)]
    fn of(d: &BodyDerivative) -> Increment {
        Increment(Increment::components(d))
    }

    /// + 2 d (as `2.0 * d` and `d * 2.0` in the written-out sum: the same product).
    #[inline(always)]
    fn add_twice(&mut self, d: &BodyDerivative) {
        for (a, c) in self.0.iter_mut().zip(Increment::components(d)) {
            *a += 2.0 * c;
        }
    }

    #[inline(always)]
    fn add(&mut self, d: &BodyDerivative) {
        for (a, c) in self.0.iter_mut().zip(Increment::components(d)) {
            *a += c;
        }
    }

    /// The state `s` advanced by the sum times `h`.
    #[inline(always)]
    fn step_from(&self, s: &BodyState, h: f64) -> BodyState {
        let c = &self.0;
        let (p, v, q, w) = (
            &s.position_ned_m,
            &s.velocity_body_mps,
            &s.attitude,
            &s.omega_body_radps,
        );
        BodyState {
            position_ned_m: Vector3::new(p.x + c[0] * h, p.y + c[1] * h, p.z + c[2] * h),
            velocity_body_mps: Vector3::new(v.x + c[3] * h, v.y + c[4] * h, v.z + c[5] * h),
            attitude: Quaternion::new(
                q.w + c[6] * h,
                q.i + c[7] * h,
                q.j + c[8] * h,
                q.k + c[9] * h,
            )
            .normalize(),
            omega_body_radps: Vector3::new(w.x + c[10] * h, w.y + c[11] * h, w.z + c[12] * h),
        }
    }
}

/// Air density near one altitude, ρ(h) ≈ ρ0 + (dρ/dh)(h − h0): exact at h0 and
/// second-order accurate over the ~0.2 m an aircraft climbs in one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalDensity {
    pub altitude_m: f64,
    pub density_kgm3: f64,
    pub gradient_kgm4: f64,
}

impl LocalDensity {
    /// The ISA around `altitude_m`.
    pub fn isa_at(altitude_m: f64) -> LocalDensity {
        let a = isa(altitude_m);
        LocalDensity {
            altitude_m,
            density_kgm3: a.density_kgm3,
            gradient_kgm4: density_gradient_kgm4(&a, altitude_m),
        }
    }

    /// [`LocalDensity::isa_at`] with the ISA's power evaluated near `r` (see
    /// [`PressureRatioRef`]; equal to round-off).
    pub(crate) fn isa_near(altitude_m: f64, r: &mut PressureRatioRef) -> LocalDensity {
        let a = isa_near(altitude_m, r);
        LocalDensity {
            altitude_m,
            density_kgm3: a.density_kgm3,
            gradient_kgm4: density_gradient_kgm4(&a, altitude_m),
        }
    }

    #[inline]
    pub fn density_kgm3(&self, altitude_m: f64) -> f64 {
        self.density_kgm3 + self.gradient_kgm4 * (altitude_m - self.altitude_m)
    }
}

/// References near which α and β are evaluated (see [`crate::trig`]): the plant keeps
/// them at the current state, so that each RK4 stage and each step's new state get α and
/// β from a short series instead of libm's atan2 and asin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FlowAngleRefs {
    /// Direction (u, w), angle α.
    alpha: AngleRef,
    /// Direction (√(u² + w²), v), angle β.
    beta: AngleRef,
    /// The aerodynamic rows' interval of α.
    rows: RowInterval,
}

impl FlowAngleRefs {
    /// References at the air-relative velocity `v_air`, on `af`'s tables.
    pub(crate) fn new(af: &Airframe, v_air: &Vector3<f64>) -> FlowAngleRefs {
        let (u, v, w) = (v_air.x, v_air.y, v_air.z);
        let uw = (u * u + w * w).sqrt();
        let alpha = AngleRef::new(w, u);
        FlowAngleRefs {
            alpha,
            beta: AngleRef::with_angle(v, uw, exact_beta(v, v_air.norm())),
            rows: af.aero.packed.row_interval(w.atan2(u)),
        }
    }

    /// Moves a reference to the derivative's state once that state has drifted half way to
    /// the end of the reference's reach (a new libm evaluation, not the derivative's value,
    /// so that no error is carried from one reference to the next).
    /// The rows' interval follows α whenever α leaves it.
    pub(crate) fn follow(&mut self, af: &Airframe, d: &BodyDerivative) {
        af.aero.packed.follow_rows(&mut self.rows, d.alpha_rad);
        let a = &d.air_velocity_body_mps;
        let (u, v, w) = (a.x, a.y, a.z);
        self.alpha.near_updating(w, u, || w.atan2(u));
        self.beta
            .near_updating(v, (u * u + w * w).sqrt(), || exact_beta(v, d.airspeed_mps));
    }
}

/// β = asin(v / V_T) (0 at rest).
#[inline]
fn exact_beta(v: f64, vt: f64) -> f64 {
    if vt > 0.0 {
        (v / vt).clamp(-1.0, 1.0).asin()
    } else {
        0.0
    }
}

/// What drives the rigid body during one RK4 stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceInputs {
    pub effectors: EffectorPositions,
    pub thrust_n: f64,
    pub wind_ned_mps: Vector3<f64>,
    pub air: LocalDensity,
}

/// Constants of the rigid body precomputed from the airframe.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBody {
    pub inertia_kgm2: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    mass_kg: f64,
    g_mps2: f64,
    /// c.g. relative to the ARP (body axes).
    cg_from_arp_m: Vector3<f64>,
    /// Thrust-line z relative to the c.g.
    thrust_z_from_cg_m: f64,
    pub switches: PhysicsSwitches,
}

impl RigidBody {
    pub fn new(af: &Airframe) -> RigidBody {
        let m = &af.mass;
        let inertia = m.inertia_tensor_kgm2();
        // Validated positive definite by the airframe loader, so the inverse exists.
        let inertia_inv = inertia.try_inverse().unwrap_or_else(Matrix3::zeros);
        RigidBody {
            inertia_kgm2: inertia,
            inertia_inv,
            mass_kg: m.mass_kg,
            g_mps2: m.g_mps2,
            cg_from_arp_m: Vector3::new(af.geometry.x_cg_m, 0.0, af.geometry.z_cg_m),
            thrust_z_from_cg_m: af.engine.thrust_line_z_m - af.geometry.z_cg_m,
            switches: PhysicsSwitches::default(),
        }
    }

    /// The state derivative (6-DOF equations above).
    pub fn derivative(&self, af: &Airframe, s: &BodyState, inp: &ForceInputs) -> BodyDerivative {
        self.evaluate(af, s, inp, None)
    }

    /// [`RigidBody::derivative`] with α and β evaluated near `refs` (equal to round-off).
    /// Inlined into the plant's refresh, which stores the result where it is kept.
    #[inline(always)]
    pub(crate) fn derivative_near(
        &self,
        af: &Airframe,
        s: &BodyState,
        inp: &ForceInputs,
        refs: &FlowAngleRefs,
    ) -> BodyDerivative {
        self.evaluate(af, s, inp, Some(refs))
    }

    /// The equations above in scalars. The α̇/β̇ solve uses the closed forms of the
    /// products its vectors reduce to: with ∂α/∂v_air = (−w, 0, u)/(u² + w²),
    /// ∂β/∂v_air = (−u v, u² + w², −w v)/(V² √(u² + w²)) and the accelerations per unit
    /// α̇ and β̇ along (sin α, 0, −cos α) and e_y, ∂α/∂v_air · (sin α, 0, −cos α) =
    /// −1/√(u² + w²), ∂β/∂v_air · (sin α, 0, −cos α) = 0 and ∂β/∂v_air · e_y = √(u² + w²)/V².
    #[inline(always)]
    fn evaluate(
        &self,
        af: &Airframe,
        s: &BodyState,
        inp: &ForceInputs,
        refs: Option<&FlowAngleRefs>,
    ) -> BodyDerivative {
        // Rotation body → NED from the (unit) quaternion, as nalgebra's `to_rotation_matrix`.
        let (qw, qx, qy, qz) = (s.attitude.w, s.attitude.i, s.attitude.j, s.attitude.k);
        let rotation = || {
            let (ww, xx, yy, zz) = (qw * qw, qx * qx, qy * qy, qz * qz);
            let (xy, wz, wy) = (2.0 * qx * qy, 2.0 * qw * qz, 2.0 * qw * qy);
            let (xz, yz, wx) = (2.0 * qx * qz, 2.0 * qy * qz, 2.0 * qw * qx);
            Matrix3::new(
                ww + xx - yy - zz,
                xy - wz,
                wy + xz,
                wz + xy,
                ww - xx + yy - zz,
                yz - wx,
                xz - wy,
                wx + yz,
                ww - xx - yy + zz,
            )
        };
        let (ug, vg, wg) = (
            s.velocity_body_mps.x,
            s.velocity_body_mps.y,
            s.velocity_body_mps.z,
        );
        let (p, q, rr) = (
            s.omega_body_radps.x,
            s.omega_body_radps.y,
            s.omega_body_radps.z,
        );
        let m = self.mass_kg;

        // Rᵀ w, none in still air (where it is a zero vector: the air-relative velocity is
        // the inertial one).
        let wn = &inp.wind_ned_mps;
        let wind_body = (*wn != Vector3::zeros()).then(|| rotation().tr_mul(wn));
        let (u, v, w) = match wind_body {
            Some(wb) => (ug - wb.x, vg - wb.y, wg - wb.z),
            None => (ug, vg, wg),
        };
        let uw2 = u * u + w * w;
        let uw = uw2.sqrt();
        let vt2 = uw2 + v * v;
        let vt = vt2.sqrt();
        let (alpha, beta) = match refs {
            Some(r) => (
                r.alpha.near(w, u).unwrap_or_else(|| w.atan2(u)),
                if vt > 0.0 {
                    r.beta.near(v, uw).unwrap_or_else(|| exact_beta(v, vt))
                } else {
                    0.0
                },
            ),
            None => (w.atan2(u), exact_beta(v, vt)),
        };
        let aero_on = self.switches.aerodynamics && vt > MIN_AERO_AIRSPEED_MPS;
        let g = &af.geometry;
        let half_b_over_v = g.b_ref_m / (2.0 * vt);
        let half_c_over_v = g.c_ref_m / (2.0 * vt);
        // The coefficients first, while little else is live.
        // (An `if`, not a closure: the evaluation must stay in one piece.)
        let coefficients = if aero_on {
            let e = &inp.effectors;
            let input = AeroInput {
                alpha_rad: alpha,
                beta_rad: beta,
                p_hat: p * half_b_over_v,
                q_hat: q * half_c_over_v,
                r_hat: rr * half_b_over_v,
                alphadot_hat: 0.0,
                betadot_hat: 0.0,
                elevator_rad: e.elevator_rad,
                aileron_rad: e.aileron_rad,
                rudder_rad: e.rudder_rad,
            };
            let tables = &af.aero.packed;
            Some(match refs {
                Some(r) => tables.quasi_steady_near(&r.rows, &input),
                None => tables.quasi_steady(&input),
            })
        } else {
            None
        };

        let r = rotation();
        // Ṗ_ned = R v, done with R at once.
        let position_ned_mps = r * s.velocity_body_mps;
        // Gravity and the transport term, Rᵀ (0, 0, g) − ω × v.
        let (gx, gy, gz) = if self.switches.gravity {
            let g = self.g_mps2;
            (r[(2, 0)] * g, r[(2, 1)] * g, r[(2, 2)] * g)
        } else {
            (0.0, 0.0, 0.0)
        };
        let kin_x = gx - (q * wg - rr * vg);
        let kin_y = gy - (rr * ug - p * wg);
        let kin_z = gz - (p * vg - q * ug);
        // Non-gravitational acceleration (the accelerometer's) and moment, term by term.
        let (thrust_x, thrust_my) = if self.switches.thrust {
            (inp.thrust_n / m, self.thrust_z_from_cg_m * inp.thrust_n)
        } else {
            (0.0, 0.0)
        };
        // Without aerodynamics: thrust alone. With them, the sums start from the first term
        // that acts (the side force and roll and yaw moments have no thrust part).
        let (mut sfx, mut sfy, mut sfz) = (thrust_x, 0.0, 0.0);
        let (mut mx, mut my, mut mz) = (0.0, thrust_my, 0.0);
        let mut alphadot = 0.0;
        let mut betadot = 0.0;
        if let Some((c, uns)) = coefficients {
            // sin α and cos α straight from the velocity.
            let (sa, ca) = (w / uw, u / uw);
            let rho = inp.air.density_kgm3(-s.position_ned_m.z);
            let qbar_s = 0.5 * rho * vt2 * g.s_ref_m2;
            let qbar_s_over_m = qbar_s / m;
            let (cx, cz) = body_force_coefficients_sin_cos(c.cl, c.cd, sa, ca);
            // Quasi-steady aerodynamic acceleration.
            let (ax, ay, az) = (cx * qbar_s_over_m, c.cy * qbar_s_over_m, cz * qbar_s_over_m);

            // Accelerations per unit α̇, along (sin α, 0, −cos α), and per unit β̇, along e_y.
            let k_ad = qbar_s_over_m * half_c_over_v * uns.cl_alphadot;
            let k_bd = qbar_s_over_m * half_b_over_v * uns.cy_betadot;
            // Air-relative acceleration without the α̇, β̇ terms (constant NED wind seen
            // from rotating axes: + ω × w_body).
            let (mut b0x, mut b0y, mut b0z) = (kin_x + thrust_x + ax, kin_y + ay, kin_z + az);
            if let Some(wb) = wind_body {
                b0x += q * wb.z - rr * wb.y;
                b0y += rr * wb.x - p * wb.z;
                b0z += p * wb.y - q * wb.x;
            }
            alphadot = (u * b0z - w * b0x) / (uw * (uw + k_ad));
            betadot = (uw2 * b0y - v * (u * b0x + w * b0z)) / (uw * (vt2 - uw * k_bd));
            // Aerodynamic acceleration, α̇ and β̇ terms included.
            let fx = ax + sa * k_ad * alphadot;
            let fy = ay + k_bd * betadot;
            let fz = az - ca * k_ad * alphadot;
            sfx += fx;
            sfy = fy;
            sfz = fz;

            let ad_hat = alphadot * half_c_over_v;
            let bd_hat = betadot * half_b_over_v;
            // Moments about the ARP, moved to the c.g.: M_cg = M_arp + (r_arp − r_cg) × F,
            // with r_cg − r_arp = (x_cg, 0, z_cg) and F = m (fx, fy, fz).
            let (x_cg, z_cg) = (self.cg_from_arp_m.x, self.cg_from_arp_m.z);
            mx = g.b_ref_m * (c.cl_roll + uns.cl_roll_betadot * bd_hat) * qbar_s + z_cg * fy * m;
            my += g.c_ref_m * (c.cm + uns.cm_alphadot * ad_hat) * qbar_s
                - (z_cg * fx - x_cg * fz) * m;
            mz = g.b_ref_m * (c.cn + uns.cn_betadot * bd_hat) * qbar_s - x_cg * fy * m;
        }

        // I ω and I⁻¹ M with the tensor's zeros skipped: I = [[Ixx, 0, −Ixz], [0, Iyy, 0],
        // [−Ixz, 0, Izz]] and its inverse has the same pattern.
        let (i, ii) = (&self.inertia_kgm2, &self.inertia_inv);
        let (hx, hy, hz) = (
            i[(0, 0)] * p + i[(0, 2)] * rr,
            i[(1, 1)] * q,
            i[(2, 0)] * p + i[(2, 2)] * rr,
        );
        let (nx, ny, nz) = (
            mx - (q * hz - rr * hy),
            my - (rr * hx - p * hz),
            mz - (p * hy - q * hx),
        );
        // ½ q ⊗ (0, ω), the product written out without the zero real part.
        let (hp, hq, hr) = (0.5 * p, 0.5 * q, 0.5 * rr);
        BodyDerivative {
            position_ned_mps,
            velocity_body_mps2: Vector3::new(kin_x + sfx, kin_y + sfy, kin_z + sfz),
            attitude_per_s: Quaternion::new(
                -qx * hp - qy * hq - qz * hr,
                qw * hp + qy * hr - qz * hq,
                qw * hq - qx * hr + qz * hp,
                qw * hr + qx * hq - qy * hp,
            ),
            omega_body_radps2: Vector3::new(
                ii[(0, 0)] * nx + ii[(0, 2)] * nz,
                ii[(1, 1)] * ny,
                ii[(2, 0)] * nx + ii[(2, 2)] * nz,
            ),
            alphadot_radps: alphadot,
            betadot_radps: betadot,
            airspeed_mps: vt,
            alpha_rad: alpha,
            beta_rad: beta,
            air_velocity_body_mps: Vector3::new(u, v, w),
            specific_force_body_mps2: Vector3::new(sfx, sfy, sfz),
        }
    }

    /// One classical RK4 step of `dt_s`; `inputs` are the forcing at t, t + dt/2, t + dt.
    /// The quaternion is renormalised after the step.
    pub fn rk4_step(
        &self,
        af: &Airframe,
        s: &BodyState,
        inputs: &[ForceInputs; 3],
        dt_s: f64,
    ) -> BodyState {
        let k1 = self.derivative(af, s, &inputs[0]);
        self.rk4_step_from(af, s, &k1, inputs, dt_s)
    }

    /// [`RigidBody::rk4_step`] with the first stage `k1 = derivative(s, inputs[0])` already
    /// known: the plant evaluates it at the end of the previous step (where the sensors
    /// need it for the accelerometer), so each step costs three new evaluations, not four.
    pub fn rk4_step_from(
        &self,
        af: &Airframe,
        s: &BodyState,
        k1: &BodyDerivative,
        inputs: &[ForceInputs; 3],
        dt_s: f64,
    ) -> BodyState {
        self.rk4_stages(af, s, k1, &inputs[1], &inputs[2], dt_s, None)
    }

    /// [`RigidBody::rk4_step_from`] with each stage's α and β evaluated near `refs`, given
    /// the forcing at t + dt/2 and t + dt only (the first stage is `k1`).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn rk4_step_from_near(
        &self,
        af: &Airframe,
        s: &BodyState,
        k1: &BodyDerivative,
        mid: &ForceInputs,
        end: &ForceInputs,
        dt_s: f64,
        refs: &FlowAngleRefs,
    ) -> BodyState {
        self.rk4_stages(af, s, k1, mid, end, dt_s, Some(refs))
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn rk4_stages(
        &self,
        af: &Airframe,
        s: &BodyState,
        k1: &BodyDerivative,
        mid: &ForceInputs,
        end: &ForceInputs,
        dt_s: f64,
        refs: Option<&FlowAngleRefs>,
    ) -> BodyState {
        // k1 + 2 k2 + 2 k3 + k4, summed as each stage is known (the same additions in the
        // same order as the sum written out): only the running sum stays live across the
        // next stage's evaluation, not every stage's derivative.
        let mut sum = Increment::of(k1);
        let k2 = self.evaluate(af, &s.plus(k1, 0.5 * dt_s), mid, refs);
        sum.add_twice(&k2);
        let k3 = self.evaluate(af, &s.plus(&k2, 0.5 * dt_s), mid, refs);
        sum.add_twice(&k3);
        let k4 = self.evaluate(af, &s.plus(&k3, dt_s), end, refs);
        sum.add(&k4);
        sum.step_from(s, dt_s / 6.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The RK4 step with its stage sum accumulated as the stages come is the step with the
    /// sum written out, k1 + 2 k2 + 2 k3 + k4, to the bit (the same additions in the same
    /// order), in calm air and in wind, symmetric and with lateral motion.
    #[test]
    fn rk4_with_an_accumulated_sum_is_the_written_out_step() {
        let af = Airframe::builtin("gam").expect("builtin gam");
        let body = RigidBody::new(&af);
        let q = Quaternion::new(0.99, 0.05, 0.1, -0.02);
        let state = |lateral: f64| BodyState {
            position_ned_m: Vector3::new(10.0, -3.0, -1000.0),
            velocity_body_mps: Vector3::new(165.0, 4.0 * lateral, 8.0),
            attitude: if lateral == 0.0 {
                Quaternion::new(0.9995, 0.0, 0.03, 0.0).normalize()
            } else {
                q.normalize()
            },
            omega_body_radps: Vector3::new(0.3 * lateral, 0.05, -0.1 * lateral),
        };
        let forcing = |k: f64, lateral: f64, wind: Vector3<f64>| ForceInputs {
            effectors: EffectorPositions {
                elevator_rad: -0.01 + 0.001 * k,
                aileron_rad: 0.02 * lateral,
                rudder_rad: -0.01 * lateral,
            },
            thrust_n: 10_000.0 + 50.0 * k,
            wind_ned_mps: wind,
            air: LocalDensity::isa_at(1000.0),
        };
        let dt = 1e-3;
        for lateral in [0.0, 1.0] {
            for wind in [Vector3::zeros(), Vector3::new(3.0, -2.0, 0.5)] {
                let s = state(lateral);
                let inputs = [0.0, 0.5, 1.0].map(|k| forcing(k, lateral, wind));
                let stepped = body.rk4_step(&af, &s, &inputs, dt);
                // The written-out form.
                let k1 = body.derivative(&af, &s, &inputs[0]);
                let k2 = body.derivative(&af, &s.plus(&k1, 0.5 * dt), &inputs[1]);
                let k3 = body.derivative(&af, &s.plus(&k2, 0.5 * dt), &inputs[1]);
                let k4 = body.derivative(&af, &s.plus(&k3, dt), &inputs[2]);
                let sixth = dt / 6.0;
                let attitude = s.attitude
                    + (k1.attitude_per_s
                        + k2.attitude_per_s * 2.0
                        + k3.attitude_per_s * 2.0
                        + k4.attitude_per_s)
                        * sixth;
                let sum = |a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>, d: Vector3<f64>| {
                    (a + 2.0 * b + 2.0 * c + d) * sixth
                };
                let plain = BodyState {
                    position_ned_m: s.position_ned_m
                        + sum(
                            k1.position_ned_mps,
                            k2.position_ned_mps,
                            k3.position_ned_mps,
                            k4.position_ned_mps,
                        ),
                    velocity_body_mps: s.velocity_body_mps
                        + sum(
                            k1.velocity_body_mps2,
                            k2.velocity_body_mps2,
                            k3.velocity_body_mps2,
                            k4.velocity_body_mps2,
                        ),
                    attitude: attitude.normalize(),
                    omega_body_radps: s.omega_body_radps
                        + sum(
                            k1.omega_body_radps2,
                            k2.omega_body_radps2,
                            k3.omega_body_radps2,
                            k4.omega_body_radps2,
                        ),
                };
                let bits = |b: &BodyState| {
                    let mut v: Vec<u64> = Vec::new();
                    v.extend(b.position_ned_m.iter().map(|x| x.to_bits()));
                    v.extend(b.velocity_body_mps.iter().map(|x| x.to_bits()));
                    v.extend(b.attitude.coords.iter().map(|x| x.to_bits()));
                    v.extend(b.omega_body_radps.iter().map(|x| x.to_bits()));
                    v
                };
                assert_eq!(
                    bits(&stepped),
                    bits(&plain),
                    "lateral {lateral}, wind {wind:?}"
                );
                assert_ne!(stepped, s);
            }
        }
    }
}
