"""A vane failure injected over MAVLink (the plant's SIM_FAULT_* parameters)
while `backstep sitl` flies: the ground station sees the air-data health bit
of SYS_STATUS cleared, the law ALTERNATE in HEARTBEAT's sub-mode byte and in
BACKSTEP_CONTROLLER_STATE, one CRITICAL STATUSTEXT, and NORMAL again after
the operator's reset (MAV_CMD_USER_1) once the vane is healthy
(docs/faults.md)."""

import math
import time

from pymavlink import mavutil

WAIT_S = 10.0
AERO = 1
NORMAL, ALTERNATE = 0, 1
SUB_MODE_SHIFT = 8
AIR_DATA = 16  # MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
SIM_FAULT_SENS_ALPHA = 1
SIM_FAULT_TYPE_NAN = 3


def set_param(conn, name, value):
    conn.mav.param_set_send(1, 1, name.encode(), float(value), mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    deadline = time.time() + WAIT_S
    while time.time() < deadline:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if m is not None and m.param_id == name:
            assert math.isclose(m.param_value, value, abs_tol=1e-6), (name, m.param_value)
            return
    raise AssertionError(f"no PARAM_VALUE for {name}")


class Seen:
    """What the ground station has received, by kind."""

    def __init__(self):
        self.modes = []
        self.laws = []
        self.health = []
        self.critical = []
        self.sim_time_s = 0.0

    def take(self, m):
        kind = m.get_type()
        if kind == "HEARTBEAT" and m.get_srcSystem() == 1:
            self.modes.append(m.custom_mode)
        elif kind == "BACKSTEP_CONTROLLER_STATE":
            self.laws.append(m.law)
            self.sim_time_s = m.time_boot_ms / 1000.0
        elif kind == "SYS_STATUS":
            self.health.append((m.onboard_control_sensors_present, m.onboard_control_sensors_health))
        elif kind == "STATUSTEXT" and m.severity == mavutil.mavlink.MAV_SEVERITY_CRITICAL:
            self.critical.append(m.text)


def fly(conn, seconds, seen, alpha_deg=5.0):
    """Stream α setpoints for `seconds` (wall), recording what comes back."""
    end = time.time() + seconds
    while time.time() < end:
        conn.mav.backstep_setpoint_send(0, math.radians(alpha_deg), 0.0, 0.0, 1, 1, 0)
        t_next = time.time() + 0.02
        while time.time() < t_next:
            m = conn.recv_match(blocking=True, timeout=0.005)
            if m is not None:
                seen.take(m)


def test_a_vane_failure_is_reported_and_reset(sitl_speedup):
    _, conn = sitl_speedup
    assert conn.wait_heartbeat(timeout=WAIT_S) is not None
    before = Seen()
    fly(conn, 1.5, before)
    assert before.laws and all(law == NORMAL for law in before.laws)
    assert before.health and all(h & AIR_DATA for _, h in before.health)
    assert not before.critical

    # the α vane reads NaN from 1 s of simulated time ahead on
    start_s = before.sim_time_s + 1.0
    set_param(conn, "SIM_FAULT_START", start_s)
    set_param(conn, "SIM_FAULT_DUR", 1000.0)
    set_param(conn, "SIM_FAULT_TYPE", SIM_FAULT_TYPE_NAN)
    set_param(conn, "SIM_FAULT_SENS", SIM_FAULT_SENS_ALPHA)
    during = Seen()
    fly(conn, 2.5, during)
    assert during.sim_time_s > start_s + 1.0, "the fault's start passed"
    assert ALTERNATE in during.laws, f"law in BACKSTEP_CONTROLLER_STATE: {set(during.laws)}"
    alternate = AERO | ALTERNATE << SUB_MODE_SHIFT
    assert alternate in during.modes, f"HEARTBEAT custom_mode: {set(during.modes)}"
    assert any(p & AIR_DATA and not h & AIR_DATA for p, h in during.health), during.health
    transitions = [t for t in during.critical if t.startswith("law ALTERNATE")]
    assert transitions == ["law ALTERNATE: alpha vane not finite"], during.critical

    # the vane healthy again: latched until the operator's reset
    set_param(conn, "SIM_FAULT_SENS", 0)
    latched = Seen()
    fly(conn, 1.0, latched)
    assert latched.laws and latched.laws[-1] == ALTERNATE
    conn.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_USER_1, 0, 0, 0, 0, 0, 0, 0, 0)
    after = Seen()
    deadline = time.time() + WAIT_S
    ack = None
    while time.time() < deadline and ack is None:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if m is not None and m.command == mavutil.mavlink.MAV_CMD_USER_1:
            ack = m
    assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    fly(conn, 1.5, after)
    assert after.laws and after.laws[-1] == NORMAL
    assert after.modes and after.modes[-1] == AERO
    assert "law NORMAL: sensors trusted" in after.critical, after.critical
    assert after.health and after.health[-1][1] & AIR_DATA
