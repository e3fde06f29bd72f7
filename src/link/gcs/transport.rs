//! The sockets: one UDP socket (fixed peers plus every peer that sends to
//! us), a TCP server with one task per client, and the hub that encodes each
//! outgoing message once and fans it out to all of them. Received frames go
//! to the [`Router`]; [`RouterPorts`] carries out what it decides.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::{mpsc as std_mpsc, Arc};
use std::time::{Duration, Instant};

use tokio::io::AsyncWriteExt;
use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::{mpsc, oneshot};

use super::persist::{PersistJob, Persister};
use super::rates::{LinkRates, Source};
use super::router::{ack, Routed, Router, SharedParams};
use super::{ControlPorts, GcsConfig, Inbox, LinkStats, VehicleRequest, GCS_SEEN_WINDOW};
use crate::link::dialect::{self, apm, decode_datagram, Msg, Received};
use crate::link::param_server::{statustext, SetOutcome};
use crate::link::signing::{self, Check, Episodes, Signing};
use crate::link::streams::{RateRequests, Stream};
use crate::params::ParamSet;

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
/// Parameter jobs waiting for the writer (a burst of PARAM_SETs is written
/// at once: see `persist`).
const PERSIST_QUEUE: usize = 1024;
/// UDP peers learned from their frames (the configured `--udp-out` peers
/// come on top and are never evicted).
const MAX_UDP_PEERS: usize = 16;
/// Answers are packed several frames to a UDP datagram up to this size
/// (under a 1500-byte MTU): a burst of answers (a parameter list, the
/// PARAM_VALUEs of a burst of sets) would otherwise overflow a ground
/// station's socket buffer, which holds a couple of hundred datagrams
/// whatever their size. MAVLink readers (pymavlink, QGroundControl) take
/// several frames from one datagram, as ArduPilot sends them.
const DATAGRAM_BYTES: usize = 1200;
/// Answers sent in one pass of the hub.
const ANSWER_BATCH: usize = 512;
/// TCP clients served at once; one more is told why and closed.
pub const MAX_TCP_CLIENTS: usize = 8;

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

    if let Some(path) = &cfg.parm_path {
        for f in crate::params::parm::remove_stale_temp_files(path) {
            tracing::info!(
                "removed {} (left by a writer that was stopped mid-save)",
                crate::link::log::escaped(&f.display().to_string())
            );
        }
    }
    let inbox = Arc::new(Inbox::default());
    let stats = Arc::new(LinkStats::default());
    let (out_tx, out_rx) = mpsc::channel(OUT_QUEUE);
    let (reply_tx, reply_rx) = mpsc::channel(OUT_QUEUE);
    let (req_tx, req_rx) = std_mpsc::sync_channel(REQUEST_QUEUE);
    let (persist_tx, persist_rx) = mpsc::channel(PERSIST_QUEUE);
    let (stop_tx, stop_rx) = oneshot::channel();

    let signing = Signing::new(
        cfg.signing,
        signing::timestamp_at(std::time::SystemTime::now()),
    )
    .map_err(std::io::Error::other)?;
    let router = Router::new(params);
    let hub = Hub {
        signing,
        signing_refusals: Episodes::default(),
        udp: Arc::new(udp),
        peers: Peers::new(cfg.udp_out.clone()),
        clients: Vec::new(),
        seq: 0,
        stats: stats.clone(),
        seen: HashMap::new(),
        refusals: crate::link::log::Limiter::default(),
        timestamp_errors: crate::link::log::Limiter::default(),
        rates: LinkRates::default(),
        fastest: RateRequests::default(),
        params: router.shared_params(),
        inbox: inbox.clone(),
    };
    let persister = Persister {
        params: router.shared_params(),
        inbox: inbox.clone(),
        out: reply_tx.clone(),
        parm_path: cfg.parm_path.clone(),
    };
    let ports = RouterPorts {
        inbox: inbox.clone(),
        params: router.shared_params(),
        requests: req_tx,
        out: reply_tx.clone(),
        persist: persist_tx,
    };
    let thread = std::thread::Builder::new()
        .name("gcs-link".into())
        .spawn(move || {
            runtime.block_on(async move {
                tokio::spawn(persister.run(persist_rx));
                run(hub, router, ports, tcp, out_rx, reply_rx, stop_rx).await;
            });
            runtime.shutdown_background();
        })?;
    let control = ControlPorts {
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
        control,
    ))
}

/// Where the router's decisions go: the control loop's slots and request
/// queue, the answer queue and the `.parm` writer. Nothing here waits: the
/// router runs on the hub's task, and waiting would stall the hub.
pub(super) struct RouterPorts {
    pub inbox: Arc<Inbox>,
    /// the router's values, for the answer to a set the writer cannot take
    pub params: SharedParams,
    pub requests: std_mpsc::SyncSender<VehicleRequest>,
    pub out: mpsc::Sender<Msg>,
    pub persist: mpsc::Sender<PersistJob>,
}

impl RouterPorts {
    /// Carries out `steps` in order.
    pub(super) fn carry_out(&self, steps: Vec<Routed>) {
        for step in steps {
            match step {
                Routed::Reply(m) => self.reply(m),
                Routed::Setpoint(s) => self.inbox.put_setpoint(s),
                Routed::Manual(m) => self.inbox.put_manual(m),
                Routed::Vehicle(req) => self.forward(req),
                Routed::Set { index, value, from } => {
                    self.persist(PersistJob::Set { index, value, from });
                }
                Routed::Storage { action, from } => {
                    self.persist(PersistJob::Storage { action, from });
                }
                Routed::Mission(plan) => self.inbox.put_mission(plan),
                // the link's own (see `dispatch`)
                Routed::LinkRate { .. }
                | Routed::LinkRateQuery { .. }
                | Routed::SetupSigning(_) => {}
            }
        }
    }

    /// A full answer queue drops the message.
    fn reply(&self, m: Msg) {
        let _ = self.out.try_send(m);
    }

    /// A full request queue answers a command TEMPORARILY_REJECTED.
    fn forward(&self, req: VehicleRequest) {
        if let Err(std_mpsc::TrySendError::Full(r) | std_mpsc::TrySendError::Disconnected(r)) =
            self.requests.try_send(req)
        {
            if let VehicleRequest::Command { command, from, .. } = r {
                self.reply(ack(
                    command,
                    apm::MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                    from,
                ));
            }
        }
    }

    /// A full writer queue refuses the job, and says so to its sender: a
    /// set stays unapplied (PARAM_VALUE with the current value, PARAM_ERROR),
    /// a storage command is TEMPORARILY_REJECTED.
    fn persist(&self, job: PersistJob) {
        let refused = match self.persist.try_send(job) {
            Ok(()) => return,
            Err(e) => e,
        };
        let (mpsc::error::TrySendError::Full(job) | mpsc::error::TrySendError::Closed(job)) =
            refused;
        match job {
            PersistJob::Set { index, from, .. } => {
                let name = crate::params::specs().get(index).map_or("", |s| s.name);
                let outcome = self.params.with(|s| {
                    s.refuse(
                        name,
                        format!("{name} not set: parameter writer busy"),
                        apm::MavParamError::MAV_PARAM_ERROR_PERMISSION_DENIED,
                        from,
                    )
                });
                if let SetOutcome::Refused { replies, .. } = outcome {
                    for m in replies {
                        self.reply(m);
                    }
                }
            }
            PersistJob::Storage { from, .. } => self.reply(ack(
                apm::MavCmd::MAV_CMD_PREFLIGHT_STORAGE,
                apm::MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                from,
            )),
        }
    }
}

struct Client {
    id: u64,
    /// on this machine (a trusted link while signing is off)
    loopback: bool,
    tx: mpsc::Sender<Arc<[u8]>>,
}

/// Where UDP telemetry goes: the configured peers, then those learned from
/// their frames (at most [`MAX_UDP_PEERS`], the oldest learned evicted).
/// A stranger can take a learned place, never the operator's configured one.
#[derive(Debug)]
struct Peers {
    configured: Vec<SocketAddr>,
    learned: Vec<SocketAddr>,
}

impl Peers {
    fn new(configured: Vec<SocketAddr>) -> Self {
        Self {
            configured,
            learned: Vec::new(),
        }
    }

    fn iter(&self) -> impl Iterator<Item = &SocketAddr> {
        self.configured.iter().chain(&self.learned)
    }

    /// Adds `peer`; returns the learned peer it evicted, if any.
    fn learn(&mut self, peer: SocketAddr) -> Option<SocketAddr> {
        if self.configured.contains(&peer) || self.learned.contains(&peer) {
            return None;
        }
        let evicted = (self.learned.len() >= MAX_UDP_PEERS).then(|| self.learned.remove(0));
        if let Some(e) = evicted {
            tracing::info!("UDP peer {e} dropped for {peer} ({MAX_UDP_PEERS} learned at most)");
        }
        self.learned.push(peer);
        evicted
    }
}

struct Hub {
    /// MAVLink 2 signing: the key, the timestamp, each stream's last
    signing: Signing,
    /// refusals by signing, one STATUSTEXT per episode and link
    signing_refusals: Episodes<Source>,
    udp: Arc<UdpSocket>,
    peers: Peers,
    clients: Vec<Client>,
    seq: u8,
    stats: Arc<LinkStats>,
    /// Last valid frame per source (the link state on the status line).
    seen: HashMap<Source, Instant>,
    /// refused TCP clients (their log lines are rate-limited)
    refusals: crate::link::log::Limiter,
    /// signing timestamps that could not be saved (rate-limited lines)
    timestamp_errors: crate::link::log::Limiter,
    /// each link's own stream rates, and the fastest of them
    rates: LinkRates,
    fastest: RateRequests,
    /// the SR_* rates
    params: SharedParams,
    /// where the fastest rates go to the control loop
    inbox: Arc<Inbox>,
}

impl Hub {
    /// Sends answers to every link, several frames to a UDP datagram (see
    /// [`DATAGRAM_BYTES`]).
    fn fan_out_answers(&mut self, msgs: Vec<Msg>) {
        let mut datagrams: Vec<Vec<u8>> = Vec::new();
        for m in &msgs {
            let frame = self.encode(m);
            match datagrams.last_mut() {
                Some(d) if d.len() + frame.len() <= DATAGRAM_BYTES => d.extend(frame),
                _ => datagrams.push(frame),
            }
        }
        for d in datagrams {
            self.send_to(d.into(), |_, _| true);
        }
    }

    /// Sends a telemetry message to every link that wants it at its rate
    /// (see [`LinkRates`]).
    fn fan_out_stream(&mut self, msg: &Msg) {
        let bytes: Arc<[u8]> = self.encode(msg).into();
        let stream = Stream::from_id(msg.message_id()).filter(|s| s.rate_param().is_some());
        match stream {
            Some(s) if !self.rates.is_empty() => {
                let sr_hz = s
                    .rate_param()
                    .and_then(|name| self.params.current().get(name))
                    .map_or(0.0, f64::from);
                let produced_hz = self.fastest.get(s).map_or(sr_hz, |hz| hz.max(sr_hz));
                self.send_to(bytes, |rates, link| {
                    rates.passes(link, s, sr_hz, produced_hz)
                });
            }
            _ => self.send_to(bytes, |_, _| true),
        }
    }

    /// The frame for `msg`, signed when signing is on. A frame whose
    /// timestamp cannot be persisted is not sent (counted as dropped).
    fn encode(&mut self, msg: &Msg) -> Vec<u8> {
        let now = signing::timestamp_at(std::time::SystemTime::now());
        match dialect::encode_v2_signed(msg, self.seq, &mut self.signing, now) {
            Ok(bytes) => {
                self.seq = self.seq.wrapping_add(1);
                self.stats.frames_out.fetch_add(1, Ordering::Relaxed);
                bytes
            }
            Err(e) => {
                if let Some(n) = self.timestamp_errors.note_at(Instant::now()) {
                    tracing::error!("frame not signed ({e}); not sent ({n} more not logged)");
                }
                self.stats.dropped_out.fetch_add(1, Ordering::Relaxed);
                Vec::new()
            }
        }
    }

    /// Whether `link` is on this machine (a loopback address).
    fn is_loopback(&self, link: Source) -> bool {
        match link {
            Source::Udp(a) => a.ip().is_loopback(),
            Source::Tcp(id) => self.clients.iter().any(|c| c.id == id && c.loopback),
        }
    }

    /// Checks the signature of `frame` from `link`: `Some(check)` when the
    /// frame may go on to the router. A refused frame is counted; the first
    /// refusal of an episode gets a STATUSTEXT and a WARN line.
    fn admit(&mut self, link: Source, frame: &Received) -> Option<Check> {
        let now = signing::timestamp_at(std::time::SystemTime::now());
        let check = self.signing.check(frame.signature.as_ref(), now);
        let id = frame.msg.message_id();
        if check.admits(id) {
            if check == Check::Valid {
                self.signing_refusals.accepted(link);
            }
            return Some(check);
        }
        self.stats.signing_refused.fetch_add(1, Ordering::Relaxed);
        if self.signing_refusals.refused(link, Instant::now()) {
            let text = format!(
                "refused {} {} from {}/{}",
                check.reason(),
                frame.msg.message_name(),
                frame.header.system_id,
                frame.header.component_id
            );
            tracing::warn!(
                "{text} (signing on; link {link:?}; the rest of this episode is counted only)"
            );
            self.fan_out_answers(statustext(apm::MavSeverity::MAV_SEVERITY_WARNING, &text));
        }
        None
    }

    /// SETUP_SIGNING from `link`, whose frame checked `check`: taken from a
    /// frame signed with the current key or, signing off, from this machine.
    fn setup_signing(&mut self, link: Source, check: Check, data: &apm::SETUP_SIGNING_DATA) {
        let trusted = match check {
            Check::Valid => true,
            Check::Off => self.is_loopback(link),
            _ => false,
        };
        let (done, text) = self.signing.setup(data, trusted);
        let severity = if done {
            tracing::info!("{text} (SETUP_SIGNING from link {link:?})");
            apm::MavSeverity::MAV_SEVERITY_NOTICE
        } else {
            // counted; one line and one STATUSTEXT per episode, as any refusal
            self.stats.signing_refused.fetch_add(1, Ordering::Relaxed);
            if !self.signing_refusals.refused(link, Instant::now()) {
                return;
            }
            tracing::warn!("{text} (link {link:?})");
            apm::MavSeverity::MAV_SEVERITY_WARNING
        };
        self.fan_out_answers(statustext(severity, &text));
    }

    /// Sends `bytes` to every link for which `wants` says yes.
    fn send_to(&mut self, bytes: Arc<[u8]>, mut wants: impl FnMut(&mut LinkRates, Source) -> bool) {
        for peer in self.peers.iter() {
            if !wants(&mut self.rates, Source::Udp(*peer)) {
                continue;
            }
            // try_send_to never waits: a full socket buffer drops the frame.
            if self.udp.try_send_to(&bytes, *peer).is_err() {
                self.stats.dropped_out.fetch_add(1, Ordering::Relaxed);
            }
        }
        let stats = &self.stats;
        let rates = &mut self.rates;
        let mut closed = Vec::new();
        self.clients.retain(|c| {
            if !wants(rates, Source::Tcp(c.id)) {
                return !c.tx.is_closed();
            }
            match c.tx.try_send(bytes.clone()) {
                Ok(()) => true,
                Err(mpsc::error::TrySendError::Full(_)) => {
                    stats.dropped_out.fetch_add(1, Ordering::Relaxed);
                    true
                }
                Err(mpsc::error::TrySendError::Closed(_)) => {
                    closed.push(c.id);
                    false
                }
            }
        });
        for id in closed {
            self.forget(Source::Tcp(id));
        }
    }

    fn drop_closed_clients(&mut self) {
        let mut closed = Vec::new();
        self.clients.retain(|c| {
            let open = !c.tx.is_closed();
            if !open {
                closed.push(c.id);
            }
            open
        });
        for id in closed {
            self.forget(Source::Tcp(id));
        }
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL from `link`.
    fn request_rate(&mut self, link: Source, stream: Stream, hz: Option<f64>) {
        let fastest = self.rates.request(link, stream, hz);
        self.set_fastest(fastest);
    }

    /// A rate query (`command`: GET_MESSAGE_INTERVAL, or REQUEST_MESSAGE of
    /// MESSAGE_INTERVAL) from `link`, sent by `sender`: the rate that link
    /// gets — its own request, or the stream's configured rate — as
    /// MESSAGE_INTERVAL (µs; -1 stopped, 0 not a stream), then the
    /// COMMAND_ACK, to that link only.
    fn answer_interval(
        &mut self,
        link: Source,
        command: apm::MavCmd,
        message_id: u16,
        sender: (u8, u8),
    ) {
        let interval_us = match Stream::from_id(u32::from(message_id)) {
            None => 0,
            Some(s) => {
                let hz = self
                    .rates
                    .requested(link, s)
                    .unwrap_or_else(|| s.configured_hz(&self.params.current()));
                if hz > 0.0 {
                    // at least 1 µs; i32::MAX µs (36 min) for slower ones
                    (1e6 / hz).round().clamp(1.0, f64::from(i32::MAX)) as i32
                } else {
                    -1
                }
            }
        };
        let answers = [
            Msg::Std(apm::MavMessage::MESSAGE_INTERVAL(
                apm::MESSAGE_INTERVAL_DATA {
                    interval_us,
                    message_id,
                },
            )),
            ack(command, apm::MavResult::MAV_RESULT_ACCEPTED, sender),
        ];
        for m in &answers {
            let bytes: Arc<[u8]> = self.encode(m).into();
            self.send_to(bytes, |_, l| l == link);
        }
    }

    /// A link that is gone takes its rate requests with it.
    fn forget(&mut self, link: Source) {
        if let Some(fastest) = self.rates.forget(link) {
            self.set_fastest(fastest);
        }
    }

    fn set_fastest(&mut self, fastest: RateRequests) {
        if fastest != self.fastest {
            self.fastest = fastest.clone();
            self.inbox.put_link_rates(fastest);
        }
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
        if let Some(evicted) = self.peers.learn(peer) {
            self.forget(Source::Udp(evicted));
        }
    }
}

async fn run(
    mut hub: Hub,
    mut router: Router,
    ports: RouterPorts,
    tcp: Option<TcpListener>,
    mut out_rx: mpsc::Receiver<Msg>,
    mut reply_rx: mpsc::Receiver<Msg>,
    mut stop: oneshot::Receiver<()>,
) {
    let (client_in_tx, mut client_in_rx) = mpsc::channel::<(u64, Received)>(1024);
    let mut next_client = 0u64;
    let mut tick = tokio::time::interval(Duration::from_millis(500));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let udp = hub.udp.clone();
    let mut buf = vec![0u8; 65_536];
    let mut backoff = AcceptBackoff::default();
    loop {
        tokio::select! {
            // Unbiased: a telemetry burst (lockstep runs produce thousands of
            // messages per wall second) must not starve the inputs, nor a
            // flood of input the output.
            Some(msg) = reply_rx.recv() => {
                hub.fan_out_answers(with_queued(msg, &mut reply_rx));
            }
            Some(msg) = out_rx.recv() => {
                hub.fan_out_stream(&msg);
                // Answers first, then a bounded batch of what is queued.
                let mut answers = Vec::new();
                while let Ok(m) = reply_rx.try_recv() {
                    answers.push(m);
                }
                hub.fan_out_answers(answers);
                for _ in 0..64 {
                    match out_rx.try_recv() {
                        Ok(m) => hub.fan_out_stream(&m),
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
                    }
                    let src = Source::Udp(peer);
                    for f in frames {
                        hub.stats.frames_in.fetch_add(1, Ordering::Relaxed);
                        // a peer is learned from the frames signing admits
                        let Some(check) = hub.admit(src, &f) else {
                            continue;
                        };
                        hub.learn_peer(peer);
                        hub.heard(src);
                        let steps = router.handle(f, Instant::now());
                        dispatch(&mut hub, &ports, src, check, steps);
                    }
                }
            }
            Some((client, r)) = client_in_rx.recv() => {
                hub.stats.frames_in.fetch_add(1, Ordering::Relaxed);
                let src = Source::Tcp(client);
                if let Some(check) = hub.admit(src, &r) {
                    hub.heard(src);
                    let steps = router.handle(r, Instant::now());
                    dispatch(&mut hub, &ports, src, check, steps);
                }
            }
            a = accept(tcp.as_ref(), &mut backoff) => {
                if let Some(stream) = a {
                    hub.drop_closed_clients();
                    if hub.clients.len() >= MAX_TCP_CLIENTS {
                        // encoded here: signed like every other frame
                        let text = format!("refused: {MAX_TCP_CLIENTS} TCP clients at most");
                        let bytes: Vec<u8> = statustext(apm::MavSeverity::MAV_SEVERITY_ERROR, &text)
                            .iter()
                            .flat_map(|m| hub.encode(m))
                            .collect();
                        tokio::spawn(refuse_client(stream, text, bytes, hub.refusals.note()));
                        continue;
                    }
                    let (tx, rx) = mpsc::channel(CLIENT_QUEUE);
                    let id = next_client;
                    next_client += 1;
                    let loopback = stream.peer_addr().is_ok_and(|a| a.ip().is_loopback());
                    hub.clients.push(Client { id, loopback, tx });
                    tokio::spawn(serve_client(stream, id, rx, client_in_tx.clone()));
                }
            }
            _ = tick.tick() => {
                hub.refresh_seen();
                ports.carry_out(router.tick(Instant::now()));
            }
            _ = &mut stop => break,
        }
    }
    // a clean stop: the next start goes on from the last timestamp used
    if hub.signing.is_on() {
        if let Err(e) = hub.signing.save_timestamp() {
            tracing::error!("signing timestamp not saved at stop: {e}");
        }
    }
}

/// `first` and what is queued behind it, [`ANSWER_BATCH`] at most.
fn with_queued(first: Msg, rx: &mut mpsc::Receiver<Msg>) -> Vec<Msg> {
    let mut all = vec![first];
    while all.len() < ANSWER_BATCH {
        match rx.try_recv() {
            Ok(m) => all.push(m),
            Err(_) => break,
        }
    }
    all
}

/// Carries out the router's steps for a message from `from` that signing
/// checked `check`: a stream rate request is that link's, SETUP_SIGNING
/// the link's, the rest go to [`RouterPorts`].
fn dispatch(hub: &mut Hub, ports: &RouterPorts, from: Source, check: Check, steps: Vec<Routed>) {
    let mut rest = Vec::with_capacity(steps.len());
    for step in steps {
        match step {
            Routed::LinkRate { stream, hz } => hub.request_rate(from, stream, hz),
            Routed::SetupSigning(data) => hub.setup_signing(from, check, &data),
            Routed::LinkRateQuery {
                command,
                message_id,
                from: sender,
            } => hub.answer_interval(from, command, message_id, sender),
            other => rest.push(other),
        }
    }
    ports.carry_out(rest);
}

async fn accept(
    l: Option<&TcpListener>,
    backoff: &mut AcceptBackoff,
) -> Option<tokio::net::TcpStream> {
    match l {
        Some(l) => accept_next(backoff, || async { l.accept().await.map(|(s, _)| s) }).await,
        None => std::future::pending().await,
    }
}

/// The pause after a failed `accept`: at the descriptor limit (EMFILE) the
/// connection stays queued, and retrying at once spins a core. The pause
/// doubles from [`ACCEPT_BACKOFF_MIN`] to [`ACCEPT_BACKOFF_MAX`] while the
/// errors last; a success resets it.
#[derive(Debug, Default)]
struct AcceptBackoff {
    delay: Duration,
    /// no accept before this (kept across the `select!` that drops the
    /// accept future when another branch wins)
    not_before: Option<tokio::time::Instant>,
    errors: u64,
}

const ACCEPT_BACKOFF_MIN: Duration = Duration::from_millis(10);
const ACCEPT_BACKOFF_MAX: Duration = Duration::from_secs(1);

impl AcceptBackoff {
    fn failed(&mut self, e: &std::io::Error) {
        self.delay = (self.delay * 2).clamp(ACCEPT_BACKOFF_MIN, ACCEPT_BACKOFF_MAX);
        self.not_before = Some(tokio::time::Instant::now() + self.delay);
        self.errors += 1;
        // one line per doubling, then one a second at most
        if self.delay < ACCEPT_BACKOFF_MAX || self.errors.is_power_of_two() {
            tracing::warn!(
                "TCP accept failed ({e}); {} errors, next try in {:?}",
                self.errors,
                self.delay
            );
        }
    }

    fn succeeded(&mut self) {
        *self = Self::default();
    }
}

/// One accept through `backoff`.
async fn accept_next<S, F, Fut>(backoff: &mut AcceptBackoff, accept: F) -> Option<S>
where
    F: FnOnce() -> Fut,
    Fut: std::future::Future<Output = std::io::Result<S>>,
{
    if let Some(t) = backoff.not_before {
        tokio::time::sleep_until(t).await;
    }
    match accept().await {
        Ok(s) => {
            backoff.succeeded();
            Some(s)
        }
        Err(e) => {
            backoff.failed(&e);
            None
        }
    }
}

/// Tells a client past [`MAX_TCP_CLIENTS`] why (`text`, as the frames
/// `bytes`), then closes it.
async fn refuse_client(mut stream: tokio::net::TcpStream, text: String, bytes: Vec<u8>, log: bool) {
    let peer = stream
        .peer_addr()
        .map_or_else(|_| "?".to_string(), |a| a.to_string());
    if log {
        tracing::warn!("TCP client {peer} {text}");
    }
    if stream.write_all(&bytes).await.is_err() {
        return;
    }
    let _ = stream.shutdown().await;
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

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    const GCS: (u8, u8) = (255, 190);

    fn ports(
        requests: std_mpsc::SyncSender<VehicleRequest>,
        writer_room: usize,
    ) -> (RouterPorts, mpsc::Receiver<Msg>, mpsc::Receiver<PersistJob>) {
        let (out, out_rx) = mpsc::channel(16);
        let (persist, persist_rx) = mpsc::channel(writer_room);
        let p = RouterPorts {
            inbox: Arc::new(Inbox::default()),
            params: Router::new(ParamSet::defaults()).shared_params(),
            requests,
            out,
            persist,
        };
        (p, out_rx, persist_rx)
    }

    #[test]
    fn a_command_the_control_loop_cannot_take_now_is_temporarily_rejected() {
        // a rendezvous channel with no one waiting: every try_send fails
        let (req_tx, _req_rx) = std_mpsc::sync_channel(0);
        let (p, mut out_rx, _jobs) = ports(req_tx, 1);
        let arm = apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM;
        p.carry_out(vec![Routed::Vehicle(VehicleRequest::Command {
            command: arm,
            params: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            from: GCS,
        })]);
        let Ok(Msg::Std(apm::MavMessage::COMMAND_ACK(a))) = out_rx.try_recv() else {
            panic!("no COMMAND_ACK")
        };
        assert_eq!(a.command, arm);
        assert_eq!(a.result, apm::MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
        assert_eq!((a.target_system, a.target_component), GCS);
        // SET_MODE is a message, not a command: nothing to answer
        p.carry_out(vec![Routed::Vehicle(VehicleRequest::SetMode {
            base_mode: 0,
            custom_mode: 1,
        })]);
        assert!(out_rx.try_recv().is_err());
    }

    #[test]
    fn a_set_the_writer_has_no_room_for_is_refused_to_its_sender_and_not_applied() {
        let (req_tx, _req_rx) = std_mpsc::sync_channel(1);
        let (p, mut out_rx, mut jobs) = ports(req_tx, 1);
        let index = crate::params::index_of("ALPHA_MAX").expect("in the table");
        let set = || Routed::Set {
            index,
            value: 12.0,
            from: GCS,
        };
        p.carry_out(vec![set()]);
        assert!(matches!(
            jobs.try_recv(),
            Ok(PersistJob::Set { index: i, value, from }) if i == index && value == 12.0 && from == GCS
        ));
        assert!(p.inbox.take_params().is_none(), "applied only once saved");
        assert!(out_rx.try_recv().is_err(), "the answer waits for the write");
        // a writer with no room: not applied, and the sender told
        p.carry_out(vec![set(), set()]);
        let mut answers = Vec::new();
        while let Ok(Msg::Std(m)) = out_rx.try_recv() {
            answers.push(m);
        }
        assert!(answers.iter().any(|m| matches!(m,
            apm::MavMessage::PARAM_ERROR(e) if (e.target_system, e.target_component) == GCS)));
        assert!(answers.iter().any(|m| matches!(m,
            apm::MavMessage::PARAM_VALUE(v) if v.param_value == ParamSet::defaults().req("ALPHA_MAX"))));
        assert!(p.inbox.take_params().is_none());
    }

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    /// The router, its ports and the `.parm` writer on `path`, wired as
    /// [`start`] wires them, with the production queue sizes.
    struct Wired {
        router: Router,
        ports: RouterPorts,
        writer: Persister,
        jobs: mpsc::Receiver<PersistJob>,
        answers: mpsc::Receiver<Msg>,
    }

    fn wired(path: &std::path::Path) -> Wired {
        let router = Router::new(ParamSet::defaults());
        let inbox = Arc::new(Inbox::default());
        let (out, answers) = mpsc::channel(OUT_QUEUE);
        let (persist, jobs) = mpsc::channel(PERSIST_QUEUE);
        let (requests, _) = std_mpsc::sync_channel(REQUEST_QUEUE);
        let writer = Persister {
            params: router.shared_params(),
            inbox: inbox.clone(),
            out: out.clone(),
            parm_path: Some(path.to_path_buf()),
        };
        let ports = RouterPorts {
            inbox,
            params: router.shared_params(),
            requests,
            out,
            persist,
        };
        Wired {
            router,
            ports,
            writer,
            jobs,
            answers,
        }
    }

    fn from_gcs(msg: apm::MavMessage) -> Received {
        Received {
            header: mavlink::MavHeader {
                system_id: u32::from(GCS.0),
                component_id: GCS.1,
                sequence: 0,
            },
            version: mavlink::MavlinkVersion::V2,
            msg: Msg::Std(msg),
            signature: None,
        }
    }

    fn set(name: &str, value: f32) -> apm::MavMessage {
        apm::MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: crate::link::dialect::char_array(name),
            param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    }

    fn storage(action: f32) -> apm::MavMessage {
        apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: action,
            command: apm::MavCmd::MAV_CMD_PREFLIGHT_STORAGE,
            target_system: 1,
            target_component: 1,
            ..apm::COMMAND_LONG_DATA::default()
        })
    }

    /// What the vehicle ends with after `msgs`, all routed before the
    /// writer runs (a writer slower than the burst): the control loop's
    /// set, the file's, the router's, and every answer.
    struct Settled {
        live: ParamSet,
        file: ParamSet,
        router: ParamSet,
        answers: Vec<Msg>,
    }

    fn settle(path: &std::path::Path, msgs: Vec<apm::MavMessage>) -> Settled {
        let Wired {
            mut router,
            ports,
            writer,
            jobs,
            mut answers,
        } = wired(path);
        for m in msgs {
            ports.carry_out(router.handle(from_gcs(m), Instant::now()));
        }
        let inbox = ports.inbox.clone();
        drop(ports);
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        rt.block_on(writer.run(jobs));
        let mut all = Vec::new();
        while let Ok(m) = answers.try_recv() {
            all.push(m);
        }
        Settled {
            live: inbox.take_params().unwrap_or_default(),
            file: ParamSet::load_parm(path).expect("the file loads"),
            router: router.params(),
            answers: all,
        }
    }

    /// The PARAM_VALUEs for `name`, in order.
    fn values_of(answers: &[Msg], name: &str) -> Vec<f32> {
        answers
            .iter()
            .filter_map(|m| match m {
                Msg::Std(apm::MavMessage::PARAM_VALUE(v))
                    if crate::link::dialect::char_array_str(&v.param_id).as_deref()
                        == Some(name) =>
                {
                    Some(v.param_value)
                }
                _ => None,
            })
            .collect()
    }

    #[test]
    fn storage_commands_and_sets_take_effect_in_the_order_they_came() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("p.parm");
        let default = ParamSet::defaults().req("ALPHA_MAX");
        for (msgs, expected) in [
            // load, then set: the set wins
            (vec![storage(0.0), set("ALPHA_MAX", 12.0)], 12.0),
            // set, then reset: the defaults win
            (vec![set("ALPHA_MAX", 12.0), storage(2.0)], default),
        ] {
            ParamSet::defaults().save_parm_atomic(&path).expect("save");
            let s = settle(&path, msgs);
            assert_eq!(s.live.get("ALPHA_MAX"), Some(expected), "control loop");
            assert_eq!(s.file.get("ALPHA_MAX"), Some(expected), "file");
            assert_eq!(s.router.get("ALPHA_MAX"), Some(expected), "router");
            assert_eq!(
                values_of(&s.answers, "ALPHA_MAX").last(),
                Some(&12.0),
                "the set's answer"
            );
        }
    }

    #[test]
    fn a_burst_of_sets_is_all_answered_and_memory_and_file_agree() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("p.parm");
        let burst: Vec<apm::MavMessage> = (0..400)
            .map(|i| set("ALPHA_MAX", 10.0 + (i % 7) as f32))
            .collect();
        let last = 10.0 + (399 % 7) as f32;
        let s = settle(&path, burst);
        let answered = values_of(&s.answers, "ALPHA_MAX");
        assert_eq!(answered.len(), 400, "every PARAM_SET answered once");
        assert_eq!(answered.last(), Some(&last));
        assert_eq!(s.live.get("ALPHA_MAX"), Some(last));
        assert_eq!(s.file.get("ALPHA_MAX"), Some(last));
        assert_eq!(s.router.get("ALPHA_MAX"), Some(last));
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: std::env::var("BACKSTEP_FUZZ_CASES")
                .ok()
                .and_then(|v| v.parse().ok())
                .map_or(200, |n: u32| n / 100),
            failure_persistence: None,
            // the same inputs on every run
            rng_seed: proptest::test_runner::RngSeed::Fixed(2026),
            ..ProptestConfig::default()
        })]

        /// Sets (valid or not) and storage commands in any order, all routed
        /// before the writer runs: memory, file and answers agree with the
        /// one order they came in.
        #[test]
        fn fuzz_sets_and_storage_commands_in_one_order(ops in proptest::collection::vec(
            proptest::prop_oneof![
                4 => (0.0f32..60.0).prop_map(Some),
                1 => Just(None),
            ],
            1..20,
        )) {
            let dir = tempfile::tempdir().expect("temp dir");
            let path = dir.path().join("p.parm");
            ParamSet::defaults().save_parm_atomic(&path).expect("save");
            // Some(v): ALPHA_MAX = v (refused outside its range); None: a
            // storage command, load or reset by the value's parity
            let mut model = ParamSet::defaults();
            let mut msgs = Vec::new();
            let mut sets = 0;
            for (k, op) in ops.iter().enumerate() {
                match op {
                    Some(v) => {
                        let _ = model.set("ALPHA_MAX", *v);
                        msgs.push(set("ALPHA_MAX", *v));
                        sets += 1;
                    }
                    None if k % 2 == 0 => msgs.push(storage(0.0)), // the file = the model
                    None => {
                        model = ParamSet::defaults();
                        msgs.push(storage(2.0));
                    }
                }
            }
            let s = settle(&path, msgs);
            let want = model.get("ALPHA_MAX");
            prop_assert_eq!(s.router.get("ALPHA_MAX"), want, "router");
            prop_assert_eq!(s.file.get("ALPHA_MAX"), want, "file");
            prop_assert_eq!(s.live.get("ALPHA_MAX"), want, "control loop");
            prop_assert_eq!(values_of(&s.answers, "ALPHA_MAX").len(), sets, "one PARAM_VALUE per set");
        }
    }

    #[test]
    fn tcp_clients_past_the_cap_are_told_why_and_closed() {
        use std::io::Read;
        let cfg = GcsConfig {
            udp_bind: addr(0),
            udp_out: Vec::new(),
            tcp_bind: Some(addr(0)),
            parm_path: None,
            signing: crate::link::signing::SigningSetup::default(),
        };
        let (link, _control) = start(cfg, ParamSet::defaults()).expect("link starts");
        let tcp = link.tcp_addr.expect("a TCP server");
        let served: Vec<std::net::TcpStream> = (0..MAX_TCP_CLIENTS)
            .map(|_| std::net::TcpStream::connect(tcp).expect("connect"))
            .collect();
        let mut refused = std::net::TcpStream::connect(tcp).expect("connect");
        refused
            .set_read_timeout(Some(Duration::from_secs(3)))
            .expect("timeout");
        let mut bytes = Vec::new();
        // the refusal, then end of stream (a timeout leaves `bytes` empty)
        let _ = refused.read_to_end(&mut bytes);
        let (frames, _) = decode_datagram(&bytes);
        let text = frames.iter().find_map(|r| match &r.msg {
            Msg::Std(apm::MavMessage::STATUSTEXT(t)) => {
                crate::link::dialect::char_array_str(&t.text)
            }
            _ => None,
        });
        assert!(
            text.as_deref().is_some_and(|t| t.contains("clients")),
            "no refusal: {text:?}"
        );
        drop(served);
        link.stop();
    }

    #[test]
    fn stale_temporary_parameter_files_are_removed_at_start() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("p.parm");
        // left by writers killed mid-save (no such process runs now)
        let stale: Vec<_> = [4_194_999u32, 4_195_000]
            .iter()
            .map(|pid| dir.path().join(format!(".p.parm.tmp{pid}")))
            .collect();
        for f in &stale {
            std::fs::write(f, "half a file").expect("write");
        }
        let other = dir.path().join(".q.parm.tmp4194999");
        std::fs::write(&other, "another file's").expect("write");
        let cfg = GcsConfig {
            udp_bind: addr(0),
            udp_out: Vec::new(),
            tcp_bind: None,
            parm_path: Some(path),
            signing: crate::link::signing::SigningSetup::default(),
        };
        let (link, _control) = start(cfg, ParamSet::defaults()).expect("link starts");
        for f in &stale {
            assert!(!f.exists(), "{} left", f.display());
        }
        assert!(other.exists(), "another file's temporary removed");
        link.stop();
    }

    #[test]
    fn accept_errors_back_off_instead_of_spinning() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        let calls = rt.block_on(async {
            let mut backoff = AcceptBackoff::default();
            let mut calls = 0u32;
            let until = Instant::now() + Duration::from_millis(300);
            while Instant::now() < until {
                let r: Option<()> = accept_next(&mut backoff, || {
                    calls += 1;
                    async { Err(std::io::Error::from_raw_os_error(24)) } // EMFILE
                })
                .await;
                assert!(r.is_none());
            }
            calls
        });
        assert!(calls <= 10, "{calls} accept attempts in 300 ms");
    }

    #[test]
    fn configured_peers_are_never_evicted_by_learned_ones() {
        let configured = [addr(14550), addr(14551)];
        let mut peers = Peers::new(configured.to_vec());
        let strangers: Vec<SocketAddr> = (0..3 * MAX_UDP_PEERS as u16)
            .map(|i| addr(20_000 + i))
            .collect();
        for s in &strangers {
            peers.learn(*s);
        }
        let now: Vec<SocketAddr> = peers.iter().copied().collect();
        for c in configured {
            assert!(now.contains(&c), "configured peer {c} evicted");
        }
        // the learned ones are capped, the newest kept
        assert_eq!(now.len(), configured.len() + MAX_UDP_PEERS);
        assert!(now.contains(strangers.last().expect("strangers")));
    }
}
