//! The MAVLink parameter protocol (DESIGN.md §4) over a [`ParamSet`]: pure
//! logic, no I/O. The GCS link persists accepted changes and hands them to
//! the control loop.
//!
//! - PARAM_REQUEST_LIST: every parameter, `param_count` fixed, index = table
//!   position;
//! - PARAM_REQUEST_READ by index (≥ 0) or by name (index −1);
//! - PARAM_SET: validated; accepted → [`SetOutcome::Accepted`] (the caller
//!   persists, applies, then sends the PARAM_VALUE); refused → PARAM_VALUE with
//!   the unchanged value (when the name exists), PARAM_ERROR and a STATUSTEXT.

use super::dialect::{apm, char_array, char_array_str, Msg, RawParamSet, COMPONENT_ID, SYSTEM_ID};
use super::log::escaped;
use crate::params::{self, ParamError, ParamSet};

/// Whether a message addressed (`target_system`, `target_component`) is for us.
pub fn addressed_to_us(target_system: u8, target_component: u8) -> bool {
    (target_system == 0 || target_system == SYSTEM_ID)
        && (target_component == 0 || target_component == COMPONENT_ID)
}

/// Severity-tagged text for the GCS (split into 50-char STATUSTEXTs).
pub fn statustext(severity: apm::MavSeverity, text: &str) -> Vec<Msg> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut start = 0;
    // One chunk when it fits; otherwise chunks with a shared id.
    let chunked = bytes.len() > 50;
    let mut chunk_seq = 0u8;
    while start < bytes.len() || out.is_empty() {
        let mut end = (start + 50).min(bytes.len());
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        out.push(Msg::Std(apm::MavMessage::STATUSTEXT(
            apm::STATUSTEXT_DATA {
                severity,
                text: char_array(&text[start..end]),
                id: if chunked { 1 } else { 0 },
                chunk_seq,
            },
        )));
        chunk_seq = chunk_seq.wrapping_add(1);
        if end == start {
            break;
        }
        start = end;
    }
    out
}

/// The result of one PARAM_SET.
#[derive(Debug, Clone)]
pub enum SetOutcome {
    /// Valid: parameter `index` is to become `value` once the `.parm` file
    /// holds it (the writer applies, saves and answers, in arrival order).
    Accepted { index: usize, value: f32 },
    /// Refused: the replies (PARAM_VALUE with the old value, PARAM_ERROR,
    /// STATUSTEXT). The set is unchanged.
    Refused { replies: Vec<Msg>, reason: String },
}

/// What a parameter message asks for.
#[derive(Debug, Clone)]
pub enum ParamAction {
    /// Send these now.
    Reply(Vec<Msg>),
    /// A PARAM_SET (see [`SetOutcome`]).
    Set(SetOutcome),
}

/// The vehicle's authoritative parameter values (the network side's copy).
#[derive(Debug, Clone)]
pub struct ParamServer {
    params: ParamSet,
}

impl ParamServer {
    pub fn new(params: ParamSet) -> Self {
        Self { params }
    }

    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// Replace the whole set (load / reset).
    pub fn replace(&mut self, params: ParamSet) {
        self.params = params;
    }

    /// PARAM_VALUE for index `i` (`None` out of range).
    pub fn param_value(&self, index: usize) -> Option<Msg> {
        let spec = params::specs().get(index)?;
        let value = self.params.get_index(index)?;
        Some(Msg::Std(apm::MavMessage::PARAM_VALUE(
            apm::PARAM_VALUE_DATA {
                param_value: value,
                param_count: count_u16(),
                param_index: u16::try_from(index).unwrap_or(u16::MAX),
                param_id: char_array(spec.name),
                param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
            },
        )))
    }

    /// Every PARAM_VALUE in index order.
    pub fn all_values(&self) -> Vec<Msg> {
        (0..self.params.len())
            .filter_map(|i| self.param_value(i))
            .collect()
    }

    /// Handles a parameter message; `None` for other messages or ones not
    /// addressed to us. PARAM_ERRORs are addressed to no one in particular;
    /// see [`ParamServer::handle_from`].
    pub fn handle(&self, msg: &Msg) -> Option<ParamAction> {
        self.handle_from(msg, (0, 0))
    }

    /// [`ParamServer::handle`] for a message from `sender` (system,
    /// component), to whom PARAM_ERRORs are addressed.
    pub fn handle_from(&self, msg: &Msg, sender: (u8, u8)) -> Option<ParamAction> {
        let m = match msg {
            Msg::Std(m) => m,
            // A PARAM_SET whose param_type byte is no MAV_PARAM_TYPE at all.
            Msg::Raw(f) => {
                let s = RawParamSet::from_frame(f)?;
                if !addressed_to_us(s.target_system, s.target_component) {
                    return None;
                }
                let name = char_array_str(&s.param_id).unwrap_or_default();
                return Some(ParamAction::Set(self.refuse(
                    &name,
                    format!("{}: type {} is not REAL32", escaped(&name), s.param_type),
                    apm::MavParamError::MAV_PARAM_ERROR_TYPE_UNSUPPORTED,
                    sender,
                )));
            }
            Msg::Bs(_) => return None,
        };
        match m {
            apm::MavMessage::PARAM_REQUEST_LIST(r)
                if addressed_to_us(r.target_system, r.target_component) =>
            {
                Some(ParamAction::Reply(self.all_values()))
            }
            apm::MavMessage::PARAM_REQUEST_READ(r)
                if addressed_to_us(r.target_system, r.target_component) =>
            {
                Some(ParamAction::Reply(self.read(r, sender)))
            }
            apm::MavMessage::PARAM_SET(s)
                if addressed_to_us(s.target_system, s.target_component) =>
            {
                Some(ParamAction::Set(self.set(s, sender)))
            }
            _ => None,
        }
    }

    fn read(&self, r: &apm::PARAM_REQUEST_READ_DATA, sender: (u8, u8)) -> Vec<Msg> {
        let name = char_array_str(&r.param_id).unwrap_or_default();
        let index = if r.param_index >= 0 {
            Some(r.param_index as usize).filter(|&i| i < self.params.len())
        } else {
            params::index_of(&name)
        };
        match index.and_then(|i| self.param_value(i)) {
            Some(v) => vec![v],
            None => {
                let what = if r.param_index >= 0 {
                    format!("index {}", r.param_index)
                } else {
                    escaped(&name)
                };
                let mut out = vec![param_error(
                    r.param_index,
                    &name,
                    apm::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
                    sender,
                )];
                out.extend(statustext(
                    apm::MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("param read refused: no parameter {what}"),
                ));
                out
            }
        }
    }

    fn set(&self, s: &apm::PARAM_SET_DATA, sender: (u8, u8)) -> SetOutcome {
        let name = char_array_str(&s.param_id).unwrap_or_default();
        let index = params::index_of(&name);
        let checked = if index.is_some() && s.param_type != apm::MavParamType::MAV_PARAM_TYPE_REAL32
        {
            Err((
                format!("{}: type {:?} is not REAL32", escaped(&name), s.param_type),
                apm::MavParamError::MAV_PARAM_ERROR_TYPE_MISMATCH,
            ))
        } else {
            let mut next = self.params.clone();
            next.set(&name, s.param_value)
                .map(|i| (i, next))
                .map_err(|e| (e.to_string(), error_code(&e)))
        };
        match checked {
            Ok((index, next)) => SetOutcome::Accepted {
                index,
                value: next.value(index),
            },
            Err((reason, code)) => self.refuse(&name, reason, code, sender),
        }
    }

    /// A refused PARAM_SET: the unchanged PARAM_VALUE (when the name
    /// exists), PARAM_ERROR and a STATUSTEXT.
    pub fn refuse(
        &self,
        name: &str,
        reason: String,
        code: apm::MavParamError,
        sender: (u8, u8),
    ) -> SetOutcome {
        let index = params::index_of(name);
        let mut replies = Vec::new();
        if let Some(v) = index.and_then(|i| self.param_value(i)) {
            replies.push(v);
        }
        let idx = index.map_or(-1, |i| i16::try_from(i).unwrap_or(-1));
        replies.push(param_error(idx, name, code, sender));
        replies.extend(statustext(
            apm::MavSeverity::MAV_SEVERITY_WARNING,
            &format!("param set refused: {reason}"),
        ));
        SetOutcome::Refused { replies, reason }
    }
}

fn count_u16() -> u16 {
    u16::try_from(params::specs().len()).unwrap_or(u16::MAX)
}

fn error_code(e: &ParamError) -> apm::MavParamError {
    match e {
        ParamError::Unknown(_) => apm::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
        ParamError::NotFinite { .. }
        | ParamError::OutOfRange { .. }
        | ParamError::NotInteger { .. } => apm::MavParamError::MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE,
    }
}

fn param_error(index: i16, name: &str, error: apm::MavParamError, to: (u8, u8)) -> Msg {
    Msg::Std(apm::MavMessage::PARAM_ERROR(apm::PARAM_ERROR_DATA {
        param_index: index,
        target_system: to.0,
        target_component: to.1,
        param_id: char_array(name),
        error,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set_msg(name: &str, value: f32) -> Msg {
        Msg::Std(apm::MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: char_array(name),
            param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
        }))
    }

    fn has_param_error(replies: &[Msg]) -> bool {
        replies
            .iter()
            .any(|m| matches!(m, Msg::Std(apm::MavMessage::PARAM_ERROR(_))))
    }

    #[test]
    fn list_has_fixed_count_and_table_indices() {
        let s = ParamServer::new(ParamSet::defaults());
        let all = s.all_values();
        assert_eq!(all.len(), params::specs().len());
        for (i, m) in all.iter().enumerate() {
            let Msg::Std(apm::MavMessage::PARAM_VALUE(v)) = m else {
                panic!("not a PARAM_VALUE")
            };
            assert_eq!(usize::from(v.param_index), i);
            assert_eq!(usize::from(v.param_count), all.len());
            assert_eq!(
                char_array_str(&v.param_id).as_deref(),
                Some(params::specs()[i].name)
            );
        }
    }

    #[test]
    fn refusals_answer_old_value_error_and_text() {
        let s = ParamServer::new(ParamSet::defaults());
        let old = s.params().get("BS_C_ALPHA").expect("exists");
        for bad in [f32::NAN, f32::INFINITY, -1e9] {
            let Some(ParamAction::Set(SetOutcome::Refused { replies, .. })) =
                s.handle(&set_msg("BS_C_ALPHA", bad))
            else {
                panic!("{bad} accepted")
            };
            assert!(has_param_error(&replies));
            let Msg::Std(apm::MavMessage::PARAM_VALUE(v)) = &replies[0] else {
                panic!("first reply must be the unchanged PARAM_VALUE")
            };
            assert_eq!(v.param_value, old);
        }
        let Some(ParamAction::Set(SetOutcome::Refused { replies, .. })) =
            s.handle(&set_msg("NO_SUCH_PARAM", 1.0))
        else {
            panic!("unknown accepted")
        };
        assert!(has_param_error(&replies));
        assert_eq!(s.params().get("BS_C_ALPHA"), Some(old));
    }

    #[test]
    fn accepted_set_names_the_change_and_leaves_the_set_to_the_writer() {
        let s = ParamServer::new(ParamSet::defaults());
        let Some(ParamAction::Set(SetOutcome::Accepted { index, value })) =
            s.handle(&set_msg("ALPHA_MAX", 12.0))
        else {
            panic!("refused")
        };
        assert_eq!(Some(index), params::index_of("ALPHA_MAX"));
        assert_eq!(value, 12.0);
        assert_eq!(
            s.params().get("ALPHA_MAX"),
            ParamSet::defaults().get("ALPHA_MAX")
        );
    }

    #[test]
    fn a_name_with_a_newline_cannot_forge_a_line() {
        let s = ParamServer::new(ParamSet::defaults());
        for (name, ty) in [
            ("X\nFORGED LINE", apm::MavParamType::MAV_PARAM_TYPE_REAL32),
            ("X\rFORGED", apm::MavParamType::MAV_PARAM_TYPE_REAL32),
        ] {
            let msg = Msg::Std(apm::MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
                param_value: 1.0,
                target_system: 1,
                target_component: 1,
                param_id: char_array(name),
                param_type: ty,
            }));
            let Some(ParamAction::Set(SetOutcome::Refused { replies, reason })) = s.handle(&msg)
            else {
                panic!("{name:?} accepted")
            };
            assert!(!reason.contains(['\n', '\r']), "{reason:?}");
            for m in replies {
                if let Msg::Std(apm::MavMessage::STATUSTEXT(t)) = m {
                    let text = char_array_str(&t.text).unwrap_or_default();
                    assert!(!text.contains(['\n', '\r']), "{text:?}");
                }
            }
        }
    }

    #[test]
    fn long_statustext_is_chunked() {
        let t = "x".repeat(120);
        assert_eq!(statustext(apm::MavSeverity::MAV_SEVERITY_INFO, &t).len(), 3);
        assert_eq!(
            statustext(apm::MavSeverity::MAV_SEVERITY_INFO, "ok").len(),
            1
        );
    }
}
