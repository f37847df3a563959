//! The stats files the children leave behind ([`PlantStats`], [`ControllerStats`], with how
//! each run ended), reading one back ([`read_stats`]), and telling an interrupted send from a
//! failure ([`interrupted`]).

use common::rig::{RigStats, RoundTrip};
use common::safety::Trip;
use runtime::RtApplied;
use serde::{Deserialize, Serialize};

use super::counters::{ControllerLinks, PlantLinks};
use super::mode::Clock;
use crate::transport::LinkError;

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
