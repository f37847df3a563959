//! One MCAP file of a run as this harness writes it: its writer's options and name
//! ([`LIBRARY`]), the preamble before any message (run metadata, scenario attachment, the
//! caller's other attachments, every schema and channel), the message headers, and the file created, flushed and synced.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use anyhow::{Context, Result};
use link::PAYLOAD_VERSION;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment as McapAttachment, Compression, WriteOptions};

use super::sync_ahead::SyncAhead;
use crate::{
    Attachment, Chunks, MESSAGE_ENCODING, RUN_METADATA_NAME, Record, RunMetadata,
    SCENARIO_ATTACHMENT, SCENARIO_MEDIA_TYPE, SCHEMA_ENCODING, Topic,
};

/// How the header record of every file this harness writes names its writer (followed by the
/// version, and the `mcap` crate's identifier). The reader knows its files by it: a writer that
/// computes every CRC (chunks, data section, summary, attachments).
pub const LIBRARY: &str = "pendulum-hil monitor";

/// The `mcap` writer options of a run's file, with its chunks as `chunks` says (also what
/// `benches/mcap_write.rs` measures).
pub fn write_options(chunks: Chunks) -> WriteOptions {
    WriteOptions::new()
        .compression(match chunks {
            Chunks::Zstd => Some(Compression::Zstd),
            Chunks::None => None,
        })
        // Compress on the writer thread itself: no zstd worker threads on a 2-core HIL host.
        .compression_threads(0)
        .library(format!(
            "{LIBRARY} {}; {}",
            env!("CARGO_PKG_VERSION"),
            mcap::LIBRARY_IDENTIFIER
        ))
}

/// The MCAP message header of `record` on channel `channel_id` (also what
/// `benches/mcap_write.rs` writes).
pub fn message_header(record: &Record, channel_id: u16) -> MessageHeader {
    MessageHeader {
        channel_id,
        // MCAP sequences are u32: the low 32 bits of `seq` (documented in the module docs).
        sequence: record.seq() as u32,
        log_time: record.log_time_ns(),
        publish_time: record.publish_time_ns(),
    }
}

/// Adds every topic's schema and channel to `writer`; the channel ids, in the order of
/// [`Topic::ALL`] (also what `benches/mcap_write.rs` writes into).
pub fn add_topics<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
) -> mcap::McapResult<[u16; Topic::ALL.len()]> {
    let channel_meta =
        BTreeMap::from([("payload_version".to_owned(), PAYLOAD_VERSION.to_string())]);
    let mut channels = [0_u16; Topic::ALL.len()];
    for topic in Topic::ALL {
        let schema = writer.add_schema(
            topic.schema_name(),
            SCHEMA_ENCODING,
            topic.schema_text().as_bytes(),
        )?;
        channels[topic.index()] =
            writer.add_channel(schema, topic.name(), MESSAGE_ENCODING, &channel_meta)?;
    }
    Ok(channels)
}

pub(super) type McapWriter = mcap::Writer<BufWriter<SyncAhead>>;

/// Creates `path` and writes everything that precedes the messages (`path` is the caller's:
/// whatever it names, a device or a link, is written to).
pub(super) fn open_file(
    path: &Path,
    meta: RunMetadata,
    scenario_toml: &str,
    extra: &[Attachment],
    chunks: Chunks,
) -> Result<(McapWriter, [u16; Topic::ALL.len()])> {
    let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    start_file(file, meta, scenario_toml, extra, chunks)
        .with_context(|| format!("writing {}", path.display()))
}

/// Writes everything that precedes the messages and flushes it to the file: the run metadata,
/// the scenario attachment, then `extra` in its order, then the schemas and channels.
pub(super) fn start_file(
    file: File,
    meta: RunMetadata,
    scenario_toml: &str,
    extra: &[Attachment],
    chunks: Chunks,
) -> Result<(McapWriter, [u16; Topic::ALL.len()])> {
    let mut writer =
        write_options(chunks).create(BufWriter::with_capacity(1 << 18, SyncAhead::new(file)))?;
    writer.write_metadata(&Metadata {
        name: RUN_METADATA_NAME.to_owned(),
        metadata: meta,
    })?;
    writer.attach(&McapAttachment {
        log_time: 0,
        create_time: 0,
        name: SCENARIO_ATTACHMENT.to_owned(),
        media_type: SCENARIO_MEDIA_TYPE.to_owned(),
        data: Cow::Borrowed(scenario_toml.as_bytes()),
    })?;
    for a in extra {
        writer.attach(&McapAttachment {
            log_time: 0,
            create_time: 0,
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            data: Cow::Borrowed(&a.data),
        })?;
    }
    let channels = add_topics(&mut writer)?;
    writer.flush()?;
    Ok((writer, channels))
}

/// Flushes and syncs the file of a finished MCAP writer; returns its size.
pub(super) fn close(writer: McapWriter) -> Result<u64> {
    let mut out = writer.into_inner();
    out.flush().context("flushing")?;
    out.get_mut().finish().context("syncing")?;
    let file = &out.get_ref().file;
    file.sync_all().context("syncing")?;
    file.metadata()
        .context("reading the file size")
        .map(|m| m.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{SCENARIO, meta, push_all, records, same_bits, scratch_dir};
    use crate::{
        Item, Recorder, WhenFull, read_counts, read_metadata, read_records, read_scenario, scan,
    };

    #[test]
    fn round_trip_through_the_mcap_crate() {
        let dir = scratch_dir("round-trip");
        let path = dir.join("run.mcap");
        let written = records(300, 0);
        let mut rec = Recorder::create(&path, meta(), SCENARIO, WhenFull::Drop).unwrap();
        push_all(&mut rec, &written);
        let stats = rec.finish().unwrap();

        for topic in Topic::ALL {
            assert_eq!(stats.messages[topic.name()], 300, "{}", topic.name());
        }
        assert_eq!(stats.total_messages(), 1500);
        assert_eq!(stats.queue_dropped, 0);
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(stats.bytes, bytes.len() as u64);
        assert_eq!(read_counts(&path).unwrap(), stats.messages);

        // Summary: channels, schemas, encodings, counts, chunks, metadata, attachment.
        let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
        assert_eq!(summary.channels.len(), 5);
        for channel in summary.channels.values() {
            let topic = Topic::from_name(&channel.topic).expect("known topic");
            assert_eq!(channel.message_encoding, "cdr");
            assert_eq!(
                channel.metadata.get("payload_version"),
                Some(&PAYLOAD_VERSION.to_string())
            );
            let schema = channel.schema.as_ref().expect("schema");
            assert_eq!(schema.encoding, "ros2msg");
            assert_eq!(schema.name, topic.schema_name());
            assert_eq!(&*schema.data, topic.schema_text().as_bytes());
        }
        let stats_rec = summary.stats.as_ref().expect("statistics");
        assert_eq!(stats_rec.message_count, 1500);
        assert_eq!(stats_rec.metadata_count, 1);
        assert_eq!(stats_rec.attachment_count, 1);
        assert!(!summary.chunk_indexes.is_empty());
        assert!(
            summary
                .chunk_indexes
                .iter()
                .all(|c| c.compression == "zstd")
        );

        let [meta_index] = summary.metadata_indexes.as_slice() else {
            panic!("one metadata record expected");
        };
        let stored = mcap::read::metadata(&bytes, meta_index).unwrap();
        assert_eq!(stored.name, "run");
        assert_eq!(stored.metadata, meta());
        let [att_index] = summary.attachment_indexes.as_slice() else {
            panic!("one attachment expected");
        };
        let att = mcap::read::attachment(&bytes, att_index).unwrap();
        assert_eq!(att.name, "scenario.toml");
        assert_eq!(att.media_type, "application/toml");
        assert_eq!(&*att.data, SCENARIO.as_bytes());

        // Messages in order through the mcap crate, decoded with our decoder.
        let mut n = 0;
        for (m, w) in mcap::MessageStream::new(&bytes).unwrap().zip(&written) {
            let m = m.unwrap();
            let topic = Topic::from_name(&m.channel.topic).unwrap();
            assert_eq!(topic, w.topic());
            assert_eq!(m.log_time, w.log_time_ns());
            assert_eq!(m.publish_time, w.publish_time_ns());
            assert_eq!(u64::from(m.sequence), w.seq());
            let back = Record::decode(topic, m.log_time, &m.data).unwrap();
            assert!(same_bits(&back, w), "{back:?} != {w:?}");
            n += 1;
        }
        assert_eq!(n, written.len());

        // And through our own readers.
        let back: Vec<Record> = read_records(&path).unwrap();
        assert_eq!(back.len(), written.len());
        assert!(back.iter().zip(&written).all(|(a, b)| same_bits(a, b)));
        // PartialEq agrees wherever there is no NaN.
        for (a, b) in back.iter().zip(&written) {
            if !format!("{b:?}").contains("NaN") {
                assert_eq!(a, b);
            }
        }
        // The linear scan finds the same messages, and Telemetry's publish_time is its log_time.
        let mut scanned = Vec::new();
        let end = scan(&path, |item| {
            if let Item::Message {
                log_time,
                publish_time,
                ..
            } = item
            {
                scanned.push((log_time, publish_time));
            }
        })
        .unwrap();
        assert!(end.finished && end.stopped.is_none() && end.damaged.is_empty());
        assert_eq!(scanned.len(), written.len());
        assert_eq!(scanned[2].0, scanned[2].1);
        assert_eq!(read_metadata(&path).unwrap(), meta());
        assert_eq!(read_scenario(&path).unwrap(), SCENARIO);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn an_extra_attachment_follows_the_scenario_with_its_name_media_type_and_bytes() {
        let dir = scratch_dir("extra-attachment");
        let path = dir.join("run.mcap");
        // Not UTF-8 on purpose: the bytes are copied verbatim.
        let data = b"[actuator]\nunit = \"pwm\"\n\xff\x00".to_vec();
        let extra = Attachment {
            name: crate::RIG_CALIBRATION_ATTACHMENT.to_owned(),
            media_type: crate::RIG_CALIBRATION_MEDIA_TYPE.to_owned(),
            data: data.clone(),
        };
        let mut rec = Recorder::create_for_run(
            &path,
            meta(),
            SCENARIO,
            &[extra],
            WhenFull::Wait,
            None,
            Chunks::Zstd,
        )
        .unwrap();
        push_all(&mut rec, &records(10, 0));
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
        let stored: Vec<_> = summary
            .attachment_indexes
            .iter()
            .map(|i| mcap::read::attachment(&bytes, i).unwrap())
            .collect();
        let names: Vec<(&str, &str)> = stored
            .iter()
            .map(|a| (a.name.as_str(), a.media_type.as_str()))
            .collect();
        assert_eq!(
            names,
            [
                ("scenario.toml", "application/toml"),
                ("rig.toml", "application/toml")
            ]
        );
        assert_eq!(&*stored[1].data, &data[..]);
        assert_eq!(
            crate::read_attachment(&path, "rig.toml").unwrap(),
            Some(data)
        );
        assert_eq!(crate::read_attachment(&path, "none.toml").unwrap(), None);
        assert_eq!(read_scenario(&path).unwrap(), SCENARIO);
    }

    #[test]
    fn create_errors_name_the_file() {
        let path = Path::new("/nonexistent-dir-for-pendulum-hil/run.mcap");
        let err = Recorder::create(path, meta(), SCENARIO, WhenFull::Drop).err();
        let err = format!("{:#}", err.unwrap());
        assert!(
            err.contains(&format!("creating {}", path.display())),
            "{err}"
        );
        // /dev/full takes the open but refuses the first flush.
        let err = Recorder::create(Path::new("/dev/full"), meta(), SCENARIO, WhenFull::Drop).err();
        let err = format!("{:#}", err.unwrap());
        assert!(err.contains("writing /dev/full"), "{err}");
    }
}
