//! Two-process round-trip benchmark of the link transport: the in-run baseline for the HIL
//! benchmarks.
//!
//! ```text
//! cargo run --release -p pendulum-link --example pingpong -- \
//!     --mode spin|event --count N [--warmup W] [--depth D] [--overflow block|overwrite] [--json]
//! ```
//!
//! The process ("ping") spawns itself as a child ("pong", `--role pong --prefix P ...`). Ping sends
//! a [`Measurement`] on `{P}/measurement`; pong answers with a [`ForceCommand`] on `{P}/command`
//! whose `answers_seq` is the measurement's `seq`. In `event` mode each send is followed by a
//! wake-up (`{P}/measurement.ready`, `{P}/command.ready`) and the receiver sleeps in
//! `Listener::wait`; in `spin` mode the receiver busy-polls `Rx::try_recv`. Ping measures each
//! round trip with `std::time::Instant` and prints p50/p99/p99.9/max in µs and round trips/s;
//! `--json` prints exactly one JSON object on stdout instead (diagnostics go to stderr).

use std::fmt::Write as _;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use link::{
    ForceCommand, Link, LinkError, LinkOptions, Listener, Measurement, Notifier, Overflow, Rx,
    ServiceNames, Tx, fresh_run_id,
};

/// How long either side waits for the other before giving up.
const PATIENCE: Duration = Duration::from_secs(30);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Spin,
    Event,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Self::Spin => "spin",
            Self::Event => "event",
        }
    }
}

#[derive(Debug, Clone)]
struct Args {
    mode: Mode,
    count: u64,
    warmup: u64,
    depth: usize,
    overflow: Overflow,
    json: bool,
    /// `Some` in the child.
    pong_prefix: Option<String>,
}

const USAGE: &str = "usage: pingpong --mode spin|event --count N [--warmup W] [--depth D] \
                     [--overflow block|overwrite] [--json]";

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        mode: Mode::Spin,
        count: 20_000,
        warmup: 1_000,
        depth: 4,
        overflow: Overflow::Block,
        json: false,
        pong_prefix: None,
    };
    let mut role_pong = false;
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value\n{USAGE}"));
        match arg.as_str() {
            "--mode" => {
                args.mode = match value("--mode")?.as_str() {
                    "spin" => Mode::Spin,
                    "event" => Mode::Event,
                    other => return Err(format!("unknown mode {other:?}\n{USAGE}")),
                }
            }
            "--count" => args.count = parse_num(&value("--count")?)?,
            "--warmup" => args.warmup = parse_num(&value("--warmup")?)?,
            "--depth" => args.depth = parse_num(&value("--depth")?)?,
            "--overflow" => {
                args.overflow = match value("--overflow")?.as_str() {
                    "block" => Overflow::Block,
                    "overwrite" => Overflow::Overwrite,
                    other => return Err(format!("unknown overflow {other:?}\n{USAGE}")),
                }
            }
            "--json" => args.json = true,
            "--role" => match value("--role")?.as_str() {
                "pong" => role_pong = true,
                "ping" => role_pong = false,
                other => return Err(format!("unknown role {other:?}")),
            },
            "--prefix" => args.pong_prefix = Some(value("--prefix")?),
            "-h" | "--help" => return Err(USAGE.to_owned()),
            other => return Err(format!("unknown argument {other:?}\n{USAGE}")),
        }
    }
    if args.count == 0 {
        return Err(format!("--count must be at least 1\n{USAGE}"));
    }
    if role_pong && args.pong_prefix.is_none() {
        return Err("--role pong needs --prefix".to_owned());
    }
    if !role_pong {
        args.pong_prefix = None;
    }
    Ok(args)
}

fn parse_num<T: std::str::FromStr>(s: &str) -> Result<T, String> {
    s.parse().map_err(|_| format!("not a number: {s:?}"))
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let result = match &args.pong_prefix {
        Some(prefix) => pong(&args, prefix),
        None => ping(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let role = if args.pong_prefix.is_some() {
                "pong"
            } else {
                "ping"
            };
            eprintln!("pingpong ({role}): {e}");
            ExitCode::FAILURE
        }
    }
}

fn options(args: &Args) -> LinkOptions {
    LinkOptions {
        depth: args.depth,
        overflow: args.overflow,
        history: true,
    }
}

fn err(e: &LinkError) -> String {
    e.to_string()
}

/// Waits until `ready()` holds, failing after [`PATIENCE`] or if the child exited.
fn wait_until(
    what: &str,
    mut child: Option<&mut Child>,
    mut ready: impl FnMut() -> bool,
) -> Result<(), String> {
    let start = Instant::now();
    while !ready() {
        if let Some(child) = child.as_deref_mut()
            && let Ok(Some(status)) = child.try_wait()
        {
            return Err(format!("the pong process exited ({status}) before {what}"));
        }
        if start.elapsed() > PATIENCE {
            return Err(format!("timed out waiting for {what}"));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// Receives the next sample, spinning or sleeping on `listener` (event mode), for at most
/// [`PATIENCE`].
fn recv_next<T: link::Payload + link::Sequenced>(
    rx: &mut Rx<T>,
    listener: Option<&Listener>,
) -> Result<T, String> {
    let start = Instant::now();
    loop {
        if let Some(v) = rx.try_recv().map_err(|e| err(&e))? {
            return Ok(v);
        }
        match listener {
            Some(l) => {
                l.wait(Duration::from_millis(100)).map_err(|e| err(&e))?;
            }
            None => std::hint::spin_loop(),
        }
        if start.elapsed() > PATIENCE {
            return Err(format!(
                "nothing received on '{}' for {PATIENCE:?}",
                rx.service()
            ));
        }
    }
}

struct Ends<S: link::Payload, R: link::Payload + link::Sequenced> {
    tx: Tx<S>,
    rx: Rx<R>,
    notifier: Option<Notifier>,
    listener: Option<Listener>,
}

impl<S: link::Payload, R: link::Payload + link::Sequenced> Ends<S, R> {
    fn send(&mut self, value: &S) -> Result<(), String> {
        self.tx.send(value).map_err(|e| err(&e))?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(|e| err(&e))?;
        }
        Ok(())
    }

    fn recv(&mut self) -> Result<R, String> {
        recv_next(&mut self.rx, self.listener.as_ref())
    }
}

fn ping(args: &Args) -> Result<(), String> {
    let prefix = format!("{}-pingpong", fresh_run_id());
    let names = ServiceNames::new(&prefix).map_err(|e| err(&e))?;
    let link = Link::open("pingpong-ping").map_err(|e| err(&e))?;
    let event = args.mode == Mode::Event;
    let mut ends = Ends {
        rx: link
            .subscriber::<ForceCommand>(names.command(), options(args))
            .map_err(|e| err(&e))?,
        tx: link
            .publisher::<Measurement>(names.measurement(), options(args))
            .map_err(|e| err(&e))?,
        notifier: event
            .then(|| link.notifier(names.measurement_ready()))
            .transpose()
            .map_err(|e| err(&e))?,
        listener: event
            .then(|| link.listener(names.command_ready()))
            .transpose()
            .map_err(|e| err(&e))?,
    };
    ends.tx.set_block_timeout(Some(PATIENCE));

    let total = args.count + args.warmup;
    let exe = std::env::current_exe().map_err(|e| format!("locating own executable: {e}"))?;
    let mut child = Command::new(exe)
        .args(["--role", "pong", "--prefix", &prefix])
        .args(["--mode", args.mode.as_str()])
        .args(["--count", &total.to_string(), "--warmup", "0"])
        .args(["--depth", &args.depth.to_string()])
        .args([
            "--overflow",
            match args.overflow {
                Overflow::Block => "block",
                Overflow::Overwrite => "overwrite",
            },
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| format!("spawning the pong process: {e}"))?;

    let result = run_ping(args, &mut ends, &mut child, total);
    if result.is_err() {
        let _ = child.kill();
    }
    let (lost, out_of_order) = (ends.rx.lost(), ends.rx.out_of_order());
    // Dropping our ports tells pong (which waits for its subscriber to go away) to exit.
    drop(ends);
    let status = child.wait().map_err(|e| format!("waiting for pong: {e}"))?;
    let stats = result?;
    if !status.success() {
        return Err(format!("the pong process failed ({status})"));
    }
    if lost != 0 || out_of_order != 0 {
        eprintln!("pingpong: warning: {lost} replies lost, {out_of_order} out of order");
    }
    print_stats(args, &stats);
    Ok(())
}

struct Stats {
    rtt_ns: Vec<u64>,
    elapsed: Duration,
}

fn run_ping(
    args: &Args,
    ends: &mut Ends<Measurement, ForceCommand>,
    child: &mut Child,
    total: u64,
) -> Result<Stats, String> {
    wait_until("the pong side to connect", Some(&mut *child), || {
        ends.tx.subscriber_count() >= 1
            && ends.rx.publisher_count() >= 1
            && ends
                .notifier
                .as_ref()
                .is_none_or(|n| n.listener_count() >= 1)
    })?;
    if let Some(l) = &ends.listener {
        l.drain().map_err(|e| err(&e))?;
    }

    let mut rtt_ns = Vec::with_capacity(usize::try_from(args.count).unwrap_or(0));
    let mut measured_start = Instant::now();
    for seq in 0..total {
        if seq == args.warmup {
            measured_start = Instant::now();
        }
        let t0 = Instant::now();
        ends.send(&Measurement {
            seq,
            t_ns: seq * 1_000_000,
            ..Measurement::default()
        })?;
        loop {
            let reply = ends.recv()?;
            if reply.answers_seq == seq {
                break;
            }
            if reply.answers_seq > seq {
                return Err(format!(
                    "reply answers {} but only {seq} was sent",
                    reply.answers_seq
                ));
            }
        }
        if seq >= args.warmup {
            rtt_ns.push(u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX));
        }
    }
    Ok(Stats {
        rtt_ns,
        elapsed: measured_start.elapsed(),
    })
}

fn pong(args: &Args, prefix: &str) -> Result<(), String> {
    let names = ServiceNames::new(prefix).map_err(|e| err(&e))?;
    let link = Link::open("pingpong-pong").map_err(|e| err(&e))?;
    let event = args.mode == Mode::Event;
    let mut ends = Ends {
        rx: link
            .subscriber::<Measurement>(names.measurement(), options(args))
            .map_err(|e| err(&e))?,
        tx: link
            .publisher::<ForceCommand>(names.command(), options(args))
            .map_err(|e| err(&e))?,
        notifier: event
            .then(|| link.notifier(names.command_ready()))
            .transpose()
            .map_err(|e| err(&e))?,
        listener: event
            .then(|| link.listener(names.measurement_ready()))
            .transpose()
            .map_err(|e| err(&e))?,
    };
    ends.tx.set_block_timeout(Some(PATIENCE));
    wait_until("the ping side", None, || ends.rx.publisher_count() >= 1)?;

    for seq in 0..args.count {
        let m = ends.recv()?;
        ends.send(&ForceCommand {
            seq,
            answers_seq: m.seq,
            t_ns: m.t_ns,
            u: 1.0,
            u_unsat: 1.0,
            ..ForceCommand::default()
        })?;
    }
    // Let ping read the last reply before this publisher (and its shared memory) goes away:
    // ping drops its subscriber when it is done.
    wait_until("ping to disconnect", None, || {
        ends.tx.subscriber_count() == 0
    })
}

/// Nearest-rank percentile of `sorted` for `permille` (500 = p50, 999 = p99.9).
fn percentile(sorted: &[u64], permille: usize) -> u64 {
    let rank = (permille * sorted.len()).div_ceil(1000).max(1);
    sorted.get(rank - 1).copied().unwrap_or(0)
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1_000.0
}

fn print_stats(args: &Args, stats: &Stats) {
    let mut sorted = stats.rtt_ns.clone();
    sorted.sort_unstable();
    let n = sorted.len();
    let mean_ns = if n == 0 {
        0.0
    } else {
        sorted.iter().map(|&v| v as f64).sum::<f64>() / n as f64
    };
    let p50 = us(percentile(&sorted, 500));
    let p99 = us(percentile(&sorted, 990));
    let p999 = us(percentile(&sorted, 999));
    let max = us(sorted.last().copied().unwrap_or(0));
    let min = us(sorted.first().copied().unwrap_or(0));
    let secs = stats.elapsed.as_secs_f64();
    let rate = if secs > 0.0 { n as f64 / secs } else { 0.0 };
    let overflow = match args.overflow {
        Overflow::Block => "block",
        Overflow::Overwrite => "overwrite",
    };
    if args.json {
        let mut out = String::new();
        let _ = write!(
            out,
            "{{\"mode\":\"{}\",\"overflow\":\"{overflow}\",\"depth\":{},\"count\":{n},\
             \"warmup\":{},\"min_us\":{min:.3},\"p50_us\":{p50:.3},\"p99_us\":{p99:.3},\
             \"p999_us\":{p999:.3},\"max_us\":{max:.3},\"mean_us\":{:.3},\
             \"round_trips_per_s\":{rate:.1},\"elapsed_s\":{secs:.6}}}",
            args.mode.as_str(),
            args.depth,
            args.warmup,
            mean_ns / 1_000.0,
        );
        println!("{out}");
    } else {
        println!(
            "pingpong: mode {}, overflow {overflow}, depth {}, {n} round trips (+{} warm-up), \
             two processes",
            args.mode.as_str(),
            args.depth,
            args.warmup
        );
        println!("  round trip  min   {min:10.2} µs");
        println!("              p50   {p50:10.2} µs");
        println!("              p99   {p99:10.2} µs");
        println!("              p99.9 {p999:10.2} µs");
        println!("              max   {max:10.2} µs");
        println!("              mean  {:10.2} µs", mean_ns / 1_000.0);
        println!("  throughput  {rate:10.0} round trips/s ({secs:.3} s)");
    }
}
