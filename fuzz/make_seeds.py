"""Writes the seed corpora in fuzz/seeds/ (committed): frames built by
pymavlink, an implementation independent of the vehicle's, so that the
first inputs libFuzzer mutates are messages the handlers take.

    .venv/bin/python fuzz/make_seeds.py

decode_datagram: whole datagrams (one frame, several, a frame behind junk
or a false start byte, a MAVLink 1 frame, a signed frame). router and
param_server: [kind][length][payload]... sequences (fuzz_targets/common.rs;
the kind an index into its IDS list), payloads as pymavlink packs them.
"""

import os
import struct

from pymavlink.dialects.v20 import ardupilotmega as m

HERE = os.path.dirname(os.path.abspath(__file__))

# fuzz_targets/common.rs IDS, in order
KINDS = [
    "PARAM_SET", "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "COMMAND_LONG",
    "COMMAND_INT", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM",
    "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST",
    "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_ACK",
    "FILE_TRANSFER_PROTOCOL", "SETUP_SIGNING", "SET_MODE", "MANUAL_CONTROL",
    "HEARTBEAT", "BACKSTEP_SETPOINT",
]
SEGMENT = 42900  # BACKSTEP_CMD_SEGMENT (docs/missions.md)
KEY = bytes(range(32))


def mav():
    return m.MAVLink(None, srcSystem=255, srcComponent=190)


def frame(msg, seq=0, signed=False):
    link = mav()
    link.seq = seq
    if signed:
        link.signing.secret_key = KEY
        link.signing.link_id = 7
        link.signing.timestamp = 0x0123456789AB
        link.signing.sign_outgoing = True
    return msg.pack(link)


def payload(msg):
    """The MAVLink 2 payload (trailing zeros cut, as on the wire)."""
    b = frame(msg)
    return b[10 : 10 + b[1]]


def ftp(opcode, session=0, size=0, offset=0, data=b"", seq=0):
    head = struct.pack("<HBBBBBBI", seq, session, opcode, size, 0, 0, 0, offset)
    return m.MAVLink_file_transfer_protocol_message(
        0, 1, 1, list((head + data).ljust(251, b"\0"))
    )


def setpoint(alpha, beta, ps, target=1, mask=0):
    # BACKSTEP_SETPOINT (src/link/backstep.xml), wire order: 4-byte fields
    # first, then the bytes
    return struct.pack("<IfffBBB", 1234, alpha, beta, ps, target, 1, mask)


def command(cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    return m.MAVLink_command_long_message(1, 1, cmd, 0, *p)


def item(seq, signal, shape, start, target, by, duration):
    return m.MAVLink_mission_item_int_message(
        1, 1, seq, 2, SEGMENT, 0, 1, signal, shape, start, target,
        int(by), 0, duration, 0,
    )


def seq_input(*steps):
    """A router/param_server input: (kind, payload bytes) steps."""
    out = b""
    for kind, body in steps:
        if not isinstance(body, bytes):
            body = payload(body)
        out += bytes([KINDS.index(kind), len(body)]) + body
    return out


def write(target, name, data):
    d = os.path.join(HERE, "seeds", target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def main():
    ps = m.MAVLink_param_set_message(1, 1, b"ALPHA_MAX", 12.5, 9)
    hb = m.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    lst = m.MAVLink_param_request_list_message(1, 1)
    read = m.MAVLink_param_request_read_message(1, 1, b"LOOP_HZ", -1)
    count = m.MAVLink_mission_count_message(1, 1, 2, 0)
    setup = m.MAVLink_setup_signing_message(1, 1, list(KEY), 0)
    interval = command(511, 30, 50000)  # ATTITUDE every 50 ms
    storage = command(245, 1)  # PREFLIGHT_STORAGE: load
    open_ro = ftp(4, size=len(b"@COMP/general.json"), data=b"@COMP/general.json")

    # decode_datagram: datagrams
    for i, msg in enumerate([hb, ps, lst, read, count, setup, interval, open_ro]):
        write("decode_datagram", f"frame-{i}", frame(msg, seq=i))
    write("decode_datagram", "signed", frame(ps, seq=42, signed=True))
    write("decode_datagram", "three", frame(hb) + frame(ps, 1) + frame(lst, 2))
    write("decode_datagram", "junk-then-frame", b"\x00\x13junk" + frame(ps))
    # a false start byte claiming 255 bytes, then a whole frame
    write("decode_datagram", "false-start", b"\xfd\xff\x00" + frame(ps))
    v1 = m.MAVLink(None, srcSystem=255, srcComponent=190)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    write("decode_datagram", "v1-heartbeat", bytes(hb.pack(v1, force_mavlink1=True)))

    # param_server and router: sequences
    sets = seq_input(
        ("PARAM_SET", ps),
        ("PARAM_SET", m.MAVLink_param_set_message(1, 1, b"LOOP_HZ", 400.0, 9)),
        ("PARAM_SET", m.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1.0, 9)),
        ("PARAM_SET", m.MAVLink_param_set_message(1, 1, b"ALPHA_MAX", 1e9, 9)),
        ("PARAM_SET", m.MAVLink_param_set_message(1, 1, b"ALPHA_MAX", 12.0, 6)),
        ("PARAM_REQUEST_READ", read),
        ("PARAM_REQUEST_LIST", lst),
    )
    write("param_server", "sets", sets)
    write("router", "sets", sets)
    write("router", "set-during-list", seq_input(
        ("PARAM_REQUEST_LIST", lst), ("PARAM_SET", ps), ("PARAM_REQUEST_READ", read),
    ))
    write("router", "mission-upload", seq_input(
        ("MISSION_COUNT", count),
        ("MISSION_ITEM_INT", item(0, 0, 0, 0.0, 4.0, 0, 0.0)),
        ("COMMAND_LONG", command(400, 1)),  # arm during the upload
        ("MISSION_ITEM_INT", item(1, 2, 3, 1.0, 20.0, 0, 2.0)),
        ("MISSION_REQUEST_LIST", m.MAVLink_mission_request_list_message(1, 1, 0)),
        ("MISSION_REQUEST_INT", m.MAVLink_mission_request_int_message(1, 1, 0, 0)),
        ("MISSION_ACK", m.MAVLink_mission_ack_message(1, 1, 0, 0)),
        ("MISSION_SET_CURRENT", m.MAVLink_mission_set_current_message(1, 1, 1)),
        ("COMMAND_LONG", command(300)),  # MISSION_START
        ("MISSION_CLEAR_ALL", m.MAVLink_mission_clear_all_message(1, 1, 0)),
    ))
    write("router", "ftp", seq_input(
        ("FILE_TRANSFER_PROTOCOL", open_ro),
        ("FILE_TRANSFER_PROTOCOL", ftp(5, size=239, offset=0, seq=1)),
        ("FILE_TRANSFER_PROTOCOL", ftp(15, size=239, offset=100, seq=2)),
        ("FILE_TRANSFER_PROTOCOL", ftp(1, seq=3)),
        ("FILE_TRANSFER_PROTOCOL", ftp(2, seq=4)),
    ))
    write("router", "commands", seq_input(
        ("HEARTBEAT", hb),
        ("COMMAND_LONG", interval),
        ("COMMAND_LONG", command(510, 30)),  # GET_MESSAGE_INTERVAL
        ("COMMAND_LONG", command(512, 148)),  # REQUEST_MESSAGE AUTOPILOT_VERSION
        ("COMMAND_LONG", storage),
        ("PARAM_SET", ps),
        ("COMMAND_LONG", command(176, 1, 3)),  # DO_SET_MODE
        ("SET_MODE", m.MAVLink_set_mode_message(1, 1, 3)),
        ("COMMAND_INT", m.MAVLink_command_int_message(1, 1, 0, 176, 0, 0, 1, 3, 0, 0, 0, 0, 0)),
        ("MANUAL_CONTROL", m.MAVLink_manual_control_message(1, 100, -100, 500, 0, 0)),
        ("BACKSTEP_SETPOINT", setpoint(0.05, 0.0, 0.1)),
        ("SETUP_SIGNING", setup),
    ))


if __name__ == "__main__":
    main()
