//! Observer-backstepping law for one second-order channel η̇1 = f(η1) + η2,
//! η̇2 = u + σ, with only y = η1 measured (DESIGN.md §2, seed eqs. 14–22,
//! and §9 for the disturbance σ the extended observer estimates as σ̂):
//!
//! ```text
//! z1  = η1 − r
//! λ1  = −(f(η1) − ṙ) − c z1
//! z2  = η̂2 − λ1
//! ∂λ1/∂η1 = −f'(η1) − c
//! μ2  = K02 (y − η̂1) − (∂λ1/∂η1)(η̂2 + f(η1)) − c ṙ − r̈
//! u   = −μ2 − σ̂ − [1 + κ (∂λ1/∂η1)²] z2 − z1
//! ```
//!
//! With the observer error gone (σ̂ = σ), V2 = ½ z1² + ½ z2² has
//! V̇2 = −c z1² − [1 + κ (∂λ1/∂η1)²] z2² ≤ 0 (docs/control-law.md).

use crate::reference::Reference;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelGains {
    /// c (1/s)
    pub c: f64,
    /// nonlinear-damping weight κ
    pub kappa: f64,
}

/// What the law needs at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelInput {
    /// measured η1 (= y)
    pub y: f64,
    /// observer estimates η̂1, η̂2
    pub eta1_hat: f64,
    pub eta2_hat: f64,
    /// f(y) and f'(y) from the controller's model
    pub f: f64,
    pub f_prime: f64,
    /// the observer's disturbance estimate σ̂ (0 without one)
    pub sigma_hat: f64,
    /// K02 of the observer
    pub k02: f64,
    pub reference: Reference,
}

/// The law's intermediate signals and its (unsaturated) command, σ̂
/// already subtracted.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelLawOutput {
    pub z1: f64,
    pub z2: f64,
    pub lambda1: f64,
    pub dlambda1_deta1: f64,
    pub mu2: f64,
    pub u: f64,
}

impl ChannelLawOutput {
    /// V2 = ½ z1² + ½ z2².
    pub fn lyapunov(&self) -> f64 {
        0.5 * (self.z1 * self.z1 + self.z2 * self.z2)
    }
}

/// The law itself: stateless; the observer and the prefilter hold the state.
#[inline]
pub fn channel_law(g: &ChannelGains, i: &ChannelInput) -> ChannelLawOutput {
    let r = &i.reference;
    let z1 = i.y - r.r;
    let lambda1 = -(i.f - r.r_dot) - g.c * z1;
    let z2 = i.eta2_hat - lambda1;
    let dl = -i.f_prime - g.c;
    let mu2 = i.k02 * (i.y - i.eta1_hat) - dl * (i.eta2_hat + i.f) - g.c * r.r_dot - r.r_ddot;
    let u = -mu2 - i.sigma_hat - (1.0 + g.kappa * dl * dl) * z2 - z1;
    ChannelLawOutput {
        z1,
        z2,
        lambda1,
        dlambda1_deta1: dl,
        mu2,
        u,
    }
}

/// Seed eq. 24: u1 = c_ps (p_s_ref − p_s).
#[inline]
pub fn roll_rate_law(c_ps: f64, ps_ref: f64, ps: f64) -> f64 {
    c_ps * (ps_ref - ps)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With a perfect observer (σ̂ = σ) and constant reference, z1 and z2
    /// obey the linear closed loop ż1 = −c z1 + z2, ż2 = −z1 − k z2 whatever
    /// f and the disturbance σ on η̇2 are.
    #[test]
    fn closed_loop_error_dynamics_are_the_designed_ones() {
        const SIGMA: f64 = 3.0;
        let g = ChannelGains { c: 3.0, kappa: 0.5 };
        let f = |x: f64| -2.0 * x + 0.5 * x * x;
        let fp = |x: f64| -2.0 + x;
        let (mut x1, mut x2) = (0.3, -0.4);
        let r = Reference {
            r: 0.1,
            r_dot: 0.0,
            r_ddot: 0.0,
        };
        let dt = 1e-5;
        for _ in 0..1000 {
            let out = channel_law(
                &g,
                &ChannelInput {
                    y: x1,
                    eta1_hat: x1,
                    eta2_hat: x2,
                    f: f(x1),
                    f_prime: fp(x1),
                    sigma_hat: SIGMA,
                    k02: 1e6,
                    reference: r,
                },
            );
            let k = 1.0 + g.kappa * out.dlambda1_deta1.powi(2);
            let z1_dot_expected = -g.c * out.z1 + out.z2;
            let z2_dot_expected = -out.z1 - k * out.z2;
            // step the plant and compare the measured error rates
            let nx1 = x1 + dt * (x2 + f(x1));
            let nx2 = x2 + dt * (out.u + SIGMA);
            let next = channel_law(
                &g,
                &ChannelInput {
                    y: nx1,
                    eta1_hat: nx1,
                    eta2_hat: nx2,
                    f: f(nx1),
                    f_prime: fp(nx1),
                    sigma_hat: SIGMA,
                    k02: 1e6,
                    reference: r,
                },
            );
            const REL_TOL: f64 = 2e-3;
            let z1_dot = (next.z1 - out.z1) / dt;
            let z2_dot = (next.z2 - out.z2) / dt;
            assert!((z1_dot - z1_dot_expected).abs() <= REL_TOL * (1.0 + z1_dot_expected.abs()));
            assert!((z2_dot - z2_dot_expected).abs() <= REL_TOL * (1.0 + z2_dot_expected.abs()));
            x1 = nx1;
            x2 = nx2;
        }
    }
}
