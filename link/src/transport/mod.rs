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

use core::fmt;
use std::time::Duration;

use iceoryx2::port::listener::{Listener as IoxListener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier as IoxNotifier;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;

mod error;
mod liveness;
mod middleware;
mod names;
mod node;
mod options;
mod pubsub;
mod rx;
mod tx;

pub use error::LinkError;
pub use liveness::{CleanupReport, Holder, PeerStatus};
use middleware::Svc;
pub use middleware::{
    MAX_DEPTH, MAX_LISTENERS, MAX_NODES, MAX_NOTIFIERS, MAX_PREFIX_LEN, MAX_PUBLISHERS,
    MAX_SUBSCRIBERS, Payload, TRANSPORT_VERSION,
};
pub use names::{ServiceNames, fresh_run_id};
pub use node::Link;
pub use options::{LinkOptions, Overflow};
pub use rx::Rx;
pub use tx::Tx;

impl Link {
    /// Opens (or creates) the event service `service` and a notifier on it.
    pub fn notifier(&self, service: &str) -> Result<Notifier, LinkError> {
        const OP: &str = "notifying";
        let factory = self.open_event(service, OP)?;
        let port = factory
            .notifier_builder()
            .create()
            .map_err(|e| LinkError::Port {
                service: service.to_owned(),
                op: OP,
                reason: e.to_string(),
            })?;
        Ok(Notifier {
            port,
            factory,
            service: service.to_owned(),
        })
    }

    /// Opens (or creates) the event service `service` and a listener on it.
    pub fn listener(&self, service: &str) -> Result<Listener, LinkError> {
        const OP: &str = "listening";
        let factory = self.open_event(service, OP)?;
        let port = factory
            .listener_builder()
            .create()
            .map_err(|e| LinkError::Port {
                service: service.to_owned(),
                op: OP,
                reason: e.to_string(),
            })?;
        Ok(Listener {
            port,
            factory,
            service: service.to_owned(),
        })
    }

    fn open_event(&self, service: &str, op: &'static str) -> Result<EventFactory<Svc>, LinkError> {
        let name = Self::service_name(service, op)?;
        self.node
            .service_builder(&name)
            .event()
            .max_notifiers(MAX_NOTIFIERS)
            .max_listeners(MAX_LISTENERS)
            .max_nodes(MAX_NODES)
            .event_id_max_value(WAKE_EVENT_ID_MAX)
            .disable_deadline()
            .disable_notifier_created_event()
            .disable_notifier_dropped_event()
            .disable_notifier_dead_event()
            .open_or_create()
            .map_err(|e| {
                let settings = matches!(
                    e,
                    EventOpenOrCreateError::EventOpenError(
                        EventOpenError::DoesNotSupportRequestedAmountOfNotifiers
                            | EventOpenError::DoesNotSupportRequestedAmountOfListeners
                            | EventOpenError::DoesNotSupportRequestedAmountOfNodes
                            | EventOpenError::DoesNotSupportRequestedMaxEventId
                            | EventOpenError::IncompatibleDeadline
                            | EventOpenError::IncompatibleNotifierCreatedEvent
                            | EventOpenError::IncompatibleNotifierDroppedEvent
                            | EventOpenError::IncompatibleNotifierDeadEvent
                    )
                );
                if settings {
                    LinkError::IncompatibleSettings {
                        service: service.to_owned(),
                        op,
                        detail: format!("event service: {e}"),
                    }
                } else {
                    LinkError::Open {
                        service: service.to_owned(),
                        op,
                        reason: e.to_string(),
                    }
                }
            })
    }
}

/// Wake-ups use the notifier's default event id (0); no other ids are needed.
const WAKE_EVENT_ID_MAX: usize = 1;

// ---------------------------------------------------------------------------------------------
// Wake-ups
// ---------------------------------------------------------------------------------------------

/// Sends wake-ups on an event service. Create with [`Link::notifier`].
pub struct Notifier {
    port: IoxNotifier<Svc>,
    factory: EventFactory<Svc>,
    service: String,
}

impl fmt::Debug for Notifier {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Notifier")
            .field("service", &self.service)
            .finish_non_exhaustive()
    }
}

impl Notifier {
    /// Wakes every listener of the service; returns how many were notified. Without a
    /// registered listener (a peer that spins) it does nothing, at the cost of one read of the
    /// service's shared state.
    pub fn notify(&self) -> Result<usize, LinkError> {
        if self.listener_count() == 0 {
            return Ok(0);
        }
        self.port.notify().map_err(|e| LinkError::Notify {
            service: self.service.clone(),
            reason: e.to_string(),
        })
    }

    /// Listeners currently registered with the service.
    pub fn listener_count(&self) -> usize {
        self.factory.dynamic_config().number_of_listeners()
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// Waits for wake-ups on an event service. Create with [`Link::listener`].
///
/// Wake-ups are not counted one by one: a `wait` that returns `true` consumes every wake-up that
/// arrived since the previous one, so after waking always drain the data ([`Rx::try_recv`] until
/// `None`).
pub struct Listener {
    port: IoxListener<Svc>,
    factory: EventFactory<Svc>,
    service: String,
}

impl fmt::Debug for Listener {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Listener")
            .field("service", &self.service)
            .finish_non_exhaustive()
    }
}

impl Listener {
    /// Blocks until a wake-up arrives or `timeout` passes; `true` if woken. A signal interrupting
    /// the wait returns `false` (like a timeout), so the caller can check its stop flag.
    pub fn wait(&self, timeout: Duration) -> Result<bool, LinkError> {
        self.map(self.port.timed_wait(|_| {}, timeout))
    }

    /// Consumes pending wake-ups without blocking; `true` if there were any.
    pub fn try_wait(&self) -> Result<bool, LinkError> {
        self.map(self.port.try_wait(|_| {}))
    }

    /// Consumes all pending wake-ups without blocking; returns how many event activations were
    /// pending (0 if none). Use before a blocking phase to forget stale wake-ups.
    pub fn drain(&self) -> Result<u64, LinkError> {
        let mut total = 0;
        loop {
            match self.port.try_wait(|_| {}) {
                Ok(0) | Err(ListenerWaitError::InterruptSignal) => return Ok(total),
                Ok(n) => total += n,
                Err(e) => return Err(self.wait_error(e)),
            }
        }
    }

    /// Notifiers currently registered with the service.
    pub fn notifier_count(&self) -> usize {
        self.factory.dynamic_config().number_of_notifiers()
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    fn map(&self, result: Result<u64, ListenerWaitError>) -> Result<bool, LinkError> {
        match result {
            Ok(n) => Ok(n > 0),
            Err(ListenerWaitError::InterruptSignal) => Ok(false),
            Err(e) => Err(self.wait_error(e)),
        }
    }

    fn wait_error(&self, e: ListenerWaitError) -> LinkError {
        LinkError::Wait {
            service: self.service.clone(),
            reason: e.to_string(),
        }
    }
}
