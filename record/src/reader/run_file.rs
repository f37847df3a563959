//! [`RunFile`]: a recording opened, its head, footer, index and channels checked, and what the
//! index says about it (its chunks, its writer, its statistics).

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records;

use super::channels::{ChannelInfo, channels};
use super::error::ReadError;
use super::footer::Footer;
use super::head::{header_library, open_mcap};
use super::index::{Span, Summary, spans};
use crate::parse::Decoder;
use crate::writer::LIBRARY;

/// An opened, checked recording; see the docs of [`reader`](super).
#[derive(Debug)]
pub struct RunFile {
    pub(super) path: PathBuf,
    pub(super) file: File,
    pub(super) channels: BTreeMap<u16, ChannelInfo>,
    pub(super) decoders: Arc<BTreeMap<u16, Decoder>>,
    pub(super) spans: Vec<Span>,
    pub(super) first_span_start: u64,
    pub(super) data_crc: u32,
    pub(super) stated_total: Option<u64>,
    pub(super) metadata: Vec<records::MetadataIndex>,
    pub(super) attachments: Vec<records::AttachmentIndex>,
    /// The `library` of the file's header record, if it parses.
    pub(super) library: Option<String>,
}

impl RunFile {
    /// Opens `path` and checks its footer, index and channels (see the docs of
    /// [`reader`](super)).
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

    /// An error in the index of this file: `what`.
    pub(super) fn index_error(&self, what: String) -> ReadError {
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
