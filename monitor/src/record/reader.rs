//! Reading a recorded file back.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufReader, Read, Seek};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail, ensure};
use mcap::sans_io::{
    LinearReadEvent, LinearReader, LinearReaderOptions, SummaryReadEvent, SummaryReader,
    SummaryReaderOptions,
};

use super::{RUN_METADATA_NAME, Record, RunMetadata, SCENARIO_ATTACHMENT, SCHEMA_ENCODING, Topic};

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
    use crate::record::test_data::scratch_dir;
    use crate::record::{CdrMessage, MESSAGE_ENCODING};
    use link::Measurement;
    use mcap::records::MessageHeader;
    use std::io::BufWriter;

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
}
