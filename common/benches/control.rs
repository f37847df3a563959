//! Benchmarks of the pure math: one HRNTSMC update, one RK4 step, and whole
//! simulated runs (steps per second). Run with `cargo bench -p pendulum-common`.

use common::control::{ControllerKind, Sample};
use common::model::{Plant, State};
use common::scenario::Scenario;
use common::sim::simulate;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

fn hrntsmc_update(c: &mut Criterion) {
    let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
    let mut ctrl = s.controller.build(s.plant, s.readings);
    let mut k = 0u64;
    c.bench_function("hrntsmc_update", |b| {
        b.iter(|| {
            k += 1;
            let x = [-0.1 + 1e-7 * (k % 1000) as f64, 0.01, 0.05, -0.02];
            black_box(ctrl.update(black_box(&Sample {
                t_ns: k * 1_000_000,
                x,
            })))
        });
    });
}

fn rk4_step(c: &mut Criterion) {
    let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
    let plant = Plant {
        params: s.plant,
        disturbance: s.plant_disturbance(),
    };
    let x = State::from(s.initial_state);
    c.bench_function("rk4_step", |b| {
        b.iter(|| black_box(plant.rk4_step(black_box(1.0), black_box(&x), black_box(1.0), 1e-3)));
    });
}

fn closed_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("closed_loop_10s");
    g.sample_size(20);
    for kind in ControllerKind::ALL {
        let mut s = Scenario::paper(2, kind).unwrap();
        s.duration_s = 10.0;
        g.throughput(Throughput::Elements(s.steps()));
        g.bench_function(kind.name(), |b| b.iter(|| black_box(simulate(&s, |_| {}))));
    }
    g.finish();
}

criterion_group!(benches, hrntsmc_update, rk4_step, closed_loop);
criterion_main!(benches);
