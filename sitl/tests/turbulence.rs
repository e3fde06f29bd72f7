//! Turbulence and gusts: the generated spectra against MIL-F-8785C's Dryden forms,
//! determinism, the frozen field, and what a gust does to the plant's α.
// the platform's trigonometry, an independent reference to the project's
#![allow(clippy::disallowed_methods)]

use backstep_sitl::turbulence::{Dryden, DrydenParams, TurbulenceSample};
use backstep_sitl::{
    ActuatorCommands, Airframe, GustAxis, GustSpec, Plant, PlantError, PlantOptions, TrimCondition,
    TurbulenceLevel, TurbulenceSpec,
};
use std::f64::consts::PI;

const M05_1000M: TrimCondition = TrimCondition {
    mach: 0.5,
    altitude_m: 1000.0,
};

/// The flight the spectra are measured on: gam's span, 1000 m (3281 ft: the
/// medium/high-altitude model, L = 1750 ft), moderate, 170 m/s sampled at 100 Hz.
const SPAN_M: f64 = 10.0;
const AIRSPEED_MPS: f64 = 170.0;
const SAMPLE_HZ: f64 = 100.0;
/// 2^20 samples (2.9 h of flight); Welch segments of 4096 samples (41 s).
const SAMPLES: usize = 1 << 20;
const SEGMENT: usize = 4096;

/// Band-averaged PSD within 10 % of the analytic one: the narrowest band holds 4
/// frequency bins of 511 half-overlapping Hann segments, a standard error of about 3 %,
/// so 10 % is over three standard errors; an error in the form (a first-order v, a
/// missing √3 zero, a factor √2 in σ) moves some band by 25 % or more.
const PSD_REL_TOL: f64 = 0.10;
/// Sample variance within 10 % of σ²: the record is 3300 integral scales L_u/V long, a
/// standard error of about 2.5 %.
const VARIANCE_REL_TOL: f64 = 0.10;

fn params() -> DrydenParams {
    DrydenParams::at(TurbulenceLevel::Moderate, 1000.0, 1.0)
}

fn record(seed: u64, airspeed_mps: f64, sample_hz: f64, n: usize) -> Vec<TurbulenceSample> {
    let mut d = Dryden::new(params(), SPAN_M, seed).expect("builds");
    let step_m = airspeed_mps / sample_hz;
    (0..n).map(|_| d.advance(step_m)).collect()
}

/// In-place radix-2 FFT of (re, im).
fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let ang = -2.0 * PI / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (s, c) = (ang * k as f64).sin_cos();
                let (a, b) = (start + k, start + k + len / 2);
                let (xr, xi) = (re[b] * c - im[b] * s, re[b] * s + im[b] * c);
                re[b] = re[a] - xr;
                im[b] = im[a] - xi;
                re[a] += xr;
                im[a] += xi;
            }
        }
        len <<= 1;
    }
}

/// Welch's one-sided PSD (units² per Hz) with half-overlapping Hann segments; bin k is
/// at k fs / SEGMENT.
fn welch(x: &[f64], fs: f64) -> Vec<f64> {
    let w: Vec<f64> = (0..SEGMENT)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / SEGMENT as f64).cos())
        .collect();
    let u: f64 = w.iter().map(|v| v * v).sum();
    let mut psd = vec![0.0; SEGMENT / 2 + 1];
    let mut count = 0;
    let mut start = 0;
    while start + SEGMENT <= x.len() {
        let seg = &x[start..start + SEGMENT];
        let mean = seg.iter().sum::<f64>() / SEGMENT as f64;
        let mut re: Vec<f64> = seg.iter().zip(&w).map(|(v, w)| (v - mean) * w).collect();
        let mut im = vec![0.0; SEGMENT];
        fft(&mut re, &mut im);
        for (k, p) in psd.iter_mut().enumerate() {
            let one_sided = if k == 0 || k == SEGMENT / 2 { 1.0 } else { 2.0 };
            *p += one_sided * (re[k] * re[k] + im[k] * im[k]) / (fs * u);
        }
        count += 1;
        start += SEGMENT / 2;
    }
    psd.iter().map(|p| p / count as f64).collect()
}

/// The analytic PSD of the sampled signal in units² per Hz: the spatial Φ(Ω) seen at
/// V (Φ(f) = Φ(2πf/V) 2π/V), folded about the sampling rate as sampling folds it.
fn sampled_psd(phi: &dyn Fn(f64) -> f64, f: f64, fs: f64, v: f64) -> f64 {
    let at = |f: f64| phi(2.0 * PI * f.abs() / v) * 2.0 * PI / v;
    // One-sided: the two-sided spectrum's images at f + k fs and −f + k fs.
    (-400..=400)
        .map(|k| 0.5 * (at(f + k as f64 * fs) + at(-f + k as f64 * fs)))
        .sum()
}

/// Octave bands from 0.1 Hz to 25.6 Hz: (measured, analytic) band means.
fn bands(x: &[f64], phi: &dyn Fn(f64) -> f64) -> Vec<(f64, f64, f64)> {
    let psd = welch(x, SAMPLE_HZ);
    let df = SAMPLE_HZ / SEGMENT as f64;
    let mut out = Vec::new();
    let mut lo = 0.1;
    while lo < 25.0 {
        let hi = 2.0 * lo;
        let bins: Vec<usize> = (0..psd.len())
            .filter(|&k| (lo..hi).contains(&(k as f64 * df)))
            .collect();
        let measured = bins.iter().map(|&k| psd[k]).sum::<f64>() / bins.len() as f64;
        let analytic = bins
            .iter()
            .map(|&k| sampled_psd(phi, k as f64 * df, SAMPLE_HZ, AIRSPEED_MPS))
            .sum::<f64>()
            / bins.len() as f64;
        out.push((lo, measured, analytic));
        lo = hi;
    }
    out
}

fn check_spectrum(name: &str, x: &[f64], phi: &dyn Fn(f64) -> f64) {
    for (lo, measured, analytic) in bands(x, phi) {
        let rel = measured / analytic - 1.0;
        eprintln!("{name}: band from {lo:5.1} Hz: {:+5.1} %", 100.0 * rel);
        assert!(
            rel.abs() <= PSD_REL_TOL,
            "{name}: band from {lo} Hz: PSD {measured:.4e} vs Dryden {analytic:.4e} ({:+.1} %)",
            100.0 * rel
        );
    }
}

fn variance(x: &[f64]) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64
}

#[test]
fn velocity_and_rate_spectra_match_the_dryden_forms() {
    let rec = record(11, AIRSPEED_MPS, SAMPLE_HZ, SAMPLES);
    let p = params();
    let series = |f: &dyn Fn(&TurbulenceSample) -> f64| rec.iter().map(f).collect::<Vec<_>>();
    let (u, v, w) = (
        series(&|s| s.velocity_mps.x),
        series(&|s| s.velocity_mps.y),
        series(&|s| s.velocity_mps.z),
    );
    check_spectrum("u_g", &u, &|o| p.phi_u(o));
    check_spectrum("v_g", &v, &|o| p.phi_v(o));
    check_spectrum("w_g", &w, &|o| p.phi_w(o));
    check_spectrum("p_g", &series(&|s| s.omega_radps.x), &|o| {
        p.phi_p(SPAN_M, o)
    });
    check_spectrum("q_g", &series(&|s| s.omega_radps.y), &|o| {
        p.phi_q(SPAN_M, o)
    });
    check_spectrum("r_g", &series(&|s| s.omega_radps.z), &|o| {
        p.phi_r(SPAN_M, o)
    });
    for (name, x, sigma) in [
        ("u_g", &u, p.sigma_u_mps),
        ("v_g", &v, p.sigma_v_mps),
        ("w_g", &w, p.sigma_w_mps),
    ] {
        let rel = variance(x) / (sigma * sigma) - 1.0;
        eprintln!("{name}: variance {:+5.1} % from σ²", 100.0 * rel);
        assert!(
            rel.abs() <= VARIANCE_REL_TOL,
            "{name}: variance {:.4} vs σ² {:.4} ({:+.1} %)",
            variance(x),
            sigma * sigma,
            100.0 * rel
        );
    }
}

/// q_g = −∂w_g/∂x and r_g = +∂v_g/∂x (filtered), so that ω − ω_g is the rate the
/// airframe feels: q_g is negatively correlated with the rate of change of w_g met in
/// flight, r_g positively with v_g's.
#[test]
fn rotary_turbulence_has_the_sign_of_the_gradient_it_stands_for() {
    let rec = record(12, AIRSPEED_MPS, SAMPLE_HZ, 1 << 17);
    let corr = |rate: &dyn Fn(&TurbulenceSample) -> f64, vel: &dyn Fn(&TurbulenceSample) -> f64| {
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for k in 1..rec.len() - 1 {
            let x = rate(&rec[k]);
            let y = vel(&rec[k + 1]) - vel(&rec[k - 1]);
            sxy += x * y;
            sxx += x * x;
            syy += y * y;
        }
        sxy / (sxx * syy).sqrt()
    };
    let q = corr(&|s| s.omega_radps.y, &|s| s.velocity_mps.z);
    let r = corr(&|s| s.omega_radps.z, &|s| s.velocity_mps.y);
    // The rates are the gradients through a lag of 4b/π and 3b/π, while a difference
    // of samples 1.7 m apart holds every wavenumber up to π/1.7 rad/m: the correlation
    // is partial (measured −0.34 and +0.34 for these seeds; the standard error of an
    // estimate over 10⁵ samples of a nearly white difference is about 0.01), but its
    // sign is the sign convention.
    eprintln!("corr(q_g, Δw_g) = {q:.3}, corr(r_g, Δv_g) = {r:.3}");
    assert!(q < -0.2, "corr(q_g, Δw_g) = {q}");
    assert!(r > 0.2, "corr(r_g, Δv_g) = {r}");
}

#[test]
fn same_seed_same_field_and_the_field_is_frozen_in_space() {
    let a = record(3, AIRSPEED_MPS, SAMPLE_HZ, 5000);
    assert_eq!(a, record(3, AIRSPEED_MPS, SAMPLE_HZ, 5000));
    assert_ne!(a, record(4, AIRSPEED_MPS, SAMPLE_HZ, 5000));
    // Twice the speed at twice the rate meets the same air at the same points: the
    // airspeed enters only through the distance flown (frozen turbulence).
    let slow = record(3, 100.0, 100.0, 5000);
    let fast = record(3, 200.0, 200.0, 5000);
    for (s, f) in slow.iter().zip(&fast) {
        assert!((s.velocity_mps - f.velocity_mps).norm() <= 1e-9);
        assert!((s.omega_radps - f.omega_radps).norm() <= 1e-12);
    }
}

fn gam_airframe() -> Airframe {
    Airframe::builtin("gam").expect("built in")
}

fn gam(opts: PlantOptions) -> Plant {
    Plant::new(gam_airframe(), opts, &M05_1000M).expect("gam plant")
}

/// Steps at the trim commands until `until_s`.
fn fly_to(plant: &mut Plant, until_s: f64) {
    let cmd: ActuatorCommands = plant.trim_point().commands;
    while plant.time_s() < until_s - 0.5 * plant.dt_s() {
        plant.step(&cmd);
    }
}

/// An upward 1 − cos gust of 5 m/s, peaking 10 m (59 ms) after it starts, raises α by
/// atan(5/V) at the peak, before the airframe has answered: the twin plant without the
/// gust gives the airframe's own motion. Within 10 %: over the rise the heave
/// response L_α/(m V) ≈ 1.6 1/s takes back about 5 %.
#[test]
fn a_vertical_gust_raises_alpha_by_its_angle_at_the_peak() {
    const GUST_MPS: f64 = 5.0;
    const LENGTH_M: f64 = 10.0;
    const REL_TOL: f64 = 0.10;
    let gust = GustSpec {
        axis: GustAxis::BodyZ,
        start_s: 0.5,
        length_m: LENGTH_M,
        // Air moving up (−z body) meets the wing from below.
        magnitude_mps: -GUST_MPS,
    };
    let still = PlantOptions {
        sensor_dynamics: false,
        ..Default::default()
    };
    let mut with = gam(PlantOptions {
        gust: Some(gust),
        ..still
    });
    let mut without = gam(still);
    let v = with.trim_point().airspeed_mps;
    let peak_s = gust.start_s + LENGTH_M / v;
    fly_to(&mut with, peak_s);
    fly_to(&mut without, peak_s);
    let d_alpha = with.true_air_data().1 - without.true_air_data().1;
    let expected = (GUST_MPS / v).atan();
    assert!(
        (d_alpha / expected - 1.0).abs() <= REL_TOL,
        "Δα {:.3}° vs atan(w/V) {:.3}°",
        d_alpha.to_degrees(),
        expected.to_degrees()
    );
    // The vane (no sensor dynamics) reads the air-relative α, gust included, and the
    // truth's accessors agree with the model's air data.
    assert_eq!(with.sensors().alpha_rad, with.true_air_data().1);
    assert!((with.truth().alpha_rad() - with.true_air_data().1).abs() < 1e-12);
    // After the pulse (2 d_m) the gust is gone.
    fly_to(&mut with, peak_s + 2.0 * LENGTH_M / v);
    assert_eq!(with.disturbance().velocity_body_mps.norm(), 0.0);
}

#[test]
fn turbulence_reaches_the_plant_deterministically() {
    let opts = PlantOptions {
        seed: 9,
        turbulence: Some(TurbulenceSpec {
            level: TurbulenceLevel::Moderate,
            intensity_scale: 1.0,
        }),
        ..Default::default()
    };
    let mut a = gam(opts);
    let mut b = gam(opts);
    let mut calm = gam(PlantOptions::default());
    fly_to(&mut a, 0.5);
    fly_to(&mut b, 0.5);
    fly_to(&mut calm, 0.5);
    assert_eq!(a.truth(), b.truth(), "same seed, same flight");
    assert!(a.disturbance().velocity_body_mps.norm() > 0.0);
    assert!((a.truth().alpha_rad() - a.true_air_data().1).abs() < 1e-12);
    assert_ne!(a.truth().alpha_rad(), calm.truth().alpha_rad());
    // The turbulence takes the flight's altitude and the airframe's span.
    let t = a.turbulence().expect("on");
    assert_eq!(
        *t.params(),
        DrydenParams::at(TurbulenceLevel::Moderate, 1000.0, 1.0)
    );
    assert_eq!(t.span_m(), gam_airframe().geometry.b_ref_m);
}

#[test]
fn the_ideal_model_refuses_turbulence_and_gusts() {
    let turbulent = PlantOptions {
        turbulence: Some(TurbulenceSpec {
            level: TurbulenceLevel::Light,
            intensity_scale: 1.0,
        }),
        ..Default::default()
    };
    let err = Plant::new(
        Airframe::builtin("ideal").expect("built in"),
        turbulent,
        &M05_1000M,
    )
    .expect_err("refused");
    assert!(matches!(err, PlantError::Unsupported { .. }), "{err}");
    assert!(err.to_string().contains("6-DOF"), "{err}");
    let mut plant = Plant::new(
        Airframe::builtin("ideal").expect("built in"),
        PlantOptions::default(),
        &M05_1000M,
    )
    .expect("ideal plant");
    let gusty = PlantOptions {
        gust: Some(GustSpec {
            axis: GustAxis::Down,
            start_s: 1.0,
            length_m: 50.0,
            magnitude_mps: 3.0,
        }),
        ..Default::default()
    };
    assert!(plant.set_options(gusty).is_err());
    assert_eq!(
        *plant.options(),
        PlantOptions::default(),
        "unchanged on error"
    );
}

/// SIM_TURB switched on in flight (as a PARAM_SET does) starts the turbulence at
/// once, fully developed, at the altitude flown then; switched off, it stops.
#[test]
fn turbulence_switches_on_and_off_in_flight() {
    let mut plant = gam(PlantOptions::default());
    fly_to(&mut plant, 0.2);
    assert_eq!(plant.disturbance(), Default::default());
    let severe = PlantOptions {
        turbulence: Some(TurbulenceSpec {
            level: TurbulenceLevel::Severe,
            intensity_scale: 1.0,
        }),
        ..Default::default()
    };
    plant.set_options(severe).expect("accepted");
    assert!(plant.disturbance().velocity_body_mps.norm() > 0.0);
    let altitude = plant.truth().altitude_m();
    assert_eq!(
        *plant.turbulence().expect("on").params(),
        DrydenParams::at(TurbulenceLevel::Severe, altitude, 1.0)
    );
    fly_to(&mut plant, 0.4);
    plant
        .set_options(PlantOptions::default())
        .expect("accepted");
    fly_to(&mut plant, 0.5);
    assert!(plant.turbulence().is_none());
    assert_eq!(plant.disturbance(), Default::default());
}
