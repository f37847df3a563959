//! The wire protocol between the PC (`UdpRig`) and a rig (its microcontroller, or
//! `rig-emulator`), version [`VERSION`]. One UDP datagram is one packet; everything is
//! little-endian.
//!
//! ```text
//! offset size field
//!  0      2   magic "PH" (0x50 0x48)
//!  2      1   version (1)
//!  3      1   kind (see Kind)
//!  4      4   seq: u32, the sender's packet counter (+1 per packet, per session)
//!  8      8   tick: u64, the plant tick the packet is about
//! 16      n   body (by kind, below)
//! 16+n    4   CRC-32/ISO-HDLC (the zlib/Ethernet CRC) of bytes 0..16+n
//! ```
//!
//! | kind | direction | body | length | meaning |
//! | --- | --- | --- | --- | --- |
//! | 1 `Hello` | PC -> rig | `flags: u32` | 24 | start a session: reset the model / clear the safe state; answered by a `Reading` of `tick`; `flags` bit 0 [`LOCKSTEP`]: the PC drives a model tick by tick and may fall silent for long (a rig's own silence watchdog is then off; real hardware refuses such a session) |
//! | 2 `Sample` | PC -> rig | - | 20 | read the sensors for `tick`; answered by a `Reading` |
//! | 3 `Force` | PC -> rig | `u: f64` [N] | 28 | apply `u` from `tick` until the next `Force` |
//! | 4 `SafeStop` | PC -> rig | - | 20 | zero force and the safe state, latched until the next `Hello` |
//! | 5 `Reading` | rig -> PC | see [`ReadingBody`] | 92 | the sensors at `tick`, answering request `ack` |
//!
//! `Reading` body: `ack: u32` (the `seq` of the request answered), `valid: u32` (bit i: x\[i\]
//! valid), `faults: u32` (`common::rig::RigFaults` bits), `flags: u32` (bit 0 [`TRUTH`]: the
//! packet carries a model's truth), `x: [f64; 4]` (rad, rad/s, m, m/s), `force: f64` (the force
//! in effect [N], NaN if unknown), `n1: f64`, `n2: f64` (the true disturbances when `TRUTH`,
//! else 0).
//!
//! Rejection rules (each rejected packet is counted in `common::rig::Rejected` and never
//! applied): shorter than 20 bytes or than its kind requires: `truncated`; bad magic, unknown
//! kind, or longer than its kind: `malformed`; another version: `wrong_version`; CRC mismatch:
//! `bad_checksum`. On top of decoding, each receiver keeps the highest `seq` it accepted from
//! its peer in the session: the same `seq` again is a `duplicate`, a lower one `out_of_order`
//! (a `Hello` starts a new session and is exempt).

use common::rig::{Reading, Rejected, RigFaults};

/// The protocol version in every packet.
pub const VERSION: u8 = 1;
/// The first two bytes of every packet.
pub const MAGIC: [u8; 2] = *b"PH";
/// Header length [bytes].
pub const HEADER: usize = 16;
/// CRC length [bytes].
pub const CRC: usize = 4;
/// [`ReadingBody::flags`]: the reading carries a model's truth (`x` exact, `n1`, `n2` set).
pub const TRUTH: u32 = 1;
/// `Hello` flags: a lockstep session (see the module docs).
pub const LOCKSTEP: u32 = 1;
/// The longest packet [bytes] (a `Reading`).
pub const MAX_LEN: usize = HEADER + READING_BODY + CRC;
const READING_BODY: usize = 72;

/// The kind of a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Kind {
    /// PC -> rig: start a session.
    Hello = 1,
    /// PC -> rig: read the sensors.
    Sample = 2,
    /// PC -> rig: apply a force.
    Force = 3,
    /// PC -> rig: zero force, safe state.
    SafeStop = 4,
    /// rig -> PC: the sensors.
    Reading = 5,
}

impl Kind {
    const fn from_u8(v: u8) -> Option<Self> {
        match v {
            1 => Some(Self::Hello),
            2 => Some(Self::Sample),
            3 => Some(Self::Force),
            4 => Some(Self::SafeStop),
            5 => Some(Self::Reading),
            _ => None,
        }
    }

    /// The body length of this kind [bytes].
    pub const fn body_len(self) -> usize {
        match self {
            Self::Sample | Self::SafeStop => 0,
            Self::Hello => 4,
            Self::Force => 8,
            Self::Reading => READING_BODY,
        }
    }

    /// The whole packet's length [bytes].
    pub const fn packet_len(self) -> usize {
        HEADER + self.body_len() + CRC
    }
}

/// The body of a `Reading`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadingBody {
    /// The `seq` of the request this answers.
    pub ack: u32,
    /// The sensors, their validity and the force in effect.
    pub reading: Reading,
    /// The rig's own faults.
    pub faults: RigFaults,
    /// [`TRUTH`] or 0.
    pub flags: u32,
    /// The true disturbances (with [`TRUTH`]).
    pub n1: f64,
    /// See `n1`.
    pub n2: f64,
}

/// What a packet says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Body {
    /// `Hello` with its flags ([`LOCKSTEP`]).
    Hello(u32),
    /// `Sample`.
    Sample,
    /// `Force` of `u` [N].
    Force(f64),
    /// `SafeStop`.
    SafeStop,
    /// `Reading`.
    Reading(ReadingBody),
}

impl Body {
    /// The kind.
    pub const fn kind(&self) -> Kind {
        match self {
            Self::Hello(_) => Kind::Hello,
            Self::Sample => Kind::Sample,
            Self::Force(_) => Kind::Force,
            Self::SafeStop => Kind::SafeStop,
            Self::Reading(_) => Kind::Reading,
        }
    }
}

/// One packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Packet {
    /// The sender's packet counter.
    pub seq: u32,
    /// The tick it is about.
    pub tick: u64,
    /// What it says.
    pub body: Body,
}

/// Why a datagram is not a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Shorter than the header or than its kind requires.
    #[error("truncated packet: {len} bytes, {need} needed")]
    Truncated {
        /// Bytes received.
        len: usize,
        /// Bytes needed.
        need: usize,
    },
    /// Bad magic, unknown kind, or longer than its kind.
    #[error("malformed packet: {0}")]
    Malformed(&'static str),
    /// Another protocol version.
    #[error("protocol version {0}, this side speaks {VERSION}")]
    WrongVersion(u8),
    /// The CRC does not match.
    #[error("checksum mismatch")]
    BadChecksum,
}

impl DecodeError {
    /// Counts this rejection into `r`.
    pub fn count(self, r: &mut Rejected) {
        match self {
            Self::Truncated { .. } => r.truncated += 1,
            Self::Malformed(_) => r.malformed += 1,
            Self::WrongVersion(_) => r.wrong_version += 1,
            Self::BadChecksum => r.bad_checksum += 1,
        }
    }
}

fn crc(bytes: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(bytes);
    h.finalize()
}

impl Packet {
    /// Encodes the packet into `out` (cleared first).
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(&MAGIC);
        out.push(VERSION);
        out.push(self.body.kind() as u8);
        out.extend_from_slice(&self.seq.to_le_bytes());
        out.extend_from_slice(&self.tick.to_le_bytes());
        match &self.body {
            Body::Sample | Body::SafeStop => {}
            Body::Hello(flags) => out.extend_from_slice(&flags.to_le_bytes()),
            Body::Force(u) => out.extend_from_slice(&u.to_le_bytes()),
            Body::Reading(r) => {
                for v in [r.ack, r.reading.valid, r.faults.0, r.flags] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
                for v in r.reading.x.iter().chain(&[r.reading.force, r.n1, r.n2]) {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        let c = crc(out);
        out.extend_from_slice(&c.to_le_bytes());
    }

    /// The encoded packet.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(MAX_LEN);
        self.encode(&mut v);
        v
    }

    /// Decodes one datagram (see the module docs for the order of the checks).
    pub fn decode(b: &[u8]) -> Result<Self, DecodeError> {
        let min = HEADER + CRC;
        if b.len() >= 2 && b[..2] != MAGIC {
            return Err(DecodeError::Malformed("bad magic"));
        }
        if b.len() < min {
            return Err(DecodeError::Truncated {
                len: b.len(),
                need: min,
            });
        }
        if b[2] != VERSION {
            return Err(DecodeError::WrongVersion(b[2]));
        }
        let kind = Kind::from_u8(b[3]).ok_or(DecodeError::Malformed("unknown kind"))?;
        if b.len() < kind.packet_len() {
            return Err(DecodeError::Truncated {
                len: b.len(),
                need: kind.packet_len(),
            });
        }
        if b.len() > kind.packet_len() {
            return Err(DecodeError::Malformed("longer than its kind"));
        }
        let (data, tail) = b.split_at(b.len() - CRC);
        if crc(data) != u32::from_le_bytes(tail.try_into().unwrap_or_default()) {
            return Err(DecodeError::BadChecksum);
        }
        let u32_at = |o: usize| u32::from_le_bytes(data[o..o + 4].try_into().unwrap_or_default());
        let f64_at = |o: usize| f64::from_le_bytes(data[o..o + 8].try_into().unwrap_or_default());
        let seq = u32_at(4);
        let tick = u64::from_le_bytes(data[8..16].try_into().unwrap_or_default());
        let body = match kind {
            Kind::Hello => Body::Hello(u32_at(HEADER)),
            Kind::Sample => Body::Sample,
            Kind::SafeStop => Body::SafeStop,
            Kind::Force => Body::Force(f64_at(HEADER)),
            Kind::Reading => {
                let o = HEADER;
                Body::Reading(ReadingBody {
                    ack: u32_at(o),
                    faults: RigFaults(u32_at(o + 8)),
                    flags: u32_at(o + 12),
                    reading: Reading {
                        x: [
                            f64_at(o + 16),
                            f64_at(o + 24),
                            f64_at(o + 32),
                            f64_at(o + 40),
                        ],
                        valid: u32_at(o + 4),
                        force: f64_at(o + 48),
                    },
                    n1: f64_at(o + 56),
                    n2: f64_at(o + 64),
                })
            }
        };
        Ok(Self { seq, tick, body })
    }
}

/// A receiver's sequence check: the highest `seq` accepted from the peer in this session.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqCheck {
    last: Option<u32>,
}

impl SeqCheck {
    /// Accepts `seq` if it is newer than every accepted one; otherwise counts it (duplicate
    /// or out of order) and refuses it.
    pub fn accept(&mut self, seq: u32, rejected: &mut Rejected) -> bool {
        match self.last {
            Some(l) if seq == l => {
                rejected.duplicate += 1;
                false
            }
            Some(l) if seq < l => {
                rejected.out_of_order += 1;
                false
            }
            _ => {
                self.last = Some(seq);
                true
            }
        }
    }

    /// A new session starting at `seq` (a `Hello`).
    pub fn restart(&mut self, seq: u32) {
        self.last = Some(seq);
    }
}

#[cfg(test)]
// Values are copied bit for bit: exact comparison is the point.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    fn reading() -> Packet {
        Packet {
            seq: 7,
            tick: 1234,
            body: Body::Reading(ReadingBody {
                ack: 41,
                reading: Reading {
                    x: [0.1, -0.2, 0.3, f64::MIN_POSITIVE],
                    valid: 0b1011,
                    force: -1.5,
                },
                faults: RigFaults::SENSOR,
                flags: TRUTH,
                n1: 0.25,
                n2: -0.125,
            }),
        }
    }

    #[test]
    fn every_kind_round_trips_at_its_length() {
        for p in [
            Packet {
                seq: 0,
                tick: 0,
                body: Body::Hello(LOCKSTEP),
            },
            Packet {
                seq: 1,
                tick: 9,
                body: Body::Sample,
            },
            Packet {
                seq: 2,
                tick: 9,
                body: Body::Force(-29.75),
            },
            Packet {
                seq: u32::MAX,
                tick: u64::MAX,
                body: Body::SafeStop,
            },
            reading(),
        ] {
            let b = p.to_bytes();
            assert_eq!(b.len(), p.body.kind().packet_len());
            assert_eq!(Packet::decode(&b), Ok(p));
        }
        assert_eq!(reading().to_bytes().len(), 92);
        assert_eq!(MAX_LEN, 92);
    }

    #[test]
    fn the_layout_is_the_documented_one() {
        let b = Packet {
            seq: 0x0102_0304,
            tick: 5,
            body: Body::Force(1.0),
        }
        .to_bytes();
        assert_eq!(&b[..4], b"PH\x01\x03");
        assert_eq!(&b[4..8], &[4, 3, 2, 1]);
        assert_eq!(&b[8..16], &[5, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(&b[16..24], &1.0f64.to_le_bytes());
        // The CRC of the zlib/Ethernet polynomial, over everything before it.
        let mut h = crc32fast::Hasher::new();
        h.update(&b[..24]);
        assert_eq!(&b[24..], &h.finalize().to_le_bytes());
    }

    #[test]
    fn bad_datagrams_are_named() {
        let good = reading().to_bytes();
        let err = |b: &[u8]| Packet::decode(b).unwrap_err();
        assert!(matches!(
            err(&good[..91]),
            DecodeError::Truncated { need: 92, .. }
        ));
        assert!(matches!(
            err(&good[..10]),
            DecodeError::Truncated { need: 20, .. }
        ));
        assert!(matches!(err(&good[..1]), DecodeError::Truncated { .. }));
        let mut long = good.clone();
        long.push(0);
        assert_eq!(err(&long), DecodeError::Malformed("longer than its kind"));
        let mut b = good.clone();
        b[0] = b'X';
        assert_eq!(err(&b), DecodeError::Malformed("bad magic"));
        let mut b = good.clone();
        b[2] = 2;
        assert_eq!(err(&b), DecodeError::WrongVersion(2));
        let mut b = good.clone();
        b[3] = 9;
        assert_eq!(err(&b), DecodeError::Malformed("unknown kind"));
        for i in [4, 16, 40, 87] {
            let mut b = good.clone();
            b[i] ^= 0x10;
            assert_eq!(err(&b), DecodeError::BadChecksum, "byte {i} flipped");
        }
    }

    #[test]
    fn duplicates_and_old_packets_are_refused_and_counted() {
        let mut r = Rejected::default();
        let mut s = SeqCheck::default();
        assert!(s.accept(5, &mut r));
        assert!(!s.accept(5, &mut r));
        assert!(!s.accept(3, &mut r));
        assert!(s.accept(9, &mut r));
        assert_eq!((r.duplicate, r.out_of_order, r.total()), (1, 1, 2));
        s.restart(0);
        assert!(s.accept(1, &mut r));
    }
}
