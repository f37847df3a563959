//! [`Rebuilder`]: a new, finished and indexed MCAP file written from the pieces of another, for
//! `monitor recover` ([`rebuild`](crate::rebuild) feeds it what a scan finds).

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions};
use serde::Serialize;

use super::file::{LIBRARY, McapWriter};
use super::sync_ahead::SyncAhead;

/// Writes a new, finished and indexed MCAP file from the pieces of another (the schemas,
/// channels, messages, metadata and attachments a [`scan`](crate::scan) finds), keeping every
/// message's bytes and header as they were. `monitor recover` is built on it.
pub struct Rebuilder {
    writer: McapWriter,
    path: PathBuf,
    /// Old schema id → new.
    schemas: BTreeMap<u16, u16>,
    /// Old channel id → new id and topic.
    channels: BTreeMap<u16, (u16, String)>,
    /// What was written.
    stats: RebuildStats,
}

/// What [`Rebuilder::finish`] wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RebuildStats {
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
    /// Messages skipped because their channel was never declared before them.
    pub orphans: u64,
    /// Metadata records written.
    pub metadata: u64,
    /// Attachments written.
    pub attachments: u64,
    /// Size of the new file [bytes].
    pub bytes: u64,
}

impl RebuildStats {
    /// Messages written over all topics.
    pub fn total_messages(&self) -> u64 {
        self.messages.values().sum()
    }
}

impl Rebuilder {
    /// Creates `path` (which must not exist yet, so that nothing is overwritten by mistake).
    pub fn create(path: &Path) -> Result<Self> {
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(path)
            .with_context(|| format!("creating {}", path.display()))?;
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get() as u32);
        let writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_threads(threads)
            .library(format!(
                "{LIBRARY} {} (recover); {}",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .create(BufWriter::with_capacity(1 << 18, SyncAhead::new(file)))
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(Self {
            writer,
            path: path.to_owned(),
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            stats: RebuildStats::default(),
        })
    }

    /// Adds a schema (the first definition of an id wins).
    pub fn schema(&mut self, id: u16, name: &str, encoding: &str, data: &[u8]) -> Result<()> {
        if !self.schemas.contains_key(&id) {
            let new = self.writer.add_schema(name, encoding, data)?;
            self.schemas.insert(id, new);
        }
        Ok(())
    }

    /// Adds a channel (the first definition of an id wins; its schema must come first).
    pub fn channel(
        &mut self,
        id: u16,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<()> {
        if self.channels.contains_key(&id) {
            return Ok(());
        }
        let schema = match schema_id {
            0 => 0,
            s => *self.schemas.get(&s).ok_or_else(|| {
                anyhow!("channel {topic} names schema {s}, which was not declared before it")
            })?,
        };
        let new = self
            .writer
            .add_channel(schema, topic, message_encoding, metadata)?;
        self.channels.insert(id, (new, topic.to_owned()));
        self.stats.messages.entry(topic.to_owned()).or_insert(0);
        Ok(())
    }

    /// Writes a message as it was; one on an undeclared channel is counted and skipped.
    pub fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<()> {
        let Some((id, topic)) = self.channels.get(&header.channel_id) else {
            self.stats.orphans += 1;
            return Ok(());
        };
        let h = MessageHeader {
            channel_id: *id,
            ..*header
        };
        self.writer.write_to_known_channel(&h, data)?;
        if let Some(n) = self.stats.messages.get_mut(topic) {
            *n += 1;
        }
        Ok(())
    }

    /// Writes a metadata record.
    pub fn metadata(&mut self, name: &str, metadata: &BTreeMap<String, String>) -> Result<()> {
        self.writer.write_metadata(&Metadata {
            name: name.to_owned(),
            metadata: metadata.clone(),
        })?;
        self.stats.metadata += 1;
        Ok(())
    }

    /// Writes an attachment (its times are not known to the scan: 0, as the monitor writes
    /// them).
    pub fn attachment(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<()> {
        self.writer.attach(&Attachment {
            log_time: 0,
            create_time: 0,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data: Cow::Borrowed(data),
        })?;
        self.stats.attachments += 1;
        Ok(())
    }

    /// Finishes the file (summary, indexes, footer), syncs it and says what was written.
    pub fn finish(mut self) -> Result<RebuildStats> {
        let context = || format!("writing {}", self.path.display());
        self.writer.finish().with_context(context)?;
        let mut out = self.writer.into_inner();
        out.flush().with_context(context)?;
        out.get_mut().finish().with_context(context)?;
        let file = &out.get_ref().file;
        file.sync_all().with_context(context)?;
        self.stats.bytes = file.metadata().with_context(context)?.len();
        Ok(self.stats)
    }
}
