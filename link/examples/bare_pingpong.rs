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

type Error = Box<dyn std::error::Error>;

struct Args {
    count: u64,
    yield_when_empty: bool,
    /// `Some(prefix)` in the child.
    pong_of: Option<String>,
}

fn parse() -> Result<Args, Error> {
    let mut args = Args {
        count: 200_000,
        yield_when_empty: false,
        pong_of: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--count" => args.count = it.next().ok_or("--count needs a value")?.parse()?,
            "--handoff" => {
                args.yield_when_empty = match it.next().as_deref() {
                    Some("spin") => false,
                    Some("yield") => true,
                    other => return Err(format!("--handoff spin|yield, not {other:?}").into()),
                }
            }
            "--pong" => args.pong_of = Some(it.next().ok_or("--pong needs a value")?),
            other => return Err(format!("unknown argument {other:?}").into()),
        }
    }
    Ok(args)
}

/// One empty poll: spin, or give the core away.
fn wait(args: &Args, empty_polls: &mut u64) {
    *empty_polls += 1;
    if args.yield_when_empty {
        std::thread::yield_now();
    } else {
        core::hint::spin_loop();
    }
}

fn service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Sample, ()>,
    Error,
> {
    Ok(node
        .service_builder(&name.try_into()?)
        .publish_subscribe::<Sample>()
        .open_or_create()?)
}

fn run() -> Result<(), Error> {
    let args = parse()?;
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    match &args.pong_of {
        Some(prefix) => pong(&args, &node, prefix),
        None => ping(&args, &node),
    }
}

/// Answers every ping with its own sample.
fn pong(args: &Args, node: &Node<ipc::Service>, prefix: &str) -> Result<(), Error> {
    let rx = service(node, &format!("{prefix}/ping"))?
        .subscriber_builder()
        .create()?;
    let tx = service(node, &format!("{prefix}/pong"))?
        .publisher_builder()
        .create()?;
    let (mut answered, mut empty) = (0, 0);
    let start = Instant::now();
    while answered < args.count {
        if let Some(s) = rx.receive()? {
            let v = *s.payload();
            drop(s);
            tx.loan_uninit()?.write_payload(v).send()?;
            answered += 1;
        } else {
            wait(args, &mut empty);
            if start.elapsed() > PATIENCE * 4 {
                return Err("ping went silent".into());
            }
        }
    }
    Ok(())
}

/// Spawns pong, then times `count` round trips (the first tenth is the warm-up).
fn ping(args: &Args, node: &Node<ipc::Service>) -> Result<(), Error> {
    let prefix = format!("bare-pingpong-{}", std::process::id());
    let ping = service(node, &format!("{prefix}/ping"))?;
    let pong = service(node, &format!("{prefix}/pong"))?;
    let tx = ping.publisher_builder().create()?;
    let rx = pong.subscriber_builder().create()?;
    let mut child = Command::new(std::env::current_exe()?)
        .args(["--pong", &prefix, "--count", &args.count.to_string()])
        .args([
            "--handoff",
            if args.yield_when_empty {
                "yield"
            } else {
                "spin"
            },
        ])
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
    let mut empty = 0;
    let warmup = args.count / 10;
    let mut t0 = Instant::now();
    for seq in 0..args.count {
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
            wait(args, &mut empty);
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
    let measured = (args.count - warmup) as f64;
    println!(
        "{{\"round_trips_per_s\": {:.1}, \"mean_ns\": {:.1}, \"count\": {}, \"handoff\": \"{}\", \
         \"empty_polls_per_round_trip\": {:.2}}}",
        measured / elapsed,
        elapsed * 1e9 / measured,
        args.count - warmup,
        if args.yield_when_empty {
            "yield"
        } else {
            "spin"
        },
        empty as f64 / args.count as f64
    );
    Ok(())
}
