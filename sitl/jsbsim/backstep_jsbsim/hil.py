"""The project's HIL contract (DESIGN.md §4 "Plant link", src/link/hil.rs and
src/link/plant_link.rs), plant side, in Python: per frame the plant sends
HIL_STATE_QUATERNION then AOA_SSA and waits for the HIL_ACTUATOR_CONTROLS
stamped with the frame's time_usec.

Field units and scaling, as the built-in plant encodes them:
- time_usec: simulated time, µs (rounded); AOA_SSA carries the same stamp;
- attitude_quaternion [w, x, y, z], body to NED; roll/pitch/yawspeed: body
  rates p, q, r (rad/s);
- lat, lon: degE7; alt: mm above sea level;
- vx, vy, vz: NED velocity, cm/s;
- ind_airspeed and true_airspeed: both the TRUE airspeed, cm/s (the built-in
  plant puts TAS in both fields);
- xacc, yacc, zacc: specific force in body axes, mG (level flight: z ≈ −1000);
- AOA, SSA: vane α and β in degrees.
Integer fields saturate, as Rust's float-to-int casts do (NaN to 0).

HIL_ACTUATOR_CONTROLS.controls: 0 aileron, 1 elevator, 2 rudder (−1..1),
3 throttle (0..1), 4..6 u = ω̇_s (rad/s², for the ideal airframe only; a
JSBSim aircraft ignores them). Non-finite values become neutral and are
flagged; values are clamped to their ranges.
"""

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

SYSTEM_ID = 1
# the plant's component id on the HIL link (plant_link.rs PLANT_COMPONENT_ID)
PLANT_COMPONENT_ID = 200

AILERON, ELEVATOR, RUDDER, THROTTLE = 0, 1, 2, 3
LOCKSTEP_FLAG = mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
G0_MPS2 = 9.80665

# Home of the flat-earth frame the built-in plant reports (hil.rs HOME_*):
# the bridge starts its aircraft there so both plants report the same place.
HOME_LAT_DEG = 58.4023
HOME_LON_DEG = 15.5257


def _sat(v, lo, hi):
    """Round half away from zero and saturate (NaN -> 0), as `v.round() as iN`."""
    if v != v:
        return 0
    if v >= hi:
        return hi
    if v <= lo:
        return lo
    return int(math.floor(v + 0.5)) if v >= 0 else -int(math.floor(-v + 0.5))


def usec(time_s):
    """A frame's time_usec (0 before the start or for a non-finite time)."""
    if not math.isfinite(time_s) or time_s <= 0.0:
        return 0
    return int(math.floor(time_s * 1e6 + 0.5))


def quaternion_from_euler(roll, pitch, yaw):
    """Body-to-NED quaternion [w, x, y, z] of ZYX Euler angles."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
    # q and −q are the same attitude; JSBSim's heading runs 0..2π, so a
    # heading just short of north would otherwise give w ≈ −1
    return q if q[0] >= 0 else [-v for v in q]


class Sample:
    """What the plant's sensors read at one instant (SI units), the
    counterpart of hil.rs PlantSample."""

    __slots__ = ("time_s", "alpha_rad", "beta_rad", "airspeed_mps", "omega_body_radps",
                 "euler_rad", "lat_deg", "lon_deg", "altitude_m", "velocity_ned_mps",
                 "specific_force_body_mps2")

    def __init__(self, **kw):
        for k in self.__slots__:
            setattr(self, k, kw[k])


class Commands:
    """A decoded HIL_ACTUATOR_CONTROLS (hil.rs decode_actuators)."""

    __slots__ = ("elevator", "aileron", "rudder", "throttle", "bad", "lockstep")

    def __init__(self, elevator=0.0, aileron=0.0, rudder=0.0, throttle=0.0, bad=False, lockstep=True):
        self.elevator, self.aileron, self.rudder, self.throttle = elevator, aileron, rudder, throttle
        self.bad, self.lockstep = bad, lockstep


def decode_actuators(msg):
    bad = False

    def get(i, lo, hi):
        nonlocal bad
        v = float(msg.controls[i])
        if not math.isfinite(v):
            bad = True
            return 0.0
        return min(hi, max(lo, v))

    return Commands(
        aileron=get(AILERON, -1.0, 1.0),
        elevator=get(ELEVATOR, -1.0, 1.0),
        rudder=get(RUDDER, -1.0, 1.0),
        throttle=get(THROTTLE, 0.0, 1.0),
        bad=bad,
        lockstep=bool(msg.flags & LOCKSTEP_FLAG),
    )


class _Sink:
    """pymavlink writes each packed message here; one send per frame."""

    def __init__(self):
        self.buf = bytearray()

    def write(self, b):
        self.buf += b


class PlantEncoder:
    """Plant-side MAVLink 2 framing: sensor frames out, answers in."""

    def __init__(self):
        self._sink = _Sink()
        self.mav = mavlink2.MAVLink(self._sink, srcSystem=SYSTEM_ID, srcComponent=PLANT_COMPONENT_ID)
        self.mav.robust_parsing = True  # garbage becomes MAVLink_bad_data, not an exception

    def sensor_frame(self, s):
        """(bytes of HIL_STATE_QUATERNION + AOA_SSA, time_usec)."""
        t_us = usec(s.time_s)
        q = quaternion_from_euler(*s.euler_rad)
        p, qr, r = s.omega_body_radps
        vn, ve, vd = s.velocity_ned_mps
        tas = _sat(s.airspeed_mps * 100.0, 0, 65535)
        mg = [_sat(a / G0_MPS2 * 1000.0, -32768, 32767) for a in s.specific_force_body_mps2]
        cms = [_sat(v * 100.0, -32768, 32767) for v in (vn, ve, vd)]
        i32 = (-(2 ** 31), 2 ** 31 - 1)
        self.mav.hil_state_quaternion_send(
            t_us, q, p, qr, r,
            _sat(s.lat_deg * 1e7, *i32), _sat(s.lon_deg * 1e7, *i32), _sat(s.altitude_m * 1000.0, *i32),
            cms[0], cms[1], cms[2], tas, tas, mg[0], mg[1], mg[2],
        )
        self.mav.aoa_ssa_send(t_us, math.degrees(s.alpha_rad), math.degrees(s.beta_rad))
        out = bytes(self._sink.buf)
        self._sink.buf.clear()
        return out, t_us

    def parse(self, data):
        """Messages in `data` (partial frames are kept for the next call)."""
        return self.mav.parse_buffer(data) or []
