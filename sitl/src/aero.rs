//! The aerodynamic build-up: the airframe's coefficient tables (the one list in
//! `backstep_airframe::airframe`, `aero_block!`) evaluated at α, then summed with the
//! flow angles, rates and surface deflections. This is the only place the plant turns
//! tables into coefficients; the controller's model may call [`coefficients`] too.
//!
//! Build-up (all about the ARP, per the airframe file):
//! C_L = C_L(α) + C_Lq q̂ + C_Lα̇ α̇̂ + C_Lδe δe, C_D = C_D(α) + C_Dδe δe + ΔC_D(δa) + ΔC_D(δr),
//! C_m likewise with C_mq, C_mα̇, C_mδe; C_Y, C_l, C_n = β, p̂, r̂, β̇̂, δa, δr derivatives at α.
//! Hats: p̂ = p b/(2V), q̂ = q c/(2V), r̂ = r b/(2V), α̇̂ = α̇ c/(2V), β̇̂ = β̇ b/(2V).

use backstep_airframe::{Airframe, LateralAt, LongitudinalAt};

const RAD_PER_DEG: f64 = std::f64::consts::PI / 180.0;
/// The aileron/rudder drag increments in the file are given at this deflection.
const DRAG_INCREMENT_REF_RAD: f64 = 2.0 * RAD_PER_DEG;

/// Flow angles, non-dimensional rates and surface deflections (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AeroInput {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub p_hat: f64,
    pub q_hat: f64,
    pub r_hat: f64,
    pub alphadot_hat: f64,
    pub betadot_hat: f64,
    pub elevator_rad: f64,
    pub aileron_rad: f64,
    pub rudder_rad: f64,
}

/// Wind-axis lift and drag, body side force (+ right), body moments about the ARP.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AeroCoefficients {
    pub cl: f64,
    pub cd: f64,
    pub cy: f64,
    pub cl_roll: f64,
    pub cm: f64,
    pub cn: f64,
}

/// Every coefficient table of the airframe at one α: each grid located once, every column
/// interpolated at that point (C_L and C_m cubic Hermite, the rest linear).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TablesAt {
    pub longitudinal: LongitudinalAt,
    pub lateral: LateralAt,
}

impl TablesAt {
    #[inline]
    pub fn new(af: &Airframe, alpha_rad: f64) -> TablesAt {
        TablesAt {
            longitudinal: af.aero.longitudinal.at(alpha_rad),
            lateral: af.aero.lateral.at(alpha_rad),
        }
    }

    /// The build-up above with the tables at `input.alpha_rad`.
    #[inline]
    pub fn coefficients(&self, i: &AeroInput) -> AeroCoefficients {
        let (lon, lat) = (&self.longitudinal, &self.lateral);
        let da_rel = i.aileron_rad / DRAG_INCREMENT_REF_RAD;
        let dr_rel = i.rudder_rad / DRAG_INCREMENT_REF_RAD;
        AeroCoefficients {
            cl: lon.cl
                + lon.cl_q * i.q_hat
                + lon.cl_alphadot * i.alphadot_hat
                + lon.cl_de_per_rad * i.elevator_rad,
            cd: lon.cd
                + lon.cd_de_per_rad * i.elevator_rad
                + lat.cd_da_2deg * da_rel * da_rel
                + lat.cd_dr_2deg * dr_rel * dr_rel,
            cm: lon.cm
                + lon.cm_q * i.q_hat
                + lon.cm_alphadot * i.alphadot_hat
                + lon.cm_de_per_rad * i.elevator_rad,
            cy: lat.cy_beta_per_rad * i.beta_rad
                + lat.cy_p * i.p_hat
                + lat.cy_r * i.r_hat
                + lat.cy_betadot * i.betadot_hat
                + lat.cy_da_per_rad * i.aileron_rad
                + lat.cy_dr_per_rad * i.rudder_rad,
            cl_roll: lat.cl_roll_beta_per_rad * i.beta_rad
                + lat.cl_roll_p * i.p_hat
                + lat.cl_roll_r * i.r_hat
                + lat.cl_roll_betadot * i.betadot_hat
                + lat.cl_roll_da_per_rad * i.aileron_rad
                + lat.cl_roll_dr_per_rad * i.rudder_rad,
            cn: lat.cn_beta_per_rad * i.beta_rad
                + lat.cn_p * i.p_hat
                + lat.cn_r * i.r_hat
                + lat.cn_betadot * i.betadot_hat
                + lat.cn_da_per_rad * i.aileron_rad
                + lat.cn_dr_per_rad * i.rudder_rad,
        }
    }
}

/// All coefficients at `input`, α̇ and β̇ terms included.
pub fn coefficients(af: &Airframe, input: &AeroInput) -> AeroCoefficients {
    TablesAt::new(af, input.alpha_rad).coefficients(input)
}

/// Body-axis force coefficients (C_X forward, C_Z down) from wind-axis lift and drag,
/// as ADMIRE does (C_X = −C_T, C_Z = −C_N; independent of β).
#[inline]
pub fn body_force_coefficients(cl: f64, cd: f64, sin_alpha: f64, cos_alpha: f64) -> (f64, f64) {
    let (s, c) = (sin_alpha, cos_alpha);
    (cl * s - cd * c, -(cl * c + cd * s))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE_TOL: f64 = 1e-12;

    #[test]
    fn coefficients_at_a_grid_node_are_the_file_values() {
        let af = Airframe::builtin("gam").expect("builtin gam");
        let c = coefficients(
            &af,
            &AeroInput {
                alpha_rad: 5.0_f64.to_radians(),
                elevator_rad: 1.0_f64.to_radians(),
                ..Default::default()
            },
        );
        // gam_m05.toml: CL(5°) = 0.27094, CL_delevon(5°) = 0.018693 /deg; Cm(5°) = 0.00629, Cm_delevon = -0.007939.
        assert!((c.cl - (0.27094 + 0.018693)).abs() < TABLE_TOL);
        assert!((c.cm - (0.00629 - 0.007939)).abs() < TABLE_TOL);
    }

    #[test]
    fn control_signs_follow_the_file_header() {
        let af = Airframe::builtin("gam").expect("builtin gam");
        let one_deg = 1.0_f64.to_radians();
        let base = AeroInput {
            alpha_rad: 0.04,
            ..Default::default()
        };
        let c0 = coefficients(&af, &base);
        let da = coefficients(
            &af,
            &AeroInput {
                aileron_rad: one_deg,
                ..base
            },
        );
        let dr = coefficients(
            &af,
            &AeroInput {
                rudder_rad: one_deg,
                ..base
            },
        );
        assert!(da.cl_roll > c0.cl_roll, "Cl_da > 0");
        assert!(dr.cn < c0.cn, "Cn_dr < 0: rudder TE left yaws nose left");
        assert!(da.cd > c0.cd && dr.cd > c0.cd, "drag increments are even");
    }

    #[test]
    fn symmetric_flight_has_no_lateral_coefficients() {
        let af = Airframe::builtin("gam").expect("builtin gam");
        for alpha_deg in [-5.0, 0.0, 2.5, 12.0, 28.0] {
            let c = coefficients(
                &af,
                &AeroInput {
                    alpha_rad: f64::to_radians(alpha_deg),
                    q_hat: 0.01,
                    elevator_rad: -0.02,
                    ..Default::default()
                },
            );
            assert_eq!((c.cy, c.cl_roll, c.cn), (0.0, 0.0, 0.0), "{alpha_deg}°");
        }
    }

    #[test]
    fn body_axes_rotation_of_lift_and_drag() {
        let (cx, cz) = body_force_coefficients(1.0, 0.1, 0.0, 1.0);
        assert!((cx + 0.1).abs() < TABLE_TOL && (cz + 1.0).abs() < TABLE_TOL);
    }
}
