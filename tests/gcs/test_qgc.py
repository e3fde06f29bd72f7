"""What QGroundControl and MAVProxy ask for on connect, against
`backstep sitl --speedup`: AUTOPILOT_VERSION, HOME_POSITION, the mission
counts of the three mission types, the parameters, the component metadata
— within a second on loopback — and the parameters through MAVLink FTP
(`@PARAM/param.pck`, decoded by pymavlink's MAVFTP, equal to PARAM_VALUE's)."""

import json
import time

from pymavlink import mavftp, mavutil

import maneuver

WAIT_S = 10.0
# The whole connect sequence on loopback (s).
CONNECT_BUDGET_S = 1.0
COMPONENT_METADATA_ID = 397
# The file COMPONENT_METADATA's URI names (mftp://@COMP/general.json).
GENERAL_METADATA = "@COMP/general.json"


def request_message(conn, msg_id):
    conn.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0, msg_id, 0, 0, 0, 0, 0, 0)


def ftp_get(conn, path):
    """(error code, bytes) of `path` read with pymavlink's MAVFTP client."""
    got = {}

    def keep(fh):
        if fh is not None:  # None: the open was refused
            got["data"] = fh.read()

    ftp = mavftp.MAVFTP(conn, target_system=1, target_component=1)
    ftp.cmd_get([path], callback=keep)
    ret = ftp.process_ftp_reply("OpenFileRO", timeout=WAIT_S)
    return ret.error_code, got.get("data")


def test_a_qgc_like_connect_sequence_completes_within_a_second(sitl_speedup):
    _, conn = sitl_speedup
    assert conn.wait_heartbeat(timeout=WAIT_S) is not None
    M = mavutil.mavlink
    t0 = time.time()
    request_message(conn, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    v = maneuver.recv(conn, "AUTOPILOT_VERSION")
    assert v is not None and v.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
    assert v.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    request_message(conn, M.MAVLINK_MSG_ID_HOME_POSITION)
    assert maneuver.recv(conn, "HOME_POSITION") is not None
    for t in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
        conn.mav.mission_request_list_send(1, 1, t)
        c = maneuver.recv(conn, "MISSION_COUNT", cond=lambda m: m.mission_type == t)
        assert c is not None and c.count == 0, (t, c)
    values = maneuver.fetch_all(conn)
    # COMPONENT_METADATA is newer than this pymavlink's definitions: the
    # request's ACK (sent after the message) stands for it, and its URI
    # (docs/missions.md; the Rust router tests check the message) is read
    request_message(conn, COMPONENT_METADATA_ID)
    ack = maneuver.recv(conn, "COMMAND_ACK", cond=lambda m: m.command == M.MAV_CMD_REQUEST_MESSAGE)
    elapsed = time.time() - t0
    print(f"connect sequence: {elapsed * 1e3:.0f} ms, {len(values)} parameters")
    assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED, ack
    assert len(values) > 50
    assert elapsed < CONNECT_BUDGET_S, f"{elapsed:.3f} s"

    # the metadata the URI names, through FTP: every parameter, with its range
    code, general = ftp_get(conn, GENERAL_METADATA)
    assert code == 0, code
    param_uri = json.loads(general)["metadataTypes"][0]["uri"]
    code, data = ftp_get(conn, param_uri[len("mftp://"):])
    assert code == 0, code
    rows = {p["name"]: p for p in json.loads(data)["parameters"]}
    assert set(rows) == set(values)
    for name, row in rows.items():
        assert row["min"] <= values[name] <= row["max"], name


def test_mavftp_reads_the_parameters_equal_to_param_value(sitl_speedup):
    _, conn = sitl_speedup
    assert conn.wait_heartbeat(timeout=WAIT_S) is not None
    maneuver.set_param(conn, "ALPHA_MAX", 13.5)
    values = maneuver.fetch_all(conn)
    t0 = time.time()
    code, data = ftp_get(conn, "@PARAM/param.pck")
    print(f"param.pck: {len(data or b'')} bytes in {(time.time() - t0) * 1e3:.0f} ms")
    assert code == 0, code
    pdata = mavftp.MAVFTP.ftp_param_decode(data)
    assert pdata is not None, "decodes"
    decoded = {name.decode(): value for name, value, _ in pdata.params}
    assert decoded == values, "every parameter, each equal to its PARAM_VALUE"
    assert decoded["ALPHA_MAX"] == 13.5

    code, _ = ftp_get(conn, "@PARAM/param.pck?withdefaults=1")
    assert code == 0
    code, _ = ftp_get(conn, "/etc/passwd")
    assert code == mavftp.FtpError.FileNotFound, code
