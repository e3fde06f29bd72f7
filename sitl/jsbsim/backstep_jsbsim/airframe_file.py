"""`python -m backstep_jsbsim.airframe_file [AIRCRAFT]`: an airframe file for
the controller (airframe/airframes/NAME.toml) written from a JSBSim aircraft
file, every figure commented with the XML function or the JSBSim property it
comes from (docs/jsbsim.md, "F-16 figures for an airframe file").

The coefficient functions are evaluated as [`figures`] does (JSBSim's table
interpolation, β = 0, surfaces 0, Mach 0.5, leading-edge flap, flaps,
speedbrake and gear at 0) on a 5° α grid over the aircraft's data. Per axis
the functions that multiply no state sum to the coefficient; those that
multiply one state (β, a surface, a rate) sum to its derivative; a table
over the elevator or β with no such factor gives its slope about 0.
What JSBSim's file does not hold (actuators, sensors, the engine's lag) is
an ASSUMPTION from the literature named beside it.
"""

import math
import pathlib
import sys

import jsbsim

from .figures import STATES, load, mass_and_geometry

ALPHA = "aero/alpha-rad"
BETA = "aero/beta-rad"
ELEV = "fcs/elevator-pos-rad"
AIL = {"fcs/aileron-pos-rad", "fcs/left-aileron-pos-rad"}
RUD = "fcs/rudder-pos-rad"
P, Q, R = "velocities/p-aero-rad_sec", "velocities/q-aero-rad_sec", "velocities/r-aero-rad_sec"
# states the controller's model does not carry: held at 0
UNMODELLED = {"fcs/lef-pos-rad", "fcs/flaperon-mix-rad", "fcs/speedbrake-pos-rad", "gear/gear-pos-norm"}
DEG = math.pi / 180.0


def _point(alpha_deg):
    return {ALPHA: alpha_deg * DEG, "velocities/mach": 0.5}


def _factor_key(c):
    """The one state a coefficient multiplies (α × δ counts as δ, its table
    times α), or None for the coefficient itself; "skip" for unmodelled."""
    fs = [f for f in c.factors if f != ALPHA]
    if any(f in UNMODELLED for f in fs):
        return "skip"
    if len(fs) > 1:
        return "skip"
    if not fs:
        return None
    f = fs[0]
    return "aileron" if f in AIL else f


def _value(c, alpha_deg):
    v = c.at(_point(alpha_deg))
    if ALPHA in c.factors:
        v *= alpha_deg * DEG
    return v


def _slope(c, var, alpha_deg):
    hi, lo = c.table.step_about_zero(var)
    up, dn = _point(alpha_deg), _point(alpha_deg)
    up[var], dn[var] = hi, lo
    return (c.at(up) - c.at(dn)) / (hi - lo)


def coefficient_tables(coeffs, alphas):
    """{(axis, key): ([values over alphas], [source names])}; key None is the
    coefficient itself, "slope:VAR" a table's slope about 0."""
    out = {}
    for c in coeffs:
        key = _factor_key(c)
        if key == "skip":
            continue
        vals = [_value(c, a) for a in alphas]
        entry = out.setdefault((c.axis, key), ([0.0] * len(alphas), []))
        entry[0][:] = [x + y for x, y in zip(entry[0], vals)]
        entry[1].append(c.name)
        if key is None and c.table is not None:
            for var in c.table.vars:
                if var in (ELEV, BETA):
                    s = [_slope(c, var, a) for a in alphas]
                    e = out.setdefault((c.axis, f"slope:{var}"), ([0.0] * len(alphas), []))
                    e[0][:] = [x + y for x, y in zip(e[0], s)]
                    e[1].append(f"{c.name} slope d/d{STATES[var]}")
    return out


def _arr(vals, scale=1.0):
    return "[" + ", ".join(f"{v * scale:.6g}" for v in vals) + "]"


def toml(name):
    path = pathlib.Path(jsbsim.get_default_root_dir()) / "aircraft" / name / f"{name}.xml"
    _, coeffs = load(path)
    mg = mass_and_geometry(name)
    alphas = list(range(-10, 50, 5))
    t = coefficient_tables(coeffs, alphas)

    def get(axis, key, scale=1.0, what=""):
        vals, src = t.get((axis, key), ([0.0] * len(alphas), ["none: 0"]))
        return _arr(vals, scale), f"{axis} " + " + ".join(src) + (f" {what}" if what else "")

    def cl_of(a_deg):
        vals = [sum(c.at(_point(a_deg)) for c in coeffs if c.axis == axis_ and _factor_key(c) is None)
                for axis_ in ("LIFT", "PITCH")]
        return vals

    # node slopes of C_L and C_m: central difference ±0.5° of the summed curves
    def node_slope(idx):
        return [(cl_of(a + 0.5)[idx] - cl_of(a - 0.5)[idx]) / 1.0 for a in alphas]

    cg, arp = mg["cg_structural_m"], mg["aerorp_structural_m"]
    # structural x aft, z up; body x forward, z down
    x_cg = -(cg[0] - arp[0])
    z_cg = -(cg[2] - arp[2])
    thrust_z = -(0.0 - arp[2])  # the thruster at structural z 0 (f16.xml <thruster><location>)
    lines = []
    w = lines.append
    w(f'# Airframe "{name}": the controller\'s model of JSBSim\'s {name} (jsbsim package {jsbsim.__version__},')
    w(f"# aircraft/{name}/{name}.xml: \"General Dynamics F-16A\", data from NASA TP-1538 and the literature it cites).")
    w("# Written by `python -m backstep_jsbsim.airframe_file f16` (sitl/jsbsim/backstep_jsbsim/airframe_file.py): each")
    w("# figure names the XML function(s) or JSBSim property it comes from; ASSUMPTION marks what the XML does not hold.")
    w("# Coefficient functions at beta = 0, surfaces 0, Mach 0.5, leading-edge flap / flaps / speedbrake / gear at 0")
    w("# (the bridge keeps the F-16's leading-edge-flap schedule: the controller's model leaves it out, and the")
    w("# disturbance estimate takes up the difference). Units in the key names, as gam.toml.")
    w("")
    w(f'name = "{name}"')
    w('kind = "six_dof"')
    w("")
    w("[mass]")
    w("# As JSBSim loads it (FGMassBalance after run_ic): empty weight + pilot point mass + internal fuel; the inertia")
    w("# tensor about the loaded c.g. (Ixz = +integral(x z dm), Stevens & Lewis sign as gam.toml).")
    w("# g_mps2: standard gravity (JSBSim's own value).")
    w(f"mass_kg = {mg['mass_kg']:.1f}")
    w(f"ixx_kgm2 = {mg['ixx_kgm2']:.1f}")
    w(f"iyy_kgm2 = {mg['iyy_kgm2']:.1f}")
    w(f"izz_kgm2 = {mg['izz_kgm2']:.1f}")
    w(f"ixz_kgm2 = {mg['ixz_kgm2']:.1f}")
    w("g_mps2 = 9.80665")
    w("")
    w("[geometry]")
    w("# metrics/Sw-sqft, metrics/bw-ft, metrics/cbarw-ft. The c.g. relative to the aero reference point from")
    w("# FGMassBalance's loaded c.g. and metrics/aero-rp-*-in (structural x aft, z up; here body axes, z down).")
    w(f"s_ref_m2 = {mg['s_ref_m2']:.3f}")
    w(f"b_ref_m = {mg['b_ref_m']:.4f}")
    w(f"c_ref_m = {mg['c_ref_m']:.4f}")
    w(f"x_cg_m = {x_cg:.4f}")
    w(f"z_cg_m = {z_cg:.4f}")
    w("")
    w("[engine]")
    w("# max_thrust_n: engine/F100-PW-229.xml <milthrust> 17800 lbf (military power; the afterburner's <maxthrust> is")
    w("# not modelled), thrust = throttle x max_thrust_n, linear: ASSUMPTION. tau_s: ASSUMPTION, a 1 s spool lag (the")
    w("# XML's turbine model has no single time constant). thrust_line_z_m: <thruster><location> z 0 in, relative to")
    w("# the aero reference point (metrics/aero-rp-z-in), body z down.")
    w("tau_s = 1.0")
    w(f"max_thrust_n = {17800 * 4.4482216152605:.1f}")
    w(f"thrust_line_z_m = {thrust_z:.4f}")
    w("")
    w("# Actuators: the bridge bypasses the FCS (the surfaces follow the command at once); the F-16's own actuators")
    w("# are ASSUMPTION from Stevens & Lewis, Aircraft Control and Simulation (after NASA TP-1538): first-order lag")
    w("# 20.2 rad/s (tau 0.0495 s); rate limits 60 deg/s (horizontal tail), 80 deg/s (aileron), 120 deg/s (rudder).")
    w("# Position limits: the f16.xml FCS aerosurface_scale ranges (docs/jsbsim.md). Sign conventions as the bridge")
    w("# maps them (sitl/jsbsim/backstep_jsbsim/aircraft.py SURFACES): elevator = fcs/elevator-pos-rad (+ trailing")
    w("# edge down), aileron = fcs/aileron-pos-rad (+ right wing down moment), rudder = fcs/rudder-pos-rad (+ = nose")
    w("# left moment, as gam's trailing edge left).")
    for surf, lim, rate in (("elevator", 25.0, 60.0), ("aileron", 21.5, 80.0), ("rudder", 30.0, 120.0)):
        w(f"[actuators.{surf}]")
        w("tau_s = 0.0495")
        w(f"min_deg = {-lim}")
        w(f"max_deg = {lim}")
        w(f"rate_limit_dps = {rate}")
        w("")
    w("[sensors]")
    w("# ASSUMPTION: no sensor dynamics (JSBSim reports exact states over the HIL link); static unit gains.")
    w("air_data = { num = [1.0], den = [1.0] }")
    w("inertial = { num = [1.0], den = [1.0] }")
    w("attitude = { num = [1.0], den = [1.0] }")
    w("")
    w("[aero.longitudinal]")
    w("# alpha grid: the F-16 tables' own 5 deg breakpoints, -10..45 deg (real data throughout).")
    w("# cl, cd, cm: the functions that multiply no state, at elevator 0; cm about the aero reference point.")
    w("# *_alpha_per_deg: node slopes, central difference +-0.5 deg of cl, cm. *_q: per unit q c/(2V).")
    w("# *_de_per_deg: the tables' slope about elevator 0 (central difference over their breakpoints), per deg.")
    w("# cl_alphadot, cm_alphadot: none in the file (0).")
    w(f"alpha_deg = {_arr(alphas)}")
    w(f"real_data = [{', '.join('true' for _ in alphas)}]")
    for key, axis, fkey, scale in (("cl", "LIFT", None, 1.0), ("cd", "DRAG", None, 1.0), ("cm", "PITCH", None, 1.0)):
        arr, src = get(axis, fkey, scale)
        w(f"# {key}: {src}")
        w(f"{key} = {arr}")
    w("# cl_alpha_per_deg, cm_alpha_per_deg: node slopes of the cl and cm above")
    w(f"cl_alpha_per_deg = {_arr(node_slope(0))}")
    w(f"cm_alpha_per_deg = {_arr(node_slope(1))}")
    for key, axis, fkey, scale in (("cl_q", "LIFT", Q, 1.0), ("cm_q", "PITCH", Q, 1.0)):
        arr, src = get(axis, fkey, scale, "(per q c/2V)")
        w(f"# {key}: {src}")
        w(f"{key} = {arr}")
    w(f"cl_alphadot = {_arr([0.0] * len(alphas))}")
    w(f"cm_alphadot = {_arr([0.0] * len(alphas))}")
    for key, axis in (("cl_de_per_deg", "LIFT"), ("cd_de_per_deg", "DRAG"), ("cm_de_per_deg", "PITCH")):
        arr, src = get(axis, f"slope:{ELEV}", DEG)
        w(f"# {key}: {src}")
        w(f"{key} = {arr}")
    w("")
    w("[aero.lateral]")
    w("# Same alpha grid. beta derivatives per RAD (tables over beta: slope about 0; functions x beta: summed).")
    w("# Rate derivatives per unit p b/(2V), r b/(2V); control derivatives per DEG. betadot terms: none in the file.")
    w("# cd_da_2deg, cd_dr_2deg: none in the file (0).")
    w(f"alpha_deg = {_arr(alphas)}")

    def both(axis, fkey, slope_key, scale=1.0):
        a, sa = get(axis, fkey, scale)
        b, sb = get(axis, slope_key, scale)
        va = [float(x) for x in a.strip("[]").split(", ")]
        vb = [float(x) for x in b.strip("[]").split(", ")]
        return _arr([x + y for x, y in zip(va, vb)]), f"{sa}; {sb}"

    rows = [
        ("cy_beta_per_rad", *both("SIDE", BETA, f"slope:{BETA}")),
        ("cl_roll_beta_per_rad", *both("ROLL", BETA, f"slope:{BETA}")),
        ("cn_beta_per_rad", *both("YAW", BETA, f"slope:{BETA}")),
        ("cy_p", *get("SIDE", P)), ("cy_r", *get("SIDE", R)),
        ("cl_roll_p", *get("ROLL", P)), ("cl_roll_r", *get("ROLL", R)),
        ("cn_p", *get("YAW", P)), ("cn_r", *get("YAW", R)),
        ("cy_da_per_deg", *get("SIDE", "aileron", DEG)),
        ("cl_roll_da_per_deg", *get("ROLL", "aileron", DEG)),
        ("cn_da_per_deg", *get("YAW", "aileron", DEG)),
        ("cy_dr_per_deg", *get("SIDE", RUD, DEG)),
        ("cl_roll_dr_per_deg", *get("ROLL", RUD, DEG)),
        ("cn_dr_per_deg", *get("YAW", RUD, DEG)),
    ]
    for key, arr, src in rows:
        w(f"# {key}: {src}")
        w(f"{key} = {arr}")
    zero = _arr([0.0] * len(alphas))
    for key in ("cy_betadot", "cl_roll_betadot", "cn_betadot", "cd_da_2deg", "cd_dr_2deg"):
        w(f"{key} = {zero}")
    return "\n".join(lines) + "\n"


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    sys.stdout.write(toml(argv[0] if argv else "f16"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
