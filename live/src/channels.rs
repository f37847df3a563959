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
        (TIMING, TIMING_TOPIC, "pendulum_hil.Timing", timing_schema()),
        (STATUS, STATUS_TOPIC, "pendulum_hil.Status", status_schema()),
    ] {
        channels.push(
            Channel::builder(id, topic, "json")
                .with_schema(Schema::new(name, "jsonschema", schema.into_bytes()))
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

/// The timing series of [`TIMING_TOPIC`], as `observe::timing::Timer` names them.
pub const TIMING_SERIES: [&str; 7] = [
    "tick_lateness",
    "round_trip",
    "wake",
    "compute",
    "delivery",
    "network",
    "controller_exec",
];

/// The causes of a missed cycle, as `common::round_trip::Cause` names them.
pub const MISS_CAUSES: [&str; 6] = [
    "late_release",
    "wake",
    "compute",
    "delivery",
    "network",
    "unanswered",
];

fn number(description: &str) -> serde_json::Value {
    serde_json::json!({"type": "number", "description": description})
}

/// An object with `fields`, every one declared: Foxglove's JSON-schema reader walks each
/// object's `properties` and drops a channel whose object has none.
fn object(description: &str, fields: &[(&str, serde_json::Value)]) -> serde_json::Value {
    let properties: serde_json::Map<String, serde_json::Value> = fields
        .iter()
        .map(|(k, v)| ((*k).to_owned(), v.clone()))
        .collect();
    serde_json::json!({"type": "object", "description": description, "properties": properties})
}

/// The JSON schema of [`TIMING_TOPIC`]'s messages.
pub fn timing_schema() -> String {
    let quantiles = object(
        "microseconds",
        &[
            ("p50", number("median [us]")),
            ("p99", number("99th percentile [us]")),
            ("p99_9", number("99.9th percentile [us]")),
            ("max", number("largest [us]")),
            ("count", number("values")),
        ],
    );
    let series = |what: &str| -> serde_json::Value {
        let fields: Vec<(&str, serde_json::Value)> = TIMING_SERIES
            .iter()
            .map(|s| (*s, quantiles.clone()))
            .collect();
        object(what, &fields)
    };
    let causes: Vec<(&str, serde_json::Value)> = MISS_CAUSES
        .iter()
        .map(|c| (*c, number("missed cycles of this cause")))
        .collect();
    let mut schema = object(
        "The loop's timing over the last second and the run so far, and the missed cycles.",
        &[
            ("t_s", number("plant time [s]")),
            ("tick", number("the newest tick")),
            ("interval", series("over the last second")),
            ("run", series("over the run so far")),
            ("missed", number("missed cycles so far")),
            (
                "missed_by_cause",
                object(
                    "missed cycles by cause (real time; absent in lockstep)",
                    &causes,
                ),
            ),
        ],
    );
    schema["title"] = "pendulum_hil.Timing".into();
    schema.to_string()
}

/// The JSON schema of [`STATUS_TOPIC`]'s messages.
pub fn status_schema() -> String {
    let mut schema = object(
        "The run's live status once a second, and at the end its verdict.",
        &[
            (
                "phase",
                serde_json::json!({"type": "string", "description": "running, or ended"}),
            ),
            ("tick", number("the newest tick")),
            ("t_s", number("plant time [s]")),
            (
                "line",
                serde_json::json!({"type": "string", "description": "the status line"}),
            ),
            ("missed", number("missed cycles so far")),
            ("lost", number("samples lost so far")),
            (
                "verdict",
                object(
                    "at the end",
                    &[
                        ("held", serde_json::json!({"type": "boolean"})),
                        ("stable", serde_json::json!({"type": "boolean"})),
                        (
                            "broken",
                            serde_json::json!({"type": "array", "items": {"type": "string"}}),
                        ),
                    ],
                ),
            ),
        ],
    );
    schema["title"] = "pendulum_hil.Status".into();
    schema.to_string()
}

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

    /// Every object of a JSON schema declares its properties (Foxglove drops the channel
    /// otherwise).
    fn every_object_has_properties(v: &serde_json::Value, path: &str) {
        if v["type"] == "object" {
            let props = v["properties"]
                .as_object()
                .unwrap_or_else(|| panic!("{path}: an object without properties"));
            for (k, p) in props {
                every_object_has_properties(p, &format!("{path}.{k}"));
            }
        }
    }

    #[test]
    fn the_json_channels_schemas_declare_every_object_s_fields() {
        for s in [timing_schema(), status_schema()] {
            let v: serde_json::Value = serde_json::from_str(&s).unwrap();
            every_object_has_properties(&v, "");
        }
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
