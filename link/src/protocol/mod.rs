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

use std::time::Duration;

use common::rig::{RigStats, RoundTrip};
use common::safety::Trip;
use runtime::RtApplied;
use serde::{Deserialize, Serialize};

use crate::msg::{
    CommandBatch, ForceCommand, Measurement, MeasurementBatch, TelemetryBatch, TruthBatch,
};
use crate::transport::{Link, LinkError, Listener, Notifier, Rx, ServiceNames, Tx};

mod counters;
mod endpoint;
mod event;
mod mode;
mod tap;
mod trip;
mod wait;

pub use counters::{ControllerLinks, MonitorLinks, PlantLinks, RxCounters, TxCounters};
pub use endpoint::{Inbox, Out, Peer, Taken};
pub use event::{EVENT_SEND_TIMEOUT, Events, PeerNews, Sender, sender_of};
pub use mode::{Clock, Wait};
pub use tap::{TAP_DEPTH, TAP_OPTIONS, Tap};
pub use trip::{stall_event, trip_detail, trip_event, trip_of};
pub use wait::{EVENT_BLOCK, HYBRID_BLOCK, HYBRID_SPIN_NS, YIELD_AFTER_NS, pause};

// ---------------------------------------------------------------------------------------------
// Ports
// ---------------------------------------------------------------------------------------------

/// The plant's ports. Not `Send`: create them on the loop thread.
#[derive(Debug)]
pub struct PlantPorts {
    /// Run events, as [`Sender::Plant`].
    pub events: Events,
    /// Commands from the controller (and in lockstep, each as received, to the monitor's tap;
    /// in real time the monitor subscribes to this link itself).
    pub command: Taken<CommandBatch>,
    /// Measurements to the controller (and the monitor: in real time on this link, in
    /// lockstep through its tap).
    pub measurement: Peer<MeasurementBatch>,
    /// Ground truth to the monitor.
    pub truth: Out<TruthBatch>,
    /// "A measurement was published".
    pub measurement_ready: Notifier,
    /// "A command was published"; only in lockstep with a listening [`Wait`].
    pub command_ready: Option<Listener>,
}

impl PlantPorts {
    /// Opens every port of the plant. `peer_timeout` bounds a `Block` send to a full subscriber.
    pub fn open(
        link: &Link,
        names: &ServiceNames,
        clock: Clock,
        wait: Wait,
        peer_timeout: Duration,
    ) -> Result<Self, LinkError> {
        // Another plant on this prefix: refused before this one joins anything.
        link.claim_role(names)?;
        let events = Events::open(link, names, Sender::Plant)?;
        let command = Taken::open(
            link,
            names.command(),
            names.command_tap(),
            clock,
            peer_timeout,
        )?;
        let command_ready = (clock == Clock::Lockstep && wait.listens())
            .then(|| link.listener(names.command_ready()))
            .transpose()?;
        let measurement = Peer::open(
            link,
            names.measurement(),
            names.measurement_tap(),
            clock,
            peer_timeout,
        )?;
        let truth = Out::open(link, names.truth(), names.truth_tap(), clock, peer_timeout)?;
        let measurement_ready = link.notifier(names.measurement_ready())?;
        Ok(Self {
            events,
            command,
            measurement,
            truth,
            measurement_ready,
            command_ready,
        })
    }

    /// Sends what the taps hold (lockstep): at each peer check.
    pub fn flush_taps(&mut self) -> Result<(), LinkError> {
        self.command.flush()?;
        self.measurement.flush()?;
        self.truth.flush()
    }

    /// Before the plant stops (lockstep): takes the commands that arrived after its last wait
    /// for one into the monitor's tap (an answer on its way when the loop was interrupted is
    /// recorded, and counted received), then sends what the taps hold. Not while the loop
    /// runs: it would take the answer a wait is for.
    pub fn finish_taps(&mut self) -> Result<(), LinkError> {
        self.command.take_pending()?;
        self.flush_taps()
    }

    /// Makes the data sends give up at once when `shutdown` is requested ([`Tx::abort_on`]).
    pub fn abort_sends_on(&mut self, shutdown: &runtime::Shutdown) {
        self.command.abort_on(shutdown);
        self.measurement.abort_on(shutdown);
        self.truth.abort_on(shutdown);
    }

    /// Whether a live process still publishes commands (lists nodes: call at human rates).
    pub fn controller_alive(&self) -> Result<bool, LinkError> {
        Ok(self.command.rx.publishers()?.alive > 0)
    }

    /// The process ids of the command publishers (the controller's, once it is Ready), to watch
    /// them once a tick (`runtime::ProcessWatch`). Lists nodes: call once, at start-up.
    pub fn controller_pids(&self) -> Vec<u32> {
        self.command.rx.publisher_pids()
    }

    /// The per-link counters.
    pub fn counters(&self) -> PlantLinks {
        PlantLinks {
            command: RxCounters::of(&self.command.rx),
            measurement: TxCounters::of(&self.measurement.tx),
            truth: self.truth.counters(),
        }
    }
}

/// The controller's ports. Not `Send`: create them on the loop thread.
#[derive(Debug)]
pub struct ControllerPorts {
    /// Run events, as [`Sender::Controller`].
    pub events: Events,
    /// Measurements from the plant.
    pub measurement: Rx<Measurement>,
    /// Commands to the plant (and in real time to the monitor, which subscribes to this link;
    /// in lockstep the plant taps each command it receives, [`PlantPorts::command`]).
    pub command: Tx<ForceCommand>,
    /// Controller internals to the monitor.
    pub telemetry: Out<TelemetryBatch>,
    /// "A command was published".
    pub command_ready: Notifier,
    /// "A measurement was published"; with a listening [`Wait`] only.
    pub measurement_ready: Option<Listener>,
}

impl ControllerPorts {
    /// Opens every port of the controller.
    pub fn open(
        link: &Link,
        names: &ServiceNames,
        clock: Clock,
        wait: Wait,
        peer_timeout: Duration,
    ) -> Result<Self, LinkError> {
        let data = clock.peer_options();
        // Another controller on this prefix: refused before this one joins anything.
        link.claim_role(names)?;
        let events = Events::open(link, names, Sender::Controller)?;
        let measurement = link.subscriber(names.measurement(), data)?;
        let measurement_ready = wait
            .listens()
            .then(|| link.listener(names.measurement_ready()))
            .transpose()?;
        let mut command = link.publisher(names.command(), data)?;
        command.set_block_timeout(Some(peer_timeout));
        let telemetry = Out::open(
            link,
            names.telemetry(),
            names.telemetry_tap(),
            clock,
            peer_timeout,
        )?;
        let command_ready = link.notifier(names.command_ready())?;
        Ok(Self {
            events,
            measurement,
            command,
            telemetry,
            command_ready,
            measurement_ready,
        })
    }

    /// Sends what the tap holds (lockstep): at each peer check and before the controller stops.
    pub fn flush_taps(&mut self) -> Result<(), LinkError> {
        self.telemetry.flush()
    }

    /// Makes the data sends give up at once when `shutdown` is requested ([`Tx::abort_on`]).
    pub fn abort_sends_on(&mut self, shutdown: &runtime::Shutdown) {
        self.command.abort_on(shutdown);
        self.telemetry.abort_on(shutdown);
    }

    /// Whether a live process still publishes measurements (lists nodes: call at human rates).
    pub fn plant_alive(&self) -> Result<bool, LinkError> {
        Ok(self.measurement.publishers()?.alive > 0)
    }

    /// The per-link counters.
    pub fn counters(&self) -> ControllerLinks {
        ControllerLinks {
            measurement: RxCounters::of(&self.measurement),
            command: TxCounters::of(&self.command),
            telemetry: self.telemetry.counters(),
        }
    }
}

/// The monitor's ports: a subscriber on every data link, and the events.
#[derive(Debug)]
pub struct MonitorPorts {
    /// Run events, as [`Sender::Monitor`].
    pub events: Events,
    /// Measurements.
    pub measurement: Inbox<MeasurementBatch>,
    /// Ground truth.
    pub truth: Inbox<TruthBatch>,
    /// Commands.
    pub command: Inbox<CommandBatch>,
    /// Telemetry.
    pub telemetry: Inbox<TelemetryBatch>,
}

impl MonitorPorts {
    /// Opens every port of the monitor. Open them before starting the children: the monitor's
    /// deeper buffers must create the services (see `convert`, "Depths").
    pub fn open(link: &Link, names: &ServiceNames, clock: Clock) -> Result<Self, LinkError> {
        Ok(Self {
            measurement: Inbox::open(link, names.measurement(), names.measurement_tap(), clock)?,
            truth: Inbox::open(link, names.truth(), names.truth_tap(), clock)?,
            command: Inbox::open(link, names.command(), names.command_tap(), clock)?,
            telemetry: Inbox::open(link, names.telemetry(), names.telemetry_tap(), clock)?,
            events: Events::open(link, names, Sender::Monitor)?,
        })
    }

    /// Whether every data link has its publisher (also attaches to publishers that appeared
    /// since the last call). Once they have, the events subscriber is attached too: call this
    /// until it is `true` before publishing the monitor's Ready.
    pub fn all_up(&mut self) -> bool {
        let counts = [
            self.measurement.publisher_count(),
            self.truth.publisher_count(),
            self.command.publisher_count(),
            self.telemetry.publisher_count(),
        ];
        let up = counts.iter().all(|&c| c >= 1);
        if up {
            // Each child opens its events publisher before its data ports (`Events::open` comes
            // first in `PlantPorts::open` and `ControllerPorts::open`), so both are there now.
            // Attached here, every event they send reaches the monitor, even from a child that
            // has exited by the monitor's first poll; unattached, it would be lost (`Rx`,
            // "Connecting"). That happens: with both children at SCHED_FIFO on two cores, a
            // short lockstep run (1001 ticks in 3 ms, the taps deep enough to hold it all)
            // went from the monitor's Ready to both children's exit before the monitor ran
            // again, and the monitor, never seeing the plant's Stop, polled forever.
            self.events.rx().publisher_count();
        }
        up
    }

    /// The per-link counters.
    pub fn counters(&self) -> MonitorLinks {
        MonitorLinks {
            measurement: self.measurement.counters(),
            truth: self.truth.counters(),
            command: self.command.counters(),
            telemetry: self.telemetry.counters(),
            events: self.events.rx_counters(),
        }
    }
}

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
