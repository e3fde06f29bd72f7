//! The ground-station link (DESIGN.md §4 "GCS link"): UDP (to the configured
//! peers, 127.0.0.1:14550 by default, and to every peer that sends to us) and
//! a TCP server (5760 by default), several clients at once, on a tokio
//! runtime in its own thread.
//!
//! Three parts, one concern each:
//! - [`transport`]: the sockets, the TCP clients and the hub that fans every
//!   outgoing message out to all of them;
//! - [`router`]: what a received message asks for (parameters, commands,
//!   setpoints, stream rates), decided without sockets or channels;
//! - [`persist`]: the `.parm` writer and MAV_CMD_PREFLIGHT_STORAGE;
//! - [`rates`]: each link's own stream rates (MAV_CMD_SET_MESSAGE_INTERVAL).
//!
//! Nothing here can block the control loop: the loop reads setpoints and
//! parameter snapshots from [`Inbox`] slots (a `try_lock` swap) and commands
//! from a bounded channel, and hands messages out with `try_send` into a
//! bounded queue. A slow TCP client has its own bounded queue and loses
//! messages (counted) instead of stalling the others; a dead one is dropped.

mod persist;
mod rates;
pub mod router;
mod transport;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc as std_mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::mpsc;

use super::dialect::{self, apm, backstep, Msg};
use super::mission::MissionPlan;
use super::streams::RateRequests;
use crate::params::ParamSet;

pub use super::signing::SigningSetup;

pub use router::{ack, autopilot_version};
pub use transport::{start, GcsLink};

/// Where the link listens and sends.
#[derive(Debug, Clone)]
pub struct GcsConfig {
    /// Local UDP address (port 0: any free port).
    pub udp_bind: SocketAddr,
    /// Peers that always get telemetry (MAVProxy's `udpin:0.0.0.0:14550`).
    pub udp_out: Vec<SocketAddr>,
    /// TCP server address; `None`: no TCP server.
    pub tcp_bind: Option<SocketAddr>,
    /// The active `.parm` file, written on every accepted change; `None`:
    /// changes are not persisted.
    pub parm_path: Option<PathBuf>,
    /// MAVLink 2 signing: the key (or none) and where key and timestamp
    /// are kept.
    pub signing: SigningSetup,
}

/// A setpoint as it arrived, stamped with the wall time of arrival (for the
/// setpoint-to-actuator latency figure).
#[derive(Debug, Clone)]
pub struct SetpointIn {
    pub data: backstep::BACKSTEP_SETPOINT_DATA,
    pub received: Instant,
}

/// A request the control loop must answer (it owns modes and arming).
#[derive(Debug, Clone, PartialEq)]
pub enum VehicleRequest {
    /// COMMAND_LONG / COMMAND_INT: command, its seven parameters and the
    /// (system, component) that sent it, whom the COMMAND_ACK addresses.
    Command {
        command: apm::MavCmd,
        params: [f32; 7],
        from: (u8, u8),
    },
    /// SET_MODE message.
    SetMode { base_mode: u8, custom_mode: u32 },
    /// MISSION_SET_CURRENT of an item the mission has.
    SetMissionCurrent(u16),
}

/// The slots the control loop polls once per step.
#[derive(Debug, Default)]
pub struct Inbox {
    setpoint: Mutex<Option<SetpointIn>>,
    manual: Mutex<Option<apm::MANUAL_CONTROL_DATA>>,
    params: Mutex<Option<ParamSet>>,
    mission: Mutex<Option<MissionPlan>>,
    link_rates: Mutex<Option<RateRequests>>,
}

impl Inbox {
    fn put<T>(slot: &Mutex<Option<T>>, v: T) {
        match slot.lock() {
            Ok(mut g) => *g = Some(v),
            Err(poisoned) => *poisoned.into_inner() = Some(v),
        }
    }

    /// Non-blocking take: a slot being written this instant is read next step.
    fn take<T>(slot: &Mutex<Option<T>>) -> Option<T> {
        slot.try_lock().ok().and_then(|mut g| g.take())
    }

    pub fn take_setpoint(&self) -> Option<SetpointIn> {
        Self::take(&self.setpoint)
    }

    pub fn take_manual(&self) -> Option<apm::MANUAL_CONTROL_DATA> {
        Self::take(&self.manual)
    }

    pub fn take_params(&self) -> Option<ParamSet> {
        Self::take(&self.params)
    }

    /// The newest uploaded (or cleared) mission.
    pub fn take_mission(&self) -> Option<MissionPlan> {
        Self::take(&self.mission)
    }

    fn put_mission(&self, m: MissionPlan) {
        Self::put(&self.mission, m);
    }

    /// The fastest stream rates the links ask for (MAV_CMD_SET_MESSAGE_INTERVAL),
    /// when they changed.
    pub fn take_link_rates(&self) -> Option<RateRequests> {
        Self::take(&self.link_rates)
    }

    fn put_link_rates(&self, r: RateRequests) {
        Self::put(&self.link_rates, r);
    }

    /// The newest setpoint replaces one the loop has not read yet.
    fn put_setpoint(&self, s: SetpointIn) {
        Self::put(&self.setpoint, s);
    }

    fn put_manual(&self, m: apm::MANUAL_CONTROL_DATA) {
        Self::put(&self.manual, m);
    }

    /// Hand a parameter set to the control loop (used at start-up and by
    /// the network side).
    pub fn put_params(&self, p: ParamSet) {
        Self::put(&self.params, p);
    }
}

/// Counters shown in SYS_STATUS and at exit.
#[derive(Debug, Default)]
pub struct LinkStats {
    pub frames_in: AtomicU64,
    pub frames_out: AtomicU64,
    /// datagrams that held no valid frame (garbage, bad CRC, truncated)
    pub bad_datagrams: AtomicU64,
    /// messages dropped because a queue was full (slow client / burst)
    pub dropped_out: AtomicU64,
    /// received frames refused by signing (unsigned, wrong signature,
    /// replayed, too old)
    pub signing_refused: AtomicU64,
    /// ground stations (UDP peers, TCP clients) heard from within
    /// [`GCS_SEEN_WINDOW`]
    pub gcs_seen: AtomicU64,
}

/// How long a ground station counts as present after its last valid frame.
pub const GCS_SEEN_WINDOW: Duration = Duration::from_secs(3);

impl LinkStats {
    /// Ground stations heard from within [`GCS_SEEN_WINDOW`].
    pub fn gcs_seen(&self) -> u64 {
        self.gcs_seen.load(Ordering::Relaxed)
    }
}

/// The control loop's end of the link.
pub struct ControlPorts {
    pub inbox: Arc<Inbox>,
    pub requests: std_mpsc::Receiver<VehicleRequest>,
    /// Telemetry: dropped when the queue is full.
    pub out: mpsc::Sender<Msg>,
    /// Answers (COMMAND_ACK, STATUSTEXT): a queue of their own that the link
    /// serves first, so a telemetry burst cannot crowd them out.
    pub replies: mpsc::Sender<Msg>,
    pub stats: Arc<LinkStats>,
}

impl ControlPorts {
    /// Queue telemetry for every GCS; never waits (a full queue drops it).
    pub fn send(&self, msg: Msg) {
        if self.out.try_send(msg).is_err() {
            self.stats.dropped_out.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Queue an answer for every GCS; never waits.
    pub fn send_reply(&self, msg: Msg) {
        if self.replies.try_send(msg).is_err() {
            self.stats.dropped_out.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A frame as a ground station (system 255, component 190) would send it.
pub fn gcs_frame(msg: &Msg, seq: u8) -> Vec<u8> {
    dialect::encode_v2_from(msg, seq, 255, 190)
}
