//! The PC's side of a session: [`PcSession`], the numbering and the checks a driver needs
//! (those of the UDP driver's `UdpRig::check`), without its I/O, clock or retry policy.

use core::fmt;

use crate::packet::{AckBody, Body, Packet, ReadingBody};
use crate::seq::{SeqCheck, SeqError, is_newer};

/// An answer the driver was waiting for, from [`PcSession::check`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answer {
    /// A `Reading` (its tick, `Packet::tick`, is for the caller to check).
    Reading(ReadingBody),
    /// An `Ack`: the rig's verdict on a request (a `Force`'s, or the refusal of a `Sample`,
    /// or of a `Hello`, then with no token).
    Ack(AckBody),
}

/// Why a packet from the rig is not an answer to the PC's requests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcReject {
    /// Not the session's token (or a token-less packet that is not a refusal of the `Hello`).
    Foreign,
    /// The rig's last accepted `seq` again.
    Duplicate,
    /// Older than the rig's last accepted `seq`, or an answer to a request before `first` (a
    /// late answer).
    OutOfOrder,
    /// A kind the PC does not take, or an answer to a request never sent.
    Unexpected,
}

impl fmt::Display for PcReject {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Foreign => "foreign packet (not this session's)",
            Self::Duplicate => "duplicate packet",
            Self::OutOfOrder => "packet out of order (or a late answer)",
            Self::Unexpected => "unexpected packet (no request it answers)",
        })
    }
}

impl core::error::Error for PcReject {}

impl From<SeqError> for PcReject {
    fn from(e: SeqError) -> Self {
        match e {
            SeqError::Duplicate => Self::Duplicate,
            SeqError::OutOfOrder => Self::OutOfOrder,
        }
    }
}

/// The PC's side of a session: its own `seq` counter, the session's token and the check of the
/// rig's `seq`.
///
/// A driver opens a session with `request(0, Body::Hello(flags))` and sends that packet until
/// it is answered, **re-sending the same packet** (the same `seq`: the rig answers a repeated
/// `Hello` within its session, but takes a `Hello` with another `seq` as a new PC, opening a
/// new session); the first `Reading` answering it sets the token ([`token`](Self::token)). An
/// unanswered `Sample` or `Force` is re-sent as a new request (a new `seq`: the rig drops a
/// repeated one as a duplicate), any of whose answers will do: pass the first one's `seq` as
/// `first` to [`check`](Self::check). A driver should hold the serial port exclusively
/// (`TIOCEXCL` or a lock file): the line cannot tell two PCs apart.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PcSession {
    seq: u16,
    session: u16,
    peer: SeqCheck,
}

impl PcSession {
    /// No session yet; the first request gets `seq` 1.
    pub const fn new() -> Self {
        Self {
            seq: 0,
            session: 0,
            peer: SeqCheck::new(),
        }
    }

    /// The next request: the next `seq`, the session's token. A `Hello` starts a session over:
    /// it carries no token, and the token and the rig's `seq`s are forgotten until a `Reading`
    /// answers it.
    pub fn request(&mut self, tick: u32, body: Body) -> Packet {
        self.seq = self.seq.wrapping_add(1);
        if let Body::Hello(_) = body {
            self.session = 0;
            self.peer = SeqCheck::new();
        }
        Packet {
            seq: self.seq,
            tick,
            session: self.session,
            body,
        }
    }

    /// The session's token (0 until a `Reading` answered the `Hello`).
    pub fn token(&self) -> u16 {
        self.session
    }

    /// The `seq` of the last request.
    pub fn seq(&self) -> u16 {
        self.seq
    }

    /// Checks a packet from the rig: is it an answer to a request sent with a `seq` in
    /// `first..=`[`seq`](Self::seq) (wrap-aware)? In order: the token (a token-less packet is
    /// only taken as the rig's refusal of the `Hello` being sent), the kind (a `Reading`, or an
    /// `Ack` within a session), the rig's `seq` (duplicate, out of order), then what it
    /// answers (before `first`: out of order; after the last request: unexpected). The first
    /// `Reading` answering a `Hello` sets the session's token. Whether a `Reading` is of the
    /// wanted tick, or an `Ack` of the wanted kind of request, is for the caller to check.
    pub fn check(&mut self, p: &Packet, first: u16) -> Result<Answer, PcReject> {
        let last = self.seq;
        let answers = |ack: u16| ack.wrapping_sub(first) <= last.wrapping_sub(first);
        if p.session == 0 {
            return match p.body {
                Body::Ack(a) if self.session == 0 && a.verdict.refused() && answers(a.ack) => {
                    Ok(Answer::Ack(a))
                }
                _ => Err(PcReject::Foreign),
            };
        }
        // Until a `Reading` answered the `Hello`, any token is the new session's.
        if self.session != 0 && p.session != self.session {
            return Err(PcReject::Foreign);
        }
        let (ack, answer) = match p.body {
            Body::Reading(r) => (r.ack, Answer::Reading(r)),
            Body::Ack(a) if self.session != 0 => (a.ack, Answer::Ack(a)),
            _ => return Err(PcReject::Unexpected),
        };
        self.peer.accept(p.seq)?;
        if !answers(ack) {
            return Err(if is_newer(first, ack) {
                PcReject::OutOfOrder
            } else {
                PcReject::Unexpected
            });
        }
        if self.session == 0 {
            self.session = p.session;
        }
        Ok(answer)
    }
}
