//! A lockstep tap ([`Tap`]): a sender's copy of one link's samples to the monitor, in batches,
//! and the options of its service.

use core::fmt;
use std::time::Duration;

use crate::convert::MONITOR_DEPTH;
use crate::msg::{Batch, TAP_BATCH};
use crate::transport::{Link, LinkError, LinkOptions, Payload, Tx};

/// Batches on a tap's link: the monitor's buffer of [`MONITOR_DEPTH`] samples, in batches.
pub const TAP_DEPTH: usize = MONITOR_DEPTH / TAP_BATCH;

/// The options of a lockstep tap ([`TAP_DEPTH`] batches, `Block`: nothing is lost).
/// No history: the monitor subscribes before it starts the plant and the controller.
pub const TAP_OPTIONS: LinkOptions = LinkOptions::block(TAP_DEPTH).without_history();

/// A lockstep tap: the samples of one link to the monitor, [`TAP_BATCH`] to a send.
///
/// In lockstep the monitor reads every sample of every link, which would cost each of the
/// plant and the controller one more shared-memory delivery per sample (and a monitor that
/// takes them one by one). The sender collects them instead and sends a batch when it is full,
/// when [`flush`](Self::flush)ed (at each peer check and before a process stops) and when it is
/// dropped; the monitor unpacks the batches into the same samples, in the same order
/// ([`Inbox`]). `Block` like every lockstep link: a monitor that falls behind slows the run,
/// nothing is dropped.
///
/// [`Inbox`]: crate::protocol::Inbox
pub struct Tap<B: Batch + Payload> {
    tx: Tx<B>,
    batch: Box<B>,
    /// Samples taken (sent or pending).
    taken: u64,
}

impl<B: Batch + Payload> fmt::Debug for Tap<B> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Tap")
            .field("service", &self.tx.service())
            .field("taken", &self.taken)
            .field("pending", &self.batch.items().len())
            .finish_non_exhaustive()
    }
}

impl<B: Batch + Payload> Tap<B> {
    /// Opens the tap `service`; a full monitor bounds a send by `peer_timeout`.
    pub fn open(link: &Link, service: &str, peer_timeout: Duration) -> Result<Self, LinkError> {
        let mut tx = link.publisher(service, TAP_OPTIONS)?;
        tx.set_block_timeout(Some(peer_timeout));
        Ok(Self {
            tx,
            batch: Box::new(B::empty(0)),
            taken: 0,
        })
    }

    /// Adds `item`, sending the batch first if it is full.
    pub fn push(&mut self, item: B::Item) -> Result<(), LinkError> {
        if !self.batch.push(item) {
            self.flush()?;
            self.batch.push(item);
        }
        self.taken += 1;
        Ok(())
    }

    /// Sends the pending samples, if any.
    pub fn flush(&mut self) -> Result<(), LinkError> {
        if self.batch.items().is_empty() {
            return Ok(());
        }
        self.tx.send(&self.batch)?;
        self.batch.clear(self.tx.sent());
        Ok(())
    }

    /// Makes a send give up at once when `shutdown` is requested ([`Tx::abort_on`]).
    pub fn abort_on(&mut self, shutdown: &runtime::Shutdown) {
        self.tx.abort_on(shutdown);
    }

    /// Samples taken so far (sent, or pending in the batch).
    pub fn taken(&self) -> u64 {
        self.taken
    }
}
