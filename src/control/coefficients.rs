//! The model's α tables compiled for the loop: one interval search per
//! step for all of them, and one row per interval that holds every column
//! with the widths, differences and Hermite slope terms precomputed.
//!
//! The longitudinal and the lateral tables have grids of their own; the
//! search runs on the union of the two, each of whose intervals lies inside
//! one interval of either grid, so its row carries both pieces. The
//! arithmetic is the tables' own, term for term (a precomputed difference or
//! product is the same rounding done once), so [`CoefficientTables::eval`]
//! gives [`ControllerModel::coefficients`]'s values to the bit.

use super::model::{AeroCoefficients, ControllerModel};
use super::table::{hermite, interval, interval_scaled, intervals_per_unit, SplineEnd};

/// Number of linear columns on the lateral grid: C_Yβ and the ten of
/// [`super::model::MomentModel::lateral`].
const LAT_COLUMNS: usize = 11;

/// One cubic Hermite piece: end values, and end slopes times the width.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HermitePiece {
    y: [f64; 2],
    m: [f64; 2],
}

/// One interval of the union grid: the longitudinal and the lateral
/// interval that hold it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Row {
    /// start and width of the longitudinal interval
    lon_x0_rad: f64,
    lon_h_rad: f64,
    cl: HermitePiece,
    cm: HermitePiece,
    /// [C_mq, C_mδe] at the interval's start, and their differences across it
    lon_y0: [f64; 2],
    lon_dy: [f64; 2],
    /// start and width of the lateral interval
    lat_x0_rad: f64,
    lat_h_rad: f64,
    /// [C_Yβ, lateral…] at its start, and their differences across it
    lat_y0: [f64; LAT_COLUMNS],
    lat_dy: [f64; LAT_COLUMNS],
}

/// The α tables of a [`ControllerModel`] laid out for one search per step.
#[derive(Debug, Clone, PartialEq)]
pub struct CoefficientTables {
    /// both grids' points, merged
    grid_rad: Vec<f64>,
    /// its [`intervals_per_unit`] (per rad)
    intervals_per_rad: f64,
    rows: Vec<Row>,
    /// the grids' ends: the linear tables hold their end values beyond them
    lon_range_rad: [f64; 2],
    lat_range_rad: [f64; 2],
    /// the tangent lines C_L and C_m continue along beyond their grid
    cl_ends: [SplineEnd; 2],
    cm_ends: [SplineEnd; 2],
}

/// The points of two strictly increasing grids, merged (each once).
fn union(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut u: Vec<f64> = a.iter().chain(b).copied().collect();
    u.sort_by(f64::total_cmp);
    u.dedup();
    u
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
        let mut lat_cols: [&[f64]; LAT_COLUMNS] = [&cy_column; LAT_COLUMNS];
        for (c, col) in lat_cols.iter_mut().skip(1).enumerate() {
            *col = mm.lateral.column(c);
        }
        let lon_cols = [mm.longitudinal.column(0), mm.longitudinal.column(1)];
        let (cl_y, cl_d) = (model.cl.values(), model.cl.slopes());
        let (cm_y, cm_d) = (mm.cm.values(), mm.cm.slopes());

        let grid = union(lon_grid, lat_grid);
        let rows = grid[..grid.len() - 1]
            .iter()
            .map(|&start| {
                // every α of this union interval is in these intervals (no
                // point of either grid lies inside it)
                let i = interval(lon_grid, start);
                let j = interval(lat_grid, start);
                let h = lon_grid[i + 1] - lon_grid[i];
                let piece = |y: &[f64], d: &[f64]| HermitePiece {
                    y: [y[i], y[i + 1]],
                    m: [d[i] * h, d[i + 1] * h],
                };
                Row {
                    lon_x0_rad: lon_grid[i],
                    lon_h_rad: h,
                    cl: piece(cl_y, cl_d),
                    cm: piece(cm_y, cm_d),
                    lon_y0: lon_cols.map(|c| c[i]),
                    lon_dy: lon_cols.map(|c| c[i + 1] - c[i]),
                    lat_x0_rad: lat_grid[j],
                    lat_h_rad: lat_grid[j + 1] - lat_grid[j],
                    lat_y0: lat_cols.map(|c| c[j]),
                    lat_dy: lat_cols.map(|c| c[j + 1] - c[j]),
                }
            })
            .collect();

        let ends = |g: &[f64]| [g[0], g[g.len() - 1]];
        Some(Self {
            intervals_per_rad: intervals_per_unit(&grid),
            grid_rad: grid,
            rows,
            lon_range_rad: ends(lon_grid),
            lat_range_rad: ends(lat_grid),
            cl_ends: [model.cl.end(false), model.cl.end(true)],
            cm_ends: [mm.cm.end(false), mm.cm.end(true)],
        })
    }

    /// Every coefficient at `alpha_rad`: linear tables held at their ends,
    /// the C_L and C_m splines continued along their end tangents.
    #[inline]
    pub fn eval(&self, alpha_rad: f64) -> AeroCoefficients {
        let grid = &self.grid_rad;
        let x = alpha_rad.clamp(grid[0], grid[grid.len() - 1]);
        let row = &self.rows[interval_scaled(grid, x, self.intervals_per_rad)];

        // longitudinal: t from α held to the grid, as each table does
        let [first, last] = self.lon_range_rad;
        let t = (alpha_rad.clamp(first, last) - row.lon_x0_rad) / row.lon_h_rad;
        let spline = |piece: &HermitePiece, ends: &[SplineEnd; 2]| {
            if alpha_rad < first {
                ends[0].eval(alpha_rad)
            } else if alpha_rad > last {
                ends[1].eval(alpha_rad)
            } else {
                hermite(t, row.lon_h_rad, piece.y, piece.m)
            }
        };
        let (cl, cl_alpha_per_rad) = spline(&row.cl, &self.cl_ends);
        let (cm, _) = spline(&row.cm, &self.cm_ends);
        let longitudinal = [
            row.lon_y0[0] + t * row.lon_dy[0],
            row.lon_y0[1] + t * row.lon_dy[1],
        ];

        // lateral
        let [first, last] = self.lat_range_rad;
        let t = (alpha_rad.clamp(first, last) - row.lat_x0_rad) / row.lat_h_rad;
        let mut lat = [0.0; LAT_COLUMNS];
        for ((v, y0), dy) in lat.iter_mut().zip(&row.lat_y0).zip(&row.lat_dy) {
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
