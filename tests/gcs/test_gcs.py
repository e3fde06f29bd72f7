"""pymavlink against `backstep sitl`: connect, heartbeat, parameters,
mode, setpoints, and the aircraft following them."""

import math
import time

from pymavlink import mavutil

import conftest

WAIT_S = 10.0


def recv(conn, types, timeout=WAIT_S, cond=None):
    """The first message of `types` within `timeout` (None if none)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        m = conn.recv_match(type=types, blocking=True, timeout=0.2)
        if m is not None and (cond is None or cond(m)):
            return m
    return None


def test_project_dialect_generates_with_ardupilotmega_without_id_collisions(dialect):
    assert dialect.MAVLINK_MSG_ID_BACKSTEP_SETPOINT == 42900
    assert dialect.MAVLINK_MSG_ID_BACKSTEP_CONTROLLER_STATE == 42901
    # The standard set is all there too (the bindings are the union).
    assert dialect.MAVLINK_MSG_ID_AOA_SSA == 11020
    assert dialect.MAVLINK_MSG_ID_PARAM_ERROR == 345


def send_setpoint(conn, alpha_deg, beta_deg=0.0, ps_dps=0.0):
    conn.mav.backstep_setpoint_send(
        0, math.radians(alpha_deg), math.radians(beta_deg), math.radians(ps_dps), 1, 1, 0
    )


def stream(conn, seconds, alpha_deg, ps_dps=0.0, on_msg=None):
    end = time.time() + seconds
    while time.time() < end:
        send_setpoint(conn, alpha_deg, 0.0, ps_dps)
        t_next = time.time() + 0.02
        while time.time() < t_next:
            m = conn.recv_match(blocking=True, timeout=0.005)
            if m is not None and on_msg is not None:
                on_msg(m)


def test_fetch_set_fly(sitl_speedup):
    sitl, conn = sitl_speedup
    hb = conn.wait_heartbeat(timeout=WAIT_S)
    assert hb is not None, "no HEARTBEAT"
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.type == mavutil.mavlink.MAV_TYPE_FIXED_WING

    # Full parameter download.
    t0 = time.time()
    conn.param_fetch_all()
    count = None
    seen = set()
    deadline = time.time() + WAIT_S
    while time.time() < deadline and (count is None or len(seen) < count):
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if m is not None:
            count = m.param_count
            seen.add(m.param_index)
    dt = time.time() - t0
    print(f"pymavlink param_fetch_all: {count} parameters in {dt * 1e3:.1f} ms")
    assert count is not None and len(seen) == count
    assert set(range(count)) == seen
    assert len(conn.params) == count
    assert "BS_C_ALPHA" in conn.params and "SR_CTRL_STATE" in conn.params

    # Set a valid value; it is echoed and persisted.
    conn.param_set_send("ALPHA_MAX", 14.0)
    pv = recv(conn, "PARAM_VALUE", cond=lambda m: m.param_id == "ALPHA_MAX")
    assert pv is not None and abs(pv.param_value - 14.0) < 1e-6
    assert "ALPHA_MAX" in sitl.parm.read_text()

    # A NaN is refused: PARAM_ERROR, value unchanged.
    conn.param_set_send("ALPHA_MAX", float("nan"))
    err = recv(conn, "PARAM_ERROR", cond=lambda m: m.param_id == "ALPHA_MAX")
    assert err is not None
    conn.param_fetch_one("ALPHA_MAX")
    pv = recv(conn, "PARAM_VALUE", cond=lambda m: m.param_id == "ALPHA_MAX")
    assert pv is not None and abs(pv.param_value - 14.0) < 1e-6

    # Switch to AERO (custom mode 1) by command.
    conn.mav.command_long_send(
        1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
        mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 1, 0, 0, 0, 0, 0,
    )
    ack = recv(conn, "COMMAND_ACK", cond=lambda m: m.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE)
    assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED

    # Command alpha = 8 deg: the vanes (AOA_SSA, degrees) follow.
    aoa = []
    modes = []

    def watch(m):
        if m.get_type() == "AOA_SSA":
            aoa.append(m.AOA)
        elif m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1:
            modes.append(m.custom_mode)

    stream(conn, 4.0, 8.0, on_msg=watch)
    assert len(aoa) > 20
    settled = aoa[-10:]
    assert all(abs(a - 8.0) < 0.5 for a in settled), f"alpha did not follow 8 deg: {settled}"
    assert modes and all(m == 1 for m in modes), f"AERO while streaming: {modes}"

    # Command p_s = 30 deg/s: the controller's measured p_s follows.
    ps = []
    stream(
        conn, 1.5, 8.0, 30.0,
        on_msg=lambda m: ps.append(math.degrees(m.p_s)) if m.get_type() == "BACKSTEP_CONTROLLER_STATE" else None,
    )
    assert ps and max(ps[-5:]) > 20.0, f"p_s did not follow 30 deg/s: {ps[-5:]}"

    # Stop streaming: FAILSAFE (custom mode 2) within FS_SP_TIMEOUT.
    hb = recv(conn, "HEARTBEAT", cond=lambda m: m.get_srcSystem() == 1 and m.custom_mode == 2)
    assert hb is not None, "no FAILSAFE after the stream stopped"


def test_tcp_client_sees_the_same_vehicle(sitl_speedup):
    sitl, _ = sitl_speedup
    tcp = mavutil.mavlink_connection(f"tcp:127.0.0.1:{sitl.tcp_port}", source_system=254)
    try:
        assert tcp.wait_heartbeat(timeout=WAIT_S) is not None
        tcp.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0)
        ack = recv(tcp, "COMMAND_ACK", cond=lambda m: m.command == mavutil.mavlink.MAV_CMD_NAV_TAKEOFF)
        assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_UNSUPPORTED
    finally:
        tcp.close()
