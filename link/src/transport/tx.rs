//! [`Tx`], the typed publisher, and [`Link::publisher`], which opens one: its block timeout,
//! its stop request and its delivery counts.

use core::fmt;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::{BackpressureAction, BackpressureInfo, SendError};
use iceoryx2::prelude::{BackpressureStrategy, CallbackProgression};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use super::error::LinkError;
use super::liveness::{PeerStatus, peer_status};
use super::middleware::{Payload, Svc};
use super::node::Link;
use super::options::{LinkOptions, Overflow};

/// A typed publisher. Create with [`Link::publisher`].
pub struct Tx<T: Payload> {
    port: Publisher<Svc, T, ()>,
    factory: PubSubFactory<Svc, T, ()>,
    service: String,
    block_timeout: Arc<AtomicU64>,
    /// A stop request that ends a blocked [`Tx::send`] at once ([`Tx::abort_on`]).
    abort: Arc<OnceLock<runtime::Shutdown>>,
    sent: u64,
    unreceived: u64,
    missed_deliveries: u64,
}

impl<T: Payload> fmt::Debug for Tx<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Tx")
            .field("service", &self.service)
            .field("sent", &self.sent)
            .field("unreceived", &self.unreceived)
            .field("missed_deliveries", &self.missed_deliveries)
            .finish_non_exhaustive()
    }
}

impl Link {
    /// Opens (or creates) the publish/subscribe service `service` for `T` and a publisher on it.
    pub fn publisher<T: Payload>(
        &self,
        service: &str,
        options: LinkOptions,
    ) -> Result<Tx<T>, LinkError> {
        const OP: &str = "publishing";
        let factory = self.open_pubsub::<T>(service, options, OP)?;
        let block_timeout = Arc::new(AtomicU64::new(NO_TIMEOUT));
        let abort = Arc::new(OnceLock::<runtime::Shutdown>::new());
        let builder = factory.publisher_builder().max_loaned_samples(1);
        let builder = match options.overflow {
            Overflow::Block => {
                let limit = Arc::clone(&block_timeout);
                let abort = Arc::clone(&abort);
                builder
                    .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                    .set_backpressure_handler(move |info: &BackpressureInfo| {
                        let limit = limit.load(Ordering::Relaxed);
                        let aborted = abort.get().is_some_and(runtime::Shutdown::requested);
                        if aborted
                            || limit != NO_TIMEOUT
                                && info.elapsed_time >= Duration::from_nanos(limit)
                        {
                            BackpressureAction::DiscardDataAndFail
                        } else {
                            // iceoryx2 retries through 10 000 `sched_yield`s before it sleeps:
                            // milliseconds of spinning for a real-time thread, on the core the
                            // reader (the monitor, at normal priority) needs to make room.
                            if info.elapsed_time >= Duration::from_nanos(runtime::SPIN_BOUND_NS)
                                && runtime::realtime_thread()
                            {
                                std::thread::sleep(runtime::RT_NAP);
                            }
                            BackpressureAction::Retry
                        }
                    })
            }
            Overflow::Overwrite => builder.backpressure_strategy(BackpressureStrategy::DiscardData),
        };
        let port = builder.create().map_err(|e| LinkError::Port {
            service: service.to_owned(),
            op: OP,
            reason: e.to_string(),
        })?;
        Ok(Tx {
            port,
            factory,
            service: service.to_owned(),
            block_timeout,
            abort,
            sent: 0,
            unreceived: 0,
            missed_deliveries: 0,
        })
    }
}

impl<T: Payload> Tx<T> {
    /// Copies `value` into a shared-memory sample and delivers it to every subscriber.
    ///
    /// With [`Overflow::Block`] this waits while any subscriber's buffer is full (at most the
    /// [block timeout](Self::set_block_timeout), then [`LinkError::SendTimeout`]); with
    /// [`Overflow::Overwrite`] it never waits. A sample sent while no subscriber is connected
    /// still succeeds (it only lands in the history) and is counted by
    /// [`unreceived`](Self::unreceived).
    pub fn send(&mut self, value: &T) -> Result<(), LinkError> {
        let sample = self.port.loan_uninit().map_err(|e| LinkError::Send {
            service: self.service.clone(),
            reason: format!("loaning a sample: {e}"),
        })?;
        match sample.write_payload(*value).send() {
            Ok(recipients) => {
                self.sent += 1;
                if recipients == 0 {
                    self.unreceived += 1;
                }
                let registered = self.subscriber_count();
                self.missed_deliveries +=
                    u64::try_from(registered.saturating_sub(recipients)).unwrap_or(u64::MAX);
                Ok(())
            }
            Err(SendError::UnableToDeliver)
                if self.abort.get().is_some_and(runtime::Shutdown::requested) =>
            {
                Err(LinkError::Interrupted {
                    service: self.service.clone(),
                })
            }
            Err(SendError::UnableToDeliver) => Err(LinkError::SendTimeout {
                service: self.service.clone(),
                timeout: self.block_timeout().unwrap_or(Duration::MAX),
            }),
            Err(e) => Err(LinkError::Send {
                service: self.service.clone(),
                reason: e.to_string(),
            }),
        }
    }

    /// Bounds how long [`send`](Self::send) waits for a full subscriber under
    /// [`Overflow::Block`]; `None` (the default) waits forever. No effect with
    /// [`Overflow::Overwrite`].
    pub fn set_block_timeout(&mut self, timeout: Option<Duration>) {
        let nanos = timeout.map_or(NO_TIMEOUT, |t| {
            u64::try_from(t.as_nanos()).unwrap_or(NO_TIMEOUT - 1)
        });
        self.block_timeout.store(nanos, Ordering::Relaxed);
    }

    /// Makes a [`send`](Self::send) that waits for a full subscriber under [`Overflow::Block`]
    /// give up as soon as `shutdown` is requested ([`LinkError::Interrupted`]): a process asked
    /// to stop (its monitor died, say) must not wait out the block timeout on a reader that
    /// is gone. Set once; later calls are ignored.
    pub fn abort_on(&mut self, shutdown: &runtime::Shutdown) {
        let _ = self.abort.set(shutdown.clone());
    }

    /// The current block timeout (see [`set_block_timeout`](Self::set_block_timeout)).
    pub fn block_timeout(&self) -> Option<Duration> {
        match self.block_timeout.load(Ordering::Relaxed) {
            NO_TIMEOUT => None,
            nanos => Some(Duration::from_nanos(nanos)),
        }
    }

    /// Successful [`send`](Self::send) calls so far.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    /// Successful sends that reached no subscriber at the time.
    pub fn unreceived(&self) -> u64 {
        self.unreceived
    }

    /// Total over all successful sends of "subscribers registered minus subscribers that got the
    /// sample". Non-zero means samples were dropped for someone: a subscriber that had not yet
    /// attached while its buffer was full (see [`Rx`], "Connecting"), or one whose process
    /// died. Approximate at the instant a subscriber registers or leaves.
    ///
    /// [`Rx`]: crate::Rx
    pub fn missed_deliveries(&self) -> u64 {
        self.missed_deliveries
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Subscribers currently registered with the service (cheap; a crashed subscriber stays
    /// counted until [`Link::cleanup_dead_nodes`] removes it — use
    /// [`subscribers`](Self::subscribers) to tell).
    pub fn subscriber_count(&self) -> usize {
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// Liveness of the subscribers (lists nodes; meant for polling at human rates, not per cycle).
    pub fn subscribers(&self) -> Result<PeerStatus, LinkError> {
        let mut nodes = Vec::new();
        self.factory.dynamic_config().list_subscribers(|d| {
            nodes.push(d.node_id);
            CallbackProgression::Continue
        });
        peer_status(&self.factory, &self.service, &nodes)
    }
}

/// `u64::MAX` nanoseconds in [`Tx::block_timeout`] storage means "no timeout".
const NO_TIMEOUT: u64 = u64::MAX;
