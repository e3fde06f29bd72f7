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
use super::router::{ack, Routed, Router};
use super::{ControlPorts, GcsConfig, Inbox, LinkStats, VehicleRequest, GCS_SEEN_WINDOW};
use crate::link::dialect::{self, apm, decode_datagram, Msg, Received};
use crate::link::param_server::statustext;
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
const PERSIST_QUEUE: usize = 256;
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
    let (persist_tx, persist_rx) = mpsc::channel(PERSIST_QUEUE);
    let (stop_tx, stop_rx) = oneshot::channel();

    let hub = Hub {
        udp: Arc::new(udp),
        peers: cfg.udp_out.clone(),
        clients: Vec::new(),
        seq: 0,
        stats: stats.clone(),
        seen: HashMap::new(),
    };
    let router = Router::new(params);
    let persister = Persister {
        params: router.shared_params(),
        inbox: inbox.clone(),
        out: reply_tx.clone(),
        parm_path: cfg.parm_path.clone(),
    };
    let ports = RouterPorts {
        inbox: inbox.clone(),
        requests: req_tx,
        out: reply_tx.clone(),
        persist: persist_tx,
    };
    let thread = std::thread::Builder::new()
        .name("gcs-link".into())
        .spawn(move || {
            runtime.block_on(async move {
                tokio::spawn(persister.run(persist_rx));
                tokio::select! {
                    () = run(hub, router, ports, tcp, out_rx, reply_rx) => {}
                    _ = stop_rx => {}
                }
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
                Routed::NewParams { params, replies } => {
                    self.inbox.put_params(params.clone());
                    self.persist(PersistJob::Save { params, replies });
                }
                Routed::Storage { action, from } => {
                    self.persist(PersistJob::Storage { action, from });
                }
                Routed::Mission(plan) => self.inbox.put_mission(plan),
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

    fn persist(&self, job: PersistJob) {
        if self.persist.try_send(job).is_err() {
            for m in statustext(
                apm::MavSeverity::MAV_SEVERITY_ERROR,
                "param change not saved: writer busy",
            ) {
                self.reply(m);
            }
        }
    }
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
    ports: RouterPorts,
    tcp: Option<TcpListener>,
    mut out_rx: mpsc::Receiver<Msg>,
    mut reply_rx: mpsc::Receiver<Msg>,
) {
    let (client_in_tx, mut client_in_rx) = mpsc::channel::<(u64, Received)>(1024);
    let mut next_client = 0u64;
    let mut tick = tokio::time::interval(Duration::from_millis(500));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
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
                        ports.carry_out(router.handle(f, Instant::now()));
                    }
                }
            }
            Some((client, r)) = client_in_rx.recv() => {
                hub.stats.frames_in.fetch_add(1, Ordering::Relaxed);
                hub.heard(Source::Tcp(client));
                ports.carry_out(router.handle(r, Instant::now()));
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
            _ = tick.tick() => {
                hub.refresh_seen();
                ports.carry_out(router.tick(Instant::now()));
            }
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

#[cfg(test)]
mod tests {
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
    fn new_parameters_reach_the_control_loop_and_the_writer_in_order() {
        let (req_tx, _req_rx) = std_mpsc::sync_channel(1);
        let (p, mut out_rx, mut jobs) = ports(req_tx, 1);
        let mut next = ParamSet::defaults();
        next.set("ALPHA_MAX", 12.0).expect("in range");
        let new_params = || Routed::NewParams {
            params: next.clone(),
            replies: Vec::new(),
        };
        p.carry_out(vec![new_params()]);
        assert_eq!(p.inbox.take_params().as_ref(), Some(&next));
        assert!(matches!(
            jobs.try_recv(),
            Ok(PersistJob::Save { params, .. }) if params == next
        ));
        assert!(out_rx.try_recv().is_err(), "the answer waits for the write");
        // a writer with no room: the change is applied, and the GCS told
        // that it was not saved
        p.carry_out(vec![new_params(), new_params()]);
        assert_eq!(p.inbox.take_params().as_ref(), Some(&next));
        let Ok(Msg::Std(apm::MavMessage::STATUSTEXT(t))) = out_rx.try_recv() else {
            panic!("no STATUSTEXT")
        };
        assert_eq!(t.severity, apm::MavSeverity::MAV_SEVERITY_ERROR);
    }
}
