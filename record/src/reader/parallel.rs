//! Reading every record of a file ([`RunFile::for_each_with`]): its chunks read, hashed and
//! decoded on worker threads, and handed to the caller in file order.

use std::collections::BTreeMap;
use std::os::unix::fs::FileExt;
use std::path::Path;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};

use mcap::records::op;

use super::check::Counts;
use super::error::ReadError;
use super::run_file::RunFile;
use crate::parse::{self, RECORD_PREFIX, Scratch};
use crate::{Record, Topic};

impl RunFile {
    /// Reads every record and calls `f` with each, in file order, while the chunks are decoded
    /// on up to `workers` threads (0: one per core, at most 4). Returns the counts of what was
    /// decoded. Any damage is an error; `f` has then seen the records before the damaged chunk.
    pub fn for_each_with(
        &self,
        workers: usize,
        mut f: impl FnMut(&Record),
    ) -> Result<Counts, ReadError> {
        let workers = match workers {
            0 => std::thread::available_parallelism().map_or(2, |n| n.get().min(4)),
            n => n,
        }
        .clamp(1, self.spans.len().max(1));
        // Chunks read here; messages per topic in `check_what_was_read`.
        let mut counts = Counts {
            per_topic: Topic::ALL.into_iter().map(|t| (t, 0)).collect(),
            ..Counts::default()
        };
        let mut per_channel: BTreeMap<u16, u64> = BTreeMap::new();
        // The bytes before the first chunk (magic, header, run metadata, scenario attachment).
        let mut data_hasher = self.hash_range(0, self.first_span_start)?;
        // In flight at once: enough to keep every worker busy while the caller folds.
        let window = workers * 2;
        std::thread::scope(|scope| -> Result<(), ReadError> {
            let (job_tx, job_rx) = mpsc::sync_channel::<usize>(window);
            let job_rx = Arc::new(Mutex::new(job_rx));
            let (done_tx, done_rx) = mpsc::sync_channel::<(usize, ChunkResult)>(window);
            // Emptied record buffers go back to the workers, so that steady state allocates
            // nothing per chunk.
            let pool: Arc<Mutex<Vec<Vec<Record>>>> = Arc::default();
            for _ in 0..workers {
                let job_rx = Arc::clone(&job_rx);
                let done_tx = done_tx.clone();
                let pool = Arc::clone(&pool);
                scope.spawn(move || {
                    let mut bufs = Buffers::default();
                    loop {
                        let job = job_rx.lock().map_or(None, |rx| rx.recv().ok());
                        let Some(i) = job else { break };
                        let records = pool
                            .lock()
                            .ok()
                            .and_then(|mut p| p.pop())
                            .unwrap_or_default();
                        if done_tx
                            .send((i, self.read_span(i, &mut bufs, records)))
                            .is_err()
                        {
                            break;
                        }
                    }
                });
            }
            drop(done_tx);
            let mut next_job = 0;
            let queue = |next_job: &mut usize| {
                while *next_job < self.spans.len() && job_tx.try_send(*next_job).is_ok() {
                    *next_job += 1;
                }
            };
            queue(&mut next_job);
            let mut pending: BTreeMap<usize, ChunkResult> = BTreeMap::new();
            let mut next = 0;
            while next < self.spans.len() {
                let Ok((i, result)) = done_rx.recv() else {
                    break;
                };
                pending.insert(i, result);
                while let Some(result) = pending.remove(&next) {
                    let chunk = result?;
                    for r in &chunk.records {
                        f(r);
                    }
                    for (id, n) in chunk.per_channel {
                        *per_channel.entry(id).or_insert(0) += n;
                    }
                    data_hasher.combine(&chunk.hasher);
                    if chunk.zero_crc {
                        counts.zero_crc_chunks.push((next, self.spans[next].offset));
                    }
                    if let Ok(mut p) = pool.lock() {
                        p.push(chunk.records);
                    }
                    next += 1;
                    counts.chunks += 1;
                }
                queue(&mut next_job);
            }
            drop(job_tx);
            Ok(())
        })?;
        self.check_what_was_read(&data_hasher, &per_channel, counts)
    }

    /// [`for_each_with`](Self::for_each_with) on every core.
    pub fn for_each(&self, f: impl FnMut(&Record)) -> Result<Counts, ReadError> {
        self.for_each_with(0, f)
    }

    /// Every record, in file order.
    pub fn read_all(&self) -> Result<Vec<Record>, ReadError> {
        let mut out = Vec::new();
        self.for_each(|r| out.push(*r))?;
        Ok(out)
    }

    /// Reads, hashes and decodes chunk `i` into `records` (on a worker thread).
    fn read_span(&self, i: usize, bufs: &mut Buffers, mut records: Vec<Record>) -> ChunkResult {
        let span = self.spans[i];
        let chunk_error = |what: String| ReadError::Chunk {
            path: self.path.clone(),
            index: i,
            offset: span.offset,
            what,
        };
        let bytes = &mut bufs.file;
        bytes.clear();
        bytes.resize((span.end - span.offset) as usize, 0);
        self.file
            .read_exact_at(bytes, span.offset)
            .map_err(|source| ReadError::Io {
                path: self.path.clone(),
                what: "reading a chunk",
                source,
            })?;
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(bytes);
        let record = &bytes[..span.chunk_len as usize];
        let (opcode, body, rest) = parse::split_record(record).map_err(|e| chunk_error(e.0))?;
        if opcode != op::CHUNK || !rest.is_empty() {
            return Err(chunk_error(format!(
                "the index points at a record with opcode {opcode:#04x} of {} bytes, not at \
                 a chunk of {}",
                body.len() as u64 + RECORD_PREFIX,
                span.chunk_len
            )));
        }
        let chunk = parse::chunk(body).map_err(|e| chunk_error(e.0))?;
        let per_channel =
            parse::decode_chunk(&chunk, &self.decoders, &mut bufs.scratch, &mut records)
                .map_err(|e| chunk_error(e.0))?;
        Ok(ChunkOut {
            records,
            per_channel,
            hasher,
            zero_crc: chunk.uncompressed_crc == 0,
        })
    }

    /// The CRC hasher state over bytes `from..to`, read in pieces.
    fn hash_range(&self, from: u64, to: u64) -> Result<crc32fast::Hasher, ReadError> {
        let mut hasher = crc32fast::Hasher::new();
        let mut buf = vec![0; 1 << 16];
        let mut at = from;
        while at < to {
            let n = ((to - at) as usize).min(buf.len());
            self.file
                .read_exact_at(&mut buf[..n], at)
                .map_err(|source| ReadError::Io {
                    path: self.path.clone(),
                    what: "reading the data section",
                    source,
                })?;
            hasher.update(&buf[..n]);
            at += n as u64;
        }
        Ok(hasher)
    }
}

/// What a worker hands back for one chunk: its records in file order, its messages per
/// channel id (decoded or skipped), and the CRC state of its bytes and those up to the next.
struct ChunkOut {
    records: Vec<Record>,
    per_channel: BTreeMap<u16, u64>,
    hasher: crc32fast::Hasher,
    /// Its CRC is zero (not computed): its records were not checked by it.
    zero_crc: bool,
}

/// A worker's result for one chunk.
type ChunkResult = Result<ChunkOut, ReadError>;

/// A worker's reusable buffers.
#[derive(Default)]
struct Buffers {
    /// The chunk's bytes and those up to the next chunk.
    file: Vec<u8>,
    /// Decompression.
    scratch: Scratch,
}

/// Every record of a finished file, in file order.
pub fn read_records(path: &Path) -> Result<Vec<Record>, ReadError> {
    RunFile::open(path)?.read_all()
}

/// Messages decoded per topic (every pendulum-hil topic listed, possibly with 0). It reads the
/// whole file: the counts are what is there, not what the index says.
pub fn read_counts(path: &Path) -> Result<BTreeMap<String, u64>, ReadError> {
    Ok(RunFile::open(path)?.for_each(|_| {})?.by_name())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{SCENARIO, flipped, meta, opened, recording, same_bits};

    #[test]
    fn a_finished_file_reads_back_bit_for_bit_in_order() {
        let (dir, path, written) = recording("reader-ok", 3000);
        let f = RunFile::open(&path).unwrap();
        assert!(f.chunk_count() >= 1);
        for workers in [1, 2, 3] {
            let mut back = Vec::new();
            let counts = f.for_each_with(workers, |r| back.push(*r)).unwrap();
            assert_eq!(back.len(), written.len());
            assert!(back.iter().zip(&written).all(|(a, b)| same_bits(a, b)));
            assert!(counts.per_topic.values().all(|&n| n == 3000));
            assert_eq!(counts.other, 0);
        }
        assert_eq!(f.run_metadata().unwrap(), meta());
        assert_eq!(f.scenario_toml().unwrap(), SCENARIO);
        assert_eq!(f.stated_messages(), Some(15_000));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_flipped_bit_inside_a_chunk_is_an_error_naming_the_chunk() {
        // Measured before this reader: such a file read back without an error, with a changed
        // value.
        let (dir, f) = opened("reader-chunk", 2000);
        let span = *f.spans.last().unwrap();
        let i = f.spans.len() - 1;
        let mut errors = 0;
        // From past the chunk header (opcode, length, 36 bytes, "zstd", compressed size) to its end.
        // About 200 bytes spread over the chunk (a prime stride varies the bit and phase).
        let stride = (span.chunk_len / 200).max(1) | 1;
        for at in (span.offset + 9 + 48..span.offset + span.chunk_len).step_by(stride as usize) {
            let bad = flipped(f.path(), at, (at % 8) as u8, "chunk.mcap");
            let err = RunFile::open(&bad)
                .unwrap()
                .for_each(|_| {})
                .expect_err("a flipped bit is an error");
            match &err {
                ReadError::Chunk { index, offset, .. } => {
                    assert_eq!((*index, *offset), (i, span.offset), "{err}");
                    errors += 1;
                }
                // A bit that zstd ignores (a window size, padding) leaves the records and their
                // CRC intact: the data section's CRC still catches it.
                ReadError::DataCrc { .. } => {}
                other => panic!("{other}"),
            }
        }
        assert!(errors > 10);
        // Counts come from what was read, not from the summary.
        let bad = flipped(f.path(), span.offset + 200, 3, "chunk2.mcap");
        assert!(read_counts(&bad).is_err());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
