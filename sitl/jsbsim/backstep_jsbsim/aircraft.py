"""Loading a JSBSim aircraft, optionally with its own flight control system
bypassed so that the primary surfaces follow the autopilot's commands
directly, and trimming it (DESIGN.md §4 "Plant link": the external plant).

Bypass (the default): the aircraft file is copied to a temporary aircraft
folder and every `<channel>` of its `<flight_control>` that writes an
elevator, aileron or rudder position property is replaced by one channel,
"backstep direct", that maps the normalised pilot inputs straight to those
properties with the aircraft's own deflection ranges:

    fcs/elevator-pos-rad  = scale(fcs/elevator-cmd-norm + fcs/pitch-trim-cmd-norm)
    fcs/aileron-pos-rad   = scale(fcs/aileron-cmd-norm  + fcs/roll-trim-cmd-norm)   (and
    fcs/left-aileron-pos-rad, −right-aileron-pos-rad where the aircraft reads those)
    fcs/rudder-pos-rad    = scale(fcs/rudder-cmd-norm   + fcs/yaw-trim-cmd-norm)

with `scale` JSBSim's aerosurface_scale over the range of the component the
aircraft used for that property (−1..0..1 to min..0..max). No rate limit,
lag, augmentation or mixing is left between a command and its surface.
Every other channel (flaps, leading-edge flaps, gear, throttle, speedbrake)
is kept. Properties that only the removed channels defined and that the rest
of the file still reads (the F-16's fcs/flaperon-mix-rad) become constants 0.

The trim inputs are kept in the sums so that JSBSim's own trim (which moves
fcs/pitch-trim-cmd-norm, fcs/aileron-cmd-norm, fcs/rudder-cmd-norm and the
throttles) works unchanged; after the trim they are folded into the
commands ([`Aircraft.trim`]).
"""

import os
import pathlib
import shutil
import tempfile
import xml.etree.ElementTree as ET

# JSBSim prints its banner to stdout unless told not to; stdout carries the
# LISTENING line a caller reads.
os.environ.setdefault("JSBSIM_DEBUG", "0")

import jsbsim  # noqa: E402

FT_M = 0.3048

# Per effector: the position properties the bridge drives when the
# aircraft's aerodynamics reads them, with the sign of each (a right aileron
# moves opposite to the left one), the pilot input and the trim input.
SURFACES = {
    "elevator": {
        "positions": [("fcs/elevator-pos-rad", 1.0)],
        "cmd": "fcs/elevator-cmd-norm",
        "trim": "fcs/pitch-trim-cmd-norm",
    },
    "aileron": {
        "positions": [
            ("fcs/aileron-pos-rad", 1.0),
            ("fcs/left-aileron-pos-rad", 1.0),
            ("fcs/right-aileron-pos-rad", -1.0),
        ],
        "cmd": "fcs/aileron-cmd-norm",
        "trim": "fcs/roll-trim-cmd-norm",
    },
    "rudder": {
        "positions": [("fcs/rudder-pos-rad", 1.0)],
        "cmd": "fcs/rudder-cmd-norm",
        "trim": "fcs/yaw-trim-cmd-norm",
    },
}

# FCS component elements (JSBSim-ML v2), whose `name` is a property.
COMPONENTS = {
    "pure_gain", "scheduled_gain", "aerosurface_scale", "summer", "switch",
    "kinematic", "fcs_function", "pid", "lag_filter", "lead_lag_filter",
    "washout_filter", "second_order_filter", "integrator", "deadband",
    "actuator", "sensor", "accelerometer", "gyro", "magnetometer", "distributor",
    "linear_actuator", "angle", "waypoint_heading", "waypoint_distance",
}


class AircraftError(Exception):
    """The aircraft cannot be loaded, bypassed or trimmed (a clear message)."""


def aircraft_names(root=None):
    """The aircraft the jsbsim package ships (folder names with NAME/NAME.xml)."""
    base = pathlib.Path(root or jsbsim.get_default_root_dir()) / "aircraft"
    return sorted(p.name for p in base.iterdir() if (p / f"{p.name}.xml").is_file())


def _strip(text):
    return (text or "").strip()


def _defined_properties(component):
    """What a component writes: its name and its <output> elements."""
    out = set()
    name = component.get("name")
    if name:
        out.add(name.strip())
    for o in component.findall("output"):
        out.add(_strip(o.text))
    return out


def _range_of(component):
    r = component.find("range")
    if component.tag != "aerosurface_scale" or r is None:
        return None
    return float(_strip(r.find("min").text)), float(_strip(r.find("max").text))


def _references(root, prop):
    """Whether any element text in the tree names `prop` (a '-' prefix negates)."""
    for el in root.iter():
        t = _strip(el.text)
        if t and t.lstrip("-") == prop:
            return True
        if prop in t.split():  # switch tests: "fcs/x gt 0.5"
            return True
    return False


def bypass_fcs(xml_text):
    """The aircraft XML with its primary-surface FCS channels replaced by the
    direct map (module docstring). Returns (new xml text, report dict:
    surface -> [(property, sign, (min_rad, max_rad))], removed channel names,
    properties made constant)."""
    root = ET.fromstring(xml_text)
    fcs = root.find("flight_control")
    if fcs is None:
        fcs = root.find("autopilot")
    if fcs is None:
        raise AircraftError("the aircraft file has no <flight_control> section to bypass")
    aero = root.find("aerodynamics")
    if aero is None:
        raise AircraftError("the aircraft file has no <aerodynamics> section")

    channels = fcs.findall("channel")
    writers = {}  # property -> (channel, component)
    for ch in channels:
        for comp in ch:
            if comp.tag in COMPONENTS:
                for p in _defined_properties(comp):
                    writers[p] = (ch, comp)

    driven = {}
    for surface, spec in SURFACES.items():
        for prop, sign in spec["positions"]:
            if not _references(aero, prop):
                continue
            if prop not in writers:
                raise AircraftError(f"no FCS component writes {prop}: cannot find its deflection range")
            rng = _range_of(writers[prop][1])
            if rng is None:
                raise AircraftError(
                    f"{prop} is written by {writers[prop][1].tag} '{writers[prop][1].get('name')}',"
                    " not an aerosurface_scale with a <range>: its deflection range is unknown")
            driven.setdefault(surface, []).append((prop, sign, rng))
    missing = [s for s in SURFACES if s not in driven]
    if missing:
        raise AircraftError(f"the aerodynamics read no position property for: {', '.join(missing)}")

    driven_props = {p for entries in driven.values() for p, _, _ in entries}
    removed = [ch for ch in channels
               if any(_defined_properties(c) & driven_props for c in ch if c.tag in COMPONENTS)]
    removed_defs = set()
    for ch in removed:
        for comp in ch:
            if comp.tag in COMPONENTS:
                removed_defs |= _defined_properties(comp)
        fcs.remove(ch)

    # what the rest of the file still reads from the removed channels
    constants = sorted(p for p in removed_defs - driven_props
                       if p.startswith("fcs/") and _references(root, p))
    insert_at = 0
    for p in constants:
        decl = ET.Element("property", {"value": "0"})
        decl.text = p
        fcs.insert(insert_at, decl)
        insert_at += 1

    direct = ET.SubElement(fcs, "channel", {"name": "backstep direct"})
    for surface, entries in driven.items():
        spec = SURFACES[surface]
        total = f"fcs/backstep-{surface}-norm"
        summer = ET.SubElement(direct, "summer", {"name": total})
        for inp in (spec["cmd"], spec["trim"]):
            ET.SubElement(summer, "input").text = inp
        clip = ET.SubElement(summer, "clipto")
        ET.SubElement(clip, "min").text = "-1"
        ET.SubElement(clip, "max").text = "1"
        for prop, sign, (lo, hi) in entries:
            scale = ET.SubElement(direct, "aerosurface_scale",
                                  {"name": f"fcs/backstep-{prop.split('/')[-1]}"})
            ET.SubElement(scale, "input").text = ("-" if sign < 0 else "") + total
            rng = ET.SubElement(scale, "range")
            ET.SubElement(rng, "min").text = repr(lo)
            ET.SubElement(rng, "max").text = repr(hi)
            ET.SubElement(scale, "output").text = prop
    report = {
        "surfaces": driven,
        "removed_channels": [ch.get("name", "?") for ch in removed],
        "constants": constants,
    }
    return ET.tostring(root, encoding="unicode"), report


class Aircraft:
    """One JSBSim aircraft in an FGFDMExec, stepped at `physics_hz`."""

    def __init__(self, name, physics_hz, bypass=True, root=None):
        self.name = name
        self.bypass = bypass
        self.bypass_report = None
        root = pathlib.Path(root or jsbsim.get_default_root_dir())
        src = root / "aircraft" / name / f"{name}.xml"
        if not src.is_file():
            known = ", ".join(aircraft_names(root))
            raise AircraftError(f"JSBSim aircraft '{name}' not found (no {src}); the jsbsim package ships: {known}")
        self._tmp = None
        self.fdm = jsbsim.FGFDMExec(str(root))
        self.fdm.set_debug_level(0)
        self.fdm.disable_output()  # aircraft files may name CSV outputs
        if bypass:
            try:
                text, self.bypass_report = bypass_fcs(src.read_text())
            except ET.ParseError as e:
                raise AircraftError(f"{src}: {e}") from e
            self._tmp = tempfile.TemporaryDirectory(prefix="backstep-jsbsim-")
            folder = pathlib.Path(self._tmp.name) / name
            shutil.copytree(src.parent, folder)
            (folder / f"{name}.xml").write_text(text)
            ok = self.fdm.load_model_with_paths(
                name, self._tmp.name, str(root / "engine"), str(root / "systems"))
        else:
            ok = self.fdm.load_model(name)
        if not ok:
            raise AircraftError(f"JSBSim could not load aircraft '{name}'")
        self.fdm.set_dt(1.0 / physics_hz)
        self.physics_hz = physics_hz
        self.engines = self.fdm.get_propulsion().get_num_engines()

    def close(self):
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def initialise(self, mach, altitude_m, lat_deg, lon_deg, alpha_deg=0.0):
        """Straight and level, wings level, heading north, gear up, engines
        running, at `mach` and `altitude_m` (the order matters: JSBSim keeps
        the last speed set when the position changes)."""
        f = self.fdm
        f["ic/lat-geod-deg"] = lat_deg
        f["ic/long-gc-deg"] = lon_deg
        f["ic/h-sl-ft"] = altitude_m / FT_M
        f["ic/psi-true-deg"] = 0.0
        f["ic/phi-deg"] = 0.0
        f["ic/beta-deg"] = 0.0
        f["ic/gamma-deg"] = 0.0
        f["ic/alpha-deg"] = alpha_deg
        f["ic/mach"] = mach
        f["propulsion/set-running"] = -1
        f["gear/gear-cmd-norm"] = 0.0
        if not f.run_ic():
            raise AircraftError("JSBSim refused the initial conditions")
        f["gear/gear-pos-norm"] = 0.0

    def trim(self):
        """JSBSim's full trim; returns the trimmed commands as the HIL
        normalised values {elevator, aileron, rudder, throttle} (trim inputs
        folded into the commands, so holding them holds the trim)."""
        f = self.fdm
        try:
            f["simulation/do_simple_trim"] = 1
        except RuntimeError as e:
            raise AircraftError(f"JSBSim trim failed: {e}") from e
        cmds = {}
        for surface, spec in SURFACES.items():
            v = min(1.0, max(-1.0, f[spec["cmd"]] + f[spec["trim"]]))
            f[spec["trim"]] = 0.0
            f[spec["cmd"]] = v
            cmds[surface] = v
        cmds["throttle"] = f["fcs/throttle-cmd-norm"]
        return cmds

    def command(self, elevator, aileron, rudder, throttle):
        """Normalised commands in the HIL convention (see docs/jsbsim.md):
        the JSBSim pilot inputs have the same signs."""
        f = self.fdm
        f["fcs/elevator-cmd-norm"] = elevator
        f["fcs/aileron-cmd-norm"] = aileron
        f["fcs/rudder-cmd-norm"] = rudder
        for i in range(self.engines):
            f[f"fcs/throttle-cmd-norm[{i}]"] = throttle

    def step(self, n):
        for _ in range(n):
            self.fdm.run()
