//! Prints a digest of every tick (true state, disturbances, sensed values,
//! applied force, controller output and telemetry) and of the summary
//! (indexes at both rates, statistics, counts) of a set of scenarios:
//! the paper's nine runs and case 2 under each kind of fault and reading.
//! Run it before and after a speed change: the same lines mean every bit of
//! every trajectory was kept.
//! `cargo run --release -p pendulum-common --example trajectory_digest`

use common::control::{ControllerKind, LesoInit, LesoTerms, Switching, VelocitySource};
use common::faults::JitterKind;
use common::scenario::Scenario;
use common::sim::simulate;
use std::hash::{DefaultHasher, Hasher};

fn scenarios() -> Vec<Scenario> {
    let mut out = Vec::new();
    for case in 1..=3 {
        for k in ControllerKind::ALL {
            out.push(Scenario::paper(case, k).expect("preset"));
        }
    }
    let base = || Scenario::paper(2, ControllerKind::Hrntsmc).expect("preset");
    let mut s = base();
    s.name = "noise+quantization".into();
    s.faults.noise.std = [1e-3, 1e-2, 1e-4, 1e-3];
    s.faults.quantization.encoder_counts_per_rev = 4096.0;
    s.faults.quantization.cart_resolution_m = 1e-4;
    s.readings.velocity = VelocitySource::Leso;
    out.push(s);
    let mut s = base();
    s.name = "latency+jitter".into();
    s.faults.measurement_latency.fixed_us = 3000.0;
    s.faults.measurement_latency.jitter_us = 1500.0;
    s.faults.measurement_latency.jitter = JitterKind::Exponential;
    s.faults.command_latency.fixed_us = 2000.0;
    s.faults.command_latency.jitter_us = 1000.0;
    s.faults.command_latency.jitter = JitterKind::Uniform;
    out.push(s);
    let mut s = base();
    s.name = "dropout".into();
    s.faults.dropout.probability = 0.01;
    s.faults.dropout.burst = 5;
    out.push(s);
    let mut s = base();
    s.name = "readings".into();
    s.readings.leso_init = LesoInit::Measured;
    s.readings.leso_terms = LesoTerms::Estimated;
    s.readings.switching = Switching::Sat { delta: 0.05 };
    out.push(s);
    for k in [ControllerKind::Chsmc, ControllerKind::Hntsmc] {
        let mut s = Scenario::paper(2, k).expect("preset");
        s.name = format!("{k}-differenced-noise");
        s.readings.velocity = VelocitySource::Differenced;
        s.faults.noise.std = [1e-4, 0.0, 1e-5, 0.0];
        out.push(s);
    }
    out
}

fn main() {
    for s in scenarios() {
        s.validate().expect("valid");
        let mut h = DefaultHasher::new();
        let summary = simulate(&s, |step| {
            let r = &step.plant;
            for v in
                r.x.iter()
                    .chain(&r.sensed.x)
                    .chain(&[r.n1, r.n2, r.u_applied])
            {
                h.write_u64(v.to_bits());
            }
            h.write_u32(r.sensed.valid);
            h.write_u64(r.command_seq.unwrap_or(u64::MAX));
            if let Some(o) = step.output {
                let t = o.telemetry;
                for v in [o.u, o.u_unsat, t.s1, t.s2, t.sigma1, t.sigma2, t.s_total]
                    .iter()
                    .chain(&[t.n1_hat, t.n2_hat, t.ueq, t.usw])
                    .chain(&t.x_hat)
                {
                    h.write_u64(v.to_bits());
                }
            }
        });
        let ix = &summary.indexes;
        for v in [ix.at_1ms, ix.at_100ms] {
            h.write_u64(v.n);
            for x in [
                v.iae_x1,
                v.iae_x3,
                v.eci,
                v.aice,
                v.window_iae_x1,
                v.window_iae_x3,
            ] {
                h.write_u64(x.to_bits());
            }
        }
        let st = &summary.stats;
        for x in [
            st.max_abs_u,
            st.peak_cart_error,
            st.fell_at_s.unwrap_or(-1.0),
        ] {
            h.write_u64(x.to_bits());
        }
        h.write_u64(summary.guard_activations);
        h.write_u64(summary.missed_cycles);
        println!("{:<28} {:016x}", s.name, h.finish());
    }
}
