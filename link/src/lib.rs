//! `pendulum-link` (lib name `link`): the inter-process transport of pendulum-hil.
//!
//! `plant-proc`, `controller-proc` and `monitor` are separate processes that exchange samples at
//! 1 kHz over iceoryx2 zero-copy shared memory. This crate holds
//!
//! * [`msg`]: the `#[repr(C)]` payloads ([`Measurement`], [`PlantTruth`], [`ForceCommand`],
//!   [`Telemetry`], [`RunEvent`], [`ParamChange`]), versioned by [`PAYLOAD_VERSION`] so that a peer built with
//!   another layout is refused ([`LinkError::IncompatiblePayload`]);
//! * the transport (module `transport`, re-exported here): [`Link`] (one per process),
//!   typed [`Tx`]/[`Rx`] with sequence-gap accounting, [`Notifier`]/[`Listener`] wake-ups,
//!   [`ServiceNames`] and the peer-liveness queries;
//! * [`root`]: where iceoryx2 keeps this user's files ([`IpcRoot`]), checked to be this user's
//!   alone;
//! * [`protocol`]: what the three processes agree on, defined once: the [`Clock`] and [`Wait`]
//!   modes, the link options and overflow rule per clock, the [`Sender`] of an event, each
//!   process's ports, and the counters and stats files they leave behind.
//!
//! **This is the only code in the workspace that may name iceoryx2.** Everything else uses the
//! types here, so the middleware (and its version) can change in one place. The public API does
//! not expose iceoryx2 types, except that [`Payload`] is implemented for types deriving
//! iceoryx2's `ZeroCopySend`, which only [`msg`] and [`foreign`] (stand-ins for a peer built from
//! another payload version, for the tests of its refusal) do.
//!
//! ```no_run
//! use link::{Link, LinkOptions, Measurement, ServiceNames, fresh_run_id};
//! # fn main() -> Result<(), link::LinkError> {
//! let names = ServiceNames::new(&fresh_run_id())?;
//! let link = Link::open("plant")?;
//! let mut tx = link.publisher::<Measurement>(names.measurement(), LinkOptions::block(4))?;
//! let wake = link.notifier(names.measurement_ready())?;
//! tx.send(&Measurement { seq: 0, ..Measurement::default() })?;
//! wake.notify()?;
//! # Ok(())
//! # }
//! ```

pub mod child;
pub mod convert;
pub mod foreign;
pub mod msg;
pub mod protocol;
pub mod root;
mod transport;

pub use convert::{EVENT_DEPTH, EVENT_OPTIONS, MONITOR_DEPTH, PEER_DEPTH, TruthTiming};
pub use msg::{
    Batch, CommandBatch, ForceCommand, Measurement, MeasurementBatch, NO_COMMAND, PARAM_NAME_LEN,
    PAYLOAD_VERSION, ParamChange, PlantTruth, RUN_EVENT_TEXT_LEN, RunEvent, RunEventKind,
    Sequenced, TAP_BATCH, Telemetry, TelemetryBatch, TruthBatch,
};
pub use protocol::{Clock, Sender, Wait};
pub use root::{IpcRoot, ROOT_ENV, RootError};
pub use transport::{
    CleanupReport, Holder, Link, LinkError, LinkOptions, Listener, MAX_DEPTH, MAX_LISTENERS,
    MAX_NODES, MAX_NOTIFIERS, MAX_PREFIX_LEN, MAX_PUBLISHERS, MAX_SUBSCRIBERS, Notifier, Overflow,
    Payload, PeerStatus, Rx, ServiceNames, TRANSPORT_VERSION, Tx, fresh_run_id,
};
