"""The lockstep exchange over TCP (plant_link.rs serve_plant): accept one
autopilot, then per frame send the sensor frame, wait for its answer, apply
it and advance one frame period; paced to `speedup` × real time unless
lockstep-only."""

import select
import socket
import sys
import time

from . import hil


class LinkClosed(Exception):
    """The autopilot closed the connection (the normal end of its run)."""


class LinkTimeout(Exception):
    pass


class Pacer:
    """Simulated time t is due at start + (t − t0) / speedup; a stall of more
    than 50 ms re-bases the schedule so that no burst follows it."""

    def __init__(self, speedup):
        self.speedup = speedup
        self.origin = None

    def wait_until(self, sim_t_s):
        if self.speedup is None:
            return
        now = time.monotonic()
        if self.origin is None:
            self.origin = (now, sim_t_s)
            return
        start, t0 = self.origin
        due = start + (sim_t_s - t0) / self.speedup
        if now < due:
            time.sleep(due - now)
        elif now - due > 0.05:
            self.origin = (now, sim_t_s)


def accept(listener, timeout_s):
    listener.settimeout(timeout_s)
    try:
        conn, _ = listener.accept()
    except socket.timeout:
        raise LinkTimeout(f"no autopilot connected within {timeout_s:.1f} s") from None
    conn.settimeout(None)
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return conn


class Summary:
    def __init__(self, frames, sim_time_s, wall_time_s):
        self.frames, self.sim_time_s, self.wall_time_s = frames, sim_time_s, wall_time_s

    def speed(self):
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    def line(self, who="backstep-jsbsim"):
        return (f"{who}: {self.frames} frames, {self.sim_time_s:.2f} s simulated in "
                f"{self.wall_time_s:.2f} s wall ({self.speed():.1f}x real time)")


def serve(conn, plant, speedup, duration_s, answer_timeout_s, log=sys.stderr):
    """Runs the exchange until `duration_s` (None: until the link closes).
    Returns a Summary; raises LinkClosed (with .summary) or LinkTimeout."""
    enc = hil.PlantEncoder()
    pacer = Pacer(speedup)
    started = time.monotonic()
    warned_bad = warned_lockstep = False
    pending = []

    def summary():
        return Summary(plant.frame, plant.time_s(), time.monotonic() - started)

    while True:
        sample = plant.sample()
        if duration_s is not None and sample.time_s >= duration_s - 0.5 / plant.frame_hz:
            return summary()
        if not plant.finite(sample):
            raise RuntimeError(f"the JSBSim state is not finite at t = {sample.time_s:.3f} s")
        frame, t_us = enc.sensor_frame(sample)
        try:
            conn.sendall(frame)
        except (BrokenPipeError, ConnectionResetError):
            e = LinkClosed()
            e.summary = summary()
            raise e from None
        answer = None
        deadline = time.monotonic() + answer_timeout_s
        while answer is None:
            while pending and answer is None:
                m = pending.pop(0)
                if m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec == t_us:
                    answer = m
            if answer is not None:
                break
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([conn], [], [], left)[0]:
                raise LinkTimeout(f"no actuator answer within {answer_timeout_s:.1f} s "
                                  f"(frame at t = {sample.time_s:.4f} s)")
            try:
                data = conn.recv(65536)
            except ConnectionResetError:
                data = b""
            if not data:
                e = LinkClosed()
                e.summary = summary()
                raise e
            pending.extend(enc.parse(data))
        cmd = hil.decode_actuators(answer)
        if cmd.bad and not warned_bad:
            warned_bad = True
            print("backstep-jsbsim: non-finite actuator values replaced by neutral", file=log)
        if not cmd.lockstep and not warned_lockstep:
            warned_lockstep = True
            print("backstep-jsbsim: the answer lacks the LOCKSTEP flag (served in lockstep anyway)", file=log)
        plant.advance(cmd)
        pacer.wait_until(plant.time_s())
