//! The ground-station link (DESIGN.md §4 "GCS link"): UDP (to the configured
//! peers, 127.0.0.1:14550 by default, and to every peer that sends to us) and
//! a TCP server (5760 by default), several clients at once, on a tokio
//! runtime in its own thread.
//!
//! Nothing here can block the control loop: the loop reads setpoints and
//! parameter snapshots from [`Inbox`] slots (a `try_lock` swap) and commands
//! from a bounded channel, and hands messages out with `try_send` into a
//! bounded queue. A slow TCP client has its own bounded queue and loses
//! messages (counted) instead of stalling the others; a dead one is dropped.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc as std_mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::io::AsyncWriteExt;
use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::{mpsc, oneshot};

use super::dialect::{
    self, apm, backstep, command_ack_raw, decode_datagram, Msg, RawCommand, Received, SYSTEM_ID,
};
use super::param_server::{addressed_to_us, statustext, ParamAction, ParamServer, SetOutcome};
use crate::params::{self, ParamSet};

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
}

/// A setpoint as it arrived, stamped with the wall time of arrival (for the
/// setpoint-to-actuator latency figure).
#[derive(Debug, Clone)]
pub struct SetpointIn {
    pub data: backstep::BACKSTEP_SETPOINT_DATA,
    pub received: Instant,
}

/// A request the control loop must answer (it owns modes and arming).
#[derive(Debug, Clone)]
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
}

/// The slots the control loop polls once per step.
#[derive(Debug, Default)]
pub struct Inbox {
    setpoint: Mutex<Option<SetpointIn>>,
    manual: Mutex<Option<apm::MANUAL_CONTROL_DATA>>,
    params: Mutex<Option<ParamSet>>,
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
    /// ground stations (UDP peers, TCP clients) heard from within
    /// [`GCS_SEEN_WINDOW`]
    pub gcs_seen: AtomicU64,
}

/// How long a ground station counts as present after its last valid frame.
pub const GCS_SEEN_WINDOW: Duration = Duration::from_secs(3);

/// A PARAM_REQUEST_LIST this soon after the last one is already answered by
/// the list just queued (every GCS gets every message): a burst of them
/// must not flood the answer queue and crowd out other replies.
const LIST_COALESCE: Duration = Duration::from_millis(250);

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

/// A running GCS link.
pub struct GcsLink {
    pub udp_addr: SocketAddr,
    pub tcp_addr: Option<SocketAddr>,
    pub stats: Arc<LinkStats>,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl GcsLink {
    /// Stops the link and joins its thread.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for GcsLink {
    fn drop(&mut self) {
        self.shutdown();
    }
}

const OUT_QUEUE: usize = 4096;
const CLIENT_QUEUE: usize = 1024;
const REQUEST_QUEUE: usize = 64;
const MAX_UDP_PEERS: usize = 16;

/// Binds the sockets and starts the link thread.
///
/// # Errors
/// A socket cannot be bound.
pub fn start(cfg: GcsConfig, params: ParamSet) -> std::io::Result<(GcsLink, ControlPorts)> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("gcs-link")
        .enable_all()
        .build()?;
    let (udp, tcp) = runtime.block_on(async {
        let udp = UdpSocket::bind(cfg.udp_bind).await?;
        let tcp = match cfg.tcp_bind {
            Some(a) => Some(TcpListener::bind(a).await?),
            None => None,
        };
        Ok::<_, std::io::Error>((udp, tcp))
    })?;
    let udp_addr = udp.local_addr()?;
    let tcp_addr = tcp.as_ref().map(TcpListener::local_addr).transpose()?;

    let inbox = Arc::new(Inbox::default());
    let stats = Arc::new(LinkStats::default());
    let (out_tx, out_rx) = mpsc::channel(OUT_QUEUE);
    let (reply_tx, reply_rx) = mpsc::channel(OUT_QUEUE);
    let (req_tx, req_rx) = std_mpsc::sync_channel(REQUEST_QUEUE);
    let (stop_tx, stop_rx) = oneshot::channel();

    let hub = Hub {
        udp: Arc::new(udp),
        peers: cfg.udp_out.clone(),
        clients: Vec::new(),
        seq: 0,
        stats: stats.clone(),
        seen: HashMap::new(),
    };
    let router = Router {
        server: Arc::new(Mutex::new(ParamServer::new(params))),
        inbox: inbox.clone(),
        requests: req_tx,
        out: reply_tx.clone(),
        parm_path: cfg.parm_path.clone(),
        persist: None,
        last_list: None,
    };
    let thread = std::thread::Builder::new()
        .name("gcs-link".into())
        .spawn(move || {
            runtime.block_on(async move {
                tokio::select! {
                    () = run(hub, router, tcp, out_rx, reply_rx) => {}
                    _ = stop_rx => {}
                }
            });
            runtime.shutdown_background();
        })?;
    let ports = ControlPorts {
        inbox,
        requests: req_rx,
        out: out_tx,
        replies: reply_tx,
        stats: stats.clone(),
    };
    Ok((
        GcsLink {
            udp_addr,
            tcp_addr,
            stats,
            stop: Some(stop_tx),
            thread: Some(thread),
        },
        ports,
    ))
}

struct Client {
    tx: mpsc::Sender<Arc<[u8]>>,
}

/// Who sent a frame: a UDP peer or a TCP client (by connection number).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Source {
    Udp(SocketAddr),
    Tcp(u64),
}

struct Hub {
    udp: Arc<UdpSocket>,
    peers: Vec<SocketAddr>,
    clients: Vec<Client>,
    seq: u8,
    stats: Arc<LinkStats>,
    /// Last valid frame per source (the link state on the status line).
    seen: HashMap<Source, Instant>,
}

impl Hub {
    fn fan_out(&mut self, msg: &Msg) {
        let bytes: Arc<[u8]> = dialect::encode_v2(msg, self.seq).into();
        self.seq = self.seq.wrapping_add(1);
        self.stats.frames_out.fetch_add(1, Ordering::Relaxed);
        for peer in &self.peers {
            // try_send_to never waits: a full socket buffer drops the frame.
            if self.udp.try_send_to(&bytes, *peer).is_err() {
                self.stats.dropped_out.fetch_add(1, Ordering::Relaxed);
            }
        }
        let stats = &self.stats;
        self.clients.retain(|c| match c.tx.try_send(bytes.clone()) {
            Ok(()) => true,
            Err(mpsc::error::TrySendError::Full(_)) => {
                stats.dropped_out.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(mpsc::error::TrySendError::Closed(_)) => false,
        });
    }

    /// Records a valid frame from `src` and refreshes [`LinkStats::gcs_seen`].
    fn heard(&mut self, src: Source) {
        self.seen.insert(src, Instant::now());
        self.refresh_seen();
    }

    fn refresh_seen(&mut self) {
        let now = Instant::now();
        self.seen
            .retain(|_, t| now.saturating_duration_since(*t) <= GCS_SEEN_WINDOW);
        self.stats
            .gcs_seen
            .store(self.seen.len() as u64, Ordering::Relaxed);
    }

    fn learn_peer(&mut self, peer: SocketAddr) {
        if !self.peers.contains(&peer) {
            if self.peers.len() >= MAX_UDP_PEERS {
                self.peers.remove(0);
            }
            self.peers.push(peer);
        }
    }
}

async fn run(
    mut hub: Hub,
    mut router: Router,
    tcp: Option<TcpListener>,
    mut out_rx: mpsc::Receiver<Msg>,
    mut reply_rx: mpsc::Receiver<Msg>,
) {
    let (client_in_tx, mut client_in_rx) = mpsc::channel::<(u64, Received)>(1024);
    let mut next_client = 0u64;
    let mut tick = tokio::time::interval(Duration::from_millis(500));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let (persist_tx, persist_rx) = mpsc::channel::<PersistJob>(256);
    router.persist = Some(persist_tx);
    tokio::spawn(persister(persist_rx, router.clone_handles()));
    let udp = hub.udp.clone();
    let mut buf = vec![0u8; 65_536];
    loop {
        tokio::select! {
            // Unbiased: a telemetry burst (lockstep runs produce thousands of
            // messages per wall second) must not starve the inputs, nor a
            // flood of input the output.
            Some(msg) = reply_rx.recv() => {
                hub.fan_out(&msg);
                while let Ok(m) = reply_rx.try_recv() {
                    hub.fan_out(&m);
                }
            }
            Some(msg) = out_rx.recv() => {
                hub.fan_out(&msg);
                // Answers first, then a bounded batch of what is queued.
                while let Ok(m) = reply_rx.try_recv() {
                    hub.fan_out(&m);
                }
                for _ in 0..64 {
                    match out_rx.try_recv() {
                        Ok(m) => hub.fan_out(&m),
                        Err(_) => break,
                    }
                }
            }
            r = udp.recv_from(&mut buf) => {
                // Errors (e.g. ICMP port unreachable echoed by the kernel) are
                // not fatal for a UDP server.
                if let Ok((n, peer)) = r {
                    let (frames, _) = decode_datagram(&buf[..n]);
                    if frames.is_empty() {
                        hub.stats.bad_datagrams.fetch_add(1, Ordering::Relaxed);
                    } else {
                        hub.learn_peer(peer);
                        hub.heard(Source::Udp(peer));
                    }
                    for f in frames {
                        hub.stats.frames_in.fetch_add(1, Ordering::Relaxed);
                        router.route(f);
                    }
                }
            }
            Some((client, r)) = client_in_rx.recv() => {
                hub.stats.frames_in.fetch_add(1, Ordering::Relaxed);
                hub.heard(Source::Tcp(client));
                router.route(r);
            }
            a = accept(tcp.as_ref()) => {
                if let Some(stream) = a {
                    let (tx, rx) = mpsc::channel(CLIENT_QUEUE);
                    hub.clients.push(Client { tx });
                    let id = next_client;
                    next_client += 1;
                    tokio::spawn(serve_client(stream, id, rx, client_in_tx.clone()));
                }
            }
            _ = tick.tick() => hub.refresh_seen(),
        }
    }
}

async fn accept(l: Option<&TcpListener>) -> Option<tokio::net::TcpStream> {
    match l {
        Some(l) => l.accept().await.ok().map(|(s, _)| s),
        None => std::future::pending().await,
    }
}

async fn serve_client(
    stream: tokio::net::TcpStream,
    id: u64,
    mut rx: mpsc::Receiver<Arc<[u8]>>,
    to_router: mpsc::Sender<(u64, Received)>,
) {
    let _ = stream.set_nodelay(true);
    let (read_half, mut write_half) = stream.into_split();
    let writer = tokio::spawn(async move {
        while let Some(bytes) = rx.recv().await {
            if write_half.write_all(&bytes).await.is_err() {
                break;
            }
        }
    });
    let mut reader = mavlink::AsyncMavlinkReader::new(read_half);
    loop {
        match dialect::read_one_async(&mut reader).await {
            Ok(Some(r)) => {
                if to_router.send((id, r)).await.is_err() {
                    break;
                }
            }
            Ok(None) => {}
            Err(_) => break,
        }
    }
    writer.abort();
}

enum PersistJob {
    /// Write `params`, then send `replies`.
    Save { params: ParamSet, replies: Vec<Msg> },
    /// MAV_CMD_PREFLIGHT_STORAGE param1: 0 load, 1 save, 2 reset; the ACK
    /// goes to `from`.
    Storage { action: u8, from: (u8, u8) },
}

#[derive(Clone)]
struct RouterHandles {
    server: Arc<Mutex<ParamServer>>,
    inbox: Arc<Inbox>,
    out: mpsc::Sender<Msg>,
    parm_path: Option<PathBuf>,
}

/// Serial writer of the `.parm` file: a reply that says "accepted" goes out
/// only once the file holds the value.
async fn persister(mut rx: mpsc::Receiver<PersistJob>, h: RouterHandles) {
    while let Some(job) = rx.recv().await {
        match job {
            PersistJob::Save { params, replies } => {
                if let Err(e) = save(&h.parm_path, params).await {
                    for m in statustext(
                        apm::MavSeverity::MAV_SEVERITY_ERROR,
                        &format!("param save failed: {e}"),
                    ) {
                        send_now(&h.out, m).await;
                    }
                }
                for m in replies {
                    send_now(&h.out, m).await;
                }
            }
            PersistJob::Storage { action, from } => {
                let (result, text) = storage(&h, action).await;
                let reply = ack(apm::MavCmd::MAV_CMD_PREFLIGHT_STORAGE, result, from);
                send_now(&h.out, reply).await;
                for m in statustext(apm::MavSeverity::MAV_SEVERITY_INFO, &text) {
                    send_now(&h.out, m).await;
                }
            }
        }
    }
}

async fn save(path: &Option<PathBuf>, params: ParamSet) -> Result<(), String> {
    let Some(path) = path.clone() else {
        return Ok(());
    };
    tokio::task::spawn_blocking(move || params.save_parm_atomic(&path))
        .await
        .map_err(|e| e.to_string())?
        .map_err(|e| e.to_string())
}

fn current(h: &RouterHandles) -> ParamSet {
    match h.server.lock() {
        Ok(s) => s.params().clone(),
        Err(p) => p.into_inner().params().clone(),
    }
}

fn replace(h: &RouterHandles, p: ParamSet) {
    match h.server.lock() {
        Ok(mut s) => s.replace(p.clone()),
        Err(poisoned) => poisoned.into_inner().replace(p.clone()),
    }
    h.inbox.put_params(p);
}

async fn storage(h: &RouterHandles, action: u8) -> (apm::MavResult, String) {
    match action {
        0 => {
            let Some(path) = h.parm_path.clone() else {
                return (
                    apm::MavResult::MAV_RESULT_DENIED,
                    "no parameter file".into(),
                );
            };
            let shown = path.display().to_string();
            match tokio::task::spawn_blocking(move || ParamSet::load_parm(&path)).await {
                Ok(Ok(p)) => {
                    replace(h, p);
                    (
                        apm::MavResult::MAV_RESULT_ACCEPTED,
                        format!("params loaded from {shown}"),
                    )
                }
                Ok(Err(e)) => (
                    apm::MavResult::MAV_RESULT_FAILED,
                    format!("param load failed: {e}"),
                ),
                Err(e) => (
                    apm::MavResult::MAV_RESULT_FAILED,
                    format!("param load failed: {e}"),
                ),
            }
        }
        1 => match save(&h.parm_path, current(h)).await {
            Ok(()) => (apm::MavResult::MAV_RESULT_ACCEPTED, "params saved".into()),
            Err(e) => (
                apm::MavResult::MAV_RESULT_FAILED,
                format!("param save failed: {e}"),
            ),
        },
        2 => {
            let d = ParamSet::defaults();
            replace(h, d.clone());
            match save(&h.parm_path, d).await {
                Ok(()) => (
                    apm::MavResult::MAV_RESULT_ACCEPTED,
                    "params reset to defaults".into(),
                ),
                Err(e) => (
                    apm::MavResult::MAV_RESULT_FAILED,
                    format!("param save failed: {e}"),
                ),
            }
        }
        _ => (
            apm::MavResult::MAV_RESULT_DENIED,
            format!("PREFLIGHT_STORAGE param1={action} not supported"),
        ),
    }
}

async fn send_now(out: &mpsc::Sender<Msg>, m: Msg) {
    let _ = out.send(m).await;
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
                | apm::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
            flight_sw_version,
            uid: 0xB5_0001,
            ..apm::AUTOPILOT_VERSION_DATA::default()
        },
    ))
}

/// The SR_* parameter that sets a message's rate.
pub fn rate_param(message_id: u32) -> Option<&'static str> {
    Some(match message_id {
        1 => "SR_SYS_STATUS",
        30 => "SR_ATTITUDE",
        11020 => "SR_AOA_SSA",
        74 => "SR_VFR_HUD",
        33 => "SR_GPI",
        83 => "SR_ATT_TARGET",
        36 => "SR_SERVO",
        42901 => "SR_CTRL_STATE",
        _ => return None,
    })
}

struct Router {
    server: Arc<Mutex<ParamServer>>,
    inbox: Arc<Inbox>,
    requests: std_mpsc::SyncSender<VehicleRequest>,
    out: mpsc::Sender<Msg>,
    parm_path: Option<PathBuf>,
    persist: Option<mpsc::Sender<PersistJob>>,
    /// When the last PARAM_REQUEST_LIST was answered (see [`LIST_COALESCE`]).
    last_list: Option<Instant>,
}

impl Router {
    fn clone_handles(&self) -> RouterHandles {
        RouterHandles {
            server: self.server.clone(),
            inbox: self.inbox.clone(),
            out: self.out.clone(),
            parm_path: self.parm_path.clone(),
        }
    }

    fn reply(&self, msgs: Vec<Msg>) {
        for m in msgs {
            // The router runs on the hub's task: waiting here would deadlock
            // the hub, so a full queue drops (counted by the hub's peers).
            let _ = self.out.try_send(m);
        }
    }

    fn persist(&self, job: PersistJob) {
        if let Some(p) = &self.persist {
            if p.try_send(job).is_err() {
                self.reply(statustext(
                    apm::MavSeverity::MAV_SEVERITY_ERROR,
                    "param change not saved: writer busy",
                ));
            }
        }
    }

    #[allow(deprecated)] // SET_MODE: MAVProxy still sends it
    fn route(&mut self, r: Received) {
        let sender = (
            u8::try_from(r.header.system_id).unwrap_or(0),
            r.header.component_id,
        );
        if let Msg::Std(apm::MavMessage::PARAM_REQUEST_LIST(l)) = &r.msg {
            if addressed_to_us(l.target_system, l.target_component) {
                let now = Instant::now();
                if self
                    .last_list
                    .is_some_and(|t| now.saturating_duration_since(t) < LIST_COALESCE)
                {
                    return;
                }
                self.last_list = Some(now);
            }
        }
        let action = match self.server.lock() {
            Ok(s) => s.handle_from(&r.msg, sender),
            Err(p) => p.into_inner().handle_from(&r.msg, sender),
        };
        if let Some(action) = action {
            match action {
                ParamAction::Reply(msgs) => self.reply(msgs),
                ParamAction::Set(SetOutcome::Accepted { params, reply }) => {
                    self.accept_params(params, vec![*reply]);
                }
                ParamAction::Set(SetOutcome::Refused { replies, reason }) => {
                    tracing::warn!("param set refused: {reason}");
                    self.reply(replies);
                }
            }
            return;
        }
        match r.msg {
            Msg::Bs(backstep::MavMessage::BACKSTEP_SETPOINT(sp))
                if addressed_to_us(sp.target_system, sp.target_component) =>
            {
                Inbox::put(
                    &self.inbox.setpoint,
                    SetpointIn {
                        data: sp,
                        received: Instant::now(),
                    },
                );
            }
            Msg::Std(apm::MavMessage::MANUAL_CONTROL(m))
                if m.target == 0 || m.target == SYSTEM_ID =>
            {
                Inbox::put(&self.inbox.manual, m);
            }
            Msg::Std(apm::MavMessage::SET_MODE(m)) if m.target_system == SYSTEM_ID => {
                self.forward(
                    VehicleRequest::SetMode {
                        base_mode: m.base_mode.bits(),
                        custom_mode: m.custom_mode,
                    },
                    None,
                );
            }
            Msg::Std(apm::MavMessage::COMMAND_LONG(c))
                if addressed_to_us(c.target_system, c.target_component) =>
            {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                self.command(c.command, p, sender);
            }
            Msg::Std(apm::MavMessage::COMMAND_INT(c))
                if addressed_to_us(c.target_system, c.target_component) =>
            {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                self.command(c.command, p, sender);
            }
            Msg::Raw(f) => {
                // A COMMAND_LONG / COMMAND_INT the typed decode refused: a
                // command id outside MavCmd (or, COMMAND_INT, an unknown
                // frame). Answered with the id as sent; one for another
                // system or component is not ours to answer.
                let Some(c) = RawCommand::from_frame(&f) else {
                    return;
                };
                if !addressed_to_us(c.target_system, c.target_component) {
                    return;
                }
                let known = <apm::MavCmd as num_traits::FromPrimitive>::from_u16(c.command);
                let result = if known.is_some() {
                    apm::MavResult::MAV_RESULT_DENIED
                } else {
                    apm::MavResult::MAV_RESULT_UNSUPPORTED
                };
                tracing::debug!("command {} answered {result:?}", c.command);
                self.reply(vec![command_ack_raw(c.command, result, sender.0, sender.1)]);
            }
            _ => {}
        }
    }

    fn accept_params(&mut self, params: ParamSet, replies: Vec<Msg>) {
        match self.server.lock() {
            Ok(mut s) => s.replace(params.clone()),
            Err(p) => p.into_inner().replace(params.clone()),
        }
        self.inbox.put_params(params.clone());
        self.persist(PersistJob::Save { params, replies });
    }

    /// Hand `req` to the control loop; a full queue answers the command
    /// `ack_to` = (command, its sender), if any, TEMPORARILY_REJECTED.
    fn forward(&self, req: VehicleRequest, ack_to: Option<(apm::MavCmd, (u8, u8))>) {
        if self.requests.try_send(req).is_err() {
            if let Some((c, from)) = ack_to {
                self.reply(vec![ack(
                    c,
                    apm::MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                    from,
                )]);
            }
        }
    }

    #[allow(deprecated)]
    fn command(&mut self, command: apm::MavCmd, p: [f32; 7], from: (u8, u8)) {
        use apm::MavCmd as C;
        use apm::MavResult as R;
        match command {
            C::MAV_CMD_DO_SET_MODE
            | C::MAV_CMD_COMPONENT_ARM_DISARM
            | C::MAV_CMD_DO_CHANGE_SPEED => {
                self.forward(
                    VehicleRequest::Command {
                        command,
                        params: p,
                        from,
                    },
                    Some((command, from)),
                );
            }
            C::MAV_CMD_REQUEST_MESSAGE => {
                if p[0] == 148.0 {
                    self.reply(vec![
                        autopilot_version(),
                        ack(command, R::MAV_RESULT_ACCEPTED, from),
                    ]);
                } else {
                    self.forward(
                        VehicleRequest::Command {
                            command,
                            params: p,
                            from,
                        },
                        Some((command, from)),
                    );
                }
            }
            C::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.reply(vec![
                    autopilot_version(),
                    ack(command, R::MAV_RESULT_ACCEPTED, from),
                ]);
            }
            C::MAV_CMD_PREFLIGHT_STORAGE => {
                let action = p[0];
                if action.fract() == 0.0 && (0.0..=2.0).contains(&action) {
                    self.persist(PersistJob::Storage {
                        action: action as u8,
                        from,
                    });
                } else {
                    self.reply(vec![ack(command, R::MAV_RESULT_DENIED, from)]);
                }
            }
            C::MAV_CMD_SET_MESSAGE_INTERVAL => self.set_interval(p, from),
            _ => self.reply(vec![ack(command, R::MAV_RESULT_UNSUPPORTED, from)]),
        }
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL sets the message's SR_* parameter, so the
    /// parameter and the actual rate never disagree.
    fn set_interval(&mut self, p: [f32; 7], from: (u8, u8)) {
        use apm::MavResult as R;
        let command = apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL;
        let id = p[0];
        let interval_us = p[1];
        let name = (id.fract() == 0.0 && id >= 0.0)
            .then(|| rate_param(id as u32))
            .flatten();
        let Some(name) = name else {
            self.reply(vec![ack(command, R::MAV_RESULT_DENIED, from)]);
            return;
        };
        let hz = if interval_us == -1.0 {
            Some(0.0)
        } else if interval_us == 0.0 {
            params::index_of(name).map(|i| params::specs()[i].default)
        } else if interval_us.is_finite() && interval_us > 0.0 {
            Some(1e6 / interval_us)
        } else {
            None
        };
        let mut next = current(&self.clone_handles());
        match hz.map(|hz| next.set(name, hz)) {
            Some(Ok(i)) => {
                let reply = ParamServer::new(next.clone()).param_value(i);
                self.reply(vec![ack(command, R::MAV_RESULT_ACCEPTED, from)]);
                self.accept_params(next, reply.into_iter().collect());
            }
            Some(Err(e)) => {
                let mut msgs = vec![ack(command, R::MAV_RESULT_DENIED, from)];
                msgs.extend(statustext(
                    apm::MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("message interval refused: {e}"),
                ));
                self.reply(msgs);
            }
            None => self.reply(vec![ack(command, R::MAV_RESULT_DENIED, from)]),
        }
    }
}

/// A frame as a ground station (system 255, component 190) would send it.
pub fn gcs_frame(msg: &Msg, seq: u8) -> Vec<u8> {
    dialect::encode_v2_from(msg, seq, 255, 190)
}
