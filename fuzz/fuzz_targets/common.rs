//! Messages a ground station sends, built from the fuzzer's bytes so that
//! they reach the handlers: each is parsed by the link's dialect from its
//! payload bytes, framed with its CRC_EXTRA as a ground station (255/190)
//! frames it, and decoded as the link decodes a datagram. libFuzzer mutates
//! the payloads; a CRC it could not guess never stops a message.

use backstep::link::dialect::{self, apm, backstep as bs, LinkDialect, Msg, RawFrame, Received};
use mavlink::{Dialect, MavlinkVersion, MessageData};

/// The messages a ground station sends the vehicle.
#[allow(deprecated)] // MISSION_REQUEST, SET_MODE: older ground stations
const IDS: [u32; 20] = [
    apm::PARAM_SET_DATA::ID,
    apm::PARAM_REQUEST_READ_DATA::ID,
    apm::PARAM_REQUEST_LIST_DATA::ID,
    apm::COMMAND_LONG_DATA::ID,
    apm::COMMAND_INT_DATA::ID,
    apm::MISSION_COUNT_DATA::ID,
    apm::MISSION_ITEM_INT_DATA::ID,
    apm::MISSION_ITEM_DATA::ID,
    apm::MISSION_REQUEST_LIST_DATA::ID,
    apm::MISSION_REQUEST_INT_DATA::ID,
    apm::MISSION_REQUEST_DATA::ID,
    apm::MISSION_CLEAR_ALL_DATA::ID,
    apm::MISSION_SET_CURRENT_DATA::ID,
    apm::MISSION_ACK_DATA::ID,
    apm::FILE_TRANSFER_PROTOCOL_DATA::ID,
    apm::SETUP_SIGNING_DATA::ID,
    apm::SET_MODE_DATA::ID,
    apm::MANUAL_CONTROL_DATA::ID,
    apm::HEARTBEAT_DATA::ID,
    bs::BACKSTEP_SETPOINT_DATA::ID,
];

/// `data` as messages: [kind][payload length][payload] … (the kind an
/// index into the list above), each as the link receives it.
pub fn frames(data: &[u8]) -> Vec<Received> {
    let mut out = Vec::new();
    let mut rest = data;
    let mut seq = 0u8;
    while let [kind, len, tail @ ..] = rest {
        let id = IDS[usize::from(*kind) % IDS.len()];
        let (payload, next) = tail.split_at(usize::from(*len).min(tail.len()));
        rest = next;
        let msg = match LinkDialect.decode(MavlinkVersion::V2, id, payload) {
            Ok(m) => m,
            // an enum value the crate does not know: the bytes, as the link keeps them
            Err(_) => match RawFrame::padded(id, payload) {
                Some(f) => Msg::Raw(f),
                None => continue,
            },
        };
        let bytes = backstep::link::gcs::gcs_frame(&msg, seq);
        seq = seq.wrapping_add(1);
        out.extend(dialect::decode_datagram(&bytes).0);
    }
    out
}
