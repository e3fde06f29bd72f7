//! Airframe files: mass, geometry, engine, actuators, sensor dynamics and aerodynamic
//! tables, read from TOML (`airframe/airframes/*.toml`) and validated. Every validation
//! error names the offending field (`aero.longitudinal.alpha_deg: not strictly
//! increasing at index 4`), so a bad file is fixed from the message alone.

use crate::table::{hermite_between, lerp, Grid, GridPoint};
use serde::Deserialize;
use std::path::Path;

const RAD_PER_DEG: f64 = std::f64::consts::PI / 180.0;
const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

/// Which equations of motion the plant integrates for this airframe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AirframeKind {
    /// Full 6-DOF rigid body with aerodynamic tables, actuators, engine and sensors.
    SixDof,
    /// The seed's reduced 5-state model (DESIGN.md §2, eqs. 5–9), u = ω̇_s applied directly.
    Ideal,
}

/// An airframe file that cannot be used, with the reason. `Invalid` names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AirframeError {
    #[error("{origin}: cannot read airframe file: {message}")]
    Io { origin: String, message: String },
    #[error("{origin}: not a valid airframe file: {message}")]
    Parse { origin: String, message: String },
    #[error("{origin}: {field}: {reason}")]
    Invalid {
        origin: String,
        field: String,
        reason: String,
    },
}

impl AirframeError {
    /// The dotted field path for validation errors (`mass.ixx_kgm2`).
    pub fn field(&self) -> Option<&str> {
        match self {
            AirframeError::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }
}

fn invalid(origin: &str, field: impl Into<String>, reason: impl Into<String>) -> AirframeError {
    AirframeError::Invalid {
        origin: origin.to_string(),
        field: field.into(),
        reason: reason.into(),
    }
}

/// Mass and inertia about the c.g., body axes. Inertia tensor
/// `[[ixx, 0, -ixz], [0, iyy, 0], [-ixz, 0, izz]]` (Stevens & Lewis, ixz = +∫xz dm).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassProperties {
    pub mass_kg: f64,
    pub ixx_kgm2: f64,
    pub iyy_kgm2: f64,
    pub izz_kgm2: f64,
    pub ixz_kgm2: f64,
    /// Gravity (flat earth, constant).
    pub g_mps2: f64,
}

impl MassProperties {
    /// The inertia tensor about the c.g. in body axes (Stevens & Lewis sign
    /// convention): [[Ixx, 0, −Ixz], [0, Iyy, 0], [−Ixz, 0, Izz]].
    pub fn inertia_tensor_kgm2(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::new(
            self.ixx_kgm2,
            0.0,
            -self.ixz_kgm2,
            0.0,
            self.iyy_kgm2,
            0.0,
            -self.ixz_kgm2,
            0.0,
            self.izz_kgm2,
        )
    }
}

/// Reference geometry; aerodynamic moments are about the aerodynamic reference point (ARP).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    pub s_ref_m2: f64,
    pub b_ref_m: f64,
    pub c_ref_m: f64,
    /// c.g. position relative to the ARP, body x (forward).
    pub x_cg_m: f64,
    /// c.g. position relative to the ARP, body z (down).
    pub z_cg_m: f64,
}

/// Engine: thrust = throttle (0..1) × `max_thrust_n` along body x, behind a first-order lag.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineSpec {
    pub tau_s: f64,
    pub max_thrust_n: f64,
    /// Thrust line position relative to the ARP, body z (down); pitching moment = T × (z − z_cg).
    pub thrust_line_z_m: f64,
}

/// One control surface: position limits, rate limit and first-order lag 1/(τ s + 1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    pub tau_s: f64,
    pub min_deg: f64,
    pub max_deg: f64,
    pub rate_limit_dps: f64,
}

impl ActuatorSpec {
    pub fn min_rad(&self) -> f64 {
        self.min_deg * RAD_PER_DEG
    }
    pub fn max_rad(&self) -> f64 {
        self.max_deg * RAD_PER_DEG
    }
    pub fn rate_limit_radps(&self) -> f64 {
        self.rate_limit_dps * RAD_PER_DEG
    }
    /// Full-scale deflection for a normalised command of ±1: max(|min|, |max|).
    pub fn full_scale_rad(&self) -> f64 {
        self.min_deg.abs().max(self.max_deg.abs()) * RAD_PER_DEG
    }
    /// The one mapping from normalised commands to deflection, shared with the autopilot:
    /// `norm × max(|min|, |max|)`, then clamped to `[min, max]` (symmetric scaling, so
    /// a normalised command means the same angle in both directions).
    #[inline]
    pub fn norm_to_rad(&self, norm: f64) -> f64 {
        (norm * self.full_scale_rad()).clamp(self.min_rad(), self.max_rad())
    }
    /// Inverse of [`ActuatorSpec::norm_to_rad`] inside the limits (result clamped to −1..1).
    #[inline]
    pub fn rad_to_norm(&self, rad: f64) -> f64 {
        (rad / self.full_scale_rad()).clamp(-1.0, 1.0)
    }
}

/// The three virtual effectors (DESIGN.md §3): elevator = all four elevons together,
/// aileron = differential elevons, rudder.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuators {
    pub elevator: ActuatorSpec,
    pub aileron: ActuatorSpec,
    pub rudder: ActuatorSpec,
}

/// A transfer function num(s)/den(s), coefficients in descending powers of s, order ≤ 2.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransferFunction {
    pub num: Vec<f64>,
    pub den: Vec<f64>,
}

impl TransferFunction {
    /// num(0)/den(0).
    pub fn dc_gain(&self) -> f64 {
        self.num[self.num.len() - 1] / self.den[self.den.len() - 1]
    }
}

/// ADMIRE sensor dynamics (FOI eqs. 2.37–2.39).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpecs {
    /// V_T, α, β, h.
    pub air_data: TransferFunction,
    /// p, q, r.
    pub inertial: TransferFunction,
    /// θ, φ.
    pub attitude: TransferFunction,
}

/// Parameters only the ideal (reduced) model uses.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdealSpec {
    /// C_Y(β) = cy_beta_per_rad × β.
    pub cy_beta_per_rad: f64,
}

/// Generates, for one block of α-tables, the file struct, the validated struct with
/// per-rad values on a rad grid, and the "all tables at one α" struct.
/// `hermite { value / slope, ... }` names the curves that are cubic Hermite through their
/// node slopes; every other table is linear.
macro_rules! aero_block {
    ($section:literal, $Raw:ident, $Tables:ident, $At:ident,
     { $($(#[doc = $doc:literal])* $field:ident <- $raw:ident * $scale:expr;)* }
     hermite { $($hvalue:ident / $hslope:ident),* }) => {
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        struct $Raw {
            alpha_deg: Vec<f64>,
            #[serde(default)]
            real_data: Option<Vec<bool>>,
            $($raw: Vec<f64>,)*
        }

        #[doc = concat!("Validated `[", $section, "]` tables on an α grid in rad, values per rad where a derivative.")]
        #[derive(Debug, Clone, PartialEq)]
        pub struct $Tables {
            pub grid: Grid,
            /// false where the source data are exhausted (held-constant extrapolation).
            pub real_data: Vec<bool>,
            /// every table's value at each grid node, node by node (an interpolation
            /// reads the two nodes around α and blends them field by field)
            pub nodes: Vec<$At>,
        }

        #[doc = concat!("Every `[", $section, "]` table interpolated at one α.")]
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $At {
            $($(#[doc = $doc])* pub $field: f64,)*
        }

        impl $Tables {
            fn from_raw(raw: $Raw, origin: &str) -> Result<$Tables, AirframeError> {
                let grid = check_grid(&raw.alpha_deg, concat!($section, ".alpha_deg"), origin)?;
                let n = raw.alpha_deg.len();
                let real_data = match raw.real_data {
                    Some(v) if v.len() != n => {
                        return Err(invalid(origin, concat!($section, ".real_data"),
                            format!("{} values for {} alpha_deg nodes", v.len(), n)));
                    }
                    Some(v) => v,
                    None => vec![true; n],
                };
                $(
                    let $field: Vec<f64> = check_table(raw.$raw, n, concat!($section, ".", stringify!($raw)), origin)?
                        .into_iter().map(|v| v * $scale).collect();
                )*
                let nodes = (0..n).map(|k| $At { $($field: $field[k],)* }).collect();
                Ok($Tables { grid, real_data, nodes })
            }

            /// One table's values, node by node (`pick` names the table, e.g.
            /// `|n| n.cl`).
            pub fn column(&self, pick: impl Fn(&$At) -> f64) -> Vec<f64> {
                self.nodes.iter().map(pick).collect()
            }

            /// The two nodes around a located α.
            #[inline]
            fn around(&self, g: GridPoint) -> (&$At, &$At) {
                (&self.nodes[g.index], &self.nodes[g.index + 1])
            }

            /// All tables at a located α: linear, except the Hermite curves,
            /// whose slope tables become the curves' own slopes.
            #[inline]
            fn at_point(&self, g: GridPoint) -> $At {
                let (a, b) = self.around(g);
                #[allow(unused_mut)]
                let mut at = $At { $($field: lerp(a.$field, b.$field, g.fraction),)* };
                $(
                    let h = self.grid.spacing_rad(g.index);
                    (at.$hvalue, at.$hslope) = hermite_between(
                        [a.$hvalue, b.$hvalue], [a.$hslope, b.$hslope], g.fraction, h);
                )*
                at
            }
        }
    };
}

aero_block!("aero.longitudinal", RawLongitudinal, LongitudinalTables, LongitudinalAt, {
    /// Wind(stability)-axis lift coefficient.
    cl <- cl * 1.0;
    /// Wind(stability)-axis drag coefficient.
    cd <- cd * 1.0;
    /// Pitching moment coefficient about the ARP.
    cm <- cm * 1.0;
    /// Node slope dC_L/dα per rad (drives the Hermite interpolation of `cl`).
    cl_alpha_per_rad <- cl_alpha_per_deg * DEG_PER_RAD;
    /// Node slope dC_m/dα per rad (drives the Hermite interpolation of `cm`).
    cm_alpha_per_rad <- cm_alpha_per_deg * DEG_PER_RAD;
    /// Per unit q c/(2V).
    cl_q <- cl_q * 1.0;
    /// Per unit q c/(2V).
    cm_q <- cm_q * 1.0;
    /// Per unit α̇ c/(2V).
    cl_alphadot <- cl_alphadot * 1.0;
    /// Per unit α̇ c/(2V).
    cm_alphadot <- cm_alphadot * 1.0;
    /// Elevator (all elevons) lift effectiveness, per rad.
    cl_de_per_rad <- cl_de_per_deg * DEG_PER_RAD;
    /// Elevator drag effectiveness (linear), per rad.
    cd_de_per_rad <- cd_de_per_deg * DEG_PER_RAD;
    /// Elevator pitch effectiveness, per rad.
    cm_de_per_rad <- cm_de_per_deg * DEG_PER_RAD;
}
hermite { cl / cl_alpha_per_rad, cm / cm_alpha_per_rad });

aero_block!("aero.lateral", RawLateral, LateralTables, LateralAt, {
    /// Side force (+ right) per rad of β.
    cy_beta_per_rad <- cy_beta_per_rad * 1.0;
    /// Rolling moment per rad of β.
    cl_roll_beta_per_rad <- cl_roll_beta_per_rad * 1.0;
    /// Yawing moment per rad of β.
    cn_beta_per_rad <- cn_beta_per_rad * 1.0;
    /// Per unit p b/(2V).
    cy_p <- cy_p * 1.0;
    /// Per unit r b/(2V).
    cy_r <- cy_r * 1.0;
    /// Per unit p b/(2V).
    cl_roll_p <- cl_roll_p * 1.0;
    /// Per unit r b/(2V).
    cl_roll_r <- cl_roll_r * 1.0;
    /// Per unit p b/(2V).
    cn_p <- cn_p * 1.0;
    /// Per unit r b/(2V).
    cn_r <- cn_r * 1.0;
    /// Per unit β̇ b/(2V).
    cy_betadot <- cy_betadot * 1.0;
    /// Per unit β̇ b/(2V).
    cl_roll_betadot <- cl_roll_betadot * 1.0;
    /// Per unit β̇ b/(2V).
    cn_betadot <- cn_betadot * 1.0;
    /// Aileron, per rad.
    cy_da_per_rad <- cy_da_per_deg * DEG_PER_RAD;
    /// Aileron, per rad.
    cl_roll_da_per_rad <- cl_roll_da_per_deg * DEG_PER_RAD;
    /// Aileron, per rad.
    cn_da_per_rad <- cn_da_per_deg * DEG_PER_RAD;
    /// Rudder, per rad.
    cy_dr_per_rad <- cy_dr_per_deg * DEG_PER_RAD;
    /// Rudder, per rad.
    cl_roll_dr_per_rad <- cl_roll_dr_per_deg * DEG_PER_RAD;
    /// Rudder, per rad.
    cn_dr_per_rad <- cn_dr_per_deg * DEG_PER_RAD;
    /// Drag increment at 2° of aileron (even in deflection; scaled with (δa/2°)²).
    cd_da_2deg <- cd_da_2deg * 1.0;
    /// Drag increment at 2° of rudder (scaled with (δr/2°)²).
    cd_dr_2deg <- cd_dr_2deg * 1.0;
}
hermite {});

impl LongitudinalTables {
    /// All tables at `alpha_rad`, held constant outside the grid. `cl` and `cm` are cubic
    /// Hermite through the node values and node slopes (the 2.5° grid is coarser than
    /// GAM's own breakpoints, see gam.toml), `cl_alpha_per_rad`/`cm_alpha_per_rad` are
    /// the slopes of those curves; every other table is linear.
    #[inline]
    pub fn at(&self, alpha_rad: f64) -> LongitudinalAt {
        let mut at = self.at_point(self.grid.locate(alpha_rad));
        if !self.grid.contains(alpha_rad) {
            // Held constant outside the data: no slope there.
            at.cl_alpha_per_rad = 0.0;
            at.cm_alpha_per_rad = 0.0;
        }
        at
    }

    /// (C_L, dC_L/dα per rad) at `alpha_rad`, the curve the plant flies.
    pub fn cl_and_slope(&self, alpha_rad: f64) -> (f64, f64) {
        let at = self.at(alpha_rad);
        (at.cl, at.cl_alpha_per_rad)
    }
}

impl LateralTables {
    /// All tables at `alpha_rad` (linear interpolation, held constant outside the grid).
    #[inline]
    pub fn at(&self, alpha_rad: f64) -> LateralAt {
        self.at_point(self.grid.locate(alpha_rad))
    }
}

/// All aerodynamic tables of an airframe.
#[derive(Debug, Clone, PartialEq)]
pub struct AeroTables {
    pub longitudinal: LongitudinalTables,
    pub lateral: LateralTables,
}

impl AeroTables {
    /// (α grid in rad, C_L values).
    pub fn cl_table(&self) -> (&[f64], Vec<f64>) {
        let lon = &self.longitudinal;
        (lon.grid.points_rad(), lon.column(|n| n.cl))
    }
    /// (α grid in rad, C_D values).
    pub fn cd_table(&self) -> (&[f64], Vec<f64>) {
        let lon = &self.longitudinal;
        (lon.grid.points_rad(), lon.column(|n| n.cd))
    }
    /// (α grid in rad, C_m values).
    pub fn cm_table(&self) -> (&[f64], Vec<f64>) {
        let lon = &self.longitudinal;
        (lon.grid.points_rad(), lon.column(|n| n.cm))
    }
    /// (α grid in rad, C_Y_β per rad).
    pub fn cy_beta_table(&self) -> (&[f64], Vec<f64>) {
        let lat = &self.lateral;
        (lat.grid.points_rad(), lat.column(|n| n.cy_beta_per_rad))
    }
    /// C_L(α) as the plant uses it (Hermite, see [`LongitudinalTables::at`]).
    #[inline]
    pub fn cl(&self, alpha_rad: f64) -> f64 {
        let lon = &self.longitudinal;
        let g = lon.grid.locate(alpha_rad);
        let (a, b) = lon.around(g);
        hermite_between(
            [a.cl, b.cl],
            [a.cl_alpha_per_rad, b.cl_alpha_per_rad],
            g.fraction,
            lon.grid.spacing_rad(g.index),
        )
        .0
    }
    /// C_D(α) (linear).
    #[inline]
    pub fn cd(&self, alpha_rad: f64) -> f64 {
        let lon = &self.longitudinal;
        let g = lon.grid.locate(alpha_rad);
        let (a, b) = lon.around(g);
        lerp(a.cd, b.cd, g.fraction)
    }
    /// The α range (rad) over which the tables hold real data (`real_data = true`).
    pub fn alpha_valid_range_rad(&self) -> (f64, f64) {
        let pts = self.longitudinal.grid.points_rad();
        let first = self.longitudinal.real_data.iter().position(|&r| r);
        let last = self.longitudinal.real_data.iter().rposition(|&r| r);
        match (first, last) {
            (Some(a), Some(b)) => (pts[a], pts[b]),
            _ => (f64::NAN, f64::NAN),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAero {
    longitudinal: RawLongitudinal,
    lateral: RawLateral,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAirframe {
    name: String,
    kind: AirframeKind,
    mass: MassProperties,
    geometry: Geometry,
    engine: EngineSpec,
    actuators: Actuators,
    sensors: SensorSpecs,
    aero: RawAero,
    ideal: Option<IdealSpec>,
}

/// A validated airframe. All fields carry SI units in their names; tables are per rad.
#[derive(Debug, Clone, PartialEq)]
pub struct Airframe {
    pub name: String,
    /// Where it was loaded from (file path or `builtin:NAME`), for messages.
    pub origin: String,
    pub kind: AirframeKind,
    pub mass: MassProperties,
    pub geometry: Geometry,
    pub engine: EngineSpec,
    pub actuators: Actuators,
    pub sensors: SensorSpecs,
    pub aero: AeroTables,
    /// Present (and required) for `kind = "ideal"`.
    pub ideal: Option<IdealSpec>,
}

const GAM_TOML: &str = include_str!("../airframes/gam.toml");
const IDEAL_TOML: &str = include_str!("../airframes/ideal.toml");

impl Airframe {
    /// Parses and validates an airframe file's text; `origin` names it in errors.
    ///
    /// # Errors
    /// [`AirframeError::Parse`] for TOML syntax, a missing or unknown field or a wrong
    /// type (the message quotes the field and line); [`AirframeError::Invalid`] for a
    /// value that makes no physical sense, naming the field.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Airframe, AirframeError> {
        let raw: RawAirframe = toml::from_str(text).map_err(|e| AirframeError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        validate_mass(&raw.mass, origin)?;
        validate_geometry(&raw.geometry, origin)?;
        positive(raw.engine.tau_s, "engine.tau_s", origin)?;
        positive(raw.engine.max_thrust_n, "engine.max_thrust_n", origin)?;
        finite(raw.engine.thrust_line_z_m, "engine.thrust_line_z_m", origin)?;
        for (name, spec) in [
            ("elevator", &raw.actuators.elevator),
            ("aileron", &raw.actuators.aileron),
            ("rudder", &raw.actuators.rudder),
        ] {
            validate_actuator(spec, name, origin)?;
        }
        for (name, tf) in [
            ("air_data", &raw.sensors.air_data),
            ("inertial", &raw.sensors.inertial),
            ("attitude", &raw.sensors.attitude),
        ] {
            validate_transfer_function(tf, &format!("sensors.{name}"), origin)?;
        }
        let longitudinal = LongitudinalTables::from_raw(raw.aero.longitudinal, origin)?;
        let lateral = LateralTables::from_raw(raw.aero.lateral, origin)?;
        let aero = AeroTables {
            longitudinal,
            lateral,
        };
        if !aero.longitudinal.real_data.iter().any(|&r| r) {
            return Err(invalid(
                origin,
                "aero.longitudinal.real_data",
                "no node holds real data",
            ));
        }
        match (raw.kind, &raw.ideal) {
            (AirframeKind::Ideal, None) => {
                return Err(invalid(
                    origin,
                    "ideal",
                    "kind = \"ideal\" needs an [ideal] table (cy_beta_per_rad)",
                ))
            }
            (AirframeKind::Ideal, Some(i)) => {
                finite(i.cy_beta_per_rad, "ideal.cy_beta_per_rad", origin)?
            }
            (AirframeKind::SixDof, _) => {}
        }
        Ok(Airframe {
            name: raw.name,
            origin: origin.to_string(),
            kind: raw.kind,
            mass: raw.mass,
            geometry: raw.geometry,
            engine: raw.engine,
            actuators: raw.actuators,
            sensors: raw.sensors,
            aero,
            ideal: raw.ideal,
        })
    }

    /// Reads and validates an airframe file.
    ///
    /// # Errors
    /// [`AirframeError::Io`] when the file cannot be read, else as [`Airframe::from_toml_str`].
    pub fn load(path: &Path) -> Result<Airframe, AirframeError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| AirframeError::Io {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        Airframe::from_toml_str(&text, &origin)
    }

    /// The airframes compiled into the crate: `"gam"` and `"ideal"`.
    pub fn builtin(name: &str) -> Option<Airframe> {
        let text = match name {
            "gam" => GAM_TOML,
            "ideal" => IDEAL_TOML,
            _ => return None,
        };
        // The built-in files are checked by the crate's tests, so a failure here is a
        // build defect; report it as "not available" rather than panic.
        Airframe::from_toml_str(text, &format!("builtin:{name}")).ok()
    }

    /// Names accepted by [`Airframe::builtin`].
    pub const BUILTIN_NAMES: &'static [&'static str] = &["gam", "ideal"];

    /// The text of a built-in airframe file.
    pub fn builtin_text(name: &str) -> Option<&'static str> {
        match name {
            "gam" => Some(GAM_TOML),
            "ideal" => Some(IDEAL_TOML),
            _ => None,
        }
    }
}

fn finite(v: f64, field: &str, origin: &str) -> Result<(), AirframeError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(origin, field, format!("must be finite, got {v}")))
    }
}

fn positive(v: f64, field: &str, origin: &str) -> Result<(), AirframeError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(origin, field, format!("must be positive, got {v}")))
    }
}

fn validate_mass(m: &MassProperties, origin: &str) -> Result<(), AirframeError> {
    positive(m.mass_kg, "mass.mass_kg", origin)?;
    positive(m.ixx_kgm2, "mass.ixx_kgm2", origin)?;
    positive(m.iyy_kgm2, "mass.iyy_kgm2", origin)?;
    positive(m.izz_kgm2, "mass.izz_kgm2", origin)?;
    finite(m.ixz_kgm2, "mass.ixz_kgm2", origin)?;
    positive(m.g_mps2, "mass.g_mps2", origin)?;
    // The x–z block must be positive definite, else the tensor has a non-positive principal moment.
    if m.ixx_kgm2 * m.izz_kgm2 <= m.ixz_kgm2 * m.ixz_kgm2 {
        return Err(invalid(
            origin,
            "mass.ixz_kgm2",
            format!(
                "inertia tensor not positive definite: ixz^2 = {} >= ixx*izz = {}",
                m.ixz_kgm2 * m.ixz_kgm2,
                m.ixx_kgm2 * m.izz_kgm2
            ),
        ));
    }
    Ok(())
}

fn validate_geometry(g: &Geometry, origin: &str) -> Result<(), AirframeError> {
    positive(g.s_ref_m2, "geometry.s_ref_m2", origin)?;
    positive(g.b_ref_m, "geometry.b_ref_m", origin)?;
    positive(g.c_ref_m, "geometry.c_ref_m", origin)?;
    finite(g.x_cg_m, "geometry.x_cg_m", origin)?;
    finite(g.z_cg_m, "geometry.z_cg_m", origin)
}

fn validate_actuator(a: &ActuatorSpec, name: &str, origin: &str) -> Result<(), AirframeError> {
    let field = |f: &str| format!("actuators.{name}.{f}");
    positive(a.tau_s, &field("tau_s"), origin)?;
    positive(a.rate_limit_dps, &field("rate_limit_dps"), origin)?;
    finite(a.min_deg, &field("min_deg"), origin)?;
    finite(a.max_deg, &field("max_deg"), origin)?;
    // Zero deflection must be reachable: trim and the normalised mapping assume it.
    if !(a.min_deg <= 0.0 && a.max_deg >= 0.0 && a.min_deg < a.max_deg) {
        return Err(invalid(
            origin,
            field("min_deg"),
            format!(
                "need min_deg <= 0 <= max_deg and min_deg < max_deg, got [{}, {}]",
                a.min_deg, a.max_deg
            ),
        ));
    }
    Ok(())
}

fn validate_transfer_function(
    tf: &TransferFunction,
    field: &str,
    origin: &str,
) -> Result<(), AirframeError> {
    let den = &tf.den;
    if den.is_empty() || den.len() > 3 {
        return Err(invalid(
            origin,
            format!("{field}.den"),
            format!("order 0..2 supported, got {} coefficients", den.len()),
        ));
    }
    if tf.num.is_empty() || tf.num.len() > den.len() {
        return Err(invalid(
            origin,
            format!("{field}.num"),
            "must have 1..=len(den) coefficients (proper transfer function)",
        ));
    }
    for (i, v) in tf.num.iter().chain(den.iter()).enumerate() {
        if !v.is_finite() {
            return Err(invalid(
                origin,
                field,
                format!("coefficient {i} is not finite"),
            ));
        }
    }
    // For order ≤ 2, all denominator coefficients of one sign <=> stable; a zero
    // leading or constant term would change the order or lose the DC gain.
    let sign = den[0].signum();
    if den.iter().any(|&c| c == 0.0 || c.signum() != sign) {
        return Err(invalid(
            origin,
            format!("{field}.den"),
            format!("must be stable with nonzero coefficients of one sign, got {den:?}"),
        ));
    }
    Ok(())
}

fn check_grid(alpha_deg: &[f64], field: &str, origin: &str) -> Result<Grid, AirframeError> {
    if alpha_deg.len() < 2 {
        return Err(invalid(
            origin,
            field,
            format!("needs at least 2 nodes, got {}", alpha_deg.len()),
        ));
    }
    for (i, v) in alpha_deg.iter().enumerate() {
        if !v.is_finite() {
            return Err(invalid(origin, field, format!("not finite at index {i}")));
        }
        if i > 0 && *v <= alpha_deg[i - 1] {
            return Err(invalid(
                origin,
                field,
                format!(
                    "not strictly increasing at index {i} ({} after {})",
                    v,
                    alpha_deg[i - 1]
                ),
            ));
        }
    }
    Grid::new(alpha_deg.iter().map(|a| a * RAD_PER_DEG).collect())
        .map_err(|e| invalid(origin, field, e.to_string()))
}

fn check_table(
    values: Vec<f64>,
    n: usize,
    field: &str,
    origin: &str,
) -> Result<Vec<f64>, AirframeError> {
    if values.len() != n {
        return Err(invalid(
            origin,
            field,
            format!("{} values for {} alpha_deg nodes", values.len(), n),
        ));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(invalid(origin, field, format!("not finite at index {i}")));
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_files_parse_and_validate() {
        for name in Airframe::BUILTIN_NAMES {
            let text = Airframe::builtin_text(name).expect("listed");
            if let Err(e) = Airframe::from_toml_str(text, name) {
                panic!("{e}");
            }
            assert!(Airframe::builtin(name).is_some());
        }
        assert!(Airframe::builtin("nope").is_none());
    }

    /// norm → rad → norm inside the limits: a multiply and a divide of round-off.
    const ROUND_TRIP_TOL: f64 = 1e-12;

    #[test]
    fn normalised_mapping_is_symmetric_and_clamped() {
        let spec = ActuatorSpec {
            tau_s: 0.05,
            min_deg: -30.0,
            max_deg: 25.0,
            rate_limit_dps: 150.0,
        };
        // Full scale is max(|min|, |max|) = 30°, clamped to [−30°, 25°].
        assert!((spec.norm_to_rad(1.0) - 25.0_f64.to_radians()).abs() < ROUND_TRIP_TOL);
        assert!((spec.norm_to_rad(-1.0) + 30.0_f64.to_radians()).abs() < ROUND_TRIP_TOL);
        assert!((spec.norm_to_rad(0.5) - 15.0_f64.to_radians()).abs() < ROUND_TRIP_TOL);
        let x = -0.2;
        assert!((spec.rad_to_norm(spec.norm_to_rad(x)) - x).abs() < ROUND_TRIP_TOL);
    }
}
