//! Building the controller's model from an airframe file. The model copies
//! what the law and the allocator need — it does not hold the plant.

use backstep_sitl::{Airframe, AirframeKind};

use super::model::{ControllerModel, MomentModel, SurfaceLimits};
use super::table::{GridTables, Spline, Table, TableError};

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
    /// The model of `af`: C_L(α) as a natural cubic spline (so f'(α) is
    /// smooth), C_Yβ(α), the moment tables and the 3×3 effectiveness.
    ///
    /// For an ideal airframe C_Y(β) = its constant C_Yβ, as the plant uses.
    ///
    /// # Errors
    /// A table that is not a valid interpolation table.
    pub fn from_airframe(af: &Airframe) -> Result<ControllerModel, ModelError> {
        let err = |table: &'static str| {
            let airframe = af.name.clone();
            move |source| ModelError {
                airframe: airframe.clone(),
                table,
                source,
            }
        };
        let lon = &af.aero.longitudinal;
        let lat = &af.aero.lateral;
        let a_lon = lon.grid.points_rad().to_vec();
        let a_lat = lat.grid.points_rad().to_vec();
        let lat_t = |v: &[f64], name: &'static str| {
            Table::new(a_lat.clone(), v.to_vec()).map_err(err(name))
        };

        // The data give node slopes of C_L: a Hermite curve through them is C¹
        // and follows the airframe's own lift curve between the nodes.
        let cl = Spline::hermite(a_lon.clone(), lon.cl.clone(), lon.cl_alpha_per_rad.clone())
            .map_err(err("cl"))?;
        let cy_beta = match (&af.kind, &af.ideal) {
            (AirframeKind::Ideal, Some(ideal)) => Table::constant(ideal.cy_beta_per_rad),
            _ => lat_t(&lat.cy_beta_per_rad, "cy_beta")?,
        };
        let moments = MomentModel {
            cm: Spline::hermite(a_lon.clone(), lon.cm.clone(), lon.cm_alpha_per_rad.clone())
                .map_err(err("cm"))?,
            longitudinal: GridTables::new(
                a_lon.clone(),
                [lon.cm_q.clone(), lon.cm_de_per_rad.clone()],
            )
            .map_err(|(i, e)| err(["cm_q", "cm_de"][i])(e))?,
            lateral: GridTables::new(
                a_lat.clone(),
                [
                    lat.cl_roll_beta_per_rad.clone(),
                    lat.cl_roll_p.clone(),
                    lat.cl_roll_r.clone(),
                    lat.cn_beta_per_rad.clone(),
                    lat.cn_p.clone(),
                    lat.cn_r.clone(),
                    lat.cl_roll_da_per_rad.clone(),
                    lat.cl_roll_dr_per_rad.clone(),
                    lat.cn_da_per_rad.clone(),
                    lat.cn_dr_per_rad.clone(),
                ],
            )
            .map_err(|(i, e)| {
                err([
                    "cl_beta", "cl_p", "cl_r", "cn_beta", "cn_p", "cn_r", "cl_da", "cl_dr",
                    "cn_da", "cn_dr",
                ][i])(e)
            })?,
        };
        let m = &af.mass;
        let limits = |a: &backstep_sitl::airframe::ActuatorSpec| SurfaceLimits {
            min_rad: a.min_rad(),
            max_rad: a.max_rad(),
            norm_scale_rad: a.full_scale_rad(),
        };
        Ok(ControllerModel {
            mass_kg: m.mass_kg,
            s_ref_m2: af.geometry.s_ref_m2,
            b_ref_m: af.geometry.b_ref_m,
            c_ref_m: af.geometry.c_ref_m,
            inertia_kgm2: m.inertia_tensor_kgm2(),
            z_thrust_m: af.engine.thrust_line_z_m - af.geometry.z_cg_m,
            g_mps2: m.g_mps2,
            cl,
            cy_beta,
            moments,
            surfaces: [
                limits(&af.actuators.elevator),
                limits(&af.actuators.aileron),
                limits(&af.actuators.rudder),
            ],
        })
    }
}
