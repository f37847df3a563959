//! Benchmarks of the pure math: one HRNTSMC update, one RK4 step, whole
//! simulated runs (steps per second), and the floor set by the libm calls one
//! HRNTSMC closed-loop step makes. Run with `cargo bench -p pendulum-common`.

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

/// The transcendental calls of one HRNTSMC closed-loop step, and nothing
/// else, on the arguments of a real case-2 run: 5 `sin_cos` (four RK4 stages
/// and the controller's eq-5 terms), 7 `sin` (`sin x3` in each stage for
/// eq 57, `sin(w t)` at t, t + dt/2 and t + dt) and 4 `powf` (the two terminal
/// surfaces and the two `sig(s)^r`). `hrntsmc_step_calls` makes them
/// independent, so it measures their throughput: a lower bound of what they
/// cost in the loop. `hrntsmc_step_calls_chained` makes each wait for what it
/// waits for in the step: what the libm calls cost on the step's critical path.
fn libm_floor(c: &mut Criterion) {
    let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
    s.duration_s = 10.0;
    let mut args = Vec::new();
    simulate(&s, |step| {
        let r = &step.plant;
        let tel = step.output.map(|o| o.telemetry).unwrap_or_default();
        args.push([r.x[0], r.x[2], r.t_ns as f64 * 1e-9, tel.s1, tel.s2]);
    });
    let mut g = c.benchmark_group("libm_floor");
    g.throughput(Throughput::Elements(args.len() as u64));
    let (r1, r2) = (5.0_f64 / 3.0, 0.7_f64);
    g.bench_function("hrntsmc_step_calls", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for a in &args {
                let [x1, x3, t, s1, s2] = black_box(*a);
                for k in 0..5 {
                    let (sn, cs) = black_box(x1 + f64::from(k) * 1e-9).sin_cos();
                    acc += sn + cs;
                }
                for k in 0..4 {
                    acc += black_box(x3 + f64::from(k) * 1e-9).sin();
                }
                for dt in [0.0, 5e-4, 1e-3] {
                    acc += black_box(t + dt).sin();
                }
                acc += x1.abs().powf(r1 - 1.0) + x3.abs().powf(r1 - 1.0);
                acc += s1.abs().powf(r2) + s2.abs().powf(r2);
            }
            black_box(acc)
        });
    });
    // The same calls in the order the step's data makes them wait for each other (its critical
    // path): tick k's state feeds the first RK4 stage and the controller alike, the controller's
    // terminal powers wait for its eq-5 terms and the sig(s)^r2 powers for those, the force for
    // all of them, RK4's stages 2-4 for the force and each other, and tick k+1 for stage 4.
    // `z = prev * 0.0` adds each wait (a multiply and an add) without changing an argument. The
    // time parts sin(w t) depend on t alone and stay off the path.
    g.bench_function("hrntsmc_step_calls_chained", |b| {
        b.iter(|| {
            let (mut prev, mut acc) = (0.0_f64, 0.0_f64);
            for a in &args {
                let [x1, x3, t, s1, s2] = black_box(*a);
                for dt in [0.0, 5e-4, 1e-3] {
                    acc += (t + dt).sin();
                }
                let z = prev * 0.0;
                let (sn, cs) = (x1 + z).sin_cos();
                let stage1 = sn + cs + (x3 + z).sin();
                let (sn, cs) = (x1 + z + 1e-12).sin_cos();
                let z = (sn + cs) * 0.0;
                let p = (x1.abs() + z).powf(r1 - 1.0) + (x3.abs() + z).powf(r1 - 1.0);
                let z = p * 0.0;
                let u = (s1.abs() + z).powf(r2) + (s2.abs() + z).powf(r2);
                let mut stage = stage1 + u;
                for k in 1..4 {
                    let z = stage * 0.0;
                    let (sn, cs) = (x1 + z + f64::from(k) * 1e-9).sin_cos();
                    stage = sn + cs + (x3 + z + f64::from(k) * 1e-9).sin();
                }
                prev = stage;
            }
            black_box(acc + prev)
        });
    });
    for (name, f) in [
        ("sin", (|x: f64| x.sin()) as fn(f64) -> f64),
        ("sin_cos", |x: f64| {
            let (a, b) = x.sin_cos();
            a + b
        }),
        ("powf_0.7", |x: f64| x.abs().powf(0.7)),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for a in &args {
                    acc += f(black_box(a[0]));
                }
                black_box(acc)
            });
        });
    }
    g.finish();
}

criterion_group!(benches, hrntsmc_update, rk4_step, closed_loop, libm_floor);
criterion_main!(benches);
