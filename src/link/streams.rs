//! The telemetry streams (DESIGN.md §4 "Messages out"): every message the
//! control loop sends on a schedule, with its MAVLink id and name — taken
//! from the generated message types, never written as a number — and the
//! SR_* parameter that sets its rate. The scheduler, the message builder,
//! MAV_CMD_REQUEST_MESSAGE and MAV_CMD_SET_MESSAGE_INTERVAL all read it.

use mavlink::MessageData;

use super::dialect::{apm, backstep};

/// A message the control loop streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    Heartbeat,
    SysStatus,
    Attitude,
    /// ardupilotmega AOA_SSA: the vanes' α, β in degrees
    AoaSsa,
    VfrHud,
    GlobalPositionInt,
    AttitudeTarget,
    ServoOutputRaw,
    /// the project's BACKSTEP_CONTROLLER_STATE
    ControllerState,
    /// the mission item flown to (MAVLink asks for it at 1 Hz)
    MissionCurrent,
    /// the NED frame's origin (what QGroundControl waits for on connect)
    HomePosition,
}

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamSpec {
    /// MAVLink message id
    pub id: u32,
    /// MAVLink message name
    pub name: &'static str,
    /// the parameter that sets the rate (Hz); `None`: always
    /// [`FIXED_RATE_HZ`] (HEARTBEAT, MISSION_CURRENT, HOME_POSITION)
    pub rate_param: Option<&'static str>,
}

/// The rate of the streams no parameter sets.
pub const FIXED_RATE_HZ: f64 = 1.0;

const fn row<D: MessageData>(rate_param: Option<&'static str>) -> StreamSpec {
    StreamSpec {
        id: D::ID,
        name: D::NAME,
        rate_param,
    }
}

impl Stream {
    /// Every stream, in the order the scheduler serves them.
    pub const ALL: [Stream; 11] = [
        Stream::Heartbeat,
        Stream::SysStatus,
        Stream::Attitude,
        Stream::AoaSsa,
        Stream::VfrHud,
        Stream::GlobalPositionInt,
        Stream::AttitudeTarget,
        Stream::ServoOutputRaw,
        Stream::ControllerState,
        Stream::MissionCurrent,
        Stream::HomePosition,
    ];

    /// The table.
    pub const fn spec(self) -> StreamSpec {
        match self {
            Stream::Heartbeat => row::<apm::HEARTBEAT_DATA>(None),
            Stream::SysStatus => row::<apm::SYS_STATUS_DATA>(Some("SR_SYS_STATUS")),
            Stream::Attitude => row::<apm::ATTITUDE_DATA>(Some("SR_ATTITUDE")),
            Stream::AoaSsa => row::<apm::AOA_SSA_DATA>(Some("SR_AOA_SSA")),
            Stream::VfrHud => row::<apm::VFR_HUD_DATA>(Some("SR_VFR_HUD")),
            Stream::GlobalPositionInt => row::<apm::GLOBAL_POSITION_INT_DATA>(Some("SR_GPI")),
            Stream::AttitudeTarget => row::<apm::ATTITUDE_TARGET_DATA>(Some("SR_ATT_TARGET")),
            Stream::ServoOutputRaw => row::<apm::SERVO_OUTPUT_RAW_DATA>(Some("SR_SERVO")),
            Stream::ControllerState => {
                row::<backstep::BACKSTEP_CONTROLLER_STATE_DATA>(Some("SR_CTRL_STATE"))
            }
            Stream::MissionCurrent => row::<apm::MISSION_CURRENT_DATA>(None),
            Stream::HomePosition => row::<apm::HOME_POSITION_DATA>(None),
        }
    }

    pub const fn id(self) -> u32 {
        self.spec().id
    }

    pub const fn name(self) -> &'static str {
        self.spec().name
    }

    pub const fn rate_param(self) -> Option<&'static str> {
        self.spec().rate_param
    }

    /// The rate `params` gives the stream: its SR_* parameter, or
    /// [`FIXED_RATE_HZ`].
    pub fn configured_hz(self, params: &crate::params::ParamSet) -> f64 {
        self.rate_param()
            .map_or(FIXED_RATE_HZ, |name| params.num(name))
    }

    /// The stream that sends message `id`.
    pub fn from_id(id: u32) -> Option<Stream> {
        Stream::ALL.into_iter().find(|s| s.id() == id)
    }
}

/// The ids of [`Stream::ALL`], in its order.
pub const IDS: [u32; Stream::ALL.len()] = {
    let mut ids = [0; Stream::ALL.len()];
    let mut i = 0;
    while i < ids.len() {
        ids[i] = Stream::ALL[i].id();
        i += 1;
    }
    ids
};

/// Rates asked for with MAV_CMD_SET_MESSAGE_INTERVAL, per stream, over the
/// SR_* parameters. For one link: its own rates; for the control loop: the
/// fastest any link asked for, which it produces at when that beats SR_*.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RateRequests {
    hz: Vec<(Stream, f64)>,
}

impl RateRequests {
    /// The rate asked for `s`, if any.
    pub fn get(&self, s: Stream) -> Option<f64> {
        self.hz.iter().find(|(t, _)| *t == s).map(|(_, hz)| *hz)
    }

    /// Ask `hz` for `s`; `None` withdraws the request.
    pub fn set(&mut self, s: Stream, hz: Option<f64>) {
        self.hz.retain(|(t, _)| *t != s);
        if let Some(hz) = hz {
            self.hz.push((s, hz));
        }
    }

    pub fn is_empty(&self) -> bool {
        self.hz.is_empty()
    }

    /// Per stream, the fastest rate any of `all` asks for.
    pub fn fastest<'a>(all: impl IntoIterator<Item = &'a RateRequests>) -> RateRequests {
        let mut out = RateRequests::default();
        for r in all {
            for (s, hz) in &r.hz {
                if out.get(*s).is_none_or(|have| *hz > have) {
                    out.set(*s, Some(*hz));
                }
            }
        }
        out
    }
}

/// The SR_* parameter that sets message `message_id`'s rate; `None` for a
/// message that is no stream or has a fixed rate.
pub fn rate_param(message_id: u32) -> Option<&'static str> {
    Stream::from_id(message_id)?.rate_param()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params;

    #[test]
    fn every_rate_parameter_is_a_rate_in_the_parameter_table() {
        for s in Stream::ALL {
            let Some(name) = s.rate_param() else {
                assert!(
                    matches!(
                        s,
                        Stream::Heartbeat | Stream::MissionCurrent | Stream::HomePosition
                    ),
                    "{s:?} has no rate parameter"
                );
                continue;
            };
            let i = params::index_of(name).unwrap_or_else(|| panic!("{name} not in the table"));
            assert_eq!(params::specs()[i].units, "Hz", "{name}");
        }
    }

    #[test]
    fn ids_and_rate_parameters_are_unique_and_found_again() {
        for (i, a) in Stream::ALL.iter().enumerate() {
            assert_eq!(Stream::from_id(a.id()), Some(*a));
            assert_eq!(IDS[i], a.id());
            for b in &Stream::ALL[i + 1..] {
                assert_ne!(a.id(), b.id());
                assert!(a.rate_param().is_none() || a.rate_param() != b.rate_param());
            }
        }
        assert_eq!(rate_param(apm::PARAM_VALUE_DATA::ID), None);
    }

    #[test]
    fn the_ids_are_the_wire_ids() {
        // DESIGN.md §4 names AOA_SSA's id; the project message is the
        // dialect's own.
        assert_eq!(Stream::AoaSsa.id(), 11020);
        assert!(crate::link::dialect::is_project_id(
            Stream::ControllerState.id()
        ));
        assert_eq!(Stream::ControllerState.name(), "BACKSTEP_CONTROLLER_STATE");
    }
}
