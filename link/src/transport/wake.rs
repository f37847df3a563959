//! Wake-ups over event services: [`Notifier`] and [`Listener`], and [`Link::notifier`] and
//! [`Link::listener`], which open them.

use core::fmt;
use std::time::Duration;

use iceoryx2::port::listener::{Listener as IoxListener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier as IoxNotifier;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;

use super::error::LinkError;
use super::middleware::{MAX_LISTENERS, MAX_NODES, MAX_NOTIFIERS, Svc};
use super::node::Link;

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
///
/// [`Rx::try_recv`]: crate::Rx::try_recv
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
