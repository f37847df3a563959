//! The writer thread: it takes the [`Batch`]es of the queue, writes them to the file (rotating a
//! split recording), flushes about every [`FLUSH_INTERVAL`] and finishes the file at the end.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use mcap::records::Metadata;

use super::file::{McapWriter, close, message_header};
use super::rotation::Rotation;
use crate::{Record, RunMetadata, Topic};

/// What the writer thread is handed.
pub(super) enum Batch {
    /// Messages, in order.
    Records(Vec<Record>),
    /// A metadata record (name, key/values).
    Metadata(String, RunMetadata),
}

/// The writer thread ends the current chunk and flushes the file once this much time has passed
/// since the oldest unflushed message was written.
pub const FLUSH_INTERVAL: Duration = Duration::from_secs(1);

/// What the writer thread hands back.
pub(super) struct WriterReport {
    pub(super) counts: [u64; Topic::ALL.len()],
    pub(super) bytes: u64,
    pub(super) files: u32,
}

/// The file being written (`None` only after a rotation failed to open the next one).
fn open_writer(writer: &mut Option<McapWriter>) -> Result<&mut McapWriter> {
    writer
        .as_mut()
        .ok_or_else(|| anyhow!("no file open (the next split file could not be created)"))
}

/// The writer thread's state.
pub(super) struct WriterThread {
    /// The file being written; `None` only after a rotation failed to open the next one.
    writer: Option<McapWriter>,
    channels: [u16; Topic::ALL.len()],
    counts: [u64; Topic::ALL.len()],
    rx: Receiver<Batch>,
    flush_interval: Duration,
    buf: Vec<u8>,
    queued: Arc<AtomicUsize>,
    failure: Arc<OnceLock<String>>,
    /// The file being written.
    path: PathBuf,
    rotation: Option<Rotation>,
    /// Bytes of the split files already closed.
    closed_bytes: u64,
}

impl WriterThread {
    /// The writer thread's state on its first file, `opened` at `path`, reading `rx`.
    pub(super) fn new(
        opened: (McapWriter, [u16; Topic::ALL.len()]),
        path: PathBuf,
        rotation: Option<Rotation>,
        rx: Receiver<Batch>,
        flush_interval: Duration,
        queued: Arc<AtomicUsize>,
        failure: Arc<OnceLock<String>>,
    ) -> Self {
        let (writer, channels) = opened;
        Self {
            writer: Some(writer),
            channels,
            counts: [0; Topic::ALL.len()],
            rx,
            flush_interval,
            buf: Vec::with_capacity(256),
            queued,
            failure,
            path,
            rotation,
            closed_bytes: 0,
        }
    }

    /// Starts the thread, which waits at `gate` (if any) before it reads the queue.
    pub(super) fn start(
        self,
        gate: Option<Receiver<()>>,
    ) -> Result<JoinHandle<Result<WriterReport>>> {
        std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || self.run(gate))
            .context("starting the MCAP writer thread")
    }

    fn run(mut self, gate: Option<Receiver<()>>) -> Result<WriterReport> {
        if let Some(gate) = gate {
            // Either a message or a hang-up opens the gate.
            let _ = gate.recv();
        }
        let pumped = self.pump();
        if let Err(e) = &pumped {
            let _ = self
                .failure
                .set(format!("writing {}: {e:#}", self.path.display()));
            // Nothing more is read: every later push is dropped and counted.
            drop(std::mem::replace(&mut self.rx, mpsc::sync_channel(0).1));
        }
        // Always finish the file, also after an error (then the first error is reported).
        let mut writer = self.writer.take();
        let finished = writer
            .as_mut()
            .map(|w| w.finish().context("finishing the file"));
        pumped?;
        let bytes = match (writer, finished) {
            (Some(w), Some(finished)) => {
                finished?;
                close(w)?
            }
            _ => 0,
        };
        Ok(WriterReport {
            counts: self.counts,
            bytes: self.closed_bytes + bytes,
            files: self.rotation.as_ref().map_or(1, Rotation::files),
        })
    }

    /// Closes the file being written and starts the next split file, if `record` is the first
    /// `/truth` sample of the next period.
    fn rotate_before(&mut self, record: &Record) -> Result<()> {
        let Record::Truth(truth, _) = record else {
            return Ok(());
        };
        let Some(r) = self.rotation.as_mut() else {
            return Ok(());
        };
        if !r.advance(truth.t_ns) {
            return Ok(());
        }
        // The old file is finished and synced before the next one exists: a crash at any
        // moment leaves at most one unfinished file, the last.
        if let Some(mut old) = self.writer.take() {
            let closed = old
                .finish()
                .map_err(anyhow::Error::from)
                .and_then(|_| close(old));
            self.closed_bytes +=
                closed.with_context(|| format!("closing {}", self.path.display()))?;
        }
        self.path = r.path();
        let (writer, channels) = r.open()?;
        self.writer = Some(writer);
        self.channels = channels;
        Ok(())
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
                    self.queued.fetch_sub(records.len(), Ordering::AcqRel);
                    dirty_since.get_or_insert_with(Instant::now);
                }
                Ok(Batch::Metadata(name, metadata)) => {
                    open_writer(&mut self.writer)?
                        .write_metadata(&Metadata { name, metadata })
                        .context("writing a metadata record")?;
                    dirty_since.get_or_insert_with(Instant::now);
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Ok(()),
            }
            if dirty_since.is_some_and(|since| since.elapsed() >= self.flush_interval) {
                open_writer(&mut self.writer)?
                    .flush()
                    .context("flushing a chunk")?;
                dirty_since = None;
            }
        }
    }

    fn write(&mut self, record: &Record) -> Result<()> {
        self.rotate_before(record)?;
        let topic = record.topic();
        self.buf.clear();
        record.encode_into(&mut self.buf);
        let header = message_header(record, self.channels[topic.index()]);
        open_writer(&mut self.writer)?
            .write_to_known_channel(&header, &self.buf)
            .with_context(|| format!("writing a message to {}", topic.name()))?;
        self.counts[topic.index()] += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{SCENARIO, meta, push_all, records, scratch_dir};
    use crate::writer::recorder::Options;
    use crate::{Item, ReadError, Recorder, WhenFull, read_records, scan};

    #[test]
    fn flushed_chunks_are_readable_before_finish() {
        let dir = scratch_dir("flush");
        let path = dir.join("run.mcap");
        let options = Options::test(64, WhenFull::Drop, Duration::ZERO, None);
        let mut rec = Recorder::create_with_options(&path, meta(), SCENARIO, &[], options).unwrap();
        // An unfinished file is refused by the reader, with a pointer to `monitor recover`.
        let err = read_records(&path).unwrap_err();
        assert!(matches!(err, ReadError::Unfinished { .. }), "{err}");
        assert!(err.to_string().contains("monitor recover"), "{err}");
        // The scan finds the metadata and the attachment on disk before any message, then the
        // flushed messages, and says that the end is missing. Wait (generously; no timing is
        // asserted) for all 10.
        push_all(&mut rec, &records(2, 0));
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let (mut messages, mut meta_found, mut scenario_found) = (0, None, None);
            let end = scan(&path, |item| match item {
                Item::Message { .. } => messages += 1,
                Item::Metadata(name, map) => meta_found = Some((name.to_owned(), map.clone())),
                Item::Attachment(name, _, data) => {
                    scenario_found = Some((name.to_owned(), data.to_vec()));
                }
                _ => {}
            })
            .unwrap();
            assert_eq!(meta_found, Some(("run".to_owned(), meta())));
            assert_eq!(
                scenario_found,
                Some(("scenario.toml".to_owned(), SCENARIO.as_bytes().to_vec()))
            );
            if messages == 10 {
                assert!(!end.finished, "an unfinished file has no end");
                assert!(end.stopped.is_some());
                break;
            }
            assert!(Instant::now() < deadline, "flushed messages never appeared");
            std::thread::sleep(Duration::from_millis(20));
        }
        let stats = rec.finish().unwrap();
        assert_eq!(stats.total_messages(), 10);
        assert_eq!(read_records(&path).unwrap().len(), 10);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
