//! The plant's ends of the run's services, and what it has heard from its peers.

use anyhow::{Context, Result};
use link::{
    CODE_CONTROLLER, CODE_MONITOR, CODE_PLANT, EVENT_OPTIONS, ForceCommand, Link, Listener,
    Measurement, Notifier, PlantTruth, RunEvent, RunEventKind, Rx, ServiceNames, Tx,
};
use runtime::now_ns;
use serde::Serialize;
use std::time::Duration;

use crate::cli::Clock;

/// Longest a Block-mode event send waits for a full subscriber.
const EVENT_SEND_TIMEOUT: Duration = Duration::from_secs(1);

/// What the peers have announced on the events service.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Peers {
    /// The controller published Ready.
    pub controller_ready: bool,
    /// The monitor published Ready.
    pub monitor_ready: bool,
    /// The controller published Stop.
    pub controller_stopped: bool,
}

/// The plant's ports. Not `Send`: create them on the loop thread.
#[derive(Debug)]
pub struct Ports {
    /// Run events from everyone (the plant's own included, ignored).
    pub events_rx: Rx<RunEvent>,
    /// The plant's run events.
    pub events_tx: Tx<RunEvent>,
    /// Commands from the controller.
    pub command: Rx<ForceCommand>,
    /// Measurements to the controller (and the monitor).
    pub measurement: Tx<Measurement>,
    /// Ground truth to the monitor.
    pub truth: Tx<PlantTruth>,
    /// "A measurement was published".
    pub measurement_ready: Notifier,
    /// "A command was published"; only in lockstep with `--wait event/hybrid`.
    pub command_ready: Option<Listener>,
    /// What the peers said so far.
    pub peers: Peers,
    event_seq: u64,
}

impl Ports {
    /// Opens every port of the plant. The events subscriber comes first, so that it exists
    /// before any peer sees the plant's data publishers and announces itself.
    pub fn open(
        link: &Link,
        names: &ServiceNames,
        clock: Clock,
        listen_commands: bool,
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
        let command = link
            .subscriber(names.command(), data)
            .context("opening the command service")?;
        let command_ready = listen_commands
            .then(|| link.listener(names.command_ready()))
            .transpose()
            .context("opening the command.ready service")?;
        let mut measurement: Tx<Measurement> = link
            .publisher(names.measurement(), data)
            .context("opening the measurement service")?;
        let mut truth: Tx<PlantTruth> = link
            .publisher(names.truth(), data)
            .context("opening the truth service")?;
        measurement.set_block_timeout(Some(peer_timeout));
        truth.set_block_timeout(Some(peer_timeout));
        let measurement_ready = link
            .notifier(names.measurement_ready())
            .context("opening the measurement.ready service")?;
        Ok(Self {
            events_rx,
            events_tx,
            command,
            measurement,
            truth,
            measurement_ready,
            command_ready,
            peers: Peers::default(),
            event_seq: 0,
        })
    }

    /// Publishes a plant event (code 1) at plant time `t_ns`.
    pub fn publish(&mut self, kind: RunEventKind, value: u64, t_ns: u64, text: &str) -> Result<()> {
        let mut e = RunEvent::new(kind, text);
        e.seq = self.event_seq;
        e.code = CODE_PLANT;
        e.value = value;
        e.t_ns = t_ns;
        e.stamp_ns = now_ns();
        self.event_seq += 1;
        self.events_tx
            .send(&e)
            .with_context(|| format!("publishing the {kind} event"))
    }

    /// Reads every pending event into [`peers`](Self::peers). Also keeps the plant's own
    /// subscriber from filling up (the events service blocks).
    pub fn poll_events(&mut self) -> Result<()> {
        while let Some(e) = self.events_rx.try_recv()? {
            match (e.event_kind(), e.code) {
                (Some(RunEventKind::Ready), CODE_CONTROLLER) => self.peers.controller_ready = true,
                (Some(RunEventKind::Ready), CODE_MONITOR) => self.peers.monitor_ready = true,
                (Some(RunEventKind::Stop), CODE_CONTROLLER) => {
                    self.peers.controller_stopped = true;
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Whether a live process still publishes commands (lists nodes: call at human rates).
    pub fn controller_alive(&self) -> Result<bool> {
        Ok(self.command.publishers()?.alive > 0)
    }

    /// The per-link counters for the stats file.
    pub fn counters(&self) -> LinkCounters {
        LinkCounters {
            command: RxCounters {
                received: self.command.received(),
                lost: self.command.lost(),
                out_of_order: self.command.out_of_order(),
            },
            measurement: TxCounters {
                sent: self.measurement.sent(),
            },
            truth: TxCounters {
                sent: self.truth.sent(),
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

/// The plant's links in the stats file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LinkCounters {
    /// Commands from the controller.
    pub command: RxCounters,
    /// Measurements to the controller.
    pub measurement: TxCounters,
    /// Truth to the monitor.
    pub truth: TxCounters,
}
