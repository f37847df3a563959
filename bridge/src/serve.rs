//! `bridge serve`: the rig box's side of a remote run. It takes one run request at a time on
//! [`SERVE_KEY`](crate::net::SERVE_KEY), starts `controller-proc` and `plant-proc` as a local
//! monitor would, mirrors their services to the monitor's host, and stops them when the run
//! ends, when the monitor asks, or when the monitor's link is lost.
//!
//! What is the rig box's own to decide, whatever the request says: the rig and its
//! calibration (`--rig`, `--rig-calibration`), every path (the run's directory under `--dir`),
//! the children's parent (this process: a killed bridge takes its children down, and the
//! plant leaves the rig at zero force and in its safe state), and the CPUs (`--cpu`, or the
//! request's if this host has them). The safety rules run in the plant, here: a lost network
//! is a lost monitor, on which the plant is stopped as on SIGTERM.

use crate::BadInput;
use crate::mirror::Mirror;
use crate::net::{self, Keys, Role, SERVE_KEY};
use crate::routes::{Side, mirror};
use anyhow::{Context, Result, anyhow, bail};
use clap::Parser;
use link::protocol::remote::{
    Accepted, Answer, ControllerOn, Finished, REMOTE_VERSION, RouteCount, RunRequest,
};
use link::{Link, ServiceNames};
use rig::RigSpec;
use runtime::{ChildGuard, ParentArgs, Shutdown};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::query::{Query, Queryable};
use zenoh::sample::SampleKind;

/// `bridge serve`'s options.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// The zenoh endpoint to listen on (`tcp/0.0.0.0:7447`; `tcp/127.0.0.1:7447` for this host
    /// alone).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: String,
    /// The rig the plant drives: `sim`, `udp://ADDR`, `serial:PATH` (as `plant-proc --rig`).
    #[arg(long, value_name = "RIG", default_value = "sim", value_parser = clap::value_parser!(RigSpec))]
    pub rig: RigSpec,
    /// The rig's calibration (`rig.toml`), for a rig that reports counts.
    #[arg(long, value_name = "FILE")]
    pub rig_calibration: Option<PathBuf>,
    /// Where each run's files go (a directory per run, named by its prefix).
    #[arg(long, value_name = "DIR", default_value = "out/serve")]
    pub dir: PathBuf,
    /// Where `plant-proc` and `controller-proc` are (default: beside this binary).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
    /// Pin both children to this CPU (repeatable), instead of the CPUs the request names.
    #[arg(long = "cpu", value_name = "N")]
    pub cpus: Vec<usize>,
    /// Serve this many runs, then exit (default: until stopped).
    #[arg(long, value_name = "N")]
    pub runs: Option<u64>,
    /// How long the monitor gets to show itself, and the children to come up.
    #[arg(long, value_name = "DURATION", default_value = "10s", value_parser = humantime::parse_duration)]
    pub startup_timeout: Duration,
}

/// How long the children get to stop after a stop request before they are killed.
const CHILD_GRACE: Duration = Duration::from_secs(3);
/// How long the rig box waits, after handing back a run's files, for the monitor's end to
/// take them and go.
const HANDOVER: Duration = Duration::from_secs(5);
/// The largest run request read: a scenario file (at most 1 MiB, `runtime::input`) and two
/// command lines.
const MAX_REQUEST: usize = 2 * runtime::input::MAX_INPUT_BYTES;
/// How much of a child's log goes back to the monitor.
const LOG_TAIL: u64 = 64 * 1024;

/// Serves runs until `shutdown` (or `--runs`).
pub fn serve(a: &ServeArgs, shutdown: &Shutdown) -> Result<()> {
    let bins = Bins::find(a.bin_dir.as_deref())?;
    if let Some(c) = &a.rig_calibration {
        // Read now: a bad file is refused at start, not at the first run.
        rig::calibration::Calibration::load(c)
            .map_err(|e| BadInput(format!("--rig-calibration {}: {e:#}", c.display())))?;
    }
    std::fs::create_dir_all(&a.dir).with_context(|| format!("creating {}", a.dir.display()))?;
    let session = net::open(Role::Listen, &a.listen)?;
    let queryable = session
        .declare_queryable(SERVE_KEY)
        .wait()
        .map_err(|e| anyhow!("declaring {SERVE_KEY}: {e}"))?;
    eprintln!(
        "bridge: serving runs on {} (rig {}, files in {})",
        a.listen,
        a.rig,
        a.dir.display()
    );
    let mut served = 0;
    while !shutdown.requested() && a.runs.is_none_or(|n| served < n) {
        let Some(query) = queryable
            .recv_timeout(Duration::from_millis(100))
            .map_err(|e| anyhow!("reading {SERVE_KEY}: {e}"))?
        else {
            continue;
        };
        let request = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        match Run::start(a, &bins, &session, &request) {
            Ok(mut run) => {
                reply(&query, &Answer::Accepted(run.accepted.clone()))?;
                // Its end goes out when it is dropped: now, not when the run ends.
                drop(query);
                served += 1;
                let prefix = run.names.prefix().to_owned();
                match run.watch(a, &session, &queryable, shutdown) {
                    Ok(()) => eprintln!("bridge: run {prefix} done ({})", run.dir.display()),
                    Err(e) => eprintln!("bridge: run {prefix} failed: {e:#}"),
                }
            }
            Err(e) => {
                eprintln!("bridge: refused a run: {e:#}");
                reply(&query, &Answer::Refused(format!("{e:#}")))?;
            }
        }
    }
    Ok(())
}

fn reply(query: &zenoh::query::Query, answer: &Answer) -> Result<()> {
    query
        .reply(query.key_expr().clone(), serde_json::to_vec(answer)?)
        .wait()
        .map_err(|e| anyhow!("answering {SERVE_KEY}: {e}"))
}

/// How long a plant whose controller was on the lost monitor's host gets to find it lost by
/// itself (its command publisher here is closed: the `controller_lost` rule, at its next tick)
/// before it is stopped: 100 ticks at 1 kHz, so that the run ends as the tripped run it is.
const CONTROLLER_LOST_GRACE: Duration = Duration::from_millis(100);

/// Why the rig box stops a run, and since when.
struct Stopping {
    /// The run's prefix, for the log.
    prefix: String,
    why: Option<String>,
    since: Option<Instant>,
    /// The plant is not stopped before this (its own rules act first).
    not_before: Option<Instant>,
}

impl Stopping {
    fn new(prefix: &str) -> Self {
        Self {
            prefix: prefix.to_owned(),
            why: None,
            since: None,
            not_before: None,
        }
    }

    /// A reason to stop (the first one given is the one reported, and logged at once).
    fn because(&mut self, why: String) {
        if self.why.is_none() {
            eprintln!("bridge: run {}: {why}", self.prefix);
            self.why = Some(why);
        }
    }

    /// A reason to stop, the plant left `grace` to end by itself first.
    fn because_after(&mut self, why: String, grace: Duration) {
        if self.why.is_none() {
            self.not_before = Some(Instant::now() + grace);
        }
        self.because(why);
    }

    /// Once there is a reason: the plant is stopped first (it stops at its next tick, zero
    /// force and the rig's safe stop, and its Stop stops the controller), every child after
    /// [`CHILD_GRACE`].
    fn act(&mut self, procs: &[ChildGuard]) {
        if self.why.is_none() || self.not_before.is_some_and(|t| Instant::now() < t) {
            return;
        }
        match self.since {
            None => {
                eprintln!("bridge: run {}: stopping the plant", self.prefix);
                for c in procs.iter().filter(|c| c.name() == "plant-proc") {
                    c.terminate();
                }
                self.since = Some(Instant::now());
            }
            Some(t) if t.elapsed() > CHILD_GRACE => {
                for c in procs {
                    c.terminate();
                }
            }
            Some(_) => {}
        }
    }
}

/// The children's programs.
struct Bins {
    plant: PathBuf,
    controller: PathBuf,
}

impl Bins {
    fn find(dir: Option<&Path>) -> Result<Self> {
        let dir = match dir {
            Some(d) => d.to_path_buf(),
            None => std::env::current_exe()?
                .parent()
                .context("this binary has no directory")?
                .to_path_buf(),
        };
        let find = |name: &str| {
            let p = dir.join(name);
            if p.exists() {
                Ok(p)
            } else {
                Err(BadInput(format!(
                    "{} not found: build every binary first (`cargo build --release --workspace`), or pass --bin-dir",
                    p.display()
                )))
            }
        };
        Ok(Self {
            plant: find("plant-proc")?,
            controller: find("controller-proc")?,
        })
    }
}

/// One run under way on this host.
struct Run {
    names: ServiceNames,
    dir: PathBuf,
    accepted: Accepted,
    /// The node of the mirror's ports, alive as long as they are.
    _link: Link,
    mirror: Mirror,
    /// The controller (unless it runs on the monitor's host), then the plant.
    procs: Vec<ChildGuard>,
    monitor_host: String,
    controller_on: ControllerOn,
}

impl Run {
    /// Checks `request`, makes the run's directory, opens the mirror (its subscribers before
    /// the children, as a monitor's are) and starts the children; a refusal says why.
    fn start(a: &ServeArgs, bins: &Bins, session: &zenoh::Session, request: &[u8]) -> Result<Self> {
        let (r, names, mut controller, mut plant) = read_request(request)?;
        let name = r.prefix.replace('/', "_");
        if name.starts_with('.') {
            bail!(
                "prefix {:?}: a run's directory may not start with '.'",
                r.prefix
            );
        }
        let dir = a.dir.join(name);
        if dir.exists() {
            bail!(
                "{} exists: a run of this prefix was served before",
                dir.display()
            );
        }
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let scenario = dir.join("scenario.toml");
        std::fs::write(&scenario, &r.scenario_toml)?;
        runtime::load_scenario(&scenario).context("the request's scenario")?;
        let cpus = Self::cpus(a, &plant.run.rt.cpus);
        for (run, stem) in [
            (&mut controller.run, "controller"),
            (&mut plant.run, "plant"),
        ] {
            run.scenario.clone_from(&scenario);
            run.stats_out = Some(dir.join(format!("{stem}.json")));
            run.parent = ParentArgs::this_process();
            run.rt.cpus.clone_from(&cpus);
        }
        plant.rig = a.rig.clone();
        plant.rig_calibration.clone_from(&a.rig_calibration);
        plant.expect_monitor = true;
        plant.controller_remote = r.controller_on == ControllerOn::Workstation;
        let link = Link::open("bridge-rig")?;
        // A live process on this prefix here: refused before anything of it is touched.
        link.claim(&names)?;
        let mut mirror = mirror(Side::Rig, r.clock, r.controller_on, &link, session, &names)?;
        // What comes from the monitor's host (its events and changes; the commands of a
        // controller there) is published from before the children start: the plant finds its
        // peers' publishers as it would on one host.
        for c in mirror.control.iter_mut().chain(mirror.data.iter_mut()) {
            c.attach(&link, link::protocol::EVENT_SEND_TIMEOUT)?;
        }
        let mut procs = Vec::new();
        if r.controller_on == ControllerOn::RigBox {
            procs.push(spawn(
                &bins.controller,
                "controller-proc",
                &controller.to_args(),
                &dir,
            )?);
        }
        procs.push(spawn(&bins.plant, "plant-proc", &plant.to_args(), &dir)?);
        let host = runtime::machine::hostname();
        eprintln!(
            "bridge: run {} for {} on {}, the controller on the {} ({})",
            r.prefix,
            r.monitor_host,
            r.clock,
            r.controller_on,
            dir.display()
        );
        Ok(Self {
            accepted: Accepted {
                version: REMOTE_VERSION,
                host,
                rig: a.rig.to_string(),
                dir: dir.display().to_string(),
            },
            names,
            dir,
            _link: link,
            mirror,
            procs,
            monitor_host: r.monitor_host,
            controller_on: r.controller_on,
        })
    }

    /// `--cpu`; else, when the request pins the children (the monitor's host chose to), this
    /// host's own default for a pinned pair (`runtime::machine::default_shared_cpu`: the
    /// evidence is there), since the monitor's host numbers its CPUs, not these.
    fn cpus(a: &ServeArgs, asked: &[usize]) -> Vec<usize> {
        if !a.cpus.is_empty() {
            return a.cpus.clone();
        }
        if asked.is_empty() {
            return Vec::new();
        }
        runtime::machine::default_shared_cpu(&runtime::InForce::probe().affinity)
            .into_iter()
            .collect()
    }

    /// Mirrors the run until both children have exited, stopping them on the monitor's
    /// request, a lost monitor or `shutdown`; then hands back their files.
    fn watch(
        &mut self,
        a: &ServeArgs,
        session: &zenoh::Session,
        queryable: &Queryable<FifoChannelHandler<Query>>,
        shutdown: &Shutdown,
    ) -> Result<()> {
        let keys = Keys::new(self.names.prefix())?;
        let monitor = net::watch_alive(session, &keys, Side::Monitor.name())?;
        let stop = session
            .declare_subscriber(keys.stop())
            .wait()
            .map_err(|e| anyhow!("declaring {}: {e}", keys.stop()))?;
        // Answered on zenoh's own thread, at once: the round trip is the network's.
        let _ping = session
            .declare_queryable(keys.ping())
            .callback(|q| {
                let _ = q
                    .reply(q.key_expr().clone(), Vec::<u8>::new())
                    .express(true)
                    .wait();
            })
            .wait()
            .map_err(|e| anyhow!("declaring {}: {e}", keys.ping()))?;
        let started = Instant::now();
        let mut token = None;
        let mut monitor_seen = false;
        let mut stopping = Stopping::new(self.names.prefix());
        loop {
            let moved = self.mirror.pump()?;
            if token.is_none() && self.mirror.data.iter().all(|r| r.peers() >= 1) {
                token = Some(
                    session
                        .liveliness()
                        .declare_token(keys.alive(Side::Rig.name()))
                        .wait()
                        .map_err(|e| anyhow!("declaring the rig box's liveliness: {e}"))?,
                );
            }
            while let Ok(Some(s)) = monitor.try_recv() {
                match s.kind() {
                    SampleKind::Put => monitor_seen = true,
                    SampleKind::Delete => {
                        let why = format!(
                            "the monitor's link was lost ({} is gone or the network is down)",
                            self.monitor_host
                        );
                        if self.controller_on == ControllerOn::Workstation {
                            // The controller there is lost with it: its commands' publisher
                            // here goes, and the plant's `controller_lost` rule zeroes the
                            // force at its next tick and ends the run.
                            for r in self.mirror.data.iter_mut().filter(|r| r.incoming()) {
                                r.detach();
                            }
                            stopping.because_after(why, CONTROLLER_LOST_GRACE);
                        } else {
                            stopping.because(why);
                        }
                    }
                }
            }
            if !monitor_seen && started.elapsed() > a.startup_timeout {
                stopping.because(format!(
                    "the monitor did not show itself within {:?}",
                    a.startup_timeout
                ));
            }
            if let Ok(Some(_)) = stop.try_recv() {
                stopping.because("the monitor asked to stop".to_owned());
            }
            if shutdown.requested() {
                stopping.because("the rig box's bridge was stopped".to_owned());
            }
            self.refuse_others(queryable)?;
            stopping.act(&self.procs);
            let exited = self
                .procs
                .iter_mut()
                .all(|c| matches!(c.try_wait(), Ok(Some(_)) | Err(_)));
            if exited {
                break;
            }
            if !moved {
                std::thread::sleep(self.mirror.idle);
            }
        }
        // What the children sent last.
        while self.mirror.pump()? {}
        let finished = self.finished(stopping.why);
        let handed = session
            .put(keys.finished(), serde_json::to_vec(&finished)?)
            .congestion_control(net::CONGESTION)
            .wait()
            .map_err(|e| anyhow!("handing back the run's files: {e}"));
        write_counts(&self.dir.join("bridge.json"), &self.mirror.counts());
        // The monitor's end takes the files and goes; a lost one does not hold this host.
        let t = Instant::now();
        while handed.is_ok() && t.elapsed() < HANDOVER {
            match monitor.recv_timeout(Duration::from_millis(50)) {
                Ok(Some(s)) if s.kind() == SampleKind::Delete => break,
                Err(_) => break,
                _ => {}
            }
        }
        drop(token);
        handed
    }

    /// Another monitor's request while this run goes on: refused, with whose run it is.
    fn refuse_others(&self, queryable: &Queryable<FifoChannelHandler<Query>>) -> Result<()> {
        while let Ok(Some(q)) = queryable.try_recv() {
            let busy = format!(
                "busy: run {} for {} is under way on this rig box",
                self.names.prefix(),
                self.monitor_host
            );
            reply(&q, &Answer::Refused(busy))?;
        }
        Ok(())
    }

    /// The children's stats, logs and exits.
    fn finished(&mut self, stopped_because: Option<String>) -> Finished {
        let mut f = Finished {
            plant_stats: std::fs::read_to_string(self.dir.join("plant.json")).ok(),
            controller_stats: std::fs::read_to_string(self.dir.join("controller.json")).ok(),
            plant_log: tail(&self.dir.join("plant.log")),
            controller_log: tail(&self.dir.join("controller.log")),
            stopped_because,
            ..Finished::default()
        };
        for c in &mut self.procs {
            let status = c.stop(Duration::ZERO);
            f.exits.push((
                c.name().to_owned(),
                status.map_or_else(|| "was killed".to_owned(), runtime::describe_exit),
            ));
            f.succeeded.push(status.is_some_and(|s| s.success()));
        }
        f.bridge = self.mirror.counts();
        f
    }
}

/// The run request in `bytes`, checked, its services' names, and the children's options parsed
/// by their own parsers.
fn read_request(
    bytes: &[u8],
) -> Result<(
    RunRequest,
    ServiceNames,
    controller_proc::cli::Args,
    plant_proc::cli::Args,
)> {
    if bytes.len() > MAX_REQUEST {
        bail!(
            "a request of {} bytes: at most {MAX_REQUEST} are read (a scenario file is at most \
             1 MiB)",
            bytes.len()
        );
    }
    let r: RunRequest =
        serde_json::from_slice(bytes).context("the request is not a run request")?;
    if r.version != REMOTE_VERSION {
        bail!(
            "the monitor speaks remote version {}, this rig box {REMOTE_VERSION}",
            r.version
        );
    }
    let names = ServiceNames::new(&r.prefix).context("prefix")?;
    Keys::new(&r.prefix)?;
    let line = |program: &str, args: &[String]| -> Vec<String> {
        std::iter::once(program.to_owned())
            .chain(args.iter().cloned())
            .collect()
    };
    let controller =
        controller_proc::cli::Args::try_parse_from(line("controller-proc", &r.controller_args))
            .map_err(|e| anyhow!("controller-proc's options: {}", e.to_string().trim()))?;
    let plant = plant_proc::cli::Args::try_parse_from(line("plant-proc", &r.plant_args))
        .map_err(|e| anyhow!("plant-proc's options: {}", e.to_string().trim()))?;
    for (who, run) in [
        ("controller-proc", &controller.run),
        ("plant-proc", &plant.run),
    ] {
        if run.prefix != r.prefix || run.clock != r.clock {
            bail!("{who}'s options name another prefix or clock than the request");
        }
    }
    Ok((r, names, controller, plant))
}

/// Starts `program` as `name` with `args`, its stderr into `dir/<stem>.log`
/// (`runtime::ChildGuard::spawn_logged`: a terminal's Ctrl-C reaches this bridge alone, which
/// stops the plant first).
fn spawn(program: &Path, name: &str, args: &[String], dir: &Path) -> Result<ChildGuard> {
    let log = dir.join(format!("{}.log", name.trim_end_matches("-proc")));
    Ok(ChildGuard::spawn_logged(name, program, args, &log)?)
}

/// The last [`LOG_TAIL`] bytes of `path` (empty if it cannot be read).
fn tail(path: &Path) -> String {
    use std::io::{Read, Seek, SeekFrom};
    let Ok(mut f) = std::fs::File::open(path) else {
        return String::new();
    };
    let len = f.metadata().map_or(0, |m| m.len());
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(LOG_TAIL)));
    let mut bytes = Vec::new();
    let _ = f.take(LOG_TAIL).read_to_end(&mut bytes);
    String::from_utf8_lossy(&bytes).into_owned()
}

/// Writes a bridge's route counts as `bridge.json` (best effort: the report says when it is
/// missing).
pub fn write_counts(path: &Path, counts: &[RouteCount]) {
    if let Ok(text) = serde_json::to_string_pretty(counts) {
        let _ = std::fs::write(path, text);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::Clock;

    fn request(controller: &[&str], plant: &[&str], prefix: &str) -> Vec<u8> {
        let own = |extra: &[&str]| -> Vec<String> {
            [
                "--prefix",
                "p1",
                "--scenario",
                "s.toml",
                "--clock",
                "realtime",
            ]
            .iter()
            .chain(extra)
            .map(|s| (*s).to_owned())
            .collect()
        };
        serde_json::to_vec(&RunRequest {
            version: REMOTE_VERSION,
            prefix: prefix.to_owned(),
            clock: Clock::Realtime,
            scenario_toml: String::new(),
            controller_on: ControllerOn::RigBox,
            controller_args: own(controller),
            plant_args: own(plant),
            monitor_host: "ws".to_owned(),
        })
        .unwrap()
    }

    fn refusal(bytes: &[u8]) -> String {
        format!("{:#}", read_request(bytes).unwrap_err())
    }

    #[test]
    fn a_request_is_checked_and_its_refusal_says_why() {
        assert!(read_request(&request(&[], &[], "p1")).is_ok());
        assert!(refusal(b"{not json").contains("not a run request"));
        let mut v: serde_json::Value = serde_json::from_slice(&request(&[], &[], "p1")).unwrap();
        v["version"] = 99.into();
        let old = refusal(&serde_json::to_vec(&v).unwrap());
        assert!(old.contains("remote version 99"), "{old}");
        let bad = refusal(&request(&["--bogus"], &[], "p1"));
        assert!(
            bad.contains("controller-proc's options") && bad.contains("--bogus"),
            "{bad}"
        );
        let rig = refusal(&request(&[], &["--rig", "tcp://x"], "p1"));
        assert!(rig.contains("plant-proc's options"), "{rig}");
        let other = refusal(&request(&[], &[], "p2"));
        assert!(other.contains("another prefix"), "{other}");
        let key = refusal(&request(&[], &[], "a//b"));
        assert!(key.contains("zenoh key") || key.contains("prefix"), "{key}");
        let huge = refusal(&vec![b' '; MAX_REQUEST + 1]);
        assert!(huge.contains("at most"), "{huge}");
    }
}
