//! Straight-and-level trim at a given Mach and altitude.
//!
//! 6-DOF: Newton on (α, elevator, thrust) with θ = α, β = p = q = r = 0, zeroing
//! u̇, ẇ and q̇ of the plant's own equations (same function the plant integrates, so
//! the trim is a fixed point of the plant to Newton precision, not of an approximation).
//! Ideal: θ = α, φ = 0, F_T = q̄ S C_D(α) and L(α) + F_T sin α = m g (see ideal.toml).

use crate::six_dof::{BodyState, Forcing, LocalDensity, RigidBody};
use crate::state::{quaternion, EffectorPositions};
pub use backstep_airframe::TrimCondition;
use backstep_airframe::{trig, ActuatorCommands, Airframe, AirframeKind};
use nalgebra::{Matrix3, Vector3};

/// A trimmed flight condition and the commands that hold it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimPoint {
    pub alpha_rad: f64,
    pub theta_rad: f64,
    pub elevator_rad: f64,
    /// Fraction of `engine.max_thrust_n`.
    pub throttle: f64,
    pub thrust_n: f64,
    pub airspeed_mps: f64,
    pub altitude_m: f64,
    pub mach: f64,
    /// Normalised commands that hold trim.
    pub commands: ActuatorCommands,
}

/// Why no trim was found, with the numbers that show it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrimError {
    #[error("invalid trim condition: {0}")]
    InvalidCondition(String),
    #[error(
        "no lift solution: level flight at Mach {mach} / {altitude_m} m needs C_L = {cl_required:.4}, \
         the airframe data give at most {cl_max:.4} (alpha {alpha_min_deg:.1}..{alpha_max_deg:.1} deg)"
    )]
    NoLiftSolution {
        mach: f64,
        altitude_m: f64,
        cl_required: f64,
        cl_max: f64,
        alpha_min_deg: f64,
        alpha_max_deg: f64,
    },
    #[error(
        "elevator saturated: trim needs {required_deg:.3} deg, limits [{min_deg}, {max_deg}] deg"
    )]
    ElevatorSaturated {
        required_deg: f64,
        min_deg: f64,
        max_deg: f64,
    },
    #[error("throttle saturated: trim needs {required_thrust_n:.0} N of thrust, the engine gives 0..{max_thrust_n:.0} N")]
    ThrottleSaturated {
        required_thrust_n: f64,
        max_thrust_n: f64,
    },
    #[error("trim did not converge in {iterations} iterations (residual {residual:.3e})")]
    NotConverged { iterations: usize, residual: f64 },
}

/// Newton stops when every residual (m/s², rad/s²) is below this.
const RESIDUAL_TOL: f64 = 1e-12;
const MAX_ITERATIONS: usize = 50;

/// Trims `af` at `cond`.
///
/// # Errors
/// [`TrimError`] saying why: invalid condition, not enough lift inside the data,
/// elevator or throttle beyond limits, or no convergence.
pub fn trim(af: &Airframe, cond: &TrimCondition) -> Result<TrimPoint, TrimError> {
    let (atm, vt) = cond.air().map_err(TrimError::InvalidCondition)?;
    let qbar_s = 0.5 * atm.density_kgm3 * vt * vt * af.geometry.s_ref_m2;
    let weight_n = af.mass.mass_kg * af.mass.g_mps2;
    let cl_required = weight_n / qbar_s;
    let (alpha_min, alpha_max) = af.aero.alpha_valid_range_rad();
    let no_lift = |cl_max: f64| TrimError::NoLiftSolution {
        mach: cond.mach,
        altitude_m: cond.altitude_m,
        cl_required,
        cl_max,
        alpha_min_deg: alpha_min.to_degrees(),
        alpha_max_deg: alpha_max.to_degrees(),
    };
    let lon = &af.aero.longitudinal;
    let valid_nodes = || {
        lon.grid
            .points_rad()
            .iter()
            .zip(&lon.real_data)
            .zip(&lon.nodes)
            .filter(|((_, &real), _)| real)
            .map(|((&a, _), node)| (a, node.cl))
    };
    let cl_max = valid_nodes()
        .map(|(_, cl)| cl)
        .fold(f64::NEG_INFINITY, f64::max);
    // First α (on the table, linear between nodes) where C_L reaches the requirement.
    let alpha0 = {
        let nodes: Vec<(f64, f64)> = valid_nodes().collect();
        nodes
            .windows(2)
            .find(|w| w[0].1 <= cl_required && w[1].1 >= cl_required)
            .map(|w| w[0].0 + (cl_required - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0))
    };
    let Some(alpha0) = alpha0 else {
        return Err(no_lift(cl_max));
    };

    let point = match af.kind {
        AirframeKind::Ideal => trim_ideal(af, cond, vt, qbar_s, alpha0)?,
        AirframeKind::SixDof => trim_six_dof(af, cond, vt, qbar_s, alpha0)?,
    };
    if !(alpha_min..=alpha_max).contains(&point.alpha_rad) {
        return Err(no_lift(cl_max));
    }
    Ok(point)
}

fn level_state(vt: f64, alpha: f64, altitude_m: f64) -> BodyState {
    let (s, c) = trig::sin_cos(alpha);
    BodyState {
        position_ned_m: Vector3::new(0.0, 0.0, -altitude_m),
        velocity_body_mps: Vector3::new(vt * c, 0.0, vt * s),
        attitude: quaternion(trig::quaternion_of_euler(0.0, alpha, 0.0)),
        omega_body_radps: Vector3::zeros(),
    }
}

/// Residual (u̇, ẇ, q̇) of the plant's equations at a candidate trim.
fn residual(
    af: &Airframe,
    body: &RigidBody,
    cond: &TrimCondition,
    vt: f64,
    x: &Vector3<f64>,
) -> Vector3<f64> {
    let s = level_state(vt, x[0], cond.altitude_m);
    let d = body.derivative(
        af,
        &s,
        &Forcing {
            effectors: EffectorPositions {
                elevator_rad: x[1],
                ..Default::default()
            },
            thrust_n: x[2],
            wind_ned_mps: Vector3::zeros(),
            disturbance: None,
            air: LocalDensity::isa_at(cond.altitude_m),
        },
    );
    Vector3::new(
        d.velocity_body_mps2.x,
        d.velocity_body_mps2.z,
        d.omega_body_radps2.y,
    )
}

fn trim_six_dof(
    af: &Airframe,
    cond: &TrimCondition,
    vt: f64,
    qbar_s: f64,
    alpha0: f64,
) -> Result<TrimPoint, TrimError> {
    let body = RigidBody::new(af);
    let cd0 = af.aero.cd(alpha0);
    let mut x = Vector3::new(alpha0, 0.0, qbar_s * cd0);
    // Finite-difference steps: small against each unknown's scale, large against round-off.
    let steps = Vector3::new(1e-7, 1e-7, 1e-4 * (1.0 + x[2].abs()));
    let mut r = residual(af, &body, cond, vt, &x);
    let mut iterations = 0;
    while r.amax() > RESIDUAL_TOL {
        if iterations == MAX_ITERATIONS || !r.iter().all(|v| v.is_finite()) {
            return Err(TrimError::NotConverged {
                iterations,
                residual: r.amax(),
            });
        }
        let mut jac = Matrix3::zeros();
        for j in 0..3 {
            let mut xp = x;
            let mut xm = x;
            xp[j] += steps[j];
            xm[j] -= steps[j];
            let col = (residual(af, &body, cond, vt, &xp) - residual(af, &body, cond, vt, &xm))
                / (2.0 * steps[j]);
            jac.set_column(j, &col);
        }
        let Some(dx) = jac.lu().solve(&(-r)) else {
            return Err(TrimError::NotConverged {
                iterations,
                residual: r.amax(),
            });
        };
        x += dx;
        r = residual(af, &body, cond, vt, &x);
        iterations += 1;
    }
    let (alpha, elevator, thrust) = (x[0], x[1], x[2]);
    let el = &af.actuators.elevator;
    if elevator < el.min_rad() || elevator > el.max_rad() {
        return Err(TrimError::ElevatorSaturated {
            required_deg: elevator.to_degrees(),
            min_deg: el.min_deg,
            max_deg: el.max_deg,
        });
    }
    let max_thrust = af.engine.max_thrust_n;
    if !(0.0..=max_thrust).contains(&thrust) {
        return Err(TrimError::ThrottleSaturated {
            required_thrust_n: thrust,
            max_thrust_n: max_thrust,
        });
    }
    let throttle = thrust / max_thrust;
    Ok(TrimPoint {
        alpha_rad: alpha,
        theta_rad: alpha,
        elevator_rad: elevator,
        throttle,
        thrust_n: thrust,
        airspeed_mps: vt,
        altitude_m: cond.altitude_m,
        mach: cond.mach,
        commands: ActuatorCommands {
            elevator_norm: el.rad_to_norm(elevator),
            throttle,
            ..Default::default()
        },
    })
}

fn trim_ideal(
    af: &Airframe,
    cond: &TrimCondition,
    vt: f64,
    qbar_s: f64,
    alpha0: f64,
) -> Result<TrimPoint, TrimError> {
    let weight_n = af.mass.mass_kg * af.mass.g_mps2;
    // h(α) = L + F_T sin α − W with F_T = q̄ S C_D(α); bracket around the lift-only guess.
    let h = |a: f64| qbar_s * (af.aero.cl(a) + af.aero.cd(a) * trig::sin(a)) - weight_n;
    let (mut lo, mut hi) = (alpha0 - 0.1, alpha0 + 0.01);
    if !(h(lo) < 0.0 && h(hi) > 0.0) {
        return Err(TrimError::NotConverged {
            iterations: 0,
            residual: h(alpha0).abs(),
        });
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if h(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let alpha = 0.5 * (lo + hi);
    let thrust = qbar_s * af.aero.cd(alpha);
    let max_thrust = af.engine.max_thrust_n;
    let throttle = thrust / max_thrust;
    Ok(TrimPoint {
        alpha_rad: alpha,
        theta_rad: alpha,
        elevator_rad: 0.0,
        throttle,
        thrust_n: thrust,
        airspeed_mps: vt,
        altitude_m: cond.altitude_m,
        mach: cond.mach,
        commands: ActuatorCommands {
            throttle,
            ..Default::default()
        },
    })
}

impl TrimPoint {
    /// The rigid-body state of the trim (air-relative, wings level at pitch θ).
    pub fn body_state(&self) -> BodyState {
        let mut s = level_state(self.airspeed_mps, self.alpha_rad, self.altitude_m);
        s.attitude = quaternion(trig::quaternion_of_euler(0.0, self.theta_rad, 0.0));
        s
    }
}
