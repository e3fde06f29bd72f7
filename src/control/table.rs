//! One-dimensional tables for the controller's model: linear interpolation
//! for effectiveness and moment data, and a natural cubic spline where the
//! law needs a smooth derivative (C_L(α) and its slope f'(α)).

/// Piecewise-linear table on a strictly increasing grid, held constant
/// beyond its ends.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    x: Vec<f64>,
    y: Vec<f64>,
}

/// Why a table was refused.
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

fn validate(x: &[f64], y: &[f64]) -> Result<(), TableError> {
    if x.len() != y.len() {
        return Err(TableError::Length(x.len(), y.len()));
    }
    if x.len() < 2 {
        return Err(TableError::TooShort);
    }
    if let Some(i) = x.iter().chain(y.iter()).position(|v| !v.is_finite()) {
        return Err(TableError::NotFinite(i % x.len()));
    }
    if let Some(i) = x.windows(2).position(|w| w[1] <= w[0]) {
        return Err(TableError::NotIncreasing(i + 1));
    }
    Ok(())
}

/// Index of the interval holding `x` (clamped), for a grid of ≥ 2 points:
/// the `i` with `grid[i] <= x < grid[i + 1]`, `0` at or below the first
/// point and `n − 2` at or above the last (NaN gives 0).
///
/// The airframe grids are uniform in degrees, so the guess from the mean
/// spacing is the interval or its neighbour: the two correcting walks make
/// the result exactly the binary search's for any strictly increasing grid,
/// at O(1) for the (near-)uniform ones the loop sees.
#[inline]
pub fn interval(grid: &[f64], x: f64) -> usize {
    interval_scaled(grid, x, intervals_per_unit(grid))
}

/// (n − 1)/(last − first) of a grid: the guess's scale in [`interval_scaled`].
pub fn intervals_per_unit(grid: &[f64]) -> f64 {
    let n = grid.len();
    (n - 1) as f64 / (grid[n - 1] - grid[0])
}

/// [`interval`] with the grid's [`intervals_per_unit`] kept by the caller:
/// the guess is then a multiply, not a divide on the loop's critical path.
/// Any positive scale gives the same interval (the walks settle it); a good
/// one gives it at once.
#[inline]
pub fn interval_scaled(grid: &[f64], x: f64, intervals_per_unit: f64) -> usize {
    let n = grid.len();
    let (first, last) = (grid[0], grid[n - 1]);
    if x <= first {
        return 0;
    }
    if x >= last {
        return n - 2;
    }
    // first < x < last: `as` saturates, and takes NaN to 0, where neither
    // walk moves; to u32, a third of the instructions of a saturating
    // f64 → u64 on x86-64, and no grid has 2³² points
    let guess = ((x - first) * intervals_per_unit) as u32 as usize;
    let mut i = guess.min(n - 2);
    while grid[i] > x {
        i -= 1;
    }
    while grid[i + 1] <= x {
        i += 1;
    }
    i
}

impl Table {
    /// # Errors
    /// Mismatched lengths, fewer than two points, a non-increasing grid or a
    /// non-finite entry.
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<Self, TableError> {
        validate(&x, &y)?;
        Ok(Self { x, y })
    }

    /// A table whose value is `v` everywhere.
    pub fn constant(v: f64) -> Self {
        Self {
            x: vec![0.0, 1.0],
            y: vec![v, v],
        }
    }

    pub fn scaled(&self, k: f64) -> Self {
        Self {
            x: self.x.clone(),
            y: self.y.iter().map(|v| v * k).collect(),
        }
    }

    /// The grid points.
    pub fn grid(&self) -> &[f64] {
        &self.x
    }

    /// The values at the grid points.
    pub fn values(&self) -> &[f64] {
        &self.y
    }

    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let x = x.clamp(self.x[0], self.x[self.x.len() - 1]);
        let i = interval(&self.x, x);
        let t = (x - self.x[i]) / (self.x[i + 1] - self.x[i]);
        self.y[i] + t * (self.y[i + 1] - self.y[i])
    }
}

/// `N` tables on one shared, strictly increasing grid, interpolated
/// linearly with a single interval search (held constant beyond the ends).
#[derive(Debug, Clone, PartialEq)]
pub struct GridTables<const N: usize> {
    x: Vec<f64>,
    y: [Vec<f64>; N],
}

impl<const N: usize> GridTables<N> {
    /// # Errors
    /// As [`Table::new`], for the first column that fails.
    pub fn new(x: Vec<f64>, y: [Vec<f64>; N]) -> Result<Self, (usize, TableError)> {
        for (i, col) in y.iter().enumerate() {
            validate(&x, col).map_err(|e| (i, e))?;
        }
        Ok(Self { x, y })
    }

    /// Every column scaled by its factor.
    pub fn scaled(&self, k: &[f64; N]) -> Self {
        let mut out = self.clone();
        for (col, k) in out.y.iter_mut().zip(k) {
            col.iter_mut().for_each(|v| *v *= k);
        }
        out
    }

    /// The shared grid points.
    pub fn grid(&self) -> &[f64] {
        &self.x
    }

    /// Column `c`'s values at the grid points.
    pub fn column(&self, c: usize) -> &[f64] {
        &self.y[c]
    }

    /// All N values at `x`.
    #[inline]
    pub fn eval(&self, x: f64) -> [f64; N] {
        let x = x.clamp(self.x[0], self.x[self.x.len() - 1]);
        let i = interval(&self.x, x);
        let t = (x - self.x[i]) / (self.x[i + 1] - self.x[i]);
        std::array::from_fn(|c| self.y[c][i] + t * (self.y[c][i + 1] - self.y[c][i]))
    }
}

/// A C¹ piecewise cubic through the table points, in Hermite form (node
/// values and node slopes): either a natural cubic spline (slopes from the C²
/// condition, zero end curvature) or a Hermite curve through slopes the data
/// give. Outside the grid it continues linearly with the end slopes, so value
/// and derivative are continuous everywhere.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    x: Vec<f64>,
    y: Vec<f64>,
    /// dy/dx at the knots
    d: Vec<f64>,
}

impl Spline {
    /// Natural cubic spline.
    ///
    /// # Errors
    /// As [`Table::new`].
    pub fn natural(x: Vec<f64>, y: Vec<f64>) -> Result<Self, TableError> {
        validate(&x, &y)?;
        let n = x.len();
        // second derivatives m (m0 = m_{n-1} = 0) from the tridiagonal
        // system, by the Thomas algorithm
        let mut m = vec![0.0; n];
        if n > 2 {
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 1..n - 1 {
                let h0 = x[i] - x[i - 1];
                let h1 = x[i + 1] - x[i];
                let rhs = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
                let denom = 2.0 * (h0 + h1) - h0 * c[i - 1];
                c[i] = h1 / denom;
                d[i] = (rhs - h0 * d[i - 1]) / denom;
            }
            for i in (1..n - 1).rev() {
                m[i] = d[i] - c[i] * m[i + 1];
            }
        }
        // knot slopes of that spline
        let slopes = (0..n)
            .map(|i| {
                if i + 1 < n {
                    let h = x[i + 1] - x[i];
                    (y[i + 1] - y[i]) / h - h * (2.0 * m[i] + m[i + 1]) / 6.0
                } else {
                    let h = x[i] - x[i - 1];
                    (y[i] - y[i - 1]) / h + h * (m[i - 1] + 2.0 * m[i]) / 6.0
                }
            })
            .collect();
        Ok(Self { x, y, d: slopes })
    }

    /// Cubic Hermite through the values `y` with the slopes `d` at the knots.
    ///
    /// # Errors
    /// As [`Table::new`], for `y` or `d`.
    pub fn hermite(x: Vec<f64>, y: Vec<f64>, d: Vec<f64>) -> Result<Self, TableError> {
        validate(&x, &y)?;
        validate(&x, &d)?;
        Ok(Self { x, y, d })
    }

    pub fn scaled(&self, k: f64) -> Self {
        Self {
            x: self.x.clone(),
            y: self.y.iter().map(|v| v * k).collect(),
            d: self.d.iter().map(|v| v * k).collect(),
        }
    }

    /// The knots.
    pub fn grid(&self) -> &[f64] {
        &self.x
    }

    /// The values at the knots.
    pub fn values(&self) -> &[f64] {
        &self.y
    }

    /// The slopes dy/dx at the knots.
    pub fn slopes(&self) -> &[f64] {
        &self.d
    }

    /// (value, first derivative) at `x`.
    #[inline]
    pub fn eval(&self, x: f64) -> (f64, f64) {
        let n = self.x.len();
        if x < self.x[0] {
            return self.end(false).eval(x);
        }
        if x > self.x[n - 1] {
            return self.end(true).eval(x);
        }
        let i = interval(&self.x, x);
        let h = self.x[i + 1] - self.x[i];
        let t = (x - self.x[i]) / h;
        hermite(
            t,
            h,
            [self.y[i], self.y[i + 1]],
            [self.d[i] * h, self.d[i + 1] * h],
        )
    }

    /// The tangent line the spline continues along below its first knot
    /// (`last` false) or above its last.
    #[inline]
    pub(crate) fn end(&self, last: bool) -> SplineEnd {
        let k = if last { self.x.len() - 1 } else { 0 };
        SplineEnd {
            x: self.x[k],
            y: self.y[k],
            d: self.d[k],
        }
    }
}

/// Where a [`Spline`] continues linearly: y + d (x − x_end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SplineEnd {
    pub x: f64,
    pub y: f64,
    pub d: f64,
}

impl SplineEnd {
    #[inline]
    pub fn eval(&self, x: f64) -> (f64, f64) {
        (self.y + self.d * (x - self.x), self.d)
    }
}

/// (value, derivative) of one cubic Hermite piece of width `h` at the
/// fraction `t`, from the end values `y` and the end slopes times the width
/// `m` (the one formula of [`Spline::eval`] and the controller's compiled
/// tables, so both round alike).
#[inline]
pub(crate) fn hermite(t: f64, h: f64, y: [f64; 2], m: [f64; 2]) -> (f64, f64) {
    let ([y0, y1], [m0, m1]) = (y, m);
    let t2 = t * t;
    let t3 = t2 * t;
    let v = (2.0 * t3 - 3.0 * t2 + 1.0) * y0
        + (t3 - 2.0 * t2 + t) * m0
        + (-2.0 * t3 + 3.0 * t2) * y1
        + (t3 - t2) * m1;
    let dv = ((6.0 * t2 - 6.0 * t) * y0
        + (3.0 * t2 - 4.0 * t + 1.0) * m0
        + (-6.0 * t2 + 6.0 * t) * y1
        + (3.0 * t2 - 2.0 * t) * m1)
        / h;
    (v, dv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_reproduces_a_cubic_free_of_end_curvature_and_its_slope() {
        // A linear function is reproduced exactly by a natural spline.
        let x: Vec<f64> = (0..10).map(|i| i as f64 * 0.3).collect();
        let y: Vec<f64> = x.iter().map(|v| 2.0 * v - 1.0).collect();
        let s = Spline::natural(x, y).unwrap();
        for k in 0..50 {
            let xv = -0.5 + k as f64 * 0.08;
            let (v, d) = s.eval(xv);
            assert!((v - (2.0 * xv - 1.0)).abs() < 1e-12 && (d - 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn spline_slope_matches_a_fine_difference_of_its_value() {
        let x: Vec<f64> = (0..12).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = x.iter().map(|v| (3.0 * v).sin()).collect();
        let s = Spline::natural(x, y).unwrap();
        let h = 1e-6;
        for k in 1..100 {
            let xv = k as f64 * 0.011;
            let fd = (s.eval(xv + h).0 - s.eval(xv - h).0) / (2.0 * h);
            assert!((fd - s.eval(xv).1).abs() < 1e-6, "at {xv}");
            // and it interpolates sin(3x) well inside the grid
            assert!((s.eval(xv).0 - (3.0 * xv).sin()).abs() < 5e-3);
        }
    }

    #[test]
    fn hermite_passes_through_values_and_slopes() {
        let s = Spline::hermite(
            vec![0.0, 1.0, 3.0],
            vec![1.0, 2.0, 0.0],
            vec![0.5, -1.0, 2.0],
        )
        .unwrap();
        for (x, y, d) in [(0.0, 1.0, 0.5), (1.0, 2.0, -1.0), (3.0, 0.0, 2.0)] {
            let (v, dv) = s.eval(x);
            assert!(
                (v - y).abs() < 1e-12 && (dv - d).abs() < 1e-12,
                "at {x}: {v}, {dv}"
            );
        }
    }

    /// The natural spline's knot slopes make it C²: the second derivative
    /// (by difference of slopes) agrees from both sides of an inner knot.
    #[test]
    fn natural_spline_is_twice_continuously_differentiable() {
        let x: Vec<f64> = vec![0.0, 0.4, 1.0, 1.3, 2.0];
        let y: Vec<f64> = vec![0.0, 1.0, -0.5, 0.2, 0.0];
        let s = Spline::natural(x.clone(), y).unwrap();
        let h = 1e-5;
        for &k in &x[1..4] {
            let left = (s.eval(k - h).1 - s.eval(k - 2.0 * h).1) / h;
            let right = (s.eval(k + 2.0 * h).1 - s.eval(k + h).1) / h;
            assert!(
                (left - right).abs() < 1e-3 * (1.0 + left.abs()),
                "at {k}: {left} vs {right}"
            );
        }
    }

    #[test]
    fn bad_grids_are_refused() {
        assert_eq!(
            Table::new(vec![0.0, 1.0, 1.0], vec![0.0; 3]),
            Err(TableError::NotIncreasing(2))
        );
        assert_eq!(Table::new(vec![0.0], vec![0.0]), Err(TableError::TooShort));
        assert!(Spline::natural(vec![0.0, 1.0], vec![0.0, f64::NAN]).is_err());
        assert!(Spline::hermite(vec![0.0, 1.0], vec![0.0, 1.0], vec![0.0]).is_err());
    }

    /// The O(1) search gives the binary search's interval everywhere: at
    /// and next to every node, between nodes, outside the grid, for uniform,
    /// uneven and two-point grids.
    #[test]
    fn interval_is_the_binary_search_interval() {
        let binary = |grid: &[f64], x: f64| {
            let n = grid.len();
            if x <= grid[0] {
                0
            } else if x >= grid[n - 1] {
                n - 2
            } else {
                grid.partition_point(|g| *g <= x)
                    .saturating_sub(1)
                    .min(n - 2)
            }
        };
        let uniform_deg: Vec<f64> = (0..29)
            .map(|i| (-10.0 + 2.5 * i as f64).to_radians())
            .collect();
        let uneven = vec![-1.0, -0.2, 0.0, 0.05, 0.9, 1.0, 3.5];
        let two = vec![0.0, 1.0];
        for grid in [&uniform_deg, &uneven, &two] {
            let mut xs = vec![f64::NAN, -10.0, 10.0];
            for w in grid.windows(2) {
                for k in 0..=8 {
                    xs.push(w[0] + (w[1] - w[0]) * k as f64 / 8.0);
                }
            }
            for &g in grid.iter() {
                xs.extend([g, g.next_down(), g.next_up()]);
            }
            let k = intervals_per_unit(grid);
            for x in xs {
                assert_eq!(interval(grid, x), binary(grid, x), "x = {x} on {grid:?}");
                // a poor guess only costs steps
                for scale in [0.37 * k, 3.0 * k, 1e-9] {
                    assert_eq!(interval_scaled(grid, x, scale), binary(grid, x));
                }
            }
        }
    }

    #[test]
    fn linear_table_interpolates_and_holds_its_ends() {
        let t = Table::new(vec![0.0, 1.0, 2.0], vec![0.0, 10.0, 0.0]).unwrap();
        assert_eq!(t.eval(0.5), 5.0);
        assert_eq!(t.eval(1.5), 5.0);
        assert_eq!(t.eval(-1.0), 0.0);
        assert_eq!(t.eval(3.0), 0.0);
    }
}
