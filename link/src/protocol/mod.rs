//! The protocol of a run: everything `plant-proc`, `controller-proc` and `monitor` must agree
//! on, defined once.
//!
//! | what | type | on the command line |
//! | --- | --- | --- |
//! | who drives the time | [`Clock`] | `--clock realtime\|lockstep` |
//! | how a loop waits for its peer | [`Wait`] | `--wait spin\|event\|hybrid` |
//! | the data links' buffering and overflow rule, per clock | [`Clock::peer_options`], [`Clock::monitor_options`] | (follows `--clock`) |
//! | who sent a [`RunEvent`] | [`Sender`] (in [`RunEvent::code`]) | |
//! | the ports of each process | [`PlantPorts`], [`ControllerPorts`], [`MonitorPorts`] | `--prefix` |
//! | what each process counts and leaves behind | [`PlantStats`], [`ControllerStats`] | `--stats-out FILE` |
//! | a safety trip | [`trip_event`] / [`trip_of`] | |
//!
//! The overflow rule: in lockstep every data link is [`Overflow::Block`], so nothing is ever
//! lost and a slow reader slows the run down; in real time it is [`Overflow::Overwrite`], so the
//! plant (the master clock) never waits, and an overwritten sample shows up as a sequence gap
//! ([`Rx::lost`]). The events service is `Block` for both clocks ([`EVENT_OPTIONS`]), but the
//! real-time plant's loop sends on it without waiting ([`Events::never_wait`]).
//!
//! The stats files are written by the children with serde and read back by the monitor into
//! the same types, so no field is looked up by a string key.
//!
//! [`Overflow::Block`]: crate::Overflow::Block
//! [`Overflow::Overwrite`]: crate::Overflow::Overwrite
//! [`RunEvent`]: crate::RunEvent
//! [`RunEvent::code`]: crate::RunEvent::code
//! [`EVENT_OPTIONS`]: crate::EVENT_OPTIONS
//! [`Rx::lost`]: crate::Rx::lost

use common::rig::{RigStats, RoundTrip};
use common::safety::Trip;
use runtime::RtApplied;
use serde::{Deserialize, Serialize};

use crate::transport::LinkError;

mod counters;
mod endpoint;
mod event;
mod mode;
mod ports;
mod tap;
mod trip;
mod wait;

pub use counters::{ControllerLinks, MonitorLinks, PlantLinks, RxCounters, TxCounters};
pub use endpoint::{Inbox, Out, Peer, Taken};
pub use event::{EVENT_SEND_TIMEOUT, Events, PeerNews, Sender, sender_of};
pub use mode::{Clock, Wait};
pub use ports::{ControllerPorts, MonitorPorts, PlantPorts};
pub use tap::{TAP_DEPTH, TAP_OPTIONS, Tap};
pub use trip::{stall_event, trip_detail, trip_event, trip_of};
pub use wait::{EVENT_BLOCK, HYBRID_BLOCK, HYBRID_SPIN_NS, YIELD_AFTER_NS, pause};

// ---------------------------------------------------------------------------------------------
// Stats files
// ---------------------------------------------------------------------------------------------

/// How the plant's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndKind {
    /// The scenario ran to its end.
    Finished,
    /// The safety supervisor tripped, and the run ended its trip tail after the trip
    /// (`[safety] trip_tail`; `continue_after_trip` runs on to the end instead).
    Tripped,
    /// SIGINT/SIGTERM.
    Interrupted,
    /// A failure; see `error`.
    Error,
}

/// The plant's `--stats-out` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantStats {
    /// Always `"plant"`.
    pub process: String,
    /// The clock mode.
    pub clock: Clock,
    /// The rig, as given to `--rig`.
    pub rig: String,
    /// The real-time settings actually applied, with warnings.
    pub rt: RtApplied,
    /// Ticks finished.
    pub ticks: u64,
    /// Missed cycles (ticks without a fresh command, after the first command).
    pub missed_cycles: u64,
    /// Real time: ticks released more than a period late.
    pub overruns: u64,
    /// The safety trip of the run, if the supervisor tripped.
    pub trip: Option<Trip>,
    /// What the rig counted (reads, writes, rejected packets, ...).
    pub rig_stats: RigStats,
    /// A wire driver's read round trips (a benchmark number); `None` for the simulation.
    #[serde(default)]
    pub rig_round_trip: Option<RoundTrip>,
    /// Whether the rig was left with zero force and its safe stop at the end (whatever ended
    /// the run; `false` only if the plant failed before it had a rig).
    #[serde(default)]
    pub safe_stopped: bool,
    /// Per-link counters.
    pub links: PlantLinks,
    /// Wall time of the tick loop [s].
    pub wall_s: f64,
    /// How the run ended.
    pub end: EndKind,
    /// The failure, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Why the controller's loop stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The plant published Stop.
    PlantStop,
    /// The plant's measurement publisher went away without a Stop.
    PlantGone,
    /// SIGINT/SIGTERM.
    Shutdown,
}

/// The controller's `--stats-out` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerStats {
    /// Always `"controller"`.
    pub process: String,
    /// The clock mode.
    pub clock: Clock,
    /// The real-time settings actually applied, with warnings.
    pub rt: RtApplied,
    /// Measurements answered.
    pub answered: u64,
    /// Lockstep: answers flagged `MISSED` by an injected stall.
    pub flagged_missed: u64,
    /// Per-link counters.
    pub links: ControllerLinks,
    /// Why the loop stopped; `None` after a failure.
    pub stop: Option<StopReason>,
    /// The failure, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Whether `e` is a send given up because a stop was requested ([`LinkError::Interrupted`]):
/// the loop was interrupted, it did not fail.
/// `chain` is an error's chain of causes (`anyhow::Error::chain`).
pub fn interrupted<'a>(
    mut chain: impl Iterator<Item = &'a (dyn std::error::Error + 'static)>,
) -> bool {
    chain.any(|c| matches!(c.downcast_ref(), Some(LinkError::Interrupted { .. })))
}

/// Reads a stats file written by a child; `None` if it is missing or unreadable (a child that
/// was killed writes none).
pub fn read_stats<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> Option<T> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}
