"""Helpers for the JSBSim bridge tests: start a HIL plant (the bridge or
`backstep plant`) on a free port, and drive it from Python as an autopilot
would (the autopilot's end of the HIL link, plant_link.rs TcpPlantClient).
Every wait is time-limited; every process started is killed by its owner."""

import math
import os
import re
import socket
import subprocess
import sys
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

import conftest

BRIDGE_DIR = conftest.ROOT / "sitl" / "jsbsim"
START_TIMEOUT_S = 30.0
FRAME_TIMEOUT_S = 5.0
SPEED_RE = re.compile(r"([0-9.]+) s simulated in ([0-9.]+) s wall \(([0-9.]+)x real time\)")


class Plant:
    def __init__(self, proc, port, trim):
        self.proc, self.port, self.trim = proc, port, trim

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)

    def finish(self, timeout=30):
        """(stdout rest, stderr, return code) once the process ends by itself."""
        out, err = self.proc.communicate(timeout=timeout)
        return out, err, self.proc.returncode


def _read_startup(proc, want_trim):
    """Waits (time-limited) for the LISTENING line; returns (port, trim dict)."""
    deadline = time.time() + START_TIMEOUT_S
    trim = None
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if line.startswith("TRIM "):
            trim = dict(f.split("=", 1) for f in line.split()[1:])
        if line.startswith("LISTENING"):
            if want_trim and trim is None:
                break
            return int(line.strip().rsplit(":", 1)[1]), trim
    proc.kill()
    _, err = proc.communicate(timeout=10)
    raise RuntimeError(f"the plant did not print its LISTENING line; stderr:\n{err}")


def bridge_command(*args):
    return [sys.executable, "-m", "backstep_jsbsim", "--listen", "127.0.0.1:0", *args]


def bridge_env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(BRIDGE_DIR) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def start_bridge(*args):
    proc = subprocess.Popen(bridge_command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=bridge_env())
    port, trim = _read_startup(proc, want_trim=True)
    trim = {k: (float(v) if re.fullmatch(r"[-+0-9.eE]+", v) else v) for k, v in trim.items()}
    return Plant(proc, port, trim)


def start_builtin_plant(tmp_path, *args):
    cmd = [conftest.backstep_bin(), "plant", "--listen", "127.0.0.1:0",
           "--params", str(tmp_path / "plant.parm"), *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    port, _ = _read_startup(proc, want_trim=False)
    return Plant(proc, port, None)


def start_autopilot(tmp_path, plant_port, gcs_port, airframe=None):
    cmd = [conftest.backstep_bin(), "autopilot", "--plant", f"127.0.0.1:{plant_port}",
           "--params", str(tmp_path / "autopilot.parm"),
           "--udp-bind", "127.0.0.1:0", "--udp-out", f"127.0.0.1:{gcs_port}",
           "--tcp-port", "0", "--tcp-host", "127.0.0.1"]
    if airframe is not None:
        cmd += ["--airframe", str(airframe)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def speed_of(text):
    """(simulated s, wall s, x real time) from a plant's summary line."""
    m = SPEED_RE.search(text)
    if m is None:
        raise AssertionError(f"no speed summary in:\n{text}")
    return tuple(float(g) for g in m.groups())


class Frame:
    """One decoded sensor frame (SI units), as the autopilot reads it."""

    def __init__(self, state, vanes):
        self.time_usec = state.time_usec
        self.time_s = state.time_usec * 1e-6
        self.alpha_rad = math.radians(vanes.AOA)
        self.beta_rad = math.radians(vanes.SSA)
        self.p, self.q, self.r = state.rollspeed, state.pitchspeed, state.yawspeed
        self.airspeed_mps = state.true_airspeed / 100.0
        self.ind_airspeed_mps = state.ind_airspeed / 100.0
        self.altitude_m = state.alt / 1000.0
        self.accel_mg = (state.xacc, state.yacc, state.zacc)
        self.quaternion = tuple(state.attitude_quaternion)
        self.vanes_time_usec = vanes.time_usec


class HilClient:
    """The autopilot's end of the HIL link, in lockstep."""

    def __init__(self, port, timeout_s=FRAME_TIMEOUT_S):
        deadline = time.time() + timeout_s
        while True:
            try:
                self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
                break
            except OSError:
                if time.time() > deadline:
                    raise
                time.sleep(0.05)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True
        self.timeout_s = timeout_s
        self.pending = []
        self.state = None

    def close(self):
        self.sock.close()

    def frame(self):
        """The next sensor frame (HIL_STATE_QUATERNION then AOA_SSA)."""
        deadline = time.time() + self.timeout_s
        while True:
            while self.pending:
                m = self.pending.pop(0)
                kind = m.get_type()
                if kind == "HIL_STATE_QUATERNION":
                    self.state = m
                elif kind == "AOA_SSA" and self.state is not None:
                    f = Frame(self.state, m)
                    self.state = None
                    return f
            left = deadline - time.time()
            if left <= 0:
                raise TimeoutError("no sensor frame in time")
            self.sock.settimeout(left)
            data = self.sock.recv(65536)
            if not data:
                raise EOFError("the plant closed the link")
            self.pending.extend(self.mav.parse_buffer(data) or [])

    def answer(self, frame, elevator=0.0, aileron=0.0, rudder=0.0, throttle=0.0):
        controls = [0.0] * 16
        controls[0], controls[1], controls[2], controls[3] = aileron, elevator, rudder, throttle
        msg = self.mav.hil_actuator_controls_encode(
            frame.time_usec, controls, 0, mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
        self.sock.sendall(msg.pack(self.mav))

    def fly(self, seconds, commands):
        """Answers every frame for `seconds` of simulated time with
        commands(t_s) -> dict; returns the frames seen."""
        frames = []
        while True:
            f = self.frame()
            frames.append(f)
            if f.time_s >= seconds:
                return frames
            self.answer(f, **commands(f.time_s))
