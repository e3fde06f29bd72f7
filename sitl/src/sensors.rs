//! Sensors: ADMIRE dynamics (exactly discretised transfer functions), bias, seeded
//! white noise and injected faults.
//!
//! Noise is a pure function of (seed, physics-step index, channel): a counter-based
//! SplitMix64 stream per step ([`StepNoise`]). Reading the sensors therefore never changes
//! the trajectory, reading twice in a step gives the same frame, and the same seed gives
//! bit-identical readings.

use crate::options::{FaultKind, FaultSpec, NoiseOptions, SensorChannel};
use backstep_airframe::{SensorSpecs, TransferFunction};
use nalgebra::{Matrix2, Matrix3, Vector2};
use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};

const RAD_PER_DEG: f64 = std::f64::consts::PI / 180.0;

/// A proper transfer function of order ≤ 2 as a 2-state system, discretised exactly
/// (zero-order hold on the previous sample, matrix exponential). A first-order
/// function uses the first state; the second is an unobservable, unexcited pad.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearFilter {
    a: Matrix2<f64>,
    b: Vector2<f64>,
    c: Vector2<f64>,
    d: f64,
    ad: Matrix2<f64>,
    bd: Vector2<f64>,
    x: Vector2<f64>,
    u_prev: f64,
    dc_gain: f64,
}

impl LinearFilter {
    /// `tf` as validated by the airframe loader (stable, order ≤ 2, proper).
    pub fn new(tf: &TransferFunction, dt_s: f64) -> LinearFilter {
        // Pad to descending coefficients of degree 2 (den) and 2 (num).
        let pad = |v: &[f64], n: usize| -> Vec<f64> {
            let mut out = vec![0.0; n - v.len()];
            out.extend_from_slice(v);
            out
        };
        let (a, b, c, d) = if tf.den.len() == 3 {
            let den = &tf.den;
            let num = pad(&tf.num, 3);
            let (a1, a0) = (den[1] / den[0], den[2] / den[0]);
            let d = num[0] / den[0];
            let (c1, c0) = (num[1] / den[0] - d * a1, num[2] / den[0] - d * a0);
            (
                Matrix2::new(0.0, 1.0, -a0, -a1),
                Vector2::new(0.0, 1.0),
                Vector2::new(c0, c1),
                d,
            )
        } else {
            // Order 1 (order 0 is a pure gain: den = [k]).
            let den = pad(&tf.den, 2);
            let num = pad(&tf.num, 2);
            if den[0] == 0.0 {
                (
                    Matrix2::new(-1.0, 0.0, 0.0, -1.0),
                    Vector2::zeros(),
                    Vector2::zeros(),
                    num[1] / den[1],
                )
            } else {
                let a0 = den[1] / den[0];
                let d = num[0] / den[0];
                let c0 = num[1] / den[0] - d * a0;
                (
                    Matrix2::new(-a0, 0.0, 0.0, -1.0),
                    Vector2::new(1.0, 0.0),
                    Vector2::new(c0, 0.0),
                    d,
                )
            }
        };
        let mut f = LinearFilter {
            a,
            b,
            c,
            d,
            ad: Matrix2::identity(),
            bd: Vector2::zeros(),
            x: Vector2::zeros(),
            u_prev: 0.0,
            dc_gain: tf.dc_gain(),
        };
        f.set_dt(dt_s);
        f
    }

    /// Re-discretises for a new step (the state keeps its meaning).
    pub fn set_dt(&mut self, dt_s: f64) {
        let mut m = Matrix3::zeros();
        m.fixed_view_mut::<2, 2>(0, 0).copy_from(&(self.a * dt_s));
        m.fixed_view_mut::<2, 1>(0, 2).copy_from(&(self.b * dt_s));
        let e = m.exp();
        self.ad = e.fixed_view::<2, 2>(0, 0).into_owned();
        self.bd = e.fixed_view::<2, 1>(0, 2).into_owned();
    }

    /// Sets the filter at rest with constant input `u` (output = DC gain × u).
    pub fn reset_to(&mut self, u: f64) {
        // x_ss = −A⁻¹ B u; A is invertible for a stable filter.
        self.x = self
            .a
            .try_inverse()
            .map(|ai| -(ai * self.b) * u)
            .unwrap_or_else(Vector2::zeros);
        self.u_prev = u;
    }

    /// Advances one step: the previous sample was held over the step, `u` is the new sample.
    pub fn step(&mut self, u: f64) -> f64 {
        self.x = self.ad * self.x + self.bd * self.u_prev;
        self.u_prev = u;
        self.output()
    }

    #[inline]
    pub fn output(&self) -> f64 {
        self.c.dot(&self.x) + self.d * self.u_prev
    }

    pub fn dc_gain(&self) -> f64 {
        self.dc_gain
    }
}

/// The quantities the sensors measure, in SI units (before or after the sensor dynamics).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSignals {
    pub airspeed_mps: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub altitude_m: f64,
    pub omega_body_radps: [f64; 3],
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
}

/// `a` wrapped to [−π, π).
fn wrap_pi(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    a - two_pi * ((a + std::f64::consts::PI) / two_pi).floor()
}

/// The ADMIRE sensor models: air data (V_T, α, β, h), inertial (p, q, r), attitude (θ, φ).
/// Yaw has no model in ADMIRE and passes through.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorDynamics {
    airspeed: LinearFilter,
    alpha: LinearFilter,
    beta: LinearFilter,
    altitude: LinearFilter,
    gyro: [LinearFilter; 3],
    roll: LinearFilter,
    pitch: LinearFilter,
    /// Roll is filtered unwrapped so that crossing ±180° does not sweep the filter.
    roll_unwrapped_rad: f64,
    yaw_rad: f64,
}

impl SensorDynamics {
    pub fn new(specs: &SensorSpecs, dt_s: f64, at: &SensorSignals) -> SensorDynamics {
        let air = LinearFilter::new(&specs.air_data, dt_s);
        let gyro = LinearFilter::new(&specs.inertial, dt_s);
        let att = LinearFilter::new(&specs.attitude, dt_s);
        let mut s = SensorDynamics {
            airspeed: air.clone(),
            alpha: air.clone(),
            beta: air.clone(),
            altitude: air,
            gyro: [gyro.clone(), gyro.clone(), gyro],
            roll: att.clone(),
            pitch: att,
            roll_unwrapped_rad: 0.0,
            yaw_rad: 0.0,
        };
        s.reset_to(at);
        s
    }

    pub fn set_dt(&mut self, dt_s: f64) {
        for f in self.filters_mut() {
            f.set_dt(dt_s);
        }
    }

    fn filters_mut(&mut self) -> impl Iterator<Item = &mut LinearFilter> {
        [
            &mut self.airspeed,
            &mut self.alpha,
            &mut self.beta,
            &mut self.altitude,
            &mut self.roll,
            &mut self.pitch,
        ]
        .into_iter()
        .chain(self.gyro.iter_mut())
    }

    /// At rest on `at` (every filter in steady state).
    pub fn reset_to(&mut self, at: &SensorSignals) {
        self.airspeed.reset_to(at.airspeed_mps);
        self.alpha.reset_to(at.alpha_rad);
        self.beta.reset_to(at.beta_rad);
        self.altitude.reset_to(at.altitude_m);
        for (f, w) in self.gyro.iter_mut().zip(at.omega_body_radps) {
            f.reset_to(w);
        }
        self.roll.reset_to(at.roll_rad);
        self.roll_unwrapped_rad = at.roll_rad;
        self.pitch.reset_to(at.pitch_rad);
        self.yaw_rad = at.yaw_rad;
    }

    pub fn step(&mut self, truth: &SensorSignals) {
        self.airspeed.step(truth.airspeed_mps);
        self.alpha.step(truth.alpha_rad);
        self.beta.step(truth.beta_rad);
        self.altitude.step(truth.altitude_m);
        for (f, w) in self.gyro.iter_mut().zip(truth.omega_body_radps) {
            f.step(w);
        }
        self.roll_unwrapped_rad += wrap_pi(truth.roll_rad - self.roll_unwrapped_rad);
        self.roll.step(self.roll_unwrapped_rad);
        self.pitch.step(truth.pitch_rad);
        self.yaw_rad = truth.yaw_rad;
    }

    pub fn output(&self) -> SensorSignals {
        SensorSignals {
            airspeed_mps: self.airspeed.output(),
            alpha_rad: self.alpha.output(),
            beta_rad: self.beta.output(),
            altitude_m: self.altitude.output(),
            omega_body_radps: [
                self.gyro[0].output(),
                self.gyro[1].output(),
                self.gyro[2].output(),
            ],
            roll_rad: wrap_pi(self.roll.output()),
            pitch_rad: self.pitch.output(),
            yaw_rad: self.yaw_rad,
        }
    }
}

/// SplitMix64's increment (2⁶⁴ / φ) and output mix (Steele, Lea & Flood 2014).
const SPLITMIX_GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

fn splitmix_mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The noise generator of one physics step: SplitMix64 from a key hashed from (seed, step).
/// Starting it at any step is two multiplies-and-shifts, where a ChaCha stream per step
/// cost a key schedule and a 256-byte block for the eleven samples a frame draws (two
/// thirds of a noisy `sensors()` read). SplitMix64's output passes BigCrush; white sensor
/// noise needs far less.
#[derive(Debug, Clone)]
pub struct StepNoise {
    state: u64,
}

impl StepNoise {
    pub fn new(seed: u64, step_index: u64) -> StepNoise {
        StepNoise {
            state: splitmix_mix(seed ^ splitmix_mix(step_index.wrapping_add(SPLITMIX_GAMMA))),
        }
    }
}

impl RngCore for StepNoise {
    #[inline]
    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(SPLITMIX_GAMMA);
        splitmix_mix(self.state)
    }

    #[inline]
    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        for chunk in dest.chunks_mut(8) {
            let bytes = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
    }

    fn try_fill_bytes(&mut self, dest: &mut [u8]) -> Result<(), rand::Error> {
        self.fill_bytes(dest);
        Ok(())
    }
}

/// The options' biases in SI units, converted once per set of options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorBias {
    alpha_rad: f64,
    beta_rad: f64,
    airspeed_mps: f64,
    altitude_m: f64,
    omega_body_radps: [f64; 3],
    attitude_rad: f64,
}

impl SensorBias {
    pub fn new(noise: &NoiseOptions) -> SensorBias {
        SensorBias {
            alpha_rad: noise.alpha_bias_deg * RAD_PER_DEG,
            beta_rad: noise.beta_bias_deg * RAD_PER_DEG,
            airspeed_mps: noise.airspeed_bias_mps,
            altitude_m: noise.altitude_bias_m,
            omega_body_radps: noise.gyro_bias_dps.map(|b| b * RAD_PER_DEG),
            attitude_rad: noise.attitude_bias_deg * RAD_PER_DEG,
        }
    }

    /// Adds the biases (to roll and pitch for the attitude).
    pub fn add_to(&self, s: &mut SensorSignals) {
        s.alpha_rad += self.alpha_rad;
        s.beta_rad += self.beta_rad;
        s.airspeed_mps += self.airspeed_mps;
        s.altitude_m += self.altitude_m;
        for (w, b) in s.omega_body_radps.iter_mut().zip(self.omega_body_radps) {
            *w += b;
        }
        s.roll_rad += self.attitude_rad;
        s.pitch_rad += self.attitude_rad;
    }
}

/// Adds this step's white noise: a pure function of seed and step index.
pub fn add_noise(s: &mut SensorSignals, noise: &NoiseOptions, seed: u64, step_index: u64) {
    if !noise.any_noise() {
        return;
    }
    let mut rng = StepNoise::new(seed, step_index);
    // Fixed draw order, so each channel's noise does not depend on the other channels' levels.
    let mut n = || -> f64 { StandardNormal.sample(&mut rng) };
    s.alpha_rad += n() * noise.alpha_deg * RAD_PER_DEG;
    s.beta_rad += n() * noise.beta_deg * RAD_PER_DEG;
    s.airspeed_mps += n() * noise.airspeed_mps;
    s.altitude_m += n() * noise.altitude_m;
    for w in s.omega_body_radps.iter_mut() {
        *w += n() * noise.gyro_dps * RAD_PER_DEG;
    }
    s.roll_rad += n() * noise.attitude_deg * RAD_PER_DEG;
    s.pitch_rad += n() * noise.attitude_deg * RAD_PER_DEG;
    s.yaw_rad += n() * noise.attitude_deg * RAD_PER_DEG;
}

/// The values of one channel (up to three components; unused ones are 0).
pub fn channel_values(s: &SensorSignals, ch: SensorChannel) -> [f64; 3] {
    match ch {
        SensorChannel::Alpha => [s.alpha_rad, 0.0, 0.0],
        SensorChannel::Beta => [s.beta_rad, 0.0, 0.0],
        SensorChannel::Airspeed => [s.airspeed_mps, 0.0, 0.0],
        SensorChannel::Altitude => [s.altitude_m, 0.0, 0.0],
        SensorChannel::Gyro => s.omega_body_radps,
        SensorChannel::Attitude => [s.roll_rad, s.pitch_rad, s.yaw_rad],
        SensorChannel::PitchGyro => [s.omega_body_radps[1], 0.0, 0.0],
    }
}

fn set_channel(s: &mut SensorSignals, ch: SensorChannel, v: [f64; 3]) {
    match ch {
        SensorChannel::Alpha => s.alpha_rad = v[0],
        SensorChannel::Beta => s.beta_rad = v[0],
        SensorChannel::Airspeed => s.airspeed_mps = v[0],
        SensorChannel::Altitude => s.altitude_m = v[0],
        SensorChannel::Gyro => s.omega_body_radps = v,
        SensorChannel::Attitude => {
            s.roll_rad = v[0];
            s.pitch_rad = v[1];
            s.yaw_rad = v[2];
        }
        SensorChannel::PitchGyro => s.omega_body_radps[1] = v[0],
    }
}

/// SI value of one display unit of a spike on `ch` (deg → rad for angles and rates).
fn spike_scale(ch: SensorChannel) -> f64 {
    match ch {
        SensorChannel::Airspeed | SensorChannel::Altitude => 1.0,
        _ => RAD_PER_DEG,
    }
}

impl FaultSpec {
    /// Whether the fault acts at `time_s` (a window of at least one step `dt_s`).
    pub fn active_at(&self, time_s: f64, dt_s: f64) -> bool {
        time_s >= self.start_s && time_s < self.start_s + self.duration_s.max(dt_s)
    }
}

/// Applies an active fault; `held` are the channel's values captured at fault onset,
/// `elapsed_s` the time since it. Returns false when the frame must be marked not
/// fresh (dropout).
pub fn apply_fault(
    s: &mut SensorSignals,
    fault: &FaultSpec,
    held: [f64; 3],
    elapsed_s: f64,
) -> bool {
    let ch = fault.sensor;
    match fault.kind {
        FaultKind::Stuck => {
            set_channel(s, ch, held);
            true
        }
        FaultKind::Dropout => {
            set_channel(s, ch, held);
            false
        }
        FaultKind::Nan => {
            set_channel(s, ch, [f64::NAN; 3]);
            true
        }
        FaultKind::Spike | FaultKind::Drift => {
            let per = if fault.kind == FaultKind::Drift {
                elapsed_s
            } else {
                1.0
            };
            let add = fault.magnitude * spike_scale(ch) * per;
            let v = channel_values(s, ch);
            set_channel(s, ch, [v[0] + add, v[1] + add, v[2] + add]);
            true
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT_S: f64 = 1e-3;
    /// Exact discretisation: agreement with the continuous response to round-off scale.
    const EXACT_TOL: f64 = 1e-9;

    #[test]
    fn wrapping_to_pi_keeps_angles_inside_and_moves_others_by_whole_turns() {
        let pi = std::f64::consts::PI;
        for a in [0.0, 1.0, -3.0, 3.1, pi - 1e-9, -pi] {
            assert_eq!(wrap_pi(a), a, "{a}");
        }
        for a in [3.5, -3.5, 7.0, 20.0, -20.0] {
            let w = wrap_pi(a);
            let turns = (a - w) / (2.0 * pi);
            assert!(
                (-pi..pi).contains(&w) && (turns - turns.round()).abs() < 1e-12,
                "{a}"
            );
        }
        assert!(wrap_pi(f64::NAN).is_nan());
    }

    fn tf(num: &[f64], den: &[f64]) -> TransferFunction {
        TransferFunction {
            num: num.to_vec(),
            den: den.to_vec(),
        }
    }

    #[test]
    fn air_data_filter_has_unit_dc_gain_and_its_time_constant() {
        let tau_s = 0.02;
        let mut f = LinearFilter::new(&tf(&[1.0], &[tau_s, 1.0]), DT_S);
        f.reset_to(0.0);
        // Unit step: ZOH on the previous sample, so the step enters one sample late.
        let n_tau = (tau_s / DT_S).round() as usize;
        let mut y = 0.0;
        for _ in 0..=n_tau {
            y = f.step(1.0);
        }
        assert!(
            (y - (1.0 - (-1.0f64).exp())).abs() < EXACT_TOL,
            "63.2 % at one time constant, got {y}"
        );
        for _ in 0..(20 * n_tau) {
            y = f.step(1.0);
        }
        assert!((y - f.dc_gain()).abs() < 1e-8 && (f.dc_gain() - 1.0).abs() < 1e-15);
    }

    /// Fine RK4 of the continuous canonical system, for comparing second-order filters.
    fn continuous_step_response(num: [f64; 3], den: [f64; 3], t_end_s: f64) -> f64 {
        let (a1, a0) = (den[1] / den[0], den[2] / den[0]);
        let d = num[0] / den[0];
        let (c1, c0) = (num[1] / den[0] - d * a1, num[2] / den[0] - d * a0);
        let f = |x: [f64; 2]| [x[1], -a0 * x[0] - a1 * x[1] + 1.0];
        let h = 1e-6;
        let mut x = [0.0, 0.0];
        for _ in 0..((t_end_s / h).round() as usize) {
            let k1 = f(x);
            let k2 = f([x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]]);
            let k3 = f([x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]]);
            let k4 = f([x[0] + h * k3[0], x[1] + h * k3[1]]);
            for i in 0..2 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        c0 * x[0] + c1 * x[1] + d
    }

    #[test]
    fn second_order_filters_match_their_continuous_transfer_functions() {
        let gam = crate::Airframe::builtin("gam").expect("builtin");
        for spec in [&gam.sensors.inertial, &gam.sensors.attitude] {
            let num3 = {
                let mut v = vec![0.0; 3 - spec.num.len()];
                v.extend_from_slice(&spec.num);
                [v[0], v[1], v[2]]
            };
            let den3 = [spec.den[0], spec.den[1], spec.den[2]];
            let mut f = LinearFilter::new(spec, DT_S);
            f.reset_to(0.0);
            f.step(1.0); // the step is applied from this sample on
            for k in 1..=100 {
                let y = f.step(1.0);
                if k % 25 == 0 {
                    let t = k as f64 * DT_S;
                    let yc = continuous_step_response(num3, den3, t);
                    assert!((y - yc).abs() < 1e-7, "{spec:?} t = {t}: {y} vs {yc}");
                }
            }
            for _ in 0..5000 {
                f.step(1.0);
            }
            assert!(
                (f.output() - spec.dc_gain()).abs() < 1e-9 && (spec.dc_gain() - 1.0).abs() < 1e-15
            );
        }
    }

    #[test]
    fn a_filter_reset_to_a_value_stays_there() {
        let gam = crate::Airframe::builtin("gam").expect("builtin");
        let mut f = LinearFilter::new(&gam.sensors.inertial, DT_S);
        f.reset_to(0.3);
        for _ in 0..1000 {
            assert!((f.step(0.3) - 0.3).abs() < 1e-14);
        }
    }

    #[test]
    fn step_noise_is_standard_normal_and_uncorrelated_across_steps_and_draws() {
        // 20 000 steps × 11 draws, as the sensors draw them.
        let steps = 20_000u64;
        let draws: Vec<[f64; 11]> = (0..steps)
            .map(|k| {
                let mut rng = StepNoise::new(42, k);
                std::array::from_fn(|_| StandardNormal.sample(&mut rng))
            })
            .collect();
        let n = (steps * 11) as f64;
        let all = || draws.iter().flatten();
        let mean = all().sum::<f64>() / n;
        let var = all().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        // 1σ of the mean is 1/√n ≈ 0.002 and of the variance √(2/n) ≈ 0.003: allow 5σ.
        assert!(mean.abs() < 0.011, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        // Same channel on consecutive steps, and neighbouring channels in one step.
        let corr = |pairs: &mut dyn Iterator<Item = (f64, f64)>| {
            let (mut sxy, mut m) = (0.0, 0.0);
            for (x, y) in pairs {
                sxy += x * y;
                m += 1.0;
            }
            sxy / m
        };
        let lag_step = corr(&mut draws.windows(2).map(|w| (w[0][0], w[1][0])));
        let lag_draw = corr(&mut draws.iter().map(|d| (d[0], d[1])));
        // 1σ ≈ 1/√20 000 ≈ 0.007.
        assert!(
            lag_step.abs() < 0.035,
            "step-to-step correlation {lag_step}"
        );
        assert!(
            lag_draw.abs() < 0.035,
            "channel-to-channel correlation {lag_draw}"
        );
    }

    #[test]
    fn noise_is_a_function_of_seed_and_step() {
        let opts = NoiseOptions {
            alpha_deg: 0.1,
            gyro_dps: 0.5,
            ..Default::default()
        };
        let draw = |seed, step| {
            let mut s = SensorSignals::default();
            add_noise(&mut s, &opts, seed, step);
            s
        };
        assert_eq!(draw(7, 100), draw(7, 100));
        assert_ne!(draw(7, 100).alpha_rad, draw(8, 100).alpha_rad);
        assert_ne!(draw(7, 100).alpha_rad, draw(7, 101).alpha_rad);
        assert_eq!(draw(7, 100).beta_rad, 0.0, "zero std adds nothing");
    }
}
