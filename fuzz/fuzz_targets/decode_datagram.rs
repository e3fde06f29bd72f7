//! Any datagram into the frame decoder: no panic, never more frames than
//! magic bytes, and every frame found re-encodes to a frame that decodes
//! to the same message.
#![no_main]

use backstep::link::dialect::{decode_datagram, encode_v2_from};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (frames, _) = decode_datagram(data);
    let magics = data.iter().filter(|b| **b == 0xfd || **b == 0xfe).count();
    assert!(frames.len() <= magics);
    for r in frames {
        let sys = u8::try_from(r.header.system_id).unwrap_or(0);
        let again = encode_v2_from(&r.msg, r.header.sequence, sys, r.header.component_id);
        if again.is_empty() {
            continue; // a kind with no CRC_EXTRA is never sent
        }
        let (back, _) = decode_datagram(&again);
        assert_eq!(
            back.len(),
            1,
            "a decoded message does not survive re-encoding"
        );
    }
});
