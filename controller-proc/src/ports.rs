//! The controller's ends of the run's services, and what it has heard from the plant.

use anyhow::{Context, Result};
use link::{
    CODE_CONTROLLER, CODE_PLANT, EVENT_OPTIONS, ForceCommand, Link, Listener, Measurement,
    Notifier, RunEvent, RunEventKind, Rx, ServiceNames, Telemetry, Tx,
};
use runtime::now_ns;
use serde::Serialize;
use std::time::Duration;

use crate::cli::{Clock, Wait};

/// Longest a Block-mode event send waits for a full subscriber.
const EVENT_SEND_TIMEOUT: Duration = Duration::from_secs(1);

/// What the plant has announced.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Plant {
    /// The plant published Start.
    pub started: bool,
    /// The plant published Stop (with this many ticks).
    pub stopped: Option<u64>,
}

/// The controller's ports. Not `Send`: create them on the loop thread.
#[derive(Debug)]
pub struct Ports {
    /// Measurements from the plant.
    pub measurement: Rx<Measurement>,
    /// Commands to the plant (and the monitor).
    pub command: Tx<ForceCommand>,
    /// Controller internals to the monitor.
    pub telemetry: Tx<Telemetry>,
    /// Run events from everyone (the controller's own included, ignored).
    pub events_rx: Rx<RunEvent>,
    /// The controller's run events.
    pub events_tx: Tx<RunEvent>,
    /// "A command was published".
    pub command_ready: Notifier,
    /// "A measurement was published"; with `--wait event` only.
    pub measurement_ready: Option<Listener>,
    /// What the plant said so far.
    pub plant: Plant,
    event_seq: u64,
}

impl Ports {
    /// Opens every port of the controller.
    pub fn open(
        link: &Link,
        names: &ServiceNames,
        clock: Clock,
        wait: Wait,
        peer_timeout: Duration,
    ) -> Result<Self> {
        let data = clock.data_options();
        let events_rx = link
            .subscriber(names.events(), EVENT_OPTIONS)
            .context("opening the events service")?;
        let mut events_tx: Tx<RunEvent> = link
            .publisher(names.events(), EVENT_OPTIONS)
            .context("opening the events service")?;
        events_tx.set_block_timeout(Some(EVENT_SEND_TIMEOUT));
        let measurement = link
            .subscriber(names.measurement(), data)
            .context("opening the measurement service")?;
        let measurement_ready = (wait == Wait::Event)
            .then(|| link.listener(names.measurement_ready()))
            .transpose()
            .context("opening the measurement.ready service")?;
        let mut command: Tx<ForceCommand> = link
            .publisher(names.command(), data)
            .context("opening the command service")?;
        let mut telemetry: Tx<Telemetry> = link
            .publisher(names.telemetry(), data)
            .context("opening the telemetry service")?;
        command.set_block_timeout(Some(peer_timeout));
        telemetry.set_block_timeout(Some(peer_timeout));
        let command_ready = link
            .notifier(names.command_ready())
            .context("opening the command.ready service")?;
        Ok(Self {
            measurement,
            command,
            telemetry,
            events_rx,
            events_tx,
            command_ready,
            measurement_ready,
            plant: Plant::default(),
            event_seq: 0,
        })
    }

    /// Publishes a controller event (code 2).
    pub fn publish(&mut self, kind: RunEventKind, value: u64, t_ns: u64, text: &str) -> Result<()> {
        let mut e = RunEvent::new(kind, text);
        e.seq = self.event_seq;
        e.code = CODE_CONTROLLER;
        e.value = value;
        e.t_ns = t_ns;
        e.stamp_ns = now_ns();
        self.event_seq += 1;
        self.events_tx
            .send(&e)
            .with_context(|| format!("publishing the {kind} event"))
    }

    /// Reads every pending event into [`plant`](Self::plant). Also keeps the controller's own
    /// subscriber from filling up (the events service blocks).
    pub fn poll_events(&mut self) -> Result<()> {
        while let Some(e) = self.events_rx.try_recv()? {
            match (e.event_kind(), e.code) {
                (Some(RunEventKind::Start), CODE_PLANT) => self.plant.started = true,
                (Some(RunEventKind::Stop), CODE_PLANT) => self.plant.stopped = Some(e.value),
                _ => {}
            }
        }
        Ok(())
    }

    /// Whether a live process still publishes measurements (lists nodes: call at human rates).
    pub fn plant_alive(&self) -> Result<bool> {
        Ok(self.measurement.publishers()?.alive > 0)
    }

    /// The per-link counters for the stats file.
    pub fn counters(&self) -> LinkCounters {
        LinkCounters {
            measurement: RxCounters {
                received: self.measurement.received(),
                lost: self.measurement.lost(),
                out_of_order: self.measurement.out_of_order(),
            },
            command: TxCounters {
                sent: self.command.sent(),
            },
            telemetry: TxCounters {
                sent: self.telemetry.sent(),
            },
        }
    }
}

/// Counters of a receiving link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct RxCounters {
    /// Samples received.
    pub received: u64,
    /// Sequence numbers missing.
    pub lost: u64,
    /// Samples that went backwards.
    pub out_of_order: u64,
}

/// Counters of a sending link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TxCounters {
    /// Samples sent.
    pub sent: u64,
}

/// The controller's links in the stats file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LinkCounters {
    /// Measurements from the plant.
    pub measurement: RxCounters,
    /// Commands to the plant.
    pub command: TxCounters,
    /// Telemetry to the monitor.
    pub telemetry: TxCounters,
}
