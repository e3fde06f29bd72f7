"""`python -m backstep_jsbsim`: a JSBSim aircraft served as the project's
HIL plant (interchangeable with `backstep plant` for `backstep autopilot`).

Exit codes: 0 a finished run (the duration reached, or the autopilot closed
the link); 1 a failure during the run (no autopilot, no answer in time, a
non-finite JSBSim state, a failed trim); 2 bad arguments (argparse's code),
an unknown aircraft or one that cannot be bypassed.
"""

import argparse
import math
import pathlib
import socket
import sys

from . import hil
from .aircraft import Aircraft, AircraftError
from .bridge import LinkClosed, LinkTimeout, accept, serve
from .plant import JsbsimPlant

DEFAULT_LOOP_HZ = 400.0
WHO = "backstep-jsbsim"


def _positive(kind=float):
    def parse(text):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
        return v
    return parse


def _ranged(lo, hi):
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(v) and lo <= v <= hi):
            raise argparse.ArgumentTypeError(f"must be within {lo} .. {hi}, got {text!r}")
        return v
    return parse


def _address(text):
    host, sep, port = text.rpartition(":")
    if not sep or not host:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    try:
        p = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port is not a number in {text!r}") from None
    if not 0 <= p <= 65535:
        raise argparse.ArgumentTypeError(f"port out of range in {text!r}")
    return host.strip("[]"), p


def loop_hz_from_parm(path):
    """LOOP_HZ from a .parm file (`NAME VALUE`, # comments, commas allowed),
    as `backstep plant --params` reads it; None when the file does not set it."""
    for n, line in enumerate(pathlib.Path(path).read_text().splitlines(), 1):
        fields = line.split("#", 1)[0].replace(",", " ").split()
        if len(fields) == 2 and fields[0] == "LOOP_HZ":
            try:
                return float(fields[1])
            except ValueError:
                raise ValueError(f"{path}:{n}: LOOP_HZ is not a number: {fields[1]!r}") from None
    return None


def parser():
    p = argparse.ArgumentParser(
        prog="python -m backstep_jsbsim",
        description="Serve a JSBSim aircraft on the backstep HIL link (TCP, lockstep): "
                    "HIL_STATE_QUATERNION + AOA_SSA out, HIL_ACTUATOR_CONTROLS in.")
    p.add_argument("--aircraft", default="f16", help="JSBSim aircraft name (default f16)")
    p.add_argument("--jsbsim-root", help="JSBSim root folder (default: the jsbsim package's)")
    p.add_argument("--keep-fcs", action="store_true",
                   help="keep the aircraft's own flight control system: the commands become its pilot "
                        "inputs (default: bypass it, commands drive the surfaces)")
    p.add_argument("--mach", type=_ranged(0.05, 3.0), default=0.5, help="initial Mach number (default 0.5)")
    p.add_argument("--altitude-m", type=_ranged(0.0, 20000.0), default=1000.0,
                   help="initial altitude above sea level, m (default 1000)")
    p.add_argument("--no-trim", action="store_true",
                   help="initialise straight and level without trimming (surfaces neutral)")
    p.add_argument("--alpha-deg", type=_ranged(-10.0, 30.0), default=0.0,
                   help="initial α with --no-trim (default 0)")
    p.add_argument("--listen", type=_address, default=("127.0.0.1", 4560),
                   help="HOST:PORT to listen on (default 127.0.0.1:4560; port 0: any free port)")
    p.add_argument("--loop-hz", type=_positive(), help="frame rate, = the autopilot's LOOP_HZ "
                   f"(default: LOOP_HZ of --params, else {DEFAULT_LOOP_HZ:g})")
    p.add_argument("--params", help="a .parm file to read LOOP_HZ from (as `backstep plant --params`)")
    p.add_argument("--substeps", type=_positive(int), default=3,
                   help="JSBSim steps per frame: JSBSim dt = 1 / (substeps x loop rate) (default 3)")
    p.add_argument("--speedup", type=_positive(), default=1.0,
                   help="run at this multiple of real time (default 1)")
    p.add_argument("--lockstep", action="store_true",
                   help="advance only as fast as the autopilot answers (no sleeping)")
    p.add_argument("--duration", type=_positive(), help="stop after this many simulated seconds")
    p.add_argument("--answer-timeout", type=_positive(), default=5.0,
                   help="longest wait for an actuator answer, s (default 5)")
    p.add_argument("--accept-timeout", type=_positive(), default=60.0,
                   help="longest wait for the autopilot to connect, s (default 60)")
    return p


def main(argv=None):
    p = parser()
    a = p.parse_args(argv)
    loop_hz = a.loop_hz
    if loop_hz is None and a.params:
        try:
            loop_hz = loop_hz_from_parm(a.params)
        except (OSError, ValueError) as e:
            p.error(f"--params: {e}")
    loop_hz = loop_hz or DEFAULT_LOOP_HZ
    if a.alpha_deg and not a.no_trim:
        p.error("--alpha-deg sets the initial α only with --no-trim (the trim finds α)")

    try:
        ac = Aircraft(a.aircraft, loop_hz * a.substeps, bypass=not a.keep_fcs, root=a.jsbsim_root)
    except AircraftError as e:
        print(f"{WHO}: {e}", file=sys.stderr)
        return 2
    try:
        return _run(a, ac, loop_hz)
    finally:
        ac.close()


def _run(a, ac, loop_hz):
    try:
        ac.initialise(a.mach, a.altitude_m, hil.HOME_LAT_DEG, hil.HOME_LON_DEG, a.alpha_deg)
        if a.no_trim:
            trim = {"elevator": 0.0, "aileron": 0.0, "rudder": 0.0, "throttle": 0.0}
            ac.command(**trim)
        else:
            trim = ac.trim()
    except AircraftError as e:
        print(f"{WHO}: {e}", file=sys.stderr)
        return 1
    if ac.bypass_report:
        r = ac.bypass_report
        for surface, entries in r["surfaces"].items():
            for prop, sign, (lo, hi) in entries:
                print(f"{WHO}: {surface} {'+' if sign > 0 else '-'}1 -> {prop} "
                      f"{math.degrees(lo):+.1f}..{math.degrees(hi):+.1f} deg", file=sys.stderr)
        print(f"{WHO}: FCS channels bypassed: {', '.join(r['removed_channels'])}; "
              f"held at 0: {', '.join(r['constants']) or 'none'}", file=sys.stderr)
    f = ac.fdm
    print(f"TRIM aircraft={a.aircraft} fcs={'kept' if a.keep_fcs else 'bypassed'} "
          f"alpha_deg={f['aero/alpha-deg']:.4f} mach={f['velocities/mach']:.4f} "
          f"elevator={trim['elevator']:.6f} aileron={trim['aileron']:.6f} "
          f"rudder={trim['rudder']:.6f} throttle={trim['throttle']:.6f}", flush=True)

    plant = JsbsimPlant(ac, loop_hz, a.substeps)
    family = socket.AF_INET6 if ":" in a.listen[0] else socket.AF_INET
    listener = socket.socket(family, socket.SOCK_STREAM)
    try:
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            listener.bind(a.listen)
        except OSError as e:
            print(f"{WHO}: cannot listen on {a.listen[0]}:{a.listen[1]}: {e}", file=sys.stderr)
            return 1
        listener.listen(1)
        host, port = listener.getsockname()[:2]
        print(f"LISTENING plant={host}:{port}", flush=True)
        conn = accept(listener, a.accept_timeout)
        speedup = None if a.lockstep else a.speedup
        try:
            s = serve(conn, plant, speedup, a.duration, a.answer_timeout)
            print(s.line(), flush=True)
        except LinkClosed as e:
            print(f"{WHO}: the autopilot closed the link; {e.summary.line(WHO)[len(WHO) + 2:]}", flush=True)
        finally:
            conn.close()
    except LinkTimeout as e:
        print(f"{WHO}: {e}", file=sys.stderr)
        return 1
    except RuntimeError as e:
        print(f"{WHO}: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{WHO}: interrupted", file=sys.stderr)
        return 130
    finally:
        listener.close()
    return 0
