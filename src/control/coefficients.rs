//! The model's α tables compiled for the loop: every table on one grid is
//! evaluated from a single interval search, and one row per interval holds
//! all of that interval's columns with the widths, differences and Hermite
//! slope terms precomputed.
//!
//! The arithmetic is the tables' own, term for term (a precomputed
//! difference or product is the same rounding done once), so
//! [`CoefficientTables::eval`] gives [`ControllerModel::coefficients`]'s
//! values to the bit.

use super::model::{AeroCoefficients, ControllerModel};
use super::table::{hermite, interval, SplineEnd};

/// Number of linear columns on the lateral grid: C_Yβ and the ten of
/// [`super::model::MomentModel::lateral`].
const LAT_COLUMNS: usize = 11;

/// One cubic Hermite piece: end values, and end slopes times the width.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HermitePiece {
    y: [f64; 2],
    m: [f64; 2],
}

/// One interval of the longitudinal grid.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LonRow {
    x0_rad: f64,
    h_rad: f64,
    cl: HermitePiece,
    cm: HermitePiece,
    /// [C_mq, C_mδe] at the interval's start, and their differences across it
    y0: [f64; 2],
    dy: [f64; 2],
}

/// One interval of the lateral grid: [C_Yβ, lateral…] at its start and
/// their differences across it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LatRow {
    x0_rad: f64,
    h_rad: f64,
    y0: [f64; LAT_COLUMNS],
    dy: [f64; LAT_COLUMNS],
}

/// The α tables of a [`ControllerModel`] laid out for one search per grid.
#[derive(Debug, Clone, PartialEq)]
pub struct CoefficientTables {
    lon_grid_rad: Vec<f64>,
    lon: Vec<LonRow>,
    /// the tangent lines C_L and C_m continue along outside their grid
    cl_ends: [SplineEnd; 2],
    cm_ends: [SplineEnd; 2],
    lat_grid_rad: Vec<f64>,
    lat: Vec<LatRow>,
}

impl CoefficientTables {
    /// The compiled form of `model`'s tables, or `None` where they do not
    /// share the two grids that [`ControllerModel::from_airframe`] gives them
    /// (C_L, C_m, C_mq and C_mδe on the longitudinal grid; C_Yβ, a constant
    /// or on the lateral grid, with the lateral tables).
    pub fn new(model: &ControllerModel) -> Option<Self> {
        let mm = &model.moments;
        let lon_grid = model.cl.grid();
        if mm.cm.grid() != lon_grid || mm.longitudinal.grid() != lon_grid {
            return None;
        }
        let lat_grid = mm.lateral.grid();
        let cy = &model.cy_beta;
        let cy_column: Vec<f64> = if cy.grid() == lat_grid {
            cy.values().to_vec()
        } else if cy.values().iter().all(|v| *v == cy.values()[0]) {
            // v + t·0 = v: a constant is exact on any grid
            vec![cy.values()[0]; lat_grid.len()]
        } else {
            return None;
        };

        let (cl_y, cl_d) = (model.cl.values(), model.cl.slopes());
        let (cm_y, cm_d) = (mm.cm.values(), mm.cm.slopes());
        let lon_cols = [mm.longitudinal.column(0), mm.longitudinal.column(1)];
        let lon = (0..lon_grid.len() - 1)
            .map(|i| {
                let h = lon_grid[i + 1] - lon_grid[i];
                let piece = |y: &[f64], d: &[f64]| HermitePiece {
                    y: [y[i], y[i + 1]],
                    m: [d[i] * h, d[i + 1] * h],
                };
                LonRow {
                    x0_rad: lon_grid[i],
                    h_rad: h,
                    cl: piece(cl_y, cl_d),
                    cm: piece(cm_y, cm_d),
                    y0: lon_cols.map(|c| c[i]),
                    dy: lon_cols.map(|c| c[i + 1] - c[i]),
                }
            })
            .collect();

        let mut lat_cols: [&[f64]; LAT_COLUMNS] = [&cy_column; LAT_COLUMNS];
        for (c, col) in lat_cols.iter_mut().skip(1).enumerate() {
            *col = mm.lateral.column(c);
        }
        let lat = (0..lat_grid.len() - 1)
            .map(|i| LatRow {
                x0_rad: lat_grid[i],
                h_rad: lat_grid[i + 1] - lat_grid[i],
                y0: lat_cols.map(|c| c[i]),
                dy: lat_cols.map(|c| c[i + 1] - c[i]),
            })
            .collect();

        Some(Self {
            lon_grid_rad: lon_grid.to_vec(),
            lon,
            cl_ends: [model.cl.end(false), model.cl.end(true)],
            cm_ends: [mm.cm.end(false), mm.cm.end(true)],
            lat_grid_rad: lat_grid.to_vec(),
            lat,
        })
    }

    /// Every coefficient at `alpha_rad`: linear tables held at their ends,
    /// the C_L and C_m splines continued along their end tangents.
    #[inline]
    pub fn eval(&self, alpha_rad: f64) -> AeroCoefficients {
        // longitudinal grid
        let grid = &self.lon_grid_rad;
        let (first, last) = (grid[0], grid[grid.len() - 1]);
        let x = alpha_rad.clamp(first, last);
        let row = &self.lon[interval(grid, x)];
        let t = (x - row.x0_rad) / row.h_rad;
        let spline = |piece: &HermitePiece, ends: &[SplineEnd; 2]| {
            if alpha_rad < first {
                ends[0].eval(alpha_rad)
            } else if alpha_rad > last {
                ends[1].eval(alpha_rad)
            } else {
                hermite(t, row.h_rad, piece.y, piece.m)
            }
        };
        let (cl, cl_alpha_per_rad) = spline(&row.cl, &self.cl_ends);
        let (cm, _) = spline(&row.cm, &self.cm_ends);
        let longitudinal = [row.y0[0] + t * row.dy[0], row.y0[1] + t * row.dy[1]];

        // lateral grid
        let grid = &self.lat_grid_rad;
        let x = alpha_rad.clamp(grid[0], grid[grid.len() - 1]);
        let row = &self.lat[interval(grid, x)];
        let t = (x - row.x0_rad) / row.h_rad;
        let mut lat = [0.0; LAT_COLUMNS];
        for ((v, y0), dy) in lat.iter_mut().zip(&row.y0).zip(&row.dy) {
            *v = y0 + t * dy;
        }
        let [cy_beta_per_rad, lateral @ ..] = lat;

        AeroCoefficients {
            cl,
            cl_alpha_per_rad,
            cy_beta_per_rad,
            cm,
            longitudinal,
            lateral,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ModelScales;
    use backstep_sitl::Airframe;

    fn model(name: &str) -> ControllerModel {
        ControllerModel::from_airframe(&Airframe::builtin(name).expect("airframe")).expect("model")
    }

    /// α from far below to far above the grids, through every node and its
    /// neighbours.
    fn alphas(m: &ControllerModel) -> Vec<f64> {
        let mut a: Vec<f64> = (0..=400).map(|k| -0.6 + k as f64 * 0.005).collect();
        for g in m.cl.grid().iter().chain(m.moments.lateral.grid()) {
            a.extend([*g, g.next_down(), g.next_up()]);
        }
        a
    }

    /// The compiled tables give every coefficient exactly as the tables do,
    /// for both airframes and for a model with mismatch scales.
    #[test]
    fn compiled_tables_match_the_tables_to_the_bit() {
        let scales = ModelScales {
            lift: 1.1,
            side_force: 0.8,
            control: 0.7,
            ..ModelScales::default()
        };
        for m in [model("gam"), model("ideal"), model("gam").scaled(&scales)] {
            let t = CoefficientTables::new(&m).expect("from_airframe grids");
            for a in alphas(&m) {
                assert_eq!(t.eval(a), m.coefficients(a), "α = {a}");
            }
        }
    }

    /// Tables on grids other than the two shared ones are not compiled (the
    /// controller evaluates them one at a time instead).
    #[test]
    fn tables_off_the_shared_grids_are_refused() {
        let mut m = model("gam");
        m.cy_beta = crate::control::table::Table::new(vec![0.0, 0.3], vec![-0.6, -0.5]).unwrap();
        assert!(CoefficientTables::new(&m).is_none());
    }
}
