//! Messages into the parameter server: a PARAM_SET is accepted exactly when
//! the table's checks pass (known name, finite, in range, REAL32), with the
//! value sent; a refusal's reason is one line; the values never change.
#![no_main]

mod common;

use backstep::link::dialect::{apm, char_array_str, Msg};
use backstep::link::param_server::{ParamAction, ParamServer, SetOutcome};
use backstep::params::ParamSet;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let server = ParamServer::new(ParamSet::defaults());
    for r in common::frames(data) {
        let Some(ParamAction::Set(outcome)) = server.handle_from(&r.msg, (255, 190)) else {
            continue;
        };
        let valid = match &r.msg {
            Msg::Std(apm::MavMessage::PARAM_SET(s)) => {
                let name = char_array_str(&s.param_id).unwrap_or_default();
                ParamSet::check(&name, s.param_value).is_ok()
                    && s.param_type == apm::MavParamType::MAV_PARAM_TYPE_REAL32
            }
            _ => false, // a raw PARAM_SET (a type byte the crate does not know)
        };
        match outcome {
            SetOutcome::Accepted { value, .. } => {
                assert!(valid, "accepted: {:?}", r.msg);
                if let Msg::Std(apm::MavMessage::PARAM_SET(s)) = &r.msg {
                    assert_eq!(value.to_bits(), s.param_value.to_bits());
                }
            }
            SetOutcome::Refused { reason, .. } => {
                assert!(!valid, "refused: {:?} ({reason})", r.msg);
                assert!(!reason.contains(['\n', '\r']), "{reason:?}");
            }
        }
    }
    assert_eq!(server.params(), &ParamSet::defaults());
});
