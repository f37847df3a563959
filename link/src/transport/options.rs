//! How one publish/subscribe link buffers ([`LinkOptions`]) and what a full subscriber buffer
//! does to the publisher ([`Overflow`]).

/// What happens when a subscriber's buffer is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Overflow {
    /// Lockstep: the publisher waits until every subscriber has room; nothing is ever lost.
    /// (iceoryx2: `enable_safe_overflow(false)` + `BackpressureStrategy::RetryUntilDelivered`.)
    /// A stuck subscriber stalls the publisher; bound that with [`Tx::set_block_timeout`].
    ///
    /// [`Tx::set_block_timeout`]: crate::Tx::set_block_timeout
    Block,
    /// Real time: the publisher never blocks; the oldest unread sample is overwritten, which the
    /// subscriber sees as a sequence gap ([`Rx::lost`]). (iceoryx2: `enable_safe_overflow(true)`.)
    ///
    /// [`Rx::lost`]: crate::Rx::lost
    Overwrite,
}

/// Buffering of one publish/subscribe link. Both ends must use the same options.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LinkOptions {
    /// Subscriber buffer size and publisher history, in samples (1..=[`MAX_DEPTH`]).
    ///
    /// [`MAX_DEPTH`]: crate::MAX_DEPTH
    pub depth: usize,
    /// Full-buffer behaviour.
    pub overflow: Overflow,
    /// Whether the publisher keeps a history of `depth` samples for a subscriber that connects
    /// late. A link whose subscriber is known to be attached before the first send (a lockstep
    /// peer link: the plant waits for the controller's Ready) goes without, which saves every
    /// send the history's bookkeeping.
    pub history: bool,
}

impl LinkOptions {
    /// `depth` samples, [`Overflow::Block`], with a history.
    pub const fn block(depth: usize) -> Self {
        Self {
            depth,
            overflow: Overflow::Block,
            history: true,
        }
    }

    /// `depth` samples, [`Overflow::Overwrite`], with a history.
    pub const fn overwrite(depth: usize) -> Self {
        Self {
            depth,
            overflow: Overflow::Overwrite,
            history: true,
        }
    }

    /// The same without a history.
    #[must_use]
    pub const fn without_history(self) -> Self {
        Self {
            history: false,
            ..self
        }
    }

    /// The history size in samples: `depth`, or 0 without one.
    pub(super) const fn history_size(self) -> usize {
        if self.history { self.depth } else { 0 }
    }
}
