//! The virtual files the FTP server serves, all built from the parameter
//! table (`params/table.rs`) and the current values:
//!
//! - `@PARAM/param.pck`: every parameter in ArduPilot's packed format
//!   (what MAVProxy's `param fetch` and QGroundControl read instead of a
//!   PARAM_REQUEST_LIST); `@PARAM/param.pck?withdefaults=1` adds each
//!   default;
//! - `@COMP/general.json`: the component's general metadata (the file
//!   COMPONENT_METADATA names), which points at
//! - `@COMP/param.json`: the parameter metadata (type, default, range,
//!   units, descriptions) in the MAVLink component-information schema.

use serde_json::json;

use crate::params::{self, ParamSet};

pub const PARAM_PCK: &str = "@PARAM/param.pck";
pub const PARAM_PCK_WITH_DEFAULTS: &str = "@PARAM/param.pck?withdefaults=1";
pub const GENERAL_JSON: &str = "@COMP/general.json";
pub const PARAM_JSON: &str = "@COMP/param.json";

/// The URI of a served file, as COMPONENT_METADATA carries it.
pub fn mftp_uri(path: &str) -> String {
    format!("mftp://{path}")
}

/// The file at `path` with the parameters `p`; `None`: no such file.
pub fn read(path: &str, p: &ParamSet) -> Option<Vec<u8>> {
    match path {
        PARAM_PCK => Some(param_pck(p, false)),
        PARAM_PCK_WITH_DEFAULTS => Some(param_pck(p, true)),
        GENERAL_JSON => Some(general_json()),
        PARAM_JSON => Some(param_json()),
        _ => None,
    }
}

/// Packed-format magic: values only, and values with defaults.
const PCK_MAGIC: u16 = 0x671B;
const PCK_MAGIC_DEFAULTS: u16 = 0x671C;
/// The record type of a 32-bit float.
const PCK_FLOAT: u8 = 4;
/// Record flag: a default follows the value.
const PCK_HAS_DEFAULT: u8 = 1;

/// The packed parameter file: a header (magic, count, total count, u16
/// each), then one record per parameter in table order: type (low nibble)
/// and flags (high nibble), the name's length − 1 (high nibble) and how
/// many leading bytes it shares with the previous name (low nibble, at most
/// 15), the rest of the name, the value (and the default).
pub fn param_pck(p: &ParamSet, with_defaults: bool) -> Vec<u8> {
    let n = p.len() as u16;
    let magic = if with_defaults {
        PCK_MAGIC_DEFAULTS
    } else {
        PCK_MAGIC
    };
    let mut out = Vec::new();
    for v in [magic, n, n] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let mut last: &[u8] = b"";
    for (_, spec, value) in p.iter() {
        let name = spec.name.as_bytes();
        let common = name
            .iter()
            .zip(last)
            .take_while(|(a, b)| a == b)
            .count()
            .min(15)
            .min(name.len() - 1);
        let rest = &name[common..];
        let flags = if with_defaults { PCK_HAS_DEFAULT } else { 0 };
        out.push(PCK_FLOAT | (flags << 4));
        out.push((((rest.len() - 1) as u8) << 4) | common as u8);
        out.extend_from_slice(rest);
        out.extend_from_slice(&value.to_le_bytes());
        if with_defaults {
            out.extend_from_slice(&spec.default.to_le_bytes());
        }
        last = name;
    }
    out
}

/// The general metadata: who we are and where the parameter metadata is.
pub fn general_json() -> Vec<u8> {
    let param = param_json();
    let doc = json!({
        "version": 1,
        "vendorName": "backstep",
        "modelName": "observer-backstepping inner loop (alpha, beta, p_s)",
        "firmwareVersion": env!("CARGO_PKG_VERSION"),
        "metadataTypes": [{
            "type": 1, // COMP_METADATA_TYPE_PARAMETER
            "uri": mftp_uri(PARAM_JSON),
            "fileCrc": crc32(&param),
        }],
    });
    doc.to_string().into_bytes()
}

/// The parameter metadata of every row of the table.
pub fn param_json() -> Vec<u8> {
    let rows: Vec<serde_json::Value> = params::specs()
        .iter()
        .map(|s| {
            let mut row = json!({
                "name": s.name,
                "type": "Float",
                "default": s.default,
                "min": s.min,
                "max": s.max,
                "shortDesc": s.description,
                "group": s.name.split('_').next().unwrap_or(s.name),
            });
            if !s.units.is_empty() {
                row["units"] = json!(s.units);
            }
            if s.integer {
                row["decimalPlaces"] = json!(0);
                row["increment"] = json!(1);
            }
            row
        })
        .collect();
    json!({ "version": 1, "scope": "Firmware", "parameters": rows })
        .to_string()
        .into_bytes()
}

/// CRC-32 (IEEE 802.3, as zlib): the `fileCrc` of component metadata.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for b in bytes {
        crc ^= u32::from(*b);
        for _ in 0..8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !crc
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reader of the packed format written from its description (the
    /// one MAVProxy and pymavlink implement), for the round trip.
    fn unpack(data: &[u8]) -> (u16, Vec<(String, f32, Option<f32>)>) {
        let u16_at = |i: usize| u16::from_le_bytes([data[i], data[i + 1]]);
        let (magic, count) = (u16_at(0), u16_at(2));
        let mut i = 6;
        let mut last = String::new();
        let mut out = Vec::new();
        while i < data.len() {
            let (t, l) = (data[i], data[i + 1]);
            assert_eq!(t & 0x0F, PCK_FLOAT);
            let has_default = (t >> 4) & 1 == 1;
            let (len, common) = (usize::from(l >> 4) + 1, usize::from(l & 0x0F));
            let name = format!(
                "{}{}",
                &last[..common],
                std::str::from_utf8(&data[i + 2..i + 2 + len]).expect("utf-8")
            );
            i += 2 + len;
            let f = |j: usize| f32::from_le_bytes([data[j], data[j + 1], data[j + 2], data[j + 3]]);
            let value = f(i);
            i += 4;
            let default = has_default.then(|| {
                i += 4;
                f(i - 4)
            });
            out.push((name.clone(), value, default));
            last = name;
        }
        assert_eq!(usize::from(count), out.len());
        (magic, out)
    }

    #[test]
    fn the_packed_file_holds_every_parameter_by_name_with_its_value() {
        let mut p = ParamSet::defaults();
        p.set("ALPHA_MAX", 12.5).expect("in range");
        let (magic, got) = unpack(&param_pck(&p, false));
        assert_eq!(magic, PCK_MAGIC);
        let want: Vec<(String, f32, Option<f32>)> = p
            .iter()
            .map(|(_, s, v)| (s.name.to_string(), v, None))
            .collect();
        assert_eq!(got, want);
        let (magic, got) = unpack(&param_pck(&p, true));
        assert_eq!(magic, PCK_MAGIC_DEFAULTS);
        for ((name, _, default), spec) in got.iter().zip(params::specs()) {
            assert_eq!((name.as_str(), *default), (spec.name, Some(spec.default)));
        }
    }

    #[test]
    fn the_parameter_metadata_has_every_row_with_its_range_and_units() {
        let doc: serde_json::Value = serde_json::from_slice(&param_json()).expect("valid JSON");
        let rows = doc["parameters"].as_array().expect("a list");
        assert_eq!(rows.len(), params::specs().len());
        for (row, spec) in rows.iter().zip(params::specs()) {
            assert_eq!(row["name"], spec.name);
            assert_eq!(row["min"].as_f64(), Some(f64::from(spec.min)));
            assert_eq!(row["max"].as_f64(), Some(f64::from(spec.max)));
            assert_eq!(row["shortDesc"], spec.description);
        }
        let general: serde_json::Value =
            serde_json::from_slice(&general_json()).expect("valid JSON");
        assert_eq!(
            general["metadataTypes"][0]["uri"],
            "mftp://@COMP/param.json"
        );
        assert_eq!(
            general["metadataTypes"][0]["fileCrc"].as_u64(),
            Some(u64::from(crc32(&param_json())))
        );
    }

    #[test]
    fn crc32_is_the_ieee_one() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }
}
