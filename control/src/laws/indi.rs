//! Incremental nonlinear dynamic inversion (INDI): a linear outer loop asks
//! for an angular acceleration ν = ω̇_s, the inner loop measures the
//! acceleration the aircraft has now (ω̇̂, from filtered gyro differences)
//! and adds to the surfaces the increment that closes the difference through
//! the model's control effectiveness B̂ (the controller's model,
//! [`crate::ControlEffectiveness`]):
//!
//! ```text
//! outer:  ν_α = r̈_α + K_d,α (ṙ_α − α̇̂) + K_p,α e_α + K_i ∫e_α,  α̇̂ = q_s + f_α(α)
//!         ν_β = r̈_β + K_d,β (ṙ_β − β̇̂) + K_p,β e_β + K_i ∫e_β,  β̇̂ = −r_s + f_β(β)
//!         ν = [K_p,p (p_ref − p_s),  ν_α − f′_α α̇̂,  −(ν_β − f′_β β̇̂)]
//!                                    (the f′ terms: ë = ν − … linear)
//! inner:  ω̇_des,b = R_bs ν + Ṙ_bs ω_s
//!         δ = δ̄0 + G B̂⁻¹ [I (ω̇_des,b − ω̇̂_b) − w (M̂0 − H M̂0)]
//! ```
//!
//! M̂0 is the model's moment at zero deflection (aerodynamic, thrust) at
//! this sample; H M̂0 the same through the gyro filter. The measured
//! ω̇̂ is H of the true acceleration, so it belongs to the aerodynamic
//! moment of ~1/ω_f ago; the term w (M̂0 − H M̂0) (INDI_AERO_SYNC = w)
//! adds what the model says that moment has changed since — without it the
//! increment reacts to the moments of α and q one filter lag late (on
//! alpha-steps w = 1 brings the settled α error from 0.20° to 0.17° and
//! the roll time constant from 0.31 s to 0.29 s). The measurement still
//! carries everything the model gets wrong; w = 0 is the textbook INDI.
//!
//! (e = r − y; the integral, frozen while ν is at its limit, removes what
//! the model's f_α, f_β get wrong in α̇̂, β̇̂.)
//! ω̇̂_b is the derivative state of a second-order low-pass H(s) =
//! ω_f² / (s² + 2 ζ_f ω_f s + ω_f²) (ζ_f = 0.7, ω_f = INDI_FILT_WN) run on
//! the body gyros. δ̄0 is the surface position the measured acceleration
//! belongs to: the law's own past commands delayed by INDI_DELAY (the
//! computer's delay), then through the controller's actuator model
//! ([`crate::actuator::ActuatorModel`], the airframe file's position limits,
//! rate limits and first-order lags, in the plant's order: gam's surfaces
//! move at most 150°/s, the rudder 100°/s; a model that moves faster, or
//! lags before it limits, believes in deflections the aircraft never had,
//! and the α steps limit-cycle) — and then the same H — the usual
//! synchronisation, without which the increment loop integrates against a
//! lagging measurement and oscillates. The law commands the surfaces
//! directly ([`LawCommand::Surfaces`]), clamping them itself so that δ̄0
//! follows what the shell applies; it does not use the shared allocation
//! because the increment needs no moment model beyond B̂.

use nalgebra::Vector3;

use crate::actuator::{ActuatorDynamics, ActuatorModel};
use crate::allocation::{clamp_to_limits, solve3_structured, Inertia};
use crate::frames;
use crate::law::{required, ControlLaw, LawCommand, LawError, LawInput, ParamSource};
use crate::model::SurfaceLimits;
use crate::reference::{AlphaBetaPrefilters, PrefilterGains};
use crate::{Measurements, Setpoint};

/// The registry's name of this law.
pub const NAME: &str = "indi";

/// Length of the command ring of the delay model.
const HISTORY: usize = 64;

/// Damping ratio of the gyro-derivative filter.
const FILTER_ZETA: f64 = 0.7;

/// Every tunable of the law (from the parameter table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IndiGains {
    /// outer loop [α, β] proportional (1/s²) and rate (1/s) gains
    pub kp: [f64; 2],
    pub kd: [f64; 2],
    /// outer-loop integral gain (1/s³), α and β
    pub ki: f64,
    /// roll-rate gain (1/s)
    pub k_ps: f64,
    /// ω_f of the gyro-derivative filter (rad/s)
    pub filter_wn_radps: f64,
    /// the computer delay before the actuators (s; up to 63 samples)
    pub delay_s: f64,
    /// increment gain G (1: full inversion)
    pub gain: f64,
    /// weight w of the model's moment change over the filter lag
    pub aero_sync: f64,
    /// |ν| limits [p, q, r] (rad/s²)
    pub u_max_radps2: [f64; 3],
    pub prefilter: PrefilterGains,
    pub loop_hz: f64,
}

impl IndiGains {
    /// The gains the parameter table holds (INDI_*, U_MAX_*, REF_*, LOOP_HZ).
    ///
    /// # Errors
    /// A parameter of the law is not in the table.
    pub fn from_params(p: &dyn ParamSource) -> Result<Self, LawError> {
        let v = |name: &'static str| required(p, NAME, name);
        let shared = super::SharedGains::from_params(p, NAME)?;
        Ok(Self {
            kp: [v("INDI_KP_ALPHA")?, v("INDI_KP_BETA")?],
            kd: [v("INDI_KD_ALPHA")?, v("INDI_KD_BETA")?],
            ki: v("INDI_KI")?,
            k_ps: v("INDI_K_PS")?,
            filter_wn_radps: v("INDI_FILT_WN")?,
            delay_s: v("INDI_DELAY")?,
            gain: v("INDI_G")?,
            aero_sync: v("INDI_AERO_SYNC")?,
            u_max_radps2: shared.u_max_radps2,
            prefilter: shared.prefilter,
            loop_hz: shared.loop_hz,
        })
    }
}

/// The signals the law publishes.
pub const SIGNALS: &[&str] = &[
    "alpha_r_rad",
    "alpha_rdot_radps",
    "alpha_y_rad",
    "alpha_e_rad",
    "alpha_int_rads",
    "beta_r_rad",
    "beta_rdot_radps",
    "beta_y_rad",
    "beta_e_rad",
    "beta_int_rads",
    "ps_radps",
    "nu_p_radps2",
    "nu_q_radps2",
    "nu_r_radps2",
    "wdot_hat_p_radps2",
    "wdot_hat_q_radps2",
    "wdot_hat_r_radps2",
    "delta0_e_rad",
    "delta0_a_rad",
    "delta0_r_rad",
];

/// A second-order low-pass with its derivative, semi-implicit Euler.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Filter2 {
    x: Vector3<f64>,
    x_dot: Vector3<f64>,
}

impl Filter2 {
    #[inline]
    fn step(&self, u: &Vector3<f64>, wn: f64, dt: f64) -> Self {
        let x_ddot = (u - self.x) * (wn * wn) - self.x_dot * (2.0 * FILTER_ZETA * wn);
        let x_dot = self.x_dot + x_ddot * dt;
        Self {
            x: self.x + x_dot * dt,
            x_dot,
        }
    }
}

/// The INDI law.
#[derive(Debug, Clone)]
pub struct Indi {
    gains: IndiGains,
    refs: AlphaBetaPrefilters,
    /// H on the body gyros: x_dot = ω̇̂_b
    gyro: Filter2,
    /// δ as the surfaces have it, from the delayed commands
    actuators: ActuatorModel,
    /// the model's surface limits and actuator dynamics at the computed
    /// step (no dynamics: the surfaces are where they are commanded)
    pending_actuators: Option<([SurfaceLimits; 3], Option<[ActuatorDynamics; 3]>)>,
    /// H on the actuator model: x = δ̄0
    delta0: Filter2,
    /// H on the model's moment M̂0
    moment: Filter2,
    /// the last applied command
    command: Vector3<f64>,
    /// the applied commands of the last samples (ring), for the delay
    history: [Vector3<f64>; HISTORY],
    head: usize,
    /// ∫e of α and β
    integrators: [f64; 2],
    /// the computed step's body rates, command, integrator increments and
    /// M̂0
    pending: (Vector3<f64>, Vector3<f64>, [f64; 2], Vector3<f64>),
    started: bool,
}

/// The registry's constructor.
///
/// # Errors
/// A parameter of the law is not in the table.
pub fn build(p: &dyn ParamSource) -> Result<Box<dyn ControlLaw>, LawError> {
    Ok(Box::new(Indi::new(&IndiGains::from_params(p)?)))
}

impl Indi {
    pub fn new(gains: &IndiGains) -> Self {
        let dt = 1.0 / gains.loop_hz;
        Self {
            gains: *gains,
            refs: AlphaBetaPrefilters::new(gains.prefilter, dt),
            gyro: Filter2::default(),
            actuators: ActuatorModel::at_rest([0.0; 3]),
            pending_actuators: None,
            delta0: Filter2::default(),
            moment: Filter2::default(),
            command: Vector3::zeros(),
            history: [Vector3::zeros(); HISTORY],
            head: 0,
            integrators: [0.0; 2],
            pending: (
                Vector3::zeros(),
                Vector3::zeros(),
                [0.0; 2],
                Vector3::zeros(),
            ),
            started: false,
        }
    }

    /// The filtered body angular acceleration ω̇̂_b.
    pub fn omega_dot_hat(&self) -> Vector3<f64> {
        self.gyro.x_dot
    }

    /// Start the surface states at `surfaces_rad` (e.g. the trim), rather
    /// than at the first command.
    pub fn reset_surfaces(&mut self, surfaces_rad: [f64; 3]) {
        let d = Vector3::from(surfaces_rad);
        self.actuators = ActuatorModel::at_rest(surfaces_rad);
        self.delta0 = Filter2 {
            x: d,
            x_dot: Vector3::zeros(),
        };
        self.command = d;
        self.history = [d; HISTORY];
        self.started = true;
    }
}

impl ControlLaw for Indi {
    fn name(&self) -> &'static str {
        NAME
    }

    fn signals(&self) -> &'static [&'static str] {
        SIGNALS
    }

    fn set_params(&mut self, params: &dyn ParamSource) -> Result<(), LawError> {
        let g = IndiGains::from_params(params)?;
        let dt = 1.0 / g.loop_hz;
        self.refs.retune(g.prefilter, dt);
        self.gains = g;
        Ok(())
    }

    /// Prefilters at rest on the measured α, β, the gyro filter at the
    /// measured rates with no acceleration; the surface states start at the
    /// first step's trim estimate (the allocation of the model's moment).
    fn reset(&mut self, m: &Measurements) {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        self.refs.reset(finite(m.alpha_rad), finite(m.beta_rad));
        let w = Vector3::from(m.omega_body_radps.map(finite));
        self.gyro = Filter2 {
            x: w,
            x_dot: Vector3::zeros(),
        };
        self.integrators = [0.0; 2];
        self.started = false;
    }

    #[inline]
    fn compute(&mut self, x: &LawInput, sp: &Setpoint, signals: &mut [f64]) -> LawCommand {
        let m = x.measurements;
        let c = x.coefficients;
        let ws = &x.omega_stab_radps;
        let wb = Vector3::from(m.omega_body_radps);
        let (moment0, b) = x.model.moments_at(x.condition, &m.omega_body_radps, c);
        let inertia = Inertia::new(&x.model.inertia_kgm2);
        if !self.started {
            // engage on the surfaces that cancel the model's moment now
            let trim = clamp_to_limits(solve3_structured(&b, &(-moment0)), &x.model.surfaces).0;
            self.reset_surfaces(trim);
            self.moment = Filter2 {
                x: moment0,
                x_dot: Vector3::zeros(),
            };
        }
        let g = &self.gains;
        // outer loop
        let ra = self.refs.alpha.current(sp.alpha_rad);
        let rb = self.refs.beta.current(sp.beta_rad);
        let (fa, dfa) = x.model.f_alpha_at(x.condition, c.cl, c.cl_alpha_per_rad);
        let (fb, dfb) = x.model.f_beta_at(x.condition, c.lateral.cy_beta_per_rad);
        let alpha_dot = ws.y + fa;
        let beta_dot = -ws.z + fb;
        let ea = ra.r - m.alpha_rad;
        let eb = rb.r - m.beta_rad;
        let [ia, ib] = self.integrators;
        let nu_a = ra.r_ddot + g.kd[0] * (ra.r_dot - alpha_dot) + g.kp[0] * ea + g.ki * ia;
        let nu_b = rb.r_ddot + g.kd[1] * (rb.r_dot - beta_dot) + g.kp[1] * eb + g.ki * ib;
        let lim = g.u_max_radps2;
        let raw = Vector3::new(
            g.k_ps * (sp.ps_radps - ws.x),
            nu_a - dfa * alpha_dot,
            -(nu_b - dfb * beta_dot),
        );
        let nu = Vector3::new(
            raw.x.clamp(-lim[0], lim[0]),
            raw.y.clamp(-lim[1], lim[1]),
            raw.z.clamp(-lim[2], lim[2]),
        );
        let dt = 1.0 / g.loop_hz;
        let d_int = [
            if nu.y == raw.y { ea * dt } else { 0.0 },
            if nu.z == raw.z { eb * dt } else { 0.0 },
        ];
        // inner loop: the increment
        let sa = crate::model::SinCos::of(m.alpha_rad);
        let wdot_des = frames::body_accel_from_stab_sc(sa.sin, sa.cos, alpha_dot, ws, &nu);
        let wdot_hat = self.gyro.x_dot;
        let dm = inertia.mul(&(wdot_des - wdot_hat)) - (moment0 - self.moment.x) * g.aero_sync;
        let d0 = self.delta0.x;
        let cmd = match solve3_structured(&b, &dm) {
            Some(dd) => clamp_to_limits(Some(d0 + dd * g.gain), &x.model.surfaces).0,
            None => self.command.into(),
        };
        self.pending = (wb, Vector3::from(cmd), d_int, moment0);
        self.pending_actuators = Some((x.model.surfaces, x.model.actuators));
        signals.copy_from_slice(&[
            ra.r,
            ra.r_dot,
            m.alpha_rad,
            ea,
            ia,
            rb.r,
            rb.r_dot,
            m.beta_rad,
            eb,
            ib,
            ws.x,
            nu.x,
            nu.y,
            nu.z,
            wdot_hat.x,
            wdot_hat.y,
            wdot_hat.z,
            d0.x,
            d0.y,
            d0.z,
        ]);
        LawCommand::Surfaces { surfaces_rad: cmd }
    }

    /// The gyro filter takes this sample's rates, the actuator model and
    /// its filter the applied command, the prefilters the held commands.
    fn commit(&mut self, sp: &Setpoint) {
        let g = &self.gains;
        let dt = 1.0 / g.loop_hz;
        let (wb, cmd, d_int, moment0) = self.pending;
        self.moment = self.moment.step(&moment0, g.filter_wn_radps, dt);
        self.integrators[0] += d_int[0];
        self.integrators[1] += d_int[1];
        self.gyro = self.gyro.step(&wb, g.filter_wn_radps, dt);
        self.command = cmd;
        self.head = (self.head + 1) % HISTORY;
        self.history[self.head] = cmd;
        let lag = ((g.delay_s * g.loop_hz).round().max(0.0) as usize).min(HISTORY - 1);
        let delayed: [f64; 3] = self.history[(self.head + HISTORY - lag) % HISTORY].into();
        self.actuators = match &self.pending_actuators {
            Some((limits, Some(dynamics))) => self.actuators.next(&delayed, limits, dynamics, dt),
            _ => ActuatorModel::at_rest(delayed),
        };
        let position = Vector3::from(self.actuators.position_rad());
        self.delta0 = self.delta0.step(&position, g.filter_wn_radps, dt);
        self.refs.advance(sp.alpha_rad, sp.beta_rad);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::test_support::{gam, signal, step, trim};

    fn gains(k_ps: f64) -> IndiGains {
        IndiGains {
            kp: [20.0, 15.0],
            kd: [9.0, 8.0],
            ki: 0.0,
            k_ps,
            filter_wn_radps: 40.0,
            delay_s: 0.0,
            gain: 1.0,
            aero_sync: 1.0,
            u_max_radps2: [1e3; 3],
            prefilter: PrefilterGains {
                wn_radps: 6.0,
                zeta: 0.9,
            },
            loop_hz: 400.0,
        }
    }

    /// Body rates on a plant whose effectiveness is 1.3 × the model's and
    /// which carries an unmodelled moment, α and β held: INDI measures the
    /// acceleration rather than predicting it: the roll acceleration follows
    /// ν_p (within the lag of actuator and filter: 0.15 rad/s² while the
    /// roll damping builds up), p_s settles on its reference and q_s, r_s
    /// stay near zero.
    #[test]
    fn the_acceleration_follows_nu_despite_the_model_error() {
        /// ṗ_s − ν_p while the roll damping builds up behind the lags
        const NU_TOL_RADPS2: f64 = 0.15;
        const CROSS_RATE_TOL_RADPS: f64 = 0.02;
        const PS_TOL_RADPS: f64 = 0.005;
        let model = gam();
        let g = gains(4.0);
        let mut law = Indi::new(&g);
        let mut m = trim();
        law.reset(&m);
        let sp = Setpoint {
            alpha_rad: m.alpha_rad,
            beta_rad: 0.0,
            ps_radps: 0.5,
        };
        let dt = 1.0 / 400.0;
        let inv_i = model.inertia_kgm2.try_inverse().expect("inertia");
        let mut act = Vector3::zeros();
        let mut started = false;
        let disturbance = Vector3::new(2.0e3, -3.0e3, 1.0e3);
        for k in 0..1200 {
            let (cmd, sig) = step(&mut law, &model, &m, &sp);
            let LawCommand::Surfaces { surfaces_rad } = cmd else {
                panic!("INDI commands the surfaces")
            };
            if !started {
                act = Vector3::from(surfaces_rad);
                started = true;
            }
            act += (Vector3::from(surfaces_rad) - act) * (1.0 - (-dt / 0.05_f64).exp());
            let fc = crate::laws::test_support::condition(&m);
            let (m0, b) = model.moments(&fc, &m.omega_body_radps);
            let wdot_b = inv_i * (m0 + 1.3 * (b * act) + disturbance);
            let wdot_s = frames::body_to_stab_rates(m.alpha_rad, &wdot_b);
            let nu_p = signal(&law, &sig, "nu_p_radps2");
            if k as f64 * dt > 0.3 {
                assert!(
                    (wdot_s.x - nu_p).abs() < NU_TOL_RADPS2,
                    "at {} s: ṗ_s {} vs ν_p {nu_p}",
                    k as f64 * dt,
                    wdot_s.x
                );
                let ws =
                    frames::body_to_stab_rates(m.alpha_rad, &Vector3::from(m.omega_body_radps));
                assert!(
                    ws.y.abs() < CROSS_RATE_TOL_RADPS && ws.z.abs() < CROSS_RATE_TOL_RADPS,
                    "{ws:?}"
                );
            }
            let w = Vector3::from(m.omega_body_radps) + wdot_b * dt;
            m.omega_body_radps = w.into();
        }
        let ws = frames::body_to_stab_rates(m.alpha_rad, &Vector3::from(m.omega_body_radps));
        assert!((ws.x - 0.5).abs() < PS_TOL_RADPS, "p_s {}", ws.x);
    }
}
