//! Any bytes as an airframe TOML file: no panic; a refusal names the file.
#![no_main]

use backstep_airframe::Airframe;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Err(e) = Airframe::from_toml_str(&text, "fuzz.toml") {
        assert!(e.to_string().starts_with("fuzz.toml: "), "{e}");
    }
});
