//! What the live view serves, channel by channel: the run's five links with the schema and the
//! CDR bytes of their channels in `run.mcap`, its events as `foxglove.Log` messages, a timing
//! summary once a second and the live status (JSON).

use foxglove::Encode;
use foxglove::schemas::{Log, Timestamp, log::Level as LogLevel};
use foxglove::ws_protocol::schema::Schema;
use foxglove::ws_protocol::server::{Advertise, Channel};
use record::{Record, Topic};

/// A channel's id on the wire.
pub type ChannelId = u64;

/// The `foxglove.Log` channel: every event of the run, as the Log panel shows them.
pub const LOG: ChannelId = 101;
/// The timing summary, once a second (JSON; see `supervise`'s live view for its fields).
pub const TIMING: ChannelId = 102;
/// The live status, once a second, and the verdict at the end (JSON).
pub const STATUS: ChannelId = 103;

/// The topic of the log channel.
pub const LOG_TOPIC: &str = "/log";
/// The topic of the timing channel.
pub const TIMING_TOPIC: &str = "/timing";
/// The topic of the status channel.
pub const STATUS_TOPIC: &str = "/status";

/// The id of a link's channel: its [`Topic::index`] + 1, as its channel id in `run.mcap` is.
pub fn topic_channel(topic: Topic) -> ChannelId {
    topic.index() as u64 + 1
}

/// Every channel served, in id order: the five links, then the log, the timing and the status.
///
/// # Panics
/// Never: the schemas are the crate's own (tested).
pub fn advertise() -> Advertise<'static> {
    let mut channels: Vec<Channel<'static>> = Topic::ALL
        .iter()
        .map(|&t| Channel {
            id: topic_channel(t),
            topic: t.name().into(),
            encoding: "cdr".into(),
            schema_name: t.schema_name().into(),
            schema_encoding: Some("ros2msg".into()),
            schema: t.schema_text().into(),
            metadata: std::collections::BTreeMap::new(),
        })
        .collect();
    let log = Log::get_schema().expect("foxglove.Log has a schema");
    channels.push(
        Channel::builder(LOG, LOG_TOPIC, Log::get_message_encoding())
            .with_schema(Schema::new(log.name, log.encoding, log.data.into_owned()))
            .build()
            .expect("foxglove.Log's protobuf schema encodes"),
    );
    for (id, topic, name, schema) in [
        (TIMING, TIMING_TOPIC, "pendulum_hil.Timing", TIMING_SCHEMA),
        (STATUS, STATUS_TOPIC, "pendulum_hil.Status", STATUS_SCHEMA),
    ] {
        channels.push(
            Channel::builder(id, topic, "json")
                .with_schema(Schema::new(name, "jsonschema", schema.as_bytes()))
                .build()
                .expect("a JSON schema is UTF-8"),
        );
    }
    Advertise::new(channels)
}

/// How grave a log message is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Ordinary: a start, a stop, a process ready, a parameter change.
    Info,
    /// Worth a look: missed cycles, a stall.
    Warning,
    /// A fault or a safety trip.
    Error,
}

/// One `foxglove.Log` message, protobuf-encoded: `text` from `name` at `stamp_ns`.
///
/// # Panics
/// Never: encoding into a `Vec` cannot run out of room.
pub fn encode_log(stamp_ns: u64, level: Level, name: &str, text: &str) -> Vec<u8> {
    let log = Log {
        timestamp: Some(Timestamp::new(
            u32::try_from(stamp_ns / 1_000_000_000).unwrap_or(u32::MAX),
            (stamp_ns % 1_000_000_000) as u32,
        )),
        level: match level {
            Level::Info => LogLevel::Info,
            Level::Warning => LogLevel::Warning,
            Level::Error => LogLevel::Error,
        } as i32,
        message: text.to_owned(),
        name: name.to_owned(),
        file: String::new(),
        line: 0,
    };
    let mut out = Vec::with_capacity(64 + text.len());
    log.encode(&mut out).expect("a Vec grows");
    out
}

/// A record's CDR bytes, exactly as `run.mcap` holds them.
pub fn encode_record(r: &Record) -> Vec<u8> {
    let mut out = Vec::with_capacity(256);
    r.encode_into(&mut out);
    out
}

const TIMING_SCHEMA: &str = r#"{
  "title": "pendulum_hil.Timing",
  "description": "The loop's timing over the last second and the run so far: percentiles in microseconds, missed cycles by cause.",
  "type": "object",
  "properties": {
    "t_s": {"type": "number", "description": "plant time at the end of the interval [s]"},
    "interval": {"type": "object", "description": "per series: p50, p99, p99_9, max [us] over the interval, and count"},
    "run": {"type": "object", "description": "the same over the run so far"},
    "missed": {"type": "object", "description": "missed cycles by cause, the run so far"}
  }
}"#;

const STATUS_SCHEMA: &str = r#"{
  "title": "pendulum_hil.Status",
  "description": "The run's live status once a second, and at the end its verdict.",
  "type": "object",
  "properties": {
    "phase": {"type": "string", "description": "running, or ended"},
    "t_s": {"type": "number"},
    "line": {"type": "string", "description": "the status line the terminal shows"},
    "verdict": {"type": "object", "description": "at the end: the verdict and the rules that failed"}
  }
}"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_channel_has_a_distinct_id_and_topic_and_a_schema() {
        let a = advertise();
        let mut ids: Vec<_> = a.channels.iter().map(|c| c.id).collect();
        ids.dedup();
        assert_eq!(ids.len(), Topic::ALL.len() + 3);
        for c in &a.channels {
            assert!(!c.schema.is_empty(), "{}", c.topic);
            assert!(c.schema_encoding.is_some(), "{}", c.topic);
        }
        assert_eq!(a.channels[0].topic, Topic::ALL[0].name());
    }

    #[test]
    fn a_log_message_decodes_as_foxglove_log() {
        use foxglove::Decode;
        let bytes = encode_log(1_500_000_000, Level::Error, "plant", "trip: fallen");
        let log = Log::decode(bytes.as_slice()).unwrap();
        assert_eq!(log.message, "trip: fallen");
        assert_eq!(log.level, LogLevel::Error as i32);
        assert_eq!(log.name, "plant");
    }
}
