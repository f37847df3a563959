//! [`Recorder`]: the producer's end of the bounded queue in front of the writer thread
//! ([`WhenFull`] says what a full queue does), its constructors and settings, and the
//! [`RecordStats`] it ends with.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, ensure};
use serde::Serialize;

use super::file::open_file;
use super::rotation::Rotation;
use super::thread::{Batch, FLUSH_INTERVAL, WriterReport, WriterThread};
use crate::{Attachment, Chunks, Record, RunMetadata, Topic};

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

/// Records per hand-over to the writer thread: one channel operation (and at most one
/// wake-up of the writer) per batch instead of per record.
pub const BATCH: usize = 256;

/// Records per hand-over with [`WhenFull::Wait`] (lockstep, through
/// [`Recorder::create_for_run`]): a lockstep run hands over 4 records a step, and each wake-up
/// of the writer takes a core from the loop, so it wakes once per 1024 steps.
pub const WAIT_BATCH: usize = 4096;

/// What [`Recorder::finish`] reports.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RecordStats {
    /// Messages written per topic (every topic present, possibly 0).
    pub messages: BTreeMap<String, u64>,
    /// Records dropped at [`Recorder::push`] because the queue was full (or the writer thread
    /// had stopped after an error).
    pub queue_dropped: u64,
    /// Size of the finished file in bytes (of all files of a split recording).
    pub bytes: u64,
    /// Files written (1 unless split).
    pub files: u32,
}

impl RecordStats {
    /// Messages written over all topics.
    pub fn total_messages(&self) -> u64 {
        self.messages.values().sum()
    }
}

/// Recorder settings beyond the public constructors' (tests shorten the flush interval and
/// hold the writer thread back).
pub(super) struct Options {
    capacity: usize,
    when_full: WhenFull,
    flush_interval: Duration,
    /// If set, the writer thread waits for a message (or hang-up) on it before reading the queue.
    gate: Option<Receiver<()>>,
    /// Records handed to the writer thread at once.
    batch: usize,
    /// Rotation period in plant time, if split.
    split: Option<Duration>,
    /// Chunk compression.
    chunks: Chunks,
}

impl Options {
    /// A run's settings: the queue, the hand-over, the rotation and the chunks as given, the
    /// flush interval [`FLUSH_INTERVAL`], no gate.
    fn new(
        capacity: usize,
        when_full: WhenFull,
        batch: usize,
        split: Option<Duration>,
        chunks: Chunks,
    ) -> Self {
        Self {
            capacity,
            when_full,
            flush_interval: FLUSH_INTERVAL,
            gate: None,
            batch,
            split,
            chunks,
        }
    }
}

/// Writes `run.mcap` on a background thread; see the docs of [`writer`](super).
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
    capacity: usize,
    /// Records handed to the writer thread and not yet written.
    queued: Arc<AtomicUsize>,
    /// The writer thread's first error, set the moment it happens.
    failure: Arc<OnceLock<String>>,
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
        let options = Options::new(capacity, when_full, BATCH, None, Chunks::Zstd);
        Self::create_with_options(path, meta, scenario_toml, &[], options)
    }

    /// Like [`create`](Self::create), but rotating the file every `every` of plant time (see
    /// the docs of [`writer`](super)): `base` = `DIR/run.mcap` writes `DIR/run-000.mcap`,
    /// `DIR/run-001.mcap`, … and never `base` itself.
    pub fn create_split(
        base: &Path,
        meta: RunMetadata,
        scenario_toml: &str,
        when_full: WhenFull,
        every: Duration,
    ) -> Result<Self> {
        Self::create_for_run(
            base,
            meta,
            scenario_toml,
            &[],
            when_full,
            Some(every),
            Chunks::Zstd,
        )
    }

    /// A run's recorder: as [`create`](Self::create), or [`create_split`](Self::create_split)
    /// with `split`, with the chunks compressed as `chunks` says, and `extra` attached after
    /// the scenario in every file (e.g. the rig's calibration,
    /// [`RIG_CALIBRATION_ATTACHMENT`](crate::RIG_CALIBRATION_ATTACHMENT)).
    pub fn create_for_run(
        path: &Path,
        meta: RunMetadata,
        scenario_toml: &str,
        extra: &[Attachment],
        when_full: WhenFull,
        split: Option<Duration>,
        chunks: Chunks,
    ) -> Result<Self> {
        let batch = match when_full {
            WhenFull::Drop => BATCH,
            WhenFull::Wait => WAIT_BATCH,
        };
        let options = Options::new(DEFAULT_QUEUE_CAPACITY, when_full, batch, split, chunks);
        Self::create_with_options(path, meta, scenario_toml, extra, options)
    }

    pub(super) fn create_with_options(
        path: &Path,
        meta: RunMetadata,
        scenario_toml: &str,
        extra: &[Attachment],
        options: Options,
    ) -> Result<Self> {
        ensure!(
            options.capacity > 0,
            "recorder queue capacity must be at least 1"
        );
        let rotation = options.split.map(|every| {
            Rotation::new(
                path,
                every,
                meta.clone(),
                scenario_toml,
                extra,
                options.chunks,
            )
        });
        let (file_path, opened) = match &rotation {
            Some(r) => (r.path(), r.open()?),
            None => (
                path.to_owned(),
                open_file(path, meta, scenario_toml, extra, options.chunks)?,
            ),
        };
        let batch = options.batch.clamp(1, options.capacity);
        // Drop: the bound is in records (`queued`), so that the small batches of an idle
        // producer do not use up the queue; Wait: in batches, which the sender waits for.
        let slots = match options.when_full {
            WhenFull::Drop => options.capacity,
            WhenFull::Wait => options.capacity / batch,
        };
        let (tx, rx) = mpsc::sync_channel(slots);
        let queued = Arc::new(AtomicUsize::new(0));
        let failure = Arc::new(OnceLock::new());
        let handle = WriterThread::new(
            opened,
            file_path,
            rotation,
            rx,
            options.flush_interval,
            Arc::clone(&queued),
            Arc::clone(&failure),
        )
        .start(options.gate)?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(handle),
            dropped: 0,
            path: path.to_owned(),
            batch: Vec::with_capacity(batch),
            batch_len: batch,
            when_full: options.when_full,
            capacity: options.capacity,
            queued,
            failure,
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
            WhenFull::Drop => {
                let len = batch.len();
                if self.queued.load(Ordering::Acquire) + len > self.capacity {
                    return false;
                }
                self.queued.fetch_add(len, Ordering::AcqRel);
                let sent = tx.try_send(Batch::Records(batch)).is_ok();
                if !sent {
                    self.queued.fetch_sub(len, Ordering::AcqRel);
                }
                sent
            }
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

    /// The writer thread's first error (naming the file), as soon as it happened: after it
    /// nothing more is written, and every later record is dropped and counted.
    pub fn failure(&self) -> Option<&str> {
        self.failure.get().map(String::as_str)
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
            files: report.files,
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

#[cfg(test)]
impl Options {
    /// A test's options: a queue of `capacity` records, handed over one at a time, and the
    /// writer thread held at `gate` if there is one.
    pub(super) fn test(
        capacity: usize,
        when_full: WhenFull,
        flush_interval: Duration,
        gate: Option<Receiver<()>>,
    ) -> Self {
        Self {
            flush_interval,
            gate,
            ..Self::new(capacity, when_full, 1, None, Chunks::Zstd)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{SCENARIO, meta, push_all, records, scratch_dir};
    use crate::{read_counts, read_records};

    /// A recorder of `path` with a queue of 4 records, whose writer thread waits until the
    /// returned sender opens its gate (or hangs up).
    fn gated(path: &Path, when_full: WhenFull) -> (Recorder, mpsc::Sender<()>) {
        let (open, gate) = mpsc::channel();
        let options = Options::test(4, when_full, FLUSH_INTERVAL, Some(gate));
        let rec = Recorder::create_with_options(path, meta(), SCENARIO, &[], options).unwrap();
        (rec, open)
    }

    #[test]
    fn full_queue_counts_drops() {
        let dir = scratch_dir("full-queue");
        let path = dir.join("run.mcap");
        let (mut rec, open) = gated(&path, WhenFull::Drop);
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
        let (mut rec, open) = gated(&path, WhenFull::Wait);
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
        assert_eq!(read_records(&path).unwrap().len(), 250);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn recorder_can_move_to_another_thread() {
        fn assert_send<T: Send>() {}
        assert_send::<Recorder>();
    }
}
