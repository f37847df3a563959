//! What the two ends count: every packet rejected, by reason, and every request the rig
//! refused (or clamped), by reason. Counts, never times; they saturate instead of wrapping.

use crate::frame::FrameError;
use crate::packet::{DecodeError, Verdict};
use crate::pc::PcReject;
use crate::seq::SeqError;

/// Adds one, saturating (a counter never panics and never wraps to a small number).
pub(crate) fn bump(n: &mut u64) {
    *n = n.saturating_add(1);
}

/// Packets (or frames) rejected before their meaning was looked at, by reason: counted, never
/// applied, never answered.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rejections {
    /// Frames that were not COBS, or oversized.
    pub framing: u64,
    /// Shorter than a header and a CRC, or than their kind.
    pub truncated: u64,
    /// Unknown kind or verdict, longer than their kind, undefined bits.
    pub malformed: u64,
    /// Another protocol version.
    pub wrong_version: u64,
    /// CRC mismatch.
    pub bad_checksum: u64,
    /// The last accepted `seq` again.
    pub duplicate: u64,
    /// A `seq` older than the last accepted one (at the PC: also an answer to an earlier
    /// request).
    pub out_of_order: u64,
    /// Without the session's token (or with no session).
    pub foreign: u64,
    /// Well formed but nobody asked for it (a kind the receiver does not take, an answer to a
    /// request never sent).
    pub unexpected: u64,
}

impl Rejections {
    /// Counts a frame that is not a packet.
    pub fn count_frame_error(&mut self, e: FrameError) {
        match e {
            FrameError::Framing(_) => bump(&mut self.framing),
            FrameError::Packet(d) => self.count_decode_error(d),
        }
    }

    /// Counts bytes that are not a packet.
    pub fn count_decode_error(&mut self, e: DecodeError) {
        bump(match e {
            DecodeError::Truncated { .. } => &mut self.truncated,
            DecodeError::Malformed(_) => &mut self.malformed,
            DecodeError::WrongVersion(_) => &mut self.wrong_version,
            DecodeError::BadChecksum => &mut self.bad_checksum,
        });
    }

    /// Counts a `seq` refused by a [`SeqCheck`](crate::SeqCheck).
    pub fn count_seq_error(&mut self, e: SeqError) {
        bump(match e {
            SeqError::Duplicate => &mut self.duplicate,
            SeqError::OutOfOrder => &mut self.out_of_order,
        });
    }

    /// Counts a packet the PC's [`PcSession::check`](crate::PcSession::check) refused.
    pub fn count_pc_reject(&mut self, r: PcReject) {
        bump(match r {
            PcReject::Foreign => &mut self.foreign,
            PcReject::Duplicate => &mut self.duplicate,
            PcReject::OutOfOrder => &mut self.out_of_order,
            PcReject::Unexpected => &mut self.unexpected,
        });
    }

    /// All rejections.
    pub fn total(&self) -> u64 {
        [
            self.framing,
            self.truncated,
            self.malformed,
            self.wrong_version,
            self.bad_checksum,
            self.duplicate,
            self.out_of_order,
            self.foreign,
            self.unexpected,
        ]
        .iter()
        .fold(0, |a, b| a.saturating_add(*b))
    }
}

/// Requests the rig refused (or clamped) by its own rules, by reason; both ends count them
/// (the rig as it answers, the PC as it reads the answers).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Refusals {
    /// A `Sample`, `Force` or `Hello` for a tick outside the rig's window.
    pub out_of_window: u64,
    /// A session refused (the UDP rig's answer to a second PC; a serial
    /// [`RigSession`](crate::RigSession) never sends it, so its count stays 0).
    pub busy: u64,
    /// A `Force` beyond the rig's actuator range, applied clamped.
    pub clamped: u64,
}

impl Refusals {
    /// Counts `v` if it is a refusal or a clamp (`Applied` and `SafeState` are neither).
    pub fn count(&mut self, v: Verdict) {
        match v {
            Verdict::OutOfWindow => bump(&mut self.out_of_window),
            Verdict::Busy => bump(&mut self.busy),
            Verdict::Clamped => bump(&mut self.clamped),
            Verdict::Applied | Verdict::SafeState => {}
        }
    }
}

/// What a [`RigSession`](crate::RigSession) counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RigCounters {
    /// Sessions opened (`Hello`s that opened one, takeovers included).
    pub sessions: u64,
    /// Sessions opened over a live one: the PC restarted (see [`RigSession`](crate::RigSession)).
    pub takeovers: u64,
    /// `Hello`s repeated within their session (the answer was lost), answered again.
    pub hello_repeats: u64,
    /// `Sample`s taken (the firmware samples and answers them).
    pub samples: u64,
    /// `Force`s taken (applied, clamped, or answered `SafeState`).
    pub forces: u64,
    /// `SafeStop`s taken.
    pub safe_stops: u64,
    /// Sessions ended by their PC's `Bye`.
    pub byes: u64,
    /// Real-time sessions ended by silence (the watchdog).
    pub idle_stops: u64,
    /// Packets rejected, by reason.
    pub rejected: Rejections,
    /// Requests refused or clamped by the rig's rules, by reason.
    pub refused: Refusals,
}
