//! The packet codec: [`Packet::encode`] and [`Packet::decode`] (the layout is in the crate docs).

use core::fmt;

/// The protocol version in every packet.
pub const VERSION: u8 = 3;
/// Header length \[bytes\]: version, kind, seq, tick, session.
pub const HEADER: usize = 10;
/// CRC length \[bytes\].
pub const CRC: usize = 4;
/// `Hello` flags bit 0: a lockstep session (the PC drives a model tick by tick and may fall
/// silent for long, so the rig's silence watchdog is off).
pub const LOCKSTEP: u8 = 1;
/// The longest packet \[bytes\] (a `Reading`).
pub const MAX_PACKET: usize = HEADER + READING_BODY + CRC;
/// The longest frame on the line \[bytes\]: a `Reading` COBS-encoded, plus its 0x00 delimiter.
pub const MAX_FRAME: usize = cobs::max_encoding_length(MAX_PACKET) + 1;

/// [`ReadingBody::valid`]: every channel's bit (bit i: `counts[i]` valid).
pub const VALID_ALL: u8 = 0b1111;
/// [`ReadingBody::faults`] bit 0: the link to the rig is lost. The PC's own fault: a rig never
/// sends it (a `Reading` with it is malformed).
pub const LINK_LOST: u8 = 1;
/// [`ReadingBody::faults`] bit 1: a sensor failed.
pub const SENSOR: u8 = 1 << 1;
/// [`ReadingBody::faults`] bit 2: the motor amplifier failed or is disabled.
pub const AMPLIFIER: u8 = 1 << 2;
/// [`ReadingBody::faults`] bit 3: the rig's emergency stop is pressed.
pub const EMERGENCY_STOP: u8 = 1 << 3;
/// [`ReadingBody::faults`] bit 4: the rig is in its safe state (after a safe stop, until a new
/// session clears it).
pub const SAFE_STATE: u8 = 1 << 4;
/// Every fault bit a rig may send.
pub const RIG_FAULTS: u8 = SENSOR | AMPLIFIER | EMERGENCY_STOP | SAFE_STATE;

const READING_BODY: usize = 29;
const ACK_BODY: usize = 5;

/// The kind of a packet (byte 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Kind {
    /// PC -> rig: open a session (body: flags, [`LOCKSTEP`]).
    Hello = 1,
    /// PC -> rig: read the sensors for the packet's tick.
    Sample = 2,
    /// PC -> rig: apply an actuator value from the packet's tick on.
    Force = 3,
    /// PC -> rig: zero force and the safe state, latched for the rest of the session.
    SafeStop = 4,
    /// rig -> PC: the sensors, answering a `Hello` or a `Sample`.
    Reading = 5,
    /// rig -> PC: the verdict on a request and the actuator value applied.
    Ack = 6,
    /// PC -> rig: end the session (zero force, safe state).
    Bye = 7,
    /// PC -> rig: a real-time tick's `Force` for the packet's tick and the `Sample` of the next
    /// tick in one (the rig applies the actuator value, then samples and answers with the
    /// `Reading` of tick + 1): a read then costs no request on the line in its own tick.
    Step = 8,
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
            8 => Some(Self::Step),
            _ => None,
        }
    }

    /// The body length of this kind \[bytes\].
    pub const fn body_len(self) -> usize {
        match self {
            Self::Sample | Self::SafeStop | Self::Bye => 0,
            Self::Hello => 1,
            Self::Force | Self::Step => 2,
            Self::Reading => READING_BODY,
            Self::Ack => ACK_BODY,
        }
    }

    /// The whole packet's length \[bytes\]: header, body and CRC.
    pub const fn packet_len(self) -> usize {
        HEADER + self.body_len() + CRC
    }
}

/// The rig's verdict on a request (in an `Ack`, and on the last `Force` in a `Reading`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Verdict {
    /// Applied as asked.
    Applied = 0,
    /// Beyond the rig's actuator range: applied clamped to it.
    Clamped = 1,
    // 2 was NonFinite in version 2; an i16 is always finite, so it is reserved (malformed).
    /// The tick is behind the rig's, or further ahead than its window: refused.
    OutOfWindow = 3,
    /// A session could not be opened: refused. (A serial rig has one peer, so
    /// [`RigSession`](crate::RigSession) never sends it; the value is kept from version 2.)
    Busy = 4,
    /// The rig is in its safe state: actuator 0, whatever was asked.
    SafeState = 5,
}

impl Verdict {
    const fn from_u8(v: u8) -> Option<Self> {
        match v {
            0 => Some(Self::Applied),
            1 => Some(Self::Clamped),
            3 => Some(Self::OutOfWindow),
            4 => Some(Self::Busy),
            5 => Some(Self::SafeState),
            _ => None,
        }
    }

    /// Whether the request was refused (not applied at all): `OutOfWindow` or `Busy`.
    pub const fn refused(self) -> bool {
        matches!(self, Self::OutOfWindow | Self::Busy)
    }
}

/// The body of a `Reading` (29 bytes, in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadingBody {
    /// The `seq` of the request this answers (a `Hello` or a `Sample`).
    pub ack: u16,
    /// The rig's own clock at the sample \[us\], wrapping.
    pub rig_us: u32,
    /// Bit i: `counts[i]` is valid ([`VALID_ALL`]); bits above 3 are malformed.
    pub valid: u8,
    /// The rig's faults ([`RIG_FAULTS`]); bit 0 ([`LINK_LOST`]) and bits above 4 are malformed.
    pub faults: u8,
    /// Angle \[counts\], angle rate \[counts/s\], position \[counts\], position rate \[counts/s\], as
    /// the rig's calibration defines a count.
    pub counts: [i32; 4],
    /// The actuator value in effect at the sample (a PWM duty or current setpoint count).
    pub actuator: i16,
    /// The `seq` of the last `Force` the rig took in this session (0 before any).
    pub force_ack: u16,
    /// The verdict on that `Force` (`Applied` before any).
    pub verdict: Verdict,
}

/// The body of an `Ack` (5 bytes, in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AckBody {
    /// The `seq` of the request this answers.
    pub ack: u16,
    /// What the rig did with it.
    pub verdict: Verdict,
    /// The actuator value the rig applies from now on (0 in a refusal to a PC outside the
    /// session).
    pub actuator: i16,
}

/// What a packet says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// `Hello` with its flags ([`LOCKSTEP`]).
    Hello(u8),
    /// `Sample`.
    Sample,
    /// `Force` of an actuator value (the actuator's own unit).
    Force(i16),
    /// `Step`: `Force` of an actuator value, then the `Sample` of the next tick.
    Step(i16),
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
    /// The kind of this body.
    pub const fn kind(&self) -> Kind {
        match self {
            Self::Hello(_) => Kind::Hello,
            Self::Sample => Kind::Sample,
            Self::Force(_) => Kind::Force,
            Self::Step(_) => Kind::Step,
            Self::SafeStop => Kind::SafeStop,
            Self::Reading(_) => Kind::Reading,
            Self::Ack(_) => Kind::Ack,
            Self::Bye => Kind::Bye,
        }
    }
}

/// One packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet {
    /// The sender's packet counter (+1 per packet, wrapping).
    pub seq: u16,
    /// The plant tick the packet is about.
    pub tick: u32,
    /// The session's token (0 in a `Hello`, and in a refusal to a PC outside the session).
    pub session: u16,
    /// What it says.
    pub body: Body,
}

/// Why bytes are not a packet. The checks run in the order of the variants' docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// Shorter than a header and a CRC, or than its kind requires.
    Truncated {
        /// Bytes received.
        len: usize,
        /// Bytes needed.
        need: usize,
    },
    /// An unknown kind, longer than its kind, an unknown verdict, or a `Reading` with validity
    /// or fault bits the protocol does not define: the text says which.
    Malformed(&'static str),
    /// Another protocol version (the byte received).
    WrongVersion(u8),
    /// The CRC does not match.
    BadChecksum,
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { len, need } => {
                write!(f, "truncated packet: {len} bytes, {need} needed")
            }
            Self::Malformed(what) => write!(f, "malformed packet: {what}"),
            Self::WrongVersion(v) => write!(f, "protocol version {v}, this side speaks {VERSION}"),
            Self::BadChecksum => f.write_str("checksum mismatch"),
        }
    }
}

impl core::error::Error for DecodeError {}

fn crc(bytes: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(bytes);
    h.finalize()
}

/// Writes little-endian fields one after the other into a packet buffer.
struct Writer<'a> {
    out: &'a mut [u8; MAX_PACKET],
    at: usize,
}

impl Writer<'_> {
    fn put(&mut self, bytes: &[u8]) {
        // Every packet fits MAX_PACKET by construction (the kinds' lengths); `get_mut` keeps
        // this free of panics whatever happens.
        if let Some(d) = self.out.get_mut(self.at..self.at + bytes.len()) {
            d.copy_from_slice(bytes);
        }
        self.at += bytes.len();
    }
}

/// Reads little-endian fields at fixed offsets; a read out of range gives zeros (never
/// happens after the length checks).
fn at<const N: usize>(b: &[u8], o: usize) -> [u8; N] {
    b.get(o..o + N)
        .and_then(|s| s.try_into().ok())
        .unwrap_or([0; N])
}

impl Packet {
    /// Encodes the packet into `out`; the packet's length ([`Kind::packet_len`]).
    pub fn encode(&self, out: &mut [u8; MAX_PACKET]) -> usize {
        let mut w = Writer { out, at: 0 };
        w.put(&[VERSION, self.body.kind() as u8]);
        w.put(&self.seq.to_le_bytes());
        w.put(&self.tick.to_le_bytes());
        w.put(&self.session.to_le_bytes());
        match &self.body {
            Body::Sample | Body::SafeStop | Body::Bye => {}
            Body::Hello(flags) => w.put(&[*flags]),
            Body::Force(a) | Body::Step(a) => w.put(&a.to_le_bytes()),
            Body::Reading(r) => {
                w.put(&r.ack.to_le_bytes());
                w.put(&r.rig_us.to_le_bytes());
                w.put(&[r.valid, r.faults]);
                for c in r.counts {
                    w.put(&c.to_le_bytes());
                }
                w.put(&r.actuator.to_le_bytes());
                w.put(&r.force_ack.to_le_bytes());
                w.put(&[r.verdict as u8]);
            }
            Body::Ack(a) => {
                w.put(&a.ack.to_le_bytes());
                w.put(&[a.verdict as u8]);
                w.put(&a.actuator.to_le_bytes());
            }
        }
        let n = w.at;
        let c = crc(w.out.get(..n).unwrap_or_default());
        w.put(&c.to_le_bytes());
        w.at
    }

    /// Encodes the packet as a frame for the line: COBS of its bytes, then one 0x00; the
    /// frame's length (at most [`MAX_FRAME`]).
    pub fn encode_frame(&self, out: &mut [u8; MAX_FRAME]) -> usize {
        let mut packet = [0; MAX_PACKET];
        let n = self.encode(&mut packet);
        // `MAX_FRAME - 1` is COBS's longest encoding of `MAX_PACKET` bytes, so this never
        // fails; were it to, an empty frame (a lone delimiter) is what the peer ignores.
        let (body, _) = out.split_at_mut(MAX_FRAME - 1);
        let m = cobs::try_encode(packet.get(..n).unwrap_or_default(), body).unwrap_or(0);
        if let Some(d) = out.get_mut(m) {
            *d = 0;
        }
        m + 1
    }

    /// Decodes one packet's bytes. The checks, in order: shorter than a header and a CRC
    /// (`Truncated`), the version (`WrongVersion`), the kind (`Malformed`), the kind's length
    /// (`Truncated` or `Malformed`), the CRC (`BadChecksum`), then the body's values (an
    /// unknown verdict, a `Reading`'s undefined validity or fault bits: `Malformed`).
    pub fn decode(b: &[u8]) -> Result<Self, DecodeError> {
        let min = HEADER + CRC;
        if b.len() < min {
            return Err(DecodeError::Truncated {
                len: b.len(),
                need: min,
            });
        }
        let [version, kind] = at::<2>(b, 0);
        if version != VERSION {
            return Err(DecodeError::WrongVersion(version));
        }
        let kind = Kind::from_u8(kind).ok_or(DecodeError::Malformed("unknown kind"))?;
        let need = kind.packet_len();
        if b.len() < need {
            return Err(DecodeError::Truncated { len: b.len(), need });
        }
        if b.len() > need {
            return Err(DecodeError::Malformed("longer than its kind"));
        }
        let (data, tail) = b.split_at(need - CRC);
        if crc(data) != u32::from_le_bytes(at(tail, 0)) {
            return Err(DecodeError::BadChecksum);
        }
        let u8_at = |o: usize| at::<1>(data, o)[0];
        let u16_at = |o: usize| u16::from_le_bytes(at(data, o));
        let i16_at = |o: usize| i16::from_le_bytes(at(data, o));
        let verdict_at =
            |o: usize| Verdict::from_u8(u8_at(o)).ok_or(DecodeError::Malformed("unknown verdict"));
        let o = HEADER;
        let body = match kind {
            Kind::Hello => Body::Hello(u8_at(o)),
            Kind::Sample => Body::Sample,
            Kind::Force => Body::Force(i16_at(o)),
            Kind::Step => Body::Step(i16_at(o)),
            Kind::SafeStop => Body::SafeStop,
            Kind::Bye => Body::Bye,
            Kind::Ack => Body::Ack(AckBody {
                ack: u16_at(o),
                verdict: verdict_at(o + 2)?,
                actuator: i16_at(o + 3),
            }),
            Kind::Reading => {
                let verdict = verdict_at(o + 28)?;
                let (valid, faults) = (u8_at(o + 6), u8_at(o + 7));
                if valid & !VALID_ALL != 0 {
                    return Err(DecodeError::Malformed("valid has bits above 3"));
                }
                if faults & LINK_LOST != 0 {
                    return Err(DecodeError::Malformed(
                        "faults has bit 0 (LINK_LOST, the PC's own)",
                    ));
                }
                if faults & !(RIG_FAULTS | LINK_LOST) != 0 {
                    return Err(DecodeError::Malformed("faults has bits above 4"));
                }
                let count = |i: usize| i32::from_le_bytes(at(data, o + 8 + 4 * i));
                Body::Reading(ReadingBody {
                    ack: u16_at(o),
                    rig_us: u32::from_le_bytes(at(data, o + 2)),
                    valid,
                    faults,
                    counts: [count(0), count(1), count(2), count(3)],
                    actuator: i16_at(o + 24),
                    force_ack: u16_at(o + 26),
                    verdict,
                })
            }
        };
        Ok(Self {
            seq: u16_at(2),
            tick: u32::from_le_bytes(at(data, 4)),
            session: u16_at(8),
            body,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading() -> Packet {
        Packet {
            seq: 7,
            tick: 1234,
            session: 0xbeef,
            body: Body::Reading(ReadingBody {
                ack: 41,
                rig_us: 0xdead_beef,
                valid: 0b1011,
                faults: SENSOR | SAFE_STATE,
                counts: [i32::MIN, -2, 3, i32::MAX],
                actuator: -1500,
                force_ack: 40,
                verdict: Verdict::Clamped,
            }),
        }
    }

    fn bytes(p: &Packet) -> ([u8; MAX_PACKET], usize) {
        let mut b = [0; MAX_PACKET];
        let n = p.encode(&mut b);
        (b, n)
    }

    /// Sets the CRC of `b[..n]` right (a packet with a bad value but a good CRC).
    fn fix_crc(b: &mut [u8], n: usize) {
        let c = crc(&b[..n - CRC]);
        b[n - CRC..n].copy_from_slice(&c.to_le_bytes());
    }

    #[test]
    fn every_kind_round_trips_at_its_documented_length() {
        let p = |seq, tick, session, body| Packet {
            seq,
            tick,
            session,
            body,
        };
        let ack = AckBody {
            ack: 2,
            verdict: Verdict::OutOfWindow,
            actuator: i16::MIN,
        };
        for (p, len) in [
            (p(0, 0, 0, Body::Hello(LOCKSTEP)), 15),
            (p(1, 9, 7, Body::Sample), 14),
            (p(2, 9, 7, Body::Force(-29_750)), 16),
            (p(2, 9, 7, Body::Step(29_750)), 16),
            (p(u16::MAX, u32::MAX, u16::MAX, Body::SafeStop), 14),
            (p(4, 9, 7, Body::Ack(ack)), 19),
            (reading(), 43),
            (p(3, 10, 7, Body::Bye), 14),
        ] {
            let (b, n) = bytes(&p);
            assert_eq!((n, p.body.kind().packet_len()), (len, len), "{p:?}");
            assert_eq!(Packet::decode(&b[..n]), Ok(p));
            // On the line: one COBS code byte (a packet under 254 bytes) and the delimiter.
            assert_eq!(p.encode_frame(&mut [0; MAX_FRAME]), len + 2, "{p:?}");
        }
        assert_eq!(MAX_PACKET, 43);
        // COBS adds one byte per 254 (here 1) to the longest packet, then the 0x00.
        assert_eq!(MAX_FRAME, 45);
    }

    #[test]
    fn the_layout_is_the_documented_one() {
        let (b, n) = bytes(&Packet {
            seq: 0x0102,
            tick: 0x0304_0506,
            session: 0x0a0b,
            body: Body::Force(-2),
        });
        assert_eq!(n, 16);
        assert_eq!(&b[..2], &[3, 3]); // version 3, kind 3 (Force)
        assert_eq!(&b[2..4], &[0x02, 0x01]);
        assert_eq!(&b[4..8], &[0x06, 0x05, 0x04, 0x03]);
        assert_eq!(&b[8..10], &[0x0b, 0x0a]);
        assert_eq!(&b[10..12], &[0xfe, 0xff]); // -2 as an i16
        // The CRC of the zlib/Ethernet polynomial, over everything before it: the standard
        // check value of CRC-32/ISO-HDLC, "123456789" -> 0xCBF43926, pins the algorithm.
        assert_eq!(crc(b"123456789"), 0xcbf4_3926);
        assert_eq!(&b[12..16], &crc(&b[..12]).to_le_bytes());

        let (b, n) = bytes(&reading());
        assert_eq!(n, 43);
        assert_eq!(b[1], 5);
        assert_eq!(&b[10..12], &41u16.to_le_bytes()); // ack
        assert_eq!(&b[12..16], &0xdead_beefu32.to_le_bytes()); // rig_us
        assert_eq!((b[16], b[17]), (0b1011, SENSOR | SAFE_STATE)); // valid, faults
        assert_eq!(&b[18..22], &i32::MIN.to_le_bytes()); // counts[0]
        assert_eq!(&b[22..26], &(-2i32).to_le_bytes());
        assert_eq!(&b[26..30], &3i32.to_le_bytes());
        assert_eq!(&b[30..34], &i32::MAX.to_le_bytes()); // counts[3]
        assert_eq!(&b[34..36], &(-1500i16).to_le_bytes()); // actuator
        assert_eq!(&b[36..38], &40u16.to_le_bytes()); // force_ack
        assert_eq!(b[38], 1); // verdict Clamped
        assert_eq!(&b[39..43], &crc(&b[..39]).to_le_bytes());

        let (b, n) = bytes(&Packet {
            seq: 1,
            tick: 5,
            session: 9,
            body: Body::Ack(AckBody {
                ack: 0x0102,
                verdict: Verdict::SafeState,
                actuator: 0x0304,
            }),
        });
        assert_eq!((n, b[1]), (19, 6));
        assert_eq!(&b[10..15], &[0x02, 0x01, 5, 0x04, 0x03]);
        let (b, _) = bytes(&Packet {
            seq: 0,
            tick: 0,
            session: 0,
            body: Body::Hello(LOCKSTEP),
        });
        assert_eq!((b[1], b[10]), (1, 1));
    }

    #[test]
    fn bad_packets_are_named() {
        let (good, n) = bytes(&reading());
        let good = &good[..n];
        let err = |b: &[u8]| Packet::decode(b).unwrap_err();
        assert_eq!(err(&[]), DecodeError::Truncated { len: 0, need: 14 });
        assert_eq!(
            err(&good[..13]),
            DecodeError::Truncated { len: 13, need: 14 }
        );
        assert_eq!(
            err(&good[..42]),
            DecodeError::Truncated { len: 42, need: 43 }
        );
        let mut long = [0; MAX_PACKET + 1];
        long[..n].copy_from_slice(good);
        assert_eq!(err(&long), DecodeError::Malformed("longer than its kind"));
        // A packet of version 2 (the UDP protocol starts "PH": 0x50) is refused as such.
        let mut b = [0; MAX_PACKET];
        b.copy_from_slice(good);
        b[0] = 2;
        assert_eq!(err(&b), DecodeError::WrongVersion(2));
        b[0] = b'P';
        assert_eq!(err(&b), DecodeError::WrongVersion(b'P'));
        b.copy_from_slice(good);
        for kind in [0, 9, 255] {
            b[1] = kind;
            assert_eq!(err(&b), DecodeError::Malformed("unknown kind"));
        }
        for i in [2, 4, 8, 10, 20, 38, 42] {
            b.copy_from_slice(good);
            b[i] ^= 0x10;
            assert_eq!(err(&b), DecodeError::BadChecksum, "byte {i} flipped");
        }
        // Values no version defines, under a good CRC.
        let bad = |at: usize, v: u8| {
            let mut b = [0; MAX_PACKET];
            b.copy_from_slice(good);
            b[at] = v;
            fix_crc(&mut b, n);
            err(&b)
        };
        // 2 was NonFinite in version 2: reserved.
        for v in [2, 6, 255] {
            assert_eq!(bad(38, v), DecodeError::Malformed("unknown verdict"));
        }
        assert_eq!(
            bad(16, 0b1_0000),
            DecodeError::Malformed("valid has bits above 3")
        );
        assert_eq!(
            bad(17, LINK_LOST),
            DecodeError::Malformed("faults has bit 0 (LINK_LOST, the PC's own)")
        );
        assert_eq!(
            bad(17, 1 << 5),
            DecodeError::Malformed("faults has bits above 4")
        );
        assert_eq!(
            Packet::decode(&{
                let mut b = [0; MAX_PACKET];
                b.copy_from_slice(good);
                b[16] = VALID_ALL;
                b[17] = RIG_FAULTS;
                fix_crc(&mut b, n);
                b
            })
            .map(|p| p.seq),
            Ok(7)
        );
        let (mut ack, m) = bytes(&Packet {
            seq: 1,
            tick: 5,
            session: 9,
            body: Body::Ack(AckBody {
                ack: 0,
                verdict: Verdict::Applied,
                actuator: 0,
            }),
        });
        ack[12] = 2;
        fix_crc(&mut ack, m);
        assert_eq!(err(&ack[..m]), DecodeError::Malformed("unknown verdict"));
    }

    #[test]
    fn a_frame_is_cobs_of_the_packet_then_one_delimiter() {
        let p = reading();
        let (b, n) = bytes(&p);
        let mut f = [0; MAX_FRAME];
        let m = p.encode_frame(&mut f);
        assert_eq!(f[m - 1], 0);
        assert!(f[..m - 1].iter().all(|&x| x != 0));
        let mut d = [0; MAX_PACKET];
        assert_eq!(cobs::decode(&f[..m - 1], &mut d), Ok(n));
        assert_eq!(&d[..n], &b[..n]);
    }

    #[test]
    fn errors_say_what_is_wrong() {
        use core::fmt::Write;
        struct Buf([u8; 64], usize);
        impl Write for Buf {
            fn write_str(&mut self, s: &str) -> core::fmt::Result {
                let end = self.1 + s.len();
                self.0
                    .get_mut(self.1..end)
                    .ok_or(core::fmt::Error)?
                    .copy_from_slice(s.as_bytes());
                self.1 = end;
                Ok(())
            }
        }
        let mut b = Buf([0; 64], 0);
        write!(b, "{}", DecodeError::Truncated { len: 3, need: 14 }).unwrap();
        assert_eq!(&b.0[..b.1], b"truncated packet: 3 bytes, 14 needed");
    }
}
