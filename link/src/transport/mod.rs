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
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::CallbackProgression;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::msg::Sequenced;

mod error;
mod liveness;
mod middleware;
mod names;
mod node;
mod options;
mod pubsub;
mod tx;

pub use error::LinkError;
use liveness::peer_status;
pub use liveness::{CleanupReport, Holder, PeerStatus};
use middleware::Svc;
pub use middleware::{
    MAX_DEPTH, MAX_LISTENERS, MAX_NODES, MAX_NOTIFIERS, MAX_PREFIX_LEN, MAX_PUBLISHERS,
    MAX_SUBSCRIBERS, Payload, TRANSPORT_VERSION,
};
pub use names::{ServiceNames, fresh_run_id};
pub use node::Link;
pub use options::{LinkOptions, Overflow};
pub use tx::Tx;

impl Link {
    /// Opens (or creates) the publish/subscribe service `service` for `T` and a subscriber on it.
    pub fn subscriber<T: Payload + Sequenced>(
        &self,
        service: &str,
        options: LinkOptions,
    ) -> Result<Rx<T>, LinkError> {
        const OP: &str = "subscribing";
        let factory = self.open_pubsub::<T>(service, options, OP)?;
        let port = factory
            .subscriber_builder()
            .buffer_size(options.depth)
            .history_request(options.history_size())
            .create()
            .map_err(|e| LinkError::Port {
                service: service.to_owned(),
                op: OP,
                reason: e.to_string(),
            })?;
        Ok(Rx {
            port,
            factory,
            service: service.to_owned(),
            gaps: common::metrics::SeqGaps::default(),
        })
    }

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
// Rx
// ---------------------------------------------------------------------------------------------

/// A typed subscriber that tracks sequence gaps. Create with [`Link::subscriber`].
///
/// # Gap accounting
///
/// The sequence numbers of one publisher are expected to be 0, 1, 2, …:
///
/// * [`lost`](Self::lost) counts the missing numbers. Counting starts at 0, so if the first
///   sample seen has `seq == 5`, `lost()` is 5 right away (samples sent before this subscriber
///   connected and not covered by the history count as lost). Each forward jump from
///   [`expected_next`](Self::expected_next) to `seq` adds `seq - expected_next`.
/// * [`out_of_order`](Self::out_of_order) counts samples whose `seq` is below
///   `expected_next` (going backwards, or a duplicate). They are returned to the caller but do not
///   change `expected_next` and are not subtracted from `lost`. A publisher that restarts at 0
///   therefore shows up as out-of-order samples until it passes its old sequence number.
/// * With [`Overflow::Overwrite`], `received() + lost()` equals the number of samples published
///   (up to the last one received), as long as the publisher numbers from 0 without gaps.
///
/// # Connecting
///
/// A subscriber attaches to a publisher that appeared *after* it inside `try_recv` or
/// [`publisher_count`](Self::publisher_count) (a subscriber created after the publisher is
/// attached at once). Until it has attached, iceoryx2 still queues up to `depth` samples for it
/// but drops further ones even under [`Overflow::Block`], rather than blocking on a subscriber
/// that may never come; they show up in [`lost`](Self::lost). So for a lossless start the
/// publishing side should wait for a sign that the subscriber is ready (e.g. the subscriber polls
/// `publisher_count()` until it is non-zero and then announces itself with a
/// [`RunEvent`](crate::RunEvent) of kind `Ready`) — or keep the buffer from filling, as a
/// lockstep protocol that waits for each answer does anyway.
///
/// Samples already delivered to an attached subscriber stay readable after their publisher is
/// dropped (e.g. a final `Stop` event from a process that exits right after sending it); a
/// subscriber that never attached loses them.
pub struct Rx<T: Payload + Sequenced> {
    port: Subscriber<Svc, T, ()>,
    factory: PubSubFactory<Svc, T, ()>,
    service: String,
    /// The gap accounting (`common::metrics::SeqGaps`, the same fold the monitor's analysis
    /// runs on recorded samples).
    gaps: common::metrics::SeqGaps,
}

impl<T: Payload + Sequenced> fmt::Debug for Rx<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Rx")
            .field("service", &self.service)
            .field("gaps", &self.gaps)
            .finish_non_exhaustive()
    }
}

impl<T: Payload + Sequenced> Rx<T> {
    /// The oldest unread sample, copied out of shared memory, or `None` if there is none.
    /// Never blocks.
    pub fn try_recv(&mut self) -> Result<Option<T>, LinkError> {
        let sample = self.port.receive().map_err(|e| LinkError::Receive {
            service: self.service.clone(),
            reason: e.to_string(),
        })?;
        let Some(sample) = sample else {
            return Ok(None);
        };
        let value = *sample.payload();
        drop(sample);
        self.track(value.seq(), value.skipped_total());
        Ok(Some(value))
    }

    /// Calls `f` with the oldest unread sample where it lies in shared memory, without copying
    /// it out (for large payloads such as batches); `false` if there was none. Never blocks.
    pub fn try_recv_with(&mut self, f: impl FnOnce(&T)) -> Result<bool, LinkError> {
        let sample = self.port.receive().map_err(|e| LinkError::Receive {
            service: self.service.clone(),
            reason: e.to_string(),
        })?;
        let Some(sample) = sample else {
            return Ok(false);
        };
        let value = sample.payload();
        let (seq, skipped_total) = (value.seq(), value.skipped_total());
        f(value);
        drop(sample);
        self.track(seq, skipped_total);
        Ok(true)
    }

    /// Drains everything pending and returns the newest sample (`None` if nothing was pending).
    /// Every drained sample is accounted as received.
    pub fn recv_latest(&mut self) -> Result<Option<T>, LinkError> {
        let mut latest = None;
        while let Some(v) = self.try_recv()? {
            latest = Some(v);
        }
        Ok(latest)
    }

    fn track(&mut self, seq: u64, skipped_total: u64) {
        self.gaps.push_declared(seq, skipped_total);
    }

    /// Samples numbers credited as left out on purpose by the sender (a plant stall, counted
    /// by [`Sequenced::skipped_total`]), not lost.
    pub fn skipped(&self) -> u64 {
        self.gaps.skipped
    }

    /// Samples returned by [`try_recv`](Self::try_recv) so far.
    pub fn received(&self) -> u64 {
        self.gaps.received
    }

    /// Total number of missing sequence numbers (see the type docs).
    pub fn lost(&self) -> u64 {
        self.gaps.lost
    }

    /// Samples that arrived with a sequence number below [`expected_next`](Self::expected_next).
    pub fn out_of_order(&self) -> u64 {
        self.gaps.out_of_order
    }

    /// The sequence number expected next; `None` before the first sample.
    pub fn expected_next(&self) -> Option<u64> {
        self.gaps.expected_next()
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Publishers currently registered with the service (cheap; a crashed publisher stays
    /// counted until [`Link::cleanup_dead_nodes`] removes it — use
    /// [`publishers`](Self::publishers) to tell).
    ///
    /// Also connects this subscriber to publishers that appeared since the last call, exactly
    /// like [`try_recv`](Self::try_recv) does (see "Connecting" in the type docs): once this
    /// returns `n`, those `n` publishers deliver losslessly under [`Overflow::Block`]. (A
    /// connection failure is not reported here; the next `try_recv` returns it.)
    pub fn publisher_count(&self) -> usize {
        // Ignoring the result is fine: `receive()` repeats the update and reports its error.
        let _ = self.port.update_connections();
        self.factory.dynamic_config().number_of_publishers()
    }

    /// Liveness of the publishers (lists nodes; meant for polling at human rates, not per cycle).
    pub fn publishers(&self) -> Result<PeerStatus, LinkError> {
        let mut nodes = Vec::new();
        self.factory.dynamic_config().list_publishers(|d| {
            nodes.push(d.node_id);
            CallbackProgression::Continue
        });
        peer_status(&self.factory, &self.service, &nodes)
    }

    /// The process ids of the publishers' nodes, as iceoryx2 recorded them when each node was
    /// created (a node whose id does not say is left out). Lists nodes: call at start-up, then
    /// watch the processes (`runtime::ProcessWatch`), which is cheap enough for every tick.
    pub fn publisher_pids(&self) -> Vec<u32> {
        let _ = self.port.update_connections();
        let mut pids = Vec::new();
        self.factory.dynamic_config().list_publishers(|d| {
            if let Ok(pid) = d.node_id.pid::<Svc>()
                && let Ok(pid) = u32::try_from(pid.value())
                && !pids.contains(&pid)
            {
                pids.push(pid);
            }
            CallbackProgression::Continue
        });
        pids
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gap_tracking() {
        let link = Link::open("gap-unit").unwrap();
        let names = ServiceNames::new(&format!("{}-gap-unit", fresh_run_id())).unwrap();
        let mut rx = link
            .subscriber::<crate::Measurement>(names.measurement(), LinkOptions::overwrite(4))
            .unwrap();
        assert_eq!(rx.expected_next(), None);
        rx.track(5, 0);
        assert_eq!((rx.lost(), rx.expected_next()), (5, Some(6)));
        rx.track(6, 0);
        rx.track(9, 0);
        assert_eq!((rx.lost(), rx.expected_next()), (7, Some(10)));
        rx.track(3, 0);
        assert_eq!((rx.out_of_order(), rx.expected_next()), (1, Some(10)));
        // A stall of 10..=19 declared by 20: credited, not lost.
        rx.track(20, 10);
        assert_eq!((rx.lost(), rx.skipped()), (7, 10));
        rx.track(u64::MAX, 0);
        assert_eq!(rx.expected_next(), Some(u64::MAX));
        assert_eq!(rx.received(), 6);
    }
}
