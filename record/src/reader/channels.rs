//! The channels of a file, each checked against this build's topics and schemas (or the
//! earlier `RunEvent` layout): [`ChannelInfo`], and how each channel's messages decode.

use std::collections::BTreeMap;
use std::path::Path;

use super::error::ReadError;
use super::index::Summary;
use crate::codec::{legacy_event_fields, schema_fields};
use crate::parse::Decoder;
use crate::{MESSAGE_ENCODING, SCHEMA_ENCODING, Topic};

/// One channel of the file.
#[derive(Debug, Clone)]
pub struct ChannelInfo {
    /// Topic name.
    pub topic: String,
    /// Schema name (empty without a schema).
    pub schema_name: String,
    /// How its messages decode.
    pub decoder: Decoder,
    /// Messages on it per the summary's statistics.
    pub stated_count: Option<u64>,
}

/// The channels, each checked against this build's topics and schemas.
pub(super) fn channels(s: &Summary, path: &Path) -> Result<BTreeMap<u16, ChannelInfo>, ReadError> {
    let layout = |what: String| ReadError::Layout {
        path: path.to_owned(),
        what,
    };
    let stated = |id: u16| {
        s.stats
            .as_ref()
            .map(|st| st.channel_message_counts.get(&id).copied().unwrap_or(0))
    };
    let mut out = BTreeMap::new();
    let mut seen: BTreeMap<Topic, u16> = BTreeMap::new();
    for (id, c) in &s.channels {
        let schema = s.schemas.get(&c.schema_id);
        let schema_name = schema.map(|(n, ..)| n.clone()).unwrap_or_default();
        let decoder = match Topic::from_name(&c.topic) {
            None => Decoder::Skip,
            Some(topic) => {
                let decoder = check_schema(topic, &c.message_encoding, schema)
                    .map_err(|e| layout(format!("channel {}: {e}", c.topic)))?;
                if let Some(other) = seen.insert(topic, *id) {
                    return Err(layout(format!(
                        "has two channels for {} (ids {other} and {id})",
                        c.topic
                    )));
                }
                decoder
            }
        };
        out.insert(
            *id,
            ChannelInfo {
                topic: c.topic.clone(),
                schema_name,
                decoder,
                stated_count: stated(*id),
            },
        );
    }
    let missing: Vec<&str> = Topic::ALL
        .iter()
        .filter(|t| !seen.contains_key(t))
        .map(|t| t.name())
        .collect();
    if seen.is_empty() {
        let have: Vec<&str> = out.values().map(|c| c.topic.as_str()).collect();
        return Err(layout(format!(
            "is not a pendulum-hil recording: it has none of the channels {} (it has: {}); \
             written by another program?",
            Topic::ALL.map(Topic::name).join(", "),
            if have.is_empty() {
                "no channel".to_owned()
            } else {
                have.join(", ")
            }
        )));
    }
    if !missing.is_empty() {
        return Err(layout(format!(
            "has no {} channel (a pendulum-hil recording has all of {})",
            missing.join(", "),
            Topic::ALL.map(Topic::name).join(", ")
        )));
    }
    Ok(out)
}

/// Checks that a channel's encodings and schema are the ones this build writes for `topic` (or
/// the earlier layout of `/events`), and says how to decode it.
fn check_schema(
    topic: Topic,
    message_encoding: &str,
    schema: Option<&(String, String, Vec<u8>)>,
) -> Result<Decoder, String> {
    if message_encoding != MESSAGE_ENCODING {
        return Err(format!(
            "message encoding {message_encoding:?}, not {MESSAGE_ENCODING:?}"
        ));
    }
    let Some((name, encoding, data)) = schema else {
        return Err("no schema".to_owned());
    };
    if encoding != SCHEMA_ENCODING || name != topic.schema_name() {
        return Err(format!(
            "schema {name} ({encoding}), not this build's {} ({SCHEMA_ENCODING})",
            topic.schema_name()
        ));
    }
    let text = String::from_utf8_lossy(data);
    let fields = schema_fields(&text);
    if fields == schema_fields(&topic.schema_text()) {
        return Ok(Decoder::Current(topic));
    }
    if topic == Topic::Events && fields == legacy_event_fields() {
        return Ok(Decoder::LegacyEvents);
    }
    Err(format!(
        "schema {name} has fields that differ from this build's (written with another payload \
         layout?):\n{text}"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{borrowed, foreign, legacy_event_bytes, our_channels, scratch_dir};
    use crate::{CdrMessage, Record, RunFile, read_records};
    use link::RunEvent;
    use mcap::records::MessageHeader;
    use std::fs::File;
    use std::io::BufWriter;

    #[test]
    fn another_programs_file_a_missing_channel_or_an_unknown_schema_is_refused() {
        let dir = scratch_dir("reader-foreign");
        let ours = our_channels();
        let all = borrowed(&ours);

        let other = dir.join("other.mcap");
        foreign(&other, &[("/imu", "sensor_msgs/msg/Imu", "float64 x\n")]);
        let e = RunFile::open(&other).unwrap_err().to_string();
        assert!(
            e.contains("is not a pendulum-hil recording") && e.contains("/imu"),
            "{e}"
        );

        let missing = dir.join("missing.mcap");
        foreign(&missing, &all[..4]);
        let e = RunFile::open(&missing).unwrap_err().to_string();
        assert!(e.contains("has no /events channel"), "{e}");

        let mut changed = all.clone();
        changed[0].2 = "uint64 seq\nfloat64 x\n";
        let layout = dir.join("layout.mcap");
        foreign(&layout, &changed);
        let e = RunFile::open(&layout).unwrap_err().to_string();
        assert!(
            e.contains("channel /measurement") && e.contains("differ"),
            "{e}"
        );

        let mut unknown = all.clone();
        unknown[1].1 = "pendulum_hil/msg/Nope";
        let schema = dir.join("schema.mcap");
        foreign(&schema, &unknown);
        let e = RunFile::open(&schema).unwrap_err().to_string();
        assert!(e.contains("pendulum_hil/msg/Nope"), "{e}");

        // A sixth channel of another program is read past and counted.
        let mut extra = all.clone();
        extra.push(("/camera", "foo/msg/Image", "uint8[] data\n"));
        let with_extra = dir.join("extra.mcap");
        foreign(&with_extra, &extra);
        let counts = RunFile::open(&with_extra)
            .unwrap()
            .for_each(|_| {})
            .unwrap();
        assert_eq!(counts.other, 1);
        assert_eq!(counts.per_topic[&Topic::Measurement], 1);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn files_with_the_earlier_event_layout_still_read() {
        let dir = scratch_dir("reader-legacy");
        let legacy_schema = legacy_event_fields().join("\n") + "\n";
        let mut chans = our_channels();
        chans[4].2 = legacy_schema;
        let path = dir.join("legacy.mcap");
        let mut w = mcap::Writer::new(BufWriter::new(File::create(&path).unwrap())).unwrap();
        let mut ids = Vec::new();
        for (topic, schema, text) in &chans {
            let s = w
                .add_schema(schema, SCHEMA_ENCODING, text.as_bytes())
                .unwrap();
            ids.push(
                w.add_channel(s, topic, MESSAGE_ENCODING, &BTreeMap::new())
                    .unwrap(),
            );
        }
        let e = RunEvent::new(link::RunEventKind::Stop, "plant stopped");
        let data = legacy_event_bytes(&e);
        let header = MessageHeader {
            channel_id: ids[4],
            sequence: 0,
            log_time: 5,
            publish_time: 5,
        };
        w.write_to_known_channel(&header, &data).unwrap();
        w.finish().unwrap();
        let back = read_records(&path).unwrap();
        assert_eq!(back, [Record::Event(e, 5)]);
        assert_eq!(
            RunFile::open(&path).unwrap().channels()[&ids[4]].decoder,
            Decoder::LegacyEvents
        );
        assert!(RunEvent::schema_text().contains("string text"));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
