//! Records and files for the recording module's tests.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use link::{ForceCommand, Measurement, NO_COMMAND, PlantTruth, RunEvent, RunEventKind, Telemetry};
use mcap::records::MessageHeader;

use super::{
    CDR_LE_HEADER, MESSAGE_ENCODING, Record, Recorder, RunFile, RunMetadata, SCHEMA_ENCODING,
    Topic, WhenFull,
};

/// A fresh, empty directory for one test.
pub(crate) fn scratch_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("pendulum-hil-record-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub(crate) fn meta() -> RunMetadata {
    RunMetadata::from([
        ("scenario".to_owned(), "nominal".to_owned()),
        ("seed".to_owned(), "42".to_owned()),
        ("clock".to_owned(), "CLOCK_MONOTONIC".to_owned()),
    ])
}

pub(crate) const SCENARIO: &str = "name = \"nominal\"\nduration_s = 10.0\n";

/// Awkward f64s: bit-identical round trips must keep them exactly.
pub(crate) const ODD: [f64; 8] = [
    -0.0,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MIN_POSITIVE / 4.0, // subnormal
    f64::MAX,
    1.0e-300,
    -std::f64::consts::PI,
    0.1,
];

pub(crate) fn odd(i: u64, k: u64) -> f64 {
    if (i + k).is_multiple_of(9) {
        // A NaN with a payload (and sign) that must survive bit for bit.
        f64::from_bits(0xfff8_0000_0000_0000 | (i * 31 + k))
    } else {
        ODD[((i + k) % 8) as usize] * (1.0 + i as f64 * 1.0e-3)
    }
}

pub(crate) fn measurement(i: u64) -> Measurement {
    Measurement {
        seq: i,
        t_ns: i * 1_000_000,
        stamp_ns: 5_000_000_000 + i * 1_000_003,
        x: [odd(i, 0), odd(i, 1), odd(i, 2), odd(i, 3)],
        valid: (i % 16) as u32,
        skipped: 0,
        skipped_total: 0,
    }
}

pub(crate) fn truth(i: u64) -> PlantTruth {
    // Every other tick as from a rig that reports counts: signed, one of them invalid.
    let raw = i % 2 == 1;
    let k = i as i32;
    PlantTruth {
        seq: i,
        t_ns: i * 1_000_000,
        stamp_ns: 5_000_000_000 + i * 1_000_001,
        x: [odd(i, 4), odd(i, 5), odd(i, 6), odd(i, 7)],
        sensed: [odd(i, 8), odd(i, 9), odd(i, 10), odd(i, 11)],
        valid: 0b1111,
        flags: if raw { PlantTruth::RAW } else { 0 },
        n1: odd(i, 12),
        n2: odd(i, 13),
        u_applied: odd(i, 14),
        u_age_ns: 1_234 + i,
        command_seq: if i == 0 { NO_COMMAND } else { i - 1 },
        missed_cycles: i / 100,
        tick_lateness_ns: 17 * i,
        round_trip_ns: 900_000 + i,
        wake_ns: 40_000 + i,
        compute_ns: 20_000 + i,
        delivery_ns: 800_000 + i,
        network_ns: 0,
        missed_by_cause: [i / 400, i / 300, 0, i / 500, 0, i / 1000],
        raw_counts: if raw {
            [-4096 - k, 17 * k, i32::MIN + k, i32::MAX - k]
        } else {
            [0; 4]
        },
        raw_actuator: if raw { -300 - k } else { 0 },
        raw_rig_us: if raw {
            (u32::MAX - 1000).wrapping_add((i as u32).wrapping_mul(1000))
        } else {
            0
        },
        raw_valid: if raw { 0b1011 } else { 0 },
        _pad: 0,
    }
}

pub(crate) fn command(i: u64) -> ForceCommand {
    ForceCommand {
        seq: i,
        answers_seq: i,
        t_ns: i * 1_000_000,
        u: odd(i, 15),
        u_unsat: odd(i, 16),
        recv_stamp_ns: 5_000_100_000 + i * 1_000_000,
        send_stamp_ns: 5_000_150_000 + i * 1_000_000,
        flags: if i.is_multiple_of(5) {
            ForceCommand::MISSED
        } else {
            0
        },
        _pad: 0,
    }
}

pub(crate) fn telemetry(i: u64) -> Telemetry {
    Telemetry {
        seq: i,
        answers_seq: i,
        t_ns: i * 1_000_000,
        s1: odd(i, 17),
        s2: odd(i, 18),
        sigma1: odd(i, 19),
        sigma2: odd(i, 20),
        s_total: odd(i, 21),
        n1_hat: odd(i, 22),
        n2_hat: odd(i, 23),
        x_hat: [odd(i, 24), odd(i, 25), odd(i, 26), odd(i, 27)],
        ueq: odd(i, 28),
        usw: odd(i, 29),
        u: odd(i, 30),
        u_unsat: odd(i, 31),
        guard_active: (i % 2) as u32,
        _pad: 0,
        exec_ns: 20_000 + i,
    }
}

pub(crate) fn event(i: u64) -> RunEvent {
    let mut e = RunEvent::new(RunEventKind::MissedCycles, &format!("event {i}: überlauf"));
    e.seq = i;
    e.t_ns = i * 1_000_000;
    e.stamp_ns = 5_000_000_000 + i;
    e.code = (i % 7) as u32;
    e.value = i * 3;
    e
}

/// `n` records of each kind, interleaved as they would arrive; `seq` of the first is `base`.
pub(crate) fn records(n: u64, base: u64) -> Vec<Record> {
    let mut out = Vec::new();
    for i in base..base + n {
        let t = 6_000_000_000 + i * 1_000_000;
        out.push(Record::Measurement(measurement(i), t + 10));
        out.push(Record::Command(command(i), t + 20));
        out.push(Record::Telemetry(telemetry(i), t + 30));
        out.push(Record::Truth(truth(i), t + 40));
        out.push(Record::Event(event(i), t + 50));
    }
    out
}

/// Bit-level equality: the CDR encoding holds every field's bits (see `encoding_layout`).
pub(crate) fn same_bits(a: &Record, b: &Record) -> bool {
    let (mut ea, mut eb) = (Vec::new(), Vec::new());
    a.encode_into(&mut ea);
    b.encode_into(&mut eb);
    a.topic() == b.topic() && a.log_time_ns() == b.log_time_ns() && ea == eb
}

pub(crate) fn push_all(rec: &mut Recorder, records: &[Record]) {
    for r in records {
        // The default queue is far larger than these tests; a drop is a bug here.
        assert!(rec.push(*r), "record dropped");
    }
}

/// A fresh directory for one test, `name`, holding a finished recording of `n` ticks of every
/// topic: the directory, the file and its records.
pub(crate) fn recording(name: &str, n: u64) -> (PathBuf, PathBuf, Vec<Record>) {
    let dir = scratch_dir(name);
    let path = dir.join("run.mcap");
    let written = records(n, 0);
    let mut rec = Recorder::create(&path, meta(), SCENARIO, WhenFull::Wait).unwrap();
    push_all(&mut rec, &written);
    rec.finish().unwrap();
    (dir, path, written)
}

/// A [`recording`], opened: the directory and the file.
pub(crate) fn opened(name: &str, n: u64) -> (PathBuf, RunFile) {
    let (dir, path, _) = recording(name, n);
    let f = RunFile::open(&path).unwrap();
    (dir, f)
}

/// A copy of `path`, called `name` (beside it), with bit `bit` of byte `at` flipped.
pub(crate) fn flipped(path: &Path, at: u64, bit: u8, name: &str) -> PathBuf {
    let mut bytes = std::fs::read(path).unwrap();
    bytes[at as usize] ^= 1 << bit;
    let out = path.with_file_name(name);
    std::fs::write(&out, bytes).unwrap();
    out
}

/// Writes an MCAP file with the given channels: `(topic, schema name, schema text)`.
pub(crate) fn foreign(path: &Path, channels: &[(&str, &str, &str)]) {
    foreign_with(path, channels, mcap::WriteOptions::new());
}

/// [`foreign`] with the `mcap` writer's `options`.
pub(crate) fn foreign_with(
    path: &Path,
    channels: &[(&str, &str, &str)],
    options: mcap::WriteOptions,
) {
    let mut w = options
        .create(BufWriter::new(File::create(path).unwrap()))
        .unwrap();
    for (i, (topic, schema, text)) in channels.iter().enumerate() {
        let s = w
            .add_schema(schema, SCHEMA_ENCODING, text.as_bytes())
            .unwrap();
        let c = w
            .add_channel(s, topic, MESSAGE_ENCODING, &BTreeMap::new())
            .unwrap();
        let header = MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: i as u64,
            publish_time: i as u64,
        };
        let data = match Topic::from_name(topic) {
            Some(Topic::Measurement) => crate::encode(&Measurement::default()),
            Some(t) => {
                let mut out = Vec::new();
                records(1, 0)
                    .iter()
                    .find(|r| r.topic() == t)
                    .unwrap()
                    .encode_into(&mut out);
                out
            }
            None => vec![0, 1, 0, 0],
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
}

/// Every topic's name, schema name and schema text, as this build writes them.
pub(crate) fn our_channels() -> Vec<(String, &'static str, String)> {
    Topic::ALL
        .iter()
        .map(|t| (t.name().to_owned(), t.schema_name(), t.schema_text()))
        .collect()
}

/// `channels` (as [`our_channels`] gives them) as the `(topic, schema name, schema text)` that
/// [`foreign`] takes.
pub(crate) fn borrowed<'a>(
    channels: &'a [(String, &'static str, String)],
) -> Vec<(&'a str, &'a str, &'a str)> {
    channels
        .iter()
        .map(|(a, b, c)| (a.as_str(), *b, c.as_str()))
        .collect()
}

/// The CDR bytes of `e` in the layout of files written before the string text: its fields,
/// then the 96 NUL-padded bytes of its text.
pub(crate) fn legacy_event_bytes(e: &RunEvent) -> Vec<u8> {
    let mut b = CDR_LE_HEADER.to_vec();
    for v in [e.seq, e.t_ns, e.stamp_ns] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&e.kind.to_le_bytes());
    b.extend_from_slice(&e.code.to_le_bytes());
    b.extend_from_slice(&e.value.to_le_bytes());
    b.extend_from_slice(&e.text);
    b
}
