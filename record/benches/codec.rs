//! A/B of the CDR codec: the hand-written one in `record` against the maintained,
//! serde-based `cdr-encoding` crate (RustDDS's), on the three payload shapes: a small one
//! (`Measurement`, like `ForceCommand`), a large one (`PlantTruth`, like `Telemetry`) and the
//! event with its `string` text.
//!
//! `cdr-encoding` needs serde types, which the `link` payloads are not, so its half goes through
//! a serde mirror of each payload (`*Wire` below) and a copy, as a real use would. Both halves
//! write the same bytes (checked before measuring). Run with
//! `cargo bench -p monitor --bench codec`; the numbers are in BENCHMARKS.md.

use byteorder::LittleEndian;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use link::{Measurement, PlantTruth, RunEvent, RunEventKind};
use pendulum_record::{CDR_LE_HEADER, CdrMessage};
use serde::{Deserialize, Serialize};
use std::hint::black_box;

#[derive(Serialize, Deserialize)]
struct MeasurementWire {
    seq: u64,
    t_ns: u64,
    stamp_ns: u64,
    x: [f64; 4],
    valid: u32,
    pad: u32,
    skipped_total: u64,
}

impl From<&Measurement> for MeasurementWire {
    fn from(m: &Measurement) -> Self {
        Self {
            seq: m.seq,
            t_ns: m.t_ns,
            stamp_ns: m.stamp_ns,
            x: m.x,
            valid: m.valid,
            pad: m.skipped,
            skipped_total: m.skipped_total,
        }
    }
}

impl From<MeasurementWire> for Measurement {
    fn from(m: MeasurementWire) -> Self {
        Self {
            seq: m.seq,
            t_ns: m.t_ns,
            stamp_ns: m.stamp_ns,
            x: m.x,
            valid: m.valid,
            skipped: m.pad,
            skipped_total: m.skipped_total,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct TruthWire {
    seq: u64,
    t_ns: u64,
    stamp_ns: u64,
    x: [f64; 4],
    sensed: [f64; 4],
    valid: u32,
    pad: u32,
    n1: f64,
    n2: f64,
    u_applied: f64,
    u_age_ns: u64,
    command_seq: u64,
    missed_cycles: u64,
    tick_lateness_ns: u64,
    round_trip_ns: u64,
    wake_ns: u64,
    compute_ns: u64,
    delivery_ns: u64,
    network_ns: u64,
    missed_by_cause: [u64; 6],
    raw_counts: [i32; 4],
    raw_actuator: i32,
    raw_rig_us: u32,
    raw_valid: u32,
    pad2: u32,
}

impl From<&PlantTruth> for TruthWire {
    fn from(t: &PlantTruth) -> Self {
        Self {
            seq: t.seq,
            t_ns: t.t_ns,
            stamp_ns: t.stamp_ns,
            x: t.x,
            sensed: t.sensed,
            valid: t.valid,
            pad: t.flags,
            n1: t.n1,
            n2: t.n2,
            u_applied: t.u_applied,
            u_age_ns: t.u_age_ns,
            command_seq: t.command_seq,
            missed_cycles: t.missed_cycles,
            tick_lateness_ns: t.tick_lateness_ns,
            round_trip_ns: t.round_trip_ns,
            wake_ns: t.wake_ns,
            compute_ns: t.compute_ns,
            delivery_ns: t.delivery_ns,
            network_ns: t.network_ns,
            missed_by_cause: t.missed_by_cause,
            raw_counts: t.raw_counts,
            raw_actuator: t.raw_actuator,
            raw_rig_us: t.raw_rig_us,
            raw_valid: t.raw_valid,
            pad2: t._pad,
        }
    }
}

impl From<TruthWire> for PlantTruth {
    fn from(t: TruthWire) -> Self {
        Self {
            seq: t.seq,
            t_ns: t.t_ns,
            stamp_ns: t.stamp_ns,
            x: t.x,
            sensed: t.sensed,
            valid: t.valid,
            flags: t.pad,
            n1: t.n1,
            n2: t.n2,
            u_applied: t.u_applied,
            u_age_ns: t.u_age_ns,
            command_seq: t.command_seq,
            missed_cycles: t.missed_cycles,
            tick_lateness_ns: t.tick_lateness_ns,
            round_trip_ns: t.round_trip_ns,
            wake_ns: t.wake_ns,
            compute_ns: t.compute_ns,
            delivery_ns: t.delivery_ns,
            network_ns: t.network_ns,
            missed_by_cause: t.missed_by_cause,
            raw_counts: t.raw_counts,
            raw_actuator: t.raw_actuator,
            raw_rig_us: t.raw_rig_us,
            raw_valid: t.raw_valid,
            _pad: t.pad2,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct EventWire {
    seq: u64,
    t_ns: u64,
    stamp_ns: u64,
    kind: u32,
    code: u32,
    value: u64,
    text: String,
}

impl From<&RunEvent> for EventWire {
    fn from(e: &RunEvent) -> Self {
        Self {
            seq: e.seq,
            t_ns: e.t_ns,
            stamp_ns: e.stamp_ns,
            kind: e.kind,
            code: e.code,
            value: e.value,
            text: e.text_str().to_owned(),
        }
    }
}

impl From<EventWire> for RunEvent {
    fn from(w: EventWire) -> Self {
        let mut e = Self {
            seq: w.seq,
            t_ns: w.t_ns,
            stamp_ns: w.stamp_ns,
            kind: w.kind,
            code: w.code,
            value: w.value,
            ..Self::default()
        };
        e.set_text(&w.text);
        e
    }
}

fn measurement(i: u64) -> Measurement {
    Measurement {
        seq: i,
        t_ns: i * 1_000_000,
        stamp_ns: 5_000_000_000 + i * 1_000_003,
        x: [0.1 + i as f64 * 1e-6, -0.2, 0.3, 1.0 / (i as f64 + 3.0)],
        valid: 0b1111,
        skipped: 0,
        skipped_total: 0,
    }
}

fn truth(i: u64) -> PlantTruth {
    PlantTruth {
        seq: i,
        t_ns: i * 1_000_000,
        stamp_ns: 5_000_000_000 + i * 1_000_001,
        x: [0.1, 0.2 + i as f64 * 1e-7, 0.3, 0.4],
        sensed: [0.1, 0.2, 0.3, 0.4],
        n1: 0.5,
        n2: -0.5,
        u_applied: 3.25,
        u_age_ns: 1_000_000,
        command_seq: i.saturating_sub(1),
        tick_lateness_ns: 12_000,
        round_trip_ns: 70_000,
        ..PlantTruth::default()
    }
}

fn event(i: u64) -> RunEvent {
    let mut e = RunEvent::new(RunEventKind::Stop, "plant stopped after 100001 ticks");
    e.seq = i;
    e.code = 1;
    e.value = 100_001;
    e
}

/// The hand-written encoding (header included) and decoding of `m`, and the crate's through the
/// mirror `W`, compared on the same payload.
fn ab<T, W>(c: &mut Criterion, name: &str, m: &T)
where
    T: CdrMessage,
    for<'a> W: From<&'a T> + Serialize + Deserialize<'a> + Into<T>,
{
    let mut hand = Vec::new();
    m.encode_into(&mut hand);
    let mut krate = CDR_LE_HEADER.to_vec();
    cdr_encoding::to_writer::<_, LittleEndian, _>(&mut krate, &W::from(m)).unwrap();
    assert_eq!(hand, krate, "{name}: the two codecs disagree");

    let mut g = c.benchmark_group(format!("cdr/{name}"));
    g.throughput(Throughput::Elements(1));
    let mut out = Vec::with_capacity(256);
    g.bench_function("encode/hand", |b| {
        b.iter(|| {
            out.clear();
            black_box(m).encode_into(&mut out);
            black_box(out.len())
        });
    });
    g.bench_function("encode/cdr-encoding", |b| {
        b.iter(|| {
            out.clear();
            out.extend_from_slice(&CDR_LE_HEADER);
            cdr_encoding::to_writer::<_, LittleEndian, _>(&mut out, &W::from(black_box(m)))
                .unwrap();
            black_box(out.len())
        });
    });
    g.bench_function("decode/hand", |b| {
        b.iter(|| black_box(T::decode(black_box(&hand)).unwrap()));
    });
    g.bench_function("decode/cdr-encoding", |b| {
        b.iter(|| {
            let (w, _) =
                cdr_encoding::from_bytes::<W, LittleEndian>(black_box(&hand[4..])).unwrap();
            black_box(w.into())
        });
    });
    g.finish();
}

fn codecs(c: &mut Criterion) {
    ab::<Measurement, MeasurementWire>(c, "Measurement", &measurement(42));
    ab::<PlantTruth, TruthWire>(c, "PlantTruth", &truth(42));
    ab::<RunEvent, EventWire>(c, "RunEvent", &event(3));
}

criterion_group!(benches, codecs);
criterion_main!(benches);
