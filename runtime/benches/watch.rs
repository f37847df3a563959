//! What the plant's per-tick look at its peers costs: one `ProcessWatch::gone` (a zero-timeout
//! poll of a pidfd), against the 100 ms peer check's node listing that it replaces on the loop
//! thread (0.3-0.4 ms in release, as `plant-proc/src/realtime.rs` records).
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use runtime::ProcessWatch;
use std::hint::black_box;
use std::process::Command;

fn watch(c: &mut Criterion) {
    let mut child = Command::new("sleep")
        .arg("600")
        .spawn()
        .expect("spawning sleep");
    let live = ProcessWatch::open(child.id()).expect("watching sleep");
    c.bench_function("gone, a live process", |b| {
        b.iter(|| black_box(live.gone()));
    });
    child.kill().expect("killing sleep");
    child.wait().expect("reaping sleep");
    c.bench_function("gone, a dead process", |b| {
        b.iter(|| black_box(live.gone()));
    });
}

criterion_group!(benches, watch);
criterion_main!(benches);
