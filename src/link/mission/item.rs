//! A mission item as it travels: MISSION_ITEM_INT (and the legacy
//! MISSION_ITEM, which uploads may still use) read from and written to its
//! bytes, since the project's commands are outside the crate's `MavCmd`.

use mavlink::MessageData;

use crate::link::dialect::{apm, Msg, RawFrame};

/// MAV_FRAME_MISSION: the item is no position (its x, y are plain numbers).
pub const FRAME_MISSION: u8 = 2;

/// One mission item, whatever message carried it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionItem {
    pub seq: u16,
    /// The command id as sent (possibly not in `MavCmd`).
    pub command: u16,
    pub frame: u8,
    pub current: u8,
    pub autocontinue: u8,
    /// param1..param4
    pub params: [f32; 4],
    /// param5 (MISSION_ITEM_INT: a scaled integer; MISSION_ITEM: a float,
    /// rounded here)
    pub x: i32,
    /// param6
    pub y: i32,
    /// param7
    pub z: f32,
}

/// An item received in an upload, and whom it is for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceivedItem {
    pub item: MissionItem,
    pub target_system: u8,
    pub target_component: u8,
    pub mission_type: u8,
}

impl ReceivedItem {
    /// MISSION_ITEM_INT or MISSION_ITEM, typed or raw; `None` for any other
    /// message. Both put param1..4 at 0..16, x 16, y 20, z 24, seq 28,
    /// command 30, target system 32, component 33, frame 34, current 35,
    /// autocontinue 36, mission_type 37; MISSION_ITEM's x and y are floats.
    #[allow(deprecated)] // MISSION_ITEM: uploads from older tools
    pub fn from_msg(msg: &Msg) -> Option<ReceivedItem> {
        let frame = match msg {
            Msg::Std(apm::MavMessage::MISSION_ITEM_INT(d)) => {
                let mut p = vec![0u8; apm::MISSION_ITEM_INT_DATA::ENCODED_LEN];
                d.ser(mavlink::MavlinkVersion::V1, &mut p);
                RawFrame {
                    message_id: apm::MISSION_ITEM_INT_DATA::ID,
                    payload: p,
                }
            }
            Msg::Std(apm::MavMessage::MISSION_ITEM(d)) => {
                let mut p = vec![0u8; apm::MISSION_ITEM_DATA::ENCODED_LEN];
                d.ser(mavlink::MavlinkVersion::V1, &mut p);
                RawFrame {
                    message_id: apm::MISSION_ITEM_DATA::ID,
                    payload: p,
                }
            }
            Msg::Raw(f)
                if f.message_id == apm::MISSION_ITEM_INT_DATA::ID
                    || f.message_id == apm::MISSION_ITEM_DATA::ID =>
            {
                f.clone()
            }
            _ => return None,
        };
        let (x, y) = if frame.message_id == apm::MISSION_ITEM_DATA::ID {
            let round = |v: f32| {
                if v.is_finite() {
                    v.round() as i32
                } else {
                    i32::MAX
                }
            };
            (round(frame.f32_at(16)), round(frame.f32_at(20)))
        } else {
            (frame.u32_at(16) as i32, frame.u32_at(20) as i32)
        };
        Some(ReceivedItem {
            item: MissionItem {
                seq: frame.u16_at(28),
                command: frame.u16_at(30),
                frame: frame.u8_at(34),
                current: frame.u8_at(35),
                autocontinue: frame.u8_at(36),
                params: [0, 4, 8, 12].map(|i| frame.f32_at(i)),
                x,
                y,
                z: frame.f32_at(24),
            },
            target_system: frame.u8_at(32),
            target_component: frame.u8_at(33),
            mission_type: frame.u8_at(37),
        })
    }
}

impl MissionItem {
    /// MISSION_ITEM_INT carrying this item to `to` = (system, component).
    pub fn to_msg(&self, to: (u8, u8)) -> Msg {
        let mut p = vec![0u8; apm::MISSION_ITEM_INT_DATA::ENCODED_LEN];
        for (i, v) in self.params.iter().enumerate() {
            p[4 * i..4 * i + 4].copy_from_slice(&v.to_le_bytes());
        }
        p[16..20].copy_from_slice(&self.x.to_le_bytes());
        p[20..24].copy_from_slice(&self.y.to_le_bytes());
        p[24..28].copy_from_slice(&self.z.to_le_bytes());
        p[28..30].copy_from_slice(&self.seq.to_le_bytes());
        p[30..32].copy_from_slice(&self.command.to_le_bytes());
        p[32] = to.0;
        p[33] = to.1;
        p[34] = self.frame;
        p[35] = self.current;
        p[36] = self.autocontinue;
        p[37] = apm::MavMissionType::MAV_MISSION_TYPE_MISSION as u8;
        Msg::Raw(RawFrame {
            message_id: apm::MISSION_ITEM_INT_DATA::ID,
            payload: p,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::dialect::{decode_datagram, encode_v2};

    fn item() -> MissionItem {
        MissionItem {
            seq: 3,
            command: 42_900,
            frame: FRAME_MISSION,
            current: 0,
            autocontinue: 1,
            params: [2.0, 3.0, 1.5, -60.0],
            x: 1,
            y: 0,
            z: 2.0,
        }
    }

    #[test]
    fn an_item_with_a_project_command_survives_the_wire() {
        let sent = item();
        let bytes = encode_v2(&sent.to_msg((255, 190)), 0);
        let (frames, _) = decode_datagram(&bytes);
        let [r] = frames.as_slice() else {
            panic!("one frame expected, got {frames:?}")
        };
        let got = ReceivedItem::from_msg(&r.msg).expect("a mission item");
        assert_eq!(got.item, sent);
        assert_eq!((got.target_system, got.target_component), (255, 190));
        assert_eq!(got.mission_type, 0);
    }

    #[test]
    #[allow(deprecated)]
    fn a_legacy_mission_item_reads_as_the_same_item() {
        let m = apm::MISSION_ITEM_DATA {
            param1: 2.0,
            param2: 3.0,
            param3: 1.5,
            param4: -60.0,
            x: 1.0,
            y: 0.0,
            z: 2.0,
            seq: 3,
            command: apm::MavCmd::MAV_CMD_NAV_WAYPOINT,
            target_system: 1,
            target_component: 1,
            frame: apm::MavFrame::MAV_FRAME_MISSION,
            current: 0,
            autocontinue: 1,
            mission_type: apm::MavMissionType::MAV_MISSION_TYPE_MISSION,
        };
        let got = ReceivedItem::from_msg(&Msg::Std(apm::MavMessage::MISSION_ITEM(m)))
            .expect("a mission item");
        assert_eq!(
            got.item,
            MissionItem {
                command: apm::MavCmd::MAV_CMD_NAV_WAYPOINT as u16,
                ..item()
            }
        );
    }
}
