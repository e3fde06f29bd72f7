"""A maneuver script (tests/maneuvers/*.toml) flown by a pymavlink ground
station against `backstep sitl`, and its pass criteria re-implemented here
from the logged telemetry (independently of the Rust `backstep fly`).

The ground station reads the TOML, sets the parameters with PARAM_SET,
switches to AERO, streams BACKSTEP_SETPOINT on the timeline — each setpoint
scheduled by the vehicle's own clock (time_boot_ms), so the timeline holds
at any --speedup — and records BACKSTEP_CONTROLLER_STATE, ATTITUDE and
VFR_HUD. Times in the script are seconds after the maneuver starts.

The maneuver starts where the script's noise seed takes effect: SIM_SEED is
set last, after the vehicle settled, and a new seed restarts the plant's
sensor noise and turbulence as a plant started with it draws them (the
vehicle says when: STATUSTEXT "noise of SIM_SEED n from t = T s"). So the
flight sees, at each time of the script, the noise `backstep fly` sees at
that time — and a noise-driven criterion (a max |u| over a quiet hold)
measures the same noise on both.
"""

import bisect
import math
import pathlib
import re
import time
import tomllib

from pymavlink import mavutil

DEG = math.pi / 180.0
# The ground station's setpoint stream rate (Hz): `backstep fly`'s default.
DEFAULT_SETPOINT_RATE_HZ = 100.0
# Telemetry the criteria are computed from (Hz of simulated time).
RECORD_RATES = {"SR_CTRL_STATE": 200.0, "SR_ATTITUDE": 100.0}
FAILSAFE_MODE = 2
AERO_MODE = 1
SEED = "SIM_SEED"
# the vehicle's word that a new seed took effect (src/autopilot/runner.rs)
SEEDED_TEXT = re.compile(r"noise of SIM_SEED (\d+) from t = ([0-9.]+) s")
ONE_TIME_CONSTANT = 1.0 - math.exp(-1.0)
WAIT_S = 10.0
# The built-in airframes' files (airframe/airframes/NAME.toml).
AIRFRAMES = pathlib.Path(__file__).resolve().parents[2] / "airframe" / "airframes"
SURFACES = ("elevator", "aileron", "rudder")
# A normalised surface command this close to a limit is at it (the telemetry
# carries float32: 1e-6 is well above its rounding of a limit near ±1).
AT_LIMIT_TOL = 1e-6


class Script:
    """The parts of a maneuver script a ground station needs."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        with open(self.path, "rb") as f:
            self.raw = tomllib.load(f)
        r = self.raw
        self.name = r.get("name", self.path.stem)
        self.expect = r.get("expect", "pass")
        self.airframe = r["airframe"]
        self.duration_s = float(r["duration_s"])
        stream = r.get("setpoint_stream", {})
        self.stop_s = stream.get("stop_s")
        self.rate_hz = float(stream.get("rate_hz", DEFAULT_SETPOINT_RATE_HZ))
        self.segments = r.get("segment", [])
        self.criteria = r.get("criterion", [])

    def surface_limits(self):
        """surface -> (min, max) of its normalised command, from the
        airframe file: deflection = normalised × max(|min_deg|, |max_deg|),
        within min_deg..max_deg."""
        builtin = AIRFRAMES / f"{self.airframe}.toml"
        path = builtin if builtin.exists() else self.path.parent / self.airframe
        with open(path, "rb") as f:
            actuators = tomllib.load(f)["actuators"]
        limits = {}
        for s in SURFACES:
            lo, hi = float(actuators[s]["min_deg"]), float(actuators[s]["max_deg"])
            full_scale = max(abs(lo), abs(hi))
            limits[s] = (lo / full_scale, hi / full_scale)
        return limits

    def parameters(self):
        """NAME -> value the script asks for: its .parm file, its inline
        overrides, then its [rates] and [plant] tables as LOOP_HZ / SIM_*."""
        p = {}
        if "params" in self.raw:
            for line in (self.path.parent / self.raw["params"]).read_text().splitlines():
                line = line.split("#", 1)[0].replace(",", " ").split()
                if len(line) == 2:
                    p[line[0]] = float(line[1])
        for k, v in self.raw.get("param_overrides", {}).items():
            p[k] = float(v)
        rates = self.raw.get("rates", {})
        if "loop_hz" in rates:
            p["LOOP_HZ"] = float(rates["loop_hz"])
        if "physics_hz" in rates:
            p["SIM_PHYS_HZ"] = float(rates["physics_hz"])
        plant = self.raw.get("plant", {})
        simple = {"seed": "SIM_SEED", "computer_delay_s": "SIM_DELAY"}
        for k, name in simple.items():
            if k in plant:
                p[name] = float(plant[k])
        if "sensor_dynamics" in plant:
            p["SIM_SENS_DYN"] = 1.0 if plant["sensor_dynamics"] else 0.0
        if "wind_ned_mps" in plant:
            for axis, v in zip("NED", plant["wind_ned_mps"]):
                p[f"SIM_WIND_{axis}"] = float(v)
        noise = {
            "alpha_deg": "SIM_NOISE_ALPHA", "beta_deg": "SIM_NOISE_BETA",
            "airspeed_mps": "SIM_NOISE_TAS", "altitude_m": "SIM_NOISE_ALT",
            "gyro_dps": "SIM_NOISE_GYRO", "attitude_deg": "SIM_NOISE_ATT",
            "alpha_bias_deg": "SIM_BIAS_ALPHA", "beta_bias_deg": "SIM_BIAS_BETA",
        }
        for k, v in plant.get("noise", {}).items():
            p[noise[k]] = float(v)
        if "fault" in plant:
            f = plant["fault"]
            sensors = ["alpha", "beta", "airspeed", "altitude", "gyro", "attitude"]
            kinds = ["stuck", "spike", "nan", "dropout"]
            p["SIM_FAULT_SENS"] = float(sensors.index(f["sensor"]) + 1)
            p["SIM_FAULT_TYPE"] = float(kinds.index(f["kind"]) + 1)
            p["SIM_FAULT_START"] = float(f["start_s"])
            p["SIM_FAULT_DUR"] = float(f["duration_s"])
            p["SIM_FAULT_MAG"] = float(f.get("magnitude", 0.0))
        if "turbulence" in plant:
            t = plant["turbulence"]
            p["SIM_TURB"] = float(["light", "moderate", "severe"].index(t["level"]) + 1)
            p["SIM_TURB_SCALE"] = float(t.get("intensity_scale", 1.0))
        if "gust" in plant:
            g = plant["gust"]
            axes = ["body_x", "body_y", "body_z", "north", "east", "down"]
            p["SIM_GUST_AXIS"] = float(axes.index(g["axis"]) + 1)
            p["SIM_GUST_START"] = float(g["start_s"])
            p["SIM_GUST_LEN"] = float(g["length_m"])
            p["SIM_GUST_MAG"] = float(g["magnitude_mps"])
        return p


def smooth_step(tau):
    t = min(max(tau, 0.0), 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


class Timeline:
    """The segments compiled against the starting values (deg, deg/s)."""

    SIGNALS = ("alpha_deg", "beta_deg", "ps_dps")

    def __init__(self, segments, initial):
        self.initial = dict(zip(self.SIGNALS, initial))
        self.pieces = {s: [] for s in self.SIGNALS}
        ends = {s: 0.0 for s in self.SIGNALS}
        values = dict(self.initial)
        for seg in segments:
            sig = seg["signal"]
            shape = seg["shape"]
            t0 = float(seg.get("at_s", ends[sig]))
            d = float(seg.get("duration_s", 0.0))
            v0 = values[sig]
            if "to" in seg:
                v1 = float(seg["to"])
            elif "by" in seg:
                v1 = v0 + float(seg["by"])
            else:
                v1 = v0
            self.pieces[sig].append((t0, t0 + d, v0, v1, shape, float(seg.get("amplitude", 0.0))))
            ends[sig] = t0 + d
            values[sig] = v1

    def value(self, sig, t):
        started = [p for p in self.pieces[sig] if t >= p[0]]
        if not started:
            return self.initial[sig]
        t0, t1, v0, v1, shape, a = started[-1]
        d = t1 - t0
        tau = min((t - t0) / d, 1.0) if d > 0 else 1.0
        if shape in ("step", "hold"):
            return v1
        if shape == "ramp":
            return v0 + (v1 - v0) * tau
        if shape == "smooth_step":
            return v0 + (v1 - v0) * smooth_step(tau)
        if shape == "doublet":
            if t >= t1:
                return v0
            return v0 + a if tau < 0.5 else v0 - a
        raise ValueError(f"unknown shape {shape}")

    def at(self, t):
        """(alpha_rad, beta_rad, ps_radps)"""
        return tuple(self.value(s, t) * DEG for s in self.SIGNALS)


class Record:
    """Telemetry of one flight, times in seconds after the maneuver start."""

    def __init__(self):
        self.ctrl = []  # (t, msg)
        self.att = []


def recv(conn, types, timeout=WAIT_S, cond=None):
    """The first message of `types` within `timeout` (None if none)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        m = conn.recv_match(type=types, blocking=True, timeout=0.2)
        if m is not None and (cond is None or cond(m)):
            return m
    return None


def set_param(conn, name, value):
    """PARAM_SET and wait for the echo; raises when refused or not answered."""
    for _ in range(3):
        conn.param_set_send(name, value)
        m = recv(conn, ["PARAM_VALUE", "PARAM_ERROR"], timeout=3.0, cond=lambda m: m.param_id == name)
        if m is None:
            continue
        if m.get_type() == "PARAM_ERROR":
            raise RuntimeError(f"PARAM_SET {name} = {value} refused: error {m.error}")
        if abs(m.param_value - value) <= 1e-6 * max(1.0, abs(value)):
            return
    raise RuntimeError(f"PARAM_SET {name} = {value}: no matching PARAM_VALUE")


def fetch_all(conn):
    conn.param_fetch_all()
    values, count = {}, None
    deadline = time.time() + WAIT_S
    while time.time() < deadline and (count is None or len(values) < count):
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if m is not None:
            count = m.param_count
            values[m.param_id] = m.param_value
    return values


def set_mode(conn, custom_mode):
    conn.mav.command_long_send(
        1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
        mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode, 0, 0, 0, 0, 0,
    )
    ack = recv(conn, "COMMAND_ACK", cond=lambda m: m.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE)
    if ack is None or ack.result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
        raise RuntimeError(f"DO_SET_MODE {custom_mode} not accepted: {ack}")


def prepare(conn, script, settle_s=1.0, seed_last=False):
    """Set the script's parameters, switch to AERO and let it settle;
    returns (trim_alpha_rad, time_boot_ms after settling, parameters set).
    `seed_last`: the seed is left to [`start_noise`] (a vehicle that
    already has it is given another one here, so that setting it then is a
    new seed)."""
    if conn.wait_heartbeat(timeout=WAIT_S) is None:
        raise RuntimeError("no HEARTBEAT")
    current = fetch_all(conn)
    wanted = dict(script.parameters())
    wanted.update(RECORD_RATES)
    if seed_last:
        if SEED not in current:
            raise RuntimeError(f"the vehicle has no parameter {SEED}")
        wanted.setdefault(SEED, current[SEED])
    for name, value in sorted(wanted.items()):
        if name not in current:
            raise RuntimeError(f"the vehicle has no parameter {name}")
        if seed_last and name == SEED:
            if current[name] == value:
                set_param(conn, name, value + 1.0 if value < 1.0 else value - 1.0)
        elif abs(current[name] - value) > 1e-6 * max(1.0, abs(value)):
            set_param(conn, name, value)
    set_mode(conn, AERO_MODE)

    # let the new options settle, on the vehicle's clock
    first = recv(conn, "BACKSTEP_CONTROLLER_STATE")
    if first is None:
        raise RuntimeError("no BACKSTEP_CONTROLLER_STATE")
    while True:
        m = recv(conn, "BACKSTEP_CONTROLLER_STATE")
        if m is None:
            raise RuntimeError("telemetry stopped while settling")
        if (m.time_boot_ms - first.time_boot_ms) * 1e-3 >= settle_s:
            break
    trim_alpha = m.alpha_ref  # the vehicle's reference at rest: its trim α
    return trim_alpha, m.time_boot_ms, wanted


def start_noise(conn, seed):
    """Set SIM_SEED to `seed` (a new seed: see [`prepare`]); returns (the
    vehicle's time in ms at which its noise restarted, the messages that
    arrived meanwhile, in order)."""
    conn.param_set_send(SEED, seed)
    echoed, at_ms, held = False, None, []
    deadline = time.time() + WAIT_S
    while time.time() < deadline and not (echoed and at_ms is not None):
        m = conn.recv_match(blocking=True, timeout=0.2)
        if m is None:
            continue
        kind = m.get_type()
        if kind == "PARAM_ERROR" and m.param_id == SEED:
            raise RuntimeError(f"PARAM_SET {SEED} = {seed} refused: error {m.error}")
        if kind == "PARAM_VALUE" and m.param_id == SEED and m.param_value == seed:
            echoed = True
        elif kind == "STATUSTEXT":
            said = SEEDED_TEXT.fullmatch(m.text)
            if said and float(said.group(1)) == seed:
                at_ms = float(said.group(2)) * 1e3
        else:
            held.append(m)
    if not echoed or at_ms is None:
        raise RuntimeError(f"{SEED} = {seed}: no echo ({echoed}) or no restart of the noise ({at_ms})")
    return at_ms, held


def fly(conn, script, settle_s=1.0, seeded_start=True):
    """Fly `script` on a connected vehicle, streaming its setpoints; returns
    (Record, trim_alpha_rad, parameters set, Timeline). Its time 0 is where
    the script's seed took effect ([`start_noise`]); `seeded_start=False`
    (a plant in another process, which has its own noise): the end of the
    settling."""
    trim_alpha, t0_ms, wanted = prepare(conn, script, settle_s, seed_last=seeded_start)
    held = []
    if seeded_start:
        t0_ms, held = start_noise(conn, wanted[SEED])
    timeline = Timeline(script.segments, (math.degrees(trim_alpha), 0.0, 0.0))

    rec = Record()
    period = 1.0 / script.rate_hz
    next_send = 0.0
    wall_deadline = time.time() + 60.0 + script.duration_s * 10
    while True:
        m = held.pop(0) if held else conn.recv_match(blocking=True, timeout=0.5)
        if time.time() > wall_deadline:
            raise RuntimeError("the maneuver did not finish in time")
        if m is None:
            continue
        kind = m.get_type()
        tb = getattr(m, "time_boot_ms", None)
        if tb is None or m.get_srcSystem() != 1:
            continue
        t = (tb - t0_ms) * 1e-3
        if t < 0.0:
            continue  # before the maneuver
        if kind == "BACKSTEP_CONTROLLER_STATE":
            rec.ctrl.append((t, m))
        elif kind == "ATTITUDE":
            rec.att.append((t, m))
        # setpoints due by now, each with the timeline's value at its own time
        while t >= next_send - 1e-9 and (script.stop_s is None or next_send < script.stop_s - 1e-9) \
                and next_send <= script.duration_s:
            a, b, p = timeline.at(next_send)
            conn.mav.backstep_setpoint_send(tb, a, b, p, 1, 1, 0)
            next_send += period
        if t >= script.duration_s:
            break
    return rec, trim_alpha, wanted, timeline


# ---------------------------------------------------------------- criteria


class Trace:
    """Column arrays from the telemetry (SI), criteria's view of a flight."""

    def __init__(self, rec, timeline, trim_alpha, surface_limits=None):
        c = rec.ctrl
        self.t = [t for t, _ in c]
        self.alpha = [m.alpha for _, m in c]
        self.beta = [m.beta for _, m in c]
        self.ps = [m.p_s for _, m in c]
        self.r_alpha = [m.alpha_ref for _, m in c]
        self.r_beta = [m.beta_ref for _, m in c]
        self.alpha_hat = [m.alpha_hat for _, m in c]
        self.beta_hat = [m.beta_hat for _, m in c]
        self.u = [[m.u1 for _, m in c], [m.u2 for _, m in c], [m.u3 for _, m in c]]
        self.mode = [m.mode for _, m in c]
        # the surface commands (normalised) and their limits
        self.surfaces = {s: [getattr(m, s) for _, m in c] for s in SURFACES}
        self.surface_limits = surface_limits
        # the setpoint the law was given: the timeline, or the failsafe's hold
        cmd = []
        for (t, m) in c:
            if m.mode == FAILSAFE_MODE:
                cmd.append((trim_alpha, 0.0, m.p_s_ref))
            else:
                a, b, _ = timeline.at(t)
                cmd.append((a, b, m.p_s_ref))
        self.cmd = [[x[i] for x in cmd] for i in range(3)]
        self.att_t = [t for t, _ in rec.att]
        self.roll = [m.roll for _, m in rec.att]
        self.pitch = [m.pitch for _, m in rec.att]
        self.trim_alpha = trim_alpha


def window(t, from_s, to_s):
    lo = bisect.bisect_left(t, from_s - 1e-9)
    hi = len(t) if to_s is None else bisect.bisect_left(t, to_s - 1e-9)
    return range(lo, max(lo, hi))


def crossing(t, y, y0, delta, fraction, w):
    s = 1.0 if delta > 0 else -1.0
    level = fraction * abs(delta)
    prev = None
    for i in w:
        p = (y[i] - y0) * s
        if p >= level:
            if prev is None:
                return t[i]
            pj = (y[prev] - y0) * s
            return t[prev] + (t[i] - t[prev]) * (level - pj) / (p - pj) if p > pj else t[i]
        prev = i
    return None


def evaluate(c, tr):
    """(measured in the criterion's display unit, pass) for one criterion."""
    kind, sig = c["kind"], c["signal"]
    from_s, to_s, bound = float(c.get("from_s", 0.0)), c.get("to_s"), float(c["max"])
    resp = {"alpha": (tr.alpha, tr.cmd[0]), "beta": (tr.beta, tr.cmd[1]), "ps": (tr.ps, tr.cmd[2])}
    w = window(tr.t, from_s, to_s)
    deg = 180.0 / math.pi
    inf = float("inf")
    if kind == "failsafe_delay":
        hits = [tr.t[i] for i in w if tr.mode[i] == FAILSAFE_MODE]
        v = hits[0] - from_s if hits else inf
    elif kind == "max_abs" and sig in ("roll", "pitch"):
        if c.get("about") == "trim":
            raise ValueError("max_abs about trim is re-implemented for alpha only")
        aw = window(tr.att_t, from_s, to_s)
        x = tr.roll if sig == "roll" else tr.pitch
        v = max((abs(x[i]) for i in aw), default=inf) * deg
    elif len(w) == 0:
        v = inf
    elif kind == "tracking_error":
        y, cmd = resp[sig]
        r = {"alpha": tr.r_alpha, "beta": tr.r_beta}.get(sig, cmd)
        v = max(abs(y[i] - r[i]) for i in w) * deg
    elif kind in ("overshoot", "rise_time", "roll_time_constant"):
        y, cmd = resp[sig]
        y0 = cmd[w[0] - 1] if w[0] > 0 else cmd[w[0]]
        delta = cmd[w[-1]] - y0
        if abs(delta) < 1e-9:
            v = inf
        elif kind == "overshoot":
            s = 1.0 if delta > 0 else -1.0
            v = max(0.0, max((y[i] - (y0 + delta)) * s / abs(delta) for i in w)) * 100.0
        elif kind == "rise_time":
            a = crossing(tr.t, y, y0, delta, 0.1, w)
            b = crossing(tr.t, y, y0, delta, 0.9, w)
            v = b - a if a is not None and b is not None else inf
        else:
            b = crossing(tr.t, y, y0, delta, ONE_TIME_CONSTANT, w)
            v = b - from_s if b is not None else inf
    elif kind == "max_abs" and sig in ("alpha", "beta", "ps"):
        x = {"alpha": tr.alpha, "beta": tr.beta, "ps": tr.ps}[sig]
        if c.get("about") == "trim" and sig != "alpha":
            raise ValueError("max_abs about trim is re-implemented for alpha only")
        base = tr.trim_alpha if c.get("about") == "trim" else 0.0
        v = max(abs(x[i] - base) for i in w) * deg
    elif kind == "max_u":
        x = tr.u[{"p": 0, "q": 1, "r": 2}[sig]]
        v = max(abs(x[i]) for i in w)
    elif kind == "surface_at_limit":
        if tr.surface_limits is None:
            raise ValueError("surface_at_limit needs the trace's surface limits")
        v = 0.0
        for s in (SURFACES if sig == "surfaces" else (sig,)):
            lo, hi = tr.surface_limits[s]
            x = tr.surfaces[s]
            since = None
            for i in w:
                if x[i] <= lo + AT_LIMIT_TOL or x[i] >= hi - AT_LIMIT_TOL:
                    since = tr.t[i] if since is None else since
                    v = max(v, tr.t[i] - since)
                else:
                    since = None
    elif kind == "estimation_error":
        x, xh = {"alpha": (tr.alpha, tr.alpha_hat), "beta": (tr.beta, tr.beta_hat)}[sig]
        v = max(abs(x[i] - xh[i]) for i in w) * deg
    else:
        raise ValueError(f"criterion kind {kind} is not re-implemented here")
    return v, (v == v and v != inf and v <= bound)
