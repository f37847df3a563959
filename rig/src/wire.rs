//! The wire protocol between the PC (`UdpRig`) and a rig (its microcontroller, or
//! `rig-emulator`), version [`VERSION`]. One UDP datagram is one packet; everything is
//! little-endian.
//!
//! ```text
//! offset size field
//!  0      2   magic "PH" (0x50 0x48)
//!  2      1   version (2)
//!  3      1   kind (see Kind)
//!  4      4   seq: u32, the sender's packet counter (+1 per packet, per session)
//!  8      8   tick: u64, the plant tick the packet is about
//! 16      4   session: u32, the session's token (chosen by the rig at Hello; 0 in a Hello
//!             and in a refusal to a PC outside the session)
//! 20      n   body (by kind, below)
//! 20+n    4   CRC-32/ISO-HDLC (the zlib/Ethernet CRC) of bytes 0..20+n
//! ```
//!
//! | kind | direction | body | length | meaning |
//! | --- | --- | --- | --- | --- |
//! | 1 `Hello` | PC -> rig | `flags: u32` | 28 | open a session: reset the model / clear the safe state; answered by a `Reading` of `tick` carrying the new session's token, or by an `Ack` refusing it ([`Verdict::Busy`] while another PC's session is live); `flags` bit 0 [`LOCKSTEP`]: the PC drives a model tick by tick and may fall silent for long (a rig's own silence watchdog is then off; real hardware refuses such a session) |
//! | 2 `Sample` | PC -> rig | - | 24 | read the sensors for `tick`; answered by a `Reading`, or by an `Ack` refusing it ([`Verdict::OutOfWindow`]) |
//! | 3 `Force` | PC -> rig | `u: f64` [N] | 32 | apply `u` from `tick` until the next `Force`; answered by an `Ack` saying what the rig applies |
//! | 4 `SafeStop` | PC -> rig | - | 24 | zero force and the safe state, latched for the rest of the session |
//! | 5 `Reading` | rig -> PC | see [`ReadingBody`] | 96 | the sensors at `tick`, answering request `ack` |
//! | 6 `Ack` | rig -> PC | see [`AckBody`] | 40 | the rig's verdict on request `ack` and the force it applies from now on |
//! | 7 `Bye` | PC -> rig | - | 24 | end the session: zero force and the safe state; the rig then takes a `Hello` from any PC |
//!
//! `Reading` body: `ack: u32` (the `seq` of the request answered), `valid: u32` (bit i: x\[i\]
//! valid), `faults: u32` (`common::rig::RigFaults` bits), `flags: u32` (bit 0 [`TRUTH`]: the
//! packet carries a model's truth), `x: [f64; 4]` (rad, rad/s, m, m/s), `force: f64` (the force
//! in effect [N], NaN if unknown), `n1: f64`, `n2: f64` (the true disturbances when `TRUTH`,
//! else 0).
//!
//! `Ack` body: `ack: u32` (the `seq` of the request answered), `verdict: u32` ([`Verdict`]),
//! `force: f64` (the force the rig applies from now on [N]; NaN in a refusal to a PC outside
//! the session).
//!
//! Rejection rules (each rejected packet is counted in `common::rig::Rejected` and never
//! applied): shorter than 24 bytes or than its kind requires: `truncated`; bad magic, unknown
//! kind or verdict, or longer than its kind: `malformed`; another version: `wrong_version`; CRC
//! mismatch: `bad_checksum`. On top of decoding, each receiver keeps the highest `seq` it
//! accepted from its peer in the session: the same `seq` again is a `duplicate`, a lower one
//! `out_of_order` (a `Hello` starts a new session and is exempt); a packet without the session's
//! token, or (at the rig) from another address, is `foreign`. What the rig itself refuses by its
//! own rules (a takeover, a tick outside its window, a force of no finite value; a force beyond
//! its limit is clamped) is answered with an `Ack` and counted in `common::rig::Refused`, on
//! both ends. Version 1 had no session token, no `Ack` and no `Bye`.

use common::rig::{Reading, Refused, Rejected, RigFaults};

/// The protocol version in every packet.
pub const VERSION: u8 = 2;
/// The first two bytes of every packet.
pub const MAGIC: [u8; 2] = *b"PH";
/// Header length [bytes].
pub const HEADER: usize = 20;
/// CRC length [bytes].
pub const CRC: usize = 4;
/// [`ReadingBody::flags`]: the reading carries a model's truth (`x` exact, `n1`, `n2` set).
pub const TRUTH: u32 = 1;
/// `Hello` flags: a lockstep session (see the module docs).
pub const LOCKSTEP: u32 = 1;
/// The longest packet [bytes] (a `Reading`).
pub const MAX_LEN: usize = HEADER + READING_BODY + CRC;
const READING_BODY: usize = 72;
const ACK_BODY: usize = 16;

/// The rig's verdict on a request, in an `Ack`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Verdict {
    /// The force is applied as asked.
    Applied = 0,
    /// The force was beyond the rig's own limit: applied clamped to it.
    Clamped = 1,
    /// The force had no finite value (NaN, inf): refused, the force in effect held.
    NonFinite = 2,
    /// The tick is behind the rig's, or further ahead than its window: refused.
    OutOfWindow = 3,
    /// A `Hello` while another PC's session is live: refused.
    Busy = 4,
    /// The rig is in its safe state (after a `SafeStop` or its silence watchdog): zero force,
    /// whatever was asked.
    SafeState = 5,
}

impl Verdict {
    const fn from_u32(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Applied),
            1 => Some(Self::Clamped),
            2 => Some(Self::NonFinite),
            3 => Some(Self::OutOfWindow),
            4 => Some(Self::Busy),
            5 => Some(Self::SafeState),
            _ => None,
        }
    }

    /// Counts this verdict into `r` if it is a refusal (or a clamp).
    pub fn count(self, r: &mut Refused) {
        match self {
            Self::Clamped => r.clamped += 1,
            Self::NonFinite => r.non_finite += 1,
            Self::OutOfWindow => r.out_of_window += 1,
            Self::Busy => r.busy += 1,
            Self::Applied | Self::SafeState => {}
        }
    }

    /// Whether the request was refused (not applied at all).
    pub const fn refused(self) -> bool {
        matches!(self, Self::NonFinite | Self::OutOfWindow | Self::Busy)
    }
}

/// The body of an `Ack`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AckBody {
    /// The `seq` of the request this answers.
    pub ack: u32,
    /// What the rig did with it.
    pub verdict: Verdict,
    /// The force the rig applies from now on [N] (NaN to a PC outside the session).
    pub force: f64,
}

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
    /// rig -> PC: the verdict on a request, and the force applied.
    Ack = 6,
    /// PC -> rig: end the session.
    Bye = 7,
}

impl Kind {
    const fn from_u8(v: u8) -> Option<Self> {
        match v {
            1 => Some(Self::Hello),
            2 => Some(Self::Sample),
            3 => Some(Self::Force),
            4 => Some(Self::SafeStop),
            5 => Some(Self::Reading),
            6 => Some(Self::Ack),
            7 => Some(Self::Bye),
            _ => None,
        }
    }

    /// The body length of this kind [bytes].
    pub const fn body_len(self) -> usize {
        match self {
            Self::Sample | Self::SafeStop | Self::Bye => 0,
            Self::Hello => 4,
            Self::Force => 8,
            Self::Reading => READING_BODY,
            Self::Ack => ACK_BODY,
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
    /// `Ack`.
    Ack(AckBody),
    /// `Bye`.
    Bye,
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
            Self::Ack(_) => Kind::Ack,
            Self::Bye => Kind::Bye,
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
    /// The session's token (0 in a `Hello`, and in a refusal to a PC outside the session).
    pub session: u32,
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
    /// Bad magic, unknown kind or verdict, or longer than its kind.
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
        out.extend_from_slice(&self.session.to_le_bytes());
        match &self.body {
            Body::Sample | Body::SafeStop | Body::Bye => {}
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
            Body::Ack(a) => {
                out.extend_from_slice(&a.ack.to_le_bytes());
                out.extend_from_slice(&(a.verdict as u32).to_le_bytes());
                out.extend_from_slice(&a.force.to_le_bytes());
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
        let session = u32_at(16);
        let body = match kind {
            Kind::Hello => Body::Hello(u32_at(HEADER)),
            Kind::Sample => Body::Sample,
            Kind::SafeStop => Body::SafeStop,
            Kind::Bye => Body::Bye,
            Kind::Ack => Body::Ack(AckBody {
                ack: u32_at(HEADER),
                verdict: Verdict::from_u32(u32_at(HEADER + 4))
                    .ok_or(DecodeError::Malformed("unknown verdict"))?,
                force: f64_at(HEADER + 8),
            }),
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
        Ok(Self {
            seq,
            tick,
            session,
            body,
        })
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

    /// Whether `seq` is newer than every accepted one (what [`accept`](Self::accept) would
    /// take), without counting anything.
    pub fn newer(&self, seq: u32) -> bool {
        self.last.is_none_or(|l| seq > l)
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
            session: 0xdead_beef,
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
        let p = |seq, tick, session, body| Packet {
            seq,
            tick,
            session,
            body,
        };
        for p in [
            p(0, 0, 0, Body::Hello(LOCKSTEP)),
            p(1, 9, 7, Body::Sample),
            p(2, 9, 7, Body::Force(-29.75)),
            p(u32::MAX, u64::MAX, u32::MAX, Body::SafeStop),
            p(3, 10, 7, Body::Bye),
            p(
                4,
                9,
                7,
                Body::Ack(AckBody {
                    ack: 2,
                    verdict: Verdict::Clamped,
                    force: -20.0,
                }),
            ),
            reading(),
        ] {
            let b = p.to_bytes();
            assert_eq!(b.len(), p.body.kind().packet_len());
            assert_eq!(Packet::decode(&b), Ok(p));
        }
        assert_eq!(reading().to_bytes().len(), 96);
        assert_eq!(MAX_LEN, 96);
        assert_eq!(Kind::Ack.packet_len(), 40);
    }

    #[test]
    fn the_layout_is_the_documented_one() {
        let b = Packet {
            seq: 0x0102_0304,
            tick: 5,
            session: 0x0a0b_0c0d,
            body: Body::Force(1.0),
        }
        .to_bytes();
        assert_eq!(&b[..4], b"PH\x02\x03");
        assert_eq!(&b[4..8], &[4, 3, 2, 1]);
        assert_eq!(&b[8..16], &[5, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(&b[16..20], &[0x0d, 0x0c, 0x0b, 0x0a]);
        assert_eq!(&b[20..28], &1.0f64.to_le_bytes());
        // The CRC of the zlib/Ethernet polynomial, over everything before it.
        let mut h = crc32fast::Hasher::new();
        h.update(&b[..28]);
        assert_eq!(&b[28..], &h.finalize().to_le_bytes());
        let ack = Packet {
            seq: 1,
            tick: 5,
            session: 9,
            body: Body::Ack(AckBody {
                ack: 0x0102_0304,
                verdict: Verdict::OutOfWindow,
                force: 2.5,
            }),
        }
        .to_bytes();
        assert_eq!(&ack[20..24], &[4, 3, 2, 1]);
        assert_eq!(&ack[24..28], &[3, 0, 0, 0]);
        assert_eq!(&ack[28..36], &2.5f64.to_le_bytes());
    }

    #[test]
    fn bad_datagrams_are_named() {
        let good = reading().to_bytes();
        let err = |b: &[u8]| Packet::decode(b).unwrap_err();
        assert!(matches!(
            err(&good[..95]),
            DecodeError::Truncated { need: 96, .. }
        ));
        assert!(matches!(
            err(&good[..10]),
            DecodeError::Truncated { need: 24, .. }
        ));
        assert!(matches!(err(&good[..1]), DecodeError::Truncated { .. }));
        let mut long = good.clone();
        long.push(0);
        assert_eq!(err(&long), DecodeError::Malformed("longer than its kind"));
        let mut b = good.clone();
        b[0] = b'X';
        assert_eq!(err(&b), DecodeError::Malformed("bad magic"));
        // A packet of version 1 (no session token) is refused as such.
        let mut b = good.clone();
        b[2] = 1;
        assert_eq!(err(&b), DecodeError::WrongVersion(1));
        let mut b = good.clone();
        b[3] = 9;
        assert_eq!(err(&b), DecodeError::Malformed("unknown kind"));
        for i in [4, 16, 20, 44, 91] {
            let mut b = good.clone();
            b[i] ^= 0x10;
            assert_eq!(err(&b), DecodeError::BadChecksum, "byte {i} flipped");
        }
        // An Ack with a verdict no version defines, with a good CRC.
        let mut ack = Packet {
            seq: 1,
            tick: 5,
            session: 9,
            body: Body::Ack(AckBody {
                ack: 0,
                verdict: Verdict::Applied,
                force: 0.0,
            }),
        }
        .to_bytes();
        ack[24] = 77;
        let n = ack.len() - CRC;
        let c = crc(&ack[..n]);
        ack[n..].copy_from_slice(&c.to_le_bytes());
        assert_eq!(err(&ack), DecodeError::Malformed("unknown verdict"));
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

    #[test]
    fn verdicts_count_their_refusals() {
        let mut r = Refused::default();
        for v in [
            Verdict::Applied,
            Verdict::Clamped,
            Verdict::NonFinite,
            Verdict::OutOfWindow,
            Verdict::Busy,
            Verdict::SafeState,
        ] {
            v.count(&mut r);
        }
        assert_eq!(
            (r.clamped, r.non_finite, r.out_of_window, r.busy),
            (1, 1, 1, 1)
        );
        assert!(Verdict::NonFinite.refused() && !Verdict::Clamped.refused());
    }
}
