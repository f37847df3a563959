//! One data link as each process holds it, with its lockstep tap where there is one: the
//! monitor's [`Inbox`], a sender's [`Out`] to the monitor alone, and the plant's and the
//! controller's [`Peer`] (to the peer) and [`Taken`] (from the peer).

use std::time::Duration;

use super::counters::{RxCounters, TxCounters};
use super::mode::Clock;
use super::tap::{TAP_OPTIONS, Tap};
use crate::msg::{Batch, Sequenced};
use crate::transport::{Link, LinkError, Payload, Rx, Tx};

/// One link as the monitor reads it: each sample from the per-sample service (real time), or
/// the batches of its [`Tap`] unpacked (lockstep). The gap count of the samples is the same
/// either way: their own sequence numbers, the same fold (`common::metrics::SeqGaps`).
#[derive(Debug)]
pub enum Inbox<B: Batch + Payload>
where
    B::Item: Payload + Sequenced,
{
    /// Sample by sample.
    Each(Rx<B::Item>),
    /// In batches, with the count of the samples in them.
    Batched(Rx<B>, common::metrics::SeqGaps),
}

impl<B: Batch + Payload> Inbox<B>
where
    B::Item: Payload + Sequenced,
{
    /// Subscribes to the link `each` (real time) or its tap `tap` (lockstep), as the monitor
    /// does.
    pub fn open(link: &Link, each: &str, tap: &str, clock: Clock) -> Result<Self, LinkError> {
        Ok(match clock {
            Clock::Realtime => Self::Each(link.subscriber(each, clock.monitor_options())?),
            Clock::Lockstep => Self::Batched(
                link.subscriber(tap, TAP_OPTIONS)?,
                common::metrics::SeqGaps::default(),
            ),
        })
    }

    /// Calls `f` with every sample that has arrived, in order; whether there was any.
    pub fn drain(&mut self, mut f: impl FnMut(&B::Item)) -> Result<bool, LinkError> {
        let mut any = false;
        match self {
            Self::Each(rx) => {
                while let Some(v) = rx.try_recv()? {
                    f(&v);
                    any = true;
                }
            }
            // Read where they lie: a batch is tens of kB.
            Self::Batched(rx, gaps) => {
                while rx.try_recv_with(|b| {
                    for v in b.items() {
                        gaps.push_declared(v.seq(), v.skipped_total());
                        f(v);
                    }
                })? {
                    any = true;
                }
            }
        }
        Ok(any)
    }

    /// Publishers on the link (attaching to new ones, see [`Rx::publisher_count`]).
    pub fn publisher_count(&self) -> usize {
        match self {
            Self::Each(rx) => rx.publisher_count(),
            Self::Batched(rx, _) => rx.publisher_count(),
        }
    }

    /// The counters of the samples (not of the batches).
    pub fn counters(&self) -> RxCounters {
        match self {
            Self::Each(rx) => RxCounters::of(rx),
            Self::Batched(_, gaps) => RxCounters {
                received: gaps.received,
                // A lost batch shows as the gap in its samples' numbers.
                lost: gaps.lost,
                out_of_order: gaps.out_of_order,
                skipped: gaps.skipped,
            },
        }
    }
}

/// One link to the monitor alone, as its sender sees it: each sample on the per-sample service
/// (real time), or into a [`Tap`] (lockstep).
#[derive(Debug)]
pub enum Out<B: Batch + Payload>
where
    B::Item: Payload,
{
    /// Sample by sample.
    Each(Tx<B::Item>),
    /// In batches.
    Tapped(Tap<B>),
}

impl<B: Batch + Payload> Out<B>
where
    B::Item: Payload,
{
    pub(super) fn open(
        link: &Link,
        each: &str,
        tap: &str,
        clock: Clock,
        peer_timeout: Duration,
    ) -> Result<Self, LinkError> {
        Ok(match clock {
            Clock::Realtime => {
                let mut tx = link.publisher(each, clock.peer_options())?;
                tx.set_block_timeout(Some(peer_timeout));
                Self::Each(tx)
            }
            Clock::Lockstep => Self::Tapped(Tap::open(link, tap, peer_timeout)?),
        })
    }

    /// Sends `item` (or adds it to the batch).
    pub fn send(&mut self, item: &B::Item) -> Result<(), LinkError> {
        match self {
            Self::Each(tx) => tx.send(item),
            Self::Tapped(tap) => tap.push(*item),
        }
    }

    /// Sends what a tap holds; nothing to do sample by sample.
    pub fn flush(&mut self) -> Result<(), LinkError> {
        match self {
            Self::Each(_) => Ok(()),
            Self::Tapped(tap) => tap.flush(),
        }
    }

    pub(super) fn abort_on(&mut self, shutdown: &runtime::Shutdown) {
        match self {
            Self::Each(tx) => tx.abort_on(shutdown),
            Self::Tapped(tap) => tap.abort_on(shutdown),
        }
    }

    pub(super) fn counters(&self) -> TxCounters {
        match self {
            Self::Each(tx) => TxCounters::of(tx),
            Self::Tapped(tap) => TxCounters { sent: tap.taken() },
        }
    }
}

/// A link between the plant and the controller, and in lockstep its tap to the monitor: each
/// sample goes to the peer, and to the tap if there is one (in real time the monitor
/// subscribes to the link itself).
#[derive(Debug)]
pub struct Peer<B: Batch + Payload>
where
    B::Item: Payload,
{
    /// The link to the peer.
    pub tx: Tx<B::Item>,
    /// Lockstep: the monitor's copies, in batches.
    pub tap: Option<Tap<B>>,
}

impl<B: Batch + Payload> Peer<B>
where
    B::Item: Payload,
{
    pub(super) fn open(
        link: &Link,
        each: &str,
        tap: &str,
        clock: Clock,
        peer_timeout: Duration,
    ) -> Result<Self, LinkError> {
        let mut tx = link.publisher(each, clock.peer_options())?;
        tx.set_block_timeout(Some(peer_timeout));
        let tap = (clock == Clock::Lockstep)
            .then(|| Tap::open(link, tap, peer_timeout))
            .transpose()?;
        Ok(Self { tx, tap })
    }

    /// Publishes `item` to the peer (and to the monitor's tap).
    pub fn send(&mut self, item: &B::Item) -> Result<(), LinkError> {
        self.tx.send(item)?;
        match &mut self.tap {
            Some(tap) => tap.push(*item),
            None => Ok(()),
        }
    }

    /// Sends what the tap holds.
    pub fn flush(&mut self) -> Result<(), LinkError> {
        self.tap.as_mut().map_or(Ok(()), Tap::flush)
    }

    pub(super) fn abort_on(&mut self, shutdown: &runtime::Shutdown) {
        self.tx.abort_on(shutdown);
        if let Some(tap) = &mut self.tap {
            tap.abort_on(shutdown);
        }
    }
}

/// A link from the peer, and in lockstep its tap to the monitor: each sample taken from the
/// peer also goes to the tap. The plant takes the controller's commands this way: the monitor's
/// copy of a command is the one the plant received, kept by the process that outlives a dead
/// controller. (A command still in a killed controller's tap would be lost with it, and with
/// it the proof that the plant acted on it.)
#[derive(Debug)]
pub struct Taken<B: Batch + Payload>
where
    B::Item: Payload + Sequenced,
{
    /// The link from the peer.
    pub rx: Rx<B::Item>,
    /// Lockstep: the monitor's copies, in batches.
    pub tap: Option<Tap<B>>,
}

impl<B: Batch + Payload> Taken<B>
where
    B::Item: Payload + Sequenced,
{
    pub(super) fn open(
        link: &Link,
        each: &str,
        tap: &str,
        clock: Clock,
        peer_timeout: Duration,
    ) -> Result<Self, LinkError> {
        let rx = link.subscriber(each, clock.peer_options())?;
        let tap = (clock == Clock::Lockstep)
            .then(|| Tap::open(link, tap, peer_timeout))
            .transpose()?;
        Ok(Self { rx, tap })
    }

    /// The next sample from the peer, if one has arrived (and into the monitor's tap).
    pub fn try_recv(&mut self) -> Result<Option<B::Item>, LinkError> {
        let item = self.rx.try_recv()?;
        if let (Some(v), Some(tap)) = (&item, &mut self.tap) {
            tap.push(*v)?;
        }
        Ok(item)
    }

    /// Takes every sample that has arrived into the tap without handing them on (lockstep, at
    /// the end of a run: an answer that came after the last wait for one is still recorded and
    /// counted as received); how many.
    pub fn take_pending(&mut self) -> Result<u64, LinkError> {
        let mut n = 0;
        if self.tap.is_some() {
            while self.try_recv()?.is_some() {
                n += 1;
            }
        }
        Ok(n)
    }

    /// Sends what the tap holds.
    pub fn flush(&mut self) -> Result<(), LinkError> {
        self.tap.as_mut().map_or(Ok(()), Tap::flush)
    }

    pub(super) fn abort_on(&mut self, shutdown: &runtime::Shutdown) {
        if let Some(tap) = &mut self.tap {
            tap.abort_on(shutdown);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{TAP_BATCH, TruthBatch};
    use crate::transport::ServiceNames;

    #[test]
    fn a_tap_hands_the_monitor_every_sample_in_order_in_batches() {
        let link = Link::open("tap-unit").unwrap();
        let names = ServiceNames::new(&format!("{}-tap-unit", crate::fresh_run_id())).unwrap();
        // The monitor subscribes first, as it does before starting the children.
        let mut inbox =
            Inbox::<TruthBatch>::open(&link, names.truth(), names.truth_tap(), Clock::Lockstep)
                .unwrap();
        let mut out = Out::<TruthBatch>::open(
            &link,
            names.truth(),
            names.truth_tap(),
            Clock::Lockstep,
            Duration::from_secs(5),
        )
        .unwrap();
        assert_eq!(inbox.publisher_count(), 1);
        let n = 3 * TAP_BATCH as u64 + 17;
        let mut got = Vec::new();
        for seq in (0..n).filter(|&s| s != 100) {
            out.send(&crate::PlantTruth {
                seq,
                ..crate::PlantTruth::default()
            })
            .unwrap();
            // Full batches go as they fill; the monitor reads them as they come.
            inbox.drain(|t| got.push(t.seq)).unwrap();
        }
        assert_eq!(got.len(), 3 * TAP_BATCH, "only the full batches are sent");
        assert!(!inbox.drain(|t| got.push(t.seq)).unwrap());
        out.flush().unwrap();
        out.flush().unwrap(); // nothing pending: nothing sent
        assert!(inbox.drain(|t| got.push(t.seq)).unwrap());
        let want: Vec<u64> = (0..n).filter(|&s| s != 100).collect();
        assert_eq!(got, want);
        // The gap is counted on the samples' own numbers, not on the batches'.
        let c = inbox.counters();
        assert_eq!((c.received, c.lost, c.out_of_order), (n - 1, 1, 0));
        assert_eq!(out.counters().sent, n - 1);
    }
}
