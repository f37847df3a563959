//! The run recorder: the only code of the monitor that writes MCAP (`run.mcap`).
//!
//! # File layout
//!
//! One channel per link, each with a `ros2msg` schema and `cdr` messages so Foxglove (and any
//! ROS 2 tool) can decode and plot every field without a plugin:
//!
//! | topic          | payload          | schema name                      | `publish_time`            |
//! |----------------|------------------|----------------------------------|---------------------------|
//! | `/measurement` | [`Measurement`]  | `pendulum_hil/msg/Measurement`   | `stamp_ns`                |
//! | `/truth`       | [`PlantTruth`]   | `pendulum_hil/msg/PlantTruth`    | `stamp_ns`                |
//! | `/command`     | [`ForceCommand`] | `pendulum_hil/msg/ForceCommand`  | `send_stamp_ns`           |
//! | `/telemetry`   | [`Telemetry`]    | `pendulum_hil/msg/Telemetry`     | = `log_time` (no stamp)   |
//! | `/events`      | [`RunEvent`]     | `pendulum_hil/msg/RunEvent`      | `stamp_ns`                |
//!
//! * `log_time` is the monitor's receive time (`CLOCK_MONOTONIC` ns), carried in [`Record`].
//!   `publish_time` is the sample's own sender stamp; [`Telemetry`] has none, so its
//!   `publish_time` is its `log_time`, as the MCAP spec asks.
//! * MCAP's `sequence` is a `u32`: it holds the **low 32 bits** of the payload's `seq` (it wraps
//!   after 2^32 samples, ≈ 49.7 days at 1 kHz). The full `u64` `seq` is always in the payload.
//! * Every channel's metadata holds `payload_version` ([`PAYLOAD_VERSION`]).
//! * A metadata record named [`RUN_METADATA_NAME`] holds the caller's [`RunMetadata`], and the
//!   scenario file is attached as [`SCENARIO_ATTACHMENT`] ([`SCENARIO_MEDIA_TYPE`]); both are
//!   written first, before any message, so even a file cut short by a crash has them. (The
//!   attachment's `log_time` and `create_time` are 0: it is not on the message time line.)
//! * Messages go into Zstd-compressed chunks. The writer thread ends the current chunk and
//!   flushes the file about once a second ([`FLUSH_INTERVAL`]), so a crash loses at most about
//!   one second of data: everything before the last flush reads back with [`read_messages`]
//!   (which then reports the missing end of the file as an error).
//!
//! # CDR
//!
//! Encoding is hand-written ([`encode`], [`decode`]): the `cdr` crate needs serde derives, which
//! the `link` payloads do not have (and serde does not derive for `[u8; 96]`). One field table
//! per payload (the `cdr_messages!` invocation below) drives both the schema text and the
//! encoder/decoder, so schema and bytes cannot disagree; the decoder builds the payload with a
//! struct literal, so a field added to a payload but not to its table is a compile error.
//!
//! The wire format is ROS 2's: the 4-byte encapsulation header `00 01 00 00` (plain CDR, little
//! endian), then the fields in table order, each primitive aligned to its own size relative to
//! the first byte after the header, fixed arrays without a length prefix. Field names starting
//! with `_` (the explicit `_pad` fields) lose the underscore in the schema (`pad`), because ROS 2
//! field names must start with a letter.
//!
//! # Threading
//!
//! [`Recorder::push`] hands records to a bounded queue in front of a single writer thread, which
//! encodes, compresses (single-threaded Zstd, no extra worker threads) and writes. What a full
//! queue does is the caller's choice ([`WhenFull`]):
//! * [`WhenFull::Drop`] (real time): `push` never blocks; a record that does not fit is dropped
//!   and counted ([`Recorder::dropped`], [`RecordStats::queue_dropped`]). A real-time loop must
//!   not wait for a disk.
//! * [`WhenFull::Wait`] (lockstep): `push` waits for the writer, so nothing is ever dropped and a
//!   slow disk or a starved writer thread slows the producer down instead (backpressure).
//!

mod codec;
mod reader;
mod topic;
mod writer;

#[cfg(test)]
mod test_data;

pub use codec::{CDR_LE_HEADER, CdrMessage, decode, encode};
pub use reader::{
    Messages, Records, StoredMessage, read_counts, read_messages, read_metadata,
    read_metadata_named, read_records, read_scenario,
};
pub use topic::{Record, Topic};
pub use writer::{
    BATCH, DEFAULT_QUEUE_CAPACITY, FLUSH_INTERVAL, PROVENANCE_METADATA_NAME, RecordStats, Recorder,
    WhenFull,
};

use std::collections::BTreeMap;

/// Schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "ros2msg";

/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";

/// Name of the MCAP metadata record holding the [`RunMetadata`].
pub const RUN_METADATA_NAME: &str = "run";

/// Name of the attached scenario file.
pub const SCENARIO_ATTACHMENT: &str = "scenario.toml";

/// Media type of the attached scenario file.
pub const SCENARIO_MEDIA_TYPE: &str = "application/toml";

/// Key/values of the run (scenario name, seeds, versions, clock, real-time provenance, …), built
/// by the caller and stored verbatim in the [`RUN_METADATA_NAME`] metadata record.
pub type RunMetadata = BTreeMap<String, String>;
