//! MAVLink 2 message signing (mavlink.io, "Message Signing"): the 32-byte
//! secret key, the 48-bit timestamp (10 µs units since 2015-01-01 GMT),
//! the check of every received frame and the signature of every frame sent.
//!
//! The signature itself is the `mavlink` crate's
//! (`MAVLinkV2MessageRaw::calculate_signature`: the first 48 bits of
//! SHA-256 over key, header, payload, CRC, link id and timestamp). The
//! policy is this module's, because the crate's `SigningData` keeps its
//! timestamp private and reads the wall clock itself: here the timestamp
//! is persisted and restored, the clock is passed in, and a refusal says
//! why (unsigned, wrong signature, replayed, too old).
//!
//! - **Receiving** (signing on): a frame is accepted when its signature is
//!   right *and* its timestamp is later than the last one accepted on its
//!   stream — (system id, component id, link id) — or, for a stream not
//!   seen before, no more than [`NEW_STREAM_SLACK`] behind the local
//!   timestamp. Unsigned frames are refused except HEARTBEAT and
//!   RADIO_STATUS ([`UNSIGNED_ALLOWED`]), as the specification allows.
//! - **Sending**: every frame is signed, link id [`LINK_ID`], each with a
//!   timestamp one later than the one before (at least the wall clock).
//! - **The timestamp never goes backwards**, across restarts too: the file
//!   next to the `.parm` file ([`timestamp_path`]) holds a bound no
//!   timestamp used so far exceeds. Before a timestamp past the bound is
//!   used, a new bound [`RESERVE`] ahead is written (atomically); at a clean
//!   stop the exact last timestamp is. At start the local timestamp is the
//!   later of the wall clock and the bound + 1, so a restart after kill -9
//!   runs at most [`RESERVE`] ahead of the clock.
//! - **The key** comes from `--signing-key FILE` (64 hex characters), or
//!   from SETUP_SIGNING over a trusted link: a frame signed with the current
//!   key, or — signing off — a ground station on the same machine
//!   (loopback), as a USB link is trusted on a flight controller. A key set
//!   by SETUP_SIGNING is saved to the key file when there is one; an
//!   all-zero key with a zero `initial_timestamp` turns signing off (a key
//!   file of zeros: off at start).

use std::collections::HashMap;
use std::hash::Hash;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use mavlink::MAVLinkV2MessageRaw;

use crate::link::dialect::apm;

/// Length of the secret key.
pub const KEY_LEN: usize = 32;
/// Bit 0 of the incompatibility flags: the frame carries a signature.
const IFLAG_SIGNED: u8 = 0x01;
/// The link id this vehicle signs with (one encoding is fanned out to every
/// link, so every link sees one monotonic stream).
pub const LINK_ID: u8 = 0;
/// Timestamp units per second (10 µs).
pub const UNITS_PER_S: u64 = 100_000;
/// 2015-01-01 00:00:00 GMT in Unix seconds.
const EPOCH_2015_UNIX_S: u64 = 1_420_070_400;
/// The largest timestamp a signature carries (48 bits).
pub const MAX_TIMESTAMP: u64 = (1 << 48) - 1;
/// A stream not seen before may start this far behind the local timestamp.
pub const NEW_STREAM_SLACK: u64 = 60 * UNITS_PER_S;
/// How far ahead of the last used timestamp the persisted bound is set.
pub const RESERVE: u64 = 10 * UNITS_PER_S;
/// Messages accepted unsigned while signing is on.
pub const UNSIGNED_ALLOWED: [u32; 2] = [
    <apm::HEARTBEAT_DATA as mavlink::MessageData>::ID,
    <apm::RADIO_STATUS_DATA as mavlink::MessageData>::ID,
];
/// Refusals from one link this close together are one episode (one
/// STATUSTEXT).
pub const EPISODE_GAP: Duration = Duration::from_secs(5);

/// The 32-byte secret. `Debug` does not show it.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; KEY_LEN]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(..)")
    }
}

/// A key file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("signing key {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error(
        "signing key {path}: {len} characters; the file must hold the 32-byte key as 64 hex characters"
    )]
    Length { path: String, len: usize },
    #[error("signing key {path}: character {at} ({ch:?}) is not a hex digit")]
    NotHex { path: String, at: usize, ch: char },
}

impl SigningKey {
    pub fn from_bytes(bytes: [u8; KEY_LEN]) -> Self {
        Self(bytes)
    }

    pub fn bytes(&self) -> &[u8; KEY_LEN] {
        &self.0
    }

    /// All zeros: "no key" in SETUP_SIGNING and in a key file.
    pub fn is_zero(&self) -> bool {
        self.0 == [0; KEY_LEN]
    }

    /// The key from 64 hex characters (surrounding white space ignored).
    /// `origin` names the text in errors.
    ///
    /// # Errors
    /// Not 64 characters, or one is not a hex digit.
    pub fn parse_hex(text: &str, origin: &str) -> Result<Self, KeyError> {
        let t = text.trim();
        let chars: Vec<char> = t.chars().collect();
        if chars.len() != 2 * KEY_LEN {
            return Err(KeyError::Length {
                path: origin.to_string(),
                len: chars.len(),
            });
        }
        let mut key = [0u8; KEY_LEN];
        for (i, pair) in chars.chunks(2).enumerate() {
            let mut byte = 0u8;
            for (j, ch) in pair.iter().enumerate() {
                let d = ch.to_digit(16).ok_or_else(|| KeyError::NotHex {
                    path: origin.to_string(),
                    at: 2 * i + j + 1,
                    ch: *ch,
                })?;
                byte = byte << 4 | d as u8;
            }
            key[i] = byte;
        }
        Ok(Self(key))
    }

    /// The key in `path`; `None` for a key of zeros (signing off). A file
    /// others may read is used with a WARN line (the key is the link's
    /// only secret).
    ///
    /// # Errors
    /// The file cannot be read or does not hold 64 hex characters.
    pub fn load(path: &Path) -> Result<Option<Self>, KeyError> {
        let origin = crate::link::log::escaped(&path.display().to_string());
        let text = std::fs::read_to_string(path).map_err(|source| KeyError::Read {
            path: origin.clone(),
            source,
        })?;
        #[cfg(unix)]
        if let Ok(meta) = std::fs::metadata(path) {
            let mode = std::os::unix::fs::PermissionsExt::mode(&meta.permissions());
            if mode & 0o077 != 0 {
                tracing::warn!(
                    "signing key {origin} can be read by others (mode {:o}); chmod 600 it",
                    mode & 0o777
                );
            }
        }
        let key = Self::parse_hex(&text, &origin)?;
        Ok((!key.is_zero()).then_some(key))
    }

    fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// Writes `text` to `path` atomically (a temporary file synced, then
/// renamed over it), readable by its owner only.
fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map_or_else(|| "signing".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut opts = std::fs::OpenOptions::new();
        opts.write(true).create(true).truncate(true);
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::mode(&mut opts, 0o600);
        let mut f = opts.open(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Where the signing timestamp of the vehicle whose parameters are in
/// `parm` is kept: `NAME.signing-timestamp` beside `NAME.parm`.
pub fn timestamp_path(parm: &Path) -> PathBuf {
    parm.with_extension("signing-timestamp")
}

/// The signing timestamp of wall time `t`: 10 µs units since 2015-01-01
/// GMT (0 before then).
pub fn timestamp_at(t: SystemTime) -> u64 {
    let since_unix = t
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or(Duration::ZERO);
    let since_2015 = since_unix.saturating_sub(Duration::from_secs(EPOCH_2015_UNIX_S));
    u64::try_from(since_2015.as_micros() / 10).unwrap_or(u64::MAX)
}

/// The signature block of a received MAVLink 2 frame, with the frame to
/// check it against.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameSignature {
    pub link_id: u8,
    pub timestamp: u64,
    frame: Box<MAVLinkV2MessageRaw>,
}

impl FrameSignature {
    /// `None`: the frame is not signed.
    pub fn of(raw: &MAVLinkV2MessageRaw) -> Option<Self> {
        (raw.incompatibility_flags() & IFLAG_SIGNED != 0).then(|| Self {
            link_id: raw.signature_link_id(),
            timestamp: raw.signature_timestamp(),
            frame: Box::new(*raw),
        })
    }

    fn is_valid_with(&self, key: &SigningKey) -> bool {
        let mut expected = [0u8; 6];
        self.frame.calculate_signature(key.bytes(), &mut expected);
        expected == self.frame.signature_value()
    }

    fn stream(&self) -> Stream {
        Stream {
            system_id: self.frame.system_id(),
            component_id: self.frame.component_id(),
            link_id: self.link_id,
        }
    }
}

/// What the check of a received frame found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Check {
    /// Signing is off: every frame is taken as it is.
    Off,
    /// Signed with the key, timestamp later than its stream's last.
    Valid,
    Unsigned,
    /// A signature the key does not give (another key, or altered).
    WrongSignature,
    /// A timestamp not later than the stream's last accepted one.
    Replayed,
    /// A new stream more than [`NEW_STREAM_SLACK`] behind the local
    /// timestamp.
    TooOld,
}

impl Check {
    /// Whether a frame of message `message_id` with this check is taken.
    pub fn admits(self, message_id: u32) -> bool {
        match self {
            Check::Off | Check::Valid => true,
            Check::Unsigned => UNSIGNED_ALLOWED.contains(&message_id),
            Check::WrongSignature | Check::Replayed | Check::TooOld => false,
        }
    }

    /// Why a frame was refused, in a word or two (a STATUSTEXT holds 50
    /// characters): replayed = a timestamp not after its stream's last,
    /// stale = a new stream more than a minute behind.
    pub fn reason(self) -> &'static str {
        match self {
            Check::Off | Check::Valid => "accepted",
            Check::Unsigned => "unsigned",
            Check::WrongSignature => "wrong signature",
            Check::Replayed => "replayed",
            Check::TooOld => "stale",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct Stream {
    system_id: u32,
    component_id: u8,
    link_id: u8,
}

/// How signing starts: the key (or none) and where key and timestamp are
/// kept.
#[derive(Debug, Clone, Default)]
pub struct SigningSetup {
    /// `None`: signing off (until SETUP_SIGNING over a trusted link).
    pub key: Option<SigningKey>,
    /// Where a key set by SETUP_SIGNING is saved (`--signing-key FILE`).
    pub key_file: Option<PathBuf>,
    /// Where the timestamp is kept ([`timestamp_path`]); `None`: not kept.
    pub timestamp_file: Option<PathBuf>,
}

/// A timestamp file that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("signing timestamp {path}: {reason}")]
pub struct TimestampError {
    path: String,
    reason: String,
}

/// The signing state of the link.
#[derive(Debug)]
pub struct Signing {
    key: Option<SigningKey>,
    key_file: Option<PathBuf>,
    timestamp_file: Option<PathBuf>,
    /// the next timestamp to sign with, at least
    next: u64,
    /// no timestamp above this has been used (persisted)
    reserved: u64,
    /// the last timestamp accepted on each stream
    streams: HashMap<Stream, u64>,
}

impl Signing {
    /// Signing as `setup` says, the local timestamp the later of `now` and
    /// the persisted one + 1.
    ///
    /// # Errors
    /// The timestamp file exists but does not hold a timestamp (it is never
    /// replaced then: a lost timestamp could let old frames be replayed).
    pub fn new(setup: SigningSetup, now: u64) -> Result<Self, TimestampError> {
        let stored = match &setup.timestamp_file {
            Some(p) => read_timestamp(p)?,
            None => None,
        };
        let next = stored.map_or(now, |t| now.max(t.saturating_add(1)));
        Ok(Self {
            key: setup.key,
            key_file: setup.key_file,
            timestamp_file: setup.timestamp_file,
            next,
            reserved: stored.unwrap_or(0),
            streams: HashMap::new(),
        })
    }

    pub fn is_on(&self) -> bool {
        self.key.is_some()
    }

    /// Checks a received frame (`None`: unsigned) at local time `now`; a
    /// valid one advances its stream and the local timestamp.
    pub fn check(&mut self, sig: Option<&FrameSignature>, now: u64) -> Check {
        let Some(key) = &self.key else {
            return Check::Off;
        };
        let Some(sig) = sig else {
            return Check::Unsigned;
        };
        let stream = sig.stream();
        let local = self.next.max(now);
        match self.streams.get(&stream) {
            Some(&last) if sig.timestamp <= last => return Check::Replayed,
            None if sig.timestamp.saturating_add(NEW_STREAM_SLACK) < local => return Check::TooOld,
            _ => {}
        }
        if !sig.is_valid_with(key) {
            return Check::WrongSignature;
        }
        self.streams.insert(stream, sig.timestamp);
        self.next = self.next.max(sig.timestamp);
        Check::Valid
    }

    /// Signs `raw` (serialized for signing: the flag set) with the next
    /// timestamp at local time `now`. Writes a new bound first when the
    /// timestamp passes the persisted one.
    ///
    /// # Errors
    /// The bound cannot be written: the frame is not signed (sending it
    /// would let a restart reuse its timestamp). The timestamp is past
    /// [`MAX_TIMESTAMP`] (a peer's frames carried it there): the frame is
    /// not signed, since the 48-bit field would carry it wrapped round.
    pub fn sign(&mut self, raw: &mut MAVLinkV2MessageRaw, now: u64) -> std::io::Result<bool> {
        let Some(key) = self.key.clone() else {
            return Ok(false);
        };
        let t = self.next.max(now);
        if t > MAX_TIMESTAMP {
            return Err(std::io::Error::other(
                "the signing timestamp reached the end of its 48-bit field",
            ));
        }
        self.reserve(t)?;
        self.next = t + 1;
        *raw.signature_link_id_mut() = LINK_ID;
        raw.signature_timestamp_bytes_mut()
            .copy_from_slice(&t.to_le_bytes()[..6]);
        let mut value = [0u8; 6];
        raw.calculate_signature(key.bytes(), &mut value);
        raw.signature_value_mut().copy_from_slice(&value);
        Ok(true)
    }

    fn reserve(&mut self, t: u64) -> std::io::Result<()> {
        if t <= self.reserved {
            return Ok(());
        }
        let bound = t.saturating_add(RESERVE);
        if let Some(p) = &self.timestamp_file {
            write_atomic(p, &format!("{bound}\n"))?;
        }
        self.reserved = bound;
        Ok(())
    }

    /// Saves the exact timestamp reached (a clean stop: the next start
    /// goes on from here, not from the bound).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn save_timestamp(&mut self) -> std::io::Result<()> {
        let Some(p) = &self.timestamp_file else {
            return Ok(());
        };
        let last_used = self.next.saturating_sub(1);
        write_atomic(p, &format!("{last_used}\n"))?;
        self.reserved = last_used;
        Ok(())
    }

    /// SETUP_SIGNING from a link that is `trusted`: the new key, saved to
    /// the key file when there is one, and the local timestamp at least
    /// `initial_timestamp`; an all-zero key with a zero timestamp turns
    /// signing off (the message's definition). Refused, changing nothing:
    /// an untrusted link, an `initial_timestamp` past the 48-bit field
    /// ([`MAX_TIMESTAMP`]: frames would carry it truncated, a timestamp
    /// going backwards), an all-zero key with a timestamp (neither a key
    /// anyone could keep secret nor the "off" request). The last timestamp
    /// of every stream is kept across a new key, so a frame accepted
    /// before it is still a replay after. Returns what to tell the ground
    /// stations.
    pub fn setup(&mut self, data: &apm::SETUP_SIGNING_DATA, trusted: bool) -> (bool, String) {
        if !trusted {
            return (
                false,
                "SETUP_SIGNING refused: not a trusted link (sign it with the current key)".into(),
            );
        }
        if data.initial_timestamp > MAX_TIMESTAMP {
            return (
                false,
                format!(
                    "SETUP_SIGNING refused: initial_timestamp {} past the 48-bit field",
                    data.initial_timestamp
                ),
            );
        }
        let key = SigningKey::from_bytes(data.secret_key);
        if key.is_zero() && data.initial_timestamp != 0 {
            return (
                false,
                "SETUP_SIGNING refused: an all-zero key turns signing off only with initial_timestamp 0".into(),
            );
        }
        let saved = match &self.key_file {
            Some(p) => match write_atomic(p, &format!("{}\n", key.to_hex())) {
                Ok(()) => format!(
                    "saved to {}",
                    crate::link::log::escaped(&p.display().to_string())
                ),
                Err(e) => {
                    return (
                        false,
                        format!("SETUP_SIGNING refused: key file not written ({e})"),
                    )
                }
            },
            None => "not saved: no --signing-key file".into(),
        };
        self.next = self.next.max(data.initial_timestamp);
        if key.is_zero() {
            self.key = None;
            (true, format!("signing off ({saved})"))
        } else {
            self.key = Some(key);
            (true, format!("signing key set ({saved})"))
        }
    }
}

fn read_timestamp(path: &Path) -> Result<Option<u64>, TimestampError> {
    let err = |reason: String| TimestampError {
        path: crate::link::log::escaped(&path.display().to_string()),
        reason,
    };
    match std::fs::read_to_string(path) {
        Ok(text) => text
            .trim()
            .parse::<u64>()
            .map(Some)
            .map_err(|e| err(format!("{e} (the file holds one integer)"))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(err(e.to_string())),
    }
}

/// Refusals grouped in episodes per link: the first refusal after
/// [`EPISODE_GAP`] without one (or after an accepted frame) opens an
/// episode, which gets one STATUSTEXT; the rest are counted.
#[derive(Debug)]
pub struct Episodes<L> {
    last: HashMap<L, Instant>,
}

impl<L> Default for Episodes<L> {
    fn default() -> Self {
        Self {
            last: HashMap::new(),
        }
    }
}

impl<L: Eq + Hash + Copy> Episodes<L> {
    /// A refusal from `link` at `now`: `true` when it opens an episode.
    pub fn refused(&mut self, link: L, now: Instant) -> bool {
        let opens = self
            .last
            .get(&link)
            .is_none_or(|t| now.saturating_duration_since(*t) >= EPISODE_GAP);
        self.last.insert(link, now);
        // forget links quiet for long (a flood of sources stays bounded)
        if self.last.len() > 1024 {
            self.last
                .retain(|_, t| now.saturating_duration_since(*t) < EPISODE_GAP);
        }
        opens
    }

    /// A frame from `link` was accepted: its episode is over.
    pub fn accepted(&mut self, link: L) {
        self.last.remove(&link);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::dialect::{self, Msg};

    /// A PARAM_SET (ALPHA_MAX 12.5, REAL32, to 1/1) from 255/190, sequence
    /// 42, signed by pymavlink 2.4.50 with the key 00 01 02 … 1f, link id 7,
    /// timestamp 0x0123456789ab:
    ///
    /// ```python
    /// from pymavlink.dialects.v20 import ardupilotmega as m
    /// mav = m.MAVLink(None, srcSystem=255, srcComponent=190)
    /// mav.signing.secret_key = bytes(range(32)); mav.signing.link_id = 7
    /// mav.signing.timestamp = 0x0123456789AB; mav.signing.sign_outgoing = True
    /// mav.seq = 42
    /// m.MAVLink_param_set_message(1, 1, b"ALPHA_MAX", 12.5, 9).pack(mav).hex()
    /// ```
    const PYMAVLINK_SIGNED: &str = "fd1701002affbe170000000048410101414c5048415f4d4158000000\
                                    00000000092b7007ab89674523013faffd0bdfb4";
    const VECTOR_TIMESTAMP: u64 = 0x0123_4567_89ab;

    fn vector_key() -> SigningKey {
        let mut k = [0u8; KEY_LEN];
        for (i, b) in k.iter_mut().enumerate() {
            *b = i as u8;
        }
        SigningKey::from_bytes(k)
    }

    fn hex_bytes(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
            .collect()
    }

    fn signing(key: Option<SigningKey>, now: u64) -> Signing {
        Signing::new(
            SigningSetup {
                key,
                ..SigningSetup::default()
            },
            now,
        )
        .expect("no file")
    }

    fn decode_one(bytes: &[u8]) -> dialect::Received {
        let (mut frames, _) = dialect::decode_datagram(bytes);
        assert_eq!(frames.len(), 1, "one frame");
        frames.remove(0)
    }

    #[test]
    fn a_frame_pymavlink_signed_checks_valid_and_once_only() {
        let r = decode_one(&hex_bytes(PYMAVLINK_SIGNED));
        let sig = r.signature.as_ref().expect("signed");
        assert_eq!((sig.link_id, sig.timestamp), (7, VECTOR_TIMESTAMP));
        let mut s = signing(Some(vector_key()), VECTOR_TIMESTAMP);
        assert_eq!(s.check(Some(sig), VECTOR_TIMESTAMP), Check::Valid);
        // the same frame again is a replay
        assert_eq!(s.check(Some(sig), VECTOR_TIMESTAMP), Check::Replayed);
        // another key does not give its signature
        let mut other = vector_key().0;
        other[31] ^= 1;
        let mut s = signing(Some(SigningKey::from_bytes(other)), VECTOR_TIMESTAMP);
        assert_eq!(s.check(Some(sig), VECTOR_TIMESTAMP), Check::WrongSignature);
    }

    #[test]
    fn our_signature_of_the_same_frame_is_pymavlinks() {
        let golden = hex_bytes(PYMAVLINK_SIGNED);
        let r = decode_one(&golden);
        let mut s = signing(Some(vector_key()), 0);
        s.next = VECTOR_TIMESTAMP;
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_with_dialect_for_signing(
            mavlink::MavHeader {
                system_id: 255,
                component_id: 190,
                sequence: 42,
            },
            &dialect::LinkDialect,
            &r.msg,
        )
        .expect("encodes");
        assert!(s.sign(&mut raw, 0).expect("no file"));
        *raw.signature_link_id_mut() = 7;
        // the link id is part of what is signed: sign again with pymavlink's
        let mut value = [0u8; 6];
        raw.calculate_signature(vector_key().bytes(), &mut value);
        raw.signature_value_mut().copy_from_slice(&value);
        assert_eq!(raw.raw_bytes(), &golden[..]);
    }

    #[test]
    fn unsigned_frames_are_refused_but_heartbeat_and_radio_status() {
        let mut s = signing(Some(vector_key()), 0);
        let c = s.check(None, 0);
        assert_eq!(c, Check::Unsigned);
        for id in UNSIGNED_ALLOWED {
            assert!(c.admits(id));
        }
        let param_set = <apm::PARAM_SET_DATA as mavlink::MessageData>::ID;
        assert!(!c.admits(param_set));
        // signing off: everything
        assert!(signing(None, 0).check(None, 0).admits(param_set));
    }

    #[test]
    fn a_new_stream_more_than_a_minute_behind_is_refused() {
        let sig = decode_one(&hex_bytes(PYMAVLINK_SIGNED))
            .signature
            .expect("signed");
        let late = VECTOR_TIMESTAMP + NEW_STREAM_SLACK + 1;
        assert_eq!(
            signing(Some(vector_key()), late).check(Some(&sig), late),
            Check::TooOld
        );
        let in_time = VECTOR_TIMESTAMP + NEW_STREAM_SLACK;
        assert_eq!(
            signing(Some(vector_key()), in_time).check(Some(&sig), in_time),
            Check::Valid
        );
    }

    #[test]
    fn signed_frames_carry_increasing_timestamps_that_survive_a_restart() {
        let dir = tempfile::tempdir().expect("temp dir");
        let ts_file = timestamp_path(&dir.path().join("v.parm"));
        assert_eq!(
            ts_file.file_name().and_then(|n| n.to_str()),
            Some("v.signing-timestamp")
        );
        let setup = || SigningSetup {
            key: Some(vector_key()),
            key_file: None,
            timestamp_file: Some(ts_file.clone()),
        };
        let msg = Msg::Std(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default()));
        let sign = |s: &mut Signing, now: u64| {
            let mut raw = MAVLinkV2MessageRaw::new();
            raw.serialize_message_with_dialect_for_signing(
                mavlink::MavHeader::default(),
                &dialect::LinkDialect,
                &msg,
            )
            .expect("encodes");
            assert!(s.sign(&mut raw, now).expect("written"));
            raw.signature_timestamp()
        };
        let wall = 100_000 * UNITS_PER_S;
        let mut s = Signing::new(setup(), wall).expect("no file yet");
        let first = sign(&mut s, wall);
        let second = sign(&mut s, wall); // the clock has not moved
        assert_eq!((first, second), (wall, wall + 1));
        // killed: the next start is past every timestamp used, even with
        // the clock set back an hour
        let back = wall - 3_600 * UNITS_PER_S;
        let mut s = Signing::new(setup(), back).expect("reads");
        let after_kill = sign(&mut s, back);
        assert!(after_kill > second);
        assert!(
            after_kill <= second + RESERVE + 1,
            "at most the reserve ahead"
        );
        // a clean stop saves the exact timestamp
        s.save_timestamp().expect("saved");
        let mut s = Signing::new(setup(), back).expect("reads");
        assert_eq!(sign(&mut s, back), after_kill + 1);
    }

    #[test]
    fn key_files_are_read_and_bad_ones_named() {
        let dir = tempfile::tempdir().expect("temp dir");
        let p = dir.path().join("k");
        let hex: String = (0..32).map(|i| format!("{i:02X}")).collect();
        std::fs::write(&p, format!("  {hex}\n")).expect("write");
        assert_eq!(SigningKey::load(&p).expect("loads"), Some(vector_key()));
        std::fs::write(&p, "0".repeat(64)).expect("write");
        assert_eq!(SigningKey::load(&p).expect("loads"), None, "zeros: off");
        std::fs::write(&p, &hex[..62]).expect("write");
        let e = SigningKey::load(&p).expect_err("short").to_string();
        assert!(e.contains("62 characters") && e.contains("64 hex"), "{e}");
        std::fs::write(&p, format!("{}g", &hex[..63])).expect("write");
        let e = SigningKey::load(&p).expect_err("not hex").to_string();
        assert!(e.contains("character 64") && e.contains("'g'"), "{e}");
        let e = SigningKey::load(&dir.path().join("none")).expect_err("missing");
        assert!(e.to_string().contains("none"), "{e}");
        assert_eq!(format!("{:?}", vector_key()), "SigningKey(..)");
    }

    #[cfg(unix)]
    #[test]
    fn a_key_file_others_can_read_is_warned_about() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().expect("temp dir");
        let p = dir.path().join("k");
        std::fs::write(&p, vector_key().to_hex()).expect("write");
        for (mode, warned) in [(0o644, true), (0o600, false)] {
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).expect("chmod");
            let log = crate::link::log::captured(|| {
                assert_eq!(SigningKey::load(&p).expect("loads"), Some(vector_key()));
            });
            assert_eq!(
                log.contains("can be read by others"),
                warned,
                "{mode:o}: {log}"
            );
        }
    }

    #[test]
    fn setup_signing_needs_a_trusted_link_and_saves_the_key() {
        let dir = tempfile::tempdir().expect("temp dir");
        let key_file = dir.path().join("key");
        let mut s = Signing::new(
            SigningSetup {
                key: None,
                key_file: Some(key_file.clone()),
                timestamp_file: None,
            },
            0,
        )
        .expect("no file");
        let data = apm::SETUP_SIGNING_DATA {
            initial_timestamp: 5 * UNITS_PER_S,
            target_system: 1,
            target_component: 1,
            secret_key: *vector_key().bytes(),
        };
        let (ok, _) = s.setup(&data, false);
        assert!(!ok && !s.is_on() && !key_file.exists());
        let (ok, text) = s.setup(&data, true);
        assert!(ok && s.is_on(), "{text}");
        assert_eq!(
            SigningKey::load(&key_file).expect("saved"),
            Some(vector_key())
        );
        assert!(s.next >= 5 * UNITS_PER_S);
        let off = apm::SETUP_SIGNING_DATA {
            secret_key: [0; KEY_LEN],
            initial_timestamp: 0,
            ..data
        };
        let (ok, text) = s.setup(&off, true);
        assert!(ok && !s.is_on() && text.contains("off"), "{text}");
        assert_eq!(SigningKey::load(&key_file).expect("saved"), None);
    }

    fn setup_data(key: [u8; KEY_LEN], initial_timestamp: u64) -> apm::SETUP_SIGNING_DATA {
        apm::SETUP_SIGNING_DATA {
            initial_timestamp,
            target_system: 1,
            target_component: 1,
            secret_key: key,
        }
    }

    /// The timestamp `s` signs a HEARTBEAT with at local time `now`.
    fn signed_timestamp(s: &mut Signing, now: u64) -> std::io::Result<u64> {
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_with_dialect_for_signing(
            mavlink::MavHeader::default(),
            &dialect::LinkDialect,
            &Msg::Std(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default())),
        )
        .expect("encodes");
        assert!(s.sign(&mut raw, now)?, "signing on");
        Ok(raw.signature_timestamp())
    }

    #[test]
    fn an_all_zero_key_turns_signing_off_only_with_a_zero_timestamp() {
        let dir = tempfile::tempdir().expect("temp dir");
        let key_file = dir.path().join("key");
        std::fs::write(&key_file, vector_key().to_hex()).expect("write");
        let mut s = Signing::new(
            SigningSetup {
                key: Some(vector_key()),
                key_file: Some(key_file.clone()),
                timestamp_file: None,
            },
            0,
        )
        .expect("no file");
        let (ok, text) = s.setup(&setup_data([0; KEY_LEN], 5 * UNITS_PER_S), true);
        assert!(!ok && text.contains("initial_timestamp 0"), "{text}");
        assert!(s.is_on(), "still signing");
        assert_eq!(
            SigningKey::load(&key_file).expect("kept"),
            Some(vector_key())
        );
        let (ok, text) = s.setup(&setup_data([0; KEY_LEN], 0), true);
        assert!(ok && !s.is_on(), "{text}");
    }

    #[test]
    fn an_initial_timestamp_past_48_bits_is_refused_and_signed_timestamps_keep_rising() {
        let wall = 100_000 * UNITS_PER_S;
        let mut s = signing(Some(vector_key()), wall);
        let before = signed_timestamp(&mut s, wall).expect("signed");
        for t in [MAX_TIMESTAMP + 1, 1 << 48 | 5, u64::MAX] {
            let (ok, text) = s.setup(&setup_data(*vector_key().bytes(), t), true);
            assert!(!ok && text.contains("48-bit"), "{t}: {text}");
        }
        let after = signed_timestamp(&mut s, wall).expect("signed");
        assert_eq!(
            after,
            before + 1,
            "the timestamp on the wire went on from {before}"
        );
        // the last timestamp the field holds is taken, and is the last one signed
        let (ok, text) = s.setup(&setup_data(*vector_key().bytes(), MAX_TIMESTAMP), true);
        assert!(ok, "{text}");
        assert_eq!(
            signed_timestamp(&mut s, wall).expect("signed"),
            MAX_TIMESTAMP
        );
        let e = signed_timestamp(&mut s, wall).expect_err("no 49th bit");
        assert!(e.to_string().contains("48-bit"), "{e}");
    }

    #[test]
    fn a_frame_accepted_before_a_new_key_is_still_a_replay_after_it() {
        let sig = decode_one(&hex_bytes(PYMAVLINK_SIGNED))
            .signature
            .expect("signed");
        let mut s = signing(Some(vector_key()), VECTOR_TIMESTAMP);
        assert_eq!(s.check(Some(&sig), VECTOR_TIMESTAMP), Check::Valid);
        // the same key again, as a ground station re-sending its setup
        let (ok, text) = s.setup(&setup_data(*vector_key().bytes(), 0), true);
        assert!(ok, "{text}");
        assert_eq!(s.check(Some(&sig), VECTOR_TIMESTAMP), Check::Replayed);
        // off and on again
        assert!(s.setup(&setup_data([0; KEY_LEN], 0), true).0);
        assert!(s.setup(&setup_data(*vector_key().bytes(), 0), true).0);
        assert_eq!(s.check(Some(&sig), VECTOR_TIMESTAMP), Check::Replayed);
    }

    #[test]
    fn refusals_close_together_are_one_episode() {
        let mut e = Episodes::default();
        let t0 = Instant::now();
        let opened: Vec<bool> = [0u64, 1, 2, 4]
            .iter()
            .map(|s| e.refused(1u8, t0 + Duration::from_secs(*s)))
            .collect();
        assert_eq!(opened, [true, false, false, false]);
        assert!(e.refused(2u8, t0), "another link, its own episode");
        assert!(e.refused(1u8, t0 + Duration::from_secs(4) + EPISODE_GAP));
        e.accepted(1u8);
        assert!(e.refused(1u8, t0 + Duration::from_secs(10)));
    }

    #[test]
    fn timestamps_count_from_2015_in_10_microsecond_units() {
        // 2015-01-01 00:00:02 GMT
        let t = SystemTime::UNIX_EPOCH + Duration::from_secs(1_420_070_402);
        assert_eq!(timestamp_at(t), 2 * UNITS_PER_S);
        assert_eq!(timestamp_at(SystemTime::UNIX_EPOCH), 0);
    }
}
