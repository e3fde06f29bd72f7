//! Atmospheric disturbances of the 6-DOF plant: Dryden turbulence after MIL-F-8785C
//! §3.7 (linear u_g, v_g, w_g and angular p_g, q_g, r_g) and the discrete 1 − cos gust
//! of §3.7.5. docs/turbulence.md derives and cites every formula here.
//!
//! **Frozen turbulence.** MIL-F-8785C defines the turbulence as a field frozen in the
//! air mass, a stochastic process in the distance ξ flown through it, with spatial
//! spectra Φ(Ω), Ω in rad/m; an aircraft at airspeed V meets it in time as
//! Φ(ω) = Φ(ω/V)/V. The generator here is that spatial process itself: six shaping
//! filters in ξ, driven by spatial white noise, discretised **exactly** (matrix
//! exponential and Van Loan's noise covariance) on a fixed grid of
//! [`Dryden::grid_step_m`] (a fiftieth of the shortest scale length), linearly
//! interpolated between grid points, and advanced by V·dt each physics step. The
//! airspeed enters only through the distance, so the sequence is exact at every
//! speed, the same seed gives the same field in space whatever the speed or the
//! physics rate, and the filters are discretised once, not per step.
//!
//! **Intensities and scale lengths** are those of the altitude where the generator
//! is built (the trim altitude, or the altitude when a SIM_TURB* option changes):
//! MIL-F-8785C's low-altitude model below 1000 ft, its medium/high-altitude model
//! (probability-of-exceedance table) from 2000 ft, and a linear blend of the two
//! models' parameters between 1000 and 2000 ft, as MATLAB's Dryden blocks describe.
//! All components are applied along body axes (the spec's medium/high-altitude
//! convention; at low altitude it aligns u_g with the mean wind, which this plant
//! does not model separately).
//!
//! **Signs.** The plant subtracts the disturbance from the aircraft's motion:
//! air-relative velocity v − v_wind − v_g and air-relative rates ω − ω_g. For a rate
//! to act like the gradient it stands for, that needs p_g = ∂w_g/∂y,
//! q_g = −∂w_g/∂x, r_g = +∂v_g/∂x (MIL-F-8785C prints q_g = ∂w_g/∂x and
//! r_g = −∂v_g/∂x, the other orientation; the spectra are the same either way).

use crate::sensors::StepNoise;
use crate::state::AirDisturbance;
use backstep_airframe::{interp, trig, Grid};
use nalgebra::{DMatrix, SMatrix, SVector, SymmetricEigen, UnitQuaternion, Vector3};
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// Feet in metres.
pub const M_PER_FT: f64 = 0.3048;
/// A knot in m/s.
pub const MPS_PER_KT: f64 = 1852.0 / 3600.0;

/// Below this altitude the low-altitude formulas (L_w = h) are evaluated at it
/// instead: they vanish at the ground (JSBSim's FGWinds clips at the same 10 ft).
pub const MIN_TURBULENCE_ALTITUDE_FT: f64 = 10.0;

/// Grid points per shortest scale length (L_u, L_v, L_w, 3b/π): the interpolation
/// between them changes the spectra by < 0.5 % below Ω = 1/(4 · shortest length).
const GRID_POINTS_PER_SHORTEST_LENGTH: f64 = 50.0;

/// Keys that separate the turbulence's random streams from the sensor noise's (which
/// uses the seed itself) and from each other.
const TURBULENCE_STREAM: u64 = 0x7442_5d1f_e0c3_a9b1;
const INITIAL_STATE_STREAM: u64 = 0x1c6e_93a7_4f28_d05b;

/// MIL-F-8785C §3.7: the three intensities the spec names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TurbulenceLevel {
    Light,
    Moderate,
    Severe,
}

impl TurbulenceLevel {
    pub const ALL: [TurbulenceLevel; 3] = [
        TurbulenceLevel::Light,
        TurbulenceLevel::Moderate,
        TurbulenceLevel::Severe,
    ];

    /// Parameter code (SIM_TURB): 1..=3 (0 = off).
    pub fn code(self) -> u32 {
        match self {
            TurbulenceLevel::Light => 1,
            TurbulenceLevel::Moderate => 2,
            TurbulenceLevel::Severe => 3,
        }
    }

    pub fn from_code(code: u32) -> Option<TurbulenceLevel> {
        TurbulenceLevel::ALL.into_iter().find(|l| l.code() == code)
    }

    /// Wind speed at 20 ft, W20 (MIL-F-8785C §3.7.2.1 and Fig. 11: light 15 kt,
    /// moderate 30 kt, severe 45 kt).
    pub fn wind_at_20ft_mps(self) -> f64 {
        MPS_PER_KT
            * match self {
                TurbulenceLevel::Light => 15.0,
                TurbulenceLevel::Moderate => 30.0,
                TurbulenceLevel::Severe => 45.0,
            }
    }

    /// The curve of [`EXCEEDANCE_SIGMA_FTPS`] (MIL-F-8785C §3.7.2.1: light 10⁻²,
    /// moderate 10⁻³, severe 10⁻⁵).
    fn exceedance_curve(self) -> usize {
        match self {
            TurbulenceLevel::Light => 2,
            TurbulenceLevel::Moderate => 3,
            TurbulenceLevel::Severe => 5,
        }
    }
}

/// The altitudes of MIL-F-8785C Fig. 7 (ft), the nodes of [`EXCEEDANCE_SIGMA_FTPS`].
pub const EXCEEDANCE_ALTITUDE_FT: [f64; 12] = [
    500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0,
    80000.0,
];

/// MIL-F-8785C Fig. 7, "Turbulence intensity — medium/high altitude": σ (ft/s) against
/// altitude for the probabilities of exceedance 2·10⁻¹, 10⁻¹, 10⁻², 10⁻³, 10⁻⁴, 10⁻⁵,
/// 10⁻⁶ (one row each), as tabulated in JSBSim's FGWinds ("Figure 7 from p. 49 of
/// MIL-F-8785C"); linearly interpolated in altitude, held beyond the ends.
pub const EXCEEDANCE_SIGMA_FTPS: [[f64; 12]; 7] = [
    [3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0],
    [8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0],
    [
        11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1,
    ],
    [
        15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1,
    ],
    [
        18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2,
    ],
];

/// Upper end of the low-altitude model and lower end of the medium/high-altitude one
/// (MIL-F-8785C §3.7.2.1, §3.7.2.3).
pub const LOW_ALTITUDE_TOP_FT: f64 = 1000.0;
pub const HIGH_ALTITUDE_BOTTOM_FT: f64 = 2000.0;
/// Medium/high-altitude scale length L_u = L_v = L_w (MIL-F-8785C §3.7.2.1).
pub const HIGH_ALTITUDE_SCALE_FT: f64 = 1750.0;

/// Intensities σ and scale lengths L of the three linear components (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenParams {
    pub sigma_u_mps: f64,
    pub sigma_v_mps: f64,
    pub sigma_w_mps: f64,
    pub scale_u_m: f64,
    pub scale_v_m: f64,
    pub scale_w_m: f64,
}

impl DrydenParams {
    /// MIL-F-8785C's intensities and scale lengths at `altitude_m` for `level`, the
    /// intensities multiplied by `intensity_scale` (see the module docs).
    pub fn at(level: TurbulenceLevel, altitude_m: f64, intensity_scale: f64) -> DrydenParams {
        let h_ft = (altitude_m / M_PER_FT).max(MIN_TURBULENCE_ALTITUDE_FT);
        let p = if h_ft <= LOW_ALTITUDE_TOP_FT {
            low_altitude_ft(level, h_ft)
        } else if h_ft >= HIGH_ALTITUDE_BOTTOM_FT {
            high_altitude_ft(level, h_ft)
        } else {
            let low = low_altitude_ft(level, LOW_ALTITUDE_TOP_FT);
            let high = high_altitude_ft(level, HIGH_ALTITUDE_BOTTOM_FT);
            let f = (h_ft - LOW_ALTITUDE_TOP_FT) / (HIGH_ALTITUDE_BOTTOM_FT - LOW_ALTITUDE_TOP_FT);
            let mix = |a: f64, b: f64| a + f * (b - a);
            DrydenParams {
                sigma_u_mps: mix(low.sigma_u_mps, high.sigma_u_mps),
                sigma_v_mps: mix(low.sigma_v_mps, high.sigma_v_mps),
                sigma_w_mps: mix(low.sigma_w_mps, high.sigma_w_mps),
                scale_u_m: mix(low.scale_u_m, high.scale_u_m),
                scale_v_m: mix(low.scale_v_m, high.scale_v_m),
                scale_w_m: mix(low.scale_w_m, high.scale_w_m),
            }
        };
        // `p` is in feet and ft/s.
        let s = intensity_scale * M_PER_FT;
        DrydenParams {
            sigma_u_mps: p.sigma_u_mps * s,
            sigma_v_mps: p.sigma_v_mps * s,
            sigma_w_mps: p.sigma_w_mps * s,
            scale_u_m: p.scale_u_m * M_PER_FT,
            scale_v_m: p.scale_v_m * M_PER_FT,
            scale_w_m: p.scale_w_m * M_PER_FT,
        }
    }

    /// One-sided spatial spectrum of u_g, (m/s)² per rad/m (MIL-F-8785C §3.7.2.2, Dryden
    /// form): Φ_u(Ω) = σ_u² (2 L_u/π) / (1 + (L_u Ω)²). ∫₀^∞ Φ_u dΩ = σ_u².
    pub fn phi_u(&self, omega_radpm: f64) -> f64 {
        let l = self.scale_u_m;
        self.sigma_u_mps.powi(2) * 2.0 * l / PI / (1.0 + (l * omega_radpm).powi(2))
    }

    /// Φ_v(Ω) = σ_v² (L_v/π) (1 + 3 (L_v Ω)²) / (1 + (L_v Ω)²)².
    pub fn phi_v(&self, omega_radpm: f64) -> f64 {
        lateral_spectrum(self.sigma_v_mps, self.scale_v_m, omega_radpm)
    }

    /// Φ_w(Ω) = σ_w² (L_w/π) (1 + 3 (L_w Ω)²) / (1 + (L_w Ω)²)².
    pub fn phi_w(&self, omega_radpm: f64) -> f64 {
        lateral_spectrum(self.sigma_w_mps, self.scale_w_m, omega_radpm)
    }

    /// Φ_p(Ω) = (σ_w²/L_w) · 0.8 (π L_w/(4b))^(1/3) / (1 + (4bΩ/π)²), (rad/s)² per rad/m
    /// (MIL-F-8785C §3.7.2.2; its temporal form divided by V, Ω = ω/V).
    pub fn phi_p(&self, span_m: f64, omega_radpm: f64) -> f64 {
        let (l, b) = (self.scale_w_m, span_m);
        self.sigma_w_mps.powi(2) / l * 0.8 * (PI * l / (4.0 * b)).cbrt()
            / (1.0 + (4.0 * b * omega_radpm / PI).powi(2))
    }

    /// Φ_q(Ω) = Ω² / (1 + (4bΩ/π)²) · Φ_w(Ω).
    pub fn phi_q(&self, span_m: f64, omega_radpm: f64) -> f64 {
        omega_radpm.powi(2) / (1.0 + (4.0 * span_m * omega_radpm / PI).powi(2))
            * self.phi_w(omega_radpm)
    }

    /// Φ_r(Ω) = Ω² / (1 + (3bΩ/π)²) · Φ_v(Ω).
    pub fn phi_r(&self, span_m: f64, omega_radpm: f64) -> f64 {
        omega_radpm.powi(2) / (1.0 + (3.0 * span_m * omega_radpm / PI).powi(2))
            * self.phi_v(omega_radpm)
    }
}

fn lateral_spectrum(sigma: f64, l: f64, omega: f64) -> f64 {
    let x2 = (l * omega).powi(2);
    sigma * sigma * l / PI * (1.0 + 3.0 * x2) / (1.0 + x2).powi(2)
}

/// MIL-F-8785C low altitude (§3.7.2.3, Figs. 10 and 11), in ft and ft/s:
/// L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, σ_w = 0.1 W20,
/// σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4.
fn low_altitude_ft(level: TurbulenceLevel, h_ft: f64) -> DrydenParams {
    let k = 0.177 + 0.000823 * h_ft;
    let sigma_w = 0.1 * level.wind_at_20ft_mps() / M_PER_FT;
    let sigma_u = sigma_w / k.powf(0.4);
    let l_u = h_ft / k.powf(1.2);
    DrydenParams {
        sigma_u_mps: sigma_u,
        sigma_v_mps: sigma_u,
        sigma_w_mps: sigma_w,
        scale_u_m: l_u,
        scale_v_m: l_u,
        scale_w_m: h_ft,
    }
}

/// MIL-F-8785C medium/high altitude (§3.7.2.1, Fig. 7), in ft and ft/s:
/// L = 1750 ft, σ_u = σ_v = σ_w from the probability-of-exceedance curve.
fn high_altitude_ft(level: TurbulenceLevel, h_ft: f64) -> DrydenParams {
    let grid = Grid::new(EXCEEDANCE_ALTITUDE_FT.to_vec())
        .unwrap_or_else(|e| unreachable!("the table's altitudes increase: {e}"));
    let sigma = interp(
        &EXCEEDANCE_SIGMA_FTPS[level.exceedance_curve()],
        grid.locate(h_ft),
    );
    DrydenParams {
        sigma_u_mps: sigma,
        sigma_v_mps: sigma,
        sigma_w_mps: sigma,
        scale_u_m: HIGH_ALTITUDE_SCALE_FT,
        scale_v_m: HIGH_ALTITUDE_SCALE_FT,
        scale_w_m: HIGH_ALTITUDE_SCALE_FT,
    }
}

/// Continuous turbulence as the options ask for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurbulenceSpec {
    pub level: TurbulenceLevel,
    /// Multiplies every intensity σ (1 = the spec's).
    pub intensity_scale: f64,
}

/// The axis a discrete gust blows along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GustAxis {
    BodyX,
    BodyY,
    BodyZ,
    North,
    East,
    Down,
}

impl GustAxis {
    pub const ALL: [GustAxis; 6] = [
        GustAxis::BodyX,
        GustAxis::BodyY,
        GustAxis::BodyZ,
        GustAxis::North,
        GustAxis::East,
        GustAxis::Down,
    ];

    /// Parameter code (SIM_GUST_AXIS): 1..=6 (0 = no gust).
    pub fn code(self) -> u32 {
        match self {
            GustAxis::BodyX => 1,
            GustAxis::BodyY => 2,
            GustAxis::BodyZ => 3,
            GustAxis::North => 4,
            GustAxis::East => 5,
            GustAxis::Down => 6,
        }
    }

    pub fn from_code(code: u32) -> Option<GustAxis> {
        GustAxis::ALL.into_iter().find(|a| a.code() == code)
    }

    /// The axis in body axes at `attitude` (body → NED).
    fn unit_body(self, attitude: &UnitQuaternion<f64>) -> Vector3<f64> {
        match self {
            GustAxis::BodyX => Vector3::x(),
            GustAxis::BodyY => Vector3::y(),
            GustAxis::BodyZ => Vector3::z(),
            GustAxis::North => attitude.inverse_transform_vector(&Vector3::x()),
            GustAxis::East => attitude.inverse_transform_vector(&Vector3::y()),
            GustAxis::Down => attitude.inverse_transform_vector(&Vector3::z()),
        }
    }
}

/// A discrete 1 − cos gust (MIL-F-8785C §3.7.5): the velocity of the air along `axis`
/// is v(x) = (V_m/2)(1 − cos(π x/d_m)) at the distance x flown through the air since
/// `start_s`. The spec's gust rises over d_m and may be combined with others; here it
/// is the full pulse, the spec's rise followed by its mirror image: peak V_m at
/// x = d_m, back to 0 at x = 2 d_m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GustSpec {
    pub axis: GustAxis,
    /// Sim time the gust front reaches the aircraft (s).
    pub start_s: f64,
    /// d_m: the distance over which it rises to its peak (m, > 0).
    pub length_m: f64,
    /// V_m: the air's velocity along `axis` at the peak (m/s; along +z body = downwards
    /// air, which lowers α).
    pub magnitude_mps: f64,
}

impl GustSpec {
    /// v(x) of the pulse, 0 outside 0 ≤ x ≤ 2 d_m.
    pub fn velocity_at(&self, x_m: f64) -> f64 {
        if (0.0..=2.0 * self.length_m).contains(&x_m) {
            0.5 * self.magnitude_mps * (1.0 - trig::cos(PI * x_m / self.length_m))
        } else {
            0.0
        }
    }
}

/// Why a turbulence generator could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TurbulenceError {
    #[error("{what} must be finite and > 0, got {value}")]
    BadLength { what: &'static str, value: f64 },
    #[error("turbulence intensity scale must be finite and >= 0, got {0}")]
    BadScale(f64),
}

/// A linear shaping filter in distance, dx/dξ = A x + B n with n spatial white noise
/// of two-sided intensity π (so that a transfer function G gives the one-sided
/// spectrum |G(jΩ)|², the MIL-F-8785C normalisation ∫₀^∞ Φ dΩ = σ²), sampled exactly
/// every `h` metres: x[k+1] = Φ x[k] + w[k], Φ = e^{A h}, w[k] ~ N(0, Q),
/// Q = ∫₀^h e^{Aτ} B π Bᵀ e^{Aᵀτ} dτ (Van Loan 1978). Outputs are rows on the state.
#[derive(Debug, Clone, PartialEq)]
struct ShapingFilter<const N: usize> {
    transition: SMatrix<f64, N, N>,
    /// A square root of Q (Q = S Sᵀ).
    step_noise: SMatrix<f64, N, N>,
    state: SVector<f64, N>,
}

/// A symmetric positive semi-definite matrix's square root S (M = S Sᵀ) from its
/// eigen-decomposition; round-off below zero counts as zero (a near-singular Q is
/// normal here: over a short step the noise drives the first state far more than the
/// others).
fn psd_sqrt(m: &DMatrix<f64>) -> DMatrix<f64> {
    let sym = (m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let roots = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
    &eig.eigenvectors * DMatrix::from_diagonal(&roots)
}

impl<const N: usize> ShapingFilter<N> {
    /// The filter sampled every `h_m`, its state drawn from the stationary distribution
    /// (P with A P + P Aᵀ + B π Bᵀ = 0) by `initial` normal deviates.
    fn new(a: SMatrix<f64, N, N>, b: SVector<f64, N>, h_m: f64, initial: [f64; N]) -> Self {
        let a_d = DMatrix::from_iterator(N, N, a.iter().copied());
        let qc = DMatrix::from_iterator(N, 1, b.iter().copied());
        let qc = &qc * qc.transpose() * PI;
        // Van Loan: exp([[−A, Qc], [0, Aᵀ]] h) = [[·, Φ⁻¹Q], [0, Φᵀ]].
        let mut m = DMatrix::<f64>::zeros(2 * N, 2 * N);
        m.view_mut((0, 0), (N, N)).copy_from(&(-&a_d * h_m));
        m.view_mut((0, N), (N, N)).copy_from(&(&qc * h_m));
        m.view_mut((N, N), (N, N))
            .copy_from(&(a_d.transpose() * h_m));
        let e = m.exp();
        let phi = e.view((N, N), (N, N)).transpose();
        let q = &phi * e.view((0, N), (N, N));
        // Stationary covariance: (I ⊗ A + A ⊗ I) vec P = −vec Qc (column-major vec).
        let eye = DMatrix::<f64>::identity(N, N);
        let lyap = eye.kronecker(&a_d) + a_d.kronecker(&eye);
        let rhs = DMatrix::from_iterator(N * N, 1, qc.iter().map(|v| -v));
        let p_vec = lyap
            .lu()
            .solve(&rhs)
            .unwrap_or_else(|| unreachable!("A is Hurwitz, so the Lyapunov operator is regular"));
        let p = DMatrix::from_iterator(N, N, p_vec.iter().copied());
        let to_static = |d: &DMatrix<f64>| SMatrix::<f64, N, N>::from_iterator(d.iter().copied());
        let stationary = to_static(&psd_sqrt(&p));
        ShapingFilter {
            transition: to_static(&phi),
            step_noise: to_static(&psd_sqrt(&q)),
            state: stationary * SVector::<f64, N>::from(initial),
        }
    }

    #[inline]
    fn step(&mut self, normals: [f64; N]) {
        self.state = self.transition * self.state + self.step_noise * SVector::from(normals);
    }
}

/// One sample of the turbulence: the air's velocity (body axes, m/s) and rates (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TurbulenceSample {
    pub velocity_mps: Vector3<f64>,
    pub omega_radps: Vector3<f64>,
}

impl TurbulenceSample {
    fn lerp(&self, other: &TurbulenceSample, f: f64) -> TurbulenceSample {
        TurbulenceSample {
            velocity_mps: self.velocity_mps + (other.velocity_mps - self.velocity_mps) * f,
            omega_radps: self.omega_radps + (other.omega_radps - self.omega_radps) * f,
        }
    }
}

/// The Dryden generator (module docs): u_g; v_g with r_g; w_g with q_g; p_g — four
/// shaping filters on four independent noise streams, as MIL-F-8785C couples them.
///
/// States (ξ the distance, L, T the lengths): u: s' = (n − s)/L_u.
/// v (and w): s1' = (n − s1)/L, s2' = (s1 − s2)/L, y = √3 s1 + (1 − √3) s2, so that
/// y = (1 + √3 L σ)/(1 + L σ)² n; the rate's lag z' = (y − z)/T with T = 3b/π for r_g,
/// 4b/π for q_g, so that (y − z)/T = σ/(1 + Tσ) y. p: s' = (n − s)/T_p, T_p = 4b/π.
/// The intensities are output gains only, so the filters do not depend on them.
#[derive(Debug, Clone, PartialEq)]
pub struct Dryden {
    params: DrydenParams,
    span_m: f64,
    grid_step_m: f64,
    stream_key: u64,
    u: ShapingFilter<1>,
    v_r: ShapingFilter<3>,
    w_q: ShapingFilter<3>,
    p: ShapingFilter<1>,
    /// Output gains: u_g = gain_u s; v_g = gain_v y; r_g = gain_v (y − z)/T_r; …
    gain_u: f64,
    gain_v: f64,
    gain_w: f64,
    gain_p: f64,
    t_r_m: f64,
    t_q_m: f64,
    /// Index of the grid point `ahead`.
    grid_index: u64,
    behind: TurbulenceSample,
    ahead: TurbulenceSample,
    /// Distance past `behind`, in [0, grid_step_m).
    offset_m: f64,
}

/// The v/w filter with its rate lag of length `t_m` (see [`Dryden`]).
fn lateral_filter(l: f64, t_m: f64, h_m: f64, initial: [f64; 3]) -> ShapingFilter<3> {
    let s3 = 3f64.sqrt();
    let a = SMatrix::<f64, 3, 3>::new(
        -1.0 / l,
        0.0,
        0.0,
        1.0 / l,
        -1.0 / l,
        0.0,
        s3 / t_m,
        (1.0 - s3) / t_m,
        -1.0 / t_m,
    );
    ShapingFilter::new(a, SVector::<f64, 3>::new(1.0 / l, 0.0, 0.0), h_m, initial)
}

fn first_order(l: f64, h_m: f64, initial: f64) -> ShapingFilter<1> {
    ShapingFilter::new(
        SMatrix::<f64, 1, 1>::new(-1.0 / l),
        SVector::<f64, 1>::new(1.0 / l),
        h_m,
        [initial],
    )
}

/// Eight standard normal deviates of one grid point of one stream.
fn normals(key: u64, index: u64) -> [f64; 8] {
    let mut rng = StepNoise::new(key, index);
    std::array::from_fn(|_| StandardNormal.sample(&mut rng))
}

impl Dryden {
    /// The generator for `params` on an aircraft of span `span_m`, seeded by `seed`
    /// (its own stream: the sensor noise of the same seed is independent of it),
    /// started in its stationary distribution at ξ = 0.
    ///
    /// # Errors
    /// A scale length or span that is not finite and > 0, or a negative intensity.
    pub fn new(params: DrydenParams, span_m: f64, seed: u64) -> Result<Dryden, TurbulenceError> {
        for (what, value) in [
            ("L_u", params.scale_u_m),
            ("L_v", params.scale_v_m),
            ("L_w", params.scale_w_m),
            ("wing span", span_m),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(TurbulenceError::BadLength { what, value });
            }
        }
        for s in [params.sigma_u_mps, params.sigma_v_mps, params.sigma_w_mps] {
            if !(s.is_finite() && s >= 0.0) {
                return Err(TurbulenceError::BadScale(s));
            }
        }
        let t_r_m = 3.0 * span_m / PI;
        let t_q_m = 4.0 * span_m / PI;
        let shortest = [params.scale_u_m, params.scale_v_m, params.scale_w_m, t_r_m]
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        let h = shortest / GRID_POINTS_PER_SHORTEST_LENGTH;
        let stream_key = seed ^ TURBULENCE_STREAM;
        let n0 = normals(seed ^ INITIAL_STATE_STREAM, 0);
        let l_w = params.scale_w_m;
        let mut d = Dryden {
            u: first_order(params.scale_u_m, h, n0[0]),
            v_r: lateral_filter(params.scale_v_m, t_r_m, h, [n0[1], n0[2], n0[3]]),
            w_q: lateral_filter(l_w, t_q_m, h, [n0[4], n0[5], n0[6]]),
            p: first_order(t_q_m, h, n0[7]),
            gain_u: params.sigma_u_mps * (2.0 * params.scale_u_m / PI).sqrt(),
            gain_v: params.sigma_v_mps * (params.scale_v_m / PI).sqrt(),
            gain_w: params.sigma_w_mps * (l_w / PI).sqrt(),
            // |G_p|² = Φ_p(Ω)(1 + (T_p Ω)²), Φ_p as in DrydenParams::phi_p.
            gain_p: (params.sigma_w_mps.powi(2) / l_w * 0.8 * (PI * l_w / (4.0 * span_m)).cbrt())
                .sqrt(),
            params,
            span_m,
            grid_step_m: h,
            stream_key,
            t_r_m,
            t_q_m,
            grid_index: 0,
            behind: TurbulenceSample::default(),
            ahead: TurbulenceSample::default(),
            offset_m: 0.0,
        };
        d.ahead = d.output();
        d.next_grid_point();
        Ok(d)
    }

    /// The outputs at the filters' current state.
    fn output(&self) -> TurbulenceSample {
        let s3 = 3f64.sqrt();
        let lateral = |x: &SVector<f64, 3>| s3 * x[0] + (1.0 - s3) * x[1];
        let (vr, wq) = (&self.v_r.state, &self.w_q.state);
        let (y_v, y_w) = (lateral(vr), lateral(wq));
        TurbulenceSample {
            velocity_mps: Vector3::new(
                self.gain_u * self.u.state[0],
                self.gain_v * y_v,
                self.gain_w * y_w,
            ),
            omega_radps: Vector3::new(
                self.gain_p * self.p.state[0],
                -self.gain_w * (y_w - wq[2]) / self.t_q_m,
                self.gain_v * (y_v - vr[2]) / self.t_r_m,
            ),
        }
    }

    fn next_grid_point(&mut self) {
        self.grid_index += 1;
        let n = normals(self.stream_key, self.grid_index);
        self.u.step([n[0]]);
        self.v_r.step([n[1], n[2], n[3]]);
        self.w_q.step([n[4], n[5], n[6]]);
        self.p.step([n[7]]);
        self.behind = self.ahead;
        self.ahead = self.output();
    }

    /// The turbulence at the current position.
    pub fn sample(&self) -> TurbulenceSample {
        self.behind
            .lerp(&self.ahead, self.offset_m / self.grid_step_m)
    }

    /// Moves `distance_m` (≥ 0; V·dt) along the field and returns the turbulence there.
    pub fn advance(&mut self, distance_m: f64) -> TurbulenceSample {
        self.offset_m += distance_m.max(0.0);
        while self.offset_m >= self.grid_step_m {
            self.offset_m -= self.grid_step_m;
            self.next_grid_point();
        }
        self.sample()
    }

    pub fn params(&self) -> &DrydenParams {
        &self.params
    }

    pub fn span_m(&self) -> f64 {
        self.span_m
    }

    /// The spacing of the exactly sampled grid (m).
    pub fn grid_step_m(&self) -> f64 {
        self.grid_step_m
    }
}

/// The plant's disturbance model: turbulence and a gust, advanced along the distance
/// flown through the air.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbances {
    turbulence: Option<Dryden>,
    gust: Option<GustSpec>,
    /// The distance flown through the air since the gust started, once it has.
    gust_distance_m: Option<f64>,
    now: AirDisturbance,
}

impl Disturbances {
    /// Turbulence at `altitude_m` on an aircraft of span `span_m`, and a gust; `None`
    /// when neither is asked for (the plant then pays one branch per step).
    ///
    /// # Errors
    /// As [`Dryden::new`].
    pub fn new(
        turbulence: Option<TurbulenceSpec>,
        gust: Option<GustSpec>,
        altitude_m: f64,
        span_m: f64,
        seed: u64,
    ) -> Result<Option<Disturbances>, TurbulenceError> {
        if turbulence.is_none() && gust.is_none() {
            return Ok(None);
        }
        let turbulence = match turbulence {
            Some(t) => {
                if !(t.intensity_scale.is_finite() && t.intensity_scale >= 0.0) {
                    return Err(TurbulenceError::BadScale(t.intensity_scale));
                }
                let params = DrydenParams::at(t.level, altitude_m, t.intensity_scale);
                Some(Dryden::new(params, span_m, seed)?)
            }
            None => None,
        };
        if let Some(g) = &gust {
            if !(g.length_m.is_finite() && g.length_m > 0.0) {
                return Err(TurbulenceError::BadLength {
                    what: "gust length",
                    value: g.length_m,
                });
            }
        }
        let mut d = Disturbances {
            turbulence,
            gust,
            gust_distance_m: None,
            now: AirDisturbance::default(),
        };
        if let Some(t) = &d.turbulence {
            let s = t.sample();
            d.now = AirDisturbance {
                velocity_body_mps: s.velocity_mps,
                omega_body_radps: s.omega_radps,
            };
        }
        Ok(Some(d))
    }

    /// The disturbance now.
    pub fn now(&self) -> AirDisturbance {
        self.now
    }

    /// Advances over one physics step flown at `airspeed_mps` for `dt_s`, ending at
    /// sim time `time_end_s` at `attitude` (body → NED), and returns the disturbance
    /// at the step's end.
    pub fn advance(
        &mut self,
        airspeed_mps: f64,
        dt_s: f64,
        time_end_s: f64,
        attitude: &UnitQuaternion<f64>,
    ) -> AirDisturbance {
        let step_m = airspeed_mps.max(0.0) * dt_s;
        let mut d = AirDisturbance::default();
        if let Some(t) = &mut self.turbulence {
            let s = t.advance(step_m);
            d.velocity_body_mps = s.velocity_mps;
            d.omega_body_radps = s.omega_radps;
        }
        if let Some(g) = &self.gust {
            let x = match self.gust_distance_m {
                Some(x) => x + step_m,
                None if time_end_s >= g.start_s => 0.0,
                None => f64::NEG_INFINITY,
            };
            if x.is_finite() {
                self.gust_distance_m = Some(x);
                d.velocity_body_mps += g.axis.unit_body(attitude) * g.velocity_at(x);
            }
        }
        self.now = d;
        d
    }

    pub fn turbulence(&self) -> Option<&Dryden> {
        self.turbulence.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ft/s in the spec's own figures; the conversions are exact.
    const FTPS_TOL: f64 = 1e-9;

    #[test]
    fn low_altitude_intensities_follow_w20() {
        // At 1000 ft the low-altitude model meets σ_u = σ_w = 0.1 W20, L = 1000 ft.
        let p = DrydenParams::at(TurbulenceLevel::Moderate, 1000.0 * M_PER_FT, 1.0);
        let w20 = 30.0 * MPS_PER_KT;
        assert!((p.sigma_w_mps - 0.1 * w20).abs() < FTPS_TOL);
        assert!((p.sigma_u_mps - 0.1 * w20).abs() < FTPS_TOL);
        assert!((p.scale_u_m / M_PER_FT - 1000.0).abs() < 1e-9);
        // At 100 ft: σ_u/σ_w = 1/(0.177 + 0.0823)^0.4, L_w = 100 ft.
        let p = DrydenParams::at(TurbulenceLevel::Light, 100.0 * M_PER_FT, 1.0);
        let ratio = 1.0 / (0.177f64 + 0.0823).powf(0.4);
        assert!((p.sigma_u_mps / p.sigma_w_mps - ratio).abs() < 1e-12);
        assert!((p.scale_w_m / M_PER_FT - 100.0).abs() < 1e-9);
    }

    #[test]
    fn high_altitude_intensities_come_from_the_exceedance_table() {
        // 7500 ft is a node of Fig. 7: 6.7 / 10.1 / 23.6 ft/s.
        for (level, ftps) in [
            (TurbulenceLevel::Light, 6.7),
            (TurbulenceLevel::Moderate, 10.1),
            (TurbulenceLevel::Severe, 23.6),
        ] {
            let p = DrydenParams::at(level, 7500.0 * M_PER_FT, 1.0);
            assert!(
                (p.sigma_w_mps / M_PER_FT - ftps).abs() < FTPS_TOL,
                "{level:?}"
            );
            assert_eq!(p.sigma_u_mps, p.sigma_w_mps);
            assert!((p.scale_w_m / M_PER_FT - 1750.0).abs() < 1e-9);
        }
        // Between 1000 and 2000 ft: halfway between the two models' parameters.
        let mid = DrydenParams::at(TurbulenceLevel::Moderate, 1500.0 * M_PER_FT, 1.0);
        let table_2000 = 9.6 + (2000.0 - 1750.0) / (3750.0 - 1750.0) * (10.6 - 9.6);
        let low_1000 = 0.1 * 30.0 * MPS_PER_KT / M_PER_FT;
        assert!((mid.sigma_w_mps / M_PER_FT - 0.5 * (table_2000 + low_1000)).abs() < 1e-9);
        assert!((mid.scale_w_m / M_PER_FT - 1375.0).abs() < 1e-9);
    }

    #[test]
    fn the_gust_is_a_one_minus_cosine_pulse() {
        let g = GustSpec {
            axis: GustAxis::BodyZ,
            start_s: 1.0,
            length_m: 40.0,
            magnitude_mps: 6.0,
        };
        assert_eq!(g.velocity_at(-1.0), 0.0);
        assert!(g.velocity_at(0.0).abs() < 1e-12);
        assert!((g.velocity_at(20.0) - 3.0).abs() < 1e-12, "half way up");
        assert!((g.velocity_at(40.0) - 6.0).abs() < 1e-12, "peak at d_m");
        assert!((g.velocity_at(60.0) - 3.0).abs() < 1e-12);
        assert!(g.velocity_at(80.0).abs() < 1e-12);
        assert_eq!(g.velocity_at(81.0), 0.0);
    }

    #[test]
    fn the_filters_start_stationary_and_do_not_depend_on_the_intensity() {
        let p = DrydenParams::at(TurbulenceLevel::Moderate, 3000.0, 1.0);
        let a = Dryden::new(p, 10.0, 5).expect("builds");
        let b = Dryden::new(
            DrydenParams::at(TurbulenceLevel::Moderate, 3000.0, 2.0),
            10.0,
            5,
        )
        .expect("builds");
        let (sa, sb) = (a.sample(), b.sample());
        assert!((sb.velocity_mps - sa.velocity_mps * 2.0).norm() < 1e-12);
        assert!((sb.omega_radps - sa.omega_radps * 2.0).norm() < 1e-12);
        // Zero intensity is legal and silent.
        let z = Dryden::new(
            DrydenParams::at(TurbulenceLevel::Moderate, 3000.0, 0.0),
            10.0,
            5,
        )
        .expect("builds");
        assert_eq!(z.sample(), TurbulenceSample::default());
    }
}
