//! Each process's ports, opened in the order the protocol needs: [`PlantPorts`],
//! [`ControllerPorts`] and [`MonitorPorts`].

use std::time::Duration;

use super::counters::{ControllerLinks, MonitorLinks, PlantLinks, RxCounters, TxCounters};
use super::endpoint::{Inbox, Out, Peer, Taken};
use super::event::{Events, Sender};
use super::mode::{Clock, Wait};
use super::param::param_subscriber;
use crate::msg::{
    CommandBatch, ForceCommand, Measurement, MeasurementBatch, ParamChange, TelemetryBatch,
    TruthBatch,
};
use crate::transport::{Link, LinkError, Listener, Notifier, Rx, ServiceNames, Tx};

/// The plant's ports. Not `Send`: create them on the loop thread.
#[derive(Debug)]
pub struct PlantPorts {
    /// Run events, as [`Sender::Plant`].
    pub events: Events,
    /// Live changes of the safety limits from the monitor (`protocol::param`).
    pub params: Rx<ParamChange>,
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
        // Before the data ports, which the monitor waits for before it sends a change.
        let params = param_subscriber(link, names)?;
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
            params,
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
    /// Live changes of the gains from the monitor (`protocol::param`).
    pub params: Rx<ParamChange>,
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
        // Before the data ports, which the monitor waits for before it sends a change.
        let params = param_subscriber(link, names)?;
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
            params,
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
