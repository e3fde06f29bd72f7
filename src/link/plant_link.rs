//! The plant seam (DESIGN.md §4 "Plant link"): the autopilot gets one
//! [`SensorFrame`] and answers with one HIL_ACTUATOR_CONTROLS, in lockstep.
//!
//! - [`InProcessLink`]: the plant in the same thread, called directly with the
//!   same message values;
//! - [`TcpPlantClient`]: the autopilot's end of MAVLink over TCP (the plant
//!   listens on 4560, as PX4's simulators do), served by [`serve_plant`].
//!
//! A missing answer or frame is a [`LinkError::Timeout`], never a hang.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::time::{Duration, Instant};

use backstep_airframe::ActuatorCommands;
use mavlink::MavlinkReader;

use super::dialect::{self, apm, Msg};
use super::hil::{self, PlantSample, SensorFrame};
use crate::params::ParamSet;

/// The default plant port (PX4's simulator convention).
pub const DEFAULT_PLANT_PORT: u16 = 4560;
/// Component id the plant uses on the HIL link.
pub const PLANT_COMPONENT_ID: u8 = 200;

/// Why the seam failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("{0}")]
    Timeout(String),
    #[error("the other end closed the plant link")]
    Closed,
    #[error("plant link I/O error: {0}")]
    Io(#[from] std::io::Error),
}

/// The autopilot's view of a plant.
pub trait PlantLink: Send {
    /// The sensor frame to act on (waits for it on a remote link).
    ///
    /// # Errors
    /// Timeout or a closed/broken link.
    fn recv_sensors(&mut self) -> Result<SensorFrame, LinkError>;

    /// The answer to the last frame.
    ///
    /// # Errors
    /// A closed/broken link.
    fn send_actuators(&mut self, answer: &apm::HIL_ACTUATOR_CONTROLS_DATA)
        -> Result<(), LinkError>;

    /// New parameters between two steps (an in-process plant applies its
    /// SIM_* options and follows LOOP_HZ; a remote plant has its own).
    /// `Some(t)`: a new seed restarted the plant's noise and turbulence at
    /// simulated time `t` (the current frame's), and the frame schedule
    /// with them.
    fn apply_params(&mut self, _params: &ParamSet) -> Option<f64> {
        None
    }

    /// Whether the other end paces the simulation (the runner then answers
    /// as fast as it can instead of sleeping).
    fn remote_paced(&self) -> bool {
        false
    }
}

/// A plant that can be driven frame by frame (the SITL plant crate behind a
/// thin adapter, or a test double).
pub trait PlantModel: Send {
    /// What the sensors read now.
    fn sample(&self) -> PlantSample;
    /// Apply `cmd` and integrate until simulated time `until_s`.
    fn advance(&mut self, cmd: &ActuatorCommands, until_s: f64);
    /// SIM_* options from the parameter set; `Some(t)`: a new seed
    /// restarted the noise and turbulence sequences at plant time `t`.
    fn apply_params(&mut self, _params: &ParamSet) -> Option<f64> {
        None
    }
}

/// Frame `k` is at `k / frame_hz`: integer frame counts keep the schedule
/// free of accumulated rounding.
#[derive(Debug, Clone, Copy)]
struct FrameClock {
    base_s: f64,
    base_frame: u64,
    frame_hz: f64,
    frame: u64,
}

impl FrameClock {
    fn new(frame_hz: f64) -> Self {
        Self {
            base_s: 0.0,
            base_frame: 0,
            frame_hz,
            frame: 0,
        }
    }

    fn time_of(&self, frame: u64) -> f64 {
        self.base_s + (frame - self.base_frame) as f64 / self.frame_hz
    }

    fn next_time(&self) -> f64 {
        self.time_of(self.frame + 1)
    }

    /// Frames from now on are counted from `base_s`, the plant's time at
    /// the current frame.
    fn rebase(&mut self, base_s: f64) {
        self.base_s = base_s;
        self.base_frame = self.frame;
    }

    fn set_rate(&mut self, frame_hz: f64) {
        if frame_hz != self.frame_hz && frame_hz.is_finite() && frame_hz > 0.0 {
            self.base_s = self.time_of(self.frame);
            self.base_frame = self.frame;
            self.frame_hz = frame_hz;
        }
    }
}

/// The plant in the autopilot's own thread.
pub struct InProcessLink<P: PlantModel> {
    plant: P,
    clock: FrameClock,
}

impl<P: PlantModel> InProcessLink<P> {
    pub fn new(plant: P, frame_hz: f64) -> Self {
        Self {
            plant,
            clock: FrameClock::new(frame_hz),
        }
    }

    pub fn plant(&self) -> &P {
        &self.plant
    }
}

impl<P: PlantModel> PlantLink for InProcessLink<P> {
    fn recv_sensors(&mut self) -> Result<SensorFrame, LinkError> {
        Ok(hil::encode_sensors(&self.plant.sample()))
    }

    fn send_actuators(
        &mut self,
        answer: &apm::HIL_ACTUATOR_CONTROLS_DATA,
    ) -> Result<(), LinkError> {
        let (cmd, _) = hil::decode_actuators(answer);
        let until = self.clock.next_time();
        self.plant.advance(&cmd, until);
        self.clock.frame += 1;
        Ok(())
    }

    fn apply_params(&mut self, params: &ParamSet) -> Option<f64> {
        if let Some(hz) = params.get("LOOP_HZ") {
            self.clock.set_rate(f64::from(hz));
        }
        let seeded_at_s = self.plant.apply_params(params);
        // A new seed restarts the sequences as a plant started then would
        // draw them: the frames follow at whole frame periods from there,
        // so each reads the physics step (and noise sample) that the frame
        // as many periods into a fresh flight reads (`backstep fly`'s).
        if let Some(t) = seeded_at_s {
            self.clock.rebase(t);
        }
        seeded_at_s
    }
}

/// Writes `msgs` as consecutive frames in one write, so that a sensor frame
/// (HIL_STATE_QUATERNION + AOA_SSA) leaves in one segment and wakes the
/// reader once.
fn write_msgs(
    stream: &mut TcpStream,
    msgs: &[Msg],
    seq: &mut u8,
    component: u8,
) -> std::io::Result<()> {
    let mut bytes = Vec::with_capacity(msgs.len() * 80);
    for msg in msgs {
        bytes.extend(dialect::encode_v2_from(
            msg,
            *seq,
            dialect::SYSTEM_ID,
            component,
        ));
        *seq = seq.wrapping_add(1);
    }
    stream.write_all(&bytes)
}

/// A blocking read's timeout, re-set only when the deadline needs it: a
/// read may run past the deadline by at most a tenth of the whole wait, and
/// a frame read well within its wait costs no `setsockopt`.
#[derive(Debug, Default)]
struct ReadTimeout {
    set: Option<Duration>,
}

impl ReadTimeout {
    fn bound(
        &mut self,
        stream: &TcpStream,
        left: Duration,
        whole: Duration,
    ) -> std::io::Result<()> {
        let overshoot_ok = whole / 10;
        if self.set.is_none_or(|set| set > left + overshoot_ok) {
            stream.set_read_timeout(Some(left.max(Duration::from_millis(1))))?;
            self.set = Some(left);
        }
        Ok(())
    }
}

/// How long a read of the plant link polls the socket before it blocks.
///
/// Each end of the lockstep exchange waits for the other's answer, which
/// comes within some tens of microseconds (one plant frame or one control
/// step, with the system calls around it). A blocking read costs a sleep and
/// a wake-up on each side of every frame, and waking a process on the other
/// core is most of a frame's round trip on a two-core machine. A read that
/// finds nothing therefore polls with non-blocking reads for up to this long
/// before it blocks (with the read's timeout); [`SpinReader`] says when it
/// does not. 20 µs is too short for the answers of a 400 Hz exchange on the
/// project's machine (most polls would run out), 50 µs catches nearly all.
const LINK_SPIN: Duration = Duration::from_micros(50);

/// The most reads that block at once after polls that ran out.
const LINK_SPIN_BACKOFF_MAX: u32 = 1024;

/// The reading end of the plant link: a read that finds nothing polls for up
/// to [`LINK_SPIN`], then blocks.
///
/// Polling pays only while the other end runs on another core and answers
/// within the poll, and while this thread has a core to itself. When the
/// other end does not answer in time — a paced plant sleeping until its next
/// frame is due, a link gone quiet — the poll runs out. When the thread has
/// been preempted since it last looked (the kernel's count of involuntary
/// context switches moved), the machine is busy: a poll would use up the
/// thread's share of the CPU and lose it the scheduler's preference for
/// threads that sleep, or keep the other end from running on a shared core;
/// it does not poll and counts that as a poll that ran out. Either way the
/// next reads block at once: 1 after one poll that ran out, 2 after two in
/// a row, doubling up to [`LINK_SPIN_BACKOFF_MAX`]; a poll that finds its
/// data starts the count again. One late answer thus costs one blocking
/// read, a link that is never quick (or a machine that is always busy) one
/// poll in every [`LINK_SPIN_BACKOFF_MAX`] + 1 reads. What it costs is CPU
/// while waiting: at most [`LINK_SPIN`] per frame and side while the polls
/// succeed, 20 µs a second at 400 Hz in real time when they do not, and one
/// `getrusage` call per poll. Where the preemptions cannot be read (not
/// Linux), every read blocks.
#[derive(Debug)]
struct SpinReader {
    stream: TcpStream,
    /// Reads left that block without polling.
    blocking_left: u32,
    /// Polls in a row that ran out (the next back-off is 2^(n−1) reads).
    polls_run_out: u32,
    /// The thread's involuntary context switches when it last looked.
    preemptions: std::ffi::c_long,
}

impl SpinReader {
    fn new(stream: TcpStream) -> Self {
        Self {
            stream,
            blocking_left: 0,
            polls_run_out: 0,
            preemptions: preemptions(),
        }
    }

    /// Whether the thread has been preempted since the last look.
    fn preempted(&mut self) -> bool {
        let now = preemptions();
        let moved = now != self.preemptions;
        self.preemptions = now;
        moved
    }

    /// Non-blocking reads until data (or an error) arrives, or until
    /// [`LINK_SPIN`] has passed (`None`).
    #[cfg(target_os = "linux")]
    fn poll(&self, buf: &mut [u8]) -> Option<std::io::Result<usize>> {
        use std::os::fd::AsRawFd;
        let fd = self.stream.as_raw_fd();
        let mut started = None;
        loop {
            // SAFETY: recv writes at most buf.len() bytes into buf, which is
            // valid and exclusively borrowed for the call
            let n =
                unsafe { libc::recv(fd, buf.as_mut_ptr().cast(), buf.len(), libc::MSG_DONTWAIT) };
            match usize::try_from(n) {
                Ok(n) => return Some(Ok(n)),
                Err(_) => {
                    let e = std::io::Error::last_os_error();
                    if !matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
                    ) {
                        return Some(Err(e));
                    }
                }
            }
            let t0 = *started.get_or_insert_with(Instant::now);
            if t0.elapsed() >= LINK_SPIN {
                return None;
            }
            std::hint::spin_loop();
        }
    }

    #[cfg(not(target_os = "linux"))]
    fn poll(&self, _buf: &mut [u8]) -> Option<std::io::Result<usize>> {
        None
    }
}

/// The calling thread's involuntary context switches so far (0 where they
/// cannot be read, where [`SpinReader::poll`] does not poll either).
#[cfg(target_os = "linux")]
fn preemptions() -> std::ffi::c_long {
    // SAFETY: getrusage writes one rusage struct into the zeroed one it is given
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut u) } != 0 {
        return 0;
    }
    u.ru_nivcsw
}

#[cfg(not(target_os = "linux"))]
fn preemptions() -> std::ffi::c_long {
    0
}

impl Read for SpinReader {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.blocking_left > 0 {
            self.blocking_left -= 1;
        } else if let Some(r) = if self.preempted() {
            None
        } else {
            self.poll(buf)
        } {
            self.polls_run_out = 0;
            return r;
        } else {
            // 1, 2, 4, … reads, at most LINK_SPIN_BACKOFF_MAX
            self.polls_run_out = (self.polls_run_out + 1).min(u32::BITS - 1);
            self.blocking_left = (1u32 << (self.polls_run_out - 1)).min(LINK_SPIN_BACKOFF_MAX);
        }
        self.stream.read(buf)
    }
}

/// Reads frames until `want` accepts one or `timeout` passes (a tenth
/// more at most, see [`ReadTimeout`]).
fn read_until<T>(
    reader: &mut MavlinkReader<SpinReader>,
    read_timeout: &mut ReadTimeout,
    timeout: Duration,
    what: &str,
    mut want: impl FnMut(Msg) -> Option<T>,
) -> Result<T, LinkError> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(LinkError::Timeout(format!(
                "no {what} within {:.1} s on the plant link",
                timeout.as_secs_f64()
            )));
        }
        read_timeout.bound(&reader.get_ref().stream, left, timeout)?;
        match dialect::read_one(reader) {
            Ok(Some(r)) => {
                if let Some(v) = want(r.msg) {
                    return Ok(v);
                }
            }
            Ok(None) => {}
            Err(e) => match e.kind() {
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => {}
                std::io::ErrorKind::UnexpectedEof => return Err(LinkError::Closed),
                _ => return Err(LinkError::Io(e)),
            },
        }
    }
}

/// The autopilot's end of the TCP plant link.
pub struct TcpPlantClient {
    writer: TcpStream,
    reader: MavlinkReader<SpinReader>,
    read_timeout: ReadTimeout,
    seq: u8,
    timeout: Duration,
    pending_state: Option<apm::HIL_STATE_QUATERNION_DATA>,
}

impl TcpPlantClient {
    /// Connects to a listening plant, retrying until `connect_timeout`.
    ///
    /// # Errors
    /// No plant listening within the timeout.
    pub fn connect(
        addr: SocketAddr,
        connect_timeout: Duration,
        frame_timeout: Duration,
    ) -> Result<Self, LinkError> {
        let deadline = Instant::now() + connect_timeout;
        let stream = loop {
            match TcpStream::connect_timeout(&addr, Duration::from_millis(500)) {
                Ok(s) => break s,
                Err(e) if Instant::now() >= deadline => {
                    return Err(LinkError::Timeout(format!(
                        "no plant listening on {addr} within {:.1} s ({e})",
                        connect_timeout.as_secs_f64()
                    )))
                }
                Err(_) => std::thread::sleep(Duration::from_millis(50)),
            }
        };
        stream.set_nodelay(true)?;
        let reader = MavlinkReader::new(SpinReader::new(stream.try_clone()?));
        Ok(Self {
            writer: stream,
            reader,
            read_timeout: ReadTimeout::default(),
            seq: 0,
            timeout: frame_timeout,
            pending_state: None,
        })
    }
}

impl PlantLink for TcpPlantClient {
    fn recv_sensors(&mut self) -> Result<SensorFrame, LinkError> {
        let pending = &mut self.pending_state;
        let timeout = self.timeout;
        read_until(
            &mut self.reader,
            &mut self.read_timeout,
            timeout,
            "sensor frame",
            |msg| {
                match msg {
                    Msg::Std(apm::MavMessage::HIL_STATE_QUATERNION(s)) => *pending = Some(s),
                    Msg::Std(apm::MavMessage::AOA_SSA(v)) => {
                        // The vanes follow the state of the same frame.
                        if let Some(state) = pending.take() {
                            return Some(SensorFrame { state, vanes: v });
                        }
                    }
                    _ => {}
                }
                None
            },
        )
    }

    fn send_actuators(
        &mut self,
        answer: &apm::HIL_ACTUATOR_CONTROLS_DATA,
    ) -> Result<(), LinkError> {
        let msg = Msg::Std(apm::MavMessage::HIL_ACTUATOR_CONTROLS(answer.clone()));
        write_msgs(
            &mut self.writer,
            &[msg],
            &mut self.seq,
            dialect::COMPONENT_ID,
        )?;
        Ok(())
    }

    fn remote_paced(&self) -> bool {
        true
    }
}

/// How the plant process runs.
#[derive(Debug, Clone)]
pub struct PlantServeConfig {
    pub frame_hz: f64,
    /// `None`: lockstep (as fast as the autopilot answers); `Some(x)`: x × real time.
    pub speedup: Option<f64>,
    /// Stop after this much simulated time (`None`: run until the link closes).
    pub duration_s: Option<f64>,
    /// The longest wait for an answer.
    pub answer_timeout: Duration,
    /// The longest wait for the autopilot to connect.
    pub accept_timeout: Duration,
}

/// Summary of a served run.
#[derive(Debug, Clone, Copy)]
pub struct PlantRunSummary {
    pub frames: u64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub last_sample: PlantSample,
}

/// Accepts one autopilot on `listener` and runs the lockstep exchange: send a
/// frame, wait for its answer, advance one frame period. `on_frame` sees
/// every sample sent (for traces).
///
/// # Errors
/// No autopilot in time, an answer timeout, or a broken link.
pub fn serve_plant<P: PlantModel>(
    listener: &TcpListener,
    plant: &mut P,
    cfg: &PlantServeConfig,
    mut on_frame: impl FnMut(&PlantSample),
) -> Result<PlantRunSummary, LinkError> {
    let stream = accept_with_timeout(listener, cfg.accept_timeout)?;
    stream.set_nodelay(true)?;
    let mut writer = stream.try_clone()?;
    let mut reader = MavlinkReader::new(SpinReader::new(stream));
    let mut read_timeout = ReadTimeout::default();
    let mut seq = 0u8;
    let mut clock = FrameClock::new(cfg.frame_hz);
    let mut pacer = Pacer::new(cfg.speedup);
    let started = Instant::now();
    loop {
        let sample = plant.sample();
        on_frame(&sample);
        let done = cfg
            .duration_s
            .is_some_and(|d| sample.time_s >= d - 0.5 / cfg.frame_hz);
        if done {
            return Ok(PlantRunSummary {
                frames: clock.frame,
                sim_time_s: sample.time_s,
                wall_time_s: started.elapsed().as_secs_f64(),
                last_sample: sample,
            });
        }
        let frame = hil::encode_sensors(&sample);
        let t_usec = frame.state.time_usec;
        write_msgs(
            &mut writer,
            &[
                Msg::Std(apm::MavMessage::HIL_STATE_QUATERNION(frame.state)),
                Msg::Std(apm::MavMessage::AOA_SSA(frame.vanes)),
            ],
            &mut seq,
            PLANT_COMPONENT_ID,
        )?;
        let answer = read_until(
            &mut reader,
            &mut read_timeout,
            cfg.answer_timeout,
            "actuator answer",
            |msg| match msg {
                Msg::Std(apm::MavMessage::HIL_ACTUATOR_CONTROLS(a)) if a.time_usec == t_usec => {
                    Some(a)
                }
                _ => None,
            },
        )?;
        let (cmd, _) = hil::decode_actuators(&answer);
        let until = clock.next_time();
        plant.advance(&cmd, until);
        clock.frame += 1;
        pacer.wait_until(until);
    }
}

fn accept_with_timeout(listener: &TcpListener, timeout: Duration) -> Result<TcpStream, LinkError> {
    listener.set_nonblocking(true)?;
    let deadline = Instant::now() + timeout;
    loop {
        match listener.accept() {
            Ok((s, _)) => {
                s.set_nonblocking(false)?;
                return Ok(s);
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if Instant::now() >= deadline {
                    return Err(LinkError::Timeout(format!(
                        "no autopilot connected within {:.1} s",
                        timeout.as_secs_f64()
                    )));
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) => return Err(LinkError::Io(e)),
        }
    }
}

/// Monotonic real-time schedule: simulated time `t` is due at
/// `start + (t − t0) / speedup`. Lateness beyond one period is reported (and
/// the schedule re-based so that a stall is not followed by a burst).
#[derive(Debug, Clone)]
pub struct Pacer {
    speedup: Option<f64>,
    origin: Option<(Instant, f64)>,
}

impl Pacer {
    pub fn new(speedup: Option<f64>) -> Self {
        Self {
            speedup: speedup.filter(|s| s.is_finite() && *s > 0.0),
            origin: None,
        }
    }

    /// Sleeps until simulated time `sim_t_s` is due; returns how late (wall
    /// seconds) the caller already was, 0 when on time or unpaced.
    pub fn wait_until(&mut self, sim_t_s: f64) -> f64 {
        let Some(speedup) = self.speedup else {
            return 0.0;
        };
        let Some((start, t0)) = self.origin else {
            // The first frame starts the schedule.
            self.origin = Some((Instant::now(), sim_t_s));
            return 0.0;
        };
        let due = start + Duration::from_secs_f64(((sim_t_s - t0) / speedup).max(0.0));
        let now = Instant::now();
        if now < due {
            std::thread::sleep(due - now);
            0.0
        } else {
            let late = (now - due).as_secs_f64();
            if late > 0.05 {
                // A long stall: start a new schedule from here.
                self.origin = Some((now, sim_t_s));
            }
            late
        }
    }

    pub fn paced(&self) -> bool {
        self.speedup.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plant whose α follows the elevator command: enough to check the
    /// exchange, not physics.
    struct Toy {
        t: f64,
        alpha: f64,
    }

    impl PlantModel for Toy {
        fn sample(&self) -> PlantSample {
            PlantSample {
                time_s: self.t,
                vane_time_s: self.t,
                alpha_rad: self.alpha,
                airspeed_mps: 100.0,
                quaternion: [1.0, 0.0, 0.0, 0.0],
                ..PlantSample::default()
            }
        }
        fn advance(&mut self, cmd: &ActuatorCommands, until_s: f64) {
            self.alpha += cmd.elevator_norm * (until_s - self.t);
            self.t = until_s;
        }
    }

    fn answer_for(f: &SensorFrame) -> apm::HIL_ACTUATOR_CONTROLS_DATA {
        let c = ActuatorCommands {
            elevator_norm: 0.5,
            ..ActuatorCommands::default()
        };
        hil::encode_actuators(&c, f.state.time_usec, apm::MavModeFlag::empty())
    }

    fn drive(link: &mut dyn PlantLink, frames: usize) -> Vec<SensorFrame> {
        let mut seen = Vec::new();
        for _ in 0..frames {
            let Ok(f) = link.recv_sensors() else { break };
            if link.send_actuators(&answer_for(&f)).is_err() {
                break;
            }
            seen.push(f);
        }
        seen
    }

    #[test]
    fn tcp_and_in_process_links_see_identical_frames() {
        let cfg = PlantServeConfig {
            frame_hz: 100.0,
            speedup: None,
            duration_s: Some(0.5),
            answer_timeout: Duration::from_secs(5),
            accept_timeout: Duration::from_secs(5),
        };
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
        let addr = listener.local_addr().expect("addr");
        let server = std::thread::spawn(move || {
            let mut plant = Toy { t: 0.0, alpha: 0.0 };
            serve_plant(&listener, &mut plant, &cfg, |_| {})
        });
        let mut client =
            TcpPlantClient::connect(addr, Duration::from_secs(5), Duration::from_secs(5))
                .expect("connect");
        let remote = drive(&mut client, 1000);
        let summary = server.join().expect("join").expect("served");
        assert_eq!(summary.frames, 50);
        assert_eq!(remote.len(), 50);

        let mut local = InProcessLink::new(Toy { t: 0.0, alpha: 0.0 }, 100.0);
        let here = drive(&mut local, 50);
        assert_eq!(here, remote);
        // α grew at 0.5 rad/s for 0.49 s
        let last = hil::decode_sensors(&here[49]);
        assert!((last.alpha_rad - 0.245).abs() < 1e-5, "{}", last.alpha_rad);
    }

    /// Data already there is read by the poll; data that comes after the
    /// poll has run out is read by the blocking read that follows, and the
    /// back-off doubles with each poll in a row that runs out, up to its
    /// most, and starts again after a poll that finds its data; the other
    /// end closing is an end of file.
    #[test]
    fn the_spinning_read_polls_then_blocks_and_backs_off() {
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
        let mut peer = TcpStream::connect(listener.local_addr().expect("addr")).expect("connect");
        let (stream, _) = listener.accept().expect("accept");
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .expect("timeout");
        let mut r = SpinReader::new(stream);
        let mut buf = [0u8; 16];

        // the bytes may take a moment to arrive: the poll or the read finds them
        peer.write_all(b"now").expect("write");
        let n = r.read(&mut buf).expect("read");
        assert_eq!(&buf[..n], b"now");

        // each later write comes well past LINK_SPIN: every poll runs out
        let (tx, rx) = std::sync::mpsc::channel::<&'static [u8]>();
        let writer = std::thread::spawn(move || {
            for bytes in rx {
                std::thread::sleep(Duration::from_millis(100));
                peer.write_all(bytes).expect("write");
            }
            peer
        });
        // one write through the writer, read back
        fn via(
            r: &mut SpinReader,
            tx: &std::sync::mpsc::Sender<&'static [u8]>,
            bytes: &'static [u8],
            wait: Duration,
        ) {
            tx.send(bytes).expect("writer");
            std::thread::sleep(wait);
            let mut buf = [0u8; 16];
            let n = r.read(&mut buf).expect("read");
            assert_eq!(&buf[..n], bytes);
        }
        let late = |r: &mut SpinReader| via(r, &tx, b"late", Duration::ZERO);
        let mut backoffs = Vec::new();
        for _ in 0..13 {
            // this read polls first
            r.blocking_left = 0;
            late(&mut r);
            backoffs.push(r.blocking_left);
        }
        assert_eq!(
            backoffs,
            [1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 1024, 1024]
        );
        // the reads of the back-off block at once
        late(&mut r);
        assert_eq!(r.blocking_left, 1023);
        // a poll that finds its data (already there) starts the count again
        r.blocking_left = 0;
        tx.send(b"soon").expect("writer");
        std::thread::sleep(Duration::from_millis(400));
        // (a preemption of this thread on a busy machine would skip the poll)
        r.preemptions = preemptions();
        let n = r.read(&mut buf).expect("read");
        assert_eq!(&buf[..n], b"soon");
        assert_eq!(r.polls_run_out, 0);
        late(&mut r);
        assert_eq!(r.blocking_left, 1);

        drop(tx);
        let peer = writer.join().expect("writer");
        drop(peer);
        assert_eq!(r.read(&mut buf).expect("end of file"), 0);
        assert_eq!(r.blocking_left, 0, "read at once");
    }

    #[test]
    fn a_silent_autopilot_is_a_timeout_not_a_hang() {
        let cfg = PlantServeConfig {
            frame_hz: 100.0,
            speedup: None,
            duration_s: None,
            answer_timeout: Duration::from_millis(200),
            accept_timeout: Duration::from_secs(5),
        };
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
        let addr = listener.local_addr().expect("addr");
        let _silent = TcpStream::connect(addr).expect("connect");
        let mut plant = Toy { t: 0.0, alpha: 0.0 };
        let t0 = Instant::now();
        let err = serve_plant(&listener, &mut plant, &cfg, |_| {}).expect_err("must time out");
        assert!(matches!(err, LinkError::Timeout(_)), "{err}");
        assert!(t0.elapsed() < Duration::from_secs(3));
    }

    #[test]
    fn a_trickle_of_other_frames_does_not_stretch_the_answer_timeout() {
        let timeout = Duration::from_millis(200);
        let cfg = PlantServeConfig {
            frame_hz: 100.0,
            speedup: None,
            duration_s: None,
            answer_timeout: timeout,
            accept_timeout: Duration::from_secs(5),
        };
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
        let addr = listener.local_addr().expect("addr");
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let chatter = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut peer = TcpStream::connect(addr).expect("connect");
                let mut seq = 0u8;
                let heartbeat =
                    Msg::Std(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default()));
                // a frame every 20 ms, never the answer, for at most 5 s
                for _ in 0..250 {
                    if stop.load(std::sync::atomic::Ordering::Relaxed)
                        || write_msgs(&mut peer, std::slice::from_ref(&heartbeat), &mut seq, 1)
                            .is_err()
                    {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            })
        };
        let mut plant = Toy { t: 0.0, alpha: 0.0 };
        let t0 = Instant::now();
        let err = serve_plant(&listener, &mut plant, &cfg, |_| {}).expect_err("must time out");
        let waited = t0.elapsed();
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        chatter.join().expect("chatter thread");
        assert!(matches!(err, LinkError::Timeout(_)), "{err}");
        // the wait is the timeout plus at most a tenth (and the scheduler's
        // slack on a busy machine), not the chatter's five seconds
        assert!(waited >= timeout, "{waited:?}");
        assert!(waited < Duration::from_secs(2), "{waited:?}");
    }
}
