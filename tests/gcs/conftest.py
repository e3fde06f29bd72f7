"""Fixtures: a `backstep sitl` process on free ports, and pymavlink connected
to it. Every wait is time-limited and every process is killed at the end."""

import os
import pathlib
import subprocess
import sys
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
DIALECT_XML = ROOT / "src" / "link" / "backstep.xml"


def backstep_bin():
    env = os.environ.get("BACKSTEP_BIN")
    if env:
        return env
    return str(ROOT / "target" / "release" / "backstep")


def generated_dialect(tmp_dir):
    """pymavlink bindings for ardupilotmega.xml + the project XML (mavgen
    refuses duplicate message ids, so generating proves there are none)."""
    from pymavlink.generator import mavgen

    apm_xml = pathlib.Path(mavutil.__file__).parent / "dialects" / "v20" / "ardupilotmega.xml"
    out = pathlib.Path(tmp_dir) / "backstep_all"
    opts = mavgen.Opts(str(out), wire_protocol="2.0", language="Python3", validate=True)
    ok = mavgen.mavgen(opts, [str(apm_xml), str(DIALECT_XML)])
    assert ok, "mavgen failed (duplicate id or invalid XML)"
    import importlib.util

    spec = importlib.util.spec_from_file_location("backstep_all", str(out) + ".py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def dialect(tmp_path_factory):
    mod = generated_dialect(tmp_path_factory.mktemp("dialect"))
    # mavutil builds its MAVLink objects from this module.
    mavutil.mavlink = mod
    mavutil.current_dialect = "backstep_all"
    return mod


class Sitl:
    def __init__(self, proc, udp_port, tcp_port, parm):
        self.proc = proc
        self.udp_port = udp_port
        self.tcp_port = tcp_port
        self.parm = parm


def start_sitl(tmp_path, gcs_port, extra=()):
    parm = tmp_path / "gcs.parm"
    cmd = [
        backstep_bin(), "sitl",
        "--params", str(parm),
        "--udp-bind", "127.0.0.1:0",
        "--udp-out", f"127.0.0.1:{gcs_port}",
        "--tcp-port", "0", "--tcp-host", "127.0.0.1",
        *extra,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=sys.stderr, text=True)
    deadline = time.time() + 30
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if line.startswith("LISTENING"):
            fields = dict(f.split("=", 1) for f in line.split()[1:])
            return Sitl(
                proc,
                int(fields["udp"].rsplit(":", 1)[1]),
                int(fields["tcp"].rsplit(":", 1)[1]),
                parm,
            )
    proc.kill()
    raise RuntimeError("backstep sitl did not print its LISTENING line")


def free_udp_port():
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def sitl_speedup(tmp_path, dialect):
    """A sitl at 4x real time: fast, yet a script's wall-clock setpoint
    stream stays well inside FS_SP_TIMEOUT of simulated time."""
    port = free_udp_port()
    s = start_sitl(tmp_path, port, ["--speedup", "4"])
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        yield s, conn
    finally:
        conn.close()
        s.proc.kill()
        s.proc.wait(timeout=10)
