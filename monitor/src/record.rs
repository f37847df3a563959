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
//! Either way, a record that cannot be queued because the writer thread stopped after an I/O
//! error is dropped and counted.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail, ensure};
use link::{ForceCommand, Measurement, PAYLOAD_VERSION, PlantTruth, RunEvent, Telemetry};
use mcap::records::{MessageHeader, Metadata};
use mcap::sans_io::{
    LinearReadEvent, LinearReader, LinearReaderOptions, SummaryReadEvent, SummaryReader,
    SummaryReaderOptions,
};
use mcap::{Attachment, Compression, WriteOptions};
use serde::Serialize;

/// Default capacity of the queue between [`Recorder::push`] and the writer thread, in records
/// (≈ 13 s of all five links at 1 kHz).
pub const DEFAULT_QUEUE_CAPACITY: usize = 65_536;

/// Name of the metadata record written at the end of a run: what was learned while it ran
/// (the real-time settings actually applied, exit statuses).
pub const PROVENANCE_METADATA_NAME: &str = "provenance";

/// What [`Recorder::push`] does when the queue to the writer thread is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WhenFull {
    /// Drop the batch and count it: the producer never waits (real time).
    Drop,
    /// Wait until the writer has room: nothing is dropped, the producer slows down (lockstep).
    Wait,
}

/// What the writer thread is handed.
enum Batch {
    /// Messages, in order.
    Records(Vec<Record>),
    /// A metadata record (name, key/values).
    Metadata(String, RunMetadata),
}

/// Records per hand-over to the writer thread: one channel operation (and at most one
/// wake-up of the writer) per batch instead of per record.
pub const BATCH: usize = 256;

/// The writer thread ends the current chunk and flushes the file once this much time has passed
/// since the oldest unflushed message was written.
pub const FLUSH_INTERVAL: Duration = Duration::from_secs(1);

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

/// CDR encapsulation header: representation `CDR_LE` (`00 01`), options `00 00`.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Key/values of the run (scenario name, seeds, versions, clock, real-time provenance, …), built
/// by the caller and stored verbatim in the [`RUN_METADATA_NAME`] metadata record.
pub type RunMetadata = BTreeMap<String, String>;

// ---------------------------------------------------------------------------------------------
// Topics and records
// ---------------------------------------------------------------------------------------------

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

    /// Index into per-topic arrays (the position in [`Topic::ALL`]).
    const fn index(self) -> usize {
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
}

// ---------------------------------------------------------------------------------------------
// CDR
// ---------------------------------------------------------------------------------------------

/// A payload with a `ros2msg` schema and a CDR encoding (see the module docs).
pub trait CdrMessage: Sized {
    /// The `ros2msg` schema name, e.g. `pendulum_hil/msg/Measurement`.
    const SCHEMA_NAME: &'static str;

    /// The `ros2msg` schema text: one `type name` line per field, in wire order.
    fn schema_text() -> String;

    /// Appends the encapsulation header and the CDR encoding of `self` to `out`.
    fn encode_into(&self, out: &mut Vec<u8>);

    /// Decodes a complete CDR message (header included); every byte must be consumed.
    fn decode(bytes: &[u8]) -> Result<Self>;
}

/// The CDR encoding of `msg` (header included).
pub fn encode<T: CdrMessage>(msg: &T) -> Vec<u8> {
    let mut out = Vec::new();
    msg.encode_into(&mut out);
    out
}

/// Decodes a CDR message of type `T` (header included), e.g. `decode::<Measurement>(bytes)`.
pub fn decode<T: CdrMessage>(bytes: &[u8]) -> Result<T> {
    T::decode(bytes).with_context(|| format!("decoding {} from CDR", T::SCHEMA_NAME))
}

/// A CDR primitive: little-endian, aligned to its own size.
trait CdrPrim: Copy + Default {
    /// The `ros2msg` type name.
    const ROS_TYPE: &'static str;
    /// Size (and alignment) in bytes.
    const SIZE: usize;
    /// Appends the little-endian bytes of `self`.
    fn put(self, out: &mut Vec<u8>);
    /// Reads from exactly [`Self::SIZE`] little-endian bytes.
    fn get(bytes: &[u8]) -> Self;
}

/// A field type that CDR can carry: a primitive or a fixed array of primitives.
trait CdrField: Sized {
    /// The `ros2msg` type (`uint64`, `float64[4]`, …).
    fn ros_type() -> String;
    /// Appends `self`, aligned.
    fn write(&self, w: &mut CdrWriter<'_>);
    /// Reads a value, aligned.
    fn read(r: &mut CdrReader<'_>) -> Result<Self>;
}

macro_rules! cdr_prims {
    ($($t:ty => $ros:literal),* $(,)?) => {$(
        impl CdrPrim for $t {
            const ROS_TYPE: &'static str = $ros;
            const SIZE: usize = size_of::<$t>();
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get(bytes: &[u8]) -> Self {
                let mut raw = [0_u8; size_of::<$t>()];
                raw.copy_from_slice(bytes);
                <$t>::from_le_bytes(raw)
            }
        }

        impl CdrField for $t {
            fn ros_type() -> String {
                $ros.to_owned()
            }
            fn write(&self, w: &mut CdrWriter<'_>) {
                w.put(*self);
            }
            fn read(r: &mut CdrReader<'_>) -> Result<Self> {
                r.get()
            }
        }
    )*};
}

cdr_prims!(
    u8 => "uint8",
    u16 => "uint16",
    u32 => "uint32",
    u64 => "uint64",
    i8 => "int8",
    i16 => "int16",
    i32 => "int32",
    i64 => "int64",
    f32 => "float32",
    f64 => "float64",
);

impl<T: CdrPrim, const N: usize> CdrField for [T; N] {
    fn ros_type() -> String {
        format!("{}[{N}]", T::ROS_TYPE)
    }
    fn write(&self, w: &mut CdrWriter<'_>) {
        for &v in self {
            w.put(v);
        }
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self> {
        let mut values = [T::default(); N];
        for v in &mut values {
            *v = r.get()?;
        }
        Ok(values)
    }
}

/// Appends CDR to a buffer; alignment is relative to the first byte after the header.
struct CdrWriter<'a> {
    out: &'a mut Vec<u8>,
    origin: usize,
}

impl<'a> CdrWriter<'a> {
    /// Writes the encapsulation header and starts the body.
    fn new(out: &'a mut Vec<u8>) -> Self {
        out.extend_from_slice(&CDR_LE_HEADER);
        let origin = out.len();
        Self { out, origin }
    }

    fn put<T: CdrPrim>(&mut self, v: T) {
        while !(self.out.len() - self.origin).is_multiple_of(T::SIZE) {
            self.out.push(0);
        }
        v.put(self.out);
    }
}

/// Reads CDR from a complete message.
struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header and starts at the body.
    fn new(bytes: &'a [u8]) -> Result<Self> {
        let Some((header, body)) = bytes.split_first_chunk::<4>() else {
            bail!("{} bytes, shorter than the 4-byte header", bytes.len());
        };
        ensure!(
            header[..2] == CDR_LE_HEADER[..2],
            "encapsulation {:02x} {:02x} is not little-endian plain CDR (00 01)",
            header[0],
            header[1]
        );
        Ok(Self { body, pos: 0 })
    }

    fn get<T: CdrPrim>(&mut self) -> Result<T> {
        let start = self.pos.next_multiple_of(T::SIZE);
        let end = start + T::SIZE;
        let Some(bytes) = self.body.get(start..end) else {
            bail!(
                "body ends at {} bytes, a {} needs bytes {start}..{end}",
                self.body.len(),
                T::ROS_TYPE
            );
        };
        self.pos = end;
        Ok(T::get(bytes))
    }

    /// Fails unless every byte was consumed.
    fn finish(self) -> Result<()> {
        ensure!(
            self.pos == self.body.len(),
            "{} trailing bytes after the last field (body of {} bytes; another payload layout?)",
            self.body.len() - self.pos,
            self.body.len()
        );
        Ok(())
    }
}

/// The `ros2msg` type of a field, inferred from an accessor (`|m: &Measurement| &m.x`).
fn ros_type_of<M, F: CdrField>(_field: fn(&M) -> &F) -> String {
    F::ros_type()
}

/// Appends the schema line `type name`; a leading `_` is dropped (ROS 2 names start with a
/// letter).
fn schema_line(text: &mut String, ros_type: &str, field: &str) {
    text.push_str(ros_type);
    text.push(' ');
    text.push_str(field.trim_start_matches('_'));
    text.push('\n');
}

/// One field table per payload: the schema name and the fields in wire order. Types come from
/// the struct itself. To add a payload field, add its name here (the decoder's struct literal
/// fails to compile until you do).
macro_rules! cdr_messages {
    ($($ty:ident => $schema:literal { $($field:ident),+ $(,)? })+) => {$(
        impl CdrMessage for $ty {
            const SCHEMA_NAME: &'static str = $schema;

            fn schema_text() -> String {
                let mut text = String::new();
                $(schema_line(&mut text, &ros_type_of(|m: &$ty| &m.$field), stringify!($field));)+
                text
            }

            fn encode_into(&self, out: &mut Vec<u8>) {
                let mut w = CdrWriter::new(out);
                $(CdrField::write(&self.$field, &mut w);)+
            }

            fn decode(bytes: &[u8]) -> Result<Self> {
                let mut r = CdrReader::new(bytes)?;
                let msg = $ty {
                    $($field: CdrField::read(&mut r)
                        .context(concat!("field `", stringify!($field), "`"))?,)+
                };
                r.finish()?;
                Ok(msg)
            }
        }
    )+};
}

cdr_messages! {
    Measurement => "pendulum_hil/msg/Measurement" {
        seq, t_ns, stamp_ns, x, valid, _pad,
    }
    PlantTruth => "pendulum_hil/msg/PlantTruth" {
        seq, t_ns, stamp_ns, x, sensed, valid, _pad, n1, n2, u_applied, u_age_ns, command_seq,
        missed_cycles, tick_lateness_ns, round_trip_ns,
    }
    ForceCommand => "pendulum_hil/msg/ForceCommand" {
        seq, answers_seq, t_ns, u, u_unsat, recv_stamp_ns, send_stamp_ns, flags, _pad,
    }
    Telemetry => "pendulum_hil/msg/Telemetry" {
        seq, answers_seq, t_ns, s1, s2, sigma1, sigma2, s_total, n1_hat, n2_hat, x_hat, ueq, usw,
        u, u_unsat, guard_active, _pad, exec_ns,
    }
    RunEvent => "pendulum_hil/msg/RunEvent" {
        seq, t_ns, stamp_ns, kind, code, value, text,
    }
}

// ---------------------------------------------------------------------------------------------
// Recorder
// ---------------------------------------------------------------------------------------------

/// What [`Recorder::finish`] reports.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RecordStats {
    /// Messages written per topic (every topic present, possibly 0).
    pub messages: BTreeMap<String, u64>,
    /// Records dropped at [`Recorder::push`] because the queue was full (or the writer thread
    /// had stopped after an error).
    pub queue_dropped: u64,
    /// Size of the finished file in bytes.
    pub bytes: u64,
}

impl RecordStats {
    /// Messages written over all topics.
    pub fn total_messages(&self) -> u64 {
        self.messages.values().sum()
    }
}

/// Recorder settings beyond the public constructors' (tests shorten the flush interval and
/// hold the writer thread back).
struct Options {
    capacity: usize,
    when_full: WhenFull,
    flush_interval: Duration,
    /// If set, the writer thread waits for a message (or hang-up) on it before reading the queue.
    gate: Option<Receiver<()>>,
    /// Records handed to the writer thread at once.
    batch: usize,
}

/// What the writer thread hands back.
struct WriterReport {
    counts: [u64; Topic::ALL.len()],
    bytes: u64,
}

type McapWriter = mcap::Writer<BufWriter<File>>;

/// Writes `run.mcap` on a background thread; see the module docs.
///
/// Call [`finish`](Self::finish) to close the file and get its [`RecordStats`]. Dropping a
/// `Recorder` without it still drains the queue and finishes the file (errors are then printed
/// to stderr).
pub struct Recorder {
    tx: Option<SyncSender<Batch>>,
    thread: Option<JoinHandle<Result<WriterReport>>>,
    dropped: u64,
    path: PathBuf,
    batch: Vec<Record>,
    batch_len: usize,
    when_full: WhenFull,
}

impl Recorder {
    /// Creates `path` (normally `<run dir>/run.mcap`), writes the run metadata, the scenario
    /// attachment, schemas and channels, and starts the writer thread behind a queue of
    /// [`DEFAULT_QUEUE_CAPACITY`] records, full as `when_full` says.
    pub fn create(
        path: &Path,
        meta: RunMetadata,
        scenario_toml: &str,
        when_full: WhenFull,
    ) -> Result<Self> {
        Self::create_with_capacity(path, meta, scenario_toml, DEFAULT_QUEUE_CAPACITY, when_full)
    }

    /// [`create`](Self::create) with a queue of `capacity` records (at least 1).
    pub fn create_with_capacity(
        path: &Path,
        meta: RunMetadata,
        scenario_toml: &str,
        capacity: usize,
        when_full: WhenFull,
    ) -> Result<Self> {
        Self::create_with_options(
            path,
            meta,
            scenario_toml,
            Options {
                capacity,
                when_full,
                flush_interval: FLUSH_INTERVAL,
                gate: None,
                batch: BATCH,
            },
        )
    }

    fn create_with_options(
        path: &Path,
        meta: RunMetadata,
        scenario_toml: &str,
        options: Options,
    ) -> Result<Self> {
        ensure!(
            options.capacity > 0,
            "recorder queue capacity must be at least 1"
        );
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let (writer, channels) = start_file(file, meta, scenario_toml)
            .with_context(|| format!("writing {}", path.display()))?;
        let batch = options.batch.clamp(1, options.capacity);
        let (tx, rx) = mpsc::sync_channel(options.capacity / batch);
        let thread = WriterThread {
            writer,
            channels,
            counts: [0; Topic::ALL.len()],
            rx,
            flush_interval: options.flush_interval,
            buf: Vec::with_capacity(256),
        };
        let gate = options.gate;
        let handle = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || thread.run(gate))
            .context("starting the MCAP writer thread")?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(handle),
            dropped: 0,
            path: path.to_owned(),
            batch: Vec::with_capacity(batch),
            batch_len: batch,
            when_full: options.when_full,
        })
    }

    /// Queues `record` for writing. Returns `false` if it was dropped (queue full with
    /// [`WhenFull::Drop`], or the writer thread stopped after an error); drops are counted in
    /// [`dropped`](Self::dropped). With [`WhenFull::Wait`] a full queue makes it wait.
    ///
    /// Records are handed to the writer thread in batches of [`BATCH`] (one channel operation
    /// and at most one wake-up per batch, not per record); call
    /// [`flush_batch`](Self::flush_batch) when the producer goes idle. With
    /// [`WhenFull::Drop`], a batch that does not fit in the queue is dropped whole and counted.
    pub fn push(&mut self, record: Record) -> bool {
        self.batch.push(record);
        if self.batch.len() >= self.batch_len {
            self.flush_batch()
        } else {
            true
        }
    }

    /// Hands the records pushed since the last batch to the writer thread (waiting for room
    /// with [`WhenFull::Wait`]). Returns `false` if they were dropped (queue full with
    /// [`WhenFull::Drop`], or the writer stopped after an error).
    pub fn flush_batch(&mut self) -> bool {
        if self.batch.is_empty() {
            return true;
        }
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(self.batch_len));
        let n = batch.len() as u64;
        let sent = self.tx.as_ref().is_some_and(|tx| match self.when_full {
            WhenFull::Drop => tx.try_send(Batch::Records(batch)).is_ok(),
            // Fails only when the writer thread has stopped.
            WhenFull::Wait => tx.send(Batch::Records(batch)).is_ok(),
        });
        if !sent {
            self.dropped += n;
        }
        sent
    }

    /// Writes a metadata record after the messages pushed so far (e.g.
    /// [`PROVENANCE_METADATA_NAME`] at the end of a run). Waits for room in the queue: a
    /// metadata record is never dropped. Returns `false` if the writer has stopped.
    pub fn metadata(&mut self, name: &str, metadata: RunMetadata) -> bool {
        self.flush_batch();
        self.tx
            .as_ref()
            .is_some_and(|tx| tx.send(Batch::Metadata(name.to_owned(), metadata)).is_ok())
    }

    /// Records dropped at [`push`](Self::push) so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Closes the queue, lets the writer thread write what is queued, finishes the file (summary
    /// and footer; also after a write error, as far as possible) and returns the counts.
    pub fn finish(mut self) -> Result<RecordStats> {
        let report = self.stop();
        let report = report.with_context(|| format!("writing {}", self.path.display()))?;
        Ok(RecordStats {
            messages: Topic::ALL
                .into_iter()
                .map(|t| (t.name().to_owned(), report.counts[t.index()]))
                .collect(),
            queue_dropped: self.dropped,
            bytes: report.bytes,
        })
    }

    /// Hangs up the queue and joins the writer thread (once; later calls fail).
    fn stop(&mut self) -> Result<WriterReport> {
        self.flush_batch();
        drop(self.tx.take());
        let handle = self
            .thread
            .take()
            .ok_or_else(|| anyhow!("the recorder was already stopped"))?;
        handle
            .join()
            .map_err(|_| anyhow!("the MCAP writer thread panicked"))?
    }
}

impl Drop for Recorder {
    /// Fallback when [`finish`](Recorder::finish) was not called: finishes the file anyway.
    fn drop(&mut self) {
        if self.thread.is_some()
            && let Err(e) = self.stop()
        {
            eprintln!("monitor: writing {}: {e:#}", self.path.display());
        }
    }
}

/// Writes everything that precedes the messages and flushes it to the file.
fn start_file(
    file: File,
    meta: RunMetadata,
    scenario_toml: &str,
) -> Result<(McapWriter, [u16; Topic::ALL.len()])> {
    let options = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        // Compress on the writer thread itself: no zstd worker threads on a 2-core HIL host.
        .compression_threads(0)
        .library(format!(
            "pendulum-hil monitor {}; {}",
            env!("CARGO_PKG_VERSION"),
            mcap::LIBRARY_IDENTIFIER
        ));
    let mut writer = options.create(BufWriter::with_capacity(1 << 18, file))?;
    writer.write_metadata(&Metadata {
        name: RUN_METADATA_NAME.to_owned(),
        metadata: meta,
    })?;
    writer.attach(&Attachment {
        log_time: 0,
        create_time: 0,
        name: SCENARIO_ATTACHMENT.to_owned(),
        media_type: SCENARIO_MEDIA_TYPE.to_owned(),
        data: Cow::Borrowed(scenario_toml.as_bytes()),
    })?;
    let channel_meta =
        BTreeMap::from([("payload_version".to_owned(), PAYLOAD_VERSION.to_string())]);
    let mut channels = [0_u16; Topic::ALL.len()];
    for topic in Topic::ALL {
        let schema = writer.add_schema(
            topic.schema_name(),
            SCHEMA_ENCODING,
            topic.schema_text().as_bytes(),
        )?;
        channels[topic.index()] =
            writer.add_channel(schema, topic.name(), MESSAGE_ENCODING, &channel_meta)?;
    }
    writer.flush()?;
    Ok((writer, channels))
}

/// The writer thread's state.
struct WriterThread {
    writer: McapWriter,
    channels: [u16; Topic::ALL.len()],
    counts: [u64; Topic::ALL.len()],
    rx: Receiver<Batch>,
    flush_interval: Duration,
    buf: Vec<u8>,
}

impl WriterThread {
    fn run(mut self, gate: Option<Receiver<()>>) -> Result<WriterReport> {
        if let Some(gate) = gate {
            // Either a message or a hang-up opens the gate.
            let _ = gate.recv();
        }
        let pumped = self.pump();
        // Always finish the file, also after an error (then the first error is reported).
        let finished = self.writer.finish().context("finishing the file");
        pumped?;
        finished?;
        let mut out = self.writer.into_inner();
        out.flush().context("flushing")?;
        let file = out.get_ref();
        file.sync_all().context("syncing")?;
        let bytes = file.metadata().context("reading the file size")?.len();
        Ok(WriterReport {
            counts: self.counts,
            bytes,
        })
    }

    /// Writes records until the queue is hung up and empty.
    fn pump(&mut self) -> Result<()> {
        // When the oldest message not yet flushed was written.
        let mut dirty_since: Option<Instant> = None;
        loop {
            let received = match dirty_since {
                None => self.rx.recv().map_err(|_| RecvTimeoutError::Disconnected),
                Some(since) => self
                    .rx
                    .recv_timeout(self.flush_interval.saturating_sub(since.elapsed())),
            };
            match received {
                Ok(Batch::Records(records)) => {
                    for record in &records {
                        self.write(record)?;
                    }
                    dirty_since.get_or_insert_with(Instant::now);
                }
                Ok(Batch::Metadata(name, metadata)) => {
                    self.writer
                        .write_metadata(&Metadata { name, metadata })
                        .context("writing a metadata record")?;
                    dirty_since.get_or_insert_with(Instant::now);
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Ok(()),
            }
            if dirty_since.is_some_and(|since| since.elapsed() >= self.flush_interval) {
                self.writer.flush().context("flushing a chunk")?;
                dirty_since = None;
            }
        }
    }

    fn write(&mut self, record: &Record) -> Result<()> {
        let topic = record.topic();
        self.buf.clear();
        record.encode_into(&mut self.buf);
        let header = MessageHeader {
            channel_id: self.channels[topic.index()],
            // MCAP sequences are u32: the low 32 bits of `seq` (documented in the module docs).
            sequence: record.seq() as u32,
            log_time: record.log_time_ns(),
            publish_time: record.publish_time_ns(),
        };
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .with_context(|| format!("writing a message to {}", topic.name()))?;
        self.counts[topic.index()] += 1;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Reading back
// ---------------------------------------------------------------------------------------------

/// One message as stored in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StoredMessage {
    /// Topic name.
    pub topic: String,
    /// MCAP `sequence` (low 32 bits of the payload's `seq`).
    pub sequence: u32,
    /// MCAP `log_time` (monitor receive time, ns).
    pub log_time_ns: u64,
    /// MCAP `publish_time` (sender stamp, ns).
    pub publish_time_ns: u64,
    /// The CDR payload, header included.
    pub data: Vec<u8>,
}

/// Iterator over the messages of a file in file order; see [`read_messages`].
pub struct Messages {
    inner: mcap::io::MessageReader<BufReader<File>>,
    path: PathBuf,
}

impl Iterator for Messages {
    type Item = Result<StoredMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        Some(match self.inner.next()? {
            Ok(m) => Ok(StoredMessage {
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                log_time_ns: m.log_time,
                publish_time_ns: m.publish_time,
                data: m.data.into_owned(),
            }),
            Err(e) => {
                Err(anyhow::Error::new(e).context(format!("reading {}", self.path.display())))
            }
        })
    }
}

/// Streams the messages of an MCAP file (memory use is one chunk, not the file).
///
/// A file cut short (the monitor crashed) yields every message up to its last complete chunk,
/// then an error for the missing end.
pub fn read_messages(path: &Path) -> Result<Messages> {
    let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    Ok(Messages {
        inner: mcap::io::MessageReader::new(BufReader::with_capacity(1 << 16, file)),
        path: path.to_owned(),
    })
}

/// Iterator over the decoded records of a file; see [`read_records`].
pub struct Records {
    messages: Messages,
    /// Topics whose channel schema has been checked against this build's.
    checked: [bool; Topic::ALL.len()],
}

impl Iterator for Records {
    type Item = Result<Record>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let m = match self.messages.inner.next()? {
                Ok(m) => m,
                Err(e) => {
                    let path = self.messages.path.display();
                    return Some(Err(anyhow::Error::new(e).context(format!("reading {path}"))));
                }
            };
            // Topics this build does not know are skipped.
            let Some(topic) = Topic::from_name(&m.channel.topic) else {
                continue;
            };
            if !self.checked[topic.index()] {
                if let Err(e) = check_schema(topic, m.channel.schema.as_deref()) {
                    let path = self.messages.path.display();
                    return Some(Err(e.context(format!("reading {path}"))));
                }
                self.checked[topic.index()] = true;
            }
            return Some(
                Record::decode(topic, m.log_time, &m.data)
                    .with_context(|| format!("{} message seq {}", topic.name(), m.sequence)),
            );
        }
    }
}

/// Checks that a channel's schema is the one this build writes for `topic`.
fn check_schema(topic: Topic, schema: Option<&mcap::Schema<'_>>) -> Result<()> {
    let Some(schema) = schema else {
        bail!("channel {} has no schema", topic.name());
    };
    ensure!(
        schema.encoding == SCHEMA_ENCODING
            && schema.name == topic.schema_name()
            && *schema.data == *topic.schema_text().as_bytes(),
        "channel {} has schema {} ({}) that differs from this build's {} \
         (written with another payload layout?):\n{}",
        topic.name(),
        schema.name,
        schema.encoding,
        topic.schema_name(),
        String::from_utf8_lossy(&schema.data)
    );
    Ok(())
}

/// Streams and decodes the records of a file written by [`Recorder`].
///
/// Channels of unknown topics are skipped; a known topic whose schema differs from this build's
/// (another payload layout) is an error. Truncated files behave as in [`read_messages`].
pub fn read_records(path: &Path) -> Result<Records> {
    Ok(Records {
        messages: read_messages(path)?,
        checked: [false; Topic::ALL.len()],
    })
}

/// Messages per topic: from the summary's statistics when the file has them (every channel
/// listed, possibly with 0), otherwise by reading every message (topics with at least one).
pub fn read_counts(path: &Path) -> Result<BTreeMap<String, u64>> {
    if let Ok(Some(summary)) = read_summary(path)
        && let Some(stats) = &summary.stats
    {
        return Ok(summary
            .channels
            .values()
            .map(|c| {
                let n = stats.channel_message_counts.get(&c.id).copied();
                (c.topic.clone(), n.unwrap_or(0))
            })
            .collect());
    }
    let mut counts = BTreeMap::new();
    for m in read_messages(path)? {
        *counts.entry(m?.topic).or_insert(0) += 1;
    }
    Ok(counts)
}

/// The [`RunMetadata`] stored in the file's [`RUN_METADATA_NAME`] metadata record.
pub fn read_metadata(path: &Path) -> Result<RunMetadata> {
    read_metadata_named(path, RUN_METADATA_NAME)
}

/// The first metadata record called `name`.
pub fn read_metadata_named(path: &Path, name: &str) -> Result<RunMetadata> {
    scan_records(path, |record| match record {
        mcap::records::Record::Metadata(m) if m.name == name => Some(m.metadata),
        _ => None,
    })?
    .ok_or_else(|| anyhow!("{} has no `{name}` metadata record", path.display()))
}

/// The scenario file attached to the file ([`SCENARIO_ATTACHMENT`]).
pub fn read_scenario(path: &Path) -> Result<String> {
    let data = scan_records(path, |record| match record {
        mcap::records::Record::Attachment { header, data, .. }
            if header.name == SCENARIO_ATTACHMENT =>
        {
            Some(data.into_owned())
        }
        _ => None,
    })?
    .ok_or_else(|| anyhow!("{} has no {SCENARIO_ATTACHMENT} attachment", path.display()))?;
    String::from_utf8(data).with_context(|| format!("{SCENARIO_ATTACHMENT} in {}", path.display()))
}

/// Reads the summary section by seeking to the footer, without reading the data section.
fn read_summary(path: &Path) -> Result<Option<mcap::Summary>> {
    let mut file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let len = file.metadata()?.len();
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(len));
    while let Some(event) = reader.next_event() {
        match event? {
            SummaryReadEvent::ReadRequest(n) => {
                let read = read_retrying(&mut file, reader.insert(n))?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to)?;
                reader.notify_seeked(pos);
            }
        }
    }
    Ok(reader.finish())
}

/// Reads records (chunks decompressed) from the start until `f` returns `Some`.
fn scan_records<T>(
    path: &Path,
    mut f: impl FnMut(mcap::records::Record<'_>) -> Option<T>,
) -> Result<Option<T>> {
    let context = || format!("reading {}", path.display());
    let mut file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut reader = LinearReader::new_with_options(LinearReaderOptions::default());
    while let Some(event) = reader.next_event() {
        match event.with_context(context)? {
            LinearReadEvent::ReadRequest(n) => {
                let read = read_retrying(&mut file, reader.insert(n)).with_context(context)?;
                reader.notify_read(read);
            }
            LinearReadEvent::Record { opcode, data } => {
                let record = mcap::parse_record(opcode, data).with_context(context)?;
                if let Some(found) = f(record) {
                    return Ok(Some(found));
                }
            }
        }
    }
    Ok(None)
}

/// `read`, retried on `Interrupted` (a signal during the read).
fn read_retrying(source: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match source.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            other => return other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::{NO_COMMAND, RunEventKind};

    /// A fresh, empty directory for one test.
    fn scratch_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("pendulum-hil-record-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn meta() -> RunMetadata {
        RunMetadata::from([
            ("scenario".to_owned(), "nominal".to_owned()),
            ("seed".to_owned(), "42".to_owned()),
            ("clock".to_owned(), "CLOCK_MONOTONIC".to_owned()),
        ])
    }

    const SCENARIO: &str = "name = \"nominal\"\nduration_s = 10.0\n";

    /// Awkward f64s: bit-identical round trips must keep them exactly.
    const ODD: [f64; 8] = [
        -0.0,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MIN_POSITIVE / 4.0, // subnormal
        f64::MAX,
        1.0e-300,
        -std::f64::consts::PI,
        0.1,
    ];

    fn odd(i: u64, k: u64) -> f64 {
        if (i + k).is_multiple_of(9) {
            // A NaN with a payload (and sign) that must survive bit for bit.
            f64::from_bits(0xfff8_0000_0000_0000 | (i * 31 + k))
        } else {
            ODD[((i + k) % 8) as usize] * (1.0 + i as f64 * 1.0e-3)
        }
    }

    fn measurement(i: u64) -> Measurement {
        Measurement {
            seq: i,
            t_ns: i * 1_000_000,
            stamp_ns: 5_000_000_000 + i * 1_000_003,
            x: [odd(i, 0), odd(i, 1), odd(i, 2), odd(i, 3)],
            valid: (i % 16) as u32,
            _pad: 0,
        }
    }

    fn truth(i: u64) -> PlantTruth {
        PlantTruth {
            seq: i,
            t_ns: i * 1_000_000,
            stamp_ns: 5_000_000_000 + i * 1_000_001,
            x: [odd(i, 4), odd(i, 5), odd(i, 6), odd(i, 7)],
            sensed: [odd(i, 8), odd(i, 9), odd(i, 10), odd(i, 11)],
            valid: 0b1111,
            _pad: 0,
            n1: odd(i, 12),
            n2: odd(i, 13),
            u_applied: odd(i, 14),
            u_age_ns: 1_234 + i,
            command_seq: if i == 0 { NO_COMMAND } else { i - 1 },
            missed_cycles: i / 100,
            tick_lateness_ns: 17 * i,
            round_trip_ns: 900_000 + i,
        }
    }

    fn command(i: u64) -> ForceCommand {
        ForceCommand {
            seq: i,
            answers_seq: i,
            t_ns: i * 1_000_000,
            u: odd(i, 15),
            u_unsat: odd(i, 16),
            recv_stamp_ns: 5_000_100_000 + i * 1_000_000,
            send_stamp_ns: 5_000_150_000 + i * 1_000_000,
            flags: if i.is_multiple_of(5) {
                ForceCommand::MISSED
            } else {
                0
            },
            _pad: 0,
        }
    }

    fn telemetry(i: u64) -> Telemetry {
        Telemetry {
            seq: i,
            answers_seq: i,
            t_ns: i * 1_000_000,
            s1: odd(i, 17),
            s2: odd(i, 18),
            sigma1: odd(i, 19),
            sigma2: odd(i, 20),
            s_total: odd(i, 21),
            n1_hat: odd(i, 22),
            n2_hat: odd(i, 23),
            x_hat: [odd(i, 24), odd(i, 25), odd(i, 26), odd(i, 27)],
            ueq: odd(i, 28),
            usw: odd(i, 29),
            u: odd(i, 30),
            u_unsat: odd(i, 31),
            guard_active: (i % 2) as u32,
            _pad: 0,
            exec_ns: 20_000 + i,
        }
    }

    fn event(i: u64) -> RunEvent {
        let mut e = RunEvent::new(RunEventKind::MissedCycles, &format!("event {i}: überlauf"));
        e.seq = i;
        e.t_ns = i * 1_000_000;
        e.stamp_ns = 5_000_000_000 + i;
        e.code = (i % 7) as u32;
        e.value = i * 3;
        e
    }

    /// `n` records of each kind, interleaved as they would arrive; `seq` of the first is `base`.
    fn records(n: u64, base: u64) -> Vec<Record> {
        let mut out = Vec::new();
        for i in base..base + n {
            let t = 6_000_000_000 + i * 1_000_000;
            out.push(Record::Measurement(measurement(i), t + 10));
            out.push(Record::Command(command(i), t + 20));
            out.push(Record::Telemetry(telemetry(i), t + 30));
            out.push(Record::Truth(truth(i), t + 40));
            out.push(Record::Event(event(i), t + 50));
        }
        out
    }

    /// Bit-level equality: the CDR encoding holds every field's bits (see `encoding_layout`).
    fn same_bits(a: &Record, b: &Record) -> bool {
        let (mut ea, mut eb) = (Vec::new(), Vec::new());
        a.encode_into(&mut ea);
        b.encode_into(&mut eb);
        a.topic() == b.topic() && a.log_time_ns() == b.log_time_ns() && ea == eb
    }

    fn push_all(rec: &mut Recorder, records: &[Record]) {
        for r in records {
            // The default queue is far larger than these tests; a drop is a bug here.
            assert!(rec.push(*r), "record dropped");
        }
    }

    #[test]
    fn round_trip_through_the_mcap_crate() {
        let dir = scratch_dir("round-trip");
        let path = dir.join("run.mcap");
        let written = records(300, 0);
        let mut rec = Recorder::create(&path, meta(), SCENARIO, WhenFull::Drop).unwrap();
        push_all(&mut rec, &written);
        let stats = rec.finish().unwrap();

        for topic in Topic::ALL {
            assert_eq!(stats.messages[topic.name()], 300, "{}", topic.name());
        }
        assert_eq!(stats.total_messages(), 1500);
        assert_eq!(stats.queue_dropped, 0);
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(stats.bytes, bytes.len() as u64);
        assert_eq!(read_counts(&path).unwrap(), stats.messages);

        // Summary: channels, schemas, encodings, counts, chunks, metadata, attachment.
        let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
        assert_eq!(summary.channels.len(), 5);
        for channel in summary.channels.values() {
            let topic = Topic::from_name(&channel.topic).expect("known topic");
            assert_eq!(channel.message_encoding, "cdr");
            assert_eq!(
                channel.metadata.get("payload_version"),
                Some(&PAYLOAD_VERSION.to_string())
            );
            let schema = channel.schema.as_ref().expect("schema");
            assert_eq!(schema.encoding, "ros2msg");
            assert_eq!(schema.name, topic.schema_name());
            assert_eq!(&*schema.data, topic.schema_text().as_bytes());
        }
        let stats_rec = summary.stats.as_ref().expect("statistics");
        assert_eq!(stats_rec.message_count, 1500);
        assert_eq!(stats_rec.metadata_count, 1);
        assert_eq!(stats_rec.attachment_count, 1);
        assert!(!summary.chunk_indexes.is_empty());
        assert!(
            summary
                .chunk_indexes
                .iter()
                .all(|c| c.compression == "zstd")
        );

        let [meta_index] = summary.metadata_indexes.as_slice() else {
            panic!("one metadata record expected");
        };
        let stored = mcap::read::metadata(&bytes, meta_index).unwrap();
        assert_eq!(stored.name, "run");
        assert_eq!(stored.metadata, meta());
        let [att_index] = summary.attachment_indexes.as_slice() else {
            panic!("one attachment expected");
        };
        let att = mcap::read::attachment(&bytes, att_index).unwrap();
        assert_eq!(att.name, "scenario.toml");
        assert_eq!(att.media_type, "application/toml");
        assert_eq!(&*att.data, SCENARIO.as_bytes());

        // Messages in order through the mcap crate, decoded with our decoder.
        let mut n = 0;
        for (m, w) in mcap::MessageStream::new(&bytes).unwrap().zip(&written) {
            let m = m.unwrap();
            let topic = Topic::from_name(&m.channel.topic).unwrap();
            assert_eq!(topic, w.topic());
            assert_eq!(m.log_time, w.log_time_ns());
            assert_eq!(m.publish_time, w.publish_time_ns());
            assert_eq!(u64::from(m.sequence), w.seq());
            let back = Record::decode(topic, m.log_time, &m.data).unwrap();
            assert!(same_bits(&back, w), "{back:?} != {w:?}");
            n += 1;
        }
        assert_eq!(n, written.len());

        // And through our own readers.
        let back: Vec<Record> = read_records(&path).unwrap().map(Result::unwrap).collect();
        assert_eq!(back.len(), written.len());
        assert!(back.iter().zip(&written).all(|(a, b)| same_bits(a, b)));
        // PartialEq agrees wherever there is no NaN.
        for (a, b) in back.iter().zip(&written) {
            if !format!("{b:?}").contains("NaN") {
                assert_eq!(a, b);
            }
        }
        let stored: Vec<StoredMessage> =
            read_messages(&path).unwrap().map(Result::unwrap).collect();
        assert_eq!(stored.len(), written.len());
        assert_eq!(stored[2].topic, "/telemetry");
        assert_eq!(stored[2].publish_time_ns, stored[2].log_time_ns);
        assert_eq!(read_metadata(&path).unwrap(), meta());
        assert_eq!(read_scenario(&path).unwrap(), SCENARIO);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn schema_text_lists_fields_in_wire_order() {
        assert_eq!(
            Measurement::schema_text(),
            "uint64 seq\nuint64 t_ns\nuint64 stamp_ns\nfloat64[4] x\nuint32 valid\nuint32 pad\n"
        );
        assert!(RunEvent::schema_text().ends_with("uint64 value\nuint8[96] text\n"));
        for topic in Topic::ALL {
            assert!(topic.schema_name().starts_with("pendulum_hil/msg/"));
            assert!(!topic.schema_text().contains(" _"), "{}", topic.name());
        }
    }

    #[test]
    fn encoding_layout() {
        // The payloads are padding-free #[repr(C)] and the tables list fields in struct order,
        // so the CDR body is exactly as long as the struct.
        assert_eq!(
            encode(&Measurement::default()).len(),
            4 + size_of::<Measurement>()
        );
        assert_eq!(
            encode(&PlantTruth::default()).len(),
            4 + size_of::<PlantTruth>()
        );
        assert_eq!(
            encode(&ForceCommand::default()).len(),
            4 + size_of::<ForceCommand>()
        );
        assert_eq!(
            encode(&Telemetry::default()).len(),
            4 + size_of::<Telemetry>()
        );
        assert_eq!(
            encode(&RunEvent::default()).len(),
            4 + size_of::<RunEvent>()
        );

        let m = Measurement {
            seq: 0x0102_0304_0506_0708,
            t_ns: 2,
            stamp_ns: 3,
            x: [1.5, -0.0, f64::from_bits(0x7ff8_0000_dead_beef), 4.0],
            valid: 0b1011,
            _pad: 0,
        };
        let b = encode(&m);
        assert_eq!(b[..4], [0, 1, 0, 0]);
        assert_eq!(b[4..12], 0x0102_0304_0506_0708_u64.to_le_bytes());
        assert_eq!(b[12..20], 2_u64.to_le_bytes());
        assert_eq!(b[28..36], 1.5_f64.to_le_bytes());
        assert_eq!(b[36..44], (-0.0_f64).to_bits().to_le_bytes());
        assert_eq!(b[44..52], 0x7ff8_0000_dead_beef_u64.to_le_bytes());
        assert_eq!(b[60..64], 0b1011_u32.to_le_bytes());
        let back: Measurement = decode(&b).unwrap();
        assert_eq!(back.x[2].to_bits(), 0x7ff8_0000_dead_beef);
        assert_eq!(back.x[1].to_bits(), (-0.0_f64).to_bits());

        // Alignment is relative to the body: a u32 then a u64 gets 4 bytes of padding.
        let mut out = Vec::new();
        let mut w = CdrWriter::new(&mut out);
        w.put(7_u32);
        w.put(9_u64);
        assert_eq!(out.len(), 4 + 16);
        assert_eq!(out[8..12], [0; 4]);
        let mut r = CdrReader::new(&out).unwrap();
        assert_eq!(r.get::<u32>().unwrap(), 7);
        assert_eq!(r.get::<u64>().unwrap(), 9);
        r.finish().unwrap();
    }

    #[test]
    fn decoder_rejects_bad_input() {
        let good = encode(&command(3));
        assert_eq!(encode(&decode::<ForceCommand>(&good).unwrap()), good);
        let err = |bytes: &[u8]| format!("{:#}", decode::<ForceCommand>(bytes).unwrap_err());
        assert!(err(&good[..2]).contains("shorter than the 4-byte header"));
        assert!(err(&good[..good.len() - 1]).contains("body ends at"));
        let mut big_endian = good.clone();
        big_endian[1] = 0;
        assert!(err(&big_endian).contains("not little-endian"));
        let mut longer = good.clone();
        longer.extend_from_slice(&[0; 8]);
        assert!(err(&longer).contains("8 trailing bytes"));
        // Another payload's bytes do not pass as this one.
        assert!(decode::<Measurement>(&encode(&event(1))).is_err());
    }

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

    #[test]
    fn full_queue_counts_drops() {
        let dir = scratch_dir("full-queue");
        let path = dir.join("run.mcap");
        let (open, gate) = mpsc::channel();
        let options = Options {
            capacity: 4,
            when_full: WhenFull::Drop,
            flush_interval: FLUSH_INTERVAL,
            gate: Some(gate),
            batch: 1,
        };
        let mut rec = Recorder::create_with_options(&path, meta(), SCENARIO, options).unwrap();
        // The writer thread waits at the gate, so exactly `capacity` records fit.
        let pushed = records(20, 0);
        let accepted = pushed.iter().filter(|r| rec.push(**r)).count();
        assert_eq!(accepted, 4);
        assert_eq!(rec.dropped(), 96);
        open.send(()).unwrap();
        let stats = rec.finish().unwrap();
        assert_eq!(stats.queue_dropped, 96);
        assert_eq!(stats.total_messages(), 4);
        assert_eq!(read_counts(&path).unwrap().values().sum::<u64>(), 4);
        // The public constructor rejects a zero capacity.
        assert!(
            Recorder::create_with_capacity(&path, meta(), SCENARIO, 0, WhenFull::Drop).is_err()
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_waiting_recorder_blocks_on_a_full_queue_and_drops_nothing() {
        let dir = scratch_dir("wait-queue");
        let path = dir.join("run.mcap");
        let (open, gate) = mpsc::channel();
        let options = Options {
            capacity: 4,
            when_full: WhenFull::Wait,
            flush_interval: FLUSH_INTERVAL,
            gate: Some(gate),
            batch: 1,
        };
        let mut rec = Recorder::create_with_options(&path, meta(), SCENARIO, options).unwrap();
        let (progress_tx, progress) = mpsc::channel();
        let pusher = std::thread::spawn(move || {
            let mut accepted = 0;
            for r in records(20, 0) {
                accepted += usize::from(rec.push(r));
                progress_tx.send(()).unwrap();
            }
            (rec, accepted)
        });
        // The writer waits at the gate: exactly `capacity` pushes return, the next one waits.
        for _ in 0..4 {
            progress.recv().unwrap();
        }
        std::thread::sleep(Duration::from_millis(50));
        assert!(
            progress.try_recv().is_err(),
            "a push returned although the queue was full"
        );
        open.send(()).unwrap();
        let (rec, accepted) = pusher.join().unwrap();
        assert_eq!(accepted, 100);
        assert_eq!(rec.dropped(), 0);
        let stats = rec.finish().unwrap();
        assert_eq!(stats.queue_dropped, 0);
        assert_eq!(stats.total_messages(), 100);
        assert_eq!(read_counts(&path).unwrap().values().sum::<u64>(), 100);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn dropping_without_finish_leaves_a_complete_file() {
        let dir = scratch_dir("drop");
        let path = dir.join("run.mcap");
        {
            let mut rec = Recorder::create(&path, meta(), SCENARIO, WhenFull::Drop).unwrap();
            push_all(&mut rec, &records(50, 0));
        }
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .expect("summary written by Drop");
        assert_eq!(summary.stats.unwrap().message_count, 250);
        let counts = read_counts(&path).unwrap();
        assert!(Topic::ALL.iter().all(|t| counts[t.name()] == 50));
        assert_eq!(
            read_records(&path).unwrap().map(Result::unwrap).count(),
            250
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn flushed_chunks_are_readable_before_finish() {
        let dir = scratch_dir("flush");
        let path = dir.join("run.mcap");
        let options = Options {
            capacity: 64,
            when_full: WhenFull::Drop,
            flush_interval: Duration::ZERO,
            gate: None,
            batch: 1,
        };
        let mut rec = Recorder::create_with_options(&path, meta(), SCENARIO, options).unwrap();
        // Metadata and attachment are on disk before any message.
        assert_eq!(read_metadata(&path).unwrap(), meta());
        assert_eq!(read_scenario(&path).unwrap(), SCENARIO);
        push_all(&mut rec, &records(2, 0));
        // An unfinished file reads like one cut short by a crash: the flushed messages, then an
        // error for the missing end. Wait (generously; no timing is asserted) for all 10.
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let mut ok = 0;
            let mut tail_error = false;
            for m in read_messages(&path).unwrap() {
                match m {
                    Ok(_) => ok += 1,
                    Err(_) => tail_error = true,
                }
            }
            if ok == 10 {
                assert!(tail_error, "an unfinished file has no end");
                break;
            }
            assert!(Instant::now() < deadline, "flushed messages never appeared");
            std::thread::sleep(Duration::from_millis(20));
        }
        let stats = rec.finish().unwrap();
        assert_eq!(stats.total_messages(), 10);
        assert!(read_messages(&path).unwrap().all(|m| m.is_ok()));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn read_records_refuses_another_layout() {
        let dir = scratch_dir("other-layout");
        let path = dir.join("run.mcap");
        {
            let mut w = mcap::Writer::new(BufWriter::new(File::create(&path).unwrap())).unwrap();
            let schema = w
                .add_schema(Measurement::SCHEMA_NAME, SCHEMA_ENCODING, b"uint64 seq\n")
                .unwrap();
            let channel = w
                .add_channel(schema, "/measurement", MESSAGE_ENCODING, &BTreeMap::new())
                .unwrap();
            let other = w
                .add_channel(0, "/someone-else", "json", &BTreeMap::new())
                .unwrap();
            let header = |channel_id| MessageHeader {
                channel_id,
                sequence: 0,
                log_time: 1,
                publish_time: 1,
            };
            w.write_to_known_channel(&header(other), b"{}").unwrap();
            w.write_to_known_channel(&header(channel), &[0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0])
                .unwrap();
            w.finish().unwrap();
        }
        let results: Vec<Result<Record>> = read_records(&path).unwrap().collect();
        // The unknown topic is skipped; the known one with another schema is refused.
        assert_eq!(results.len(), 1);
        let err = format!("{:#}", results[0].as_ref().unwrap_err());
        assert!(err.contains("differs from this build's"), "{err}");
        assert_eq!(read_counts(&path).unwrap()["/someone-else"], 1);
        assert!(read_metadata(&path).is_err());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn create_errors_name_the_file() {
        let path = Path::new("/nonexistent-dir-for-pendulum-hil/run.mcap");
        let err = Recorder::create(path, meta(), SCENARIO, WhenFull::Drop).err();
        let err = format!("{:#}", err.unwrap());
        assert!(
            err.contains(&format!("creating {}", path.display())),
            "{err}"
        );
        // /dev/full takes the open but refuses the first flush.
        let err = Recorder::create(Path::new("/dev/full"), meta(), SCENARIO, WhenFull::Drop).err();
        let err = format!("{:#}", err.unwrap());
        assert!(err.contains("writing /dev/full"), "{err}");
    }

    #[test]
    fn recorder_can_move_to_another_thread() {
        fn assert_send<T: Send>() {}
        assert_send::<Recorder>();
    }
}
