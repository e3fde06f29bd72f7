//! Building the controller's model from an airframe file. The model copies
//! what the law, the allocator and the trim need — it does not hold the
//! plant.

use backstep_airframe::{ActuatorSpec, Airframe, LateralAt, TableError};

use crate::actuator::ActuatorDynamics;
use crate::model::{
    ControllerModel, EngineModel, LateralModel, LateralNode, LongitudinalModel, LongitudinalNode,
    SurfaceLimits,
};

/// Why an airframe cannot serve as the controller's model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("airframe {airframe}: table {table}: {source}")]
pub struct ModelError {
    pub airframe: String,
    pub table: &'static str,
    #[source]
    pub source: TableError,
}

impl ControllerModel {
    /// The model of `af`: C_L(α) and C_m(α) as the airframe's own Hermite
    /// curves, C_D, C_Yβ and the moment derivatives as its linear tables.
    ///
    /// An airframe with an `[ideal]` section (the seed's reduced model)
    /// gives C_Y(β) = its constant C_Yβ, as the plant uses.
    ///
    /// # Errors
    /// A table column that does not fit its grid.
    pub fn from_airframe(af: &Airframe) -> Result<ControllerModel, ModelError> {
        let lon = &af.aero.longitudinal;
        let lat = &af.aero.lateral;
        // a hand-built airframe may carry a table that does not fit its
        // grid (a file's is checked as it is read)
        let check = |grid: &backstep_airframe::Grid, v: &[f64], table: &'static str| {
            grid.check_column(v).map_err(|source| ModelError {
                airframe: af.name.clone(),
                table,
                source,
            })
        };
        check(&lon.grid, &lon.column(|n| n.cl), "longitudinal")?;
        check(&lat.grid, &lat.column(|n| n.cy_beta_per_rad), "lateral")?;
        let cy_beta = |n: &LateralAt| match &af.ideal {
            Some(ideal) => ideal.cy_beta_per_rad,
            None => n.cy_beta_per_rad,
        };
        let limits = |a: &ActuatorSpec| SurfaceLimits {
            min_rad: a.min_rad(),
            max_rad: a.max_rad(),
            norm_scale_rad: a.full_scale_rad(),
        };
        let dynamics = |a: &ActuatorSpec| ActuatorDynamics {
            tau_s: a.tau_s,
            rate_limit_radps: a.rate_limit_radps(),
        };
        let m = &af.mass;
        Ok(ControllerModel {
            name: af.name.clone(),
            mass_kg: m.mass_kg,
            s_ref_m2: af.geometry.s_ref_m2,
            b_ref_m: af.geometry.b_ref_m,
            c_ref_m: af.geometry.c_ref_m,
            inertia_kgm2: m.inertia_tensor_kgm2(),
            z_thrust_m: af.engine.thrust_line_z_m - af.geometry.z_cg_m,
            g_mps2: m.g_mps2,
            engine: EngineModel {
                max_thrust_n: af.engine.max_thrust_n,
                tau_s: af.engine.tau_s,
            },
            longitudinal: LongitudinalModel {
                grid: lon.grid.clone(),
                nodes: lon
                    .nodes
                    .iter()
                    .map(|n| LongitudinalNode {
                        cl: n.cl,
                        cl_alpha_per_rad: n.cl_alpha_per_rad,
                        cd: n.cd,
                        cm: n.cm,
                        cm_alpha_per_rad: n.cm_alpha_per_rad,
                        cm_q: n.cm_q,
                        cm_de_per_rad: n.cm_de_per_rad,
                        cl_de_per_rad: n.cl_de_per_rad,
                        cd_de_per_rad: n.cd_de_per_rad,
                    })
                    .collect(),
            },
            lateral: LateralModel {
                grid: lat.grid.clone(),
                nodes: lat
                    .nodes
                    .iter()
                    .map(|n| LateralNode {
                        cy_beta_per_rad: cy_beta(n),
                        cl_beta_per_rad: n.cl_roll_beta_per_rad,
                        cl_p: n.cl_roll_p,
                        cl_r: n.cl_roll_r,
                        cn_beta_per_rad: n.cn_beta_per_rad,
                        cn_p: n.cn_p,
                        cn_r: n.cn_r,
                        cl_da_per_rad: n.cl_roll_da_per_rad,
                        cl_dr_per_rad: n.cl_roll_dr_per_rad,
                        cn_da_per_rad: n.cn_da_per_rad,
                        cn_dr_per_rad: n.cn_dr_per_rad,
                    })
                    .collect(),
            },
            surfaces: [
                limits(&af.actuators.elevator),
                limits(&af.actuators.aileron),
                limits(&af.actuators.rudder),
            ],
            actuators: match &af.ideal {
                // the ideal plant takes u = ω̇_s itself
                Some(_) => None,
                None => Some([
                    dynamics(&af.actuators.elevator),
                    dynamics(&af.actuators.aileron),
                    dynamics(&af.actuators.rudder),
                ]),
            },
        })
    }
}
