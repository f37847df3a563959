//! The two modes a run is started in, as on the command line and in files: who drives the time
//! ([`Clock`], with the data links' options per clock) and how a loop waits for its peer
//! ([`Wait`]).

use core::fmt;

use serde::{Deserialize, Serialize};

use crate::convert::{MONITOR_DEPTH, PEER_DEPTH};
use crate::transport::{LinkOptions, Overflow};

/// Which clock drives a run. The plant is always the master; the others follow.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, clap::ValueEnum, Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Clock {
    /// The plant ticks at the scenario's rate on absolute deadlines and never waits for the
    /// controller; latencies are applied in microseconds.
    #[default]
    Realtime,
    /// Each plant tick waits for the answers to its measurements, as fast as they come;
    /// latencies are whole ticks, and a run is bit-identical to `common::sim::simulate`.
    Lockstep,
}

impl Clock {
    /// The name on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
        }
    }

    /// The data links' overflow rule: `Block` in lockstep (nothing lost), `Overwrite` in real
    /// time (the plant never blocks).
    pub const fn overflow(self) -> Overflow {
        match self {
            Self::Realtime => Overflow::Overwrite,
            Self::Lockstep => Overflow::Block,
        }
    }

    /// The options of the plant's and the controller's data links ([`PEER_DEPTH`]); in
    /// lockstep without a history, since the plant sends its first measurement only after the
    /// controller's Ready, which its subscriber sends once attached.
    pub const fn peer_options(self) -> LinkOptions {
        LinkOptions {
            depth: PEER_DEPTH,
            overflow: self.overflow(),
            history: matches!(self, Self::Realtime),
        }
    }

    /// The options of the monitor's data links ([`MONITOR_DEPTH`]).
    pub const fn monitor_options(self) -> LinkOptions {
        LinkOptions {
            depth: MONITOR_DEPTH,
            overflow: self.overflow(),
            history: true,
        }
    }
}

impl fmt::Display for Clock {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How a loop waits for its peer's next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Wait {
    // The doc comments are `--help` text too (clap): plain words, no rustdoc links.
    /// Busy-poll the link (lowest latency, one core busy); yields the core once the peer is
    /// 5 us late (`YIELD_AFTER_NS`); once it is 20 us late (`SPIN_BOUND_NS`) it naps, 5 us at
    /// a time in lockstep, and 50 us at a time in either clock at real-time priority (`RT_NAP`).
    Spin,
    /// Block on the peer's wake-up event, re-checking every 100 ms (`EVENT_BLOCK`).
    Event,
    /// Spin for 50 us (`HYBRID_SPIN_NS`), then block on the wake-up event, re-checking every
    /// 1 ms (`HYBRID_BLOCK`, which iceoryx2 stretches to ~8 ms; a notification wakes it at once).
    Hybrid,
}

impl Wait {
    /// The name on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Spin => "spin",
            Self::Event => "event",
            Self::Hybrid => "hybrid",
        }
    }

    /// Whether this wait blocks on a wake-up event (so the process needs a listener).
    pub const fn listens(self) -> bool {
        !matches!(self, Self::Spin)
    }
}

impl fmt::Display for Wait {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overflow_rule_per_clock() {
        assert_eq!(
            Clock::Lockstep.peer_options(),
            LinkOptions::block(PEER_DEPTH).without_history()
        );
        assert_eq!(
            Clock::Realtime.peer_options(),
            LinkOptions::overwrite(PEER_DEPTH)
        );
        assert_eq!(
            Clock::Realtime.monitor_options(),
            LinkOptions::overwrite(MONITOR_DEPTH)
        );
    }

    #[test]
    fn names_round_trip_through_clap() {
        use clap::ValueEnum;
        for c in Clock::value_variants() {
            assert_eq!(Clock::from_str(c.name(), false), Ok(*c));
            assert_eq!(c.to_string(), c.name());
        }
        for w in Wait::value_variants() {
            assert_eq!(Wait::from_str(w.name(), false), Ok(*w));
        }
    }
}
