//! Reading a finished recording back: [`RunFile`], a reader that no damaged file can crash or
//! fool.
//!
//! Opening a file reads its footer and summary (the index), and checks them:
//! * the magic at both ends, and a footer of the one valid shape;
//! * the summary's CRC (pendulum-hil files always carry one; a file without it is refused, since
//!   nothing could then vouch for its index), then every record of the summary;
//! * the chunk index: chunks inside the data section, in order, not overlapping, each below
//!   [`MAX_CHUNK_BYTES`](crate::MAX_CHUNK_BYTES);
//! * the five channels of a pendulum-hil recording, each with the schema this build writes (or
//!   the earlier `RunEvent` layout, see [`codec`](super::codec)); a file of another program is
//!   an error that lists what it has.
//!
//! Reading its records ([`RunFile::for_each`]) then decodes the chunks on every core, in
//! parallel, and hands the records to the caller in file order. Each chunk's CRC is checked
//! (an error names the chunk), every length is bounded before anything is allocated
//! ([`parse`](super::parse)), and the CRC of the whole data section (stored in its `DataEnd`
//! record) is computed from the pieces the workers read, so a flipped bit anywhere in the file,
//! inside a chunk or between chunks, is an error. The counts it returns are those of the
//! messages actually decoded, and they must agree with the summary's statistics.
//!
//! A file cut short (no footer: the writer was killed) is refused with a pointer to
//! `monitor recover`, which scans it linearly ([`scan`](super::scan)).

mod channels;
mod error;
mod footer;
mod head;
mod index;
mod metadata;

use std::collections::BTreeMap;
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};

use mcap::records::{self, op};

use super::parse::{self, Decoder, RECORD_PREFIX, Scratch};
use super::writer::LIBRARY;
use super::{Record, Topic};
pub use channels::ChannelInfo;
use channels::channels;
pub use error::ReadError;
use footer::Footer;
pub use footer::MAX_SUMMARY_BYTES;
pub use head::MAGIC;
use head::header_library;
pub(crate) use head::open_mcap;
use index::{Span, Summary, spans};
pub use metadata::{read_metadata, read_metadata_named, read_scenario};

/// Messages read, per topic and in all.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counts {
    /// Messages decoded per topic (every topic present, possibly 0).
    pub per_topic: BTreeMap<Topic, u64>,
    /// Messages on channels this build does not know.
    pub other: u64,
    /// Chunks read.
    pub chunks: usize,
    /// The chunks read whose CRC is zero (MCAP's "not computed"), by position in the file
    /// (0 = first) and byte offset: nothing but the data section's CRC checked their bytes.
    pub zero_crc_chunks: Vec<(usize, u64)>,
}

impl Counts {
    /// Messages decoded per topic name (`/truth`, …).
    pub fn by_name(&self) -> BTreeMap<String, u64> {
        self.per_topic
            .iter()
            .map(|(t, n)| (t.name().to_owned(), *n))
            .collect()
    }

    /// All messages decoded.
    pub fn total(&self) -> u64 {
        self.per_topic.values().sum()
    }
}

/// An opened, checked recording; see the module docs.
#[derive(Debug)]
pub struct RunFile {
    path: PathBuf,
    file: File,
    channels: BTreeMap<u16, ChannelInfo>,
    decoders: Arc<BTreeMap<u16, Decoder>>,
    spans: Vec<Span>,
    first_span_start: u64,
    data_crc: u32,
    stated_total: Option<u64>,
    metadata: Vec<records::MetadataIndex>,
    attachments: Vec<records::AttachmentIndex>,
    /// The `library` of the file's header record, if it parses.
    library: Option<String>,
}

impl RunFile {
    /// Opens `path` and checks its footer, index and channels (see the module docs).
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let (file, len) = open_mcap(path)?;
        let footer = Footer::read(&file, len, path)?;
        let index = |what: String| ReadError::Index {
            path: path.to_owned(),
            what,
        };
        let summary = footer.summary(&file, path)?;
        // The DataEnd record just before the summary holds the data section's CRC.
        let (data_end, data_crc) = footer.data_end(&file, path)?;

        let parsed = Summary::parse(&summary).map_err(|e| index(e.0))?;
        let channels = channels(&parsed, path)?;
        let spans = spans(&parsed.chunks, data_end).map_err(|e| index(e.0))?;
        parsed
            .check_record_indexes(data_end)
            .map_err(|e| index(e.0))?;
        let library = header_library(&file, data_end);
        Ok(Self {
            path: path.to_owned(),
            file,
            library,
            decoders: Arc::new(channels.iter().map(|(id, c)| (*id, c.decoder)).collect()),
            channels,
            first_span_start: spans.first().map_or(data_end, |s| s.offset),
            spans,
            data_crc,
            stated_total: parsed.stats.as_ref().map(|s| s.message_count),
            metadata: parsed.metadata,
            attachments: parsed.attachments,
        })
    }

    fn index_error(&self, what: String) -> ReadError {
        ReadError::Index {
            path: self.path.clone(),
            what,
        }
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The channels by id.
    pub fn channels(&self) -> &BTreeMap<u16, ChannelInfo> {
        &self.channels
    }

    /// Number of chunks.
    pub fn chunk_count(&self) -> usize {
        self.spans.len()
    }

    /// The messages the summary's statistics count, if it has statistics.
    pub fn stated_messages(&self) -> Option<u64> {
        self.stated_total
    }

    /// The writer named in the file's header record (`pendulum-hil monitor 0.1.0; mcap-rs
    /// 0.26.0`), if the header parses.
    pub fn library(&self) -> Option<&str> {
        self.library.as_deref()
    }

    /// Whether this harness wrote the file (its header names [`LIBRARY`]): a writer that
    /// computes every CRC, so that a zero CRC in the file is a finding, not a writer's choice.
    pub fn written_by_this_harness(&self) -> bool {
        self.library().is_some_and(|l| l.starts_with(LIBRARY))
    }

    /// Whether the data section's CRC (in its `DataEnd` record) is zero: MCAP's "not
    /// computed", so that the bytes outside the chunks are unchecked, and a chunk's too when
    /// its own CRC is zero.
    pub fn data_crc_is_zero(&self) -> bool {
        self.data_crc == 0
    }

    /// What the file's CRCs leave unchecked, from [`data_crc_is_zero`](Self::data_crc_is_zero)
    /// and the zero chunk CRCs in `counts` (what [`for_each`](Self::for_each) returned); `None`
    /// when every CRC is there. In a file of this harness
    /// ([`written_by_this_harness`](Self::written_by_this_harness)), which computes every
    /// one, a zero CRC was put there after the file was written.
    pub fn unchecked(&self, counts: &Counts) -> Option<String> {
        let zero = &counts.zero_crc_chunks;
        if zero.is_empty() && !self.data_crc_is_zero() {
            return None;
        }
        let mut where_ = Vec::new();
        if !zero.is_empty() {
            let listed: Vec<String> = zero
                .iter()
                .take(5)
                .map(|(i, at)| format!("chunk {i} at byte {at}"))
                .collect();
            let more = zero.len() - listed.len();
            where_.push(format!(
                "{} of {} chunks ({}{})",
                zero.len(),
                counts.chunks,
                listed.join(", "),
                if more > 0 {
                    format!(", … and {more} more")
                } else {
                    String::new()
                }
            ));
        }
        if self.data_crc_is_zero() {
            where_.push("the data section (its DataEnd record)".to_owned());
        }
        let unchecked = match (self.data_crc_is_zero(), zero.is_empty()) {
            (true, true) => {
                "the bytes between the chunks (header, metadata, attachments, indexes) are \
                 checked by nothing"
            }
            (true, false) => {
                "those chunks and the bytes between the chunks are checked by nothing: a \
                 damaged byte there is read as data"
            }
            (false, _) => "the data section's CRC still checks every byte",
        };
        let who = if self.written_by_this_harness() {
            "which this harness's writer never leaves zero: the file was altered after it was \
             written"
                .to_owned()
        } else {
            format!(
                "as its writer ({}) may leave them (MCAP: not computed)",
                self.library().unwrap_or("unnamed")
            )
        };
        Some(format!(
            "{}: zero CRCs in {}, {who}; {unchecked}",
            self.path.display(),
            where_.join(" and ")
        ))
    }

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

    /// Checks the data section's CRC and the counts read against the summary's, and adds the
    /// messages per channel to `counts` by topic.
    fn check_what_was_read(
        &self,
        data_hasher: &crc32fast::Hasher,
        per_channel: &BTreeMap<u16, u64>,
        mut counts: Counts,
    ) -> Result<Counts, ReadError> {
        if data_hasher.clone().finalize() != self.data_crc && self.data_crc != 0 {
            return Err(ReadError::DataCrc {
                path: self.path.clone(),
                saved: self.data_crc,
                calculated: data_hasher.clone().finalize(),
            });
        }
        for (id, n) in per_channel {
            match self.channels.get(id).map(|c| c.decoder) {
                Some(Decoder::Current(t)) => *counts.per_topic.entry(t).or_insert(0) += n,
                Some(Decoder::LegacyEvents) => {
                    *counts.per_topic.entry(Topic::Events).or_insert(0) += n;
                }
                _ => counts.other += n,
            }
        }
        // What was read must be what the index says is there.
        let total: u64 = per_channel.values().sum();
        if let Some(stated) = self.stated_total
            && stated != total
        {
            return Err(self.index_error(format!(
                "its statistics count {stated} messages, but the chunks hold {total}"
            )));
        }
        for (id, c) in &self.channels {
            let read = per_channel.get(id).copied().unwrap_or(0);
            if let Some(stated) = c.stated_count
                && stated != read
            {
                return Err(self.index_error(format!(
                    "its statistics count {stated} messages on {}, but the chunks hold {read}",
                    c.topic
                )));
            }
        }
        Ok(counts)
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
    use crate::test_data::{
        SCENARIO, flipped, foreign_with, meta, our_channels, recording, same_bits, scratch_dir,
    };

    #[test]
    fn a_finished_file_reads_back_bit_for_bit_in_order() {
        let dir = scratch_dir("reader-ok");
        let (path, written) = recording(&dir, 3000);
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
        let dir = scratch_dir("reader-chunk");
        let (path, _) = recording(&dir, 2000);
        let f = RunFile::open(&path).unwrap();
        let span = *f.spans.last().unwrap();
        let i = f.spans.len() - 1;
        let mut errors = 0;
        // From past the chunk header (opcode, length, 36 bytes, "zstd", compressed size) to its end.
        // About 200 bytes spread over the chunk (a prime stride varies the bit and phase).
        let stride = (span.chunk_len / 200).max(1) | 1;
        for at in (span.offset + 9 + 48..span.offset + span.chunk_len).step_by(stride as usize) {
            let bad = flipped(&path, at, (at % 8) as u8, "chunk.mcap");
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
        let bad = flipped(&path, span.offset + 200, 3, "chunk2.mcap");
        assert!(read_counts(&bad).is_err());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_flipped_bit_between_chunks_or_in_metadata_is_an_error() {
        let dir = scratch_dir("reader-between");
        let (path, _) = recording(&dir, 2000);
        let f = RunFile::open(&path).unwrap();
        // The message index after the first chunk, and the run metadata before it: outside any
        // chunk CRC, but inside the data section's.
        let span = f.spans[0];
        let bad = flipped(&path, span.offset + span.chunk_len + 20, 0, "index.mcap");
        let err = RunFile::open(&bad).unwrap().for_each(|_| {}).unwrap_err();
        assert!(matches!(err, ReadError::DataCrc { .. }), "{err}");
        let m = &f.metadata[0];
        let bad = flipped(&path, m.offset + m.length - 3, 0, "meta.mcap");
        let bad_file = RunFile::open(&bad).unwrap();
        assert!(bad_file.for_each(|_| {}).is_err());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_zero_crc_is_a_finding_in_a_file_of_ours_and_a_writers_choice_in_anothers() {
        let dir = scratch_dir("reader-zero-crc");
        // Ours, intact: every CRC there.
        let (path, _) = recording(&dir, 3000);
        let f = RunFile::open(&path).unwrap();
        assert!(f.written_by_this_harness(), "{:?}", f.library());
        assert!(f.library().unwrap().starts_with("pendulum-hil monitor "));
        let counts = f.for_each(|_| {}).unwrap();
        assert!(counts.zero_crc_chunks.is_empty());
        assert!(!f.data_crc_is_zero());
        assert_eq!(f.unchecked(&counts), None);
        // Another writer that computes no chunk or data CRC (MCAP allows it): said, as its
        // writer's choice.
        let ours = our_channels();
        let all: Vec<(&str, &str, &str)> = ours
            .iter()
            .map(|(a, b, c)| (a.as_str(), *b, c.as_str()))
            .collect();
        let other = dir.join("no-crc.mcap");
        foreign_with(
            &other,
            &all,
            mcap::WriteOptions::new()
                .calculate_chunk_crcs(false)
                .calculate_data_section_crc(false),
        );
        let f = RunFile::open(&other).unwrap();
        assert!(!f.written_by_this_harness(), "{:?}", f.library());
        let counts = f.for_each(|_| {}).unwrap();
        assert_eq!(counts.zero_crc_chunks.len(), counts.chunks);
        assert!(f.data_crc_is_zero());
        let said = f.unchecked(&counts).unwrap();
        assert!(
            said.contains("zero CRCs in 1 of 1 chunks")
                && said.contains("may leave them")
                && said.contains("checked by nothing"),
            "{said}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_long_list_of_zero_crc_chunks_says_how_many_more_there_are() {
        let dir = scratch_dir("reader-zero-crc-list");
        let (path, _) = recording(&dir, 100);
        let f = RunFile::open(&path).unwrap();
        // 8 zero chunk CRCs: 5 named, 3 counted.
        let counts = Counts {
            chunks: 9,
            zero_crc_chunks: (0..8).map(|i| (i, 1000 * i as u64)).collect(),
            ..f.for_each(|_| {}).unwrap()
        };
        let said = f.unchecked(&counts).unwrap();
        assert!(
            said.contains(
                "8 of 9 chunks (chunk 0 at byte 0, chunk 1 at byte 1000, chunk 2 at byte 2000, \
                 chunk 3 at byte 3000, chunk 4 at byte 4000, … and 3 more)"
            ),
            "{said}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}
