//! Extended high-gain observer for one second-order channel (DESIGN.md §2
//! and §9: seed eq. 12 with the output-injection sign corrected, extended by
//! a lumped disturbance σ after Freidovich & Khalil):
//!
//! ```text
//! η̂̇1 = η̂2 + K01 (y − η̂1) + f(y)
//! η̂̇2 = u  + σ̂ + K02 (y − η̂1)      K01 = a1/ε, K02 = γ/ε², K03 = a3/ε³
//! σ̂̇  =          K03 (y − η̂1)
//! ```
//!
//! The channel it observes is η̇1 = f(η1) + η2, η̇2 = u + σ, where σ lumps
//! whatever the model gets wrong in the rate equation (a constant error in
//! the η̇1 equation is absorbed by η̂2). With a3 = 0, σ̂ stays where it was
//! reset (zero) and this is the seed's two-state observer.
//!
//! Linear in η̂ with inputs (y, f(y), u), so it is discretised exactly
//! ([`Zoh`]); the error dynamics have the characteristic polynomial
//! s³ + K01 s² + K02 s + K03 = (s³ + a1 s² + γ s + a3)/ε³ in εs, Hurwitz
//! iff a1, γ, a3 > 0 and a1 γ > a3 (or a3 = 0 and the two-state s² + K01 s +
//! K02, a double pole at −√γ/ε for a1 = 2√γ). a = (3, 3, 1) is the triple
//! pole at −1/ε.
//!
//! **Anti-windup**: while the input the channel receives is not the one the
//! law asked for (u limited, a surface at its stop), σ̂ is frozen
//! ([`Disturbance::Hold`]) whenever it would move so as to ask for still
//! more: the observer then runs as the two-state one with σ̂ a held input,
//! discretised exactly as well.

use nalgebra::{SMatrix, SVector};

use crate::zoh::Zoh;

/// Observer tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverGains {
    pub eps_s: f64,
    pub gamma: f64,
    pub a1: f64,
    /// disturbance-estimate gain: K03 = a3/ε³ (0: no disturbance estimate)
    pub a3: f64,
}

/// Whether σ̂ follows the output error or holds its value (the two
/// discretisations).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Disturbance {
    Estimate,
    Hold,
}

impl ObserverGains {
    pub fn k01(&self) -> f64 {
        self.a1 / self.eps_s
    }
    pub fn k02(&self) -> f64 {
        self.gamma / (self.eps_s * self.eps_s)
    }
    pub fn k03(&self) -> f64 {
        self.a3 / (self.eps_s * self.eps_s * self.eps_s)
    }

    /// Why these gains do not give a stable observer, if they do not
    /// (the Routh–Hurwitz conditions of s³ + a1 s² + γ s + a3).
    pub fn unstable_because(&self) -> Option<String> {
        let (a1, gamma, a3) = (self.a1, self.gamma, self.a3);
        if !(self.eps_s > 0.0 && a1 > 0.0 && gamma > 0.0 && a3 >= 0.0) {
            return Some(format!(
                "observer needs eps > 0, a1 > 0, gamma > 0, a3 >= 0 (eps {}, a1 {a1}, gamma {gamma}, a3 {a3})",
                self.eps_s
            ));
        }
        if a1 * gamma <= a3 {
            return Some(format!(
                "observer unstable: a1 * gamma = {} must exceed a3 = {a3}",
                a1 * gamma
            ));
        }
        None
    }

    /// Continuous-time (A0, B) of [η̂1, η̂2, σ̂] with w = [y, f(y), u] and
    /// σ̂ estimated or held.
    pub fn continuous(&self, disturbance: Disturbance) -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 3>) {
        let (k1, k2) = (self.k01(), self.k02());
        let k3 = match disturbance {
            Disturbance::Estimate => self.k03(),
            Disturbance::Hold => 0.0,
        };
        #[rustfmt::skip]
        let a0 = SMatrix::<f64, 3, 3>::new(
            -k1, 1.0, 0.0,
            -k2, 0.0, 1.0,
            -k3, 0.0, 0.0,
        );
        #[rustfmt::skip]
        let b = SMatrix::<f64, 3, 3>::new(
            k1, 1.0, 0.0,
            k2, 0.0, 1.0,
            k3, 0.0, 0.0,
        );
        (a0, b)
    }
}

/// The observer state and its exact discretisations.
#[derive(Debug, Clone)]
pub struct Observer {
    gains: ObserverGains,
    dt_s: f64,
    /// σ̂ estimated
    zoh: Zoh<3, 3>,
    /// σ̂ held (anti-windup)
    zoh_hold: Zoh<3, 3>,
    /// K02 (1/s²), kept for the law's μ2
    k02: f64,
    /// [η̂1, η̂2, σ̂]
    x: SVector<f64, 3>,
}

impl Observer {
    pub fn new(gains: ObserverGains, dt_s: f64) -> Self {
        let (a0, b) = gains.continuous(Disturbance::Estimate);
        let (a0_hold, b_hold) = gains.continuous(Disturbance::Hold);
        Self {
            gains,
            dt_s,
            zoh: Zoh::exact(&a0, &b, dt_s),
            zoh_hold: Zoh::exact(&a0_hold, &b_hold, dt_s),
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

    /// Start at η̂1, η̂2 with no disturbance estimated.
    pub fn reset(&mut self, eta1_hat: f64, eta2_hat: f64) {
        self.x = SVector::<f64, 3>::new(eta1_hat, eta2_hat, 0.0);
    }

    #[inline]
    pub fn eta1_hat(&self) -> f64 {
        self.x[0]
    }
    #[inline]
    pub fn eta2_hat(&self) -> f64 {
        self.x[1]
    }
    /// σ̂, the estimated disturbance on η̇2 (the channel's u units).
    #[inline]
    pub fn sigma_hat(&self) -> f64 {
        self.x[2]
    }
    pub fn gains(&self) -> &ObserverGains {
        &self.gains
    }
    /// [`ObserverGains::k02`] of the current gains.
    #[inline]
    pub fn k02(&self) -> f64 {
        self.k02
    }
    /// The discretisation with σ̂ estimated or held.
    pub fn discretisation(&self, disturbance: Disturbance) -> &Zoh<3, 3> {
        match disturbance {
            Disturbance::Estimate => &self.zoh,
            Disturbance::Hold => &self.zoh_hold,
        }
    }

    /// Advance one sample with the measurement `y`, the model term `f(y)` and
    /// the input `u` the channel received, all held over the sample.
    /// `unmet` is what the law asked for less what the channel received
    /// (zero while nothing limits it): σ̂ moves only where that shrinks the
    /// demand (u = u_bs − σ̂, so a positive `unmet` lets σ̂ rise only), and
    /// is held otherwise — conditional integration, which cannot lock σ̂
    /// at a value that keeps the channel saturated.
    #[inline]
    pub fn update(&mut self, y: f64, f_y: f64, u: f64, unmet: f64) {
        let w = SVector::<f64, 3>::new(y, f_y, u);
        let estimated = self.zoh.step(&self.x, &w);
        let winds_up = (estimated[2] - self.x[2]) * unmet < 0.0;
        self.x = if winds_up {
            self.zoh_hold.step(&self.x, &w)
        } else {
            estimated
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The seed's observer (γ 1, a1 2, ε 0.001) with no disturbance estimate.
    const SEED: ObserverGains = ObserverGains {
        eps_s: 0.001,
        gamma: 1.0,
        a1: 2.0,
        a3: 0.0,
    };

    /// The design's extended observer: a = (3, 3, 1), a triple pole at −1/ε.
    const TRIPLE: ObserverGains = ObserverGains {
        eps_s: 0.001,
        gamma: 3.0,
        a1: 3.0,
        a3: 1.0,
    };

    /// True channel: η̇1 = η2 + f(η1), η̇2 = u + σ with f = −2 η1, integrated
    /// with RK4 over the observer's step subdivided 10×.
    fn truth_step(eta: [f64; 2], u: f64, sigma: f64, dt: f64) -> [f64; 2] {
        let d = |e: [f64; 2]| [e[1] - 2.0 * e[0], u + sigma];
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
            ..SEED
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
            obs.update(eta[0], f, u, 0.0);
            eta = truth_step(eta, u, 0.0, dt);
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
        assert_eq!(obs.sigma_hat(), 0.0, "a3 = 0 estimates no disturbance");
    }

    /// A constant disturbance on η̇2 the observer is not told about: σ̂
    /// converges to it and η̂2 to the true rate; the two-state observer
    /// (a3 = 0) is left with a rate error of K01 σ/K02 instead.
    #[test]
    fn a_constant_disturbance_is_estimated() {
        let sigma = 0.7;
        let dt = 1e-4;
        let run = |gains: ObserverGains| {
            let mut obs = Observer::new(gains, dt);
            let mut eta = [0.1, 0.2];
            obs.reset(eta[0], eta[1]);
            let mut t: f64 = 0.0;
            for _ in 0..10_000 {
                let u = t.sin();
                obs.update(eta[0], -2.0 * eta[0], u, 0.0);
                eta = truth_step(eta, u, sigma, dt);
                t += dt;
            }
            (
                obs.sigma_hat(),
                obs.eta2_hat() - eta[1],
                obs.eta1_hat() - eta[0],
            )
        };
        // 1 s = 50 ε: the triple pole at −1/ε has long settled; what remains
        // is the O(dt) effect of holding the inputs over a sample.
        let extended = ObserverGains {
            eps_s: 0.02,
            ..TRIPLE
        };
        let (sigma_hat, e2, e1) = run(extended);
        const SIGMA_TOL: f64 = 1e-2;
        const RATE_TOL: f64 = 1e-3;
        assert!(
            (sigma_hat - sigma).abs() < SIGMA_TOL,
            "σ̂ {sigma_hat} vs σ {sigma}"
        );
        assert!(e2.abs() < RATE_TOL, "η̂2 error {e2}");
        assert!(e1.abs() < RATE_TOL, "η̂1 error {e1}");

        let two_state = ObserverGains {
            a3: 0.0,
            ..extended
        };
        let (sigma_hat, e2, _) = run(two_state);
        assert_eq!(sigma_hat, 0.0);
        // the steady rate error of the two-state observer (ė = 0 in
        // ė1 = e2 − K01 e1, ė2 = σ − K02 e1): η2 − η̂2 = K01 σ / K02
        let expected = two_state.k01() * sigma / two_state.k02();
        assert!(
            (-e2 - expected).abs() < 0.05 * expected,
            "two-state rate error {e2}, K01 σ/K02 = {expected}"
        );
    }

    /// Limited, σ̂ moves only where it shrinks the unmet demand, and held it
    /// keeps its value and still drives η̂2.
    #[test]
    fn a_limited_channel_holds_the_disturbance_estimate_against_windup() {
        let gains = ObserverGains {
            eps_s: 0.02,
            ..TRIPLE
        };
        let dt = 2.5e-3;
        let mut obs = Observer::new(gains, dt);
        obs.reset(0.0, 0.0);
        // y stays at 0 while the model says u = 1 should move it: σ̂ falls
        for _ in 0..100 {
            obs.update(0.0, 0.0, 1.0, 0.0);
        }
        let held = obs.sigma_hat();
        assert!(held < -0.1, "σ̂ fell while estimating: {held}");
        // the channel got less than asked (unmet > 0): σ̂ may not fall
        // further, which would ask for more still
        const HOLD_TOL: f64 = 1e-12;
        for _ in 0..100 {
            obs.update(0.0, 0.0, 1.0, 2.0);
            assert!(obs.sigma_hat() >= held - HOLD_TOL, "σ̂ wound up");
        }
        assert!((obs.sigma_hat() - held).abs() < HOLD_TOL);
        // but it may rise, towards asking for less
        for _ in 0..100 {
            obs.update(0.5, 0.0, 0.0, 2.0);
        }
        assert!(
            obs.sigma_hat() > held + 0.1,
            "σ̂ {} vs held {held}",
            obs.sigma_hat()
        );
        // Held and at rest (y = η̂1, u + σ̂ = 0, f = −η̂2) nothing moves: σ̂
        // is an input of the two-state part.
        let mut obs = Observer::new(gains, dt);
        obs.reset(0.0, 0.0);
        for _ in 0..100 {
            obs.update(0.0, 0.0, 1.0, 0.0);
        }
        let sigma = obs.sigma_hat();
        let x0 = [obs.eta1_hat(), obs.eta2_hat()];
        let rest = obs.discretisation(Disturbance::Hold).step(
            &SVector::<f64, 3>::new(x0[0], x0[1], sigma),
            &SVector::<f64, 3>::new(x0[0], -x0[1], -sigma),
        );
        const REST_TOL: f64 = 1e-9;
        assert!((rest[0] - x0[0]).abs() < REST_TOL);
        assert!((rest[1] - x0[1]).abs() < REST_TOL);
        assert!((rest[2] - sigma).abs() < REST_TOL);
    }

    /// The Routh–Hurwitz check agrees with the eigenvalues of A0.
    #[test]
    fn the_stability_check_agrees_with_the_poles() {
        for a1 in [0.5, 1.0, 2.0, 3.0] {
            for gamma in [0.5, 1.0, 3.0] {
                for a3 in [0.1, 0.4, 0.9, 2.2, 5.0] {
                    let g = ObserverGains {
                        eps_s: 0.05,
                        gamma,
                        a1,
                        a3,
                    };
                    let (a0, _) = g.continuous(Disturbance::Estimate);
                    let stable = a0.complex_eigenvalues().iter().all(|l| l.re < 0.0);
                    assert_eq!(
                        g.unstable_because().is_none(),
                        stable,
                        "a1 {a1} gamma {gamma} a3 {a3}"
                    );
                }
            }
        }
    }

    #[test]
    fn exact_form_is_stable_at_100_hz_and_euler_is_not() {
        let dt = 0.01;
        let (a0, b) = TRIPLE.continuous(Disturbance::Estimate);
        let exact = Zoh::exact(&a0, &b, dt);
        let euler = Zoh::forward_euler(&a0, &b, dt);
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
        let mut x_exact = SVector::<f64, 3>::new(1e-3, 0.0, 0.0);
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
        for g in [SEED, TRIPLE] {
            let (a0, _) = g.continuous(Disturbance::Estimate);
            let flipped =
                SMatrix::<f64, 3, 3>::from_fn(|i, j| if j == 0 { -a0[(i, 0)] } else { a0[(i, j)] });
            let eig = a0.complex_eigenvalues();
            // the seed's two-state observer leaves σ̂ a pole at zero
            assert!(eig.iter().all(|l| l.re <= 0.0), "corrected form: {eig:?}");
            let eig = flipped.complex_eigenvalues();
            assert!(eig.iter().any(|l| l.re > 0.0), "seed form: {eig:?}");
        }
    }
}
