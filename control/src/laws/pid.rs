//! Gain-scheduled PID, the industry baseline: on each of the α and β
//! channels a PI on the error to the prefiltered reference plus rate
//! damping on the gyro's stability-axis rate, on p_s a PI; every gain is
//! scaled by s = (q̄_ref / q̄)^n, clamped to 0.5..2 (see below). The
//! output is u = ω̇_s for the shared allocation.
//!
//! ```text
//! e_α = r_α − α        u2 = s [K_p,α e_α + K_i,α ∫e_α − K_q q_s,w] + k_ff (r̈_α + K_q ṙ_α)
//! e_β = r_β − β       −u3 = s [K_p,β e_β + K_i,β ∫e_β + K_r r_s,w] + k_ff (r̈_β + K_r ṙ_β)
//! e_p = p_ref − p_s    u1 = s [K_p,p e_p + K_i,p ∫e_p]
//! ```
//!
//! (the β channel's state is η = [β, −r_s] as in the backstepping laws).
//! q_s and r_s are damped through a washout q_s,w = q_s − LP(q_s) with time
//! constant τ_w (PID_WO_TAU; 0: no washout), the classic pitch/yaw damper:
//! a steady pull-up or turn rate is not fought by the damper (and need
//! not be paid for by the integrator), the transient rates are.
//! The feed-forward k_ff (r̈ + K ṙ) of the prefiltered reference is what
//! an engineer adds to a PID that must follow a shaped command; k_ff = 0
//! is the textbook PID. Anti-windup: a channel's integrator is frozen on
//! every step where that channel's u is at its limit U_MAX_*.
//!
//! The schedule on q̄: the law's output is an acceleration, and the shared
//! allocation turns it into deflection through the effectiveness, which
//! is ∝ q̄ — so the surface gains of this PID are already ∝ q̄_ref / q̄,
//! the classic schedule, with n = 0 (the default). PID_SCHED_EXP = n
//! multiplies the acceleration gains by a further (q̄_ref / q̄)^n, the
//! schedule of a law that commands surfaces; here it schedules twice, and
//! n = 1 destabilises the 12° → 5° step at 138 m/s (docs/tuning.md).

use crate::law::{required, ControlLaw, LawCommand, LawError, LawInput, ParamSource};
use crate::reference::{AlphaBetaPrefilters, PrefilterGains};
use crate::{Measurements, Setpoint};

/// The registry's name of this law.
pub const NAME: &str = "pid";

/// Every tunable of the law (from the parameter table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// [α, β, p_s] proportional (rad/s² per rad, per rad/s for p_s)
    pub kp: [f64; 3],
    /// [α, β, p_s] integral
    pub ki: [f64; 3],
    /// rate damping on q_s, r_s (1/s)
    pub kd: [f64; 2],
    /// washout time constant of the rate damping (s; 0: none)
    pub washout_s: f64,
    /// reference feed-forward weight
    pub k_ff: f64,
    /// q̄_ref of the schedule (Pa)
    pub qbar_ref_pa: f64,
    /// schedule exponent n
    pub sched_exp: f64,
    pub u_max_radps2: [f64; 3],
    pub prefilter: PrefilterGains,
    pub loop_hz: f64,
}

impl PidGains {
    /// The gains the parameter table holds (PID_*, U_MAX_*, REF_*, LOOP_HZ).
    ///
    /// # Errors
    /// A parameter of the law is not in the table.
    pub fn from_params(p: &dyn ParamSource) -> Result<Self, LawError> {
        let v = |name: &'static str| required(p, NAME, name);
        let shared = super::SharedGains::from_params(p, NAME)?;
        Ok(Self {
            kp: [v("PID_KP_ALPHA")?, v("PID_KP_BETA")?, v("PID_KP_PS")?],
            ki: [v("PID_KI_ALPHA")?, v("PID_KI_BETA")?, v("PID_KI_PS")?],
            kd: [v("PID_KD_Q")?, v("PID_KD_R")?],
            washout_s: v("PID_WO_TAU")?,
            k_ff: v("PID_FF")?,
            qbar_ref_pa: v("PID_QBAR_REF")?,
            sched_exp: v("PID_SCHED_EXP")?,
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
    "ps_e_radps",
    "ps_int_rad",
    "qs_radps",
    "rs_radps",
    "qs_washed_radps",
    "rs_washed_radps",
    "qbar_pa",
    "sched",
];

/// The gain-scheduled PID law.
#[derive(Debug, Clone)]
pub struct Pid {
    gains: PidGains,
    refs: AlphaBetaPrefilters,
    /// ∫e for α, β, p_s
    integrators: [f64; 3],
    /// the computed step's increments of the integrators (0 where frozen)
    pending: [f64; 3],
    /// the washouts' low-passed q_s, r_s, and this step's rates
    washout: [f64; 2],
    rates: [f64; 2],
}

/// The registry's constructor.
///
/// # Errors
/// A parameter of the law is not in the table.
pub fn build(p: &dyn ParamSource) -> Result<Box<dyn ControlLaw>, LawError> {
    Ok(Box::new(Pid::new(&PidGains::from_params(p)?)))
}

impl Pid {
    pub fn new(gains: &PidGains) -> Self {
        let dt = 1.0 / gains.loop_hz;
        Self {
            gains: *gains,
            refs: AlphaBetaPrefilters::new(gains.prefilter, dt),
            integrators: [0.0; 3],
            pending: [0.0; 3],
            washout: [0.0; 2],
            rates: [0.0; 2],
        }
    }

    /// ∫e of α, β, p_s.
    pub fn integrators(&self) -> [f64; 3] {
        self.integrators
    }

    /// The schedule factor at dynamic pressure `qbar_pa`.
    pub fn schedule(&self, qbar_pa: f64) -> f64 {
        let g = &self.gains;
        if g.sched_exp == 0.0 || g.qbar_ref_pa <= 0.0 || qbar_pa <= 0.0 {
            return 1.0;
        }
        (g.qbar_ref_pa / qbar_pa).powf(g.sched_exp).clamp(0.5, 2.0)
    }
}

impl ControlLaw for Pid {
    fn name(&self) -> &'static str {
        NAME
    }

    fn signals(&self) -> &'static [&'static str] {
        SIGNALS
    }

    fn set_params(&mut self, params: &dyn ParamSource) -> Result<(), LawError> {
        let g = PidGains::from_params(params)?;
        let dt = 1.0 / g.loop_hz;
        self.refs.retune(g.prefilter, dt);
        self.gains = g;
        Ok(())
    }

    /// Prefilters at rest on the measured α, β; integrators empty.
    fn reset(&mut self, m: &Measurements) {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        self.refs.reset(finite(m.alpha_rad), finite(m.beta_rad));
        self.integrators = [0.0; 3];
        self.pending = [0.0; 3];
        let ws = crate::frames::body_to_stab_rates(m.alpha_rad, &m.omega_body_radps.into());
        self.washout = [finite(ws.y), finite(ws.z)];
        self.rates = self.washout;
    }

    #[inline]
    fn compute(&mut self, x: &LawInput, sp: &Setpoint, signals: &mut [f64]) -> LawCommand {
        let g = &self.gains;
        let m = x.measurements;
        let w = &x.omega_stab_radps;
        let dt = 1.0 / g.loop_hz;
        let qbar = x.condition.data.qbar_pa;
        let s = self.schedule(qbar);
        let ra = self.refs.alpha.current(sp.alpha_rad);
        let rb = self.refs.beta.current(sp.beta_rad);
        let e = [ra.r - m.alpha_rad, rb.r - m.beta_rad, sp.ps_radps - w.x];
        let i = &self.integrators;
        let (qw, rw) = if g.washout_s > 0.0 {
            (w.y - self.washout[0], w.z - self.washout[1])
        } else {
            (w.y, w.z)
        };
        self.rates = [w.y, w.z];
        let raw = [
            s * (g.kp[2] * e[2] + g.ki[2] * i[2]),
            s * (g.kp[0] * e[0] + g.ki[0] * i[0] - g.kd[0] * qw)
                + g.k_ff * (ra.r_ddot + g.kd[0] * ra.r_dot),
            // v = −u3 on η2 = −r_s
            s * (g.kp[1] * e[1] + g.ki[1] * i[1] + g.kd[1] * rw)
                + g.k_ff * (rb.r_ddot + g.kd[1] * rb.r_dot),
        ];
        let lim = [g.u_max_radps2[0], g.u_max_radps2[1], g.u_max_radps2[2]];
        let sat = [
            raw[0].abs() > lim[0],
            raw[1].abs() > lim[1],
            raw[2].abs() > lim[2],
        ];
        // the error of each channel, in the order of the integrators
        let (e_int, sat_int) = ([e[0], e[1], e[2]], [sat[1], sat[2], sat[0]]);
        for k in 0..3 {
            self.pending[k] = if sat_int[k] { 0.0 } else { e_int[k] * dt };
        }
        let u1 = raw[0].clamp(-lim[0], lim[0]);
        let u2 = raw[1].clamp(-lim[1], lim[1]);
        let v = raw[2].clamp(-lim[2], lim[2]);
        signals.copy_from_slice(&[
            ra.r,
            ra.r_dot,
            m.alpha_rad,
            e[0],
            i[0],
            rb.r,
            rb.r_dot,
            m.beta_rad,
            e[1],
            i[1],
            w.x,
            e[2],
            i[2],
            w.y,
            w.z,
            qw,
            rw,
            qbar,
            s,
        ]);
        let fa = x.model.f_alpha_at(
            x.condition,
            x.coefficients.cl,
            x.coefficients.cl_alpha_per_rad,
        );
        LawCommand::StabAccel {
            u_radps2: [u1, u2, -v],
            saturated: sat,
            alpha_dot_radps: w.y + fa.0,
        }
    }

    /// The integrators advance by the computed step's (unfrozen) errors,
    /// the prefilters with the held commands.
    fn commit(&mut self, sp: &Setpoint) {
        for (i, d) in self.integrators.iter_mut().zip(self.pending) {
            *i += d;
        }
        let g = &self.gains;
        if g.washout_s > 0.0 {
            let k = 1.0 - (-1.0 / (g.loop_hz * g.washout_s)).exp();
            for (lp, r) in self.washout.iter_mut().zip(self.rates) {
                *lp += (r - *lp) * k;
            }
        }
        self.refs.advance(sp.alpha_rad, sp.beta_rad);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::test_support::{fly_pitch, signal, DEG};

    fn gains(ki: f64, u_max: f64) -> PidGains {
        PidGains {
            kp: [20.0, 15.0, 4.0],
            ki: [ki, 5.0, 1.0],
            kd: [8.0, 6.0],
            washout_s: 0.0,
            k_ff: 1.0,
            qbar_ref_pa: 15_700.0,
            sched_exp: 1.0,
            u_max_radps2: [u_max; 3],
            prefilter: PrefilterGains {
                wn_radps: 6.0,
                zeta: 0.9,
            },
            loop_hz: 400.0,
        }
    }

    /// A constant unmodelled pitch acceleration (1 rad/s²) on the reduced
    /// model: the integrator removes it (α on the command), without it a
    /// proportional error remains.
    #[test]
    fn the_integrator_removes_a_constant_disturbance() {
        const REMOVED_TOL_RAD: f64 = 0.01 * DEG;
        const LEFT_WITHOUT_RAD: f64 = 0.2 * DEG;
        let cmd = 6.0 * DEG;
        let d = 1.0;
        let mut pid = Pid::new(&gains(10.0, 1e3));
        let end = fly_pitch(&mut pid, 0.0, cmd, d, 15.0, |_, _, _, _| {});
        assert!(
            (end.alpha_rad - cmd).abs() < REMOVED_TOL_RAD,
            "{}",
            end.alpha_rad / DEG
        );
        let mut p = Pid::new(&gains(0.0, 1e3));
        let end = fly_pitch(&mut p, 0.0, cmd, d, 15.0, |_, _, _, _| {});
        assert!(
            (end.alpha_rad - cmd).abs() > LEFT_WITHOUT_RAD,
            "{}",
            end.alpha_rad / DEG
        );
    }

    /// While u2 sits at its limit the α integrator does not move.
    #[test]
    fn the_integrator_is_frozen_while_u_saturates() {
        let g = gains(10.0, 0.5);
        let names = Pid::new(&g);
        let mut pid = Pid::new(&g);
        let mut prev: Option<(f64, bool)> = None;
        let mut frozen = 0;
        fly_pitch(&mut pid, 0.0, 15.0 * DEG, 0.0, 2.0, |_, _, u, sig| {
            let i = signal(&names, sig, "alpha_int_rads");
            if let Some((p, sat)) = prev {
                if sat {
                    assert_eq!(i, p, "integrator moved while saturated");
                    frozen += 1;
                }
            }
            prev = Some((i, u[1].abs() >= 0.5));
        });
        assert!(frozen > 10, "u2 never saturated");
    }

    /// Gains scale with q̄_ref / q̄ (clamped to 0.5..2), and n = 0 is off.
    #[test]
    fn gains_follow_the_dynamic_pressure() {
        let pid = Pid::new(&gains(10.0, 1e3));
        assert!((pid.schedule(15_700.0) - 1.0).abs() < 1e-12);
        assert!((pid.schedule(2.0 * 15_700.0) - 0.5).abs() < 1e-12);
        assert!((pid.schedule(1.0) - 2.0).abs() < 1e-12);
        let off = Pid::new(&PidGains {
            sched_exp: 0.0,
            ..gains(10.0, 1e3)
        });
        assert_eq!(off.schedule(1000.0), 1.0);
    }
}
