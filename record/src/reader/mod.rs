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
mod check;
mod error;
mod footer;
mod head;
mod index;
mod metadata;
mod parallel;

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records;

use super::parse::Decoder;
use super::writer::LIBRARY;
pub use channels::ChannelInfo;
use channels::channels;
pub use check::Counts;
pub use error::ReadError;
use footer::Footer;
pub use footer::MAX_SUMMARY_BYTES;
pub use head::MAGIC;
use head::header_library;
pub(crate) use head::open_mcap;
use index::{Span, Summary, spans};
pub use metadata::{read_metadata, read_metadata_named, read_scenario};
pub use parallel::{read_counts, read_records};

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
}
