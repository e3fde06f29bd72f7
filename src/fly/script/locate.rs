//! Where in the script's text a problem lies: the line of a byte offset and
//! the dotted field path (`segment[2].duration_s`) around it.

use std::collections::BTreeMap;
use std::ops::Range;

use toml::Spanned;

use super::ScriptError;

/// 1-based line of a byte offset.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The dotted field path at a byte offset, read from the text: the key on
/// that line (if any) under the nearest `[table]` / `[[array]]` header.
pub(crate) fn field_at(text: &str, offset: usize) -> String {
    let line_no = line_of(text, offset);
    let mut table = String::new();
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut key = String::new();
    for (i, raw) in text.lines().enumerate() {
        if i + 1 > line_no {
            break;
        }
        let l = raw.split('#').next().unwrap_or("").trim();
        if let Some(name) = l.strip_prefix("[[").and_then(|s| s.strip_suffix("]]")) {
            let name = name.trim().to_string();
            let n = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{n}]");
            *n += 1;
            key.clear();
        } else if let Some(name) = l.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
            table = name.trim().to_string();
            key.clear();
        } else if i + 1 == line_no {
            if let Some((k, _)) = l.split_once('=') {
                key = k.trim().to_string();
            }
        }
    }
    match (table.is_empty(), key.is_empty()) {
        (true, _) => key,
        (false, true) => table,
        (false, false) => format!("{table}.{key}"),
    }
}

/// The script being read, for errors that point into it.
pub(crate) struct Ctx<'a> {
    pub file: &'a str,
    pub text: &'a str,
}

impl Ctx<'_> {
    /// An error at the line of `field`'s key inside `span` (a table), or at
    /// the span's start when the key is not written there.
    pub(crate) fn at(
        &self,
        span: Range<usize>,
        field: impl Into<String>,
        msg: impl Into<String>,
    ) -> ScriptError {
        let field = field.into();
        let key = field.rsplit('.').next().unwrap_or("");
        let body = self.text.get(span.clone()).unwrap_or("");
        let mut offset = span.start;
        let mut pos = 0;
        for l in body.split_inclusive('\n') {
            let rest = l.trim_start().strip_prefix(key).map(str::trim_start);
            if !key.is_empty() && rest.is_some_and(|r| r.starts_with('=')) {
                offset = span.start + pos;
                break;
            }
            pos += l.len();
        }
        ScriptError {
            file: self.file.to_string(),
            line: line_of(self.text, offset),
            field,
            message: msg.into(),
        }
    }

    /// A finite value > 0, or an error at its line.
    pub(crate) fn positive(&self, v: &Spanned<f64>, field: &str) -> Result<f64, ScriptError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.at(
                v.span(),
                field,
                format!("must be a finite number > 0, got {x}"),
            ))
        }
    }
}

/// The field a serde "missing field" message names.
pub(crate) fn missing_field(message: &str) -> Option<String> {
    let rest = message.strip_prefix("missing field `")?;
    Some(rest.split('`').next()?.to_string())
}

/// A TOML syntax or type error as a [`ScriptError`]: the line of its span
/// and the field there (the missing one, for a "missing field" message).
pub(crate) fn toml_error(text: &str, file: &str, e: &toml::de::Error) -> ScriptError {
    let span = e.span().unwrap_or(0..0);
    let message = e.message().trim().to_string();
    let field = missing_field(&message)
        .map(|m| {
            let table = field_at(text, span.start);
            if table.is_empty() {
                m
            } else {
                format!("{table}.{m}")
            }
        })
        .unwrap_or_else(|| field_at(text, span.start));
    ScriptError {
        file: file.to_string(),
        line: if span == (0..0) {
            1
        } else {
            line_of(text, span.start)
        },
        field,
        message,
    }
}
