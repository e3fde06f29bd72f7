//! A minimal ground station for the integration tests: a UDP socket on a
//! free port that the in-process `sitl` streams to, with time-limited waits.

#![allow(dead_code)]

use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use backstep::autopilot::runner::RunConfig;
use backstep::autopilot::session::{self, AutopilotOptions, Session};
use backstep::link::dialect::{self, apm, backstep as bs, char_array, Msg, Received};

pub struct Gcs {
    pub sock: UdpSocket,
    pub vehicle: SocketAddr,
    seq: u8,
}

impl Gcs {
    pub fn bind() -> Gcs {
        let sock = UdpSocket::bind("127.0.0.1:0").expect("bind gcs socket");
        sock.set_read_timeout(Some(Duration::from_millis(50)))
            .expect("timeout");
        Gcs {
            sock,
            vehicle: "127.0.0.1:9".parse().expect("addr"),
            seq: 0,
        }
    }

    pub fn addr(&self) -> SocketAddr {
        self.sock.local_addr().expect("local addr")
    }

    pub fn send(&mut self, msg: Msg) {
        let bytes = backstep::link::gcs::gcs_frame(&msg, self.seq);
        self.seq = self.seq.wrapping_add(1);
        self.sock.send_to(&bytes, self.vehicle).expect("send");
    }

    pub fn send_raw(&self, bytes: &[u8]) {
        self.sock.send_to(bytes, self.vehicle).expect("send raw");
    }

    /// Every message received within `timeout` for which `f` returns Some,
    /// stopping at the first.
    pub fn wait_for<T>(
        &self,
        timeout: Duration,
        mut f: impl FnMut(&Received) -> Option<T>,
    ) -> Option<T> {
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 65536];
        while Instant::now() < deadline {
            if let Ok((n, _)) = self.sock.recv_from(&mut buf) {
                let (frames, _) = dialect::decode_datagram(&buf[..n]);
                for r in frames {
                    if let Some(v) = f(&r) {
                        return Some(v);
                    }
                }
            }
        }
        None
    }

    /// Drains everything for `d`, passing each message to `f`.
    pub fn collect_for(&self, d: Duration, mut f: impl FnMut(&Received)) {
        let _ = self.wait_for::<()>(d, |r| {
            f(r);
            None
        });
    }
}

/// A ground station's HEARTBEAT.
pub fn heartbeat() -> Msg {
    Msg::Std(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        mavtype: apm::MavType::MAV_TYPE_GCS,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
        mavlink_version: 3,
        ..apm::HEARTBEAT_DATA::default()
    }))
}

pub fn param_set(name: &str, value: f32) -> Msg {
    Msg::Std(apm::MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
        param_value: value,
        target_system: 1,
        target_component: 1,
        param_id: char_array(name),
        param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
    }))
}

pub fn param_read_name(name: &str) -> Msg {
    Msg::Std(apm::MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: char_array(name),
        },
    ))
}

pub fn param_read_index(index: i16) -> Msg {
    Msg::Std(apm::MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: index,
            target_system: 1,
            target_component: 1,
            param_id: char_array(""),
        },
    ))
}

pub fn command(command: apm::MavCmd, p: [f32; 7]) -> Msg {
    Msg::Std(apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    }))
}

pub fn setpoint(alpha_deg: f32, beta_deg: f32, ps_dps: f32) -> Msg {
    Msg::Bs(bs::MavMessage::BACKSTEP_SETPOINT(
        bs::BACKSTEP_SETPOINT_DATA {
            time_boot_ms: 0,
            alpha_ref: alpha_deg.to_radians(),
            beta_ref: beta_deg.to_radians(),
            p_s_ref: ps_dps.to_radians(),
            target_system: 1,
            target_component: 1,
            type_mask: 0,
        },
    ))
}

/// PARAM_VALUE of `name`, if `r` is one.
pub fn param_value_of(r: &Received, name: &str) -> Option<f32> {
    match &r.msg {
        Msg::Std(apm::MavMessage::PARAM_VALUE(v))
            if dialect::char_array_str(&v.param_id).as_deref() == Some(name) =>
        {
            Some(v.param_value)
        }
        _ => None,
    }
}

pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "backstep-{tag}-{}-{}",
        std::process::id(),
        Instant::now().elapsed().as_nanos()
    ));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// An in-process sitl on free ports streaming to `gcs`.
pub fn start_sitl(
    gcs: &mut Gcs,
    parm: &Path,
    speedup: Option<f64>,
    duration_s: Option<f64>,
) -> Session {
    let opts = AutopilotOptions {
        airframe: "gam".into(),
        parm_path: parm.to_path_buf(),
        run: RunConfig {
            speedup,
            duration_s,
        },
        udp_bind: "127.0.0.1:0".parse().expect("addr"),
        udp_out: vec![gcs.addr()],
        tcp_bind: Some("127.0.0.1:0".parse().expect("addr")),
        strict_params: false,
        signing_key: None,
    };
    let s = session::start_sitl(&opts, Some(7), None).expect("sitl starts");
    gcs.vehicle = s.udp_addr;
    s
}

/// Every CRC-valid frame received within `timeout`, as the crate's own
/// reader sees it (no typed decode: a COMMAND_ACK for a command id outside
/// `MavCmd` is still seen), until `f` returns Some.
pub fn wait_raw<T>(
    gcs: &Gcs,
    timeout: Duration,
    mut f: impl FnMut(&mavlink::MAVLinkMessageRaw) -> Option<T>,
) -> Option<T> {
    let deadline = Instant::now() + timeout;
    let mut buf = [0u8; 65536];
    while Instant::now() < deadline {
        if let Ok((n, _)) = gcs.sock.recv_from(&mut buf) {
            let mut reader = mavlink::MavlinkReader::new(&buf[..n]);
            while let Ok(raw) = reader.read_any_raw_message_with_dialect(&dialect::LinkDialect) {
                if let Some(v) = f(&raw) {
                    return Some(v);
                }
            }
        }
    }
    None
}

/// A COMMAND_LONG payload with any command id (bytes as on the wire).
pub fn command_long_raw(command: u16, target_system: u8, target_component: u8, p1: f32) -> Msg {
    let mut payload = vec![0u8; 33];
    payload[0..4].copy_from_slice(&p1.to_le_bytes());
    payload[28..30].copy_from_slice(&command.to_le_bytes());
    payload[30] = target_system;
    payload[31] = target_component;
    Msg::Raw(dialect::RawFrame {
        message_id: 76,
        payload,
    })
}

/// A COMMAND_INT payload with any command id and frame byte.
pub fn command_int_raw(command: u16, target_system: u8, target_component: u8, frame: u8) -> Msg {
    let mut payload = vec![0u8; 35];
    payload[16..20].copy_from_slice(&473_977_420i32.to_le_bytes());
    payload[28..30].copy_from_slice(&command.to_le_bytes());
    payload[30] = target_system;
    payload[31] = target_component;
    payload[32] = frame;
    Msg::Raw(dialect::RawFrame {
        message_id: 75,
        payload,
    })
}

/// A PARAM_SET payload with any `param_type` byte.
pub fn param_set_raw(name: &str, value: f32, param_type: u8) -> Msg {
    let mut payload = vec![0u8; 23];
    payload[0..4].copy_from_slice(&value.to_le_bytes());
    payload[4] = 1;
    payload[5] = 1;
    for (d, s) in payload[6..22].iter_mut().zip(name.bytes()) {
        *d = s;
    }
    payload[22] = param_type;
    Msg::Raw(dialect::RawFrame {
        message_id: 23,
        payload,
    })
}
