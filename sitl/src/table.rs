//! One-dimensional tables versus α: a strictly increasing grid and linear interpolation,
//! held constant outside the grid (as ADMIRE clamps its tables).

/// Where a value falls on a grid: the lower node and the fraction towards the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPoint {
    pub index: usize,
    pub fraction: f64,
}

/// A strictly increasing grid of α nodes (rad). Uniform grids (all of GAM's) are located in
/// O(1), which keeps the plant step inside its 2 µs budget.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    points_rad: Vec<f64>,
    uniform_step_rad: Option<f64>,
}

/// Relative spacing tolerance below which a grid counts as uniform (degree grids converted to rad).
const UNIFORM_REL_TOL: f64 = 1e-9;

impl Grid {
    /// `points_rad` must be strictly increasing with at least two nodes (checked by the airframe loader).
    pub(crate) fn new(points_rad: Vec<f64>) -> Grid {
        let n = points_rad.len();
        let step = (points_rad[n - 1] - points_rad[0]) / (n - 1) as f64;
        let uniform = points_rad
            .windows(2)
            .all(|w| ((w[1] - w[0]) - step).abs() <= UNIFORM_REL_TOL * step.abs());
        Grid {
            points_rad,
            uniform_step_rad: uniform.then_some(step),
        }
    }

    pub fn points_rad(&self) -> &[f64] {
        &self.points_rad
    }

    pub fn first_rad(&self) -> f64 {
        self.points_rad[0]
    }

    pub fn last_rad(&self) -> f64 {
        self.points_rad[self.points_rad.len() - 1]
    }

    /// Locates `x_rad`, clamped to the grid ends (NaN lands on the first node).
    #[inline]
    pub fn locate(&self, x_rad: f64) -> GridPoint {
        let n = self.points_rad.len();
        let index = match self.uniform_step_rad {
            Some(step) => {
                let s = (x_rad - self.points_rad[0]) / step;
                // `as usize` saturates: negatives and NaN give 0.
                (s.max(0.0) as usize).min(n - 2)
            }
            None => self
                .points_rad
                .partition_point(|&p| p <= x_rad)
                .saturating_sub(1)
                .min(n - 2),
        };
        let x0 = self.points_rad[index];
        let x1 = self.points_rad[index + 1];
        let fraction = ((x_rad - x0) / (x1 - x0)).clamp(0.0, 1.0);
        GridPoint {
            index,
            fraction: if fraction.is_nan() { 0.0 } else { fraction },
        }
    }
}

/// Linear interpolation of `values` (one per grid node) at a located point.
#[inline]
pub fn interp(values: &[f64], at: GridPoint) -> f64 {
    let v0 = values[at.index];
    v0 + at.fraction * (values[at.index + 1] - v0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const INTERP_TOL: f64 = 1e-12;

    #[test]
    fn uniform_and_non_uniform_grids_interpolate_alike_and_clamp() {
        let uniform = Grid::new(vec![0.0, 1.0, 2.0, 3.0]);
        let irregular = Grid::new(vec![0.0, 1.0, 2.5, 3.0]);
        assert!(uniform.uniform_step_rad.is_some());
        assert!(irregular.uniform_step_rad.is_none());
        let v = [0.0, 10.0, 20.0, 30.0];
        assert!((interp(&v, uniform.locate(1.5)) - 15.0).abs() < INTERP_TOL);
        assert!((interp(&v, irregular.locate(1.75)) - 15.0).abs() < INTERP_TOL);
        assert!((interp(&v, irregular.locate(2.75)) - 25.0).abs() < INTERP_TOL);
        for g in [&uniform, &irregular] {
            assert_eq!(interp(&v, g.locate(-5.0)), 0.0);
            assert_eq!(interp(&v, g.locate(7.0)), 30.0);
            assert_eq!(interp(&v, g.locate(3.0)), 30.0);
            assert_eq!(interp(&v, g.locate(f64::NAN)), 0.0);
        }
    }
}
