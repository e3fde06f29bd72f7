"""A JSBSim aircraft behind the plant seam: `sample()` reads what the
built-in plant's sensors would report, `advance()` applies one HIL answer and
integrates to the next frame (plant_link.rs PlantModel)."""

import math

from .aircraft import FT_M
from .hil import G0_MPS2, Sample

# JSBSim properties the sample reads, looked up once as property nodes (the
# property tree's string lookups do not belong in the frame loop).
PROPS = {
    "alpha": "aero/alpha-rad",
    "beta": "aero/beta-rad",
    "vt_fps": "velocities/vt-fps",
    "p": "velocities/p-rad_sec",
    "q": "velocities/q-rad_sec",
    "r": "velocities/r-rad_sec",
    "phi": "attitude/phi-rad",
    "theta": "attitude/theta-rad",
    "psi": "attitude/psi-rad",
    "lat": "position/lat-geod-deg",
    "lon": "position/long-gc-deg",
    "h_m": "position/h-sl-meters",
    "vn_fps": "velocities/v-north-fps",
    "ve_fps": "velocities/v-east-fps",
    "vd_fps": "velocities/v-down-fps",
    # every force but gravity, body axes: their ratio to the weight is the
    # specific force in g
    "fx_lbs": "forces/fbx-total-lbs",
    "fy_lbs": "forces/fby-total-lbs",
    "fz_lbs": "forces/fbz-total-lbs",
    "weight_lbs": "inertia/weight-lbs",
}


class JsbsimPlant:
    """Frames at `frame_hz`; JSBSim runs `substeps` steps per frame.

    A command takes effect one JSBSim step after it is written: JSBSim's
    executive integrates first and evaluates the forces after, so the first
    step of a frame still integrates the previous command's accelerations
    (a delay of 1 / (substeps × frame_hz), documented in docs/jsbsim.md)."""

    def __init__(self, aircraft, frame_hz, substeps):
        self.aircraft = aircraft
        self.frame_hz = frame_hz
        self.substeps = substeps
        self.frame = 0
        pm = aircraft.fdm.get_property_manager()
        self._nodes = {}
        for key, path in PROPS.items():
            node = pm.get_node(path)
            if node is None:
                raise RuntimeError(f"JSBSim has no property {path}")
            self._nodes[key] = node

    def time_s(self):
        # integer frame counts: no accumulated rounding in the schedule
        return self.frame / self.frame_hz

    def sample(self):
        v = {k: n.get_double_value() for k, n in self._nodes.items()}
        w = v["weight_lbs"]
        force_to_accel = G0_MPS2 / w if w > 0 else float("nan")
        return Sample(
            time_s=self.time_s(),
            alpha_rad=v["alpha"],
            beta_rad=v["beta"],
            airspeed_mps=v["vt_fps"] * FT_M,
            omega_body_radps=(v["p"], v["q"], v["r"]),
            euler_rad=(v["phi"], v["theta"], v["psi"]),
            lat_deg=v["lat"],
            lon_deg=v["lon"],
            altitude_m=v["h_m"],
            velocity_ned_mps=(v["vn_fps"] * FT_M, v["ve_fps"] * FT_M, v["vd_fps"] * FT_M),
            specific_force_body_mps2=(v["fx_lbs"] * force_to_accel, v["fy_lbs"] * force_to_accel,
                                      v["fz_lbs"] * force_to_accel),
        )

    def finite(self, s):
        return all(math.isfinite(x) for x in (s.alpha_rad, s.beta_rad, s.airspeed_mps, *s.omega_body_radps,
                                              *s.euler_rad, s.altitude_m))

    def advance(self, cmd):
        self.aircraft.command(cmd.elevator, cmd.aileron, cmd.rudder, cmd.throttle)
        self.aircraft.step(self.substeps)
        self.frame += 1
