"""MAVLink 2 signing against pymavlink's own signing: `backstep sitl
--signing-key FILE` takes what a ground station with the key signs and
refuses unsigned, wrongly signed and replayed frames; every frame it sends
carries a signature that checks with the key (checked here with hashlib,
independently of both implementations); its timestamp never goes back,
across a kill -9 too; SETUP_SIGNING from this machine turns signing on."""

import hashlib
import struct
import time

import pytest
from pymavlink import mavutil

import conftest
from maneuver import recv

WAIT_S = 10.0
KEY = hashlib.sha256(b"backstep signing test key").digest()
OTHER_KEY = hashlib.sha256(b"not the vehicle's key").digest()
IFLAG_SIGNED = 0x01
REAL32 = 9


def collect(conn, seconds, types=None):
    """Every message of `types` (any when None) within `seconds`."""
    out = []
    deadline = time.time() + seconds
    while time.time() < deadline:
        m = conn.recv_match(type=types, blocking=True, timeout=0.1)
        if m is not None:
            out.append(m)
    return out


def signature_ok(msgbuf, key):
    """The MAVLink 2 signature rule, computed here: the last 6 bytes are the
    first 48 bits of SHA-256(key + the frame up to them)."""
    return hashlib.sha256(key + bytes(msgbuf[:-6])).digest()[:6] == bytes(msgbuf[-6:])


def timestamp_of(msgbuf):
    """The 48-bit signing timestamp of a signed frame."""
    lo, hi = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
    return lo + (hi << 32)


def write_key(path, key):
    path.write_text(key.hex() + "\n")
    return path


def param_value(conn, name):
    conn.param_fetch_one(name)
    pv = recv(conn, "PARAM_VALUE", cond=lambda m: m.param_id == name)
    assert pv is not None, f"no PARAM_VALUE for {name}"
    return pv.param_value


def parm_file_value(path, name):
    """`name`'s value in a .parm file (None: no file or no such line)."""
    if not path.exists():
        return None
    for line in path.read_text().splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0] == name:
            return float(parts[1])
    return None


def statustexts(conn, seconds, needle):
    return [m.text for m in collect(conn, seconds, "STATUSTEXT") if needle in m.text]


class Vehicle:
    """A signing sitl and the ground station with the key (the `--udp-out`
    peer), both stopped at the end."""

    def __init__(self, tmp_path, extra=()):
        self.port = conftest.free_udp_port()
        self.sitl = conftest.start_sitl(tmp_path, self.port, ["--speedup", "4", *extra])
        self.gcs = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{self.port}", source_system=255, source_component=190
        )
        self.others = []

    def peer(self, system, key=None):
        """Another ground station, sending to the vehicle's UDP port."""
        c = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{self.sitl.udp_port}", source_system=system, source_component=190
        )
        if key is not None:
            c.setup_signing(key, sign_outgoing=True)
        self.others.append(c)
        return c

    def close(self):
        for c in [self.gcs, *self.others]:
            c.close()
        self.sitl.proc.kill()
        self.sitl.proc.wait(timeout=10)


@pytest.fixture
def signed(tmp_path, dialect):
    v = Vehicle(tmp_path, ["--signing-key", str(write_key(tmp_path / "key", KEY))])
    v.gcs.setup_signing(KEY, sign_outgoing=True)
    try:
        assert v.gcs.wait_heartbeat(timeout=WAIT_S) is not None, "no HEARTBEAT"
        yield v
    finally:
        v.close()


def test_a_signed_client_is_obeyed_and_telemetry_is_signed(signed):
    v = signed
    old = param_value(v.gcs, "ALPHA_MAX")
    v.gcs.mav.param_set_send(1, 1, b"ALPHA_MAX", old + 1.0, REAL32)
    pv = recv(v.gcs, "PARAM_VALUE", cond=lambda m: m.param_id == "ALPHA_MAX" and m.param_value == old + 1.0)
    assert pv is not None, "a signed PARAM_SET was not applied"
    assert parm_file_value(v.sitl.parm, "ALPHA_MAX") == old + 1.0, "not saved"

    frames = collect(v.gcs, 1.0)
    kinds = {m.get_type() for m in frames}
    assert {"HEARTBEAT", "ATTITUDE"} <= kinds, kinds
    stamps = []
    for m in frames:
        buf = m.get_msgbuf()
        assert buf[0] == 0xFD and buf[2] & IFLAG_SIGNED, f"unsigned {m.get_type()}"
        assert signature_ok(buf, KEY), f"bad signature on {m.get_type()}"
        stamps.append(timestamp_of(buf))
    assert all(b > a for a, b in zip(stamps, stamps[1:])), "timestamps not increasing"
    assert v.gcs.mav.signing.badsig_count == 0


def test_unsigned_and_wrongly_signed_sets_are_refused_once_per_episode(signed):
    v = signed
    old = param_value(v.gcs, "ALPHA_MAX")
    unsigned = v.peer(254)
    wrong = v.peer(253, key=OTHER_KEY)
    # an unsigned HEARTBEAT is taken (the vehicle answers the peer)
    unsigned.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    assert recv(unsigned, "HEARTBEAT", cond=lambda m: m.get_srcSystem() == 1) is not None

    for _ in range(20):
        unsigned.mav.param_set_send(1, 1, b"ALPHA_MAX", old + 2.0, REAL32)
        unsigned.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
        time.sleep(0.02)
    texts = statustexts(v.gcs, 1.5, "refused unsigned")
    assert len(texts) == 1, f"one STATUSTEXT per episode, got {texts}"
    assert recv(unsigned, "COMMAND_ACK", timeout=0.5) is None, "an unsigned command was answered"

    for _ in range(20):
        wrong.mav.param_set_send(1, 1, b"ALPHA_MAX", old + 3.0, REAL32)
        time.sleep(0.02)
    texts = statustexts(v.gcs, 1.5, "refused wrong signature")
    assert len(texts) == 1, f"one STATUSTEXT per episode, got {texts}"
    assert param_value(v.gcs, "ALPHA_MAX") == old, "a refused set was applied"
    assert parm_file_value(v.sitl.parm, "ALPHA_MAX") in (None, old), "a refused set was saved"


def test_a_replayed_signed_frame_is_refused(signed):
    v = signed
    old = param_value(v.gcs, "ALPHA_MAX")
    # a signed PARAM_SET, captured as an eavesdropper would
    captured = v.gcs.mav.param_set_encode(1, 1, b"ALPHA_MAX", old + 1.0, REAL32).pack(v.gcs.mav)
    v.gcs.write(captured)
    assert recv(v.gcs, "PARAM_VALUE", cond=lambda m: m.param_id == "ALPHA_MAX" and m.param_value == old + 1.0)
    v.gcs.mav.param_set_send(1, 1, b"ALPHA_MAX", old + 2.0, REAL32)
    assert recv(v.gcs, "PARAM_VALUE", cond=lambda m: m.param_id == "ALPHA_MAX" and m.param_value == old + 2.0)
    v.gcs.write(captured)  # replayed
    assert statustexts(v.gcs, 1.5, "refused replayed"), "no refusal of the replay"
    assert param_value(v.gcs, "ALPHA_MAX") == old + 2.0, "the replay was applied"


def test_setup_signing_from_this_machine_turns_signing_on(tmp_path, dialect):
    key_file = tmp_path / "key"
    write_key(key_file, bytes(32))  # zeros: signing off, the key set later is saved here
    v = Vehicle(tmp_path, ["--signing-key", str(key_file)])
    try:
        assert v.gcs.wait_heartbeat(timeout=WAIT_S) is not None
        old = param_value(v.gcs, "ALPHA_MAX")  # unsigned works while signing is off
        v.gcs.mav.setup_signing_send(1, 1, KEY, 0)
        assert statustexts(v.gcs, 2.0, "signing key set"), "SETUP_SIGNING not taken"
        assert key_file.read_text().strip() == KEY.hex()
        v.gcs.mav.param_set_send(1, 1, b"ALPHA_MAX", old + 1.0, REAL32)
        assert statustexts(v.gcs, 1.5, "refused unsigned"), "unsigned set after SETUP_SIGNING"
        v.gcs.setup_signing(KEY, sign_outgoing=True)
        v.gcs.mav.param_set_send(1, 1, b"ALPHA_MAX", old + 1.0, REAL32)
        assert recv(v.gcs, "PARAM_VALUE", cond=lambda m: m.param_id == "ALPHA_MAX" and m.param_value == old + 1.0)
    finally:
        v.close()


def test_the_timestamp_never_goes_back_across_a_kill(tmp_path, dialect):
    key_file = write_key(tmp_path / "key", KEY)
    ts_file = tmp_path / "gcs.signing-timestamp"
    # a timestamp an hour ahead of the clock, as if the clock had been set back
    now = int((time.time() - 1420070400) * 100_000)
    ahead = now + 3600 * 100_000
    ts_file.write_text(f"{ahead}\n")
    last = None
    for run in range(2):
        v = Vehicle(tmp_path, ["--signing-key", str(key_file)])
        v.gcs.setup_signing(KEY, sign_outgoing=True)
        try:
            frames = collect(v.gcs, 1.0)
            assert frames, f"run {run}: no telemetry"
            stamps = [timestamp_of(m.get_msgbuf()) for m in frames]
            floor = ahead if last is None else last
            assert min(stamps) > floor, f"run {run}: timestamp went back ({min(stamps)} <= {floor})"
            last = max(stamps)
            assert int(ts_file.read_text()) >= last, "the persisted bound is behind a used timestamp"
        finally:
            v.close()  # kill -9
