//! Straight-and-level trim on the controller's own model: the α, elevator
//! and thrust the autopilot holds in FAILSAFE, starts the autothrottle from
//! and commands when disarmed. It uses the model (the airframe file the
//! autopilot was given), never the plant it flies against.
//!
//! Level flight, wings level, θ = α, β = p = q = r = 0, ISA, no wind; in
//! wind axes with flight-path angle 0:
//!
//! ```text
//! T cos α = D                 D = q̄ S (C_D(α) + C_Dδe(α) δe)
//! L + T sin α = W             L = q̄ S (C_L(α) + C_Lδe(α) δe),  W = m g
//! C_m(α) + C_mδe(α) δe + z_T T / (q̄ S c̄) = 0
//! ```
//!
//! At each α the last two give δe and T (a fixed point, the elevator's drag
//! and the thrust's moment being small), and α is the first root of the
//! lift balance on the model's grid, refined by bisection.

pub use backstep_airframe::TrimCondition;
use backstep_airframe::{trig, ActuatorCommands};

use crate::model::ControllerModel;

/// The model's trim at a condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelTrim {
    pub alpha_rad: f64,
    pub elevator_rad: f64,
    pub thrust_n: f64,
    pub airspeed_mps: f64,
    /// normalised commands that hold the trim (throttle = T / T_max)
    pub commands: ActuatorCommands,
}

/// Why the model has no trim at a condition.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrimError {
    #[error("invalid trim condition: {0}")]
    InvalidCondition(String),
    #[error(
        "no lift solution on the model {model}: level flight at Mach {mach} / {altitude_m} m \
         needs more lift than its C_L table gives"
    )]
    NoLiftSolution {
        model: String,
        mach: f64,
        altitude_m: f64,
    },
    #[error("model {model}: trim elevator {required_deg:.3} deg beyond [{min_deg:.1}, {max_deg:.1}] deg")]
    ElevatorSaturated {
        model: String,
        required_deg: f64,
        min_deg: f64,
        max_deg: f64,
    },
    #[error("model {model}: trim needs {required_thrust_n:.0} N, the engine gives 0..{max_thrust_n:.0} N")]
    ThrottleSaturated {
        model: String,
        required_thrust_n: f64,
        max_thrust_n: f64,
    },
}

/// Fixed-point steps for the elevator and thrust at one α: each shrinks
/// the error by the small coupling of elevator drag and thrust moment.
const ELEVATOR_ITERATIONS: usize = 8;
/// Bisection steps on α: far below f64 resolution of an interval of a rad.
const BISECTION_STEPS: usize = 200;

impl ControllerModel {
    /// Straight-and-level trim of this model at `cond` (see the module).
    ///
    /// # Errors
    /// A condition out of range, no lift solution on the model's grid, or a
    /// trim beyond the elevator's or the engine's limits.
    pub fn trim(&self, cond: &TrimCondition) -> Result<ModelTrim, TrimError> {
        let (atm, airspeed_mps) = cond.air().map_err(TrimError::InvalidCondition)?;
        let qbar_s = 0.5 * atm.density_kgm3 * airspeed_mps * airspeed_mps * self.s_ref_m2;
        let weight_n = self.mass_kg * self.g_mps2;
        let qbar_s_c = qbar_s * self.c_ref_m;
        // (elevator, thrust, lift + thrust's lift − weight) at α
        let balance = |a: f64| {
            let c = self.coefficients(a);
            let mut elevator = 0.0;
            let mut thrust = qbar_s * c.cd / trig::cos(a);
            for _ in 0..ELEVATOR_ITERATIONS {
                elevator = -(c.cm + self.z_thrust_m * thrust / qbar_s_c) / c.cm_de_per_rad;
                thrust = qbar_s * (c.cd + c.cd_de_per_rad * elevator) / trig::cos(a);
            }
            let lift = qbar_s * (c.cl + c.cl_de_per_rad * elevator);
            (elevator, thrust, lift + thrust * trig::sin(a) - weight_n)
        };
        let excess = |a: f64| balance(a).2;
        let no_lift = || TrimError::NoLiftSolution {
            model: self.name.clone(),
            mach: cond.mach,
            altitude_m: cond.altitude_m,
        };
        let nodes = self.longitudinal.grid.points();
        let (mut lo, mut hi) = nodes
            .windows(2)
            .map(|w| (w[0], w[1]))
            .find(|&(a, b)| excess(a) <= 0.0 && excess(b) >= 0.0)
            .ok_or_else(no_lift)?;
        for _ in 0..BISECTION_STEPS {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if excess(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let alpha_rad = 0.5 * (lo + hi);
        let (elevator_rad, thrust_n, _) = balance(alpha_rad);
        let el = &self.surfaces[0];
        if !(el.min_rad..=el.max_rad).contains(&elevator_rad) {
            return Err(TrimError::ElevatorSaturated {
                model: self.name.clone(),
                required_deg: elevator_rad.to_degrees(),
                min_deg: el.min_rad.to_degrees(),
                max_deg: el.max_rad.to_degrees(),
            });
        }
        let max_thrust_n = self.engine.max_thrust_n;
        if !(0.0..=max_thrust_n).contains(&thrust_n) {
            return Err(TrimError::ThrottleSaturated {
                model: self.name.clone(),
                required_thrust_n: thrust_n,
                max_thrust_n,
            });
        }
        Ok(ModelTrim {
            alpha_rad,
            elevator_rad,
            thrust_n,
            airspeed_mps,
            commands: ActuatorCommands {
                elevator_norm: (elevator_rad / el.norm_scale_rad).clamp(-1.0, 1.0),
                throttle: thrust_n / max_thrust_n,
                ..ActuatorCommands::default()
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{FlightCondition, FlightData};

    const AT: TrimCondition = TrimCondition {
        mach: 0.5,
        altitude_m: 1000.0,
    };

    fn model(name: &str) -> ControllerModel {
        let af = backstep_airframe::Airframe::builtin(name).expect("airframe");
        ControllerModel::from_airframe(&af).expect("model")
    }

    /// The trim is a fixed point of the model's own equations: f_α = 0 at
    /// θ = α (no α̇ without pitch rate), and the moment model (with the trim
    /// elevator's moment added) gives no pitching moment.
    #[test]
    fn the_trim_is_an_equilibrium_of_the_model() {
        const F_ALPHA_TOL_RADPS: f64 = 1e-9;
        const MOMENT_TOL_NM: f64 = 1e-6;
        for name in ["gam", "ideal"] {
            let m = model(name);
            let t = m.trim(&AT).expect("trim");
            let atm = backstep_airframe::isa(AT.altitude_m);
            let fc = FlightCondition::from(FlightData {
                alpha_rad: t.alpha_rad,
                beta_rad: 0.0,
                ps_radps: 0.0,
                airspeed_mps: t.airspeed_mps,
                roll_rad: 0.0,
                pitch_rad: t.alpha_rad,
                thrust_n: t.thrust_n,
                qbar_pa: 0.5 * atm.density_kgm3 * t.airspeed_mps * t.airspeed_mps,
            });
            // f_α with the trim elevator's lift
            let c = m.coefficients(t.alpha_rad);
            let cl = c.cl + c.cl_de_per_rad * t.elevator_rad;
            let (f, _) = m.f_alpha_at(&fc, cl, c.cl_alpha_per_rad);
            assert!(f.abs() < F_ALPHA_TOL_RADPS, "{name}: f_α = {f}");
            let (m0, b) = m.moments(&fc, &[0.0; 3]);
            let pitch = m0.y + b[(1, 0)] * t.elevator_rad;
            assert!(pitch.abs() < MOMENT_TOL_NM, "{name}: M = {pitch}");
        }
    }

    /// DESIGN.md §3's trim of the GAM at Mach 0.5 / 1000 m: α 2.54°,
    /// elevons −0.47°, thrust ≈ 10.3 kN (to the precision quoted there).
    #[test]
    fn gam_trims_where_the_design_says() {
        let t = model("gam").trim(&AT).expect("trim");
        assert!((t.alpha_rad.to_degrees() - 2.54).abs() < 0.02, "{t:?}");
        assert!((t.elevator_rad.to_degrees() + 0.47).abs() < 0.05, "{t:?}");
        assert!((t.thrust_n - 10.3e3).abs() < 0.3e3, "{t:?}");
    }

    /// The F-16 file (written from JSBSim's f16.xml) trims near where
    /// JSBSim trims its own aircraft with the FCS bypassed at Mach 0.5 /
    /// 1000 m (docs/jsbsim.md: α 1.66°, δh −1.17°). The model leaves out the
    /// leading-edge flap and puts C_m about the c.g. only through the thrust
    /// line, so the match is to a few tenths of a degree, not exact.
    #[test]
    fn f16_trims_near_jsbsims_own_trim() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../airframe/airframes/f16.toml");
        let af = backstep_airframe::Airframe::load(&path).expect("f16.toml validates");
        let m = ControllerModel::from_airframe(&af).expect("model");
        let t = m.trim(&AT).expect("trim");
        const ALPHA_TOL_DEG: f64 = 0.3;
        assert!(
            (t.alpha_rad.to_degrees() - 1.66).abs() < ALPHA_TOL_DEG,
            "{t:?}"
        );
        assert!(t.elevator_rad.to_degrees().abs() < 5.0, "{t:?}");
    }

    /// More mass needs more lift: a heavier model trims at a larger α.
    #[test]
    fn a_heavier_model_trims_at_a_larger_alpha() {
        let m = model("gam");
        let mut heavy = m.clone();
        heavy.mass_kg *= 1.2;
        assert!(heavy.trim(&AT).expect("trim").alpha_rad > m.trim(&AT).expect("trim").alpha_rad);
    }

    #[test]
    fn impossible_conditions_are_refused() {
        let m = model("gam");
        assert!(matches!(
            m.trim(&TrimCondition { mach: -1.0, ..AT }),
            Err(TrimError::InvalidCondition(_))
        ));
        assert!(matches!(
            m.trim(&TrimCondition { mach: 0.05, ..AT }),
            Err(TrimError::NoLiftSolution { .. })
        ));
    }
}
