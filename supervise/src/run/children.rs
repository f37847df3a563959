//! The children of a run: started ([`Children::spawn`]), waited for until every link is up
//! ([`Children::connect`]), stopped in order at the end ([`Children::stop`]), and a failed one
//! described.

use super::feed::Feed;
use super::finish::Ending;
use super::params::ParamsPort;
use super::plan::Plan;
use crate::rig_choice::{Line, RigChoice, StartedEmulator, start_emulator};
use anyhow::{Context, Result, bail};
use link::child::ChildArgs;
use link::protocol::remote::{ControllerOn, REMOTE_VERSION, RunRequest};
use link::protocol::{MonitorPorts, read_stats};
use link::{Clock, RunEventKind, Wait};
use runtime::{ChildGuard, ParentArgs, RtArgs, Shutdown};
use std::path::Path;
use std::time::{Duration, Instant};

/// How often the monitor looks for its links while they come up: often, since the plant's
/// first tick waits for the monitor's Ready (a look costs a few microseconds).
const LINK_POLL: Duration = Duration::from_micros(100);
/// How long a child gets to exit by itself, and again after SIGTERM, at the end of a run.
const CHILD_EXIT_GRACE: Duration = Duration::from_secs(3);
/// The name of a remote run's only child, `bridge attach`.
pub(super) const BRIDGE: &str = "bridge";
/// The run request a remote run's bridge hands the rig box, in the output directory.
pub(super) const REMOTE_REQUEST_FILE: &str = "remote-request.json";

/// The processes of a run.
pub(super) struct Children {
    /// `controller-proc`, then `plant-proc` or the `bridge` that stands for it (stopped in the
    /// reverse order); a remote run with the controller on the rig box has the bridge alone.
    pub(super) procs: Vec<ChildGuard>,
    /// `rig-emulator`, with `--rig emulator` (stopped last).
    pub(super) emulator: Option<StartedEmulator>,
}

impl Children {
    /// Starts the emulator if there is one (the plant opens its session when it starts), the
    /// controller and the plant, each told the run's prefix and `scenario` (every fault, the
    /// stall too, reaches the children through the scenario file); the plant also the rig's
    /// `rig_calibration` (`rig.toml` in the output directory), when the run has one.
    pub(super) fn spawn(
        plan: &Plan,
        scenario: &Path,
        rig_calibration: Option<&Path>,
    ) -> Result<Self> {
        let run = |plant: bool| {
            let stem = if plant { "plant" } else { "controller" };
            let mut run = ChildArgs::new(plan.prefix(), scenario, plan.clock);
            run.stats_out = Some(plan.out.join(format!("{stem}.json")));
            run.rt = plan.rt.rt_args(plant);
            // Its parent-death signal: a monitor killed outright takes its children with it.
            run.parent = ParentArgs::this_process();
            run
        };
        let mut controller = controller_proc::cli::Args::new(run(false));
        controller.wait = plan.wait;
        controller.anticipate = plan.anticipate;
        let calibration = rig_calibration.map(Path::to_path_buf);
        let emulator = match (&plan.bins.emulator, &plan.rig) {
            (Some(bin), RigChoice::Emulator(line)) => {
                // The emulator runs at the plant's priority, on any CPU.
                let rt = RtArgs {
                    cpus: Vec::new(),
                    ..plan.rt.rt_args(true)
                };
                let mut args = rt.to_args();
                if let (Line::Serial, Some(c)) = (line, &calibration) {
                    args.extend(["--calibration".to_owned(), c.display().to_string()]);
                }
                Some(start_emulator(
                    bin,
                    *line,
                    scenario,
                    &plan.out,
                    plan.startup_timeout,
                    &args,
                )?)
            }
            _ => None,
        };
        let mut plant = plant_proc::cli::Args::new(run(true));
        plant.run.startup_timeout = plan.startup_timeout;
        plant.expect_monitor = true;
        plant.rig = match (&emulator, &plan.rig) {
            (Some(e), _) => e.spec.clone(),
            (None, RigChoice::Spec(spec)) => spec.clone(),
            (None, RigChoice::Emulator(_)) => {
                bail!("--rig {}: no rig-emulator binary found", plan.rig)
            }
        };
        plant.rig_calibration = calibration;
        if plan.clock == Clock::Lockstep && plan.wait == Wait::Spin {
            plant.wait = Wait::Spin;
        }
        if let (Some(remote), Some(bridge)) = (&plan.remote, &plan.bins.bridge) {
            // The same children, started on the rig box by its bridge: their command lines go
            // in the request, and the bridge here stands for them (for the plant alone, with
            // the controller here: then it is started here, first, as on one host).
            let request = RunRequest {
                version: REMOTE_VERSION,
                prefix: plan.prefix().to_owned(),
                clock: plan.clock,
                scenario_toml: std::fs::read_to_string(scenario)
                    .with_context(|| format!("reading {}", scenario.display()))?,
                controller_on: remote.controller_on,
                controller_args: controller.to_args(),
                plant_args: plant.to_args(),
                monitor_host: runtime::machine::hostname(),
            };
            let path = plan.out.join(REMOTE_REQUEST_FILE);
            std::fs::write(&path, serde_json::to_string_pretty(&request)?)
                .with_context(|| format!("writing {}", path.display()))?;
            let args: Vec<String> = [
                "attach",
                "--connect",
                &remote.endpoint,
                "--request",
                &path.display().to_string(),
                "--out",
                &plan.out.display().to_string(),
                "--startup-timeout",
                &humantime::format_duration(plan.startup_timeout).to_string(),
            ]
            .iter()
            .map(|s| (*s).to_owned())
            .chain(ParentArgs::this_process().to_args())
            .collect();
            let mut procs = Vec::new();
            if remote.controller_on == ControllerOn::Workstation {
                procs.push(spawn_one(plan, "controller-proc", &controller.to_args())?);
            }
            procs.push(spawn_program(plan, bridge, BRIDGE, &args)?);
            return Ok(Self { procs, emulator });
        }
        let procs = vec![
            spawn_one(plan, "controller-proc", &controller.to_args())?,
            spawn_one(plan, "plant-proc", &plant.to_args())?,
        ];
        Ok(Self { procs, emulator })
    }

    /// Whether this is a remote run whose bridge exited with code 2: the rig box refused the
    /// run, or none answered.
    fn refused(&mut self) -> bool {
        self.procs.iter_mut().any(|c| {
            c.name() == BRIDGE && matches!(c.try_wait(), Ok(Some(s)) if s.code() == Some(2))
        })
    }

    /// Asks the child that stands for the plant to stop (SIGTERM): the plant, or in a remote
    /// run the bridge, which asks the rig box to stop its plant. The plant's Stop then stops
    /// the controller.
    pub(super) fn stop_plant(&self) {
        for c in self
            .procs
            .iter()
            .filter(|c| c.name() == "plant-proc" || c.name() == BRIDGE)
        {
            c.terminate();
        }
    }

    /// Waits until every link of `ports` is up, sends the planned parameter changes, then says
    /// so (the plant's first tick waits for
    /// the monitor's Ready). Fails if a child fails first, on a stop request, or after the
    /// start-up timeout.
    pub(super) fn connect(
        &mut self,
        plan: &Plan,
        ports: &mut MonitorPorts,
        params: &mut ParamsPort,
        shutdown: &Shutdown,
    ) -> Result<()> {
        let t_up = Instant::now();
        while !ports.all_up() {
            if let Some(text) = failed_children(&mut self.procs, &plan.out)? {
                // A rig box that refused the run (busy, another version, an option its
                // children refused) is bad input, as a prefix in use here is.
                if self.refused() {
                    bail!(observe::BadInput(text));
                }
                bail!("{text}");
            }
            if shutdown.requested() {
                bail!("interrupted before the links came up");
            }
            if t_up.elapsed() > plan.startup_timeout {
                let logs = if plan.remote.is_some() {
                    "bridge.log, and the rig box's bridge serve log"
                } else {
                    "plant.log and controller.log"
                };
                bail!(
                    "the links did not come up within {} (see {}: {logs})",
                    humantime::format_duration(plan.startup_timeout),
                    plan.out.display()
                );
            }
            std::thread::sleep(LINK_POLL);
        }
        // Before the plant's first tick, which waits for the Ready: each is applied at its tick.
        params.send_planned(&plan.changes)?;
        // The monitor's own events (real stamps, its own sequence numbers) come back through
        // its events subscriber and are recorded like everyone's.
        ports
            .events
            .publish(RunEventKind::Ready, 0, 0, "monitor ready")?;
        Ok(())
    }

    /// Stops every child, in order, reading `feed` meanwhile, and notes in `ending` how each
    /// ended (a crash among them, too): the plant first (it is the master clock), then the
    /// controller, which stops on the plant's Stop; each gets SIGTERM and then SIGKILL if it
    /// does not stop by itself. Every queue is read meanwhile, so a child still sending (a
    /// lockstep tap flushed into a full queue) finishes and exits instead of being stopped with
    /// its samples unsent. The rig's emulator last, once the plant has left it safe; then the
    /// last pass reads what they all sent.
    pub(super) fn stop(&mut self, plan: &Plan, feed: &mut Feed, ending: &mut Ending) -> Result<()> {
        let mut statuses = Vec::new();
        for c in self.procs.iter_mut().rev() {
            let status = stop_reading(c, CHILD_EXIT_GRACE, plan.idle_poll(), || feed.read())?;
            statuses.push((c.name().to_owned(), status));
        }
        statuses.reverse();
        // A child that failed just before the loop ended (it published its Stop, then exited
        // 1) is a crash all the same. (The emulator is the rig: its loss is the supervisor's
        // `link_lost` trip, not a crash of the run.)
        if ending.crash.is_none() {
            ending.crash = failures(&statuses, &plan.out);
            if let Some(text) = &ending.crash {
                let _ = feed
                    .ports
                    .events
                    .publish(RunEventKind::Fault, 0, feed.last.t_ns, text);
            }
        }
        // The emulator's counters once it exited.
        if let Some(mut e) = self.emulator.take() {
            e.child.terminate();
            let status = e.child.wait_or_kill(CHILD_EXIT_GRACE);
            statuses.push(("rig-emulator".to_owned(), status));
            ending.rig_emulator_stats = read_stats(&plan.out.join("rig.json"));
        }
        ending.exits = statuses;
        // Every child has exited: this pass reads the last of what they sent.
        feed.read()?;
        Ok(())
    }
}

/// Starts `proc_name` (`plant-proc` or `controller-proc`) with its command line `args`, its
/// stderr into its log in the output directory.
fn spawn_one(plan: &Plan, proc_name: &str, args: &[String]) -> Result<ChildGuard> {
    let bin = if proc_name == "plant-proc" {
        &plan.bins.plant
    } else {
        &plan.bins.controller
    };
    spawn_program(plan, bin, proc_name, args)
}

/// Starts `bin` as `proc_name` with `args`, its stderr into `<stem>.log` in the output
/// directory (`plant-proc` logs into `plant.log`, `bridge` into `bridge.log`).
fn spawn_program(plan: &Plan, bin: &Path, proc_name: &str, args: &[String]) -> Result<ChildGuard> {
    let stem = proc_name.trim_end_matches("-proc");
    let log = plan.out.join(format!("{stem}.log"));
    Ok(ChildGuard::spawn_logged(proc_name, bin, args, &log)?)
}

/// Stops `child` as `ChildGuard::stop` does (it gets `grace` to exit by itself, then SIGTERM
/// and `grace` again, then SIGKILL), calling `read` in between, which reads every queue and
/// says whether it found anything (it pauses `pause` after a pass that found nothing). The exit
/// status, or `None` if the child had to be killed.
fn stop_reading(
    child: &mut ChildGuard,
    grace: Duration,
    pause: Duration,
    mut read: impl FnMut() -> Result<bool>,
) -> Result<Option<std::process::ExitStatus>> {
    let mut since = Instant::now();
    let mut terminated = false;
    loop {
        if matches!(child.try_wait(), Ok(Some(_)) | Err(_)) {
            // Exited (or no longer waitable): `stop` reaps it and gives its status at once.
            return Ok(child.stop(Duration::ZERO));
        }
        let any = read()?;
        if since.elapsed() > grace {
            if terminated {
                return Ok(child.wait_or_kill(Duration::ZERO));
            }
            child.terminate();
            terminated = true;
            since = Instant::now();
        }
        if !any {
            std::thread::sleep(pause);
        }
    }
}

/// The children that exited with a failure, each named with how it ended and the last error
/// line of its log (routine status lines are left out: they would bury the cause); `None`
/// while every child runs or succeeded.
pub(super) fn failed_children(children: &mut [ChildGuard], out: &Path) -> Result<Option<String>> {
    let mut exited = Vec::new();
    for c in children.iter_mut() {
        if let Some(status) = c.try_wait()? {
            exited.push((c.name().to_owned(), Some(status)));
        }
    }
    Ok(failures(&exited, out))
}

/// The children among `exited` (name, exit status; `None` if the monitor had to kill it)
/// that failed, described as by [`failed_children`].
fn failures(exited: &[(String, Option<std::process::ExitStatus>)], out: &Path) -> Option<String> {
    let failed: Vec<String> = exited
        .iter()
        .filter_map(|(name, status)| {
            let status = status.filter(|s| !s.success())?;
            let log = out.join(format!("{}.log", name.trim_end_matches("-proc")));
            Some(describe_exit(name, status, &log))
        })
        .collect();
    (!failed.is_empty()).then(|| failed.join("; "))
}

/// `"controller-proc was killed by signal 9 (SIGKILL) (log: DIR/controller.log)"`, or
/// `"plant-proc exited with code 1: plant-proc: error: ... (log: DIR/plant.log)"`: how the
/// child ended, then its last error line if its log has one.
pub(super) fn describe_exit(name: &str, status: std::process::ExitStatus, log: &Path) -> String {
    let how = format!("{name} {}", runtime::describe_exit(status));
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let error = text
        .lines()
        .rev()
        .find(|l| l.contains(": error: "))
        .map(|l| format!(": {}", excerpt(l.trim(), 500)));
    format!(
        "{how}{} (log: {})",
        error.unwrap_or_default(),
        log.display()
    )
}

/// At most `max` bytes of `text` (cut at a character boundary, marked with `...`).
pub(super) fn excerpt(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_owned();
    }
    let mut end = max;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}...", &text[..end])
}
