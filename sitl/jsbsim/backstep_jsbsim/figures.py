"""`python -m backstep_jsbsim.figures [AIRCRAFT]`: the figures of a JSBSim
aircraft file that an airframe file for the controller needs (mass,
inertia, geometry, and every aerodynamic coefficient function evaluated over
α), printed as the Markdown tables of docs/jsbsim.md, each row named by
the XML function it comes from.

Tables are evaluated as JSBSim does (linear interpolation, clamped at the
ends) at β = 0, surfaces 0, Mach 0.5, out of ground effect. A coefficient
that multiplies a state (aero/beta-rad, a surface position, a rate) is a
derivative per rad (rates: per unit p b/2V, q c̄/2V, r b/2V); a table over
the elevator or over β with no such factor gets its slope about 0 by a
central difference over the table's nearest breakpoints.
"""

import math
import pathlib
import sys
import xml.etree.ElementTree as ET

import numpy as np

import jsbsim

from .aircraft import FT_M

SLUG_FT2_KGM2 = 1.3558179483314004
LB_KG = 0.45359237
IN_M = 0.0254
ALPHAS_DEG = [-5, 0, 2.5, 5, 8, 10, 15, 20, 25, 30]
# what the coefficient functions' products are made of besides the state
SCALES = {"aero/qbar-psf", "metrics/Sw-sqft", "metrics/bw-ft", "metrics/cbarw-ft",
          "aero/function/kCLge", "aero/ci2vel", "aero/bi2vel"}
STATES = {"aero/beta-rad": "β", "aero/alpha-rad": "α", "fcs/elevator-pos-rad": "δh",
          "fcs/aileron-pos-rad": "δa", "fcs/left-aileron-pos-rad": "δa", "fcs/rudder-pos-rad": "δr",
          "velocities/p-aero-rad_sec": "p̂", "velocities/q-aero-rad_sec": "q̂",
          "velocities/r-aero-rad_sec": "r̂", "fcs/lef-pos-rad": "δlef",
          "fcs/flaperon-mix-rad": "δflap", "fcs/speedbrake-pos-rad": "δsb", "gear/gear-pos-norm": "gear"}


def _num(text):
    return float(text.strip())


class Table:
    def __init__(self, el):
        self.name = el.get("name")
        self.vars = [_num_free(v.text) for v in el.findall("independentVar")]
        rows = [[float(x) for x in line.split()] for line in el.find("tableData").text.strip().splitlines()]
        if len(self.vars) == 1:
            data = np.array(rows)
            self.x, self.y = data[:, 0], data[:, 1]
        elif len(self.vars) == 2:
            self.cols = np.array(rows[0])
            body = np.array(rows[1:])
            self.rows, self.z = body[:, 0], body[:, 1:]
        else:
            raise ValueError("3-D tables are not evaluated here")

    def __call__(self, point):
        if len(self.vars) == 1:
            return float(np.interp(point.get(self.vars[0], 0.0), self.x, self.y))
        r, c = point.get(self.vars[0], 0.0), point.get(self.vars[1], 0.0)
        along_rows = np.array([np.interp(r, self.rows, self.z[:, j]) for j in range(len(self.cols))])
        return float(np.interp(c, self.cols, along_rows))

    def step_about_zero(self, var):
        """The breakpoints either side of 0 of `var` (for a central difference)."""
        bp = self.x if len(self.vars) == 1 else (self.rows if self.vars[0] == var else self.cols)
        return float(min(b for b in bp if b > 0)), float(max(b for b in bp if b < 0))


def _num_free(text):
    return text.strip()


class Coefficient:
    """One aero/coefficient function: a product of properties, a table or a
    value."""

    def __init__(self, axis, fn):
        self.axis = axis
        self.name = fn.get("name").split("/")[-1]
        self.description = (fn.findtext("description") or "").strip().replace("_", " ")
        prod = fn.find("product")
        if prod is None:
            raise ValueError(f"{self.name}: not a product")
        props = [p.text.strip() for p in prod.findall("property")]
        self.factors = [p for p in props if p not in SCALES]
        self.scales = [p for p in props if p in SCALES]
        t = prod.find("table")
        self.table = Table(t) if t is not None else None
        v = prod.find("value")
        self.value = _num(v.text) if v is not None else None

    def at(self, point):
        c = self.value if self.value is not None else 1.0
        if self.table is not None:
            c *= self.table(point)
        return c

    def label(self):
        per = " × ".join(STATES.get(f, f) for f in self.factors)
        return per or "—"


def load(path):
    root = ET.parse(path).getroot()
    coeffs = []
    for axis in root.find("aerodynamics").findall("axis"):
        for fn in axis.findall("function"):
            try:
                coeffs.append(Coefficient(axis.get("name"), fn))
            except ValueError:
                pass
    return root, coeffs


def mass_and_geometry(name):
    """From JSBSim itself once loaded: mass with fuel and pilot, the inertia
    tensor about the loaded c.g., the reference geometry."""
    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    fdm.set_debug_level(0)
    fdm.disable_output()
    fdm.load_model(name)
    fdm["ic/h-sl-ft"] = 1000 / FT_M
    fdm["ic/mach"] = 0.5
    fdm.run_ic()
    J = fdm.get_mass_balance().get_J() * SLUG_FT2_KGM2
    cg = np.ravel(fdm.get_mass_balance().get_xyz_cg()) * IN_M
    return {
        "mass_kg": fdm["inertia/weight-lbs"] * LB_KG,
        "ixx_kgm2": J[0, 0], "iyy_kgm2": J[1, 1], "izz_kgm2": J[2, 2],
        # JSBSim's J holds −Ixz off the diagonal (Ixz = ∫xz dm)
        "ixz_kgm2": -J[0, 2],
        "s_ref_m2": fdm["metrics/Sw-sqft"] * FT_M ** 2,
        "b_ref_m": fdm["metrics/bw-ft"] * FT_M,
        "c_ref_m": fdm["metrics/cbarw-ft"] * FT_M,
        "cg_structural_m": cg.tolist(),
        "aerorp_structural_m": [fdm[f"metrics/aero-rp-{a}-in"] * IN_M for a in "xyz"],
    }


def _fmt(v):
    return f"{v:.4f}"


def markdown(name):
    path = pathlib.Path(jsbsim.get_default_root_dir()) / "aircraft" / name / f"{name}.xml"
    _, coeffs = load(path)
    mg = mass_and_geometry(name)
    out = [f"Mass and geometry of `{name}` as JSBSim loads it (fuel and pilot point mass included):", "",
           "| figure | value |", "|---|---|"]
    for k, v in mg.items():
        out.append(f"| {k} | {', '.join(f'{x:.3f}' for x in v) if isinstance(v, list) else f'{v:.4g}'} |")
    out += ["", f"Aerodynamic coefficient functions of `{path.name}` at β = 0, surfaces 0, Mach 0.5 "
            "(`per` names the state the coefficient multiplies; α in degrees):", ""]
    out.append("| axis | function (table) | description | per | "
               + " | ".join(f"α {a:g}" for a in ALPHAS_DEG) + " |")
    out.append("|---|---|---|---|" + "---|" * len(ALPHAS_DEG))
    for c in coeffs:
        tname = f" ({c.table.name})" if c.table is not None and c.table.name else ""
        vals = []
        for a in ALPHAS_DEG:
            vals.append(_fmt(c.at({"aero/alpha-rad": math.radians(a), "velocities/mach": 0.5})))
        out.append(f"| {c.axis} | `{c.name}`{tname} | {c.description} | {c.label()} | " + " | ".join(vals) + " |")
        # slopes of tables over the elevator or β in coefficients that multiply
        # no state (CLDh, CmDh, Clb, Cnb: the table is the coefficient itself)
        if c.table is not None and not c.factors:
            for var in c.table.vars:
                if var in ("fcs/elevator-pos-rad", "aero/beta-rad") and var not in c.factors:
                    hi, lo = c.table.step_about_zero(var)
                    slopes = []
                    for a in ALPHAS_DEG:
                        p = {"aero/alpha-rad": math.radians(a), "velocities/mach": 0.5}
                        up, dn = dict(p), dict(p)
                        up[var], dn[var] = hi, lo
                        slopes.append(_fmt((c.at(up) - c.at(dn)) / (hi - lo)))
                    out.append(f"| {c.axis} | `{c.name}` slope | d/d{STATES[var]} about 0, "
                               f"{lo:+.3f}..{hi:+.3f} rad | per rad | " + " | ".join(slopes) + " |")
    return "\n".join(out)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    print(markdown(argv[0] if argv else "f16"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
