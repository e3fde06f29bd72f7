//! The MAVLink mission protocol, vehicle side: upload (MISSION_COUNT →
//! MISSION_REQUEST_INT … → MISSION_ITEM_INT … → MISSION_ACK), download
//! (MISSION_REQUEST_LIST → MISSION_COUNT, MISSION_REQUEST_INT or the legacy
//! MISSION_REQUEST → MISSION_ITEM_INT), MISSION_CLEAR_ALL and
//! MISSION_SET_CURRENT, for the three mission types. A mission is a list of
//! BACKSTEP_CMD_SEGMENT items ([`segment`]); geofence and rally points are
//! always empty (count 0; an upload of any is MAV_MISSION_UNSUPPORTED).
//!
//! Pure: [`MissionServer::handle`] and [`MissionServer::tick`] take the time
//! and return what to send; the GCS router calls them. An upload is
//! checked item by item as it arrives; the first bad item ends it with its
//! MISSION_ACK error, and the mission on the vehicle stays what it was until
//! a whole new one has arrived and passed (as after a lost or cancelled
//! upload). The vehicle re-requests an item that has not come within
//! [`ITEM_TIMEOUT`], [`ITEM_RETRIES`] times, then cancels the upload
//! (the mission protocol's timeouts and retries).

pub mod cli;
pub mod item;
pub mod segment;
pub mod wpl;

use std::time::{Duration, Instant};

use crate::link::dialect::{apm, Msg};
use crate::link::param_server::{addressed_to_us, statustext};

pub use item::{MissionItem, ReceivedItem};
pub use segment::{items_of, plan_of, MissionPlan, MAX_SEGMENTS, SEGMENT_COMMAND};

/// How long the vehicle waits for a requested item before asking again.
pub const ITEM_TIMEOUT: Duration = Duration::from_millis(1500);
/// How many times it asks again before it cancels the upload.
pub const ITEM_RETRIES: u8 = 5;

/// What the link does for a mission message.
#[derive(Debug, Clone, PartialEq)]
pub enum MissionOut {
    /// Send to the ground stations.
    Reply(Msg),
    /// A new mission (possibly empty) for the control loop.
    Plan(MissionPlan),
    /// MISSION_SET_CURRENT of a valid item, for the control loop (which
    /// answers MISSION_CURRENT).
    SetCurrent(u16),
}

/// An upload in progress.
#[derive(Debug, Clone)]
struct Upload {
    /// (system, component) of the uploading ground station
    from: (u8, u8),
    count: u16,
    items: Vec<MissionItem>,
    builder: segment::PlanBuilder,
    requested_at: Instant,
    retries: u8,
}

/// The vehicle's mission and the transfer in progress.
#[derive(Debug, Clone, Default)]
pub struct MissionServer {
    items: Vec<MissionItem>,
    upload: Option<Upload>,
    /// The sender and last seq of the upload that just completed: its last
    /// item sent again (our ACK was lost) is answered with the ACK again.
    completed: Option<((u8, u8), u16)>,
}

type MissionType = apm::MavMissionType;
type Result_ = apm::MavMissionResult;

impl MissionServer {
    /// The stored mission's items.
    pub fn items(&self) -> &[MissionItem] {
        &self.items
    }

    /// The mission's id (MISSION_COUNT / MISSION_ACK `opaque_id`): a hash of
    /// its items, 0 for no mission, so that a ground station's cached copy
    /// is known to be current.
    pub fn opaque_id(&self) -> u32 {
        if self.items.is_empty() {
            return 0;
        }
        // FNV-1a over the items' fields
        let mut h: u32 = 0x811c_9dc5;
        let mut eat = |bytes: &[u8]| {
            for b in bytes {
                h = (h ^ u32::from(*b)).wrapping_mul(0x0100_0193);
            }
        };
        for it in &self.items {
            eat(&it.command.to_le_bytes());
            eat(&[it.frame, it.autocontinue]);
            for p in it.params {
                eat(&p.to_le_bytes());
            }
            eat(&it.x.to_le_bytes());
            eat(&it.y.to_le_bytes());
            eat(&it.z.to_le_bytes());
        }
        h.max(1)
    }

    /// The steps for `msg` from `from` at `now`; `None`: not a mission
    /// message for this vehicle.
    #[allow(deprecated)] // MISSION_REQUEST: older ground stations
    pub fn handle(&mut self, msg: &Msg, from: (u8, u8), now: Instant) -> Option<Vec<MissionOut>> {
        if let Some(r) = ReceivedItem::from_msg(msg) {
            if !addressed_to_us(r.target_system, r.target_component) {
                return None;
            }
            return Some(self.on_item(r, from, now));
        }
        let Msg::Std(m) = msg else {
            return None;
        };
        use apm::MavMessage as M;
        Some(match m {
            M::MISSION_COUNT(c) if addressed_to_us(c.target_system, c.target_component) => {
                self.on_count(c.count, c.mission_type, from, now)
            }
            M::MISSION_REQUEST_LIST(l) if addressed_to_us(l.target_system, l.target_component) => {
                let count = if l.mission_type == MissionType::MAV_MISSION_TYPE_MISSION {
                    self.items.len() as u16
                } else {
                    0
                };
                vec![reply(apm::MavMessage::MISSION_COUNT(
                    apm::MISSION_COUNT_DATA {
                        count,
                        target_system: from.0,
                        target_component: from.1,
                        mission_type: l.mission_type,
                        opaque_id: if count > 0 { self.opaque_id() } else { 0 },
                    },
                ))]
            }
            M::MISSION_REQUEST_INT(r) if addressed_to_us(r.target_system, r.target_component) => {
                self.on_request(r.seq, r.mission_type, from)
            }
            M::MISSION_REQUEST(r) if addressed_to_us(r.target_system, r.target_component) => {
                self.on_request(r.seq, r.mission_type, from)
            }
            M::MISSION_CLEAR_ALL(c) if addressed_to_us(c.target_system, c.target_component) => {
                self.on_clear(c.mission_type, from)
            }
            M::MISSION_SET_CURRENT(s) if addressed_to_us(s.target_system, s.target_component) => {
                if usize::from(s.seq) < self.items.len() {
                    vec![MissionOut::SetCurrent(s.seq)]
                } else {
                    texts(&format!(
                        "mission item {} does not exist ({} items)",
                        s.seq,
                        self.items.len()
                    ))
                }
            }
            M::MISSION_ACK(a) if addressed_to_us(a.target_system, a.target_component) => {
                // A ground station ends its upload with an error ACK
                // (OPERATION_CANCELLED); after a download its ACCEPTED
                // needs no answer.
                if a.mavtype != Result_::MAV_MISSION_ACCEPTED
                    && self.upload.as_ref().is_some_and(|u| u.from == from)
                {
                    self.upload = None;
                }
                Vec::new()
            }
            _ => return None,
        })
    }

    /// Re-requests an overdue item, or gives up on the upload.
    pub fn tick(&mut self, now: Instant) -> Vec<MissionOut> {
        let Some(u) = &mut self.upload else {
            return Vec::new();
        };
        if now.saturating_duration_since(u.requested_at) < ITEM_TIMEOUT {
            return Vec::new();
        }
        if u.retries >= ITEM_RETRIES {
            let from = u.from;
            self.upload = None;
            let mut out = vec![ack(
                from,
                MissionType::MAV_MISSION_TYPE_MISSION,
                Result_::MAV_MISSION_OPERATION_CANCELLED,
                0,
            )];
            out.extend(texts("mission upload timed out: previous mission kept"));
            return out;
        }
        u.retries += 1;
        u.requested_at = now;
        vec![request(u.from, u.items.len() as u16)]
    }

    fn on_count(
        &mut self,
        count: u16,
        mission_type: MissionType,
        from: (u8, u8),
        now: Instant,
    ) -> Vec<MissionOut> {
        if let Some(u) = &self.upload {
            if u.from != from {
                let mut out = vec![ack(from, mission_type, Result_::MAV_MISSION_DENIED, 0)];
                out.extend(texts("mission upload refused: another one in progress"));
                return out;
            }
        }
        self.completed = None;
        if mission_type != MissionType::MAV_MISSION_TYPE_MISSION {
            // no geofence, no rally points: an empty list is what we have
            let result = if count == 0 {
                Result_::MAV_MISSION_ACCEPTED
            } else {
                Result_::MAV_MISSION_UNSUPPORTED
            };
            return vec![ack(from, mission_type, result, 0)];
        }
        // a new count from the same sender starts its upload over
        self.upload = None;
        if count == 0 {
            return self.commit(Vec::new(), MissionPlan::default(), from);
        }
        if count > MAX_SEGMENTS {
            let mut out = vec![ack(from, mission_type, Result_::MAV_MISSION_NO_SPACE, 0)];
            out.extend(texts(&format!(
                "mission of {count} items refused: at most {MAX_SEGMENTS}"
            )));
            return out;
        }
        self.upload = Some(Upload {
            from,
            count,
            items: Vec::with_capacity(usize::from(count)),
            builder: segment::PlanBuilder::default(),
            requested_at: now,
            retries: 0,
        });
        vec![request(from, 0)]
    }

    fn on_item(&mut self, r: ReceivedItem, from: (u8, u8), now: Instant) -> Vec<MissionOut> {
        let mission = MissionType::MAV_MISSION_TYPE_MISSION;
        let Some(u) = self.upload.as_mut().filter(|u| u.from == from) else {
            if self.completed == Some((from, r.item.seq)) {
                return vec![ack(
                    from,
                    mission,
                    Result_::MAV_MISSION_ACCEPTED,
                    self.opaque_id(),
                )];
            }
            return vec![ack(from, mission, Result_::MAV_MISSION_INVALID_SEQUENCE, 0)];
        };
        let expected = u.items.len() as u16;
        if r.item.seq < expected {
            // a copy of one we have (our next request crossed it): ignored
            return Vec::new();
        }
        let refused = |result: Result_, reason: String| {
            let mut out = vec![ack(from, mission, result, 0)];
            out.extend(texts(&format!(
                "mission item {}: {reason}; previous mission kept",
                r.item.seq
            )));
            out
        };
        if r.item.seq > expected || r.mission_type != mission as u8 {
            self.upload = None;
            return refused(
                Result_::MAV_MISSION_INVALID_SEQUENCE,
                format!("expected item {expected} of the mission"),
            );
        }
        if let Err(e) = u.builder.push(&r.item) {
            self.upload = None;
            return refused(e.result, e.reason);
        }
        u.items.push(r.item);
        u.requested_at = now;
        u.retries = 0;
        if u.items.len() < usize::from(u.count) {
            return vec![request(from, u.items.len() as u16)];
        }
        let Some(done) = self.upload.take() else {
            return Vec::new();
        };
        let last = done.count - 1;
        let plan = done.builder.finish();
        let mut out = self.commit(done.items, plan, from);
        self.completed = Some((from, last));
        out.extend(
            statustext(
                apm::MavSeverity::MAV_SEVERITY_INFO,
                &format!("mission of {} segments accepted", done.count),
            )
            .into_iter()
            .map(MissionOut::Reply),
        );
        out
    }

    /// `items` become the mission; the ACK carries its id.
    fn commit(
        &mut self,
        items: Vec<MissionItem>,
        plan: MissionPlan,
        to: (u8, u8),
    ) -> Vec<MissionOut> {
        self.items = items;
        for (i, it) in self.items.iter_mut().enumerate() {
            it.seq = i as u16;
        }
        vec![
            ack(
                to,
                MissionType::MAV_MISSION_TYPE_MISSION,
                Result_::MAV_MISSION_ACCEPTED,
                self.opaque_id(),
            ),
            MissionOut::Plan(plan),
        ]
    }

    fn on_request(&self, seq: u16, mission_type: MissionType, from: (u8, u8)) -> Vec<MissionOut> {
        let item = (mission_type == MissionType::MAV_MISSION_TYPE_MISSION)
            .then(|| self.items.get(usize::from(seq)))
            .flatten();
        match item {
            Some(it) => vec![MissionOut::Reply(it.to_msg(from))],
            None => vec![ack(
                from,
                mission_type,
                Result_::MAV_MISSION_INVALID_SEQUENCE,
                0,
            )],
        }
    }

    fn on_clear(&mut self, mission_type: MissionType, from: (u8, u8)) -> Vec<MissionOut> {
        match mission_type {
            MissionType::MAV_MISSION_TYPE_MISSION | MissionType::MAV_MISSION_TYPE_ALL => {
                if self.upload.as_ref().is_some_and(|u| u.from == from) {
                    self.upload = None;
                }
                self.completed = None;
                let mut out = self.commit(Vec::new(), MissionPlan::default(), from);
                if let Some(MissionOut::Reply(Msg::Std(apm::MavMessage::MISSION_ACK(a)))) =
                    out.first_mut()
                {
                    a.mission_type = mission_type;
                }
                out
            }
            _ => vec![ack(from, mission_type, Result_::MAV_MISSION_ACCEPTED, 0)],
        }
    }
}

fn reply(m: apm::MavMessage) -> MissionOut {
    MissionOut::Reply(Msg::Std(m))
}

fn texts(text: &str) -> Vec<MissionOut> {
    statustext(apm::MavSeverity::MAV_SEVERITY_WARNING, text)
        .into_iter()
        .map(MissionOut::Reply)
        .collect()
}

fn ack(to: (u8, u8), mission_type: MissionType, result: Result_, opaque_id: u32) -> MissionOut {
    reply(apm::MavMessage::MISSION_ACK(apm::MISSION_ACK_DATA {
        target_system: to.0,
        target_component: to.1,
        mavtype: result,
        mission_type,
        opaque_id,
    }))
}

fn request(to: (u8, u8), seq: u16) -> MissionOut {
    reply(apm::MavMessage::MISSION_REQUEST_INT(
        apm::MISSION_REQUEST_INT_DATA {
            seq,
            target_system: to.0,
            target_component: to.1,
            mission_type: MissionType::MAV_MISSION_TYPE_MISSION,
        },
    ))
}

#[cfg(test)]
mod tests;
