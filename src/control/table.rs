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

/// Index of the interval holding `x` (clamped), for a grid of ≥ 2 points.
#[inline]
fn interval(grid: &[f64], x: f64) -> usize {
    let n = grid.len();
    if x <= grid[0] {
        return 0;
    }
    if x >= grid[n - 1] {
        return n - 2;
    }
    // grids here have ~30 points: binary search is plenty
    grid.partition_point(|g| *g <= x)
        .saturating_sub(1)
        .min(n - 2)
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

    /// All N values at `x`.
    #[inline]
    pub fn eval(&self, x: f64) -> [f64; N] {
        let x = x.clamp(self.x[0], self.x[self.x.len() - 1]);
        let i = interval(&self.x, x);
        let t = (x - self.x[i]) / (self.x[i + 1] - self.x[i]);
        std::array::from_fn(|c| self.y[c][i] + t * (self.y[c][i + 1] - self.y[c][i]))
    }
}

/// Natural cubic spline through the table points: C² inside the grid,
/// continued linearly with the end slopes outside it, so value and
/// derivative are continuous everywhere.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    x: Vec<f64>,
    y: Vec<f64>,
    /// second derivatives at the knots
    m: Vec<f64>,
}

impl Spline {
    /// # Errors
    /// As [`Table::new`].
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<Self, TableError> {
        validate(&x, &y)?;
        let n = x.len();
        let mut m = vec![0.0; n];
        if n > 2 {
            // Tridiagonal system for the natural spline (m0 = m_{n-1} = 0),
            // solved by the Thomas algorithm.
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 1..n - 1 {
                let h0 = x[i] - x[i - 1];
                let h1 = x[i + 1] - x[i];
                let a = h0;
                let b = 2.0 * (h0 + h1);
                let cc = h1;
                let rhs = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
                let denom = b - a * c[i - 1];
                c[i] = cc / denom;
                d[i] = (rhs - a * d[i - 1]) / denom;
            }
            for i in (1..n - 1).rev() {
                m[i] = d[i] - c[i] * m[i + 1];
            }
        }
        Ok(Self { x, y, m })
    }

    pub fn scaled(&self, k: f64) -> Self {
        Self {
            x: self.x.clone(),
            y: self.y.iter().map(|v| v * k).collect(),
            m: self.m.iter().map(|v| v * k).collect(),
        }
    }

    /// (value, first derivative) at `x`.
    #[inline]
    pub fn eval(&self, x: f64) -> (f64, f64) {
        let n = self.x.len();
        let (x0, xn) = (self.x[0], self.x[n - 1]);
        if x < x0 {
            let (v, d) = self.eval_inside(x0);
            return (v + d * (x - x0), d);
        }
        if x > xn {
            let (v, d) = self.eval_inside(xn);
            return (v + d * (x - xn), d);
        }
        self.eval_inside(x)
    }

    #[inline]
    fn eval_inside(&self, x: f64) -> (f64, f64) {
        let i = interval(&self.x, x);
        let h = self.x[i + 1] - self.x[i];
        let a = (self.x[i + 1] - x) / h;
        let b = (x - self.x[i]) / h;
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let (y0, y1) = (self.y[i], self.y[i + 1]);
        let v = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let d = (y1 - y0) / h + (-(3.0 * a * a - 1.0) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0;
        (v, d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_reproduces_a_cubic_free_of_end_curvature_and_its_slope() {
        // A linear function is reproduced exactly by a natural spline.
        let x: Vec<f64> = (0..10).map(|i| i as f64 * 0.3).collect();
        let y: Vec<f64> = x.iter().map(|v| 2.0 * v - 1.0).collect();
        let s = Spline::new(x, y).unwrap();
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
        let s = Spline::new(x, y).unwrap();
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
    fn bad_grids_are_refused() {
        assert_eq!(
            Table::new(vec![0.0, 1.0, 1.0], vec![0.0; 3]),
            Err(TableError::NotIncreasing(2))
        );
        assert_eq!(Table::new(vec![0.0], vec![0.0]), Err(TableError::TooShort));
        assert!(Spline::new(vec![0.0, 1.0], vec![0.0, f64::NAN]).is_err());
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
