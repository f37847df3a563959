//! The recorded links ([`Topic`]) and one recorded sample ([`Record`]).

use anyhow::{Context, Result};
use link::{ForceCommand, Measurement, PlantTruth, RunEvent, Telemetry};

use super::codec::{CdrMessage, Column, Value, decode, decode_event_legacy};

/// One recorded link (one MCAP channel).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// `/measurement`: [`Measurement`], plant → controller.
    Measurement,
    /// `/truth`: [`PlantTruth`], plant → monitor.
    Truth,
    /// `/command`: [`ForceCommand`], controller → plant.
    Command,
    /// `/telemetry`: [`Telemetry`], controller → monitor.
    Telemetry,
    /// `/events`: [`RunEvent`], any process → monitor.
    Events,
}

impl Topic {
    /// Every topic, in channel order.
    pub const ALL: [Self; 5] = [
        Self::Measurement,
        Self::Truth,
        Self::Command,
        Self::Telemetry,
        Self::Events,
    ];

    /// The MCAP topic name (`/measurement`, …).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Measurement => "/measurement",
            Self::Truth => "/truth",
            Self::Command => "/command",
            Self::Telemetry => "/telemetry",
            Self::Events => "/events",
        }
    }

    /// The topic with this MCAP topic name, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The `ros2msg` schema name of this topic's payload (`pendulum_hil/msg/Measurement`, …).
    pub const fn schema_name(self) -> &'static str {
        match self {
            Self::Measurement => Measurement::SCHEMA_NAME,
            Self::Truth => PlantTruth::SCHEMA_NAME,
            Self::Command => ForceCommand::SCHEMA_NAME,
            Self::Telemetry => Telemetry::SCHEMA_NAME,
            Self::Events => RunEvent::SCHEMA_NAME,
        }
    }

    /// The `ros2msg` schema text of this topic's payload.
    pub fn schema_text(self) -> String {
        match self {
            Self::Measurement => Measurement::schema_text(),
            Self::Truth => PlantTruth::schema_text(),
            Self::Command => ForceCommand::schema_text(),
            Self::Telemetry => Telemetry::schema_text(),
            Self::Events => RunEvent::schema_text(),
        }
    }

    /// The flat columns of this topic's payload (names and units).
    pub fn columns(self) -> Vec<Column> {
        match self {
            Self::Measurement => Measurement::columns(),
            Self::Truth => PlantTruth::columns(),
            Self::Command => ForceCommand::columns(),
            Self::Telemetry => Telemetry::columns(),
            Self::Events => RunEvent::columns(),
        }
    }

    /// The topic name without the slash (`measurement`, …): a file stem or report key.
    pub fn stem(self) -> &'static str {
        &self.name()[1..]
    }

    /// Index into per-topic arrays (the position in [`Topic::ALL`]).
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// One sample to record: the payload of one link and the monitor's receive time
/// (`CLOCK_MONOTONIC` ns), which becomes the MCAP `log_time`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Record {
    /// A sample of `/measurement` and its receive time (ns).
    Measurement(Measurement, u64),
    /// A sample of `/truth` and its receive time (ns).
    Truth(PlantTruth, u64),
    /// A sample of `/command` and its receive time (ns).
    Command(ForceCommand, u64),
    /// A sample of `/telemetry` and its receive time (ns).
    Telemetry(Telemetry, u64),
    /// A sample of `/events` and its receive time (ns).
    Event(RunEvent, u64),
}

impl Record {
    /// The topic this record goes to.
    pub const fn topic(&self) -> Topic {
        match self {
            Self::Measurement(..) => Topic::Measurement,
            Self::Truth(..) => Topic::Truth,
            Self::Command(..) => Topic::Command,
            Self::Telemetry(..) => Topic::Telemetry,
            Self::Event(..) => Topic::Events,
        }
    }

    /// The monitor's receive time (MCAP `log_time`).
    pub const fn log_time_ns(&self) -> u64 {
        match *self {
            Self::Measurement(_, t)
            | Self::Truth(_, t)
            | Self::Command(_, t)
            | Self::Telemetry(_, t)
            | Self::Event(_, t) => t,
        }
    }

    /// The sender's stamp (MCAP `publish_time`): `stamp_ns`, or `send_stamp_ns` for commands;
    /// [`Telemetry`] has no stamp, so its `log_time`.
    pub const fn publish_time_ns(&self) -> u64 {
        match self {
            Self::Measurement(m, _) => m.stamp_ns,
            Self::Truth(m, _) => m.stamp_ns,
            Self::Command(m, _) => m.send_stamp_ns,
            Self::Telemetry(_, log_time_ns) => *log_time_ns,
            Self::Event(m, _) => m.stamp_ns,
        }
    }

    /// The payload's sequence number.
    pub const fn seq(&self) -> u64 {
        match self {
            Self::Measurement(m, _) => m.seq,
            Self::Truth(m, _) => m.seq,
            Self::Command(m, _) => m.seq,
            Self::Telemetry(m, _) => m.seq,
            Self::Event(m, _) => m.seq,
        }
    }

    /// The sender's running total of sequence numbers left out on purpose up to this one (the
    /// plant's stalls, `link::Sequenced::skipped_total`); 0 but on a measurement after a stall.
    pub const fn skipped_total(&self) -> u64 {
        match self {
            Self::Measurement(m, _) => m.skipped_total,
            _ => 0,
        }
    }

    /// Plant time of the sample [ns]: of the tick (`/measurement`, `/truth`, `/events`), or of
    /// the measurement answered (`/command`, `/telemetry`).
    pub const fn t_ns(&self) -> u64 {
        match self {
            Self::Measurement(m, _) => m.t_ns,
            Self::Truth(m, _) => m.t_ns,
            Self::Command(m, _) => m.t_ns,
            Self::Telemetry(m, _) => m.t_ns,
            Self::Event(m, _) => m.t_ns,
        }
    }

    /// Calls `f` with each column's value, in [`Topic::columns`] order.
    pub fn visit(&self, f: &mut dyn FnMut(Value<'_>)) {
        match self {
            Self::Measurement(m, _) => m.visit(f),
            Self::Truth(m, _) => m.visit(f),
            Self::Command(m, _) => m.visit(f),
            Self::Telemetry(m, _) => m.visit(f),
            Self::Event(m, _) => m.visit(f),
        }
    }

    /// Appends the CDR encoding of the payload (header included) to `out`.
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        match self {
            Self::Measurement(m, _) => m.encode_into(out),
            Self::Truth(m, _) => m.encode_into(out),
            Self::Command(m, _) => m.encode_into(out),
            Self::Telemetry(m, _) => m.encode_into(out),
            Self::Event(m, _) => m.encode_into(out),
        }
    }

    /// Decodes the CDR payload `data` of `topic` received at `log_time_ns`.
    pub fn decode(topic: Topic, log_time_ns: u64, data: &[u8]) -> Result<Self> {
        Ok(match topic {
            Topic::Measurement => Self::Measurement(decode(data)?, log_time_ns),
            Topic::Truth => Self::Truth(decode(data)?, log_time_ns),
            Topic::Command => Self::Command(decode(data)?, log_time_ns),
            Topic::Telemetry => Self::Telemetry(decode(data)?, log_time_ns),
            Topic::Events => Self::Event(decode(data)?, log_time_ns),
        })
    }

    /// Decodes an `/events` payload in the layout of files written before events had a
    /// `string` text (see [`decode_event_legacy`]).
    pub fn decode_legacy_event(log_time_ns: u64, data: &[u8]) -> Result<Self> {
        Ok(Self::Event(
            decode_event_legacy(data).context("decoding a pre-string RunEvent from CDR")?,
            log_time_ns,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{command, records};

    #[test]
    fn record_accessors() {
        let rs = records(1, 7);
        let topics: Vec<Topic> = rs.iter().map(Record::topic).collect();
        assert_eq!(
            topics,
            [
                Topic::Measurement,
                Topic::Command,
                Topic::Telemetry,
                Topic::Truth,
                Topic::Events
            ]
        );
        assert!(rs.iter().all(|r| r.seq() == 7));
        assert_eq!(rs[1].publish_time_ns(), command(7).send_stamp_ns);
        assert_eq!(rs[2].publish_time_ns(), rs[2].log_time_ns());
        for t in Topic::ALL {
            assert_eq!(Topic::from_name(t.name()), Some(t));
        }
        assert_eq!(Topic::from_name("/nope"), None);
    }
}
