//! What a received message asks for (DESIGN.md §4): the parameter protocol,
//! the mission protocol (`link::mission`), commands, setpoints, manual
//! control and stream rates.
//!
//! [`Router::handle`] decides, and holds the only state the decision needs
//! (the network side's parameter set and when the last parameter list went
//! out); it touches no socket and no channel. The transport carries out the
//! [`Routed`] steps it returns, in order.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mavlink::MessageData;

use super::{SetpointIn, VehicleRequest};
use crate::link::dialect::{apm, backstep, command_ack_raw, Msg, RawCommand, Received, SYSTEM_ID};
use crate::link::ftp::{self, FtpServer};
use crate::link::mission::{MissionOut, MissionPlan, MissionServer};
use crate::link::param_server::{
    addressed_to_us, statustext, ParamAction, ParamServer, SetOutcome,
};
use crate::link::streams::Stream;
use crate::params::{self, ParamSet};

/// A PARAM_REQUEST_LIST this soon after the last one is already answered by
/// the list just queued (every GCS gets every message): a burst of them
/// must not flood the answer queue and crowd out other replies.
pub const LIST_COALESCE: Duration = Duration::from_millis(250);

/// One step the link takes for a received message.
// Most steps are replies: boxing the message would cost an allocation each.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Routed {
    /// Send to every ground station now.
    Reply(Msg),
    /// The newest setpoint, for the control loop.
    Setpoint(SetpointIn),
    /// The newest MANUAL_CONTROL, for the control loop.
    Manual(apm::MANUAL_CONTROL_DATA),
    /// A request only the control loop can answer. When its queue is full, a
    /// command is answered MAV_RESULT_TEMPORARILY_REJECTED.
    Vehicle(VehicleRequest),
    /// A valid PARAM_SET for the `.parm` writer, which applies the sets and
    /// storage commands in the order they came: parameter `index` becomes
    /// `value` for the router and the control loop once the file holds it,
    /// and then the PARAM_VALUE goes out; a set that cannot be saved is not
    /// applied, and `from` gets a PARAM_ERROR.
    Set {
        index: usize,
        value: f32,
        from: (u8, u8),
    },
    /// MAV_CMD_SET_MESSAGE_INTERVAL: the requesting link's own rate for
    /// `stream` (`None`: back to its SR_* parameter). Not a parameter
    /// change and not saved.
    LinkRate { stream: Stream, hz: Option<f64> },
    /// MAV_CMD_GET_MESSAGE_INTERVAL for `message_id`, or
    /// MAV_CMD_REQUEST_MESSAGE of MESSAGE_INTERVAL (param2 the id), which
    /// supersedes it: answered by the link with the requesting link's own
    /// rate (MESSAGE_INTERVAL, then the COMMAND_ACK of `command` to
    /// `from`), to that link only.
    LinkRateQuery {
        command: apm::MavCmd,
        message_id: u16,
        from: (u8, u8),
    },
    /// MAV_CMD_PREFLIGHT_STORAGE param1 (0 load, 1 save, 2 reset), done by
    /// the `.parm` writer in the same order; its COMMAND_ACK goes to `from`.
    Storage { action: u8, from: (u8, u8) },
    /// A new mission (possibly empty), for the control loop.
    Mission(MissionPlan),
    /// SETUP_SIGNING: a new signing key, for the link to take if the frame
    /// came over a trusted link (see `link::signing`).
    SetupSigning(apm::SETUP_SIGNING_DATA),
}

impl From<MissionOut> for Routed {
    fn from(o: MissionOut) -> Self {
        match o {
            MissionOut::Reply(m) => Routed::Reply(m),
            MissionOut::Plan(p) => Routed::Mission(p),
            MissionOut::SetCurrent(seq) => Routed::Vehicle(VehicleRequest::SetMissionCurrent(seq)),
        }
    }
}

/// The network side's parameter values, shared by the router and the
/// `.parm` writer (which replaces them on load and reset).
#[derive(Debug, Clone)]
pub(super) struct SharedParams(Arc<Mutex<ParamServer>>);

impl SharedParams {
    fn new(params: ParamSet) -> Self {
        Self(Arc::new(Mutex::new(ParamServer::new(params))))
    }

    pub(super) fn with<T>(&self, f: impl FnOnce(&mut ParamServer) -> T) -> T {
        match self.0.lock() {
            Ok(mut s) => f(&mut s),
            Err(poisoned) => f(&mut poisoned.into_inner()),
        }
    }

    pub(super) fn current(&self) -> ParamSet {
        self.with(|s| s.params().clone())
    }

    pub(super) fn replace(&self, params: ParamSet) {
        self.with(|s| s.replace(params));
    }
}

/// Decides what each received message asks for.
#[derive(Debug)]
pub struct Router {
    params: SharedParams,
    /// When the last PARAM_REQUEST_LIST was answered (see [`LIST_COALESCE`]).
    last_list: Option<Instant>,
    /// The mission and the transfer in progress.
    missions: MissionServer,
    /// MAVLink FTP sessions (the parameter file, the component metadata).
    ftp: FtpServer,
    /// refused PARAM_SETs (their log lines are rate-limited)
    refusals: crate::link::log::Limiter,
}

impl Router {
    pub fn new(params: ParamSet) -> Self {
        Self {
            params: SharedParams::new(params),
            last_list: None,
            missions: MissionServer::default(),
            ftp: FtpServer::default(),
            refusals: crate::link::log::Limiter::default(),
        }
    }

    /// What is due at `now` without a message: an overdue mission item
    /// requested again, or an upload given up.
    pub fn tick(&mut self, now: Instant) -> Vec<Routed> {
        self.missions
            .tick(now)
            .into_iter()
            .map(Routed::from)
            .collect()
    }

    /// The parameter set the router answers from.
    pub fn params(&self) -> ParamSet {
        self.params.current()
    }

    pub(super) fn shared_params(&self) -> SharedParams {
        self.params.clone()
    }

    /// The steps for message `r`, received at `now`. Replies are addressed
    /// to its sender (system, component) where the message's definition
    /// asks for a target.
    #[allow(deprecated)] // SET_MODE: MAVProxy still sends it
    pub fn handle(&mut self, r: Received, now: Instant) -> Vec<Routed> {
        let sender = (
            u8::try_from(r.header.system_id).unwrap_or(0),
            r.header.component_id,
        );
        if let Msg::Std(apm::MavMessage::PARAM_REQUEST_LIST(l)) = &r.msg {
            if addressed_to_us(l.target_system, l.target_component) {
                if self
                    .last_list
                    .is_some_and(|t| now.saturating_duration_since(t) < LIST_COALESCE)
                {
                    return Vec::new();
                }
                self.last_list = Some(now);
            }
        }
        if let Some(action) = self.params.with(|s| s.handle_from(&r.msg, sender)) {
            return match action {
                ParamAction::Reply(msgs) => replies(msgs),
                ParamAction::Set(SetOutcome::Accepted { index, value }) => vec![Routed::Set {
                    index,
                    value,
                    from: sender,
                }],
                ParamAction::Set(SetOutcome::Refused {
                    replies: msgs,
                    reason,
                }) => {
                    if let Some(suppressed) = self.refusals.note_at(now) {
                        tracing::warn!(
                            "param set refused: {reason} ({suppressed} more refusals not logged)"
                        );
                    }
                    replies(msgs)
                }
            };
        }
        if let Some(out) = self.missions.handle(&r.msg, sender, now) {
            return out.into_iter().map(Routed::from).collect();
        }
        match r.msg {
            Msg::Std(apm::MavMessage::FILE_TRANSFER_PROTOCOL(f))
                if addressed_to_us(f.target_system, f.target_component) =>
            {
                let params = &self.params;
                let read = |path: &str| ftp::files::read(path, &params.current());
                self.ftp
                    .handle(&f.payload, &read)
                    .into_iter()
                    .map(|payload| {
                        Routed::Reply(Msg::Std(apm::MavMessage::FILE_TRANSFER_PROTOCOL(
                            apm::FILE_TRANSFER_PROTOCOL_DATA {
                                target_network: 0,
                                target_system: sender.0,
                                target_component: sender.1,
                                payload,
                            },
                        )))
                    })
                    .collect()
            }
            Msg::Std(apm::MavMessage::SETUP_SIGNING(s))
                if addressed_to_us(s.target_system, s.target_component) =>
            {
                vec![Routed::SetupSigning(s)]
            }
            Msg::Bs(backstep::MavMessage::BACKSTEP_SETPOINT(sp))
                if addressed_to_us(sp.target_system, sp.target_component) =>
            {
                vec![Routed::Setpoint(SetpointIn {
                    data: sp,
                    received: now,
                })]
            }
            Msg::Std(apm::MavMessage::MANUAL_CONTROL(m))
                if m.target == 0 || m.target == SYSTEM_ID =>
            {
                vec![Routed::Manual(m)]
            }
            Msg::Std(apm::MavMessage::SET_MODE(m)) if m.target_system == SYSTEM_ID => {
                vec![Routed::Vehicle(VehicleRequest::SetMode {
                    base_mode: m.base_mode.bits(),
                    custom_mode: m.custom_mode,
                })]
            }
            Msg::Std(apm::MavMessage::COMMAND_LONG(c))
                if addressed_to_us(c.target_system, c.target_component) =>
            {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                self.command(c.command, p, sender)
            }
            Msg::Std(apm::MavMessage::COMMAND_INT(c))
                if addressed_to_us(c.target_system, c.target_component) =>
            {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                self.command(c.command, p, sender)
            }
            Msg::Raw(f) => {
                // A COMMAND_LONG / COMMAND_INT the typed decode refused: a
                // command id outside MavCmd (or, COMMAND_INT, an unknown
                // frame). Answered with the id as sent; one for another
                // system or component is not ours to answer.
                let Some(c) = RawCommand::from_frame(&f) else {
                    return Vec::new();
                };
                if !addressed_to_us(c.target_system, c.target_component) {
                    return Vec::new();
                }
                let known = <apm::MavCmd as num_traits::FromPrimitive>::from_u16(c.command);
                let result = if known.is_some() {
                    apm::MavResult::MAV_RESULT_DENIED
                } else {
                    apm::MavResult::MAV_RESULT_UNSUPPORTED
                };
                tracing::debug!("command {} answered {result:?}", c.command);
                vec![Routed::Reply(command_ack_raw(
                    c.command, result, sender.0, sender.1,
                ))]
            }
            _ => Vec::new(),
        }
    }

    #[allow(deprecated)]
    fn command(&mut self, command: apm::MavCmd, p: [f32; 7], from: (u8, u8)) -> Vec<Routed> {
        use apm::MavCmd as C;
        use apm::MavResult as R;
        let to_vehicle = || {
            vec![Routed::Vehicle(VehicleRequest::Command {
                command,
                params: p,
                from,
            })]
        };
        let version = || {
            vec![
                Routed::Reply(autopilot_version()),
                Routed::Reply(ack(command, R::MAV_RESULT_ACCEPTED, from)),
            ]
        };
        match command {
            C::MAV_CMD_DO_SET_MODE
            | C::MAV_CMD_COMPONENT_ARM_DISARM
            | C::MAV_CMD_DO_CHANGE_SPEED
            | C::MAV_CMD_MISSION_START
            // the reset of the sensor monitors (docs/faults.md)
            | C::MAV_CMD_USER_1 => to_vehicle(),
            C::MAV_CMD_DO_SET_MISSION_CURRENT => {
                let seq = p[0];
                let count = self.missions.items().len();
                if seq.fract() == 0.0 && seq >= 0.0 && (seq as usize) < count {
                    vec![
                        Routed::Reply(ack(command, R::MAV_RESULT_ACCEPTED, from)),
                        Routed::Vehicle(VehicleRequest::SetMissionCurrent(seq as u16)),
                    ]
                } else {
                    vec![Routed::Reply(ack(command, R::MAV_RESULT_DENIED, from))]
                }
            }
            C::MAV_CMD_REQUEST_MESSAGE => {
                let id = p[0];
                if id == apm::AUTOPILOT_VERSION_DATA::ID as f32 {
                    version()
                } else if id == apm::MESSAGE_INTERVAL_DATA::ID as f32 {
                    interval_query(command, p[1], from)
                } else if id == apm::COMPONENT_METADATA_DATA::ID as f32
                    || id == apm::COMPONENT_INFORMATION_DATA::ID as f32
                {
                    vec![
                        Routed::Reply(component_metadata(id as u32)),
                        Routed::Reply(ack(command, R::MAV_RESULT_ACCEPTED, from)),
                    ]
                } else {
                    to_vehicle()
                }
            }
            C::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => version(),
            C::MAV_CMD_PREFLIGHT_STORAGE => {
                let action = p[0];
                if action.fract() == 0.0 && (0.0..=2.0).contains(&action) {
                    vec![Routed::Storage {
                        action: action as u8,
                        from,
                    }]
                } else {
                    vec![Routed::Reply(ack(command, R::MAV_RESULT_DENIED, from))]
                }
            }
            C::MAV_CMD_SET_MESSAGE_INTERVAL => self.set_interval(p, from),
            C::MAV_CMD_GET_MESSAGE_INTERVAL => interval_query(command, p[0], from),
            _ => vec![Routed::Reply(ack(command, R::MAV_RESULT_UNSUPPORTED, from))],
        }
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL sets the rate of one stream for the
    /// requesting link only, for as long as that link lasts; it changes no
    /// parameter and nothing is saved. The SR_* parameters (PARAM_SET) are
    /// the rates every link starts from, and the only persistent ones.
    fn set_interval(&mut self, p: [f32; 7], from: (u8, u8)) -> Vec<Routed> {
        use apm::MavResult as R;
        let command = apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL;
        let denied = || vec![Routed::Reply(ack(command, R::MAV_RESULT_DENIED, from))];
        let id = p[0];
        let interval_us = f64::from(p[1]);
        let stream = (id.fract() == 0.0 && id >= 0.0)
            .then(|| Stream::from_id(id as u32))
            .flatten();
        let Some((stream, spec)) = stream.and_then(|s| {
            let i = params::index_of(s.rate_param()?)?;
            Some((s, &params::specs()[i]))
        }) else {
            return denied();
        };
        let hz = if interval_us == -1.0 {
            Some(0.0)
        } else if interval_us == 0.0 {
            None
        } else if interval_us.is_finite() && interval_us > 0.0 {
            let hz = 1e6 / interval_us;
            if hz > f64::from(spec.max) {
                let mut out = denied();
                out.extend(replies(statustext(
                    apm::MavSeverity::MAV_SEVERITY_WARNING,
                    &format!(
                        "message interval refused: {} at {hz} Hz, {} Hz at most",
                        stream.name(),
                        spec.max
                    ),
                )));
                return out;
            }
            Some(hz)
        } else {
            return denied();
        };
        vec![
            Routed::Reply(ack(command, R::MAV_RESULT_ACCEPTED, from)),
            Routed::LinkRate { stream, hz },
        ]
    }
}

/// The rate query of `command` for message id `id` (a u16), or DENIED.
fn interval_query(command: apm::MavCmd, id: f32, from: (u8, u8)) -> Vec<Routed> {
    if id.fract() == 0.0 && (0.0..=f32::from(u16::MAX)).contains(&id) {
        vec![Routed::LinkRateQuery {
            command,
            message_id: id as u16,
            from,
        }]
    } else {
        vec![Routed::Reply(ack(
            command,
            apm::MavResult::MAV_RESULT_DENIED,
            from,
        ))]
    }
}

fn replies(msgs: Vec<Msg>) -> Vec<Routed> {
    msgs.into_iter().map(Routed::Reply).collect()
}

/// COMMAND_ACK for `command`, addressed to `to` = (system, component) of
/// the command's sender, as the message's definition asks of its
/// target_system / target_component.
pub fn ack(command: apm::MavCmd, result: apm::MavResult, to: (u8, u8)) -> Msg {
    Msg::Std(apm::MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
        command,
        result,
        target_system: to.0,
        target_component: to.1,
        ..apm::COMMAND_ACK_DATA::default()
    }))
}

/// COMPONENT_METADATA (or the older COMPONENT_INFORMATION, by `id`): the
/// `mftp://` URI of the general metadata file, which names the parameter
/// metadata (`link::ftp::files`).
#[allow(deprecated)] // COMPONENT_INFORMATION: what older QGroundControl asks for
fn component_metadata(id: u32) -> Msg {
    use crate::link::dialect::char_array;
    use ftp::files::{crc32, general_json, mftp_uri, GENERAL_JSON};
    let uri = mftp_uri(GENERAL_JSON);
    let crc = crc32(&general_json());
    Msg::Std(if id == apm::COMPONENT_INFORMATION_DATA::ID {
        apm::MavMessage::COMPONENT_INFORMATION(apm::COMPONENT_INFORMATION_DATA {
            general_metadata_file_crc: crc,
            general_metadata_uri: char_array(&uri),
            ..apm::COMPONENT_INFORMATION_DATA::default()
        })
    } else {
        apm::MavMessage::COMPONENT_METADATA(apm::COMPONENT_METADATA_DATA {
            time_boot_ms: 0,
            file_crc: crc,
            uri: char_array(&uri),
        })
    })
}

/// AUTOPILOT_VERSION with the capability bits this vehicle implements.
pub fn autopilot_version() -> Msg {
    let v = |s: &str| s.parse::<u32>().unwrap_or(0);
    let flight_sw_version = (v(env!("CARGO_PKG_VERSION_MAJOR")) << 24)
        | (v(env!("CARGO_PKG_VERSION_MINOR")) << 16)
        | (v(env!("CARGO_PKG_VERSION_PATCH")) << 8)
        | 255; // FIRMWARE_VERSION_TYPE_OFFICIAL
    Msg::Std(apm::MavMessage::AUTOPILOT_VERSION(
        apm::AUTOPILOT_VERSION_DATA {
            capabilities: apm::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | apm::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | apm::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | apm::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | apm::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FTP,
            flight_sw_version,
            uid: 0xB5_0001,
            ..apm::AUTOPILOT_VERSION_DATA::default()
        },
    ))
}

#[cfg(test)]
mod tests {
    use mavlink::{MavHeader, MavlinkVersion};

    use super::*;
    use crate::link::dialect::{char_array, char_array_str, RawFrame};

    /// The ground station the tests speak as (system, component).
    const GCS: (u8, u8) = (255, 190);

    fn from_gcs(msg: Msg) -> Received {
        Received {
            header: MavHeader {
                system_id: u32::from(GCS.0),
                component_id: GCS.1,
                sequence: 0,
            },
            version: MavlinkVersion::V2,
            msg,
            signature: None,
        }
    }

    fn router() -> Router {
        Router::new(ParamSet::defaults())
    }

    fn handle(r: &mut Router, msg: apm::MavMessage) -> Vec<Routed> {
        r.handle(from_gcs(Msg::Std(msg)), Instant::now())
    }

    /// The messages of the `Reply` steps, and whether any step was another kind.
    fn only_replies(steps: Vec<Routed>) -> Vec<apm::MavMessage> {
        steps
            .into_iter()
            .map(|s| match s {
                Routed::Reply(Msg::Std(m)) => m,
                other => panic!("not a standard reply: {other:?}"),
            })
            .collect()
    }

    fn param_value(m: &apm::MavMessage) -> &apm::PARAM_VALUE_DATA {
        match m {
            apm::MavMessage::PARAM_VALUE(v) => v,
            other => panic!("not a PARAM_VALUE: {other:?}"),
        }
    }

    fn command_long(command: apm::MavCmd, params: [f32; 7]) -> apm::MavMessage {
        let [param1, param2, param3, param4, param5, param6, param7] = params;
        apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1,
            param2,
            param3,
            param4,
            param5,
            param6,
            param7,
            command,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    }

    fn the_ack(m: &apm::MavMessage) -> &apm::COMMAND_ACK_DATA {
        match m {
            apm::MavMessage::COMMAND_ACK(a) => a,
            other => panic!("not a COMMAND_ACK: {other:?}"),
        }
    }

    fn list_request() -> apm::MavMessage {
        apm::MavMessage::PARAM_REQUEST_LIST(apm::PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        })
    }

    fn read_request(index: i16, name: &str) -> apm::MavMessage {
        apm::MavMessage::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
            param_index: index,
            target_system: 1,
            target_component: 1,
            param_id: char_array(name),
        })
    }

    fn set_request(name: &str, value: f32) -> apm::MavMessage {
        apm::MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: char_array(name),
            param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    }

    #[test]
    fn a_list_request_streams_every_parameter_with_one_count_and_table_indices() {
        let mut r = router();
        let replies = only_replies(handle(&mut r, list_request()));
        let count = params::specs().len();
        assert_eq!(replies.len(), count);
        for (i, m) in replies.iter().enumerate() {
            let v = param_value(m);
            assert_eq!(usize::from(v.param_index), i);
            assert_eq!(usize::from(v.param_count), count);
            assert_eq!(
                char_array_str(&v.param_id).as_deref(),
                Some(params::specs()[i].name)
            );
            assert_eq!(v.param_type, apm::MavParamType::MAV_PARAM_TYPE_REAL32);
        }
    }

    #[test]
    fn a_list_request_within_the_coalescing_window_is_already_answered() {
        let mut r = router();
        let t0 = Instant::now();
        let list = || from_gcs(Msg::Std(list_request()));
        assert!(!r.handle(list(), t0).is_empty());
        assert!(r.handle(list(), t0 + LIST_COALESCE / 2).is_empty());
        let again = r.handle(list(), t0 + LIST_COALESCE + Duration::from_millis(1));
        assert_eq!(again.len(), params::specs().len());
    }

    #[test]
    fn a_read_request_answers_by_index_and_by_name() {
        let mut r = router();
        let count = params::specs().len();
        for i in [0, count / 2, count - 1] {
            let replies = only_replies(handle(&mut r, read_request(i as i16, "")));
            let [m] = replies.as_slice() else {
                panic!("one PARAM_VALUE expected, got {replies:?}")
            };
            assert_eq!(usize::from(param_value(m).param_index), i);
        }
        let replies = only_replies(handle(&mut r, read_request(-1, "LOOP_HZ")));
        let [m] = replies.as_slice() else {
            panic!("one PARAM_VALUE expected, got {replies:?}")
        };
        let v = param_value(m);
        assert_eq!(
            Some(usize::from(v.param_index)),
            params::index_of("LOOP_HZ")
        );
        assert_eq!(Some(v.param_value), ParamSet::defaults().get("LOOP_HZ"));
    }

    #[test]
    fn a_read_of_no_parameter_is_a_param_error_to_the_sender() {
        let mut r = router();
        let count = params::specs().len() as i16;
        for req in [read_request(count, ""), read_request(-1, "NO_SUCH_PARAM")] {
            let replies = only_replies(handle(&mut r, req));
            let e = replies
                .iter()
                .find_map(|m| match m {
                    apm::MavMessage::PARAM_ERROR(e) => Some(e),
                    _ => None,
                })
                .expect("a PARAM_ERROR");
            assert_eq!(e.error, apm::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST);
            assert_eq!((e.target_system, e.target_component), GCS);
            assert!(replies
                .iter()
                .any(|m| matches!(m, apm::MavMessage::STATUSTEXT(_))));
        }
    }

    #[test]
    fn an_accepted_set_goes_to_the_writer_and_is_the_routers_value_only_once_saved() {
        let mut r = router();
        let steps = handle(&mut r, set_request("ALPHA_MAX", 12.0));
        let [Routed::Set { index, value, from }] = steps.as_slice() else {
            panic!("one Set step expected, got {steps:?}")
        };
        assert_eq!(Some(*index), params::index_of("ALPHA_MAX"));
        assert_eq!((*value, *from), (12.0, GCS));
        // reads answer from what is saved (the writer replaces it)
        assert_eq!(r.params(), ParamSet::defaults());
    }

    #[test]
    fn a_refused_set_answers_the_current_value_and_a_param_error() {
        let mut r = router();
        let spec = &params::specs()[params::index_of("ALPHA_MAX").expect("in the table")];
        let old = ParamSet::defaults().get("ALPHA_MAX");
        let cases = [
            ("ALPHA_MAX", f32::NAN),
            ("ALPHA_MAX", f32::INFINITY),
            ("ALPHA_MAX", spec.max + 1.0),
            ("ALPHA_MAX", spec.min - 1.0),
            ("NO_SUCH_PARAM", 1.0),
        ];
        for (name, value) in cases {
            let replies = only_replies(handle(&mut r, set_request(name, value)));
            let error = replies
                .iter()
                .find_map(|m| match m {
                    apm::MavMessage::PARAM_ERROR(e) => Some(e),
                    _ => None,
                })
                .unwrap_or_else(|| panic!("{name} = {value}: no PARAM_ERROR"));
            assert_eq!(
                (error.target_system, error.target_component),
                GCS,
                "{name} = {value}"
            );
            let current: Vec<f32> = replies
                .iter()
                .filter_map(|m| match m {
                    apm::MavMessage::PARAM_VALUE(v) => Some(v.param_value),
                    _ => None,
                })
                .collect();
            if name == "NO_SUCH_PARAM" {
                assert!(current.is_empty(), "an unknown name has no value");
                assert_eq!(
                    error.error,
                    apm::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST
                );
            } else {
                assert_eq!(current, [old.expect("a default")], "{name} = {value}");
                assert_eq!(
                    error.error,
                    apm::MavParamError::MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
                );
            }
            assert!(replies
                .iter()
                .any(|m| matches!(m, apm::MavMessage::STATUSTEXT(_))));
        }
        assert_eq!(r.params(), ParamSet::defaults(), "nothing changed");
    }

    #[test]
    fn an_unsupported_command_is_acked_unsupported_to_its_sender() {
        let mut r = router();
        let takeoff = apm::MavCmd::MAV_CMD_NAV_TAKEOFF;
        let replies = only_replies(handle(&mut r, command_long(takeoff, [0.0; 7])));
        let [m] = replies.as_slice() else {
            panic!("one COMMAND_ACK expected, got {replies:?}")
        };
        let a = the_ack(m);
        assert_eq!(a.command, takeoff);
        assert_eq!(a.result, apm::MavResult::MAV_RESULT_UNSUPPORTED);
        assert_eq!((a.target_system, a.target_component), GCS);
    }

    #[test]
    fn a_command_id_outside_mav_cmd_is_acked_unsupported_with_its_id() {
        let mut r = router();
        let mut payload = vec![0u8; 33];
        payload[28..30].copy_from_slice(&39_999u16.to_le_bytes());
        payload[30] = 1;
        let frame = RawFrame {
            message_id: apm::COMMAND_LONG_DATA::ID,
            payload,
        };
        let steps = r.handle(from_gcs(Msg::Raw(frame.clone())), Instant::now());
        let [Routed::Reply(reply)] = steps.as_slice() else {
            panic!("one reply expected, got {steps:?}")
        };
        assert_eq!(
            *reply,
            command_ack_raw(39_999, apm::MavResult::MAV_RESULT_UNSUPPORTED, GCS.0, GCS.1)
        );
        // one for another system is not ours to answer
        let mut other = frame;
        other.payload[30] = 7;
        assert!(r
            .handle(from_gcs(Msg::Raw(other)), Instant::now())
            .is_empty());
    }

    #[test]
    fn mode_arm_and_speed_commands_go_to_the_control_loop_with_their_sender() {
        let mut r = router();
        for command in [
            apm::MavCmd::MAV_CMD_DO_SET_MODE,
            apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            apm::MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            apm::MavCmd::MAV_CMD_USER_1,
        ] {
            let p = [1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0];
            let steps = handle(&mut r, command_long(command, p));
            let [Routed::Vehicle(req)] = steps.as_slice() else {
                panic!("{command:?}: one vehicle request expected, got {steps:?}")
            };
            assert_eq!(
                *req,
                VehicleRequest::Command {
                    command,
                    params: p,
                    from: GCS
                }
            );
        }
    }

    #[test]
    fn a_request_for_autopilot_version_is_answered_by_the_link() {
        let mut r = router();
        let id = apm::AUTOPILOT_VERSION_DATA::ID as f32;
        let request = apm::MavCmd::MAV_CMD_REQUEST_MESSAGE;
        let replies = only_replies(handle(
            &mut r,
            command_long(request, [id, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        ));
        assert!(matches!(replies[0], apm::MavMessage::AUTOPILOT_VERSION(_)));
        assert_eq!(
            the_ack(&replies[1]).result,
            apm::MavResult::MAV_RESULT_ACCEPTED
        );
        // any other message is the control loop's to send
        let attitude = apm::ATTITUDE_DATA::ID as f32;
        let steps = handle(
            &mut r,
            command_long(request, [attitude, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        );
        assert!(
            matches!(steps.as_slice(), [Routed::Vehicle(_)]),
            "{steps:?}"
        );
    }

    #[test]
    #[allow(deprecated)] // GET_MESSAGE_INTERVAL: superseded, still sent
    fn message_interval_queries_go_to_the_link_and_bad_ids_are_denied() {
        let mut r = router();
        let attitude = apm::ATTITUDE_DATA::ID as f32;
        let get = apm::MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL;
        let request = apm::MavCmd::MAV_CMD_REQUEST_MESSAGE;
        let interval = apm::MESSAGE_INTERVAL_DATA::ID as f32;
        for (command, p) in [
            (get, [attitude, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            (request, [interval, attitude, 0.0, 0.0, 0.0, 0.0, 0.0]),
        ] {
            let steps = handle(&mut r, command_long(command, p));
            assert!(
                matches!(steps.as_slice(), [Routed::LinkRateQuery { command: c, message_id, from }]
                    if *c == command && u32::from(*message_id) == apm::ATTITUDE_DATA::ID && *from == GCS),
                "{command:?}: {steps:?}"
            );
        }
        for bad in [-1.0, 0.5, 70_000.0, f32::NAN] {
            let replies = only_replies(handle(
                &mut r,
                command_long(get, [bad, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            ));
            assert_eq!(
                the_ack(&replies[0]).result,
                apm::MavResult::MAV_RESULT_DENIED,
                "{bad}"
            );
        }
    }

    #[test]
    fn component_metadata_names_the_ftp_file_the_router_serves() {
        let mut r = router();
        let id = apm::COMPONENT_METADATA_DATA::ID as f32;
        let replies = only_replies(handle(
            &mut r,
            command_long(
                apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [id, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
        ));
        let apm::MavMessage::COMPONENT_METADATA(m) = &replies[0] else {
            panic!("COMPONENT_METADATA first, got {replies:?}")
        };
        let uri = char_array_str(&m.uri).expect("a URI");
        assert_eq!(uri, "mftp://@COMP/general.json");
        assert_eq!(m.file_crc, ftp::files::crc32(&ftp::files::general_json()));
        assert_eq!(
            the_ack(&replies[1]).result,
            apm::MavResult::MAV_RESULT_ACCEPTED
        );

        // the file is there, over FILE_TRANSFER_PROTOCOL, answered to the sender
        let open = ftp::Packet {
            seq: 1,
            session: 0,
            opcode: ftp::op::OPEN_FILE_RO,
            req_opcode: 0,
            burst_complete: false,
            offset: 0,
            data: uri.as_bytes()["mftp://".len()..].to_vec(),
        };
        let replies = only_replies(handle(
            &mut r,
            apm::MavMessage::FILE_TRANSFER_PROTOCOL(apm::FILE_TRANSFER_PROTOCOL_DATA {
                target_network: 0,
                target_system: 1,
                target_component: 1,
                payload: open.encode(),
            }),
        ));
        let [apm::MavMessage::FILE_TRANSFER_PROTOCOL(f)] = replies.as_slice() else {
            panic!("one FTP reply expected, got {replies:?}")
        };
        assert_eq!((f.target_system, f.target_component), GCS);
        let reply = ftp::Packet::parse(&f.payload);
        assert_eq!(reply.opcode, ftp::op::ACK);
        let len = u32::from_le_bytes(reply.data[..4].try_into().expect("a size"));
        assert_eq!(len as usize, ftp::files::general_json().len());
    }

    /// SET_MESSAGE_INTERVAL for `id` at `interval_us`.
    fn interval(id: u32, interval_us: f32) -> apm::MavMessage {
        command_long(
            apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    /// The rate the steps ask of the requesting link for `stream`, after
    /// an ACCEPTED (`None`: back to the stream's SR_* rate).
    fn accepted_link_rate(steps: &[Routed], stream: Stream) -> Option<f64> {
        let [Routed::Reply(Msg::Std(ack_msg)), Routed::LinkRate { stream: s, hz }] = steps else {
            panic!("ACK then LinkRate expected, got {steps:?}")
        };
        assert_eq!(the_ack(ack_msg).result, apm::MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(*s, stream);
        *hz
    }

    #[test]
    fn a_message_interval_sets_the_requesting_links_rate_and_no_parameter() {
        let mut r = router();
        let attitude = apm::ATTITUDE_DATA::ID;
        let steps = handle(&mut r, interval(attitude, 40_000.0));
        assert_eq!(accepted_link_rate(&steps, Stream::Attitude), Some(25.0));
        // −1 stops the stream, 0 restores the SR_* rate, 10¹² µs is slow
        let steps = handle(&mut r, interval(attitude, -1.0));
        assert_eq!(accepted_link_rate(&steps, Stream::Attitude), Some(0.0));
        let steps = handle(&mut r, interval(attitude, 0.0));
        assert_eq!(accepted_link_rate(&steps, Stream::Attitude), None);
        let steps = handle(&mut r, interval(attitude, 1e12));
        let slow = accepted_link_rate(&steps, Stream::Attitude).expect("a rate");
        assert!((slow - 1e-6).abs() < 1e-12, "{slow}");
        assert_eq!(r.params(), ParamSet::defaults(), "no parameter changed");
    }

    #[test]
    fn a_message_interval_out_of_range_or_for_no_stream_is_denied() {
        let mut r = router();
        let denied = |steps: Vec<Routed>| {
            let replies = only_replies(steps);
            let a = the_ack(&replies[0]);
            assert_eq!(a.result, apm::MavResult::MAV_RESULT_DENIED);
            assert_eq!((a.target_system, a.target_component), GCS);
            replies.len()
        };
        // 1 µs is 10⁶ Hz, past SR_ATTITUDE's range: the ACK and why
        assert!(denied(handle(&mut r, interval(apm::ATTITUDE_DATA::ID, 1.0))) > 1);
        // HEARTBEAT has a fixed rate, PARAM_VALUE is no stream
        assert_eq!(
            denied(handle(&mut r, interval(apm::HEARTBEAT_DATA::ID, 1e5))),
            1
        );
        assert_eq!(
            denied(handle(&mut r, interval(apm::PARAM_VALUE_DATA::ID, 1e5))),
            1
        );
        assert_eq!(
            denied(handle(&mut r, interval(apm::ATTITUDE_DATA::ID, -5.0))),
            1
        );
        assert_eq!(r.params(), ParamSet::defaults(), "nothing changed");
    }

    fn setpoint(target_system: u8) -> Msg {
        Msg::Bs(backstep::MavMessage::BACKSTEP_SETPOINT(
            backstep::BACKSTEP_SETPOINT_DATA {
                time_boot_ms: 1234,
                alpha_ref: 0.1,
                beta_ref: -0.02,
                p_s_ref: 0.5,
                target_system,
                target_component: 1,
                type_mask: 0,
            },
        ))
    }

    #[test]
    fn setup_signing_is_handed_to_the_link_only_when_addressed_to_us() {
        let mut r = router();
        let setup = |target_system, target_component| {
            apm::MavMessage::SETUP_SIGNING(apm::SETUP_SIGNING_DATA {
                initial_timestamp: 7,
                target_system,
                target_component,
                secret_key: [3; 32],
            })
        };
        for (sys, comp) in [(1, 1), (0, 0), (1, 0), (0, 1)] {
            let steps = handle(&mut r, setup(sys, comp));
            let [Routed::SetupSigning(d)] = steps.as_slice() else {
                panic!("{sys}/{comp}: one SetupSigning step expected, got {steps:?}")
            };
            assert_eq!((d.initial_timestamp, d.secret_key), (7, [3; 32]));
        }
        for (sys, comp) in [(2, 1), (1, 2), (2, 0), (0, 2)] {
            let steps = handle(&mut r, setup(sys, comp));
            assert!(steps.is_empty(), "{sys}/{comp}: {steps:?}");
        }
    }

    #[test]
    fn a_setpoint_for_us_is_handed_on_stamped_with_its_arrival() {
        let mut r = router();
        let now = Instant::now();
        let steps = r.handle(from_gcs(setpoint(1)), now);
        let [Routed::Setpoint(s)] = steps.as_slice() else {
            panic!("one setpoint step expected, got {steps:?}")
        };
        assert_eq!(
            Msg::Bs(backstep::MavMessage::BACKSTEP_SETPOINT(s.data.clone())),
            setpoint(1)
        );
        assert_eq!(s.received, now);
        assert!(r.handle(from_gcs(setpoint(0)), now).len() == 1, "broadcast");
        assert!(
            r.handle(from_gcs(setpoint(2)), now).is_empty(),
            "another vehicle's"
        );
    }

    #[test]
    fn storage_commands_go_to_the_writer_and_bad_actions_are_denied() {
        let mut r = router();
        let storage = apm::MavCmd::MAV_CMD_PREFLIGHT_STORAGE;
        for action in [0u8, 1, 2] {
            let steps = handle(
                &mut r,
                command_long(storage, [f32::from(action), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            );
            assert!(
                matches!(steps.as_slice(), [Routed::Storage { action: a, from }] if *a == action && *from == GCS),
                "{steps:?}"
            );
        }
        for bad in [0.5, 3.0, -1.0] {
            let replies = only_replies(handle(
                &mut r,
                command_long(storage, [bad, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            ));
            assert_eq!(
                the_ack(&replies[0]).result,
                apm::MavResult::MAV_RESULT_DENIED
            );
        }
    }
}
