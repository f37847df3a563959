//! Writing MCAP: [`Recorder`], the writer thread, the only code that writes MCAP, and
//! [`Rebuilder`], the finished file of `monitor recover`. One idea per file:
//!
//! | file | what |
//! |---|---|
//! | `recorder` | [`Recorder`], the queue's producer end ([`WhenFull`]), [`RecordStats`] |
//! | `thread` | the writer thread: writes the queue's batches, flushes, finishes the file |
//! | `rotation` | which split file is written, when the next starts; a split file's creation |
//! | `file` | one run's file: [`write_options`], preamble, [`add_topics`], [`message_header`] |
//! | `sync_ahead` | the file under a writer, synced ahead by a helper thread |
//! | `rebuilder` | [`Rebuilder`]: a new, indexed file from the pieces a scan finds |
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
//!
//! # Rotation
//!
//! [`Recorder::create_split`] writes `run-000.mcap`, `run-001.mcap`, … instead of one file: the
//! writer thread starts the next file before the first `/truth` sample whose plant time reaches
//! the next multiple of the split period, so every message goes to exactly one file, in the
//! order received. Each file is complete on its own: the run metadata (with
//! [`FILE_INDEX_KEY`](super::FILE_INDEX_KEY) and [`SPLIT_KEY`](super::SPLIT_KEY)), the scenario,
//! every schema and channel, then its messages; a closed file is finished and synced before the
//! next one takes messages. The provenance record, written at the end, is in the last file.

mod file;
mod rebuilder;
mod recorder;
mod rotation;
mod sync_ahead;
mod thread;

pub use file::{LIBRARY, add_topics, message_header, write_options};
pub use rebuilder::{RebuildStats, Rebuilder};
pub use recorder::{
    BATCH, DEFAULT_QUEUE_CAPACITY, PROVENANCE_METADATA_NAME, RecordStats, Recorder, WhenFull,
};
pub use thread::FLUSH_INTERVAL;
