//! Framing on the serial line: each packet travels as COBS(packet bytes) then one 0x00, so a
//! receiver finds the next frame at the next 0x00 whatever came before it.

use core::fmt;

use crate::packet::{DecodeError, MAX_FRAME, MAX_PACKET, Packet};

/// Why a frame from the line is not a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The bytes between two delimiters are not a frame: invalid COBS, or more than
    /// [`MAX_FRAME`] bytes before a delimiter (`"oversized"`). The bytes up to the next 0x00
    /// are dropped.
    Framing(&'static str),
    /// The frame decoded (COBS) to bytes that are not a packet.
    Packet(DecodeError),
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Framing(what) => write!(f, "bad frame: {what}"),
            Self::Packet(e) => e.fmt(f),
        }
    }
}

impl core::error::Error for FrameError {}

/// The encoded bytes of a frame, without its delimiter, at most.
const MAX_ENCODED: usize = MAX_FRAME - 1;

/// Byte-at-a-time receiver: resynchronises at every 0x00.
///
/// It holds the encoded bytes of the partial frame (at most [`MAX_FRAME`] - 1 of them) and
/// decodes them at the delimiter: constant memory, and at most one COBS decode and one CRC of
/// [`MAX_PACKET`] bytes per frame.
#[derive(Debug, Clone)]
pub struct Deframer {
    buf: [u8; MAX_ENCODED],
    len: usize,
    /// The partial frame outgrew [`MAX_ENCODED`]: its bytes are dropped up to the delimiter.
    oversized: bool,
}

impl Default for Deframer {
    fn default() -> Self {
        Self::new()
    }
}

impl Deframer {
    /// A receiver waiting for the start of a frame.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_ENCODED],
            len: 0,
            oversized: false,
        }
    }

    /// Takes one byte; at a delimiter returns the frame's verdict. Empty frames (two 0x00 in a
    /// row) return `None`. An oversized frame returns ONE `Framing("oversized")` error (at its
    /// delimiter) and drops its bytes.
    pub fn push(&mut self, byte: u8) -> Option<Result<Packet, FrameError>> {
        if byte != 0 {
            match self.buf.get_mut(self.len) {
                Some(slot) if !self.oversized => {
                    *slot = byte;
                    self.len += 1;
                }
                _ => self.oversized = true,
            }
            return None;
        }
        let (len, oversized) = (self.len, self.oversized);
        self.reset();
        if oversized {
            return Some(Err(FrameError::Framing("oversized")));
        }
        if len == 0 {
            return None;
        }
        let mut packet = [0; MAX_PACKET];
        // `cobs::decode` adds the delimiter itself. A frame of MAX_ENCODED bytes decodes to at
        // most MAX_PACKET, so "target buffer too small" cannot happen; it would be invalid too.
        let Ok(n) = cobs::decode(self.buf.get(..len).unwrap_or_default(), &mut packet) else {
            return Some(Err(FrameError::Framing("invalid COBS")));
        };
        Some(Packet::decode(packet.get(..n).unwrap_or_default()).map_err(FrameError::Packet))
    }

    /// Drops the partial frame (e.g. after a pause on the line): the next byte starts a frame.
    pub fn reset(&mut self) {
        self.len = 0;
        self.oversized = false;
    }

    /// The bytes of the partial frame held: 0 between frames, [`MAX_FRAME`] - 1 (a full
    /// buffer) while an oversized frame's bytes are being dropped. A driver that sees it above
    /// 0 after a pause on the line calls [`reset`](Self::reset).
    pub fn pending(&self) -> usize {
        self.len
    }
}
