//! [`Rx`], the typed subscriber that counts sequence gaps, and [`Link::subscriber`], which opens
//! one.

use core::fmt;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::CallbackProgression;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use super::error::LinkError;
use super::liveness::{PeerStatus, peer_status};
use super::middleware::{Payload, Svc};
use super::node::Link;
use super::options::LinkOptions;
use crate::msg::Sequenced;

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
///
/// [`Overflow::Overwrite`]: crate::Overflow::Overwrite
/// [`Overflow::Block`]: crate::Overflow::Block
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
    ///
    /// [`Overflow::Block`]: crate::Overflow::Block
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::names::{ServiceNames, fresh_run_id};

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
