"""The JSBSim bridge (sitl/jsbsim, docs/jsbsim.md) as the HIL plant:

1. its own facts, driven from Python as an autopilot would: the trim is a
   fixed point, and each surface moves the aircraft the same way as in the
   built-in plant (`backstep plant`);
2. `backstep autopilot` flying JSBSim's F-16 through the bridge, with a
   pymavlink ground station: with the GAM's model (the default airframe) it
   stays controlled; with the F-16's own model (`--airframe
   airframe/airframes/f16.toml`) it meets the targets — α within 0.5° after
   1.5 s of settling, p_s within 10 %, |β| ≤ 2°, no departure;
3. the bridge's speed in lockstep beside the built-in plant's.
"""

import json
import math
import pathlib

import pytest
from pymavlink import mavutil

import conftest
import hil_client as hc
import maneuver

DEG = math.pi / 180.0

# --- 1. the bridge alone ----------------------------------------------------

HOLD_S = 2.0
# trim is a fixed point: with the trim commands held for HOLD_S, α and q stay
# this close to their trim values (JSBSim's trim leaves ~1e-3°)
TRIM_ALPHA_TOL_DEG = 0.05
TRIM_RATE_TOL_DPS = 0.05
# a step of this many normalised units on one surface, held STEP_S
STEP_NORM = 0.1
STEP_S = 0.3
# the rate it causes must exceed this (both plants give ≥ 1.4°/s)
MIN_RESPONSE_DPS = 0.5
# the built-in plant's trim commands at Mach 0.5 / 1000 m (airframe gam.toml
# and DESIGN.md §3: elevons −0.47° of ±30°, thrust 10.3 kN of 60 kN); the
# plant is unstable, so the sign test compares +step with −step
GAM_TRIM = {"elevator": -0.47 / 30.0, "aileron": 0.0, "rudder": 0.0, "throttle": 10.3 / 60.0}

# surface -> (body rate it drives, sign of that rate for a positive command):
# + elevator = trailing edge down = nose down; + aileron = right roll;
# + rudder = trailing edge left = nose left (gam.toml [actuators])
SIGNS = {"elevator": ("q", -1.0), "aileron": ("p", +1.0), "rudder": ("r", -1.0)}


def fly_open_loop(plant, commands, seconds):
    client = hc.HilClient(plant.port)
    try:
        return client.fly(seconds, lambda t: commands)
    finally:
        client.close()
        plant.kill()


def trim_commands(bridge):
    return {k: bridge.trim[k] for k in ("elevator", "aileron", "rudder", "throttle")}


def test_trim_is_a_fixed_point_with_the_trim_commands_held():
    bridge = hc.start_bridge("--lockstep")
    assert bridge.trim["fcs"] == "bypassed"
    assert abs(bridge.trim["mach"] - 0.5) < 1e-3
    frames = fly_open_loop(bridge, trim_commands(bridge), HOLD_S)
    alpha0 = frames[0].alpha_rad
    assert abs(math.degrees(alpha0) - bridge.trim["alpha_deg"]) < 1e-3
    worst_alpha = max(abs(f.alpha_rad - alpha0) for f in frames) / DEG
    worst_q = max(abs(f.q) for f in frames) / DEG
    worst_beta = max(abs(f.beta_rad) for f in frames) / DEG
    print(f"trim hold {HOLD_S} s: max |Δα| {worst_alpha:.4f}°, max |q| {worst_q:.4f}°/s, max |β| {worst_beta:.4f}°")
    assert worst_alpha < TRIM_ALPHA_TOL_DEG
    assert worst_q < TRIM_RATE_TOL_DPS
    assert worst_beta < TRIM_ALPHA_TOL_DEG
    # the frame carries what the built-in plant's does: level flight reads
    # −1 g on the body z axis, airspeed in cm/s in both airspeed fields, one
    # stamp on both messages, a unit quaternion
    f = frames[-1]
    assert abs(f.accel_mg[2] + 1000) < 20
    assert f.ind_airspeed_mps == f.airspeed_mps
    assert abs(f.airspeed_mps - 0.5 * 336.43) < 0.5
    assert abs(f.altitude_m - 1000.0) < 1.0
    assert f.vanes_time_usec == f.time_usec
    assert abs(sum(c * c for c in f.quaternion) - 1.0) < 1e-6
    # the frames are 1 / 400 s apart (LOOP_HZ)
    assert frames[1].time_usec - frames[0].time_usec == 2500


def _response_dps(plant_factory, base, surface):
    rate, _ = SIGNS[surface]
    out = []
    for sign in (1.0, -1.0):
        cmd = dict(base)
        cmd[surface] += sign * STEP_NORM
        frames = fly_open_loop(plant_factory(), cmd, STEP_S)
        out.append(getattr(frames[-1], rate) / DEG)
    return out[0] - out[1]  # rate after +step minus rate after −step


@pytest.mark.parametrize("surface", sorted(SIGNS))
def test_a_positive_command_moves_both_plants_the_same_way(surface, tmp_path):
    rate, expected = SIGNS[surface]
    probe = hc.start_bridge("--lockstep")
    base = trim_commands(probe)
    probe.kill()
    jsb = _response_dps(lambda: hc.start_bridge("--lockstep"), base, surface)
    gam = _response_dps(lambda: hc.start_builtin_plant(tmp_path, "--lockstep"), GAM_TRIM, surface)
    print(f"{surface} ±{STEP_NORM} for {STEP_S} s: Δ{rate} JSBSim f16 {jsb:+.2f}°/s, built-in gam {gam:+.2f}°/s")
    assert jsb * expected > MIN_RESPONSE_DPS
    assert gam * expected > MIN_RESPONSE_DPS


def test_bad_arguments_and_unknown_aircraft_are_clear_errors():
    import subprocess

    def run(*args):
        return subprocess.run(hc.bridge_command(*args), capture_output=True, text=True,
                              env=hc.bridge_env(), timeout=60)

    r = run("--mach", "-1")
    assert r.returncode == 2 and "--mach" in r.stderr
    r = run("--listen", "nonsense")
    assert r.returncode == 2 and "HOST:PORT" in r.stderr
    r = run("--aircraft", "no-such-plane")
    assert r.returncode == 2 and "'no-such-plane' not found" in r.stderr and "f16" in r.stderr
    r = run("--accept-timeout", "0.5")
    assert r.returncode == 1 and "no autopilot connected" in r.stderr


def test_a_closed_link_ends_the_bridge_cleanly():
    bridge = hc.start_bridge("--lockstep")
    try:
        client = hc.HilClient(bridge.port)
        client.fly(0.1, lambda t: trim_commands(bridge))
        client.close()
        out, err, rc = bridge.finish(timeout=30)
    finally:
        bridge.kill()
    assert rc == 0, err
    assert "the autopilot closed the link" in out


# --- 2. the GAM-model autopilot flying JSBSim's F-16 -------------------------

# the bridge is paced so that the ground station's setpoint stream (sent on
# the vehicle's clock) stays well inside FS_SP_TIMEOUT
FLIGHT_SPEEDUP = "2"
FLIGHT = """
name = "f16-through-jsbsim"
airframe = "gam"
duration_s = 9.5

[[segment]]
signal = "alpha_deg"
shape = "smooth_step"
at_s = 0
to = 3
duration_s = 0.5

[[segment]]
signal = "alpha_deg"
shape = "smooth_step"
at_s = 1.0
to = 8
duration_s = 0.5

[[segment]]
signal = "alpha_deg"
shape = "smooth_step"
at_s = 4.0
to = 3
duration_s = 0.5

[[segment]]
signal = "ps_dps"
shape = "step"
at_s = 6.5
to = 45
duration_s = 0

[[segment]]
signal = "ps_dps"
shape = "step"
at_s = 7.5
to = 0
duration_s = 0
"""
SETTLE_S = 1.5  # after the end of a smooth step
ALPHA_8_WINDOW_S = (1.5 + SETTLE_S, 4.0)
ALPHA_3_WINDOW_S = (4.5 + SETTLE_S, 6.5)
PS_PULSE_S = (6.5, 7.5)
# what is true today (the aircraft stays controlled)
MAX_ABS_BETA_DEG = 2.0
ALPHA_ENVELOPE_DEG = (-2.0, 15.0)
# the targets with the F-16's own model
TARGET_ALPHA_ERROR_DEG = 0.5
TARGET_PS_FRACTION = 0.9


def _mean(xs):
    return sum(xs) / len(xs)


# the controller's model of the F-16 (airframe/airframes/f16.toml, written
# from JSBSim's own file by backstep_jsbsim.airframe_file)
F16_AIRFRAME = conftest.ROOT / "airframe" / "airframes" / "f16.toml"


def _fly_f16(tmp_path_factory, airframe):
    tmp = tmp_path_factory.mktemp("f16")
    path = tmp / "f16.toml"
    path.write_text(FLIGHT)
    script = maneuver.Script(path)
    bridge = hc.start_bridge("--speedup", FLIGHT_SPEEDUP)
    gcs_port = conftest.free_udp_port()
    autopilot = hc.start_autopilot(tmp, bridge.port, gcs_port, airframe)
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255, source_component=190)
    try:
        # JSBSim draws its own noise: the flight starts when it settled
        rec, trim_alpha, _, timeline = maneuver.fly(conn, script, settle_s=0.5, seeded_start=False)
    finally:
        conn.close()
        autopilot.kill()
        autopilot.wait(timeout=10)
        bridge.kill()
    tr = maneuver.Trace(rec, timeline, trim_alpha)

    def values(series, window, ref=None):
        idx = maneuver.window(tr.t, *window)
        return [series[i] - (ref[i] if ref else 0.0) for i in idx]

    err8 = values(tr.alpha, ALPHA_8_WINDOW_S, tr.cmd[0])
    err3 = values(tr.alpha, ALPHA_3_WINDOW_S, tr.cmd[0])
    ps = values(tr.ps, PS_PULSE_S)
    figures = {
        "alpha_error_at_8_deg_mean": _mean(err8) / DEG,
        "alpha_error_at_8_deg_max_abs": max(abs(e) for e in err8) / DEG,
        "alpha_error_at_3_deg_mean": _mean(err3) / DEG,
        "ps_peak_dps": max(ps) / DEG,
        "ps_command_dps": 45.0,
        "max_abs_beta_deg": max(abs(b) for b in tr.beta) / DEG,
        "alpha_range_deg": [min(tr.alpha) / DEG, max(tr.alpha) / DEG],
        "failsafe": any(m == maneuver.FAILSAFE_MODE for m in tr.mode),
        "samples": len(tr.t),
    }
    model = "gam" if airframe is None else pathlib.Path(airframe).name
    print(f"f16 through the bridge, controller model {model}:", json.dumps(figures, indent=1))
    (pathlib.Path(tmp) / "figures.json").write_text(json.dumps(figures, indent=1))
    return figures


@pytest.fixture(scope="module")
def f16_flight(tmp_path_factory, dialect):
    """The F-16 flown with the GAM's model (the default airframe)."""
    return _fly_f16(tmp_path_factory, None)


@pytest.fixture(scope="module")
def f16_model_flight(tmp_path_factory, dialect):
    """The F-16 flown with its own model (`--airframe` f16.toml)."""
    return _fly_f16(tmp_path_factory, F16_AIRFRAME)


def test_gam_autopilot_keeps_jsbsim_f16_controlled(f16_flight):
    f = f16_flight
    assert f["samples"] > 9.5 * 100
    assert not f["failsafe"], "the vehicle entered FAILSAFE"
    lo, hi = f["alpha_range_deg"]
    assert ALPHA_ENVELOPE_DEG[0] < lo and hi < ALPHA_ENVELOPE_DEG[1], "departure in α"
    assert f["max_abs_beta_deg"] < MAX_ABS_BETA_DEG
    # α follows the steps in the right direction and settles (bounded error)
    assert 0.0 < f["alpha_error_at_8_deg_max_abs"] < 5.0
    assert abs(f["alpha_error_at_3_deg_mean"]) < 5.0
    # the roll pulse rolls the right way
    assert f["ps_peak_dps"] > 1.0


def test_f16_tracks_within_the_targets(f16_model_flight):
    """With its own model (f16.toml) and the disturbance estimate the F-16
    tracks: α within 0.5° after 1.5 s of settling, p_s within 10 %."""
    f = f16_model_flight
    assert not f["failsafe"], "the vehicle entered FAILSAFE"
    lo, hi = f["alpha_range_deg"]
    assert ALPHA_ENVELOPE_DEG[0] < lo and hi < ALPHA_ENVELOPE_DEG[1], "departure in α"
    assert f["max_abs_beta_deg"] < MAX_ABS_BETA_DEG
    assert f["alpha_error_at_8_deg_max_abs"] <= TARGET_ALPHA_ERROR_DEG
    assert abs(f["alpha_error_at_3_deg_mean"]) <= TARGET_ALPHA_ERROR_DEG
    assert f["ps_peak_dps"] >= TARGET_PS_FRACTION * f["ps_command_dps"]


# --- 3. speed -----------------------------------------------------------------

SPEED_DURATION_S = "10"
# the bridge must at least keep up with real time in lockstep, or it cannot
# be paced at 1x; on 2 loaded cores it gives ~4-8x
MIN_BRIDGE_SPEED = 1.0


def _lockstep_speed(plant, tmp_path):
    autopilot = hc.start_autopilot(tmp_path, plant.port, conftest.free_udp_port())
    try:
        out, err, rc = plant.finish(timeout=120)
        assert rc == 0, err
        autopilot.wait(timeout=30)
    finally:
        autopilot.kill()
        autopilot.wait(timeout=10)
        plant.kill()
    return hc.speed_of(out)


def test_bridge_speed_beside_the_builtin_plant(tmp_path):
    jsb = _lockstep_speed(hc.start_bridge("--lockstep", "--duration", SPEED_DURATION_S), tmp_path)
    gam = _lockstep_speed(hc.start_builtin_plant(tmp_path, "--lockstep", "--duration", SPEED_DURATION_S),
                          tmp_path)
    print(f"lockstep at 400 Hz with backstep autopilot, {SPEED_DURATION_S} s simulated: "
          f"JSBSim f16 bridge {jsb[2]:.1f}x real time, built-in plant {gam[2]:.1f}x")
    assert jsb[0] >= float(SPEED_DURATION_S) - 0.01 and gam[0] >= float(SPEED_DURATION_S) - 0.01
    assert jsb[2] > MIN_BRIDGE_SPEED
