//! Helpers for the end-to-end tests: locating the built binaries, a unique
//! iceoryx2 prefix and output directory per test, and running `monitor run`
//! with a guard that stops every process even when the test fails.

pub mod layering;

use runtime::ChildGuard;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::Duration;

/// The directory holding the workspace's binaries (`target/<profile>`).
///
/// # Panics
/// If the test binary's location is unexpected, or a binary is missing
/// (run `cargo test --workspace`, which builds every binary first).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    // target/<profile>/deps/<test>-<hash>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>")
        .to_path_buf();
    for b in ["monitor", "plant-proc", "controller-proc", "rig-emulator"] {
        assert!(
            dir.join(b).exists(),
            "{} is missing: run `cargo test --workspace` (or `cargo build --workspace`) first",
            dir.join(b).display()
        );
    }
    dir
}

/// The workspace's root directory (`scripts/`, `README.md`, …).
///
/// # Panics
/// Never: the tests crate is a member directory of the workspace.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace")
        .to_path_buf()
}

/// A prefix no other test or run uses: test name, pid, time.
pub fn unique_prefix(test: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("e2e-{test}-{}-{nanos:x}", std::process::id())
}

/// A fresh output directory under the target directory, removed when dropped
/// unless the test panicked (so its files can be inspected).
pub struct OutDir(PathBuf);

impl OutDir {
    /// Creates `target/e2e/<prefix>`.
    ///
    /// # Panics
    /// If the directory cannot be created.
    pub fn new(prefix: &str) -> Self {
        let d = bin_dir().join("e2e").join(prefix);
        std::fs::create_dir_all(&d).expect("creating the output directory");
        Self(d)
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A `monitor run` command on a unique prefix writing into `out`, with `--allow-fall`: the
/// tests of a run's behaviour (trips, stalls, crashes, a loaded machine's real time) let the
/// pendulum fall; the fall as a broken limit is tested on its own (tests/soak.rs). And with
/// `--continue-after-trip` unless `args` set what a trip does themselves
/// ([`continue_unless_asked`]).
pub fn monitor_run(prefix: &str, out: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(bin_dir().join("monitor"));
    c.arg("run")
        .arg("--prefix")
        .arg(prefix)
        .arg("--out")
        .arg(out)
        .arg("--no-progress")
        .arg("--allow-fall")
        .args(no_rt_unless_asked(args))
        .args(continue_unless_asked(args))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

/// `--no-rt`, unless `args` ask for real-time settings themselves (`--rt-fifo`, `--mlockall`,
/// `--no-rt`). The tests run many loops at once on two cores: at the defaults' SCHED_FIFO each
/// run's plant and controller would preempt the other runs' monitors, whose status lines and
/// queues a test reads (seen: a soak's monitor printed one status line in 4 s beside four other
/// runs). A user runs one loop; the tests that exercise the real-time settings ask for them.
pub fn no_rt_unless_asked(args: &[&str]) -> &'static [&'static str] {
    if args
        .iter()
        .any(|a| matches!(*a, "--rt-fifo" | "--mlockall" | "--no-rt"))
    {
        &[]
    } else {
        &["--no-rt"]
    }
}

/// `--continue-after-trip`, unless `args` set what a trip does (`--trip-tail`,
/// `--continue-after-trip`). A run whose test is not about trips keeps its length when a loaded
/// machine trips it (two cores, stress-ng and other runs beside it can hold a real-time plant back
/// until the pendulum falls, the `fallen` rule that `--allow-fall` allows): its counts and its
/// recording stay what the test expects. The tests of what a trip does give `--trip-tail`.
pub fn continue_unless_asked(args: &[&str]) -> &'static [&'static str] {
    if args
        .iter()
        .any(|a| matches!(*a, "--trip-tail" | "--continue-after-trip"))
    {
        &[]
    } else {
        &["--continue-after-trip"]
    }
}

/// A `monitor` command with `args` (an offline subcommand: `analyze`, `replay`, …).
pub fn monitor_cmd<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Command {
    let mut c = Command::new(bin_dir().join("monitor"));
    c.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

/// Runs a command to completion under a guard, with a time limit after which it is killed.
///
/// # Panics
/// If the command cannot be started or exceeds `limit`.
pub fn run_with_limit(
    name: &str,
    mut cmd: Command,
    limit: Duration,
) -> (ExitStatus, String, String) {
    // One pair of files per call: tests of one binary run in parallel, often under one name.
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let stem = format!("{name}-{}-{call}", std::process::id());
    let out_path = std::env::temp_dir().join(format!("{stem}.out"));
    let err_path = std::env::temp_dir().join(format!("{stem}.err"));
    cmd.stdout(std::fs::File::create(&out_path).expect("stdout file"));
    cmd.stderr(std::fs::File::create(&err_path).expect("stderr file"));
    let mut g = ChildGuard::spawn(name, &mut cmd).expect("starting the command");
    let status = g.wait_or_kill(limit);
    let stdout = std::fs::read_to_string(&out_path).unwrap_or_default();
    let stderr = std::fs::read_to_string(&err_path).unwrap_or_default();
    let _ = std::fs::remove_file(&out_path);
    let _ = std::fs::remove_file(&err_path);
    let status = status
        .unwrap_or_else(|| panic!("{name} exceeded {limit:?} and was killed; stderr:\n{stderr}"));
    (status, stdout, stderr)
}

/// Processes whose command line contains `needle` (to find the children of a run by its prefix).
pub fn pids_with_arg(needle: &str) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in rd.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(needle) {
            out.push((pid, cmd));
        }
    }
    out
}

/// Reads `report.json` of a run.
///
/// # Panics
/// If it is missing or not JSON.
pub fn report(out: &Path) -> serde_json::Value {
    let p = out.join("report.json");
    let s = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&s).expect("report.json is JSON")
}

/// The keys of `report.json` that only the live run has: the supervisor's own start-up and
/// shutdown, measured while it ran and not recorded (`monitor analyze` leaves them out).
pub const LIVE_ONLY: [&str; 2] = ["startup_ms", "shutdown_ms"];

/// `report.json` of the run in `out` without the [`LIVE_ONLY`] keys: what `monitor analyze`
/// recomputes from the recording.
///
/// # Panics
/// If the report is missing, not JSON, or lacks one of those keys (a run that ticked has them).
pub fn report_as_recorded(out: &Path) -> serde_json::Value {
    let mut r = report(out);
    let o = r.as_object_mut().expect("report.json is an object");
    for k in LIVE_ONLY {
        let v = o.remove(k);
        assert!(
            v.as_ref().and_then(serde_json::Value::as_f64).is_some(),
            "report.json has no number {k}: {v:?}"
        );
    }
    r
}

/// Everything a run recorded in `run.mcap`, by link.
#[derive(Debug, Default)]
pub struct Recorded {
    /// `/measurement`.
    pub measurement: Vec<link::Measurement>,
    /// `/truth`.
    pub truth: Vec<link::PlantTruth>,
    /// `/command`.
    pub command: Vec<link::ForceCommand>,
    /// `/telemetry`.
    pub telemetry: Vec<link::Telemetry>,
    /// `/events`.
    pub events: Vec<link::RunEvent>,
}

/// Reads `out/run.mcap` back.
///
/// # Panics
/// If the file does not read back (`record::RunFile` checks every byte).
pub fn read_run(out: &Path) -> Recorded {
    use record::{Record, read_records};
    let mut r = Recorded::default();
    for rec in read_records(&out.join("run.mcap")).expect("run.mcap reads back") {
        match rec {
            Record::Measurement(m, _) => r.measurement.push(m),
            Record::Truth(t, _) => r.truth.push(t),
            Record::Command(c, _) => r.command.push(c),
            Record::Telemetry(t, _) => r.telemetry.push(t),
            Record::Event(e, _) => r.events.push(e),
        }
    }
    r
}

/// Waits until the run is recording (its MCAP grows past 200 kB).
///
/// # Panics
/// If it does not within 30 s.
pub fn wait_until_running(out: &Path) {
    for _ in 0..600 {
        if std::fs::metadata(out.join("run.mcap")).is_ok_and(|m| m.len() > 200_000) {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("the run did not start recording");
}

/// Waits until no process of the run (found by its prefix) is left.
///
/// # Panics
/// If some are still there after 5 s.
pub fn assert_no_children(prefix: &str) {
    for _ in 0..100 {
        if pids_with_arg(prefix).is_empty() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("processes outlived the run: {:?}", pids_with_arg(prefix));
}

/// The pid of the one process of the run (found by `prefix`) whose command line contains
/// `program`.
///
/// # Panics
/// If there is not exactly one.
pub fn pid_of(prefix: &str, program: &str) -> u32 {
    let pids: Vec<u32> = pids_with_arg(prefix)
        .into_iter()
        .filter(|(_, c)| c.contains(program))
        .map(|(p, _)| p)
        .collect();
    assert_eq!(pids.len(), 1, "one {program} for prefix {prefix}");
    pids[0]
}

/// Sends SIGKILL to `pid`.
pub fn kill9(pid: u32) {
    let _ = std::process::Command::new("kill")
        .arg("-KILL")
        .arg(pid.to_string())
        .status();
}

/// Every file under `dir` (relative path -> bytes), leaving out those that
/// record one particular invocation of `monitor sweep` (its wall time, its
/// lockstep re-runs).
///
/// # Panics
/// If the directory cannot be read.
pub fn sweep_files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d)
            .expect("reading a sweep directory")
            .flatten()
        {
            let p = e.path();
            let rel = p
                .strip_prefix(dir)
                .expect("under the directory")
                .to_string_lossy()
                .into_owned();
            if ["sweep-timing.json", "check.json", "check"].contains(&rel.as_str()) {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(rel, std::fs::read(&p).expect("reading a result file"));
            }
        }
    }
    out
}

/// Asserts that two sweep directories hold the same result files, byte for byte.
///
/// # Panics
/// If they differ.
pub fn assert_same_files(a: &Path, b: &Path) {
    let (fa, fb) = (sweep_files(a), sweep_files(b));
    assert_eq!(
        fa.keys().collect::<Vec<_>>(),
        fb.keys().collect::<Vec<_>>(),
        "the same files in {} and {}",
        a.display(),
        b.display()
    );
    for (name, bytes) in &fa {
        assert!(
            bytes == &fb[name],
            "{name} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

/// Sends `signal` (a name such as `"STOP"`) to `pid` with kill(1).
pub fn signal(pid: u32, signal: &str) {
    let _ = std::process::Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(pid.to_string())
        .status();
}

/// Kills every process of a run (found by its prefix; stopped ones are resumed after the
/// SIGKILL) when dropped, so that a failed test leaves nothing behind.
pub struct KillOnDrop(pub String);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        for (pid, _) in pids_with_arg(&self.0) {
            signal(pid, "KILL");
            signal(pid, "CONT");
        }
    }
}

/// Waits up to `limit` until no process of the run (found by `prefix`) is left; how long that
/// took, or `None` if some were still there (a hang guard, never a timing assertion).
pub fn wait_no_children(prefix: &str, limit: Duration) -> Option<Duration> {
    let t0 = std::time::Instant::now();
    while t0.elapsed() < limit {
        if pids_with_arg(prefix).is_empty() {
            return Some(t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    None
}

/// Reads a JSON file of a run (`plant.json`, `rig.json`, ...).
///
/// # Panics
/// If it is missing or not JSON.
pub fn json_file(path: &Path) -> serde_json::Value {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&s).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// An iceoryx2 root of a test's own (`link::ROOT_ENV` points a run at it): a directory under
/// /tmp that does not exist yet (the run creates it, mode 0700) or one the test makes itself,
/// and its own segments in /dev/shm, so that what the test does to them (a damaged segment)
/// touches no other run. Removed, with its segments, when dropped.
pub struct PrivateRoot {
    base: PathBuf,
    root: link::IpcRoot,
}

impl PrivateRoot {
    /// `/tmp/hil-<tag>-<pid>-<n>/iox` (short: a root has at most `link::root::MAX_ROOT_LEN`
    /// bytes), not created.
    ///
    /// # Panics
    /// If the name is refused (a `tag` too long).
    pub fn new(tag: &str) -> Self {
        static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let base = PathBuf::from(format!("/tmp/hil-{tag}-{}-{n}", std::process::id()));
        let root = link::IpcRoot::at(&base.join("iox")).expect("a valid root");
        Self { base, root }
    }

    /// The root.
    pub fn root(&self) -> &link::IpcRoot {
        &self.root
    }

    /// The root directory.
    pub fn dir(&self) -> &Path {
        self.root.dir()
    }
}

impl Drop for PrivateRoot {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.base);
        // `iox2_hil_<uid>_<hash>_...`, whatever the uid (a run in a user namespace of its own
        // has another): the hash is the root's.
        let prefix = self.root.shm_prefix();
        let hash = &prefix[prefix[..prefix.len() - 1].rfind('_').unwrap_or(0)..];
        for e in std::fs::read_dir(link::root::SHM_DIR)
            .into_iter()
            .flatten()
            .flatten()
        {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with("iox2_hil_") && name.contains(hash) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The npm live-view client's command (`scripts/readers/live-client.mjs`: Foxglove's own
/// `@foxglove/ws-protocol`), or a panic saying what to install.
///
/// # Panics
/// If `npm ci --prefix scripts/readers` was not run.
pub fn live_client() -> Command {
    let dir = workspace().join("scripts/readers");
    assert!(
        dir.join("node_modules/@foxglove/ws-protocol").exists()
            && dir.join("node_modules/ws").exists(),
        "scripts/readers/node_modules has no @foxglove/ws-protocol or ws; install them with \
         `npm ci --prefix scripts/readers`"
    );
    let mut c = Command::new("node");
    c.arg(dir.join("live-client.mjs"));
    c
}

/// Spawns `cmd` (a monitor that serves a live view); the child and the address it said it
/// serves (with its token, when it gave one).
///
/// # Panics
/// If it does not start, or ends before it says where it serves.
pub fn spawn_serving(mut cmd: Command) -> (std::process::Child, String) {
    let mut child = cmd
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("monitor starts");
    let mut lines = BufReader::new(child.stderr.take().expect("stderr")).lines();
    let addr = loop {
        let line = lines
            .next()
            .expect("the monitor says where it serves before it ends")
            .expect("stderr is text");
        if let Some(rest) = line.split(" at ws://").nth(1) {
            break rest
                .split_whitespace()
                .next()
                .expect("an address")
                .to_owned();
        }
    };
    // The rest of stderr is drained, so the monitor never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    (child, addr)
}
