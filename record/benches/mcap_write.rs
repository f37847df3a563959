//! What the MCAP writer costs a lockstep step: the four messages a step records (`/measurement`,
//! `/truth`, `/command`, `/telemetry`), encoded as the monitor encodes them
//! ([`Record::encode_into`]) and written by the `mcap` crate into memory, so that no disk and no
//! page cache is in the number.
//!
//! * `encode only`: the CDR encoding alone, the floor of any writer;
//! * `lockstep run`: the options `monitor run --clock lockstep` writes with
//!   ([`write_options`]: chunks, stored uncompressed, chunk CRCs, message indexes);
//! * one option changed at a time: no chunk CRCs, no message indexes, no chunks at all, zstd
//!   chunks (the real-time default);
//! * `one message per 256 steps`: the same bytes, a batch of 256 steps per channel as one
//!   message. The recording format does not do this (a message is one sample, which is what
//!   `monitor analyze`, Foxglove and `mcap cat` read); it shows what such a format would save.
//!
//! Throughput is in steps. Run with `cargo bench -p monitor --bench mcap_write`; the numbers
//! are in BENCHMARKS.md.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::io::Cursor;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use link::{ForceCommand, Measurement, PlantTruth, Telemetry};
use mcap::WriteOptions;
use mcap::records::MessageHeader;
use pendulum_record::{Chunks, Record, Topic, add_topics, message_header, write_options};

/// Steps written per iteration: enough that opening and finishing the file are a small part.
const STEPS: u64 = 10_000;

/// Steps per message in the batched variant.
const PER_MESSAGE: usize = 256;

/// The four records of step `i`, with values that change from step to step.
fn step(i: u64) -> [Record; 4] {
    let f = |k: u64| (i as f64 * 1.0e-3 + k as f64).sin();
    let x = [f(0), f(1), f(2), f(3)];
    let t_ns = i * 1_000_000;
    let recv = 5_000_000_000 + i * 4_000;
    [
        Record::Measurement(
            Measurement {
                seq: i,
                t_ns,
                stamp_ns: recv - 900,
                x,
                valid: 0b1111,
                ..Default::default()
            },
            recv,
        ),
        Record::Truth(
            PlantTruth {
                seq: i,
                t_ns,
                stamp_ns: recv - 800,
                x,
                sensed: x,
                valid: 0b1111,
                n1: f(4),
                n2: f(5),
                u_applied: f(6),
                command_seq: i.saturating_sub(1),
                round_trip_ns: 1_700 + i % 97,
                ..Default::default()
            },
            recv + 10,
        ),
        Record::Command(
            ForceCommand {
                seq: i,
                answers_seq: i,
                t_ns,
                u: f(6),
                u_unsat: f(7),
                recv_stamp_ns: recv - 500,
                send_stamp_ns: recv - 300,
                ..Default::default()
            },
            recv + 20,
        ),
        Record::Telemetry(
            Telemetry {
                seq: i,
                answers_seq: i,
                t_ns,
                s1: f(8),
                s2: f(9),
                sigma1: f(10),
                sigma2: f(11),
                s_total: f(12),
                n1_hat: f(13),
                n2_hat: f(14),
                x_hat: x,
                ueq: f(15),
                usw: f(16),
                u: f(6),
                u_unsat: f(7),
                exec_ns: 300 + i % 31,
                ..Default::default()
            },
            recv + 30,
        ),
    ]
}

/// A writer into memory with every topic's schema and channel, as a run's file has them; the
/// channel ids by topic name.
fn open(options: WriteOptions) -> (mcap::Writer<Cursor<Vec<u8>>>, BTreeMap<&'static str, u16>) {
    let bytes = Vec::with_capacity(8 << 20);
    let mut writer = options.create(Cursor::new(bytes)).unwrap();
    let ids = add_topics(&mut writer).unwrap();
    let channels = Topic::ALL.iter().map(|t| t.name()).zip(ids).collect();
    (writer, channels)
}

/// Writes `records` one message each, as the monitor's writer thread does.
fn write_each(options: WriteOptions, records: &[Record]) -> usize {
    let (mut writer, channels) = open(options);
    let mut buf = Vec::with_capacity(512);
    for record in records {
        buf.clear();
        record.encode_into(&mut buf);
        let header = message_header(record, channels[record.topic().name()]);
        writer.write_to_known_channel(&header, &buf).unwrap();
    }
    writer.finish().unwrap();
    writer.into_inner().into_inner().len()
}

/// Writes the same encoded bytes, [`PER_MESSAGE`] steps of a channel per message.
fn write_batched(records: &[Record]) -> usize {
    let (mut writer, channels) = open(lockstep_options());
    let mut batches: [Vec<u8>; 4] = Default::default();
    for (n, steps) in records.chunks(4 * PER_MESSAGE).enumerate() {
        for batch in &mut batches {
            batch.clear();
        }
        for (k, record) in steps.iter().enumerate() {
            record.encode_into(&mut batches[k % 4]);
        }
        for (k, batch) in batches.iter().enumerate() {
            let first = &steps[k];
            let header = MessageHeader {
                channel_id: channels[first.topic().name()],
                sequence: n as u32,
                log_time: first.log_time_ns(),
                publish_time: first.publish_time_ns(),
            };
            writer.write_to_known_channel(&header, batch).unwrap();
        }
    }
    writer.finish().unwrap();
    writer.into_inner().into_inner().len()
}

/// What a lockstep run writes with.
fn lockstep_options() -> WriteOptions {
    write_options(Chunks::default_for(true))
}

fn bench(c: &mut Criterion) {
    let records: Vec<Record> = (0..STEPS).flat_map(step).collect();
    let mut group = c.benchmark_group("mcap write, four messages a step");
    group.throughput(Throughput::Elements(STEPS));
    group.bench_function("encode only", |b| {
        let mut buf = Vec::with_capacity(512);
        b.iter(|| {
            let mut total = 0;
            for record in &records {
                buf.clear();
                record.encode_into(&mut buf);
                total += black_box(&buf).len();
            }
            total
        });
    });
    let variants = [
        ("lockstep run", lockstep_options()),
        (
            "no chunk CRCs",
            lockstep_options().calculate_chunk_crcs(false),
        ),
        (
            "no message indexes",
            lockstep_options().emit_message_indexes(false),
        ),
        ("no chunks", lockstep_options().use_chunks(false)),
        ("zstd chunks", write_options(Chunks::default_for(false))),
    ];
    for (name, options) in variants {
        group.bench_function(name, |b| {
            b.iter(|| write_each(options.clone(), &records));
        });
    }
    group.bench_function("one message per 256 steps", |b| {
        b.iter(|| write_batched(&records));
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
