"""MAVProxy against `backstep sitl`: its parameter download goes through
MAVLink FTP (`@PARAM/param.pck`, no fallback to PARAM_REQUEST_LIST), and
`wp load` of a file from `backstep mission export` uploads, `wp list`
reads it back. scripts/test.sh installs MAVProxy
(tests/gcs/requirements-nodeps.txt); without it this test fails."""

import re
import subprocess
import sys
import threading
import time

import conftest
from test_maneuvers import MANEUVERS
from test_mission import export

WAIT_S = 30.0


def test_mavproxy_fetches_parameters_by_ftp_and_loads_an_exported_mission(tmp_path):
    waypoints = export(MANEUVERS / "roll-doublet.toml", tmp_path / "rd.waypoints")
    port = conftest.free_udp_port()
    sitl = conftest.start_sitl(tmp_path, port, ["--speedup", "1"])
    proxy = subprocess.Popen(
        [sys.executable, "-m", "MAVProxy.mavproxy", f"--master=udpin:127.0.0.1:{port}",
         "--source-system=255", "--state-basedir", str(tmp_path)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, cwd=tmp_path,
    )
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proxy.stdout.readline, "")), daemon=True)
    reader.start()

    def wait_for(pattern):
        deadline = time.time() + WAIT_S
        while time.time() < deadline:
            for line in list(lines):
                if re.search(pattern, line):
                    return line
            time.sleep(0.1)
        raise AssertionError(f"no {pattern!r} in MAVProxy's output:\n" + "".join(lines))

    try:
        # the download MAVProxy starts on connect
        got = wait_for(r"Received \d+ parameters")
        assert "(ftp)" in got, got
        proxy.stdin.write(f"wp load {waypoints}\n")
        proxy.stdin.flush()
        wait_for(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        proxy.stdin.write("wp list\n")
        proxy.stdin.flush()
        wait_for(r"Saved 3 waypoints")
        listed = [line for line in lines if line.startswith("42900 ")]
        assert len(listed) == 3, "".join(lines)
    finally:
        proxy.kill()
        proxy.wait(timeout=10)
        sitl.proc.kill()
        sitl.proc.wait(timeout=10)
