//! `bridge attach`: the monitor's side of a remote run, started by `monitor run --remote` as
//! its only child. It asks the rig box for the run, mirrors the run's services into this
//! host's iceoryx2 (the monitor reads them as it reads local children's), and when the rig
//! box's children have stopped, writes their stats files and logs into the monitor's output
//! directory, where the monitor reads a local run's.
//!
//! Exit codes: 0 the run ended and its files are here; 1 the rig box's link was lost, or a
//! child on the rig box failed (the message names which, and how); 2 the rig box refused the
//! run (busy, another version, an option), or no rig box answered.

use crate::BadInput;
use crate::net::{self, Keys, Role, SERVE_KEY};
use crate::ping::Pinger;
use crate::routes::{Side, mirror};
use anyhow::{Context, Result, anyhow, bail};
use link::protocol::remote::{Answer, BRIDGE_STATS_FILE, BridgeStats, Finished, RunRequest};
use link::{Link, ServiceNames};
use runtime::Shutdown;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};

/// `bridge attach`'s options.
#[derive(Debug, Clone, clap::Args)]
pub struct AttachArgs {
    /// The rig box's `bridge serve` endpoint (`tcp/192.168.1.20:7447`).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: String,
    /// The run request (JSON, `link::protocol::remote::RunRequest`), as the monitor wrote it.
    #[arg(long, value_name = "FILE")]
    pub request: PathBuf,
    /// The monitor's output directory: the children's stats files and logs go here.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// How long the rig box gets to answer and to bring the run's links up.
    #[arg(long, value_name = "DURATION", default_value = "10s", value_parser = humantime::parse_duration)]
    pub startup_timeout: Duration,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub parent: runtime::ParentArgs,
}

/// A refusal by the rig box, or no rig box: bad input to the run (exit 2).
pub use crate::BadInput as Refused;

/// How long the monitor's end keeps mirroring after it asked the rig box to stop, for the
/// children's last samples, their Stop and their files.
const STOP_GRACE: Duration = Duration::from_secs(8);
/// How long a publish into this host's services waits for a full subscriber (the monitor's
/// taps in lockstep), as a child's sends wait for the monitor (`--peer-timeout`'s default).
const LOCAL_BLOCK: Duration = link::child::DEFAULT_TIMEOUT;
/// How soon a request nobody answered is asked again.
const ASK_AGAIN: Duration = Duration::from_millis(100);

/// Runs the monitor's side of one remote run; `bridge.json` in the output directory says what
/// the bridges did, however the run ended.
pub fn attach(a: &AttachArgs, shutdown: &Shutdown) -> Result<()> {
    let text = std::fs::read_to_string(&a.request)
        .with_context(|| format!("reading {}", a.request.display()))?;
    let request: RunRequest = serde_json::from_str(&text)
        .map_err(|e| BadInput(format!("{} is not a run request: {e}", a.request.display())))?;
    let mut stats = BridgeStats {
        endpoint: a.connect.clone(),
        monitor_host: request.monitor_host.clone(),
        controller_on: request.controller_on,
        ..BridgeStats::default()
    };
    let result = run(a, &request, &text, shutdown, &mut stats);
    if let Err(e) = &result {
        stats.failure = Some(format!("{e:#}"));
    }
    let path = a.out.join(BRIDGE_STATS_FILE);
    std::fs::write(&path, serde_json::to_string_pretty(&stats)?)
        .with_context(|| format!("writing {}", path.display()))?;
    result
}

/// The run itself: [`attach`] without the stats file.
fn run(
    a: &AttachArgs,
    request: &RunRequest,
    text: &str,
    shutdown: &Shutdown,
    stats: &mut BridgeStats,
) -> Result<()> {
    let names = ServiceNames::new(&request.prefix)?;
    let keys = Keys::new(&request.prefix)?;
    let session = net::open(Role::Connect, &a.connect)?;
    let link = Link::open("bridge-monitor")?;
    // Every route, before the request: what the rig box sends once it starts is caught.
    let mut mirror = mirror(
        Side::Monitor,
        request.clock,
        request.controller_on,
        &link,
        &session,
        &names,
    )?;
    let finished = session
        .declare_subscriber(keys.finished())
        .wait()
        .map_err(|e| anyhow!("declaring {}: {e}", keys.finished()))?;
    let rig = net::watch_alive(&session, &keys, Side::Rig.name())?;
    let _token = session
        .liveliness()
        .declare_token(keys.alive(Side::Monitor.name()))
        .wait()
        .map_err(|e| anyhow!("declaring the monitor's liveliness: {e}"))?;
    let answer = ask_for_run(&session, a, text.as_bytes())?;
    let accepted = match serde_json::from_slice::<Answer>(&answer).map_err(|e| {
        Refused(format!(
            "the rig box at {} answered something else: {e}",
            a.connect
        ))
    })? {
        Answer::Accepted(acc) => acc,
        Answer::Refused(why) => bail!(Refused(format!(
            "the rig box at {} refused the run: {why}",
            a.connect
        ))),
    };
    stats.rig_box = Some(accepted.clone());
    eprintln!(
        "bridge: the rig box {} ({}) runs {} on rig {}; its files: {}",
        accepted.host, a.connect, request.prefix, accepted.rig, accepted.dir
    );
    let lost = || {
        anyhow!(
            "lost the link to the rig box {} at {}: its bridge is gone or the network is down",
            accepted.host,
            a.connect
        )
    };
    if let Some(f) = wait_for_rig(a, &accepted.host, &rig, &finished, shutdown, &lost)? {
        // The run ended before its links came up: its files say why.
        stats.monitor = mirror.counts();
        return hand_over(a, &f, stats);
    }
    // The events first, as each child opens its events before its data ports.
    for r in mirror.control.iter_mut().chain(mirror.data.iter_mut()) {
        r.attach(&link, LOCAL_BLOCK)?;
    }
    let mut ping = Pinger::new(keys.ping());
    let mut asked_stop: Option<Instant> = None;
    let ended = loop {
        let moved = mirror.pump()?;
        ping.tick(&session);
        if let Ok(Some(f)) = finished.try_recv() {
            // What was sent before the files: every sample, then the Stop events.
            while mirror.pump()? {}
            break Ok(Some(f.payload().to_bytes().into_owned()));
        }
        if let Ok(Some(s)) = rig.try_recv()
            && s.kind() == SampleKind::Delete
        {
            while mirror.pump()? {}
            break Err(lost());
        }
        if shutdown.requested() {
            match asked_stop {
                None => {
                    session
                        .put(keys.stop(), Vec::<u8>::new())
                        .wait()
                        .map_err(|e| anyhow!("asking the rig box to stop: {e}"))?;
                    asked_stop = Some(Instant::now());
                }
                Some(t) if t.elapsed() > STOP_GRACE => {
                    break Err(anyhow!(
                        "the rig box did not hand back the run's files within {STOP_GRACE:?} of the stop"
                    ));
                }
                Some(_) => {}
            }
        }
        if !moved {
            std::thread::sleep(mirror.idle);
        }
    };
    stats.monitor = mirror.counts();
    stats.network = ping.round_trips();
    match ended? {
        Some(f) => hand_over(a, &f, stats),
        None => Ok(()),
    }
}

/// Asks the rig box for the run: again every [`ASK_AGAIN`] while nobody answers (the session's
/// connection comes up in the background), for half of `--startup-timeout` (the rest is the rig
/// box's, to bring the run's links up; the monitor waits that long in all). Its answer, or no
/// rig box (bad input: nothing was started).
fn ask_for_run(session: &zenoh::Session, a: &AttachArgs, request: &[u8]) -> Result<Vec<u8>> {
    let t = Instant::now();
    let patience = a.startup_timeout / 2;
    loop {
        let left = patience.saturating_sub(t.elapsed());
        match net::ask(session, SERVE_KEY, request.to_vec(), left.max(ASK_AGAIN)) {
            Ok(answer) => return Ok(answer),
            Err(e) if t.elapsed() + ASK_AGAIN >= patience => {
                bail!(Refused(format!(
                    "no rig box answered at {}: {e:#}",
                    a.connect
                )))
            }
            Err(_) => std::thread::sleep(ASK_AGAIN),
        }
    }
}

/// Waits until the rig box's links are up: only then are this side's publishers opened, so
/// the monitor's Ready (sent once it sees them) reaches a plant that is there to take it.
/// The rig box's files instead, if the run ended before.
fn wait_for_rig(
    a: &AttachArgs,
    host: &str,
    rig: &Subscriber<FifoChannelHandler<Sample>>,
    finished: &Subscriber<FifoChannelHandler<Sample>>,
    shutdown: &Shutdown,
    lost: &dyn Fn() -> anyhow::Error,
) -> Result<Option<Vec<u8>>> {
    let t = Instant::now();
    loop {
        match rig.recv_timeout(Duration::from_millis(20)) {
            Ok(Some(s)) if s.kind() == SampleKind::Put => return Ok(None),
            Ok(Some(_)) => return Err(lost()),
            _ => {}
        }
        if let Ok(Some(f)) = finished.try_recv() {
            return Ok(Some(f.payload().to_bytes().into_owned()));
        }
        if shutdown.requested() {
            bail!("interrupted before the rig box's links came up");
        }
        if t.elapsed() > a.startup_timeout {
            bail!(
                "the rig box {host} did not bring the run's links up within {:?}",
                a.startup_timeout
            );
        }
    }
}

/// Writes what the rig box handed back where the monitor reads a local run's files, and its
/// counts into `stats`; a child that failed there fails this process, with its description.
fn hand_over(a: &AttachArgs, bytes: &[u8], stats: &mut BridgeStats) -> Result<()> {
    let f: Finished = serde_json::from_slice(bytes).context("the rig box's files")?;
    let write = |name: &str, text: &str| {
        let p = a.out.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    if let Some(s) = &f.plant_stats {
        write("plant.json", s)?;
    }
    if let Some(s) = &f.controller_stats {
        write("controller.json", s)?;
    }
    write("plant.log", &f.plant_log)?;
    // A controller on this host writes its own log here.
    if f.exits.iter().any(|(name, _)| name == "controller-proc") {
        write("controller.log", &f.controller_log)?;
    }
    stats.rig.clone_from(&f.bridge);
    stats.exits.clone_from(&f.exits);
    stats.stopped_because.clone_from(&f.stopped_because);
    let failed: Vec<String> = f
        .exits
        .iter()
        .zip(&f.succeeded)
        .filter(|(_, ok)| !**ok)
        .map(|((name, how), _)| {
            let log = if name == "plant-proc" {
                &f.plant_log
            } else {
                &f.controller_log
            };
            let error = log
                .lines()
                .rev()
                .find(|l| l.contains(": error: "))
                .unwrap_or("");
            format!("on the rig box, {name} {how}: {error}")
        })
        .collect();
    if !failed.is_empty() {
        bail!("{}", failed.join("; "));
    }
    if let Some(why) = f.stopped_because {
        eprintln!("bridge: the rig box stopped the run: {why}");
    }
    Ok(())
}
