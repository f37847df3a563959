//! In-process closed-loop runs, for profilers (perf, callgrind) and A/B timing:
//! `cargo run --release -p pendulum-common --example closed_loop -- hrntsmc 10 [REPEAT]`
//! runs paper case 2 with that controller for 10 s of plant time (REPEAT
//! times, default 1) and prints the indexes' bits (to check that a speed
//! change kept every digit). Time it from outside, e.g. with `time`.

use common::control::ControllerKind;
use common::scenario::Scenario;
use common::sim::simulate;

fn main() {
    let mut args = std::env::args().skip(1);
    let kind = args
        .next()
        .and_then(|n| ControllerKind::from_name(&n))
        .unwrap_or(ControllerKind::Hrntsmc);
    let seconds: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let mut s = Scenario::paper(2, kind).expect("case 2");
    s.duration_s = seconds;
    let repeat: u32 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut r = simulate(&s, |_| {});
    for _ in 1..repeat {
        r = simulate(std::hint::black_box(&s), |_| {});
    }
    let i = &r.indexes;
    println!(
        "{kind} {seconds} s: iae_x1 {:016x} iae_x3 {:016x} eci {:016x} aice_100ms {:016x} aice_1ms {:016x}",
        i.iae_x1.to_bits(),
        i.iae_x3.to_bits(),
        i.eci.to_bits(),
        i.aice_100ms.to_bits(),
        i.aice_1ms.to_bits()
    );
}
