//! What a link counts ([`RxCounters`], [`TxCounters`]) and each process's set of them
//! ([`PlantLinks`], [`ControllerLinks`], [`MonitorLinks`]), as its stats file holds them.

use serde::{Deserialize, Serialize};

use crate::msg::Sequenced;
use crate::transport::{Payload, Rx, Tx};

/// Counters of a receiving link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RxCounters {
    /// Samples received.
    pub received: u64,
    /// Sequence numbers missing (see [`Rx::lost`]).
    pub lost: u64,
    /// Samples that went backwards.
    pub out_of_order: u64,
    /// Sequence numbers the sender declared as left out on purpose (a plant stall), not lost
    /// (see [`Rx::skipped`]). Absent (0) in counters written before payload version 4.
    #[serde(default)]
    pub skipped: u64,
}

impl RxCounters {
    /// The sequence numbers accounted for, counting from 0: one past the highest received
    /// (each number below it was received, lost or skipped; a sample out of order is one
    /// received twice over). For a link numbered by its sender from 0 up, how many samples it
    /// had sent up to the last one received here.
    pub fn numbered(&self) -> u64 {
        (self.received + self.lost + self.skipped).saturating_sub(self.out_of_order)
    }

    /// The counters of `rx` now.
    pub fn of<T: Payload + Sequenced>(rx: &Rx<T>) -> Self {
        Self {
            received: rx.received(),
            lost: rx.lost(),
            out_of_order: rx.out_of_order(),
            skipped: rx.skipped(),
        }
    }
}

/// Counters of a sending link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TxCounters {
    /// Samples sent.
    pub sent: u64,
}

impl TxCounters {
    /// The counters of `tx` now.
    pub fn of<T: Payload>(tx: &Tx<T>) -> Self {
        Self { sent: tx.sent() }
    }
}

/// The plant's links.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlantLinks {
    /// Commands from the controller.
    pub command: RxCounters,
    /// Measurements to the controller.
    pub measurement: TxCounters,
    /// Truth to the monitor.
    pub truth: TxCounters,
}

/// The controller's links.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ControllerLinks {
    /// Measurements from the plant.
    pub measurement: RxCounters,
    /// Commands to the plant.
    pub command: TxCounters,
    /// Telemetry to the monitor.
    pub telemetry: TxCounters,
}

/// The monitor's links.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MonitorLinks {
    /// Measurements.
    pub measurement: RxCounters,
    /// Truth.
    pub truth: RxCounters,
    /// Commands.
    pub command: RxCounters,
    /// Telemetry.
    pub telemetry: RxCounters,
    /// Events.
    pub events: RxCounters,
}

impl MonitorLinks {
    /// `(link name, counters)` for every link, in a fixed order.
    pub fn each(&self) -> [(&'static str, RxCounters); 5] {
        [
            ("measurement", self.measurement),
            ("truth", self.truth),
            ("command", self.command),
            ("telemetry", self.telemetry),
            ("events", self.events),
        ]
    }
}
