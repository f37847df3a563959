//! Payloads of another build: stand-ins for a peer compiled from another version of the
//! payloads, or one that lies about its layout. A harness process never uses them; the tests
//! use them to show that such a peer is refused when it connects
//! ([`LinkError::IncompatiblePayload`](crate::LinkError::IncompatiblePayload)), naming both
//! sides' type, size and alignment.

use crate::msg::Sequenced;
use iceoryx2::prelude::ZeroCopySend;

/// The layout of [`Measurement`](crate::Measurement) under another payload version's name.
#[allow(unsafe_code)] // derive(ZeroCopySend) emits an unsafe impl; sound for this repr(C) POD.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pendulum_hil::Measurement::v99")]
pub struct OtherVersionMeasurement {
    /// As in `Measurement`.
    pub seq: u64,
    /// As in `Measurement`.
    pub t_ns: u64,
    /// As in `Measurement`.
    pub stamp_ns: u64,
    /// As in `Measurement`.
    pub x: [f64; 4],
    /// As in `Measurement`.
    pub valid: u32,
    /// As in `Measurement`.
    pub pad: u32,
    /// As in `Measurement`.
    pub skipped_total: u64,
}

impl Sequenced for OtherVersionMeasurement {
    fn seq(&self) -> u64 {
        self.seq
    }
}

/// Claims to be the current [`Measurement`](crate::Measurement) (its type name) but has
/// another layout: one channel more.
#[allow(unsafe_code)] // derive(ZeroCopySend) emits an unsafe impl; sound for this repr(C) POD.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pendulum_hil::Measurement::v7")]
pub struct ImpostorMeasurement {
    /// As in `Measurement`.
    pub seq: u64,
    /// As in `Measurement`.
    pub t_ns: u64,
    /// As in `Measurement`.
    pub stamp_ns: u64,
    /// One channel more than `Measurement`.
    pub x: [f64; 5],
    /// As in `Measurement`.
    pub valid: u32,
    /// As in `Measurement`.
    pub pad: u32,
    /// As in `Measurement`.
    pub skipped_total: u64,
}

impl Sequenced for ImpostorMeasurement {
    fn seq(&self) -> u64 {
        self.seq
    }
}
