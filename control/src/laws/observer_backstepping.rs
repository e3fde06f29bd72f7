//! The observer-backstepping law (DESIGN.md §2 and §9): two extended
//! high-gain observers (each also estimating the lumped disturbance σ of
//! its channel), two reference prefilters, the α and β backstepping laws
//! (u = u_bs − σ̂) and the p_s law.
//!
//! ```text
//! setpoints ─► prefilters ─► r, ṙ, r̈ ─┐
//! α, β ──────► observers ──► α̂, q̂_s, σ̂_α, β̂, r̂_s, σ̂_β ─► α / β laws ─► u2, u3 ─┐
//! gyros ─────► p_s ────────────────────────────► p_s law ───► u1 ──┴─► (saturate) u = ω̇_s
//! ```
//!
//! The observers advance with the input the channels received: the ω̇_s
//! that the surfaces produce by the controller's model — where its
//! actuator model ([`crate::actuator`]) puts them, a clamped surface at its
//! stop ([`Applied`]). While a limit (U_MAX_*, a surface's stop) keeps the
//! channel from what the law asked for, σ̂ is held whenever it would ask
//! for more (anti-windup).

use crate::actuator::ActuatorModel;
use crate::backstepping::{channel_law, roll_rate_law, ChannelGains, ChannelInput};
use crate::law::{required, Applied, ControlLaw, LawCommand, LawError, LawInput, ParamSource};
use crate::observer::{Observer, ObserverGains};
use crate::reference::{AlphaBetaPrefilters, Prefilter, PrefilterGains};
use crate::{frames, Measurements, Setpoint};

/// The registry's name of this law.
pub const NAME: &str = "observer-backstepping";

/// Every tunable of the law (from the parameter table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlGains {
    pub c_alpha: f64,
    pub c_beta: f64,
    pub c_ps: f64,
    pub kappa: f64,
    pub observer: ObserverGains,
    /// |u| limits [p, q, r] (rad/s²)
    pub u_max_radps2: [f64; 3],
    pub prefilter: PrefilterGains,
    pub loop_hz: f64,
}

impl ControlGains {
    /// The seed's gains (c_α 75, c_β 50, c_ps 25, γ 1, ε 0.001, κ 1) at
    /// 10 kHz, with generous u limits and no disturbance estimate (a3 0).
    pub fn seed() -> Self {
        Self {
            c_alpha: 75.0,
            c_beta: 50.0,
            c_ps: 25.0,
            kappa: 1.0,
            observer: ObserverGains {
                eps_s: 0.001,
                gamma: 1.0,
                a1: 2.0,
                a3: 0.0,
            },
            u_max_radps2: [100.0, 100.0, 100.0],
            prefilter: PrefilterGains {
                wn_radps: 6.0,
                zeta: 0.9,
            },
            loop_hz: 10_000.0,
        }
    }

    /// The gains the parameter table holds (BS_*, OBS_*, U_MAX_*, REF_*,
    /// LOOP_HZ).
    ///
    /// # Errors
    /// A parameter of the law is not in the table, or the observer gains
    /// do not give a stable observer.
    pub fn from_params(p: &dyn ParamSource) -> Result<Self, LawError> {
        let v = |name: &'static str| required(p, NAME, name);
        let shared = super::SharedGains::from_params(p, NAME)?;
        let observer = ObserverGains {
            eps_s: v("OBS_EPS")?,
            gamma: v("OBS_GAMMA")?,
            a1: v("OBS_A1")?,
            a3: v("OBS_A3")?,
        };
        if let Some(why) = observer.unstable_because() {
            return Err(LawError::BadGains { law: NAME, why });
        }
        Ok(Self {
            c_alpha: v("BS_C_ALPHA")?,
            c_beta: v("BS_C_BETA")?,
            c_ps: v("BS_C_PS")?,
            kappa: v("BS_KAPPA")?,
            observer,
            u_max_radps2: shared.u_max_radps2,
            prefilter: shared.prefilter,
            loop_hz: shared.loop_hz,
        })
    }

    pub fn dt_s(&self) -> f64 {
        1.0 / self.loop_hz
    }
}

/// The signals the law publishes, in the order it fills them (run.csv's
/// columns): for α and β the prefiltered r, ṙ, r̈, the measurement y the
/// observer was fed, ŷ, η̂2 (q̂_s for α, −r̂_s for β), f and f′ as the law
/// evaluated them, z1, z2, σ̂ (the disturbance estimate the law subtracted,
/// in the channel's u: u2 for α, −u3 for β); then p_s from the gyros.
pub const SIGNALS: &[&str] = &[
    "alpha_r_rad",
    "alpha_rdot_radps",
    "alpha_rddot_radps2",
    "alpha_y_rad",
    "alpha_yhat_rad",
    "qs_hat_radps",
    "alpha_f_radps",
    "alpha_fprime_1ps",
    "alpha_z1_rad",
    "alpha_z2_radps",
    "alpha_sigma_hat_radps2",
    "beta_r_rad",
    "beta_rdot_radps",
    "beta_rddot_radps2",
    "beta_y_rad",
    "beta_yhat_rad",
    "minus_rs_hat_radps",
    "beta_f_radps",
    "beta_fprime_1ps",
    "beta_z1_rad",
    "beta_z2_radps",
    "beta_sigma_hat_radps2",
    "ps_radps",
];

/// Signals per channel in [`SIGNALS`].
const CHANNEL_SIGNALS: usize = 11;

/// One channel's observer input of the computed step: (y, f(y), the u the
/// channel receives) and what the law asked for beyond it (σ̂'s
/// anti-windup).
#[derive(Debug, Clone, Copy, Default)]
struct ObserverInput {
    y: f64,
    f: f64,
    u: f64,
    unmet: f64,
}

/// The observer-backstepping law.
#[derive(Debug, Clone)]
pub struct ObserverBackstepping {
    gains: ControlGains,
    obs_alpha: Observer,
    obs_beta: Observer,
    refs: AlphaBetaPrefilters,
    /// the α and β observers' inputs of the last computed step
    pending: [ObserverInput; 2],
    /// where the controller's model puts the surfaces (none before the
    /// first step after a reset, or on a plant without actuators)
    actuators: Option<ActuatorModel>,
    /// the same one step on, for the computed step
    pending_actuators: Option<ActuatorModel>,
}

/// The registry's constructor.
///
/// # Errors
/// A parameter of the law is not in the table.
pub fn build(p: &dyn ParamSource) -> Result<Box<dyn ControlLaw>, LawError> {
    Ok(Box::new(ObserverBackstepping::new(
        &ControlGains::from_params(p)?,
    )))
}

/// Saturation to ±lim (lim ≥ 0, as the parameters allow).
#[inline]
fn sat(v: f64, lim: f64) -> f64 {
    v.clamp(-lim, lim)
}

impl ObserverBackstepping {
    pub fn new(gains: &ControlGains) -> Self {
        let dt = gains.dt_s();
        Self {
            gains: *gains,
            obs_alpha: Observer::new(gains.observer, dt),
            obs_beta: Observer::new(gains.observer, dt),
            refs: AlphaBetaPrefilters::new(gains.prefilter, dt),
            pending: [ObserverInput::default(); 2],
            actuators: None,
            pending_actuators: None,
        }
    }

    pub fn gains(&self) -> &ControlGains {
        &self.gains
    }

    /// New gains between two steps; the discretisations are recomputed only
    /// when the observer, prefilter or loop rate changed. States are kept.
    pub fn set_gains(&mut self, gains: &ControlGains) {
        let dt = gains.dt_s();
        self.obs_alpha.retune(gains.observer, dt);
        self.obs_beta.retune(gains.observer, dt);
        self.refs.retune(gains.prefilter, dt);
        self.gains = *gains;
    }

    /// Put the prefilters at rest on the given references (for a reference
    /// that is already where it should be, e.g. a study of the error
    /// dynamics from an offset).
    pub fn reset_reference(&mut self, alpha_rad: f64, beta_rad: f64) {
        self.refs.reset(alpha_rad, beta_rad);
    }

    /// The α and β observers (their gains and discretisations).
    pub fn observers(&self) -> (&Observer, &Observer) {
        (&self.obs_alpha, &self.obs_beta)
    }

    /// Observer estimates [α̂, q̂_s, β̂, r̂_s].
    pub fn estimates(&self) -> [f64; 4] {
        [
            self.obs_alpha.eta1_hat(),
            self.obs_alpha.eta2_hat(),
            self.obs_beta.eta1_hat(),
            -self.obs_beta.eta2_hat(),
        ]
    }
}

/// One channel: observer, prefilter and backstepping law on η̇1 = f + η2,
/// η̇2 = u + σ; fills the channel's signals and returns (u unsaturated, u
/// saturated).
#[inline]
#[allow(clippy::too_many_arguments)]
fn channel(
    c: f64,
    kappa: f64,
    obs: &Observer,
    reference: &Prefilter,
    r_cmd: f64,
    y: f64,
    (f, f_prime): (f64, f64),
    u_max: f64,
    out: &mut [f64],
) -> (f64, f64) {
    let r = reference.current(r_cmd);
    let law = channel_law(
        &ChannelGains { c, kappa },
        &ChannelInput {
            y,
            eta1_hat: obs.eta1_hat(),
            eta2_hat: obs.eta2_hat(),
            f,
            f_prime,
            sigma_hat: obs.sigma_hat(),
            k02: obs.k02(),
            reference: r,
        },
    );
    out.copy_from_slice(&[
        r.r,
        r.r_dot,
        r.r_ddot,
        y,
        obs.eta1_hat(),
        obs.eta2_hat(),
        f,
        f_prime,
        law.z1,
        law.z2,
        obs.sigma_hat(),
    ]);
    (law.u, sat(law.u, u_max))
}

impl ControlLaw for ObserverBackstepping {
    fn name(&self) -> &'static str {
        NAME
    }

    fn signals(&self) -> &'static [&'static str] {
        SIGNALS
    }

    fn set_params(&mut self, params: &dyn ParamSource) -> Result<(), LawError> {
        self.set_gains(&ControlGains::from_params(params)?);
        Ok(())
    }

    /// Observers at the measured α, β (rates from the gyros), prefilters at
    /// rest on them.
    fn reset(&mut self, m: &Measurements) {
        let ws = frames::body_to_stab_rates(m.alpha_rad, &m.omega_body_radps.into());
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        self.obs_alpha.reset(finite(m.alpha_rad), finite(ws.y));
        self.obs_beta.reset(finite(m.beta_rad), finite(-ws.z));
        self.refs.reset(finite(m.alpha_rad), finite(m.beta_rad));
        self.actuators = None;
        self.pending_actuators = None;
    }

    #[inline]
    fn compute(&mut self, x: &LawInput, sp: &Setpoint, signals: &mut [f64]) -> LawCommand {
        let g = &self.gains;
        let m = x.measurements;
        let c = x.coefficients;
        let (alpha_sig, rest) = signals.split_at_mut(CHANNEL_SIGNALS);
        let (beta_sig, rest) = rest.split_at_mut(CHANNEL_SIGNALS);

        // α channel: η = [α, q_s], u = u2
        let fa = x.model.f_alpha_at(x.condition, c.cl, c.cl_alpha_per_rad);
        let (u2_raw, u2) = channel(
            g.c_alpha,
            g.kappa,
            &self.obs_alpha,
            &self.refs.alpha,
            sp.alpha_rad,
            m.alpha_rad,
            fa,
            g.u_max_radps2[1],
            alpha_sig,
        );
        // β channel: η = [β, −r_s], u = −u3
        let fb = x.model.f_beta_at(x.condition, c.lateral.cy_beta_per_rad);
        let (v_raw, v_beta) = channel(
            g.c_beta,
            g.kappa,
            &self.obs_beta,
            &self.refs.beta,
            sp.beta_rad,
            m.beta_rad,
            fb,
            g.u_max_radps2[2],
            beta_sig,
        );
        let ps = x.omega_stab_radps.x;
        rest[0] = ps;
        let u1_raw = roll_rate_law(g.c_ps, sp.ps_radps, ps);
        let u1 = sat(u1_raw, g.u_max_radps2[0]);

        self.pending = [
            ObserverInput {
                y: m.alpha_rad,
                f: fa.0,
                u: u2,
                unmet: u2_raw - u2,
            },
            ObserverInput {
                y: m.beta_rad,
                f: fb.0,
                u: v_beta,
                unmet: v_raw - v_beta,
            },
        ];
        LawCommand::StabAccel {
            u_radps2: [u1, u2, -v_beta],
            saturated: [u1 != u1_raw, u2 != u2_raw, v_beta != v_raw],
            // α̇ from the estimated q_s and the model's f_α
            alpha_dot_radps: self.obs_alpha.eta2_hat() + fa.0,
        }
    }

    /// The channels receive what the surfaces produce: the ω̇_s of the
    /// positions the actuator model reaches over the sample (a surface
    /// still moving, one at its rate or position limit). What a clamped
    /// surface does not deliver counts against σ̂'s windup as a u limit
    /// does. A plant that takes u itself (no actuators in the model: the
    /// ideal one) receives what the law asked for.
    fn applied(&mut self, applied: &Applied<'_>) {
        let Some(dynamics) = &applied.model.actuators else {
            return;
        };
        let [a, b] = &mut self.pending;
        if applied.surfaces_clamped {
            let commanded = applied.effect.stab_accel(&applied.surfaces_rad);
            a.unmet += a.u - commanded[1];
            b.unmet += b.u + commanded[2];
        }
        let now = self
            .actuators
            .unwrap_or_else(|| ActuatorModel::at_rest(applied.surfaces_rad));
        let next = now.next(
            &applied.surfaces_rad,
            &applied.model.surfaces,
            dynamics,
            self.gains.dt_s(),
        );
        self.pending_actuators = Some(next);
        let received = applied.effect.stab_accel(&next.position_rad());
        a.u = received[1];
        b.u = -received[2];
    }

    /// The observers advance with the inputs the channels received
    /// (saturated, or back-computed from clamped surfaces), the
    /// prefilters with the held commands.
    fn commit(&mut self, sp: &Setpoint) {
        let [a, b] = self.pending;
        self.obs_alpha.update(a.y, a.f, a.u, a.unmet);
        self.obs_beta.update(b.y, b.f, b.u, b.unmet);
        if let Some(next) = self.pending_actuators.take() {
            self.actuators = Some(next);
        }
        self.refs.advance(sp.alpha_rad, sp.beta_rad);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allocation::{Inertia, SurfaceEffect};
    use crate::law::LawInput;
    use crate::laws::test_support::{condition, fly_pitch, gam, trim, DEG};
    use nalgebra::Vector3;

    /// Gains like the tuned ones at 400 Hz (written out: the control crate
    /// does not see the parameter table), with disturbance gain `a3`.
    fn tuned(a3: f64) -> ControlGains {
        ControlGains {
            c_alpha: 6.0,
            c_beta: 4.0,
            c_ps: 4.0,
            kappa: 0.1,
            observer: ObserverGains {
                eps_s: 0.05,
                gamma: 1.0,
                a1: 2.0,
                a3,
            },
            u_max_radps2: [10.0, 5.0, 2.0],
            prefilter: PrefilterGains {
                wn_radps: 6.0,
                zeta: 0.9,
            },
            loop_hz: 400.0,
        }
    }

    /// An unmodelled constant pitch acceleration on the reduced channel:
    /// with the disturbance estimate α settles on its command and σ̂ on the
    /// disturbance; without it (a3 = 0) a steady error remains.
    #[test]
    fn a_constant_pitch_disturbance_leaves_no_steady_error() {
        const D_RADPS2: f64 = 0.5;
        let cmd = 5.0 * DEG;
        let mut with = ObserverBackstepping::new(&tuned(0.3));
        let sigma_at = SIGNALS
            .iter()
            .position(|s| *s == "alpha_sigma_hat_radps2")
            .expect("σ̂ signal");
        let mut sigma = 0.0;
        let end = fly_pitch(&mut with, 0.0, cmd, D_RADPS2, 6.0, |_, _, _, sig| {
            sigma = sig[sigma_at];
        });
        const ALPHA_TOL_DEG: f64 = 0.01;
        const SIGMA_REL_TOL: f64 = 0.02;
        assert!(
            (end.alpha_rad - cmd).abs() / DEG < ALPHA_TOL_DEG,
            "α {}° for {}°",
            end.alpha_rad / DEG,
            cmd / DEG
        );
        assert!(
            (sigma - D_RADPS2).abs() < SIGMA_REL_TOL * D_RADPS2,
            "σ̂ {sigma}"
        );

        let mut without = ObserverBackstepping::new(&tuned(0.0));
        let end = fly_pitch(&mut without, 0.0, cmd, D_RADPS2, 6.0, |_, _, _, _| {});
        assert!(
            (end.alpha_rad - cmd).abs() / DEG > 10.0 * ALPHA_TOL_DEG,
            "without the estimate α {}°",
            end.alpha_rad / DEG
        );
    }

    /// When a surface clamps, the observer integrates the ω̇_s that the
    /// clamped surfaces produce (through the model's inverse allocation),
    /// not the u the law asked for: two laws in the same state, one told
    /// that the elevator sits at its stop, differ after one step by exactly
    /// the ZOH input gain times the difference of the u they integrated.
    #[test]
    fn a_clamped_surface_feeds_the_observer_what_it_produces() {
        let model = gam();
        let m = trim();
        let sp = Setpoint {
            alpha_rad: 12.0 * DEG,
            beta_rad: 0.0,
            ps_radps: 0.0,
        };
        // the seed's two-state observer isolates the u input (σ̂ held at 0)
        let g = tuned(0.0);
        let mut told = ObserverBackstepping::new(&g);
        told.reset(&m);
        let mut untold = told.clone();
        let fc = condition(&m);
        let c = model.coefficients(m.alpha_rad);
        let x = LawInput {
            measurements: &m,
            model: &model,
            condition: &fc,
            coefficients: &c,
            omega_stab_radps: Vector3::zeros(),
        };
        let mut sig = vec![0.0; SIGNALS.len()];
        let asked = match told.compute(&x, &sp, &mut sig) {
            LawCommand::StabAccel { u_radps2, .. } => u_radps2,
            LawCommand::Surfaces { .. } => unreachable!(),
        };
        let _ = untold.compute(&x, &sp, &mut sig);
        let (aero, effectiveness) = model.moments_at(&fc, &m.omega_body_radps, &c);
        let effect = SurfaceEffect {
            aero_nm: aero,
            effectiveness,
            inertia: Inertia::new(&model.inertia_kgm2),
            omega_body_radps: Vector3::zeros(),
            omega_stab_radps: Vector3::zeros(),
            sin_alpha: m.alpha_rad.sin(),
            cos_alpha: m.alpha_rad.cos(),
            alpha_dot_radps: 0.0,
        };
        // a small nose-up stop: the elevator clamped at −1° (trailing edge up)
        let surfaces = [-DEG, 0.0, 0.0];
        let mut clamped_model = model.clone();
        clamped_model.surfaces[0].min_rad = surfaces[0];
        told.applied(&Applied {
            surfaces_rad: surfaces,
            surfaces_clamped: true,
            effect: &effect,
            model: &clamped_model,
        });
        let received = effect.stab_accel(&surfaces)[1];
        assert!(
            (received - asked[1]).abs() > 0.5,
            "the stop must matter: asked {}, produced {received}",
            asked[1]
        );
        told.commit(&sp);
        untold.commit(&sp);
        let bd = told
            .observers()
            .0
            .discretisation(crate::observer::Disturbance::Estimate)
            .bd;
        let expected = bd[(1, 2)] * (received - asked[1]);
        let got = told.estimates()[1] - untold.estimates()[1];
        const TOL: f64 = 1e-12;
        assert!(
            (got - expected).abs() < TOL,
            "Δq̂_s {got}, expected {expected}"
        );
    }
}
