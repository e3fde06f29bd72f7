//! MAVLink FTP (FILE_TRANSFER_PROTOCOL), read-only, over the virtual files
//! of [`files`]: OpenFileRO, ReadFile, BurstReadFile, TerminateSession and
//! ResetSessions. Any other path is FileNotFound, a write of any kind
//! FileProtected, an opcode this server does not implement (ListDirectory,
//! CalcFileCRC32, …) UnknownCommand. A session takes the id the client
//! asks for in its OpenFileRO (as ArduPilot's server does, so that
//! MAVProxy's and pymavlink's clients both find their replies); with
//! every session taken, an open replaces the one opened longest ago (a
//! ground station that went away without TerminateSession cannot lock the
//! others out). Pure: [`FtpServer::handle`] takes a
//! request payload and the files, and returns the reply payloads.
//!
//! Payload layout (MAVLink FTP): seq u16 at 0, session 2, opcode 3, size 4,
//! req_opcode 5, burst_complete 6, padding 7, offset u32 at 8, data at 12.

pub mod files;

/// FILE_TRANSFER_PROTOCOL.payload length.
pub const PAYLOAD_LEN: usize = 251;
/// Data bytes in one payload.
pub const MAX_DATA: usize = PAYLOAD_LEN - 12;
/// Files open at once.
pub const MAX_SESSIONS: usize = 4;

pub type Payload = [u8; PAYLOAD_LEN];

/// The opcodes (MAVLink FTP).
pub mod op {
    pub const TERMINATE_SESSION: u8 = 1;
    pub const RESET_SESSIONS: u8 = 2;
    pub const LIST_DIRECTORY: u8 = 3;
    pub const OPEN_FILE_RO: u8 = 4;
    pub const READ_FILE: u8 = 5;
    pub const CREATE_FILE: u8 = 6;
    pub const WRITE_FILE: u8 = 7;
    pub const REMOVE_FILE: u8 = 8;
    pub const CREATE_DIRECTORY: u8 = 9;
    pub const REMOVE_DIRECTORY: u8 = 10;
    pub const OPEN_FILE_WO: u8 = 11;
    pub const TRUNCATE_FILE: u8 = 12;
    pub const RENAME: u8 = 13;
    pub const BURST_READ_FILE: u8 = 15;
    pub const ACK: u8 = 128;
    pub const NAK: u8 = 129;
}

/// NAK error codes (the first data byte of a NAK).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum FtpError {
    Fail = 1,
    InvalidDataSize = 3,
    InvalidSession = 4,
    Eof = 6,
    UnknownCommand = 7,
    FileProtected = 9,
    FileNotFound = 10,
}

/// A request or reply payload, read out.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    pub seq: u16,
    pub session: u8,
    pub opcode: u8,
    pub req_opcode: u8,
    pub burst_complete: bool,
    pub offset: u32,
    pub data: Vec<u8>,
}

impl Packet {
    pub fn parse(p: &Payload) -> Packet {
        let size = usize::from(p[4]).min(MAX_DATA);
        Packet {
            seq: u16::from_le_bytes([p[0], p[1]]),
            session: p[2],
            opcode: p[3],
            req_opcode: p[5],
            burst_complete: p[6] != 0,
            offset: u32::from_le_bytes([p[8], p[9], p[10], p[11]]),
            data: p[12..12 + size].to_vec(),
        }
    }

    pub fn encode(&self) -> Payload {
        let mut p = [0u8; PAYLOAD_LEN];
        let n = self.data.len().min(MAX_DATA);
        p[0..2].copy_from_slice(&self.seq.to_le_bytes());
        p[2] = self.session;
        p[3] = self.opcode;
        p[4] = n as u8;
        p[5] = self.req_opcode;
        p[6] = u8::from(self.burst_complete);
        p[8..12].copy_from_slice(&self.offset.to_le_bytes());
        p[12..12 + n].copy_from_slice(&self.data[..n]);
        p
    }

    /// The size field: the requested byte count of a read.
    fn size(p: &Payload) -> usize {
        usize::from(p[4])
    }
}

/// The open files.
#[derive(Debug, Clone, Default)]
pub struct FtpServer {
    /// (session id, the file's bytes read once at open), oldest first
    sessions: Vec<(u8, Vec<u8>)>,
}

impl FtpServer {
    fn session(&self, id: u8) -> Option<&[u8]> {
        self.sessions
            .iter()
            .find(|(s, _)| *s == id)
            .map(|(_, f)| f.as_slice())
    }
}

impl FtpServer {
    /// The replies to request `req`; `read` gives the file at a path.
    pub fn handle(
        &mut self,
        req: &Payload,
        read: &dyn Fn(&str) -> Option<Vec<u8>>,
    ) -> Vec<Payload> {
        let r = Packet::parse(req);
        let reply = |opcode: u8, session: u8, offset: u32, data: Vec<u8>| Packet {
            seq: r.seq.wrapping_add(1),
            session,
            opcode,
            req_opcode: r.opcode,
            burst_complete: false,
            offset,
            data,
        };
        let nak = |e: FtpError| vec![reply(op::NAK, r.session, r.offset, vec![e as u8]).encode()];
        let ack = |data: Vec<u8>| vec![reply(op::ACK, r.session, r.offset, data).encode()];
        match r.opcode {
            op::RESET_SESSIONS => {
                self.sessions.clear();
                ack(Vec::new())
            }
            op::TERMINATE_SESSION => {
                match self.sessions.iter().position(|(s, _)| *s == r.session) {
                    Some(i) => {
                        self.sessions.remove(i);
                        ack(Vec::new())
                    }
                    None => nak(FtpError::InvalidSession),
                }
            }
            op::OPEN_FILE_RO => {
                let path = String::from_utf8_lossy(&r.data);
                let path = path.trim_end_matches('\0');
                let Some(bytes) = read(path) else {
                    return nak(FtpError::FileNotFound);
                };
                // the client's id, reopened; or a new one, in place of the
                // oldest when all are taken
                self.sessions.retain(|(s, _)| *s != r.session);
                if self.sessions.len() >= MAX_SESSIONS {
                    self.sessions.remove(0);
                }
                let len = (bytes.len() as u32).to_le_bytes().to_vec();
                self.sessions.push((r.session, bytes));
                vec![reply(op::ACK, r.session, 0, len).encode()]
            }
            op::READ_FILE | op::BURST_READ_FILE => {
                let Some(file) = self.session(r.session) else {
                    return nak(FtpError::InvalidSession);
                };
                let start = r.offset as usize;
                if start >= file.len() {
                    return nak(FtpError::Eof);
                }
                let chunk = match Packet::size(req) {
                    0 => MAX_DATA,
                    n => n.min(MAX_DATA),
                };
                if r.opcode == op::READ_FILE {
                    let end = (start + chunk).min(file.len());
                    return ack(file[start..end].to_vec());
                }
                // the rest of the file, one packet per chunk; the last
                // marks the burst complete
                let chunks: Vec<(usize, &[u8])> = (start..file.len())
                    .step_by(chunk)
                    .map(|o| (o, &file[o..(o + chunk).min(file.len())]))
                    .collect();
                let last = chunks.len() - 1;
                chunks
                    .into_iter()
                    .enumerate()
                    .map(|(i, (o, bytes))| {
                        Packet {
                            seq: r.seq.wrapping_add(1 + i as u16),
                            burst_complete: i == last,
                            ..reply(op::ACK, r.session, o as u32, bytes.to_vec())
                        }
                        .encode()
                    })
                    .collect()
            }
            op::CREATE_FILE
            | op::WRITE_FILE
            | op::REMOVE_FILE
            | op::CREATE_DIRECTORY
            | op::REMOVE_DIRECTORY
            | op::OPEN_FILE_WO
            | op::TRUNCATE_FILE
            | op::RENAME => nak(FtpError::FileProtected),
            op::LIST_DIRECTORY => nak(FtpError::UnknownCommand),
            _ => nak(FtpError::UnknownCommand),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = "@PARAM/param.pck";

    fn file() -> Vec<u8> {
        (0..600u32).map(|i| (i % 251) as u8).collect()
    }

    fn read(path: &str) -> Option<Vec<u8>> {
        (path == FILE).then(file)
    }

    fn request(opcode: u8, session: u8, offset: u32, size: u8, data: &[u8]) -> Payload {
        let mut p = Packet {
            seq: 7,
            session,
            opcode,
            req_opcode: 0,
            burst_complete: false,
            offset,
            data: data.to_vec(),
        }
        .encode();
        if data.is_empty() {
            p[4] = size;
        }
        p
    }

    fn one(replies: Vec<Payload>) -> Packet {
        let [r] = replies.as_slice() else {
            panic!("one reply expected, got {}", replies.len())
        };
        Packet::parse(r)
    }

    fn nak_of(p: &Packet) -> Option<u8> {
        (p.opcode == op::NAK).then(|| p.data[0])
    }

    #[test]
    fn a_file_opened_is_read_whole_by_a_burst_and_by_reads() {
        let mut s = FtpServer::default();
        let open = one(s.handle(&request(op::OPEN_FILE_RO, 0, 0, 0, FILE.as_bytes()), &read));
        assert_eq!(
            (open.opcode, open.req_opcode, open.seq),
            (op::ACK, op::OPEN_FILE_RO, 8)
        );
        assert_eq!(open.data, 600u32.to_le_bytes());
        let session = open.session;

        let burst = s.handle(&request(op::BURST_READ_FILE, session, 0, 80, &[]), &read);
        let packets: Vec<Packet> = burst.iter().map(Packet::parse).collect();
        assert_eq!(packets.len(), 8, "600 bytes in chunks of 80");
        let mut got = Vec::new();
        for (i, p) in packets.iter().enumerate() {
            assert_eq!(p.offset as usize, got.len());
            assert_eq!(p.seq, 8 + i as u16);
            assert_eq!(p.burst_complete, i == packets.len() - 1);
            got.extend_from_slice(&p.data);
        }
        assert_eq!(got, file());
        let eof = one(s.handle(&request(op::BURST_READ_FILE, session, 600, 80, &[]), &read));
        assert_eq!(nak_of(&eof), Some(FtpError::Eof as u8));

        let r = one(s.handle(&request(op::READ_FILE, session, 590, 239, &[]), &read));
        assert_eq!((r.opcode, r.offset, r.data.len()), (op::ACK, 590, 10));
        let done = one(s.handle(&request(op::TERMINATE_SESSION, session, 0, 0, &[]), &read));
        assert_eq!(done.opcode, op::ACK);
        let gone = one(s.handle(&request(op::READ_FILE, session, 0, 10, &[]), &read));
        assert_eq!(nak_of(&gone), Some(FtpError::InvalidSession as u8));
    }

    #[test]
    fn other_paths_writes_and_unknown_opcodes_are_refused_with_their_error() {
        let mut s = FtpServer::default();
        let cases = [
            (
                request(op::OPEN_FILE_RO, 0, 0, 0, b"/etc/passwd"),
                FtpError::FileNotFound,
            ),
            (
                request(op::CREATE_FILE, 0, 0, 0, FILE.as_bytes()),
                FtpError::FileProtected,
            ),
            (
                request(op::WRITE_FILE, 0, 0, 4, &[]),
                FtpError::FileProtected,
            ),
            (
                request(op::REMOVE_FILE, 0, 0, 0, FILE.as_bytes()),
                FtpError::FileProtected,
            ),
            (
                request(op::OPEN_FILE_WO, 0, 0, 0, FILE.as_bytes()),
                FtpError::FileProtected,
            ),
            (
                request(op::LIST_DIRECTORY, 0, 0, 0, b"/"),
                FtpError::UnknownCommand,
            ),
            (request(200, 0, 0, 0, &[]), FtpError::UnknownCommand),
            (
                request(op::READ_FILE, 3, 0, 10, &[]),
                FtpError::InvalidSession,
            ),
            (
                request(op::TERMINATE_SESSION, 9, 0, 0, &[]),
                FtpError::InvalidSession,
            ),
        ];
        for (req, e) in cases {
            let p = one(s.handle(&req, &read));
            assert_eq!(nak_of(&p), Some(e as u8), "opcode {}", req[3]);
            assert_eq!(p.req_opcode, req[3]);
        }
    }

    #[test]
    fn sessions_take_the_clients_id_the_oldest_gives_way_and_a_reset_frees_all() {
        let mut s = FtpServer::default();
        let open = |id: u8| request(op::OPEN_FILE_RO, id, 0, 0, FILE.as_bytes());
        let read_of = |id: u8| request(op::READ_FILE, id, 0, 10, &[]);
        let ids: Vec<u8> = [60, 7, 60, 8, 9, 10]
            .into_iter()
            .map(|id| one(s.handle(&open(id), &read)).session)
            .collect();
        assert_eq!(
            ids,
            [60, 7, 60, 8, 9, 10],
            "each reply in the client's session"
        );
        // 60 reopened, then 7 was the oldest of five: it gave way
        let gone = one(s.handle(&read_of(7), &read));
        assert_eq!(nak_of(&gone), Some(FtpError::InvalidSession as u8));
        assert_eq!(one(s.handle(&read_of(60), &read)).opcode, op::ACK);
        assert_eq!(
            one(s.handle(&request(op::RESET_SESSIONS, 0, 0, 0, &[]), &read)).opcode,
            op::ACK
        );
        let gone = one(s.handle(&read_of(60), &read));
        assert_eq!(nak_of(&gone), Some(FtpError::InvalidSession as u8));
    }
}
