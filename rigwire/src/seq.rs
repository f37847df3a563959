//! The receivers' sequence check on the 16-bit `seq`, which wraps within a session.

use core::fmt;

/// Whether `seq` is newer than `last` in serial-number arithmetic on u16 (RFC 1982):
/// `(seq - last) mod 2^16` in `1..=32767`.
pub const fn is_newer(seq: u16, last: u16) -> bool {
    let d = seq.wrapping_sub(last);
    d != 0 && d < 0x8000
}

/// The receiver's sequence check: serial-number arithmetic on u16 (RFC 1982): `seq` is newer
/// than `last` if `(seq - last) mod 2^16` is in `1..=32767`. So 0 is newer than 65535, and a
/// packet 32768 or more behind is old.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqCheck {
    last: Option<u16>,
}

/// Why a `seq` was not accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqError {
    /// The last accepted `seq` again.
    Duplicate,
    /// Older than the last accepted one.
    OutOfOrder,
}

impl fmt::Display for SeqError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Duplicate => "duplicate packet",
            Self::OutOfOrder => "packet out of order",
        })
    }
}

impl core::error::Error for SeqError {}

impl SeqCheck {
    /// A check that has accepted nothing yet (it takes any `seq` first).
    pub const fn new() -> Self {
        Self { last: None }
    }

    /// Accepts `seq` if it is newer than the last accepted one (or the first).
    pub fn accept(&mut self, seq: u16) -> Result<(), SeqError> {
        match self.last {
            Some(l) if seq == l => Err(SeqError::Duplicate),
            Some(l) if !is_newer(seq, l) => Err(SeqError::OutOfOrder),
            _ => {
                self.last = Some(seq);
                Ok(())
            }
        }
    }

    /// Whether [`accept`](Self::accept) would take `seq`, without taking it.
    pub fn newer(&self, seq: u16) -> bool {
        self.last.is_none_or(|l| is_newer(seq, l))
    }

    /// Starts over at `seq` (a new session's `Hello`): `seq` counts as accepted.
    pub fn restart(&mut self, seq: u16) {
        self.last = Some(seq);
    }

    /// The last accepted `seq`, if any.
    pub fn last(&self) -> Option<u16> {
        self.last
    }
}
