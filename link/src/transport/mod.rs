//! A thin, typed wrapper around iceoryx2 0.10 inter-process publish/subscribe and events.
//!
//! # Model
//!
//! * One [`Link`] per process (it owns the iceoryx2 node). Open it with [`Link::open`].
//! * Data flows over publish/subscribe services: [`Link::publisher`] gives a [`Tx`],
//!   [`Link::subscriber`] gives an [`Rx`]. Service names come from [`ServiceNames`].
//! * Wake-ups (for event-driven loops instead of spinning) flow over event services:
//!   [`Link::notifier`] gives a [`Notifier`], [`Link::listener`] gives a [`Listener`]. The usual
//!   pattern is `tx.send(&m)?; notifier.notify()?;` on one side and
//!   `listener.wait(timeout)?; while let Some(m) = rx.try_recv()? { .. }` on the other.
//!   Spinning is just looping on [`Rx::try_recv`].
//!
//! # Service settings
//!
//! Every service is opened with `open_or_create` and the **same explicit settings on both
//! sides**; iceoryx2 verifies them when a second process opens an existing service:
//!
//! | setting | value |
//! | --- | --- |
//! | `subscriber_max_buffer_size` | [`LinkOptions::depth`] |
//! | `history_size` (and every subscriber's `history_request`) | [`LinkOptions::depth`], or 0 without [`LinkOptions::history`] |
//! | `enable_safe_overflow` | `false` for [`Overflow::Block`], `true` for [`Overflow::Overwrite`] |
//! | publisher backpressure | `RetryUntilDelivered` (Block) / `DiscardData` (Overwrite) |
//! | `max_publishers` / `max_subscribers` / `max_nodes` | [`MAX_PUBLISHERS`] / [`MAX_SUBSCRIBERS`] / [`MAX_NODES`] |
//! | `subscriber_max_borrowed_samples` / publisher `max_loaned_samples` | 1 / 1 (payloads are copied in and out) |
//!
//! The overflow behaviour must match exactly; a side asking for a larger depth than the service
//! was created with is refused. Both fail with [`LinkError::IncompatibleSettings`]. A payload type
//! whose iceoryx2 type name, size or alignment differs fails with
//! [`LinkError::IncompatiblePayload`]. **Use the same [`LinkOptions`] on both ends of a link.**
//!
//! Because of the history, a subscriber that connects late first receives up to `depth` of the
//! most recent samples published before it connected, so a sample sent just before the peer came
//! up is not lost. (iceoryx2 delivers that history on the publisher's next `send`; under
//! [`Overflow::Block`] a history that fills the late subscriber's buffer makes that `send` wait
//! until the subscriber reads.) See [`Rx`] ("Connecting") for the start-up window in which even
//! `Block` can drop samples, and [`Tx::set_block_timeout`] for a subscriber that died with a full
//! buffer (iceoryx2 keeps such a connection open, so `Block` would wait forever).
//!
//! Nodes use iceoryx2's built-in defaults (`Config::default()`) with two settings of the
//! harness's own: the root directory of its files and the name prefix of its shared-memory
//! segments, both from [`IpcRoot`] (this user's alone, checked at every [`Link::open`]). The
//! configuration is built in code, never read from a file: iceoryx2 0.10 reads its config files
//! (`config/iceoryx2.toml`, `~/.config/iceoryx2/iceoryx2.toml`, `/etc/iceoryx2/iceoryx2.toml`)
//! only for a node created without an explicit configuration, and has no environment variable
//! for one, so every process agrees on paths and defaults whatever is installed on the machine.
//!
//! # Threads
//!
//! The ports ([`Tx`], [`Rx`], [`Notifier`], [`Listener`]) use iceoryx2's single-threaded `ipc`
//! service and are therefore neither `Send` nor `Sync`: create them on the thread that uses
//! them. [`Link`] itself is `Send`; several `Link`s in one process are fine.
//!
//! # Signals
//!
//! The node is created with iceoryx2's signal handling disabled, so iceoryx2 never installs
//! `SIGINT`/`SIGTERM` handlers; the binaries handle signals themselves. A signal that interrupts
//! [`Listener::wait`] is reported as "not woken" so the caller can check its own stop flag.

mod error;
mod liveness;
mod middleware;
mod names;
mod node;
mod options;
mod pubsub;
mod rx;
mod tx;
mod wake;

pub use error::LinkError;
pub use liveness::{CleanupReport, Holder, PeerStatus};
pub use middleware::{
    MAX_DEPTH, MAX_LISTENERS, MAX_NODES, MAX_NOTIFIERS, MAX_PREFIX_LEN, MAX_PUBLISHERS,
    MAX_SUBSCRIBERS, Payload, TRANSPORT_VERSION,
};
pub use names::{ServiceNames, fresh_run_id};
pub use node::Link;
pub use options::{LinkOptions, Overflow};
pub use rx::Rx;
pub use tx::Tx;
pub use wake::{Listener, Notifier};
