//! Aerodynamic coefficients from the airframe tables — pure functions that the
//! controller's model can reuse (same tables, same interpolation, same signs).
//!
//! Build-up (all about the ARP, per the airframe file):
//! C_L = C_L(α) + C_Lq q̂ + C_Lα̇ α̇̂ + C_Lδe δe, C_D = C_D(α) + C_Dδe δe + ΔC_D(δa) + ΔC_D(δr),
//! C_m likewise with C_mq, C_mα̇, C_mδe; C_Y, C_l, C_n = β, p̂, r̂, β̇̂, δa, δr derivatives at α.
//! Hats: p̂ = p b/(2V), q̂ = q c/(2V), r̂ = r b/(2V), α̇̂ = α̇ c/(2V), β̇̂ = β̇ b/(2V).

use crate::airframe::{Airframe, LateralAt, LateralTables, LongitudinalAt, LongitudinalTables};
use crate::table::{Grid, GridPoint};

const RAD_PER_DEG: f64 = std::f64::consts::PI / 180.0;
/// The aileron/rudder drag increments in the file are given at this deflection.
const DRAG_INCREMENT_REF_RAD: f64 = 2.0 * RAD_PER_DEG;

/// Flow angles, non-dimensional rates and surface deflections (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AeroInput {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub p_hat: f64,
    pub q_hat: f64,
    pub r_hat: f64,
    pub alphadot_hat: f64,
    pub betadot_hat: f64,
    pub elevator_rad: f64,
    pub aileron_rad: f64,
    pub rudder_rad: f64,
}

/// Wind-axis lift and drag, body side force (+ right), body moments about the ARP.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AeroCoefficients {
    pub cl: f64,
    pub cd: f64,
    pub cy: f64,
    pub cl_roll: f64,
    pub cm: f64,
    pub cn: f64,
}

/// Coefficients per unit α̇̂ and β̇̂ at the current α. The plant needs them apart
/// because α̇ depends on the force that depends on α̇ (solved in closed form).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UnsteadyDerivatives {
    pub cl_alphadot: f64,
    pub cm_alphadot: f64,
    pub cy_betadot: f64,
    pub cl_roll_betadot: f64,
    pub cn_betadot: f64,
}

/// All coefficients, α̇ and β̇ terms included.
pub fn coefficients(af: &Airframe, input: &AeroInput) -> AeroCoefficients {
    let (mut c, u) = quasi_steady(af, input);
    c.cl += u.cl_alphadot * input.alphadot_hat;
    c.cm += u.cm_alphadot * input.alphadot_hat;
    c.cy += u.cy_betadot * input.betadot_hat;
    c.cl_roll += u.cl_roll_betadot * input.betadot_hat;
    c.cn += u.cn_betadot * input.betadot_hat;
    c
}

/// Coefficients WITHOUT the α̇/β̇ terms (`alphadot_hat`, `betadot_hat` ignored), and the
/// unsteady derivatives to add them.
#[inline]
pub fn quasi_steady(af: &Airframe, input: &AeroInput) -> (AeroCoefficients, UnsteadyDerivatives) {
    let lon = af.aero.longitudinal.at(input.alpha_rad);
    let lat = af.aero.lateral.at(input.alpha_rad);
    (build(&lon, &lat, input), unsteady(&lon, &lat))
}

#[inline]
fn build(lon: &LongitudinalAt, lat: &LateralAt, i: &AeroInput) -> AeroCoefficients {
    let da_rel = i.aileron_rad / DRAG_INCREMENT_REF_RAD;
    let dr_rel = i.rudder_rad / DRAG_INCREMENT_REF_RAD;
    AeroCoefficients {
        cl: lon.cl + lon.cl_q * i.q_hat + lon.cl_de_per_rad * i.elevator_rad,
        cd: lon.cd
            + lon.cd_de_per_rad * i.elevator_rad
            + lat.cd_da_2deg * da_rel * da_rel
            + lat.cd_dr_2deg * dr_rel * dr_rel,
        cm: lon.cm + lon.cm_q * i.q_hat + lon.cm_de_per_rad * i.elevator_rad,
        cy: lat.cy_beta_per_rad * i.beta_rad
            + lat.cy_p * i.p_hat
            + lat.cy_r * i.r_hat
            + lat.cy_da_per_rad * i.aileron_rad
            + lat.cy_dr_per_rad * i.rudder_rad,
        cl_roll: lat.cl_roll_beta_per_rad * i.beta_rad
            + lat.cl_roll_p * i.p_hat
            + lat.cl_roll_r * i.r_hat
            + lat.cl_roll_da_per_rad * i.aileron_rad
            + lat.cl_roll_dr_per_rad * i.rudder_rad,
        cn: lat.cn_beta_per_rad * i.beta_rad
            + lat.cn_p * i.p_hat
            + lat.cn_r * i.r_hat
            + lat.cn_da_per_rad * i.aileron_rad
            + lat.cn_dr_per_rad * i.rudder_rad,
    }
}

#[inline]
fn unsteady(lon: &LongitudinalAt, lat: &LateralAt) -> UnsteadyDerivatives {
    UnsteadyDerivatives {
        cl_alphadot: lon.cl_alphadot,
        cm_alphadot: lon.cm_alphadot,
        cy_betadot: lat.cy_betadot,
        cl_roll_betadot: lat.cl_roll_betadot,
        cn_betadot: lat.cn_betadot,
    }
}

/// Four tables on one interval, lane by lane: the lower node's values and the increments to
/// the upper node (the same `v1 − v0` that [`crate::table::interp`] computes). Aligned so
/// that a lane-wise loop compiles to paired (SSE2) loads and arithmetic.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(align(16))]
struct Lanes {
    lower: [f64; 4],
    increment: [f64; 4],
}

impl Lanes {
    /// `tables[k]` at interval `i` in lane k (fewer than four tables leave zeros).
    fn new(tables: &[&[f64]], i: usize) -> Lanes {
        let mut l = Lanes::default();
        for (k, t) in tables.iter().enumerate() {
            l.lower[k] = t[i];
            l.increment[k] = t[i + 1] - t[i];
        }
        l
    }
}

/// One interval of the longitudinal tables, as [`quasi_steady`] combines them.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(align(16))]
struct LongitudinalRow {
    /// C_L and C_m (lanes 0 and 1): the interval's cubic Hermite in powers of the fraction
    /// f, y0 + f (m0 + f (c2 + f c3)), with m0, m1 the node slopes × width,
    /// c2 = 3 (y1 − y0) − 2 m0 − m1 and c3 = 2 (y0 − y1) + m0 + m1 (the same cubic as the
    /// Hermite basis form, three multiply-adds to evaluate).
    cubic: [[f64; 4]; 2],
    /// Lanes (C_L, C_m, C_D): per unit q̂ (C_D has none) and per unit δe; and
    /// (C_D, C_Lα̇, C_mα̇) themselves.
    per_q: Lanes,
    per_elevator: Lanes,
    values: Lanes,
}

/// c0 + f (c1 + f (c2 + f c3)).
#[inline(always)]
fn cubic_at(c: &[f64; 4], f: f64) -> f64 {
    c[0] + f * (c[1] + f * (c[2] + f * c[3]))
}

/// One interval of the lateral tables.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(align(16))]
struct LateralRow {
    /// Lanes (C_Y, C_l, C_n) per unit of β, p̂, r̂, δa, δr.
    per_input: [Lanes; 5],
    /// (C_Yβ̇, C_lβ̇, C_nβ̇, ΔC_D(δa)) and (ΔC_D(δr)).
    values: [Lanes; 2],
}

/// One interval of the packed C_L curve: its index (as a float) and the next, between
/// which the grid position of an α in it lies, and its cubic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ClInterval {
    /// NaN when the interval holds nothing (every α is then looked up in full).
    lo: f64,
    hi: f64,
    cubic: [f64; 4],
}

/// One interval of the packed rows, both the longitudinal and the lateral one (copied, so
/// that an evaluation in it reads them at fixed places, without an index or its bounds
/// checks), and its index (as a float) and the next, between which the grid position of an
/// α in it lies: the 6-DOF plant's RK4 stages and next step keep the interval of the step's
/// α while theirs stay in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RowInterval {
    /// NaN when the interval holds nothing (every α is then looked up in full).
    lo: f64,
    hi: f64,
    longitudinal: LongitudinalRow,
    lateral: LateralRow,
}

/// The aerodynamic tables laid out for the plant's hot loop: per α interval, the tables that
/// [`quasi_steady`] multiplies by the same input side by side, so that an evaluation reads
/// one longitudinal and one lateral row. The same tables and interpolation as
/// [`quasi_steady`], equal to round-off (checked by a test): the linear tables and the
/// build-up are the same operations in the same order, the Hermite cubics are evaluated in
/// powers of the fraction.
#[derive(Debug, Clone, PartialEq)]
pub struct PackedAeroTables {
    longitudinal_grid: Grid,
    /// The lateral tables' own grid, or None when its nodes are all longitudinal nodes
    /// (gam: every second one): then the lateral rows are laid out on the longitudinal
    /// intervals — the same piecewise-linear functions, resampled at the extra nodes — and
    /// one interval search serves both.
    lateral_grid: Option<Grid>,
    longitudinal: Vec<LongitudinalRow>,
    lateral: Vec<LateralRow>,
}

impl PackedAeroTables {
    pub(crate) fn new(lon: &LongitudinalTables, lat: &LateralTables) -> PackedAeroTables {
        let none = vec![0.0; lon.cl.len()];
        let longitudinal = (0..lon.grid.points_rad().len() - 1)
            .map(|i| {
                let h = lon.grid.spacing_rad(i);
                let cubic = |y: &[f64], slope: &[f64]| {
                    let (y0, y1) = (y[i], y[i + 1]);
                    let (m0, m1) = (slope[i] * h, slope[i + 1] * h);
                    [
                        y0,
                        m0,
                        3.0 * (y1 - y0) - 2.0 * m0 - m1,
                        2.0 * (y0 - y1) + m0 + m1,
                    ]
                };
                LongitudinalRow {
                    cubic: [
                        cubic(&lon.cl, &lon.cl_alpha_per_rad),
                        cubic(&lon.cm, &lon.cm_alpha_per_rad),
                    ],
                    per_q: Lanes::new(&[&lon.cl_q, &lon.cm_q, &none], i),
                    per_elevator: Lanes::new(
                        &[&lon.cl_de_per_rad, &lon.cm_de_per_rad, &lon.cd_de_per_rad],
                        i,
                    ),
                    values: Lanes::new(&[&lon.cd, &lon.cl_alphadot, &lon.cm_alphadot], i),
                }
            })
            .collect();
        let shared = nodes_lie_on(lat.grid.points_rad(), lon.grid.points_rad());
        let row_grid = if shared { &lon.grid } else { &lat.grid };
        // Every lateral table at the nodes of the grid its rows are built on.
        let on_rows = |t: &[f64]| -> Vec<f64> {
            if shared {
                resampled(t, lat.grid.points_rad(), lon.grid.points_rad())
            } else {
                t.to_vec()
            }
        };
        let per_input = [
            [
                &lat.cy_beta_per_rad,
                &lat.cl_roll_beta_per_rad,
                &lat.cn_beta_per_rad,
            ],
            [&lat.cy_p, &lat.cl_roll_p, &lat.cn_p],
            [&lat.cy_r, &lat.cl_roll_r, &lat.cn_r],
            [
                &lat.cy_da_per_rad,
                &lat.cl_roll_da_per_rad,
                &lat.cn_da_per_rad,
            ],
            [
                &lat.cy_dr_per_rad,
                &lat.cl_roll_dr_per_rad,
                &lat.cn_dr_per_rad,
            ],
        ]
        .map(|t| t.map(|v| on_rows(v)));
        let values = [
            &lat.cy_betadot,
            &lat.cl_roll_betadot,
            &lat.cn_betadot,
            &lat.cd_da_2deg,
            &lat.cd_dr_2deg,
        ]
        .map(|v| on_rows(v));
        let lateral = (0..row_grid.points_rad().len() - 1)
            .map(|i| LateralRow {
                per_input: per_input
                    .each_ref()
                    .map(|t| Lanes::new(&t.each_ref().map(|v| &v[..]), i)),
                values: [
                    Lanes::new(&[&values[0], &values[1], &values[2], &values[3]], i),
                    Lanes::new(&[&values[4]], i),
                ],
            })
            .collect();
        PackedAeroTables {
            longitudinal_grid: lon.grid.clone(),
            lateral_grid: (!shared).then(|| lat.grid.clone()),
            longitudinal,
            lateral,
        }
    }

    /// C_L(α) alone, as [`quasi_steady`] has it.
    #[inline(always)]
    pub fn cl(&self, alpha_rad: f64) -> f64 {
        let GridPoint { index, fraction } = self.longitudinal_grid.locate(alpha_rad);
        cubic_at(&self.longitudinal[index].cubic[0], fraction)
    }

    /// The C_L interval that holds α, for [`PackedAeroTables::cl_near`] (one that holds
    /// nothing on a non-uniform grid, or beyond the grid's ends).
    pub(crate) fn cl_interval(&self, alpha_rad: f64) -> ClInterval {
        let (index, lo) = self.kept_interval(alpha_rad, true);
        ClInterval {
            lo,
            hi: index as f64 + 1.0,
            cubic: self.longitudinal[index].cubic[0],
        }
    }

    /// The longitudinal grid's interval that holds α, for a kept interval ([`ClInterval`],
    /// [`RowInterval`]): its index, and its lower end as a grid position, NaN where a kept
    /// interval would hold nothing (a non-uniform grid, beyond the grid's ends, or not
    /// `usable` for the caller's rows): only where `locate` itself finds this interval
    /// without clamping.
    fn kept_interval(&self, alpha_rad: f64, usable: bool) -> (usize, f64) {
        let g = &self.longitudinal_grid;
        let s = g.uniform_position(alpha_rad);
        let at = g.locate(alpha_rad);
        let lo = at.index as f64;
        let holds = usable && g.is_uniform() && s >= lo && s < lo + 1.0;
        (at.index, if holds { lo } else { f64::NAN })
    }

    /// [`PackedAeroTables::cl`] (the same bits), from `near`'s interval while α lies in it:
    /// there `locate`'s index is the interval's and its clamps do nothing, so the search,
    /// the float-integer round trip and the row's load leave α's dependency chain (the
    /// reduced model's RK4 stages stay within a fraction of a degree of their step).
    #[inline(always)]
    pub(crate) fn cl_near(&self, near: &ClInterval, alpha_rad: f64) -> f64 {
        let s = self.longitudinal_grid.uniform_position(alpha_rad);
        // False for NaN (α or an interval that holds nothing).
        if s >= near.lo && s < near.hi {
            // Exact (Sterbenz, or lo = 0): the fraction `locate` computes.
            cubic_at(&near.cubic, s - near.lo)
        } else {
            self.cl_elsewhere(alpha_rad)
        }
    }

    /// [`PackedAeroTables::cl`] out of line, for α outside the kept interval: rare, so the
    /// search stays out of the caller's registers.
    #[cold]
    #[inline(never)]
    fn cl_elsewhere(&self, alpha_rad: f64) -> f64 {
        self.cl(alpha_rad)
    }

    /// [`PackedAeroTables::cl_near`], taking α's interval when α has left `near`'s.
    #[inline]
    pub(crate) fn cl_updating(&self, near: &mut ClInterval, alpha_rad: f64) -> f64 {
        let s = self.longitudinal_grid.uniform_position(alpha_rad);
        if s >= near.lo && s < near.hi {
            return cubic_at(&near.cubic, s - near.lo);
        }
        self.cl_renewing(near, alpha_rad)
    }

    /// The rest of [`PackedAeroTables::cl_updating`], out of line (α crosses a node rarely).
    #[cold]
    #[inline(never)]
    fn cl_renewing(&self, near: &mut ClInterval, alpha_rad: f64) -> f64 {
        *near = self.cl_interval(alpha_rad);
        self.cl(alpha_rad)
    }

    /// [`quasi_steady`] (the same values to round-off).
    #[inline(always)]
    pub fn quasi_steady(&self, i: &AeroInput) -> (AeroCoefficients, UnsteadyDerivatives) {
        let GridPoint { index, fraction: f } = self.longitudinal_grid.locate(i.alpha_rad);
        let (lat, g) = match &self.lateral_grid {
            None => (&self.lateral[index], f),
            Some(grid) => {
                let GridPoint { index, fraction } = grid.locate(i.alpha_rad);
                (&self.lateral[index], fraction)
            }
        };
        combine(&self.longitudinal[index], f, lat, g, i)
    }

    /// The rows' interval that holds α, for [`PackedAeroTables::quasi_steady_near`] (one
    /// that holds nothing on a non-uniform grid, with a lateral grid of its own, or beyond
    /// the grid's ends).
    pub(crate) fn row_interval(&self, alpha_rad: f64) -> RowInterval {
        // Only where the lateral rows share the longitudinal interval.
        let (index, lo) = self.kept_interval(alpha_rad, self.lateral_grid.is_none());
        RowInterval {
            lo,
            hi: index as f64 + 1.0,
            longitudinal: self.longitudinal[index],
            lateral: self.lateral[index.min(self.lateral.len() - 1)],
        }
    }

    /// [`PackedAeroTables::quasi_steady`] (the same bits), from `near`'s rows while α lies
    /// in its interval: there `locate`'s index is the interval's, its clamps do nothing and
    /// the fraction is the same exact difference (as in [`PackedAeroTables::cl_near`]), so
    /// the search, its float–integer round trip and the rows' indexing leave α's chain.
    #[inline(always)]
    pub(crate) fn quasi_steady_near(
        &self,
        near: &RowInterval,
        i: &AeroInput,
    ) -> (AeroCoefficients, UnsteadyDerivatives) {
        let s = self.longitudinal_grid.uniform_position(i.alpha_rad);
        // False for NaN (α or an interval that holds nothing).
        if s >= near.lo && s < near.hi {
            let f = s - near.lo;
            combine(&near.longitudinal, f, &near.lateral, f, i)
        } else {
            self.quasi_steady_elsewhere(i)
        }
    }

    /// [`PackedAeroTables::quasi_steady`] out of line, for α outside the kept interval.
    #[cold]
    #[inline(never)]
    fn quasi_steady_elsewhere(&self, i: &AeroInput) -> (AeroCoefficients, UnsteadyDerivatives) {
        self.quasi_steady(i)
    }

    /// Moves `near` to α's interval when α has left it.
    #[inline]
    pub(crate) fn follow_rows(&self, near: &mut RowInterval, alpha_rad: f64) {
        let s = self.longitudinal_grid.uniform_position(alpha_rad);
        if !(s >= near.lo && s < near.hi) {
            self.renew_rows(near, alpha_rad);
        }
    }

    #[cold]
    #[inline(never)]
    fn renew_rows(&self, near: &mut RowInterval, alpha_rad: f64) {
        *near = self.row_interval(alpha_rad);
    }
}

/// The build-up of [`quasi_steady`] from the longitudinal row at fraction `f` and the lateral
/// row at fraction `g`.
#[inline(always)]
fn combine(
    lon: &LongitudinalRow,
    f: f64,
    lat: &LateralRow,
    g: f64,
    i: &AeroInput,
) -> (AeroCoefficients, UnsteadyDerivatives) {
    let curve = |k: usize| cubic_at(&lon.cubic[k], f);
    let lin = |l: &Lanes, k: usize| l.lower[k] + f * l.increment[k];
    let (q_hat, de) = (i.q_hat, i.elevator_rad);
    let cl = curve(0) + lin(&lon.per_q, 0) * q_hat + lin(&lon.per_elevator, 0) * de;
    let cm = curve(1) + lin(&lon.per_q, 1) * q_hat + lin(&lon.per_elevator, 1) * de;
    let cd_lon = lin(&lon.values, 0) + lin(&lon.per_elevator, 2) * de;
    let (cl_alphadot, cm_alphadot) = (lin(&lon.values, 1), lin(&lon.values, 2));

    let x = [i.beta_rad, i.p_hat, i.r_hat, i.aileron_rad, i.rudder_rad];
    let c = &lat.per_input;
    // Σ_j (table_j at α) x_j (β, p̂, r̂, δa, δr) as Σ_j lower_j x_j + g Σ_j increment_j x_j:
    // the same sum (to round-off) with the interpolation done once per coefficient.
    let side = |k: usize| {
        let dot = |l: fn(&Lanes) -> &[f64; 4]| {
            l(&c[0])[k] * x[0]
                + l(&c[1])[k] * x[1]
                + l(&c[2])[k] * x[2]
                + l(&c[3])[k] * x[3]
                + l(&c[4])[k] * x[4]
        };
        dot(|l| &l.lower) + g * dot(|l| &l.increment)
    };
    let v = &lat.values;
    let lat_lin = |l: &Lanes, k: usize| l.lower[k] + g * l.increment[k];
    // Symmetric flight (β, p̂, r̂, δa and δr all exactly 0, as in a pure pitch maneuver):
    // every lateral term is a product by zero, so the build-up is C_Y = C_l = C_n = 0
    // and C_D without increments (the same values, up to the sign of a zero).
    let (cd, cy, cl_roll, cn) = if x == [0.0; 5] {
        (cd_lon, 0.0, 0.0, 0.0)
    } else {
        let da_rel = i.aileron_rad / DRAG_INCREMENT_REF_RAD;
        let dr_rel = i.rudder_rad / DRAG_INCREMENT_REF_RAD;
        (
            cd_lon + lat_lin(&v[0], 3) * da_rel * da_rel + lat_lin(&v[1], 0) * dr_rel * dr_rel,
            side(0),
            side(1),
            side(2),
        )
    };
    (
        AeroCoefficients {
            cl,
            cd,
            cm,
            cy,
            cl_roll,
            cn,
        },
        UnsteadyDerivatives {
            cl_alphadot,
            cm_alphadot,
            cy_betadot: lat_lin(&v[0], 0),
            cl_roll_betadot: lat_lin(&v[0], 1),
            cn_betadot: lat_lin(&v[0], 2),
        },
    )
}

/// Nodes this close (rad) count as the same node.
const SAME_NODE_RAD: f64 = 1e-12;

/// Whether every node of `nodes` is also a node of `grid`.
fn nodes_lie_on(nodes: &[f64], grid: &[f64]) -> bool {
    nodes
        .iter()
        .all(|a| grid.iter().any(|b| (a - b).abs() <= SAME_NODE_RAD))
}

/// The piecewise-linear table `values` on `nodes` (held constant beyond them) at each of
/// `at`, a grid that holds every one of `nodes`: the table's own values at its nodes, the
/// linear interpolation between them elsewhere.
fn resampled(values: &[f64], nodes: &[f64], at: &[f64]) -> Vec<f64> {
    let last = nodes.len() - 1;
    at.iter()
        .map(|&a| {
            if let Some(k) = nodes.iter().position(|n| (a - n).abs() <= SAME_NODE_RAD) {
                values[k]
            } else if a < nodes[0] {
                values[0]
            } else if a > nodes[last] {
                values[last]
            } else {
                let k = nodes.partition_point(|&n| n <= a) - 1;
                let f = (a - nodes[k]) / (nodes[k + 1] - nodes[k]);
                values[k] + f * (values[k + 1] - values[k])
            }
        })
        .collect()
}

/// Body-axis force coefficients (C_X forward, C_Z down) from wind-axis lift and drag,
/// as ADMIRE does (C_X = −C_T, C_Z = −C_N; independent of β).
#[inline]
pub fn body_force_coefficients(cl: f64, cd: f64, alpha_rad: f64) -> (f64, f64) {
    let (s, c) = alpha_rad.sin_cos();
    body_force_coefficients_sin_cos(cl, cd, s, c)
}

/// [`body_force_coefficients`] from sin α and cos α (the plant has them from the velocity).
#[inline]
pub fn body_force_coefficients_sin_cos(
    cl: f64,
    cd: f64,
    sin_alpha: f64,
    cos_alpha: f64,
) -> (f64, f64) {
    let (s, c) = (sin_alpha, cos_alpha);
    (cl * s - cd * c, -(cl * c + cd * s))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE_TOL: f64 = 1e-12;

    #[test]
    fn coefficients_at_a_grid_node_are_the_file_values() {
        let af = Airframe::builtin("gam").expect("builtin gam");
        let c = coefficients(
            &af,
            &AeroInput {
                alpha_rad: 5.0_f64.to_radians(),
                elevator_rad: 1.0_f64.to_radians(),
                ..Default::default()
            },
        );
        // gam_m05.toml: CL(5°) = 0.27094, CL_delevon(5°) = 0.018693 /deg; Cm(5°) = 0.00629, Cm_delevon = -0.007939.
        assert!((c.cl - (0.27094 + 0.018693)).abs() < TABLE_TOL);
        assert!((c.cm - (0.00629 - 0.007939)).abs() < TABLE_TOL);
    }

    #[test]
    fn control_signs_follow_the_file_header() {
        let af = Airframe::builtin("gam").expect("builtin gam");
        let one_deg = 1.0_f64.to_radians();
        let base = AeroInput {
            alpha_rad: 0.04,
            ..Default::default()
        };
        let c0 = coefficients(&af, &base);
        let da = coefficients(
            &af,
            &AeroInput {
                aileron_rad: one_deg,
                ..base
            },
        );
        let dr = coefficients(
            &af,
            &AeroInput {
                rudder_rad: one_deg,
                ..base
            },
        );
        assert!(da.cl_roll > c0.cl_roll, "Cl_da > 0");
        assert!(dr.cn < c0.cn, "Cn_dr < 0: rudder TE left yaws nose left");
        assert!(da.cd > c0.cd && dr.cd > c0.cd, "drag increments are even");
    }

    #[test]
    fn packed_tables_give_the_values_of_quasi_steady() {
        /// Round-off allowance (the coefficients are of order one).
        const PACKED_TOL: f64 = 1e-14;
        let af = Airframe::builtin("gam").expect("builtin gam");
        let packed = &af.aero.packed;
        // gam's lateral grid (every 5°) lies on the longitudinal one (every 2.5°): the
        // lateral rows are resampled onto it, which this test checks too.
        assert!(packed.lateral_grid.is_none());
        // A reproducible spread of inputs over (and beyond) the α grid, NaN included.
        let mut x = 0.5_f64;
        let mut next = || {
            x = (x * 3.7 + 0.123).fract();
            x - 0.5
        };
        let mut alphas: Vec<f64> = (0..3000).map(|_| 1.6 * next()).collect();
        alphas.extend([-0.5, 0.0, 30_f64.to_radians(), 2.0, f64::NAN]);
        for (k, alpha_rad) in alphas.into_iter().enumerate() {
            // Every third input in symmetric flight (no lateral input at all: the packed
            // tables' shortcut), the others with every input.
            let lateral = if k % 3 == 0 { 0.0 } else { 1.0 };
            let input = AeroInput {
                alpha_rad,
                beta_rad: lateral * 0.2 * next(),
                p_hat: lateral * 0.1 * next(),
                q_hat: 0.1 * next(),
                r_hat: lateral * 0.1 * next(),
                alphadot_hat: 0.0,
                betadot_hat: 0.0,
                elevator_rad: 0.5 * next(),
                aileron_rad: lateral * 0.5 * next(),
                rudder_rad: lateral * 0.5 * next(),
            };
            let (c0, u0) = quasi_steady(&af, &input);
            let (c1, u1) = packed.quasi_steady(&input);
            let all = |c: &AeroCoefficients, u: &UnsteadyDerivatives| {
                [
                    c.cl,
                    c.cd,
                    c.cm,
                    c.cy,
                    c.cl_roll,
                    c.cn,
                    u.cl_alphadot,
                    u.cm_alphadot,
                    u.cy_betadot,
                    u.cl_roll_betadot,
                    u.cn_betadot,
                ]
            };
            // Equal to round-off: coefficients of order one, a few ulp.
            for (k, (a, b)) in all(&c0, &u0).iter().zip(all(&c1, &u1)).enumerate() {
                assert!((a - b).abs() <= PACKED_TOL, "#{k}: {a} vs {b} at {input:?}");
            }
            let cl = af.aero.packed.cl(input.alpha_rad);
            assert!((cl - af.aero.cl(input.alpha_rad)).abs() <= PACKED_TOL);
        }
    }

    /// C_L from a kept interval against the full lookup: the same bits for α in the
    /// interval, next to it, on its nodes, beyond the grid and NaN, on gam's uniform grid
    /// and on a non-uniform one (where no interval holds anything).
    #[test]
    fn cl_from_a_kept_interval_is_the_full_lookup() {
        let text = Airframe::builtin_text("gam").expect("gam's text");
        let irregular = text.replacen("alpha_deg = [-10.0, -7.5,", "alpha_deg = [-10.0, -7.0,", 1);
        assert_ne!(irregular, text);
        let uneven = Airframe::from_toml_str(&irregular, "test").expect("uneven grid");
        let gam = Airframe::builtin("gam").expect("builtin gam");
        assert!(!uneven.aero.packed.longitudinal_grid.is_uniform());
        let mut x = 0.25_f64;
        let mut next = || {
            x = (x * 3.7 + 0.123).fract();
            x - 0.5
        };
        let step = 2.5_f64.to_radians();
        let mut alphas: Vec<f64> = (0..4000).map(|_| 2.4 * next()).collect();
        // Nodes and their neighbours (the interval ends), the grid ends, NaN.
        for k in -6..=30 {
            let node = f64::from(k) * step;
            alphas.extend([node, node.next_up(), node.next_down()]);
        }
        alphas.extend([(-10_f64).to_radians(), 60_f64.to_radians(), f64::NAN]);
        for (af, uniform) in [(&gam, true), (&uneven, false)] {
            let p = &af.aero.packed;
            let (mut kept, mut held) = (0, 0);
            let mut moving = p.cl_interval(0.0);
            for (k, &alpha) in alphas.iter().enumerate() {
                let want = p.cl(alpha).to_bits();
                // Intervals of α itself, of a nearby α (often the same one) and of a far one.
                for from in [alpha, alpha + 1e-3 * next(), alphas[(k * 7) % alphas.len()]] {
                    let near = p.cl_interval(from);
                    assert_eq!(
                        p.cl_near(&near, alpha).to_bits(),
                        want,
                        "{alpha} from {from}"
                    );
                    held += usize::from(near.lo.is_finite());
                }
                assert_eq!(p.cl_updating(&mut moving, alpha).to_bits(), want, "{alpha}");
                kept += usize::from(moving.lo.is_finite());
                assert_eq!(p.cl_near(&moving, alpha).to_bits(), want, "{alpha}");
            }
            // The kept intervals are used (gam's α inside its grid, about half of them),
            // never on the uneven grid.
            if uniform {
                let n = alphas.len();
                assert!(kept > n / 3 && held > n, "kept {kept}, held {held} of {n}");
            } else {
                assert_eq!((kept, held), (0, 0));
            }
        }
    }

    /// Every coefficient from a kept rows' interval against the full lookup: the same bits
    /// for α in the interval, next to it, on its nodes, beyond the grid and NaN, with and
    /// without lateral inputs, on gam's grids and on a non-uniform one (where no interval
    /// holds anything), and for an interval that follows α.
    #[test]
    fn coefficients_from_a_kept_row_interval_are_the_full_lookup() {
        let text = Airframe::builtin_text("gam").expect("gam's text");
        let irregular = text.replacen("alpha_deg = [-10.0, -7.5,", "alpha_deg = [-10.0, -7.0,", 1);
        let uneven = Airframe::from_toml_str(&irregular, "test").expect("uneven grid");
        let gam = Airframe::builtin("gam").expect("builtin gam");
        let mut x = 0.25_f64;
        let mut next = || {
            x = (x * 3.7 + 0.123).fract();
            x - 0.5
        };
        let step = 2.5_f64.to_radians();
        let mut alphas: Vec<f64> = (0..1000).map(|_| 2.4 * next()).collect();
        for k in -6..=30 {
            let node = f64::from(k) * step;
            alphas.extend([node, node.next_up(), node.next_down()]);
        }
        alphas.extend([(-10_f64).to_radians(), 60_f64.to_radians(), f64::NAN]);
        let bits = |(c, u): (AeroCoefficients, UnsteadyDerivatives)| {
            [
                c.cl,
                c.cd,
                c.cy,
                c.cl_roll,
                c.cm,
                c.cn,
                u.cl_alphadot,
                u.cm_alphadot,
                u.cy_betadot,
                u.cl_roll_betadot,
                u.cn_betadot,
            ]
            .map(f64::to_bits)
        };
        for (af, uniform) in [(&gam, true), (&uneven, false)] {
            let p = &af.aero.packed;
            let (mut kept, mut held) = (0, 0);
            let mut moving = p.row_interval(0.0);
            for (k, &alpha) in alphas.iter().enumerate() {
                let symmetric = k % 2 == 0;
                let lateral = |v: f64| if symmetric { 0.0 } else { v };
                let input = AeroInput {
                    alpha_rad: alpha,
                    beta_rad: lateral(0.1 * next()),
                    p_hat: lateral(0.05 * next()),
                    q_hat: 0.02 * next(),
                    r_hat: lateral(0.01 * next()),
                    elevator_rad: 0.3 * next(),
                    aileron_rad: lateral(0.3 * next()),
                    rudder_rad: lateral(0.3 * next()),
                    ..AeroInput::default()
                };
                let want = bits(p.quasi_steady(&input));
                for from in [alpha, alpha + 1e-3 * next(), alphas[(k * 7) % alphas.len()]] {
                    let near = p.row_interval(from);
                    assert_eq!(
                        bits(p.quasi_steady_near(&near, &input)),
                        want,
                        "{alpha} from {from}"
                    );
                    held += usize::from(near.lo.is_finite());
                }
                p.follow_rows(&mut moving, alpha);
                kept += usize::from(moving.lo.is_finite());
                assert_eq!(bits(p.quasi_steady_near(&moving, &input)), want, "{alpha}");
            }
            if uniform {
                let n = alphas.len();
                assert!(kept > n / 3 && held > n, "kept {kept}, held {held} of {n}");
            } else {
                assert_eq!((kept, held), (0, 0));
            }
        }
    }

    #[test]
    fn resampling_keeps_a_piecewise_linear_table() {
        let nodes = [0.0, 1.0, 3.0];
        let values = [0.0, 10.0, 6.0];
        let at = [-1.0, 0.0, 0.5, 1.0, 2.0, 3.0, 4.0];
        assert!(nodes_lie_on(&nodes, &at) && !nodes_lie_on(&at, &nodes));
        let r = resampled(&values, &nodes, &at);
        for (got, want) in r.iter().zip([0.0, 0.0, 5.0, 10.0, 8.0, 6.0, 6.0]) {
            assert!((got - want).abs() <= TABLE_TOL, "{r:?}");
        }
    }

    #[test]
    fn body_axes_rotation_of_lift_and_drag() {
        let (cx, cz) = body_force_coefficients(1.0, 0.1, 0.0);
        assert!((cx + 0.1).abs() < TABLE_TOL && (cz + 1.0).abs() < TABLE_TOL);
    }
}
