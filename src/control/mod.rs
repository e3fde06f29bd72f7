//! The pure control core: no I/O, no clock, no tokio or MAVLink types.
//! Time enters only as the loop rate in [`ControlGains`]; every input is an
//! argument of [`Controller::step`].
//!
//! Data flow of one step (DESIGN.md §2):
//!
//! ```text
//! setpoints ─► prefilters ─► r, ṙ, r̈ ─┐
//! α, β ──────► observers ──► α̂, q̂_s, β̂, r̂_s ─► α / β laws ─► u2, u3 ─┐
//! gyros ─────► p_s ────────────────────────────► p_s law ───► u1 ──┤ (saturate)
//!                           u = ω̇_s ─► ω̇_body ─► moment ─► allocation ─► δe, δa, δr
//! ```

pub mod allocation;
pub mod backstepping;
pub mod coefficients;
pub mod frames;
pub mod from_airframe;
pub mod model;
pub mod observer;
pub mod reference;
pub mod table;
pub mod zoh;

use nalgebra::Vector3;

pub use allocation::{Allocator, ControlEffectiveness, DirectInverse, Inertia};
pub use backstepping::{channel_law, roll_rate_law, ChannelGains, ChannelInput, ChannelLawOutput};
pub use coefficients::CoefficientTables;
pub use from_airframe::ModelError;
pub use model::{
    AeroCoefficients, ControllerModel, FlightCondition, FlightData, ModelScales, MomentModel,
    SinCos, SinCosNear, SurfaceLimits,
};
pub use observer::{Observer, ObserverGains};
pub use reference::{Prefilter, PrefilterGains, Reference};

/// Every tunable of the control law (from the parameter table).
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
    pub model_scales: ModelScales,
}

impl ControlGains {
    /// The seed's gains (c_α 75, c_β 50, c_ps 25, γ 1, ε 0.001, κ 1) at
    /// 10 kHz, with generous u limits.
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
            },
            u_max_radps2: [100.0, 100.0, 100.0],
            prefilter: PrefilterGains {
                wn_radps: 6.0,
                zeta: 0.9,
            },
            loop_hz: 10_000.0,
            model_scales: ModelScales::default(),
        }
    }

    pub fn dt_s(&self) -> f64 {
        1.0 / self.loop_hz
    }
}

/// What the sensors say at one sample (SI units, body axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurements {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    /// gyros [p, q, r]
    pub omega_body_radps: [f64; 3],
    pub roll_rad: f64,
    pub pitch_rad: f64,
    /// true airspeed
    pub airspeed_mps: f64,
    pub altitude_m: f64,
    /// the autopilot's estimate of the thrust
    pub thrust_n: f64,
}

impl Measurements {
    fn first_invalid(&self) -> Option<&'static str> {
        const NAMES: [&str; 10] = [
            "alpha", "beta", "p", "q", "r", "roll", "pitch", "airspeed", "altitude", "thrust",
        ];
        let values = [
            self.alpha_rad,
            self.beta_rad,
            self.omega_body_radps[0],
            self.omega_body_radps[1],
            self.omega_body_radps[2],
            self.roll_rad,
            self.pitch_rad,
            self.airspeed_mps,
            self.altitude_m,
            self.thrust_n,
        ];
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Some(NAMES[i]);
        }
        if self.airspeed_mps < MIN_AIRSPEED_MPS {
            return Some("airspeed below the model's range");
        }
        if self.beta_rad.abs() > MAX_BETA_RAD {
            return Some("beta beyond the model's range");
        }
        None
    }
}

/// Below this the 1/V_T in f_α, f_β is meaningless for a fighter in flight.
pub const MIN_AIRSPEED_MPS: f64 = 20.0;
/// f_α has 1/cos β: keep well away from ±90°.
pub const MAX_BETA_RAD: f64 = 1.2;

/// The commanded α, β and p_s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoint {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub ps_radps: f64,
}

impl Setpoint {
    fn first_invalid(&self) -> Option<&'static str> {
        let finite =
            self.alpha_rad.is_finite() && self.beta_rad.is_finite() && self.ps_radps.is_finite();
        (!finite).then_some("setpoint not finite")
    }
}

/// Whether this step's output is fresh or the last good command held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlStatus {
    Ok,
    /// Non-finite or out-of-model input (or output): the last good command
    /// is held and the controller's state is not advanced. The text says
    /// which input (or "non-finite result").
    HeldLastGood(&'static str),
}

/// One channel's signals, as the controller evaluated them (SI units; the
/// β channel uses η2 = −r_s and u = −u3).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelTelemetry {
    pub r: f64,
    pub r_dot: f64,
    pub r_ddot: f64,
    /// measurement fed to the observer
    pub y: f64,
    pub y_hat: f64,
    /// η̂2: q̂_s for α, −r̂_s for β
    pub rate_hat: f64,
    pub f: f64,
    pub f_prime: f64,
    pub z1: f64,
    pub z2: f64,
    /// the channel's command after saturation
    pub u: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlTelemetry {
    pub alpha: ChannelTelemetry,
    pub beta: ChannelTelemetry,
    pub ps_ref_radps: f64,
    pub ps_radps: f64,
    pub u_ps: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// u = ω̇_s = [u1, u2, u3] after saturation (rad/s²)
    pub u_stab_radps2: [f64; 3],
    /// elevator, aileron, rudder (rad, within limits)
    pub surfaces_rad: [f64; 3],
    /// the same, normalised to −1..1
    pub surfaces_norm: [f64; 3],
    /// which of u1..u3 hit its limit
    pub u_saturated: [bool; 3],
    pub surfaces_clamped: bool,
    pub status: ControlStatus,
    pub telemetry: ControlTelemetry,
}

impl Default for ControlOutput {
    fn default() -> Self {
        Self::neutral()
    }
}

impl ControlOutput {
    /// No command, nothing saturated, status Ok.
    pub fn neutral() -> Self {
        Self {
            u_stab_radps2: [0.0; 3],
            surfaces_rad: [0.0; 3],
            surfaces_norm: [0.0; 3],
            u_saturated: [false; 3],
            surfaces_clamped: false,
            status: ControlStatus::Ok,
            telemetry: ControlTelemetry::default(),
        }
    }

    /// Whether every command and every estimate is finite (the surfaces are
    /// clamped, but a 0/0 in the normalisation is not; the telemetry's u are
    /// the u_stab_radps2 again).
    #[inline]
    fn all_finite(&self) -> bool {
        let t = &self.telemetry;
        // as in `first_invalid`: a finite sum means finite terms, and an
        // overflowing one is settled term by term
        let terms = [
            self.u_stab_radps2[0],
            self.u_stab_radps2[1],
            self.u_stab_radps2[2],
            self.surfaces_rad[0],
            self.surfaces_rad[1],
            self.surfaces_rad[2],
            self.surfaces_norm[0],
            self.surfaces_norm[1],
            self.surfaces_norm[2],
            t.alpha.rate_hat,
            t.beta.rate_hat,
        ];
        let sum = terms.iter().fold(0.0, |acc, v| acc + v);
        sum.is_finite() || terms.iter().all(|v| v.is_finite())
    }
}

/// The observer-backstepping controller: two observers, two prefilters,
/// the α, β and p_s laws, and the allocator.
#[derive(Debug, Clone)]
pub struct Controller {
    base_model: ControllerModel,
    model: ControllerModel,
    /// `model`'s tables compiled for the loop (`None`: evaluated table by
    /// table, for a model whose tables do not share two grids)
    tables: Option<CoefficientTables>,
    /// `model`'s inertia tensor as the allocation multiplies by it
    inertia: Inertia,
    gains: ControlGains,
    obs_alpha: Observer,
    obs_beta: Observer,
    ref_alpha: Prefilter,
    ref_beta: Prefilter,
    /// this step's output and the last good one: `outputs[good]` is the
    /// last good command, a step is computed into the other slot and
    /// becomes the good one when it checks out (no step copies an output)
    outputs: [ControlOutput; 2],
    good: usize,
    /// the slot of the output the last step returned (`good`, or the other
    /// slot when that step held)
    last: usize,
    /// (altitude, ½ ISA density) of the last sample
    half_density_cache: (f64, f64),
    /// sines and cosines of α, β, roll and pitch near the last samples'
    trig_cache: [SinCosNear; 4],
}

impl Controller {
    pub fn new(model: ControllerModel, gains: &ControlGains) -> Self {
        let dt = gains.dt_s();
        let scaled = model.scaled(&gains.model_scales);
        Self {
            tables: CoefficientTables::new(&scaled),
            inertia: Inertia::new(&scaled.inertia_kgm2),
            model: scaled,
            base_model: model,
            gains: *gains,
            obs_alpha: Observer::new(gains.observer, dt),
            obs_beta: Observer::new(gains.observer, dt),
            ref_alpha: Prefilter::new(gains.prefilter, dt),
            ref_beta: Prefilter::new(gains.prefilter, dt),
            outputs: [ControlOutput::neutral(); 2],
            good: 0,
            last: 0,
            half_density_cache: (f64::NAN, f64::NAN),
            trig_cache: [SinCosNear::default(); 4],
        }
    }

    pub fn gains(&self) -> &ControlGains {
        &self.gains
    }

    pub fn model(&self) -> &ControllerModel {
        &self.model
    }

    /// New gains between two steps; the discretisations are recomputed only
    /// when the observer, prefilter or loop rate changed. States are kept.
    pub fn set_gains(&mut self, gains: &ControlGains) {
        let dt = gains.dt_s();
        self.obs_alpha.retune(gains.observer, dt);
        self.obs_beta.retune(gains.observer, dt);
        self.ref_alpha.retune(gains.prefilter, dt);
        self.ref_beta.retune(gains.prefilter, dt);
        if gains.model_scales != self.gains.model_scales {
            self.model = self.base_model.scaled(&gains.model_scales);
            self.tables = CoefficientTables::new(&self.model);
            self.inertia = Inertia::new(&self.model.inertia_kgm2);
        }
        self.gains = *gains;
    }

    /// Start observers at the measured α, β (rates from the gyros) and the
    /// prefilters at rest on the measured α, β, so that engaging causes no
    /// jump.
    pub fn reset(&mut self, m: &Measurements) {
        let ws = frames::body_to_stab_rates(m.alpha_rad, &Vector3::from(m.omega_body_radps));
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        self.obs_alpha.reset(finite(m.alpha_rad), finite(ws.y));
        self.obs_beta.reset(finite(m.beta_rad), finite(-ws.z));
        self.ref_alpha.reset(finite(m.alpha_rad));
        self.ref_beta.reset(finite(m.beta_rad));
    }

    /// Put the prefilters at rest on the given references (for a reference
    /// that is already where it should be, e.g. a study of the error
    /// dynamics from an offset).
    pub fn reset_reference(&mut self, alpha_rad: f64, beta_rad: f64) {
        self.ref_alpha.reset(alpha_rad);
        self.ref_beta.reset(beta_rad);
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

    /// One control step. Never returns a non-finite command: a bad input (or
    /// a bad result) holds the last good command and leaves the state as it
    /// was.
    pub fn step(&mut self, m: &Measurements, sp: &Setpoint) -> &ControlOutput {
        if let Some(reason) = first_invalid(m, sp) {
            return self.hold(reason);
        }
        let next = 1 - self.good;
        self.compute(m, sp, next);
        if !self.outputs[next].all_finite() {
            return self.hold("non-finite result");
        }
        // advance the observers with the applied (saturated) inputs and the
        // prefilters with the held commands — only after a good step
        let (a, b) = {
            let t = &self.outputs[next].telemetry;
            (
                [t.alpha.y, t.alpha.f, t.alpha.u],
                [t.beta.y, t.beta.f, t.beta.u],
            )
        };
        self.obs_alpha.update(a[0], a[1], a[2]);
        self.obs_beta.update(b[0], b[1], b[2]);
        self.ref_alpha.advance(sp.alpha_rad);
        self.ref_beta.advance(sp.beta_rad);
        self.good = next;
        self.last = next;
        &self.outputs[next]
    }

    /// The output the last step returned (before the first step, the
    /// neutral output).
    pub fn output(&self) -> &ControlOutput {
        &self.outputs[self.last]
    }

    /// The last good output, held, with why.
    fn hold(&mut self, reason: &'static str) -> &ControlOutput {
        let next = 1 - self.good;
        self.outputs[next] = self.outputs[self.good];
        self.outputs[next].status = ControlStatus::HeldLastGood(reason);
        self.last = next;
        &self.outputs[next]
    }

    /// The model's coefficients at `alpha_rad`.
    #[inline]
    fn coefficients(&self, alpha_rad: f64) -> AeroCoefficients {
        match &self.tables {
            Some(tables) => tables.eval(alpha_rad),
            None => self.model.coefficients(alpha_rad),
        }
    }

    /// The command for this sample, written into `outputs[slot]` rather than
    /// returned and moved there (the move was a second 400-byte copy); the
    /// observers and prefilters are not advanced here (their inputs are in
    /// the telemetry: y, f and the saturated u of each channel).
    #[inline]
    fn compute(&mut self, m: &Measurements, sp: &Setpoint, slot: usize) {
        let half_rho = self.half_density_kgm3(m.altitude_m);
        let g = &self.gains;
        let omega_body = Vector3::from(m.omega_body_radps);
        let [alpha_near, beta_near, roll_near, pitch_near] = &mut self.trig_cache;
        let alpha_sc = alpha_near.of(m.alpha_rad);
        let omega_stab = frames::body_to_stab_rates_sc(alpha_sc.sin, alpha_sc.cos, &omega_body);
        let ps = omega_stab.x;
        let fc = FlightCondition {
            data: FlightData {
                alpha_rad: m.alpha_rad,
                beta_rad: m.beta_rad,
                ps_radps: ps,
                airspeed_mps: m.airspeed_mps,
                roll_rad: m.roll_rad,
                pitch_rad: m.pitch_rad,
                thrust_n: m.thrust_n,
                qbar_pa: half_rho * m.airspeed_mps * m.airspeed_mps,
            },
            alpha: alpha_sc,
            beta: beta_near.of(m.beta_rad),
            roll: roll_near.of(m.roll_rad),
            pitch: pitch_near.of(m.pitch_rad),
        };
        let coefficients = self.coefficients(m.alpha_rad);
        // v.clamp(−lim, lim) for the lim ≥ 0 the parameters allow, without
        // clamp's check of its bounds
        let sat = |v: f64, lim: f64| {
            if v > lim {
                lim
            } else if v < -lim {
                -lim
            } else {
                v
            }
        };

        // α channel: η = [α, q_s], u = u2
        let (fa, fa_p) = self
            .model
            .f_alpha_at(&fc, coefficients.cl, coefficients.cl_alpha_per_rad);
        let obs = &self.obs_alpha;
        let ra = self.ref_alpha.current(sp.alpha_rad);
        let la = channel_law(
            &ChannelGains {
                c: g.c_alpha,
                kappa: g.kappa,
            },
            &ChannelInput {
                y: m.alpha_rad,
                eta1_hat: obs.eta1_hat(),
                eta2_hat: obs.eta2_hat(),
                f: fa,
                f_prime: fa_p,
                k02: obs.k02(),
                reference: ra,
            },
        );
        let u2 = sat(la.u, g.u_max_radps2[1]);
        let alpha = ChannelTelemetry {
            r: ra.r,
            r_dot: ra.r_dot,
            r_ddot: ra.r_ddot,
            y: m.alpha_rad,
            y_hat: obs.eta1_hat(),
            rate_hat: obs.eta2_hat(),
            f: fa,
            f_prime: fa_p,
            z1: la.z1,
            z2: la.z2,
            u: u2,
        };

        // β channel: η = [β, −r_s], u = −u3
        let (fb, fb_p) = self.model.f_beta_at(&fc, coefficients.cy_beta_per_rad);
        let obs = &self.obs_beta;
        let rb = self.ref_beta.current(sp.beta_rad);
        let lb = channel_law(
            &ChannelGains {
                c: g.c_beta,
                kappa: g.kappa,
            },
            &ChannelInput {
                y: m.beta_rad,
                eta1_hat: obs.eta1_hat(),
                eta2_hat: obs.eta2_hat(),
                f: fb,
                f_prime: fb_p,
                k02: obs.k02(),
                reference: rb,
            },
        );
        let v_beta = sat(lb.u, g.u_max_radps2[2]);
        let u3 = -v_beta;
        let beta = ChannelTelemetry {
            r: rb.r,
            r_dot: rb.r_dot,
            r_ddot: rb.r_ddot,
            y: m.beta_rad,
            y_hat: obs.eta1_hat(),
            rate_hat: obs.eta2_hat(),
            f: fb,
            f_prime: fb_p,
            z1: lb.z1,
            z2: lb.z2,
            u: v_beta,
        };

        let u1_raw = roll_rate_law(g.c_ps, sp.ps_radps, ps);
        let u1 = sat(u1_raw, g.u_max_radps2[0]);
        let u = Vector3::new(u1, u2, u3);

        // allocation: α̇ from the estimated q_s and the model's f_α
        let alpha_dot = alpha.rate_hat + fa;
        let omega_dot_body =
            frames::body_accel_from_stab_sc(alpha_sc.sin, alpha_sc.cos, alpha_dot, &omega_stab, &u);
        let required = self.inertia.required_moment(&omega_body, &omega_dot_body);
        let (aero, effectiveness) = self
            .model
            .moments_at(&fc, &m.omega_body_radps, &coefficients);
        let surfaces = &self.model.surfaces;
        let (surfaces_rad, clamped) =
            DirectInverse.allocate_structured(&(required - aero), &effectiveness, surfaces);
        let norm = |i: usize| (surfaces_rad[i] / surfaces[i].norm_scale_rad).clamp(-1.0, 1.0);
        let surfaces_norm = [norm(0), norm(1), norm(2)];

        let out = &mut self.outputs[slot];
        *out = ControlOutput {
            u_stab_radps2: [u1, u2, u3],
            surfaces_rad,
            surfaces_norm,
            u_saturated: [u1 != u1_raw, u2 != la.u, v_beta != lb.u],
            surfaces_clamped: clamped,
            status: ControlStatus::Ok,
            telemetry: ControlTelemetry {
                alpha,
                beta,
                ps_ref_radps: sp.ps_radps,
                ps_radps: ps,
                u_ps: u1,
            },
        };
    }

    /// Half the ISA density at the measured altitude (q̄ = ½ ρ V², with the
    /// product rounded as written), recomputed only when the altitude changes.
    fn half_density_kgm3(&mut self, altitude_m: f64) -> f64 {
        if altitude_m != self.half_density_cache.0 {
            let rho = backstep_sitl::isa(altitude_m).density_kgm3;
            self.half_density_cache = (altitude_m, 0.5 * rho);
        }
        self.half_density_cache.1
    }
}

/// Why this sample's inputs cannot be used, if they cannot.
#[inline]
fn first_invalid(m: &Measurements, sp: &Setpoint) -> Option<&'static str> {
    // A sum of finite numbers is finite unless it overflows, and any NaN or
    // ±∞ makes it NaN or ±∞: a finite sum clears all thirteen at once.
    let sum = m.alpha_rad
        + m.beta_rad
        + m.omega_body_radps[0]
        + m.omega_body_radps[1]
        + m.omega_body_radps[2]
        + m.roll_rad
        + m.pitch_rad
        + m.airspeed_mps
        + m.altitude_m
        + m.thrust_n
        + sp.alpha_rad
        + sp.beta_rad
        + sp.ps_radps;
    let in_range = m.airspeed_mps >= MIN_AIRSPEED_MPS && m.beta_rad.abs() <= MAX_BETA_RAD;
    if sum.is_finite() && in_range {
        return None;
    }
    m.first_invalid().or_else(|| sp.first_invalid())
}
