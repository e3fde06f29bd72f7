//! Any bytes as `.parm` text (unknown names skipped, as at start): no
//! panic; what loads passes the table's checks; a skipped name names a
//! line of the text and cannot forge a log line; a refusal names a line
//! and changes nothing.
#![no_main]

use backstep::params::{ParamSet, UnknownNames};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let lines = text.lines().count();
    let mut set = ParamSet::defaults();
    match set.apply_parm_text_with(&text, "fuzz.parm", UnknownNames::Skip) {
        Ok(skipped) => {
            for (_, spec, v) in set.iter() {
                assert!(ParamSet::check(spec.name, v).is_ok(), "{} = {v}", spec.name);
            }
            for s in skipped {
                assert!(s.line >= 1 && s.line <= lines, "line {} of {lines}", s.line);
                assert!(!s.to_string().contains(['\n', '\r']), "{s}");
            }
        }
        Err(e) => {
            assert!(
                e.line >= 1 && e.line <= lines.max(1),
                "line {} of {lines}",
                e.line
            );
            assert_eq!(set, ParamSet::defaults(), "a refused file changes nothing");
        }
    }
});
