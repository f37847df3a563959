//! `monitor baseline`: the machine's own timer jitter. A bare loop paced by
//! the same `runtime::Pacer` the plant uses, with the same real-time
//! settings, and nothing else: the floor that the plant's tick lateness is
//! compared against in the same session.

use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use observe::timing::Quantiles;
use runtime::{Pacer, RtRequest, Shutdown, Sleep, now_ns};

pub use observe::baseline::Baseline;
use std::time::Duration;

/// Options of `monitor baseline`.
#[derive(Debug, clap::Args)]
pub struct BaselineArgs {
    /// How long to run.
    #[arg(long, value_parser = humantime::parse_duration, default_value = "30s")]
    pub duration: Duration,
    /// Loop rate [Hz].
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
    /// Ask for SCHED_FIFO at this priority.
    #[arg(long, value_name = "PRIO")]
    pub rt_fifo: Option<u8>,
    /// Ask for mlockall.
    #[arg(long)]
    pub mlockall: bool,
    /// Pin to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Spin this long before each deadline instead of sleeping to it [us] (as `plant-proc --spin-us`).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Between ticks, wake every this many microseconds, as `plant-proc --poll-us` does
    /// (default the plant's); 0 sleeps straight to each deadline.
    #[arg(long, default_value_t = 25)]
    pub poll_us: u64,
    /// Print JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs the bare loop.
pub fn run(a: &BaselineArgs, shutdown: &Shutdown) -> Result<Baseline> {
    anyhow::ensure!(
        a.rate_hz.is_finite() && a.rate_hz > 0.0 && a.rate_hz <= 100_000.0,
        "--rate-hz = {}: must be within (0, 100000]",
        a.rate_hz
    );
    let rt = RtRequest {
        fifo_priority: a.rt_fifo,
        mlockall: a.mlockall,
        cpus: a.cpu.into_iter().collect(),
        timer_slack_ns: Some(runtime::LOOP_TIMER_SLACK_NS),
    }
    .apply();
    for w in &rt.warnings {
        eprintln!("warning: {w}");
    }
    let period = (1e9 / a.rate_hz).round() as u64;
    let ticks = (a.duration.as_secs_f64() * a.rate_hz).round() as u64;
    let how = if a.spin_us > 0 {
        Sleep::Hybrid {
            spin_ns: a.spin_us * 1000,
        }
    } else {
        Sleep::Absolute
    };
    let mut h =
        Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).context("histogram bounds")?;
    let pacer = Pacer::new(now_ns() + period, period, how);
    let mut overruns = 0;
    let mut done = 0;
    for k in 0..ticks {
        if shutdown.requested() {
            break;
        }
        let release = pacer.release(k);
        if a.poll_us > 0 {
            // Wake like the plant does: every poll interval until the deadline is near.
            let step = a.poll_us * 1000;
            while now_ns() + step < release {
                runtime::sleep_until(now_ns() + step, Sleep::Absolute);
            }
        }
        let late = pacer.wait(k);
        h.saturating_record(late.max(1));
        overruns += u64::from(late > period);
        done += 1;
    }
    Ok(Baseline {
        ticks: done,
        rate_hz: a.rate_hz,
        poll_us: a.poll_us,
        lateness: Quantiles::of(&h, 0),
        overruns,
        rt,
    })
}
