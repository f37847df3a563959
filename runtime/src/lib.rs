//! Process plumbing shared by `plant-proc`, `controller-proc` and `monitor`:
//! the monotonic clock, pacing on absolute deadlines, real-time settings
//! (SCHED_FIFO, mlockall, CPU affinity) applied when asked for and recorded
//! as they were actually applied, a shutdown flag set by Ctrl-C/SIGTERM, and a watch on a peer
//! process's death cheap enough for every tick ([`ProcessWatch`]), and the one bounded read of
//! an input file ([`read_text`]).
//!
//! No control math lives here (that is `common`) and no transport (that is `link`).

pub mod done;
pub mod input;
pub mod machine;
pub mod watch;

pub use done::{Done, Exit};
pub use input::{MAX_INPUT_BYTES, ReadError, ReadProblem, read_text};
pub use machine::{InForce, Machine};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
pub use watch::{ProcessWatch, WatchError};

use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

/// CLOCK_MONOTONIC now [ns]. Every process on the machine reads the same
/// clock, so stamps from different processes can be subtracted.
pub fn now_ns() -> u64 {
    // CLOCK_MONOTONIC cannot fail on Linux; a zero on error keeps this infallible.
    clock_gettime(ClockId::CLOCK_MONOTONIC).map_or(0, |t| {
        t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64
    })
}

/// How a loop waits for its next deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Sleep {
    /// `clock_nanosleep(TIMER_ABSTIME)` to the deadline.
    #[default]
    Absolute,
    /// Sleep until `spin_ns` before the deadline, then spin: less lateness, one core busy.
    Hybrid {
        /// How long before the deadline to start spinning [ns].
        spin_ns: u64,
    },
}

/// Blocks until CLOCK_MONOTONIC reaches `deadline_ns`; returns at once if it has passed.
pub fn sleep_until(deadline_ns: u64, how: Sleep) {
    let sleep_to = match how {
        Sleep::Absolute => deadline_ns,
        Sleep::Hybrid { spin_ns } => deadline_ns.saturating_sub(spin_ns),
    };
    if now_ns() < sleep_to {
        let ts = TimeSpec::new(
            (sleep_to / 1_000_000_000).cast_signed(),
            (sleep_to % 1_000_000_000).cast_signed(),
        );
        // EINTR (a signal) just ends the sleep early; the loop re-checks its flag and deadline.
        let _ = clock_nanosleep(
            ClockId::CLOCK_MONOTONIC,
            ClockNanosleepFlags::TIMER_ABSTIME,
            &ts,
        );
    }
    while now_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

/// A periodic release on absolute deadlines: `start + k * period`.
/// A late tick is never merged: the caller sees every missed period. A loop that woke more
/// than a period late re-synchronises with [`stalled_ticks`](Self::stalled_ticks): it passes
/// the ticks whose release is more than a period gone as a stall (never runs them back to
/// back) and goes on with the first tick that is still on time, on the same grid.
#[derive(Debug, Clone, Copy)]
pub struct Pacer {
    start_ns: u64,
    period_ns: u64,
    how: Sleep,
}

impl Pacer {
    /// A pacer whose tick 0 is released at `start_ns`.
    pub fn new(start_ns: u64, period_ns: u64, how: Sleep) -> Self {
        Self {
            start_ns,
            period_ns,
            how,
        }
    }

    /// The period [ns].
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Release time of tick `k` [ns].
    pub fn release(&self, k: u64) -> u64 {
        self.start_ns + k * self.period_ns
    }

    /// How many ticks, from one released `lateness_ns` late, are more than a period late:
    /// tick `k + j` is then late by `lateness - j * period`, so these are `j = 0, 1, …` while
    /// that exceeds the period, and the first tick after them is on time (late by at most a
    /// period). 0 when `lateness_ns <= period`.
    pub fn stalled_ticks(&self, lateness_ns: u64) -> u64 {
        lateness_ns.saturating_sub(1) / self.period_ns
    }

    /// Waits for the release of tick `k`; returns its lateness [ns] (0 if on time or early).
    pub fn wait(&self, k: u64) -> u64 {
        let r = self.release(k);
        sleep_until(r, self.how);
        now_ns().saturating_sub(r)
    }
}

/// How long a busy wait may spin [ns] before it must sleep instead ([`NAP`] or [`RT_NAP`] at a
/// time), where spinning on would hold a core that others need: a wait of a real-time thread
/// (see [`realtime_thread`]), and a lockstep peer's (`link::protocol::pause`).
pub const SPIN_BOUND_NS: u64 = 20_000;
/// One sleep of a wait past [`SPIN_BOUND_NS`] at normal priority (the kernel rounds it up to
/// its timer resolution and the thread's timer slack).
pub const NAP: Duration = Duration::from_micros(5);
/// One sleep of a wait past [`SPIN_BOUND_NS`] on a real-time thread. A real-time thread gets no
/// timer slack, and a shorter sleep does not leave the core: on the project's 2-vCPU VM, a
/// thread at SCHED_FIFO sleeping 5 us at a time made 38 000 sleeps/s with 30 context switches/s
/// and stayed 99.9 % on its CPU (the timer had expired before the thread was switched out);
/// sleeping 20 us it was on its CPU 50 % of the time, 50 us 32 %, 100 us 19 %.
pub const RT_NAP: Duration = Duration::from_micros(50);

/// Whether the calling thread runs under a real-time policy (SCHED_FIFO, SCHED_RR or
/// SCHED_DEADLINE), as the OS says now (a system call: for a wait's slow path, not per spin).
/// Such a thread that yields gives its core only to real-time threads of its own priority:
/// to every normal process its `sched_yield` is spinning on. A wait that has spun for a
/// bounded time must then sleep instead, or it takes the core from everything else.
pub fn realtime_thread() -> bool {
    use thread_priority::{ThreadSchedulePolicy, thread_schedule_policy};
    matches!(
        thread_schedule_policy(),
        Ok(ThreadSchedulePolicy::Realtime(_))
    )
}

/// Real-time settings to request.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RtRequest {
    /// SCHED_FIFO priority (1-99) for the calling thread, if any.
    pub fifo_priority: Option<u8>,
    /// Lock all current and future pages (mlockall).
    pub mlockall: bool,
    /// Pin the calling thread to these CPUs.
    pub cpus: Vec<usize>,
    /// The thread's timer slack [ns]: how late the kernel may wake a sleep to
    /// merge wake-ups. Linux's default of 50 us shows up directly as tick lateness.
    pub timer_slack_ns: Option<u64>,
}

/// The real-time options every loop process takes, flattened into its command line.
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args)]
pub struct RtArgs {
    /// Run the loop thread under SCHED_FIFO at this priority (1-99), if permitted.
    #[arg(long, value_name = "PRIO", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_fifo: Option<u8>,
    /// Lock all pages in memory (mlockall), if permitted.
    #[arg(long)]
    pub mlockall: bool,
    /// Pin the loop thread to this CPU (repeatable).
    #[arg(long = "cpu", value_name = "N")]
    pub cpus: Vec<usize>,
}

impl RtArgs {
    /// These options as a command line, as the process that takes them parses them back.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(p) = self.rt_fifo {
            args.extend(["--rt-fifo".to_owned(), p.to_string()]);
        }
        if self.mlockall {
            args.push("--mlockall".to_owned());
        }
        for c in &self.cpus {
            args.extend(["--cpu".to_owned(), c.to_string()]);
        }
        args
    }

    /// The settings asked for, with the loops' timer slack.
    pub fn request(&self) -> RtRequest {
        RtRequest {
            fifo_priority: self.rt_fifo,
            mlockall: self.mlockall,
            cpus: self.cpus.clone(),
            timer_slack_ns: Some(LOOP_TIMER_SLACK_NS),
        }
    }
}

/// Writes `value` to `path` as pretty JSON with a final newline (the stats files), whole or
/// not at all ([`write_whole`]).
pub fn write_json<T: Serialize>(path: &std::path::Path, value: &T) -> std::io::Result<()> {
    let json = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    write_whole(path, (json + "\n").as_bytes())
}

/// The name `path` is written under until it is whole: `path` + `.tmp`.
pub fn tmp_path(path: &std::path::Path) -> std::path::PathBuf {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    tmp.into()
}

/// Writes `bytes` to `path` whole or not at all: into `path` + `.tmp`, synced, then renamed
/// over `path`. A write that fails (a full disk) removes the temporary file and leaves no
/// cut-off file behind.
pub fn write_whole(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write as _;
    let tmp = tmp_path(path);
    let written = std::fs::File::create(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        f.sync_all()
    });
    match written.and_then(|()| std::fs::rename(&tmp, path)) {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// The timer slack the loops ask for [ns].
pub const LOOP_TIMER_SLACK_NS: u64 = 1_000;

/// What was actually applied, for the run's provenance. Each refusal is a warning, not an error.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtApplied {
    /// SCHED_FIFO priority in force, if granted.
    pub fifo_priority: Option<u8>,
    /// Whether mlockall succeeded.
    pub mlockall: bool,
    /// CPUs the thread is pinned to, if pinning succeeded.
    pub cpus: Vec<usize>,
    /// The thread's timer slack in force afterwards [ns].
    pub timer_slack_ns: Option<u64>,
    /// One line per refused request, naming it and the OS's reason.
    pub warnings: Vec<String>,
    /// The settings read back from the OS afterwards (policy, priority, affinity, locked
    /// memory, timer slack, build); `None` in stats files of older builds.
    #[serde(default)]
    pub in_force: Option<InForce>,
}

impl RtRequest {
    /// Applies what is permitted to the calling thread and reports what was applied.
    pub fn apply(&self) -> RtApplied {
        let mut out = RtApplied::default();
        if self.mlockall {
            use nix::sys::mman::{MlockAllFlags, mlockall};
            match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
                Ok(()) => out.mlockall = true,
                Err(e) => out.warnings.push(format!("mlockall refused: {e}")),
            }
        }
        if !self.cpus.is_empty() {
            use nix::sched::{CpuSet, sched_setaffinity};
            use nix::unistd::Pid;
            let mut set = CpuSet::new();
            let mut ok = true;
            for &c in &self.cpus {
                if let Err(e) = set.set(c) {
                    out.warnings.push(format!("cpu {c} cannot be pinned: {e}"));
                    ok = false;
                }
            }
            if ok {
                match sched_setaffinity(Pid::from_raw(0), &set) {
                    Ok(()) => out.cpus.clone_from(&self.cpus),
                    Err(e) => out
                        .warnings
                        .push(format!("CPU affinity {:?} refused: {e}", self.cpus)),
                }
            }
        }
        if let Some(ns) = self.timer_slack_ns {
            use nix::sys::prctl::{get_timerslack, set_timerslack};
            if let Err(e) = set_timerslack(ns) {
                out.warnings
                    .push(format!("timer slack {ns} ns refused: {e}"));
            }
            out.timer_slack_ns = get_timerslack().ok().and_then(|v| u64::try_from(v).ok());
        }
        if let Some(p) = self.fifo_priority {
            use thread_priority::{
                RealtimeThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy,
                set_thread_priority_and_policy, thread_native_id,
            };
            let prio = ThreadPriority::from_posix(thread_priority::ScheduleParams {
                sched_priority: i32::from(p),
            });
            match set_thread_priority_and_policy(
                thread_native_id(),
                prio,
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
            ) {
                Ok(()) => out.fifo_priority = Some(p),
                Err(e) => out
                    .warnings
                    .push(format!("SCHED_FIFO priority {p} refused: {e:?}")),
            }
        }
        out.in_force = Some(InForce::probe());
        out
    }
}

/// A flag set once by Ctrl-C (SIGINT), SIGTERM or SIGHUP, polled by the loops.
#[derive(Debug, Clone)]
pub struct Shutdown(Arc<AtomicBool>);

impl Shutdown {
    /// Installs the process's signal handler. Call once per process.
    pub fn install() -> Result<Self, ctrlc::Error> {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        ctrlc::set_handler(move || f.store(true, Ordering::SeqCst))?;
        Ok(Self(flag))
    }

    /// [`install`](Self::install), and with `parent_pid` also a stop request (exactly as a
    /// SIGTERM) when that process dies: the kernel's parent-death signal (`PR_SET_PDEATHSIG`),
    /// so a child never outlives the monitor that started it, even one killed with SIGKILL. A
    /// parent already gone when this runs (the child was re-parented) is a stop request at once.
    pub fn install_with_parent(parent_pid: Option<u32>) -> Result<Self, ShutdownError> {
        let shutdown = Self::install().map_err(ShutdownError::Handler)?;
        if let Some(pid) = parent_pid {
            nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM)
                .map_err(ShutdownError::ParentDeathSignal)?;
            // After the signal is armed: a parent that died before it can no longer be missed.
            if parent_gone(Some(pid)) {
                shutdown.request();
            }
        }
        Ok(shutdown)
    }

    /// A flag with no handler behind it (tests, in-process use).
    pub fn manual() -> Self {
        Self(Arc::new(AtomicBool::new(false)))
    }

    /// Whether a stop was requested.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Requests a stop.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

/// Why [`Shutdown::install_with_parent`] failed.
#[derive(Debug, thiserror::Error)]
pub enum ShutdownError {
    /// The signal handler could not be installed.
    #[error("installing the signal handler: {0}")]
    Handler(ctrlc::Error),
    /// `PR_SET_PDEATHSIG` was refused.
    #[error("asking for SIGTERM when the parent dies (PR_SET_PDEATHSIG): {0}")]
    ParentDeathSignal(nix::Error),
}

/// Whether the process `parent_pid` names is no longer this process's parent: it died, and this
/// one was re-parented (`false` without a parent to watch). Its parent-death signal may still
/// be on its way (the signal handler's flag is set by a thread that a loaded machine can keep
/// waiting), so a process that must tell "my monitor is gone" from a failure asks this too.
pub fn parent_gone(parent_pid: Option<u32>) -> bool {
    parent_pid.is_some_and(|pid| u32::try_from(nix::unistd::getppid().as_raw()) != Ok(pid))
}

/// The option of every process the monitor starts: `--parent-pid PID`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::Args)]
pub struct ParentArgs {
    /// Stop (as on SIGTERM) when the process PID dies: the monitor that starts this process
    /// passes its own pid, so that nothing outlives it, not even after a SIGKILL.
    #[arg(long, value_name = "PID")]
    pub parent_pid: Option<u32>,
}

impl ParentArgs {
    /// The option a process gives a child it starts: its own pid.
    pub fn this_process() -> Self {
        Self {
            parent_pid: Some(std::process::id()),
        }
    }

    /// This option as a command line.
    pub fn to_args(&self) -> Vec<String> {
        self.parent_pid
            .map(|p| vec!["--parent-pid".to_owned(), p.to_string()])
            .unwrap_or_default()
    }
}

/// The `main` of a process the monitor starts as a child of a run (`plant-proc`,
/// `controller-proc`): parses its command line `A`, checks its `inputs` (a failure is bad input,
/// exit code 2), installs the [`Shutdown`] with its `parent` ([`Shutdown::install_with_parent`])
/// and calls `run` (a failure is a run-time failure, exit code 1; success, done or interrupted,
/// is 0). A failure is printed as `PROCESS: error: ` and the error with its causes (`{:#}`),
/// made [`printable`](common::text::printable).
pub fn child_main<A, I, E>(
    process: &str,
    parent: impl FnOnce(&A) -> ParentArgs,
    inputs: impl FnOnce(&A) -> Result<I, E>,
    run: impl FnOnce(&A, &I, &Shutdown) -> Result<(), E>,
) -> std::process::ExitCode
where
    A: clap::Parser,
    E: std::fmt::Display + From<ShutdownError>,
{
    let report = |e: &E| {
        eprintln!(
            "{process}: error: {}",
            common::text::printable(&format!("{e:#}"))
        );
    };
    let args = A::parse();
    let inputs = match inputs(&args) {
        Ok(i) => i,
        Err(e) => {
            report(&e);
            return std::process::ExitCode::from(2);
        }
    };
    let result = Shutdown::install_with_parent(parent(&args).parent_pid)
        .map_err(E::from)
        .and_then(|shutdown| run(&args, &inputs, &shutdown));
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            report(&e);
            std::process::ExitCode::FAILURE
        }
    }
}

/// Why a scenario file could not be loaded: the file, and the field with its rule.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read, or is larger than a scenario file may be (refused by its
    /// size, before it is read).
    #[error(transparent)]
    Read(ReadError),
    /// The file did not parse or broke a rule.
    #[error("scenario file {}, {error}", path.display())]
    Invalid {
        /// The file.
        path: std::path::PathBuf,
        /// The field and its rule (shown, not chained).
        error: common::scenario::ScenarioError,
    },
}

/// Reads and validates a scenario file, for every binary alike. At most
/// [`MAX_SCENARIO_BYTES`](common::scenario::MAX_SCENARIO_BYTES) are read ([`read_text`]).
pub fn load_scenario(path: &std::path::Path) -> Result<common::scenario::Scenario, LoadError> {
    let text = read_text(path, "scenario file", common::scenario::MAX_SCENARIO_BYTES)
        .map_err(LoadError::Read)?;
    common::scenario::Scenario::from_toml_str(&text).map_err(|error| LoadError::Invalid {
        path: path.to_owned(),
        error,
    })
}

/// `d` in ns, saturating.
pub fn duration_ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacer_releases_on_absolute_deadlines() {
        let p = Pacer::new(1_000, 250, Sleep::Absolute);
        assert_eq!(p.release(0), 1_000);
        assert_eq!(p.release(4), 2_000);
    }

    #[test]
    fn a_wake_up_more_than_a_period_late_resyncs_to_the_first_tick_on_time() {
        let p = Pacer::new(1_000, 250, Sleep::Absolute);
        // On time, or late by up to one period: nothing is stalled.
        assert_eq!([0, 1, 249, 250].map(|l| p.stalled_ticks(l)), [0, 0, 0, 0]);
        // 251 late: tick k is stalled, k+1 is 1 ns late.
        assert_eq!(p.stalled_ticks(251), 1);
        // 500 late: k is stalled (500 > 250), k+1 is exactly a period late (on time).
        assert_eq!(p.stalled_ticks(500), 1);
        // A 1.3 s stall of a 1 kHz loop woken 1_300_400 us late: 1300 ticks stalled, the next
        // is 400 us late.
        let kilo = Pacer::new(0, 1_000_000, Sleep::Absolute);
        let late = 1_300_400_000;
        let n = kilo.stalled_ticks(late);
        assert_eq!(n, 1300);
        assert!(late - n * 1_000_000 <= 1_000_000);
        assert!(late - (n - 1) * 1_000_000 > 1_000_000);
    }

    #[test]
    fn sleep_until_never_returns_early() {
        let t = now_ns() + 2_000_000;
        sleep_until(t, Sleep::Hybrid { spin_ns: 500_000 });
        assert!(now_ns() >= t);
        let t = now_ns() + 1_000_000;
        sleep_until(t, Sleep::Absolute);
        assert!(now_ns() >= t);
    }

    #[test]
    fn timer_slack_is_applied_and_read_back() {
        let out = RtRequest {
            timer_slack_ns: Some(LOOP_TIMER_SLACK_NS),
            ..RtRequest::default()
        }
        .apply();
        assert_eq!(
            out.timer_slack_ns,
            Some(LOOP_TIMER_SLACK_NS),
            "{:?}",
            out.warnings
        );
    }

    #[test]
    fn realtime_thread_tells_a_fifo_thread_from_a_normal_one() {
        // On a thread of its own, so the test harness's threads keep their policy.
        let (granted, seen) = std::thread::spawn(|| {
            let out = RtRequest {
                fifo_priority: Some(1),
                ..RtRequest::default()
            }
            .apply();
            (out.fifo_priority.is_some(), realtime_thread())
        })
        .join()
        .unwrap();
        // Without the permission (not root, no CAP_SYS_NICE) the thread stays normal.
        assert_eq!(seen, granted);
    }

    #[test]
    fn refused_settings_become_warnings() {
        // CPU 4095 does not exist on any machine this runs on.
        let out = RtRequest {
            fifo_priority: None,
            mlockall: false,
            cpus: vec![4095],
            timer_slack_ns: None,
        }
        .apply();
        assert!(out.cpus.is_empty());
        assert_eq!(out.warnings.len(), 1, "{:?}", out.warnings);
    }
}

/// Whether this process may ask for SCHED_FIFO priority `prio`: root, or an `RLIMIT_RTPRIO`
/// soft limit of at least `prio` (what `sched_setscheduler` checks for an unprivileged user).
pub fn fifo_permitted(prio: u8) -> bool {
    rustix::process::geteuid().is_root()
        || rustix::process::getrlimit(rustix::process::Resource::Rtprio)
            .current
            .is_none_or(|c| c >= u64::from(prio))
}

/// The effective user id of this process: the owner of every file it creates.
pub fn effective_uid() -> u32 {
    rustix::process::geteuid().as_raw()
}

/// How a process ended, for a message: `"exited with code 1"` or `"was killed by signal 9
/// (SIGKILL)"`.
pub fn describe_exit(status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt as _;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with code {code}"),
        (None, Some(sig)) => {
            let name = nix::sys::signal::Signal::try_from(sig)
                .map_or_else(|_| String::new(), |s| format!(" ({s})"));
            format!("was killed by signal {sig}{name}")
        }
        (None, None) => format!("ended with {status}"),
    }
}

/// Why [`ChildGuard::spawn_logged`] could not start a child.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// Its log could not be created.
    #[error("creating {}: {source}", log.display())]
    Log {
        /// The log.
        log: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The program could not be started.
    #[error("starting {}: {source}", program.display())]
    Start {
        /// The program.
        program: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// A child process that is stopped when the guard drops: SIGTERM, a grace
/// period, then SIGKILL. Used by the monitor for its children and by the
/// end-to-end tests, so no process outlives a failed run.
#[derive(Debug)]
pub struct ChildGuard {
    name: String,
    child: Option<std::process::Child>,
    grace: Duration,
}

impl ChildGuard {
    /// Spawns `cmd`, naming it `name` in errors.
    pub fn spawn(name: &str, cmd: &mut std::process::Command) -> std::io::Result<Self> {
        Ok(Self {
            name: name.to_owned(),
            child: Some(cmd.spawn()?),
            grace: Duration::from_secs(3),
        })
    }

    /// Starts `program` with `args` as a child of a run named `name`: its stderr into `log`
    /// (created), no stdin or stdout, in a process group of its own, so that a terminal's
    /// Ctrl-C reaches the parent alone, which stops its children in its own order (the plant,
    /// the master clock, first: signalled at once, a controller that stops first is "gone" to
    /// a running plant).
    pub fn spawn_logged(
        name: &str,
        program: &std::path::Path,
        args: &[String],
        log: &std::path::Path,
    ) -> Result<Self, SpawnError> {
        let file = std::fs::File::create(log).map_err(|source| SpawnError::Log {
            log: log.to_path_buf(),
            source,
        })?;
        let mut cmd = std::process::Command::new(program);
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        cmd.args(args)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .stderr(file);
        Self::spawn(name, &mut cmd).map_err(|source| SpawnError::Start {
            program: program.to_path_buf(),
            source,
        })
    }

    /// The name given at spawn.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The OS process id, if still held.
    pub fn id(&self) -> Option<u32> {
        self.child.as_ref().map(std::process::Child::id)
    }

    /// The exit status if the child has exited, without blocking.
    pub fn try_wait(&mut self) -> std::io::Result<Option<std::process::ExitStatus>> {
        match self.child.as_mut() {
            Some(c) => c.try_wait(),
            None => Ok(None),
        }
    }

    /// Sends SIGTERM (a request to stop cleanly).
    pub fn terminate(&self) {
        if let Some(pid) = self.id().and_then(|p| i32::try_from(p).ok()) {
            let _ = nix::sys::signal::kill(
                nix::unistd::Pid::from_raw(pid),
                nix::sys::signal::Signal::SIGTERM,
            );
        }
    }

    /// Stops the child in order: waits `grace` for it to exit by itself, then sends SIGTERM
    /// and waits `grace` again, then SIGKILLs it. Returns the exit status, or `None` if it
    /// had to be killed.
    pub fn stop(&mut self, grace: Duration) -> Option<std::process::ExitStatus> {
        if let Some(child) = self.child.as_mut()
            && let Ok(Some(s)) = wait_for_exit(child, grace)
        {
            self.child = None;
            return Some(s);
        }
        self.terminate();
        self.wait_or_kill(grace)
    }

    /// Waits up to `timeout` for the child to exit; SIGKILLs it after that.
    /// Returns the exit status, or `None` if it had to be killed.
    pub fn wait_or_kill(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let mut child = self.child.take()?;
        if let Ok(Some(s)) = wait_for_exit(&mut child, timeout) {
            return Some(s);
        }
        let _ = child.kill();
        let _ = child.wait();
        None
    }
}

/// Shortest and longest pause between two looks at a child that is expected to exit.
const EXIT_POLL: (Duration, Duration) = (Duration::from_micros(100), Duration::from_millis(5));

/// Waits up to `timeout` for `child` to exit: its status, or `None` if it still runs. It looks
/// again after a quarter of the time waited so far (within [`EXIT_POLL`]), so a child that
/// exits at once is reaped within about 0.1 ms and the wait exceeds the child's by at most a
/// quarter, without a busy loop for one that takes seconds. (The standard library has no
/// timed wait for a child.)
fn wait_for_exit(
    child: &mut std::process::Child,
    timeout: Duration,
) -> std::io::Result<Option<std::process::ExitStatus>> {
    let start = std::time::Instant::now();
    loop {
        if let Some(s) = child.try_wait()? {
            return Ok(Some(s));
        }
        let waited = start.elapsed();
        let Some(left) = timeout.checked_sub(waited).filter(|l| !l.is_zero()) else {
            return Ok(None);
        };
        std::thread::sleep((waited / 4).clamp(EXIT_POLL.0, EXIT_POLL.1).min(left));
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if self.child.is_some() {
            self.terminate();
            let grace = self.grace;
            let _ = self.wait_or_kill(grace);
        }
    }
}
