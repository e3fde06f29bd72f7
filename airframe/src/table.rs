//! The one table interpolation of the project: a strictly increasing grid, located once
//! per evaluation ([`Grid::locate`]), then any number of columns on it interpolated
//! linearly ([`interp`]) or as cubic Hermite curves through node slopes ([`hermite`]).
//! Located points are clamped to the grid's ends, so tables are held constant beyond
//! them (as ADMIRE clamps its tables); a caller that wants another extrapolation checks
//! [`Grid::contains`] first.

/// Why a grid or a table column was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    #[error("grid and values differ in length ({0} vs {1})")]
    Length(usize, usize),
    #[error("fewer than two points")]
    TooShort,
    #[error("grid not strictly increasing at index {0}")]
    NotIncreasing(usize),
    #[error("non-finite entry at index {0}")]
    NotFinite(usize),
}

/// Where a value falls on a grid: the lower node and the fraction towards the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPoint {
    pub index: usize,
    pub fraction: f64,
}

/// A strictly increasing grid of at least two nodes. Uniform grids (every airframe
/// file's) are located in O(1), others by binary search.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    points: Vec<f64>,
    /// 1 / width of each interval, so that locating multiplies instead of dividing.
    inv_spacing: Vec<f64>,
    /// 1 / spacing, for a uniform grid
    inv_step: Option<f64>,
}

/// Relative spacing tolerance below which a grid counts as uniform (degree grids
/// converted to rad are uniform only to round-off).
const UNIFORM_REL_TOL: f64 = 1e-9;

impl Grid {
    /// # Errors
    /// Fewer than two points, a non-finite point, or points not strictly increasing.
    pub fn new(points: Vec<f64>) -> Result<Grid, TableError> {
        if points.len() < 2 {
            return Err(TableError::TooShort);
        }
        if let Some(i) = points.iter().position(|v| !v.is_finite()) {
            return Err(TableError::NotFinite(i));
        }
        if let Some(i) = points.windows(2).position(|w| w[1] <= w[0]) {
            return Err(TableError::NotIncreasing(i + 1));
        }
        let n = points.len();
        let step = (points[n - 1] - points[0]) / (n - 1) as f64;
        let uniform = points
            .windows(2)
            .all(|w| ((w[1] - w[0]) - step).abs() <= UNIFORM_REL_TOL * step);
        Ok(Grid {
            inv_step: uniform.then_some(1.0 / step),
            inv_spacing: points.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect(),
            points,
        })
    }

    pub fn points(&self) -> &[f64] {
        &self.points
    }

    /// The grid's points (the airframe's α grids are in rad).
    pub fn points_rad(&self) -> &[f64] {
        &self.points
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Never true: a grid has at least two points.
    pub fn is_empty(&self) -> bool {
        false
    }

    pub fn first(&self) -> f64 {
        self.points[0]
    }

    pub fn last(&self) -> f64 {
        self.points[self.points.len() - 1]
    }

    /// Width of interval `index` (to `index + 1`).
    #[inline]
    pub fn spacing(&self, index: usize) -> f64 {
        self.points[index + 1] - self.points[index]
    }

    /// Width of interval `index`, for grids in rad.
    #[inline]
    pub fn spacing_rad(&self, index: usize) -> f64 {
        self.spacing(index)
    }

    /// Whether `x` lies within the grid's ends.
    #[inline]
    pub fn contains(&self, x: f64) -> bool {
        x >= self.first() && x <= self.last()
    }

    /// The interval holding `x` and the fraction across it, clamped to the ends
    /// (NaN lands on the first node). Inlined: every table evaluation starts here.
    #[inline(always)]
    pub fn locate(&self, x: f64) -> GridPoint {
        let last_interval = self.points.len() - 2;
        let index = match self.inv_step {
            // `as` saturates and takes NaN to 0; the round-off of a near-uniform grid
            // is corrected by one look at the neighbours
            Some(inv) => {
                let guess = (((x - self.first()) * inv).max(0.0) as usize).min(last_interval);
                if guess > 0 && x < self.points[guess] {
                    guess - 1
                } else if guess < last_interval && x >= self.points[guess + 1] {
                    guess + 1
                } else {
                    guess
                }
            }
            None => self.search(x),
        };
        let fraction = ((x - self.points[index]) * self.inv_spacing[index]).clamp(0.0, 1.0);
        GridPoint {
            index,
            fraction: if fraction.is_nan() { 0.0 } else { fraction },
        }
    }

    /// The interval holding `x` on a non-uniform grid (binary search, clamped to the ends).
    #[inline(never)]
    fn search(&self, x: f64) -> usize {
        self.points
            .partition_point(|&p| p <= x)
            .saturating_sub(1)
            .min(self.points.len() - 2)
    }

    /// A column of values on this grid, checked.
    ///
    /// # Errors
    /// A column of another length, or with a non-finite value.
    pub fn check_column(&self, values: &[f64]) -> Result<(), TableError> {
        if values.len() != self.points.len() {
            return Err(TableError::Length(self.points.len(), values.len()));
        }
        match values.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(TableError::NotFinite(i)),
            None => Ok(()),
        }
    }
}

/// Linear interpolation of `values` (one per grid node) at a located point.
#[inline]
pub fn interp(values: &[f64], at: GridPoint) -> f64 {
    let [v0, v1] = values[at.index..at.index + 2] else {
        unreachable!("a slice of two")
    };
    lerp(v0, v1, at.fraction)
}

/// The value a `fraction` of the way from `v0` to `v1`.
#[inline]
pub fn lerp(v0: f64, v1: f64, fraction: f64) -> f64 {
    v0 + fraction * (v1 - v0)
}

/// Cubic Hermite interpolation through node values and node slopes (per unit of the
/// grid), `h` the width of the located interval. Returns (value, slope).
#[inline]
pub fn hermite(values: &[f64], slopes: &[f64], at: GridPoint, h: f64) -> (f64, f64) {
    let i = at.index;
    hermite_between(
        [values[i], values[i + 1]],
        [slopes[i], slopes[i + 1]],
        at.fraction,
        h,
    )
}

/// [`hermite`] on one interval of width `h`: the values `y` and slopes `m` at its two
/// ends, at `fraction` of the way along it. Returns (value, slope).
#[inline]
pub fn hermite_between(y: [f64; 2], m: [f64; 2], fraction: f64, h: f64) -> (f64, f64) {
    let [y0, y1] = y;
    let (m0, m1) = (m[0] * h, m[1] * h);
    let f = fraction;
    let f2 = f * f;
    let f3 = f2 * f;
    let value = (2.0 * f3 - 3.0 * f2 + 1.0) * y0
        + (f3 - 2.0 * f2 + f) * m0
        + (-2.0 * f3 + 3.0 * f2) * y1
        + (f3 - f2) * m1;
    let slope = ((6.0 * f2 - 6.0 * f) * y0
        + (3.0 * f2 - 4.0 * f + 1.0) * m0
        + (-6.0 * f2 + 6.0 * f) * y1
        + (3.0 * f2 - 2.0 * f) * m1)
        / h;
    (value, slope)
}

#[cfg(test)]
mod tests {
    use super::*;

    const INTERP_TOL: f64 = 1e-12;

    #[test]
    fn uniform_and_non_uniform_grids_interpolate_alike_and_clamp() {
        let uniform = Grid::new(vec![0.0, 1.0, 2.0, 3.0]).unwrap();
        let irregular = Grid::new(vec![0.0, 1.0, 2.5, 3.0]).unwrap();
        assert!(uniform.inv_step.is_some());
        assert!(irregular.inv_step.is_none());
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

    /// Every point of a degree grid converted to rad (uniform only to round-off) is
    /// located in the interval a search finds.
    #[test]
    fn a_near_uniform_grid_locates_every_node_in_its_own_interval() {
        let pts: Vec<f64> = (0..17)
            .map(|k| (-10.0 + 2.5 * k as f64).to_radians())
            .collect();
        let g = Grid::new(pts.clone()).unwrap();
        assert!(g.inv_step.is_some());
        for (k, p) in pts.iter().enumerate() {
            for x in [p.next_down(), *p, p.next_up()] {
                let want = pts.partition_point(|&q| q <= x).saturating_sub(1).min(15);
                assert_eq!(g.locate(x).index, want, "node {k}, x = {x}");
            }
        }
    }

    #[test]
    fn bad_grids_and_columns_are_refused() {
        assert_eq!(Grid::new(vec![1.0]), Err(TableError::TooShort));
        assert_eq!(
            Grid::new(vec![0.0, 1.0, 1.0]),
            Err(TableError::NotIncreasing(2))
        );
        assert_eq!(
            Grid::new(vec![0.0, f64::NAN]),
            Err(TableError::NotFinite(1))
        );
        let g = Grid::new(vec![0.0, 1.0]).unwrap();
        assert_eq!(g.check_column(&[1.0]), Err(TableError::Length(2, 1)));
        assert_eq!(
            g.check_column(&[1.0, f64::INFINITY]),
            Err(TableError::NotFinite(1))
        );
    }

    #[test]
    fn hermite_passes_through_nodes_with_their_slopes() {
        let g = Grid::new(vec![0.0, 2.0, 4.0]).unwrap();
        let v = [0.0, 1.0, 0.0];
        let m = [1.0, -0.5, 0.25];
        let (y, s) = hermite(&v, &m, g.locate(2.0), g.spacing(1));
        assert!((y - 1.0).abs() < INTERP_TOL && (s + 0.5).abs() < INTERP_TOL);
        let (y, s) = hermite(&v, &m, g.locate(0.0), g.spacing(0));
        assert!(y.abs() < INTERP_TOL && (s - 1.0).abs() < INTERP_TOL);
        // The slope is the derivative of the value.
        let eps = 1e-6;
        let at = |x: f64| {
            let p = g.locate(x);
            hermite(&v, &m, p, g.spacing(p.index))
        };
        let fd = (at(1.3 + eps).0 - at(1.3 - eps).0) / (2.0 * eps);
        assert!((fd - at(1.3).1).abs() < 1e-8);
    }
}
