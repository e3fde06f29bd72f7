//! Generates the Rust bindings of the project MAVLink dialect
//! (`src/link/backstep.xml`) into `$OUT_DIR/backstep_dialect.rs`.
//!
//! Only the project's own messages are generated here; the standard ones come
//! from the `mavlink` crate's built-in ardupilotmega dialect (DESIGN.md §4).
//! mavlink-bindgen writes a file meant to be a module root (it opens with inner
//! `#![...]` attributes); `include!` cannot take those, so they are stripped and
//! `src/link/dialect.rs` puts the equivalent `allow`s on the module instead.

use std::path::{Path, PathBuf};
use std::process::exit;

fn main() {
    let xml = PathBuf::from("src/link/backstep.xml");
    println!("cargo:rerun-if-changed={}", xml.display());
    println!("cargo:rerun-if-changed=build.rs");
    // The generated code carries optional derives behind these features,
    // which this package does not have.
    println!("cargo::rustc-check-cfg=cfg(feature, values(\"serde\", \"arbitrary\", \"ts-rs\"))");
    let Some(out_dir) = std::env::var_os("OUT_DIR").map(PathBuf::from) else {
        fail("OUT_DIR is not set")
    };
    let generated =
        mavlink_bindgen::generate(mavlink_bindgen::XmlDefinitions::Files(vec![&xml]), &out_dir)
            .unwrap_or_else(|e| fail(&format!("cannot generate from {}: {e}", xml.display())));
    let Some(binding) = generated.bindings.first() else {
        fail("mavlink-bindgen produced no binding")
    };
    let text = std::fs::read_to_string(&binding.rust_module).unwrap_or_else(|e| {
        fail(&format!(
            "cannot read {}: {e}",
            binding.rust_module.display()
        ))
    });
    let body = strip_inner_attributes(&text);
    let dest = out_dir.join("backstep_dialect.rs");
    write(&dest, body);
}

/// Removes the leading `# ! [ ... ]` / `#![ ... ]` attributes.
fn strip_inner_attributes(text: &str) -> &str {
    let mut rest = text.trim_start();
    loop {
        let after_hash = match rest.strip_prefix('#') {
            Some(r) => r.trim_start(),
            None => return rest,
        };
        let Some(after_bang) = after_hash.strip_prefix('!') else {
            return rest;
        };
        let after_bang = after_bang.trim_start();
        if !after_bang.starts_with('[') {
            return rest;
        }
        let Some(end) = matching_bracket(after_bang) else {
            return rest;
        };
        rest = after_bang[end + 1..].trim_start();
    }
}

/// Index of the `]` closing the `[` at `s[0]`, skipping string literals.
fn matching_bracket(s: &str) -> Option<usize> {
    let mut depth = 0usize;
    let mut in_string = false;
    let mut escaped = false;
    for (i, c) in s.char_indices() {
        if in_string {
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
            continue;
        }
        match c {
            '"' => in_string = true,
            '[' => depth += 1,
            ']' => {
                depth = depth.checked_sub(1)?;
                if depth == 0 {
                    return Some(i);
                }
            }
            _ => {}
        }
    }
    None
}

fn write(path: &Path, text: &str) {
    if let Err(e) = std::fs::write(path, text) {
        fail(&format!("cannot write {}: {e}", path.display()));
    }
}

fn fail(message: &str) -> ! {
    eprintln!("build.rs: {message}");
    exit(1)
}
