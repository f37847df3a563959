//! The plainest iceoryx2 0.10 publish/subscribe ping-pong between two processes, with no
//! project code in its path: the baseline that `scripts/bench-hil.py` measures lockstep against.
//!
//! ```text
//! cargo run --release -p pendulum-link --example bare_pingpong -- [--count N] [--handoff spin|yield]
//! ```
//!
//! Ping spawns itself as pong. Ping publishes a 64-byte sample (the size of a `Measurement`) on
//! `ping`, pong answers with a 64-byte sample on `pong`; each side busy-polls `receive()`. With
//! `--handoff yield` each empty poll calls `sched_yield`, so the two can share one core (run it
//! under `taskset -c 0`). Default service and port settings, one node per process, nothing else.
//! It prints one JSON object: `{"round_trips_per_s": .., "mean_ns": .., "count": ..}`.

use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

/// The payload: as large as the harness's `Measurement` and `ForceCommand`.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
struct Sample {
    seq: u64,
    data: [u64; 7],
}

const PATIENCE: Duration = Duration::from_secs(30);

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bare_pingpong: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut count = 200_000u64;
    let mut yield_when_empty = false;
    let mut pong_of: Option<String> = None;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--count" => count = it.next().ok_or("--count needs a value")?.parse()?,
            "--handoff" => {
                yield_when_empty = match it.next().as_deref() {
                    Some("spin") => false,
                    Some("yield") => true,
                    other => return Err(format!("--handoff spin|yield, not {other:?}").into()),
                }
            }
            "--pong" => pong_of = Some(it.next().ok_or("--pong needs a value")?),
            other => return Err(format!("unknown argument {other:?}").into()),
        }
    }
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    let wait = |spins: &mut u32| {
        *spins += 1;
        if yield_when_empty {
            std::thread::yield_now();
        } else {
            core::hint::spin_loop();
        }
    };
    if let Some(prefix) = pong_of {
        let rx = node
            .service_builder(&format!("{prefix}/ping").as_str().try_into()?)
            .publish_subscribe::<Sample>()
            .open_or_create()?
            .subscriber_builder()
            .create()?;
        let tx = node
            .service_builder(&format!("{prefix}/pong").as_str().try_into()?)
            .publish_subscribe::<Sample>()
            .open_or_create()?
            .publisher_builder()
            .create()?;
        let mut answered = 0;
        let mut spins = 0;
        let start = Instant::now();
        while answered < count {
            if let Some(s) = rx.receive()? {
                let v = *s.payload();
                drop(s);
                tx.loan_uninit()?.write_payload(v).send()?;
                answered += 1;
            } else {
                wait(&mut spins);
                if start.elapsed() > PATIENCE * 4 {
                    return Err("ping went silent".into());
                }
            }
        }
        return Ok(());
    }
    let prefix = format!("bare-pingpong-{}", std::process::id());
    let ping = node
        .service_builder(&format!("{prefix}/ping").as_str().try_into()?)
        .publish_subscribe::<Sample>()
        .open_or_create()?;
    let pong = node
        .service_builder(&format!("{prefix}/pong").as_str().try_into()?)
        .publish_subscribe::<Sample>()
        .open_or_create()?;
    let tx = ping.publisher_builder().create()?;
    let rx = pong.subscriber_builder().create()?;
    let mut child = Command::new(std::env::current_exe()?)
        .args(["--pong", &prefix, "--count", &count.to_string()])
        .args(["--handoff", if yield_when_empty { "yield" } else { "spin" }])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()?;
    let start = Instant::now();
    while ping.dynamic_config().number_of_subscribers() < 1
        || pong.dynamic_config().number_of_publishers() < 1
    {
        if start.elapsed() > PATIENCE {
            let _ = child.kill();
            return Err("pong did not come up".into());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut spins = 0;
    let mut t0 = Instant::now();
    let warmup = count / 10;
    for seq in 0..count {
        if seq == warmup {
            t0 = Instant::now();
        }
        tx.loan_uninit()?
            .write_payload(Sample { seq, data: [0; 7] })
            .send()?;
        loop {
            if let Some(s) = rx.receive()? {
                if s.payload().seq != seq {
                    return Err(format!("answer {} to ping {seq}", s.payload().seq).into());
                }
                break;
            }
            wait(&mut spins);
            if t0.elapsed() > PATIENCE {
                let _ = child.kill();
                return Err("pong went silent".into());
            }
        }
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let status = child.wait()?;
    if !status.success() {
        return Err(format!("pong failed: {status}").into());
    }
    let measured = (count - warmup) as f64;
    println!(
        "{{\"round_trips_per_s\": {:.1}, \"mean_ns\": {:.1}, \"count\": {}, \"handoff\": \"{}\", \"empty_polls_per_round_trip\": {:.2}}}",
        measured / elapsed,
        elapsed * 1e9 / measured,
        count - warmup,
        if yield_when_empty { "yield" } else { "spin" },
        f64::from(spins) / count as f64
    );
    Ok(())
}
