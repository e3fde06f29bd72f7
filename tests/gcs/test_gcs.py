"""pymavlink against `backstep sitl`: connect, heartbeat, parameters,
mode, setpoints, and the aircraft following them."""

import math
import time

from pymavlink import mavutil

import conftest
from maneuver import recv

WAIT_S = 10.0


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
    # COMMAND_ACK names its recipient: the system and component that sent the command.
    assert (ack.target_system, ack.target_component) == (conn.mav.srcSystem, conn.mav.srcComponent)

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
        assert (ack.target_system, ack.target_component) == (254, tcp.mav.srcComponent)
    finally:
        tcp.close()


UNKNOWN_CMD = 39999  # in no dialect the mavlink crate builds


def test_unknown_command_id_gets_unsupported_ack_and_foreign_commands_none(sitl_speedup):
    sitl, conn = sitl_speedup
    assert conn.wait_heartbeat(timeout=WAIT_S) is not None
    # pymavlink decodes COMMAND_ACK with the raw id the vehicle echoes.
    conn.mav.command_long_send(1, 1, UNKNOWN_CMD, 0, 1, 2, 3, 4, 5, 6, 7)
    ack = recv(conn, "COMMAND_ACK", cond=lambda m: m.command == UNKNOWN_CMD)
    assert ack is not None, "no COMMAND_ACK for an unknown command id"
    assert ack.result == mavutil.mavlink.MAV_RESULT_UNSUPPORTED
    assert (ack.target_system, ack.target_component) == (255, 190)
    assert ack.get_header().srcSystem == 1 and ack.get_header().srcComponent == 1

    conn.mav.command_int_send(1, 0, 0, UNKNOWN_CMD + 1, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = recv(conn, "COMMAND_ACK", cond=lambda m: m.command == UNKNOWN_CMD + 1)
    assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_UNSUPPORTED

    # For another system / component: ignored.
    conn.mav.command_long_send(2, 1, UNKNOWN_CMD + 2, 0, 0, 0, 0, 0, 0, 0, 0)
    conn.mav.command_long_send(1, 5, UNKNOWN_CMD + 2, 0, 0, 0, 0, 0, 0, 0, 0)
    conn.mav.command_long_send(2, 1, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0)
    stray = recv(
        conn, "COMMAND_ACK", timeout=1.0,
        cond=lambda m: m.command in (UNKNOWN_CMD + 2, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF),
    )
    assert stray is None, f"answered a command for someone else: {stray}"


def test_param_corners(sitl_speedup):
    sitl, conn = sitl_speedup
    assert conn.wait_heartbeat(timeout=WAIT_S) is not None
    # Read of an unknown name: PARAM_ERROR and no PARAM_VALUE.
    conn.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    err = recv(conn, "PARAM_ERROR", cond=lambda m: m.param_id == "NO_SUCH_PARAM")
    assert err is not None and err.error == mavutil.mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
    assert recv(conn, "PARAM_VALUE", timeout=0.5, cond=lambda m: m.param_id == "NO_SUCH_PARAM") is None

    # INT32 for a REAL32 parameter: refused, value unchanged.
    conn.param_fetch_one("ALPHA_MAX")
    pv = recv(conn, "PARAM_VALUE", cond=lambda m: m.param_id == "ALPHA_MAX")
    assert pv is not None
    old = pv.param_value
    conn.mav.param_set_send(1, 1, b"ALPHA_MAX", old + 1.0, mavutil.mavlink.MAV_PARAM_TYPE_INT32)
    err = recv(conn, "PARAM_ERROR", cond=lambda m: m.param_id == "ALPHA_MAX")
    # MAV_PARAM_ERROR_TYPE_MISMATCH = 7 in current common.xml (the mavlink
    # crate's); pymavlink 2.4.50's common.xml names only 0..5.
    assert err is not None and err.error == getattr(mavutil.mavlink, "MAV_PARAM_ERROR_TYPE_MISMATCH", 7)
    conn.param_fetch_one("ALPHA_MAX")
    pv = recv(conn, "PARAM_VALUE", cond=lambda m: m.param_id == "ALPHA_MAX")
    assert pv is not None and pv.param_value == old

    # A 16-char name (no NUL on the wire) is taken whole.
    conn.mav.param_set_send(1, 1, b"FS_SENS_TIMEOUTX", 1.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    err = recv(conn, "PARAM_ERROR", cond=lambda m: m.param_id == "FS_SENS_TIMEOUTX")
    assert err is not None and err.error == mavutil.mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST


def test_mavlink1_client_is_answered(sitl_speedup):
    sitl, conn = sitl_speedup
    v1 = mavutil.mavlink_connection(f"udpout:127.0.0.1:{sitl.udp_port}", source_system=253, source_component=190)
    try:
        v1.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, force_mavlink1=True)
        hb = recv(v1, "HEARTBEAT", cond=lambda m: m.get_srcSystem() == 1)
        assert hb is not None, "a MAVLink 1 client got no HEARTBEAT"
        v1.mav.param_request_list_send(1, 1, force_mavlink1=True)
        seen = set()
        count = None
        deadline = time.time() + WAIT_S
        while time.time() < deadline and (count is None or len(seen) < count):
            m = v1.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
            if m is not None:
                count = m.param_count
                seen.add(m.param_index)
        assert count is not None and seen == set(range(count))
        # Answers stay MAVLink 2.
        assert isinstance(hb.get_msgbuf(), (bytes, bytearray)) and hb.get_msgbuf()[0] == 0xFD
    finally:
        v1.close()
