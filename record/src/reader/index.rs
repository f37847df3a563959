//! The index: the records of the (CRC-checked) summary section, and every place in it bounded,
//! the chunks' ([`Span`]s: inside the data section, in order, not overlapping, each below
//! [`MAX_CHUNK_BYTES`]) and the metadata's and attachments'.

use std::collections::BTreeMap;

use mcap::records;

use crate::parse::{self, BadRecord, MAX_CHUNK_BYTES, MAX_RECORD_BYTES, RECORD_PREFIX};

/// A chunk's place in the file.
#[derive(Debug, Clone, Copy)]
pub(super) struct Span {
    /// Offset of the chunk record.
    pub(super) offset: u64,
    /// Length of the chunk record (opcode and length included).
    pub(super) chunk_len: u64,
    /// End of the bytes up to the next chunk (or the `DataEnd` record): message indexes and
    /// metadata records after the chunk are hashed by the same worker.
    pub(super) end: u64,
}

/// The records of a (CRC-checked) summary section.
pub(super) struct Summary {
    pub(super) schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    pub(super) channels: BTreeMap<u16, records::Channel>,
    pub(super) chunks: Vec<records::ChunkIndex>,
    pub(super) stats: Option<records::Statistics>,
    pub(super) metadata: Vec<records::MetadataIndex>,
    pub(super) attachments: Vec<records::AttachmentIndex>,
}

impl Summary {
    /// The records of `buf`, a summary section whose CRC matched.
    pub(super) fn parse(mut buf: &[u8]) -> Result<Self, BadRecord> {
        let mut s = Self {
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            chunks: Vec::new(),
            stats: None,
            metadata: Vec::new(),
            attachments: Vec::new(),
        };
        while !buf.is_empty() {
            let (opcode, body, rest) = parse::split_record(buf)?;
            buf = rest;
            // The summary's CRC matched: mcap's own parser is safe here.
            let record = mcap::parse_record(opcode, body)
                .map_err(|e| BadRecord(format!("a record with opcode {opcode:#04x}: {e}")))?;
            match record {
                records::Record::Schema { header, data } => {
                    s.schemas
                        .insert(header.id, (header.name, header.encoding, data.into_owned()));
                }
                records::Record::Channel(c) => {
                    s.channels.insert(c.id, c);
                }
                records::Record::ChunkIndex(c) => s.chunks.push(c),
                records::Record::Statistics(st) => s.stats = Some(st),
                records::Record::MetadataIndex(m) => s.metadata.push(m),
                records::Record::AttachmentIndex(a) => s.attachments.push(a),
                _ => {}
            }
        }
        Ok(s)
    }

    /// Checks that every metadata and attachment index points inside the data section, which
    /// ends at `data_end`.
    pub(super) fn check_record_indexes(&self, data_end: u64) -> Result<(), BadRecord> {
        for (offset, length) in self
            .metadata
            .iter()
            .map(|m| (m.offset, m.length))
            .chain(self.attachments.iter().map(|a| (a.offset, a.length)))
        {
            if offset < 8 || offset.saturating_add(length) > data_end {
                return Err(BadRecord(format!(
                    "a metadata or attachment index points at bytes {offset}..{}, outside the \
                     data",
                    offset.saturating_add(length)
                )));
            }
        }
        Ok(())
    }
}

/// The chunks' places, checked to lie in order inside the data section.
pub(super) fn spans(chunks: &[records::ChunkIndex], data_end: u64) -> Result<Vec<Span>, BadRecord> {
    let mut out: Vec<Span> = Vec::with_capacity(chunks.len());
    let mut sorted: Vec<&records::ChunkIndex> = chunks.iter().collect();
    sorted.sort_by_key(|c| c.chunk_start_offset);
    for c in sorted {
        let end = c.chunk_start_offset.saturating_add(c.chunk_length);
        if c.chunk_start_offset < 8 || end > data_end || c.chunk_length < RECORD_PREFIX {
            return Err(BadRecord(format!(
                "a chunk index points at bytes {}..{end}, outside the data section (8..{data_end})",
                c.chunk_start_offset
            )));
        }
        if c.chunk_length > MAX_CHUNK_BYTES || c.uncompressed_size > MAX_CHUNK_BYTES {
            return Err(BadRecord(format!(
                "a chunk of {} bytes ({} uncompressed), above the {MAX_CHUNK_BYTES}-byte limit",
                c.chunk_length, c.uncompressed_size
            )));
        }
        if let Some(prev) = out.last_mut() {
            if c.chunk_start_offset < prev.offset + prev.chunk_len {
                return Err(BadRecord(format!(
                    "chunks at bytes {} and {} overlap",
                    prev.offset, c.chunk_start_offset
                )));
            }
            prev.end = c.chunk_start_offset;
        }
        out.push(Span {
            offset: c.chunk_start_offset,
            chunk_len: c.chunk_length,
            end: data_end,
        });
    }
    // Each worker reads its chunk and what follows it; keep those reads bounded too.
    for s in &out {
        if s.end - s.offset > MAX_CHUNK_BYTES + MAX_RECORD_BYTES {
            return Err(BadRecord(format!(
                "{} bytes between the chunk at byte {} and the next, above the limit",
                s.end - s.offset,
                s.offset
            )));
        }
    }
    Ok(out)
}
