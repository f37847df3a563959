//! Recording a run to MCAP (`run.mcap`) and reading it back. One idea per file:
//!
//! | module | what |
//! |---|---|
//! | `topic` | [`Topic`] (one link, one channel) and [`Record`] (one sample and its receive time) |
//! | `codec` | the CDR codec and the `ros2msg` schemas, with units and named constants |
//! | `writer/` | [`Recorder`], the writer thread: **the only code of the project that writes MCAP** (also the rebuilt file of `monitor recover`), and its rotation into split files; a file per idea: `recorder` ([`Recorder`], its bounded queue, [`WhenFull`]), `thread` (the writer thread), `rotation` (split files), `file` (one run's file: write options, preamble, channels, message headers), `sync_ahead` (the file synced ahead), `rebuilder` ([`Rebuilder`]) |
//! | `mode` | [`RecordMode`] (full, decimated, timing only) and [`RecordArgs`] (`--record`, `--split`) |
//! | `reader/` | [`RunFile`]: a finished file, checked (CRCs, bounds, counts) and read on every core; a file per idea: `run_file` ([`RunFile`], opened and checked), `head` (the magic, the header's writer), `footer` (footer, summary CRC, `DataEnd`), `index` (the summary's records, bounded), `channels` (topics and schemas checked), `parallel` (the chunks decoded on every core), `check` ([`Counts`], data CRC and counts), `metadata` (metadata records, attachments), `error` ([`ReadError`]) |
//! | `scan` | [`scan`]: a linear walk of a file with no usable end, for `monitor recover` |
//! | `rebuild` | [`rebuild`]: such a file copied into a finished, indexed one (`monitor recover`) |
//! | `parse` | record parsing that bounds every length before allocating; chunk decoding |
//!
//! The modules use each other one way (`a` < `b`: `b` uses `a`): `codec` < `topic` < `parse`;
//! `topic` < `mode` < `writer` < `reader` < `scan` < `rebuild`; `parse` < `reader`. So do the
//! files of `writer/` (`sync_ahead` < `file` < `rotation` < `thread` < `recorder`; `file` <
//! `rebuilder`) and of `reader/` (`error` < `head` < `footer`; `index` < `channels`; all of
//! these < `run_file` < `check` < `parallel`; `run_file` < `metadata`).
//!
//! # File layout
//!
//! One channel per link, each with a `ros2msg` schema and `cdr` messages so Foxglove (and any
//! ROS 2 tool) can decode and plot every field without a plugin:
//!
//! | topic          | payload          | schema name                      | `publish_time`            |
//! |----------------|------------------|----------------------------------|---------------------------|
//! | `/measurement` | `Measurement`    | `pendulum_hil/msg/Measurement`   | `stamp_ns`                |
//! | `/truth`       | `PlantTruth`     | `pendulum_hil/msg/PlantTruth`    | `stamp_ns`                |
//! | `/command`     | `ForceCommand`   | `pendulum_hil/msg/ForceCommand`  | `send_stamp_ns`           |
//! | `/telemetry`   | `Telemetry`      | `pendulum_hil/msg/Telemetry`     | = `log_time` (no stamp)   |
//! | `/events`      | `RunEvent`       | `pendulum_hil/msg/RunEvent`      | `stamp_ns`                |
//!
//! * `log_time` is the monitor's receive time (`CLOCK_MONOTONIC` ns), carried in [`Record`].
//!   `publish_time` is the sample's own sender stamp; `Telemetry` has none, so its
//!   `publish_time` is its `log_time`, as the MCAP spec asks.
//! * MCAP's `sequence` is a `u32`: it holds the **low 32 bits** of the payload's `seq` (it wraps
//!   after 2^32 samples, ≈ 49.7 days at 1 kHz). The full `u64` `seq` is always in the payload.
//! * Every channel's metadata holds `payload_version` (`link::PAYLOAD_VERSION`).
//! * A metadata record named [`RUN_METADATA_NAME`] holds the caller's [`RunMetadata`], and the
//!   scenario file is attached as [`SCENARIO_ATTACHMENT`] ([`SCENARIO_MEDIA_TYPE`]), then the
//!   caller's other [`Attachment`]s (a rig's calibration, [`RIG_CALIBRATION_ATTACHMENT`]); all
//!   are written first, before any message, so even a file cut short by a crash has them. (The
//!   attachment's `log_time` and `create_time` are 0: it is not on the message time line.)
//!   A metadata record named [`PROVENANCE_METADATA_NAME`] is written last: what was learned
//!   while the run went (the real-time settings granted, the processes' counters and exits).
//! * Messages go into Zstd-compressed chunks with CRCs; the summary and the data section carry
//!   CRCs too. The writer thread ends the current chunk and flushes the file about once a
//!   second ([`FLUSH_INTERVAL`]), so a crash loses at most about one second of data: `monitor
//!   recover` keeps every complete chunk.

mod codec;
mod mode;
mod parse;
mod reader;
mod rebuild;
mod scan;
mod topic;
mod writer;

#[cfg(test)]
mod test_data;

pub use codec::{CDR_LE_HEADER, CdrMessage, Column, Value, decode, encode, schema_fields};
pub use mode::{
    COMPRESSION_KEY, Chunks, FILE_INDEX_KEY, RECORD_MODE_KEY, REMOTE_KEY, RecordArgs, RecordMode,
    SPLIT_KEY, split_files, split_files_and_tmp, split_path,
};
pub use parse::{Decoder, MAX_CHUNK_BYTES, MAX_RECORD_BYTES};
pub use reader::{
    ChannelInfo, Counts, MAGIC, MAX_SUMMARY_BYTES, ReadError, RunFile, read_attachment,
    read_counts, read_metadata, read_metadata_named, read_records, read_scenario,
};
pub use rebuild::rebuild;
pub use scan::{Item, ScanEnd, scan};
pub use topic::{Record, Topic};
pub use writer::{
    BATCH, DEFAULT_QUEUE_CAPACITY, FLUSH_INTERVAL, PROVENANCE_METADATA_NAME, RebuildStats,
    Rebuilder, RecordStats, Recorder, WhenFull, add_topics, message_header, write_options,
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

/// Name of the attached calibration of a rig that reports counts (`monitor run
/// --rig-calibration`): what turns the truth's `raw_*` integers into SI units.
pub const RIG_CALIBRATION_ATTACHMENT: &str = "rig.toml";

/// Media type of the attached rig calibration.
pub const RIG_CALIBRATION_MEDIA_TYPE: &str = "application/toml";

/// A file attached to a recording beside the scenario ([`Recorder::create_for_run`]): written,
/// like the scenario, into every file of the run before any message, so a file cut short by a
/// crash still has it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attachment {
    /// The attachment's name, e.g. [`RIG_CALIBRATION_ATTACHMENT`].
    pub name: String,
    /// Its media type, e.g. [`RIG_CALIBRATION_MEDIA_TYPE`].
    pub media_type: String,
    /// Its bytes, verbatim.
    pub data: Vec<u8>,
}

/// Key/values of the run (scenario name, seeds, versions, clock, real-time provenance, …), built
/// by the caller and stored verbatim in the [`RUN_METADATA_NAME`] metadata record.
pub type RunMetadata = BTreeMap<String, String>;
