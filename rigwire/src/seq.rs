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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newer_wraps_around_and_duplicates_and_old_are_refused() {
        let mut s = SeqCheck::new();
        assert_eq!(s.last(), None);
        assert!(s.newer(12_345));
        assert_eq!(s.accept(65_534), Ok(()));
        assert_eq!(s.accept(65_535), Ok(()));
        assert_eq!(s.accept(65_535), Err(SeqError::Duplicate));
        assert_eq!(s.accept(65_530), Err(SeqError::OutOfOrder));
        // 65535 -> 0 is newer: (0 - 65535) mod 2^16 = 1.
        assert!(s.newer(0));
        assert_eq!(s.accept(0), Ok(()));
        assert_eq!(s.accept(65_535), Err(SeqError::OutOfOrder));
        // 32767 ahead is newer, 32768 ahead is old (the half the other way round).
        assert!(s.newer(32_767) && !s.newer(32_768));
        assert_eq!(s.accept(32_768), Err(SeqError::OutOfOrder));
        assert_eq!(s.accept(32_767), Ok(()));
        assert_eq!(s.last(), Some(32_767));
        s.restart(9);
        assert_eq!((s.last(), s.accept(9)), (Some(9), Err(SeqError::Duplicate)));
        assert_eq!(s.accept(10), Ok(()));
        assert!(is_newer(1, 0) && !is_newer(0, 0) && !is_newer(0, 1));
    }
}
