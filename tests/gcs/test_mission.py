"""Maneuvers as MAVLink missions, against `backstep sitl --speedup`: a
script exported by `backstep mission export` (QGC WPL 110), loaded by
pymavlink's MAVWPLoader, uploaded, read back, flown in AUTO with a
MISSION_ITEM_REACHED per item and judged as `backstep fly` judges the same
script; bad missions refused with the right MISSION_ACK, the previous
mission kept."""

import math
import socket
import subprocess
import time

from pymavlink import mavutil, mavwp

import conftest
import maneuver
from test_maneuvers import MANEUVERS, fly_verdicts

SEGMENT = 42900  # BACKSTEP_CMD_SEGMENT
# Slower than the streamed flights: the criteria need every controller
# state, and a loaded machine can deschedule this reader for a while.
FLIGHT_SPEEDUP = "2"
# The longest hole in the 200 Hz controller-state record the criteria
# tolerate (s of simulated time).
MAX_TELEMETRY_GAP_S = 0.05
AUTO_MODE = 3
WAIT_S = 10.0


def mission():
    return mavutil.mavlink.MAV_MISSION_TYPE_MISSION


def export(script_path, out):
    proc = subprocess.run(
        [conftest.backstep_bin(), "mission", "export", str(script_path), "-o", str(out)],
        capture_output=True, text=True, timeout=30,
    )
    assert proc.returncode == 0, proc.stderr
    return out


def load(path):
    """The file's items as MAVWPLoader reads them (MISSION_ITEM messages)."""
    wp = mavwp.MAVWPLoader(target_system=1, target_component=1)
    n = wp.load(str(path))
    return [wp.wp(i) for i in range(n)]


def send_item(conn, it, seq):
    conn.mav.mission_item_int_send(
        1, 1, seq, it.frame, it.command, it.current, it.autocontinue,
        it.param1, it.param2, it.param3, it.param4, int(it.x), int(it.y), it.z, mission(),
    )


def upload(conn, items, count=None, stop_after=None):
    """Answers the vehicle's requests with `items`; returns the MISSION_ACK
    (None if none came). `stop_after`: go quiet after that many items."""
    conn.mav.mission_count_send(1, 1, len(items) if count is None else count, mission())
    sent = 0
    while True:
        m = maneuver.recv(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout=5.0)
        if m is None or m.get_type() == "MISSION_ACK":
            return m
        if stop_after is not None and sent >= stop_after:
            return None
        send_item(conn, items[m.seq], m.seq)
        sent += 1


def download(conn):
    conn.mav.mission_request_list_send(1, 1, mission())
    c = maneuver.recv(conn, "MISSION_COUNT", cond=lambda m: m.mission_type == mission())
    assert c is not None, "no MISSION_COUNT"
    items = []
    for seq in range(c.count):
        for _ in range(3):
            conn.mav.mission_request_int_send(1, 1, seq, mission())
            m = maneuver.recv(conn, "MISSION_ITEM_INT", timeout=2.0, cond=lambda m: m.seq == seq)
            if m is not None:
                items.append(m)
                break
        else:
            raise AssertionError(f"item {seq} not sent")
    conn.mav.mission_ack_send(1, 1, mavutil.mavlink.MAV_MISSION_ACCEPTED, mission())
    return items


def fields(m):
    """What an item says, as numbers (MISSION_ITEM and MISSION_ITEM_INT alike)."""
    return (m.seq, m.frame, m.command, m.autocontinue, m.param1, m.param2, m.param3,
            m.param4, int(m.x), int(m.y), m.z)


def same_items(got, sent):
    return [fields(m) for m in got] == [fields(m) for m in sent]


def test_an_exported_maneuver_flies_in_auto_with_the_verdicts_of_backstep_fly(tmp_path, dialect):
    script = maneuver.Script(MANEUVERS / "roll-doublet.toml")
    summary = fly_verdicts(script.path, tmp_path / "fly")
    items = load(export(script.path, tmp_path / "roll-doublet.waypoints"))
    assert [m.command for m in items] == [SEGMENT] * len(script.segments)

    port = conftest.free_udp_port()
    sitl = conftest.start_sitl(tmp_path, port, ["--speedup", FLIGHT_SPEEDUP, "--airframe", script.airframe])
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    # room for a burst of telemetry while this process is descheduled
    conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    try:
        trim_alpha, _, _ = maneuver.prepare(conn, script)
        ack = upload(conn, items)
        assert ack is not None and ack.type == mavutil.mavlink.MAV_MISSION_ACCEPTED, ack
        assert same_items(download(conn), items), "read back identical"

        # DO_SET_MODE AUTO, its ACK read in the loop below so that no
        # controller state before the switch is missed
        conn.mav.command_long_send(
            1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
            mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_MODE, 0, 0, 0, 0, 0,
        )
        rec, reached, modes, acks = maneuver.Record(), [], [], []
        t0_ms = None
        deadline = time.time() + 60.0
        while time.time() < deadline:
            m = conn.recv_match(blocking=True, timeout=0.5)
            if m is None or m.get_srcSystem() != 1:
                continue
            kind = m.get_type()
            if kind == "COMMAND_ACK" and m.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE:
                acks.append(m.result)
            if kind == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
            elif kind == "HEARTBEAT":
                modes.append(m.custom_mode)
            tb = getattr(m, "time_boot_ms", None)
            if tb is None:
                continue
            if t0_ms is None:
                # The first controller state in AUTO comes at most one of
                # its periods after mission time 0; counting from one period
                # before it puts each reference change at or just after its
                # scripted time (never before a criterion's window edge),
                # as the streamed flight's setpoint lag does.
                if kind != "BACKSTEP_CONTROLLER_STATE" or m.mode != AUTO_MODE:
                    continue
                t0_ms = tb - round(1000.0 / maneuver.RECORD_RATES["SR_CTRL_STATE"])
            t = (tb - t0_ms) * 1e-3
            if kind == "BACKSTEP_CONTROLLER_STATE":
                rec.ctrl.append((t, m))
            elif kind == "ATTITUDE":
                rec.att.append((t, m))
            if t >= script.duration_s:
                break
    finally:
        conn.close()
        sitl.proc.kill()
        sitl.proc.wait(timeout=10)

    assert acks == [mavutil.mavlink.MAV_RESULT_ACCEPTED], f"DO_SET_MODE AUTO: {acks}"
    assert reached == list(range(len(items))), f"MISSION_ITEM_REACHED {reached}"
    ctrl_modes = [m.mode for _, m in rec.ctrl]
    assert ctrl_modes[-1] == maneuver.AERO_MODE, "AERO after the mission"
    assert maneuver.FAILSAFE_MODE not in ctrl_modes and maneuver.FAILSAFE_MODE not in modes
    assert len(rec.ctrl) > script.duration_s * 100, f"only {len(rec.ctrl)} controller-state messages"
    gaps = [b - a for (a, _), (b, _) in zip(rec.ctrl, rec.ctrl[1:])]
    assert max(gaps) < MAX_TELEMETRY_GAP_S, f"controller-state telemetry lost for {max(gaps):.3f} s"

    timeline = maneuver.Timeline(script.segments, (math.degrees(trim_alpha), 0.0, 0.0))
    trace = maneuver.Trace(rec, timeline, trim_alpha)
    report, mismatches = [], []
    for c, fly_c in zip(script.criteria, summary["criteria"]):
        measured, ok = maneuver.evaluate(c, trace)
        report.append(f"{fly_c['name']}: AUTO {measured:.4g} {'PASS' if ok else 'FAIL'}, "
                      f"fly {fly_c['measured']} {'PASS' if fly_c['pass'] else 'FAIL'} (max {c['max']})")
        if ok != fly_c["pass"]:
            mismatches.append(fly_c["name"])
    print("\n".join(report))
    assert not mismatches, "verdicts differ from backstep fly:\n" + "\n".join(report)


def test_bad_missions_are_refused_with_their_ack_and_the_previous_mission_kept(sitl_speedup, tmp_path):
    _, conn = sitl_speedup
    assert conn.wait_heartbeat(timeout=WAIT_S) is not None
    good = load(export(MANEUVERS / "roll-doublet.toml", tmp_path / "rd.waypoints"))
    ack = upload(conn, good)
    assert ack is not None and ack.type == mavutil.mavlink.MAV_MISSION_ACCEPTED, ack

    def changed(i, **kw):
        items = load(tmp_path / "rd.waypoints")
        for k, v in kw.items():
            setattr(items[i], k, v)
        return items

    M = mavutil.mavlink
    cases = {
        "unknown command": (changed(1, command=M.MAV_CMD_NAV_WAYPOINT), M.MAV_MISSION_UNSUPPORTED),
        "NaN target": (changed(1, param4=math.nan), M.MAV_MISSION_INVALID_PARAM4),
        "NaN duration": (changed(2, z=math.nan), M.MAV_MISSION_INVALID_PARAM7),
        "overlapping doublets": (changed(0, z=5.0), M.MAV_MISSION_INVALID_PARAM3),
    }
    for name, (items, code) in cases.items():
        ack = upload(conn, items)
        assert ack is not None and ack.type == code, f"{name}: {ack}"
        assert same_items(download(conn), good), f"{name}: previous mission kept"

    ack = upload(conn, good, count=65)
    assert ack is not None and ack.type == M.MAV_MISSION_NO_SPACE, ack
    assert same_items(download(conn), good)

    # an upload that stops half-way: the item is asked for again, then the
    # upload is cancelled; the mission stays the previous one throughout
    assert upload(conn, good, stop_after=1) is None
    again = maneuver.recv(conn, "MISSION_REQUEST_INT", timeout=5.0)
    assert again is not None and again.seq == 1, again
    assert same_items(download(conn), good)
    ack = maneuver.recv(conn, "MISSION_ACK", timeout=15.0)
    assert ack is not None and ack.type == M.MAV_MISSION_OPERATION_CANCELLED, ack
    assert same_items(download(conn), good)


def test_fence_and_rally_are_empty(sitl_speedup):
    _, conn = sitl_speedup
    assert conn.wait_heartbeat(timeout=WAIT_S) is not None
    M = mavutil.mavlink
    for t in (M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
        conn.mav.mission_request_list_send(1, 1, t)
        c = maneuver.recv(conn, "MISSION_COUNT", cond=lambda m: m.mission_type == t)
        assert c is not None and c.count == 0, c
        conn.mav.mission_count_send(1, 1, 1, t)
        ack = maneuver.recv(conn, "MISSION_ACK", cond=lambda m: m.mission_type == t)
        assert ack is not None and ack.type == M.MAV_MISSION_UNSUPPORTED, ack


def test_import_lists_the_segments_and_refuses_a_bad_file(tmp_path):
    path = export(MANEUVERS / "roll-doublet.toml", tmp_path / "rd.waypoints")
    ok = subprocess.run([conftest.backstep_bin(), "mission", "import", str(path)],
                        capture_output=True, text=True, timeout=30)
    assert ok.returncode == 0, ok.stderr
    assert "doublet" in ok.stdout and "3 segments" in ok.stdout, ok.stdout
    bad = tmp_path / "bad.waypoints"
    bad.write_text(path.read_text().replace("\t5.5\t", "\t2.5\t"))
    refused = subprocess.run([conftest.backstep_bin(), "mission", "import", str(bad)],
                             capture_output=True, text=True, timeout=30)
    assert refused.returncode != 0
    assert "INVALID_PARAM3" in refused.stderr, refused.stderr
