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
    /// `1 / uniform_step_rad` (the same reciprocal `locate` used to compute at every call).
    inv_step_per_rad: f64,
    /// The last interval's index, `len − 2`, as a float (the clamp of a uniform locate).
    last_index: f64,
    /// `points_rad[0]`.
    first_point_rad: f64,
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
            uniform_step_rad: uniform.then_some(step),
            inv_step_per_rad: 1.0 / step,
            last_index: (n - 2) as f64,
            first_point_rad: points_rad[0],
            points_rad,
        }
    }

    pub fn points_rad(&self) -> &[f64] {
        &self.points_rad
    }

    /// Width of interval `index` (to `index + 1`).
    #[inline]
    pub fn spacing_rad(&self, index: usize) -> f64 {
        self.points_rad[index + 1] - self.points_rad[index]
    }

    /// Whether `x_rad` lies within the grid ends.
    #[inline]
    pub fn contains(&self, x_rad: f64) -> bool {
        x_rad >= self.first_rad() && x_rad <= self.last_rad()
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
        if self.uniform_step_rad.is_none() {
            return self.locate_by_search(x_rad);
        }
        let s = self.uniform_position(x_rad);
        // Clamped to [0, last] before truncating (`max` turns NaN into 0), which is the
        // same index as truncating first and clamping after; a grid of fewer than 2³²
        // nodes converts through u32, cheaper than a saturating usize conversion.
        let index = s.max(0.0).min(self.last_index) as u32;
        let fraction = (s - f64::from(index)).clamp(0.0, 1.0);
        GridPoint {
            index: index as usize,
            fraction: if fraction.is_nan() { 0.0 } else { fraction },
        }
    }

    /// Whether the nodes are evenly spaced ([`Grid::uniform_position`] has a meaning).
    #[inline]
    pub fn is_uniform(&self) -> bool {
        self.uniform_step_rad.is_some()
    }

    /// Where `x_rad` falls on a uniform grid, in steps from the first node: interval
    /// `trunc(s)` at fraction `s − trunc(s)`, before [`Grid::locate`]'s clamping (the same
    /// bits as its own). O(1) and division-free: one multiply by the reciprocal step.
    #[inline]
    pub fn uniform_position(&self, x_rad: f64) -> f64 {
        (x_rad - self.first_point_rad) * self.inv_step_per_rad
    }

    /// [`Grid::locate`] on a non-uniform grid (binary search).
    #[inline(never)]
    fn locate_by_search(&self, x_rad: f64) -> GridPoint {
        let n = self.points_rad.len();
        let index = self
            .points_rad
            .partition_point(|&p| p <= x_rad)
            .saturating_sub(1)
            .min(n - 2);
        let x0 = self.points_rad[index];
        let x1 = self.points_rad[index + 1];
        let fraction = ((x_rad - x0) / (x1 - x0)).clamp(0.0, 1.0);
        GridPoint {
            index,
            fraction: if fraction.is_nan() { 0.0 } else { fraction },
        }
    }
}

/// Cubic Hermite interpolation through node values and node slopes (per unit of the grid),
/// `h` the spacing of the located interval. Returns (value, slope).
#[inline]
pub fn hermite(values: &[f64], slopes: &[f64], at: GridPoint, h: f64) -> (f64, f64) {
    let (i, f) = (at.index, at.fraction);
    let (y0, y1) = (values[i], values[i + 1]);
    let (m0, m1) = (slopes[i] * h, slopes[i + 1] * h);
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

/// `K` tables on one grid, stored interval by interval: the lower node's values of every
/// table side by side, then their increments to the upper node. Interpolating all `K` at
/// one located point then reads one contiguous row (one bounds check, vectorisable)
/// instead of `2K` scattered loads; the result has the same bits as [`interp`] on each
/// table, because the increment is the same `v1 − v0` that `interp` computes.
#[derive(Debug, Clone, PartialEq)]
pub struct InterleavedTables<const K: usize> {
    rows: Vec<IntervalRow<K>>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct IntervalRow<const K: usize> {
    lower: [f64; K],
    increment: [f64; K],
}

impl<const K: usize> InterleavedTables<K> {
    /// `columns[j]` holds table j's value at every node (all the same length, at least 2).
    pub fn new(columns: [&[f64]; K]) -> InterleavedTables<K> {
        let nodes = columns.first().map_or(0, |c| c.len());
        let rows = (0..nodes.saturating_sub(1))
            .map(|i| IntervalRow {
                lower: std::array::from_fn(|j| columns[j][i]),
                increment: std::array::from_fn(|j| columns[j][i + 1] - columns[j][i]),
            })
            .collect();
        InterleavedTables { rows }
    }

    /// Every table linearly interpolated at a located point (as [`interp`] on each).
    #[inline]
    pub fn interp_all(&self, at: GridPoint) -> [f64; K] {
        let row = &self.rows[at.index];
        std::array::from_fn(|j| row.lower[j] + at.fraction * row.increment[j])
    }
}

/// `K` cubic Hermite curves on one grid, stored interval by interval: the node values and
/// the node slopes already multiplied by the interval width, and the width. Evaluating all
/// `K` at one located point reads one row and shares the basis polynomials; each curve
/// gets the same bits as [`hermite`] on its own tables (same operations, same order).
#[derive(Debug, Clone, PartialEq)]
pub struct HermiteTables<const K: usize> {
    rows: Vec<HermiteRow<K>>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct HermiteRow<const K: usize> {
    y0: [f64; K],
    y1: [f64; K],
    /// Slope × width at the lower and upper node.
    m0: [f64; K],
    m1: [f64; K],
    width_rad: f64,
}

impl<const K: usize> HermiteTables<K> {
    /// `curves[j]` = (values, slopes per rad) of curve j at every node of `grid`.
    pub fn new(grid: &Grid, curves: [(&[f64], &[f64]); K]) -> HermiteTables<K> {
        let rows = (0..grid.points_rad().len().saturating_sub(1))
            .map(|i| {
                let h = grid.spacing_rad(i);
                HermiteRow {
                    y0: std::array::from_fn(|j| curves[j].0[i]),
                    y1: std::array::from_fn(|j| curves[j].0[i + 1]),
                    m0: std::array::from_fn(|j| curves[j].1[i] * h),
                    m1: std::array::from_fn(|j| curves[j].1[i + 1] * h),
                    width_rad: h,
                }
            })
            .collect();
        HermiteTables { rows }
    }

    /// (value, slope) of every curve at a located point (as [`hermite`] on each).
    #[inline]
    pub fn eval_all(&self, at: GridPoint) -> [(f64, f64); K] {
        let r = &self.rows[at.index];
        let f = at.fraction;
        let f2 = f * f;
        let f3 = f2 * f;
        let (h00, h10, h01, h11) = (
            2.0 * f3 - 3.0 * f2 + 1.0,
            f3 - 2.0 * f2 + f,
            -2.0 * f3 + 3.0 * f2,
            f3 - f2,
        );
        let (d00, d10, d01, d11) = (
            6.0 * f2 - 6.0 * f,
            3.0 * f2 - 4.0 * f + 1.0,
            -6.0 * f2 + 6.0 * f,
            3.0 * f2 - 2.0 * f,
        );
        std::array::from_fn(|j| {
            let value = h00 * r.y0[j] + h10 * r.m0[j] + h01 * r.y1[j] + h11 * r.m1[j];
            let slope =
                (d00 * r.y0[j] + d10 * r.m0[j] + d01 * r.y1[j] + d11 * r.m1[j]) / r.width_rad;
            (value, slope)
        })
    }

    /// The value alone of curve `j` (the slope is not computed).
    #[inline]
    pub fn value(&self, j: usize, at: GridPoint) -> f64 {
        let r = &self.rows[at.index];
        let f = at.fraction;
        let f2 = f * f;
        let f3 = f2 * f;
        (2.0 * f3 - 3.0 * f2 + 1.0) * r.y0[j]
            + (f3 - 2.0 * f2 + f) * r.m0[j]
            + (-2.0 * f3 + 3.0 * f2) * r.y1[j]
            + (f3 - f2) * r.m1[j]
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
        let w = [1.0, -2.0, 0.5, 0.25];
        let both = InterleavedTables::new([&v[..], &w[..]]);
        for x in [-1.0, 0.0, 0.3, 1.0, 1.75, 2.9, 3.0, 4.0, f64::NAN] {
            for g in [&uniform, &irregular] {
                let at = g.locate(x);
                let [a, b] = both.interp_all(at);
                assert_eq!(
                    (a.to_bits(), b.to_bits()),
                    (interp(&v, at).to_bits(), interp(&w, at).to_bits())
                );
            }
        }
        for g in [&uniform, &irregular] {
            assert_eq!(interp(&v, g.locate(-5.0)), 0.0);
            assert_eq!(interp(&v, g.locate(7.0)), 30.0);
            assert_eq!(interp(&v, g.locate(3.0)), 30.0);
            assert_eq!(interp(&v, g.locate(f64::NAN)), 0.0);
        }
    }

    #[test]
    fn hermite_rows_give_the_bits_of_hermite() {
        let g = Grid::new(vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        let (v, m) = ([0.0, 1.0, 0.5, -0.25, 2.0], [1.0, -0.5, 0.25, 3.0, -1.0]);
        let (w, n) = ([1.0, 2.0, 3.0, 2.0, 1.0], [0.0, 1.0, 0.0, -1.0, 0.0]);
        let rows = HermiteTables::new(&g, [(&v[..], &m[..]), (&w[..], &n[..])]);
        for x in [-1.0, 0.0, 0.1, 0.5, 0.77, 1.3, 1.99, 2.0, 3.0, f64::NAN] {
            let at = g.locate(x);
            let h = g.spacing_rad(at.index);
            let [a, b] = rows.eval_all(at);
            let bits = |(y, s): (f64, f64)| (y.to_bits(), s.to_bits());
            assert_eq!(bits(a), bits(hermite(&v, &m, at, h)), "{x}");
            assert_eq!(bits(b), bits(hermite(&w, &n, at, h)), "{x}");
            assert_eq!(rows.value(0, at).to_bits(), a.0.to_bits());
        }
    }

    #[test]
    fn hermite_passes_through_nodes_with_their_slopes() {
        let g = Grid::new(vec![0.0, 2.0, 4.0]);
        let v = [0.0, 1.0, 0.0];
        let m = [1.0, -0.5, 0.25];
        let (y, s) = hermite(&v, &m, g.locate(2.0), g.spacing_rad(1));
        assert!((y - 1.0).abs() < INTERP_TOL && (s + 0.5).abs() < INTERP_TOL);
        let (y, s) = hermite(&v, &m, g.locate(0.0), g.spacing_rad(0));
        assert!(y.abs() < INTERP_TOL && (s - 1.0).abs() < INTERP_TOL);
        // The slope is the derivative of the value.
        let eps = 1e-6;
        let at = |x: f64| hermite(&v, &m, g.locate(x), g.spacing_rad(g.locate(x).index));
        let fd = (at(1.3 + eps).0 - at(1.3 - eps).0) / (2.0 * eps);
        assert!((fd - at(1.3).1).abs() < 1e-8);
    }
}
