"""Golden frames: the bytes of every message the vehicle sends, checked
against the frame pymavlink builds from the same fields and header (its
own field order, CRC_EXTRA, MAVLink 2 zero-truncation and extensions)."""

import time

import conftest

WAIT_S = 15.0

# Every message kind `backstep` sends: the streams, then the answers this
# test provokes.
EXPECTED = {
    "HEARTBEAT", "SYS_STATUS", "ATTITUDE", "AOA_SSA", "VFR_HUD",
    "GLOBAL_POSITION_INT", "ATTITUDE_TARGET", "SERVO_OUTPUT_RAW",
    "BACKSTEP_CONTROLLER_STATE", "PARAM_VALUE", "PARAM_ERROR", "COMMAND_ACK",
    "AUTOPILOT_VERSION", "STATUSTEXT",
}


def rebuilt(dialect, m):
    """The frame pymavlink builds for message `m` with `m`'s header."""
    mav = dialect.MAVLink(None, srcSystem=m.get_srcSystem(), srcComponent=m.get_srcComponent())
    mav.seq = m.get_seq()
    return bytes(m.pack(mav))


def test_every_sent_message_is_byte_identical_to_pymavlinks_frame(sitl_speedup, dialect):
    sitl, conn = sitl_speedup
    assert conn.wait_heartbeat(timeout=WAIT_S) is not None
    mav = conn.mav
    # provoke the answers: a PARAM_VALUE, a PARAM_ERROR, a COMMAND_ACK,
    # AUTOPILOT_VERSION and a STATUSTEXT
    mav.param_request_read_send(1, 1, b"LOOP_HZ", -1)
    mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    mav.command_long_send(
        1, 1, dialect.MAV_CMD_REQUEST_MESSAGE, 0,
        dialect.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0,
    )
    checked = {}
    deadline = time.time() + WAIT_S
    while time.time() < deadline and not EXPECTED <= set(checked):
        m = conn.recv_match(blocking=True, timeout=0.2)
        if m is None or m.get_type() == "BAD_DATA" or m.get_srcSystem() != 1:
            continue
        sent = bytes(m.get_msgbuf())
        built = rebuilt(dialect, m)
        assert sent == built, f"{m.get_type()}: sent {sent.hex()} pymavlink {built.hex()}"
        checked[m.get_type()] = checked.get(m.get_type(), 0) + 1
    missing = EXPECTED - set(checked)
    assert not missing, f"never received: {sorted(missing)} (checked {checked})"
