//! High-gain observer for one second-order channel (DESIGN.md §2, seed
//! eq. 12 with the output-injection sign corrected):
//!
//! ```text
//! η̂̇1 = η̂2 + K01 (y − η̂1) + f(y)
//! η̂̇2 = u  + K02 (y − η̂1)          K01 = a1/ε, K02 = γ/ε²
//! ```
//!
//! Linear in η̂ with inputs (y, f(y), u), so it is discretised exactly
//! ([`Zoh2`]); the error dynamics have the characteristic polynomial
//! s² + K01 s + K02 (a double pole at −√γ/ε for a1 = 2√γ).

use nalgebra::{SMatrix, SVector};

use crate::zoh::Zoh2;

/// Observer tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverGains {
    pub eps_s: f64,
    pub gamma: f64,
    pub a1: f64,
}

impl ObserverGains {
    pub fn k01(&self) -> f64 {
        self.a1 / self.eps_s
    }
    pub fn k02(&self) -> f64 {
        self.gamma / (self.eps_s * self.eps_s)
    }

    /// Continuous-time (A0, B) with w = [y, f(y), u].
    pub fn continuous(&self) -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 3>) {
        let (k1, k2) = (self.k01(), self.k02());
        let a0 = SMatrix::<f64, 2, 2>::new(-k1, 1.0, -k2, 0.0);
        let b = SMatrix::<f64, 2, 3>::new(k1, 1.0, 0.0, k2, 0.0, 1.0);
        (a0, b)
    }
}

/// The observer state and its exact discretisation.
#[derive(Debug, Clone)]
pub struct Observer {
    gains: ObserverGains,
    dt_s: f64,
    zoh: Zoh2<3>,
    /// K02 (1/s²), kept for the law's μ2
    k02: f64,
    /// [η̂1, η̂2]
    x: SVector<f64, 2>,
}

impl Observer {
    pub fn new(gains: ObserverGains, dt_s: f64) -> Self {
        let (a0, b) = gains.continuous();
        Self {
            gains,
            dt_s,
            zoh: Zoh2::exact(&a0, &b, dt_s),
            k02: gains.k02(),
            x: SVector::zeros(),
        }
    }

    /// Change gains or sample time; the discretisation is recomputed only
    /// when something changed. The state is kept.
    pub fn retune(&mut self, gains: ObserverGains, dt_s: f64) {
        if gains != self.gains || dt_s != self.dt_s {
            let x = self.x;
            *self = Self::new(gains, dt_s);
            self.x = x;
        }
    }

    pub fn reset(&mut self, eta1_hat: f64, eta2_hat: f64) {
        self.x = SVector::<f64, 2>::new(eta1_hat, eta2_hat);
    }

    #[inline]
    pub fn eta1_hat(&self) -> f64 {
        self.x[0]
    }
    #[inline]
    pub fn eta2_hat(&self) -> f64 {
        self.x[1]
    }
    pub fn gains(&self) -> &ObserverGains {
        &self.gains
    }
    /// [`ObserverGains::k02`] of the current gains.
    #[inline]
    pub fn k02(&self) -> f64 {
        self.k02
    }
    pub fn discretisation(&self) -> &Zoh2<3> {
        &self.zoh
    }

    /// Advance one sample with the measurement `y`, the model term `f(y)` and
    /// the applied input `u`, all held over the sample.
    #[inline]
    pub fn update(&mut self, y: f64, f_y: f64, u: f64) {
        self.x = self.zoh.step(&self.x, &SVector::<f64, 3>::new(y, f_y, u));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEED: ObserverGains = ObserverGains {
        eps_s: 0.001,
        gamma: 1.0,
        a1: 2.0,
    };

    /// True channel: η̇1 = η2 + f(η1), η̇2 = u with f = −2 η1 and u = sin t,
    /// integrated with RK4 at the observer's own step subdivided 100×.
    fn truth_step(eta: [f64; 2], u: f64, dt: f64) -> [f64; 2] {
        let d = |e: [f64; 2]| [e[1] - 2.0 * e[0], u];
        let n = 10;
        let h = dt / n as f64;
        let mut e = eta;
        for _ in 0..n {
            let k1 = d(e);
            let k2 = d([e[0] + 0.5 * h * k1[0], e[1] + 0.5 * h * k1[1]]);
            let k3 = d([e[0] + 0.5 * h * k2[0], e[1] + 0.5 * h * k2[1]]);
            let k4 = d([e[0] + h * k3[0], e[1] + h * k3[1]]);
            e[0] += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
            e[1] += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
        }
        e
    }

    /// With the linear f = −2 η1 evaluated at the (exact) measurement, the
    /// estimation error obeys ė = A0 e exactly, so its sampled norm follows
    /// the double pole: |e(t)| ≈ c (1 + ω t) e^{−ω t}, ω = √γ/ε.
    #[test]
    fn error_decays_at_the_rate_of_its_poles() {
        let gains = ObserverGains {
            eps_s: 0.01,
            gamma: 1.0,
            a1: 2.0,
        };
        // dt ≪ ε so that holding y over a sample is a small effect
        let dt = 1e-4;
        let mut obs = Observer::new(gains, dt);
        let mut eta = [0.1, 0.5];
        obs.reset(eta[0], 0.0); // η2 unknown: initial error 0.5 on the rate
        let omega = gains.gamma.sqrt() / gains.eps_s; // 100 rad/s
        let mut errs = Vec::new();
        let mut t: f64 = 0.0;
        for _ in 0..2000 {
            let u = t.sin();
            let f = -2.0 * eta[0];
            obs.update(eta[0], f, u);
            eta = truth_step(eta, u, dt);
            t += dt;
            errs.push((t, obs.eta2_hat() - eta[1]));
        }
        // The e2 component of exp(A0 t) e0 with e0 = [0, −0.5]:
        // e1 = −0.5 t e^{−ω t}, e2 = ė1 + K01 e1 = −0.5 (1 + ω t) e^{−ω t}.
        const REL_TOL: f64 = 0.02;
        for &(t, e2) in errs.iter().filter(|(t, _)| *t > 0.005 && *t < 0.0095) {
            let expected = -0.5 * (1.0 + omega * t) * (-omega * t).exp();
            assert!(
                (e2 - expected).abs() <= REL_TOL * 0.5 * (-omega * t).exp() + 1e-9,
                "t={t}: e2={e2}, poles predict {expected}"
            );
        }
        // After 20 time constants only the O(dt) effect of holding f(y)
        // over a sample remains (about dt/2 · |ḟ| ≈ 3e-4 here).
        const HOLD_ERROR_BOUND: f64 = 1e-3;
        let last = errs.last().unwrap().1.abs();
        assert!(last < HOLD_ERROR_BOUND, "error after 0.2 s: {last}");
    }

    #[test]
    fn exact_form_is_stable_at_100_hz_and_euler_is_not() {
        let dt = 0.01;
        let (a0, b) = SEED.continuous();
        let exact = Zoh2::exact(&a0, &b, dt);
        let euler = Zoh2::forward_euler(&a0, &b, dt);
        assert!(
            exact.spectral_radius() < 1.0,
            "exact: {}",
            exact.spectral_radius()
        );
        assert!(
            euler.spectral_radius() > 1.0,
            "euler: {}",
            euler.spectral_radius()
        );

        // And in simulation: a 1e-3 initial error vanishes with the exact
        // form, and explodes with Euler.
        let mut x_exact = SVector::<f64, 2>::new(1e-3, 0.0);
        let mut x_euler = x_exact;
        let zero = SVector::<f64, 3>::zeros();
        for _ in 0..100 {
            x_exact = exact.step(&x_exact, &zero);
            x_euler = euler.step(&x_euler, &zero);
        }
        assert!(x_exact.norm() < 1e-9);
        assert!(x_euler.norm() > 1e3);
    }

    /// The seed's printed injection, K0 (ŷ − y), makes A0 = A + K0 C, whose
    /// poles are in the right half plane: the sign is not a convention.
    #[test]
    fn the_seed_sign_would_be_unstable() {
        let (a0, _) = SEED.continuous();
        let eig = a0.complex_eigenvalues();
        assert!(eig.iter().all(|l| l.re < 0.0), "corrected form: {eig:?}");
        let flipped = SMatrix::<f64, 2, 2>::new(SEED.k01(), 1.0, SEED.k02(), 0.0);
        let eig = flipped.complex_eigenvalues();
        assert!(eig.iter().any(|l| l.re > 0.0), "seed form: {eig:?}");
    }
}
