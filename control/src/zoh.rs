//! Exact zero-order-hold discretisation of a linear system ẋ = A x + B w
//! with N states and M inputs, for the observer (three states) and the
//! reference prefilter (two).
//!
//! `exp([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]` gives
//! x[k+1] = Ad x[k] + Bd w[k] with w held over the sample. It is computed once
//! per parameter change, never in the loop.

use nalgebra::{DMatrix, SMatrix, SVector};

/// x[k+1] = Ad x[k] + Bd w[k] for an `N`-state system with `M` inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zoh<const N: usize, const M: usize> {
    pub ad: SMatrix<f64, N, N>,
    pub bd: SMatrix<f64, N, M>,
}

impl<const N: usize, const M: usize> Zoh<N, M> {
    /// Discretise `ẋ = a x + b w` exactly for the sample time `dt_s`.
    pub fn exact(a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, M>, dt_s: f64) -> Self {
        let mut aug = DMatrix::<f64>::zeros(N + M, N + M);
        for i in 0..N {
            for j in 0..N {
                aug[(i, j)] = a[(i, j)] * dt_s;
            }
            for j in 0..M {
                aug[(i, N + j)] = b[(i, j)] * dt_s;
            }
        }
        let e = aug.exp();
        let ad = SMatrix::<f64, N, N>::from_fn(|i, j| e[(i, j)]);
        let bd = SMatrix::<f64, N, M>::from_fn(|i, j| e[(i, N + j)]);
        Self { ad, bd }
    }

    /// Forward Euler, `Ad = I + A dt`, `Bd = B dt`: kept only so tests can
    /// show why the exact form is needed.
    pub fn forward_euler(a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, M>, dt_s: f64) -> Self {
        Self {
            ad: SMatrix::<f64, N, N>::identity() + a * dt_s,
            bd: b * dt_s,
        }
    }

    #[inline]
    pub fn step(&self, x: &SVector<f64, N>, w: &SVector<f64, M>) -> SVector<f64, N> {
        self.ad * x + self.bd * w
    }

    /// Spectral radius of Ad (stable when < 1).
    pub fn spectral_radius(&self) -> f64 {
        DMatrix::from_fn(N, N, |i, j| self.ad[(i, j)])
            .complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_closed_form_of_a_double_integrator() {
        // ẋ1 = x2, ẋ2 = w: Ad = [[1, T], [0, 1]], Bd = [T²/2, T].
        let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, 0.0, 0.0);
        let b = SMatrix::<f64, 2, 1>::new(0.0, 1.0);
        let t = 0.01;
        let z = Zoh::exact(&a, &b, t);
        const TOL: f64 = 1e-14;
        assert!((z.ad - SMatrix::<f64, 2, 2>::new(1.0, t, 0.0, 1.0)).norm() < TOL);
        assert!((z.bd - SMatrix::<f64, 2, 1>::new(t * t / 2.0, t)).norm() < TOL);
    }

    #[test]
    fn matches_the_closed_form_of_a_triple_integrator() {
        // ẋ1 = x2, ẋ2 = x3, ẋ3 = w: Ad = [[1, T, T²/2], [0, 1, T], [0, 0, 1]],
        // Bd = [T³/6, T²/2, T].
        let a = SMatrix::<f64, 3, 3>::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
        let b = SMatrix::<f64, 3, 1>::new(0.0, 0.0, 1.0);
        let t = 0.01;
        let z = Zoh::exact(&a, &b, t);
        const TOL: f64 = 1e-14;
        let ad = SMatrix::<f64, 3, 3>::new(1.0, t, t * t / 2.0, 0.0, 1.0, t, 0.0, 0.0, 1.0);
        let bd = SMatrix::<f64, 3, 1>::new(t * t * t / 6.0, t * t / 2.0, t);
        assert!((z.ad - ad).norm() < TOL);
        assert!((z.bd - bd).norm() < TOL);
    }
}
