//! The Slurm array job of deploy/slurm/ on a real (single-node) Slurm: three
//! array tasks run three shards of a campaign, the merge job combines them,
//! and the result is the unsharded run's, byte for byte.
//!
//! It needs a Slurm cluster, so it is `#[ignore]`d: `cargo test --workspace` lists it as
//! ignored, with the reason, instead of passing it. Run it where Slurm answers with
//! `cargo test -p hil-tests --test slurm -- --ignored` (`bash scripts/cluster/slurm-single-node.sh`
//! sets up a single-node one; .ci/run does both). Asked for and without a Slurm, it fails, saying
//! why.
//!
//! Bounded in time however Slurm behaves: every Slurm command runs under a limit, the jobs carry
//! a Slurm time limit, and the test's jobs are cancelled (by their unique name) when it ends,
//! passed or not, so a node that never takes them cannot hold the suite.

use hil_tests::{OutDir, assert_same_files, bin_dir, run_with_limit, unique_prefix};
use runtime::ChildGuard;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// How long a job may take, waiting in the queue included (the campaign takes seconds).
const LIMIT: Duration = Duration::from_secs(600);
/// The same for Slurm, which kills a job past it: `--time` in minutes.
const SLURM_TIME: &str = "--time=10";
/// A query of the controller (it gives up by itself after its MessageTimeout, 10 s by default).
const QUERY_LIMIT: Duration = Duration::from_secs(60);

const CAMPAIGN: [&str; 10] = [
    "--controller",
    "hrntsmc,chsmc",
    "--duration",
    "3s",
    "--latency",
    "0ms,20ms,150ms",
    "--noise-angle",
    "0,1e-3",
    "--seeds",
    "2",
];

/// Why Slurm cannot be used here, if it cannot.
fn slurm_missing() -> Option<String> {
    // Found on PATH first: run_with_limit panics on a program it cannot start.
    let found = std::env::var_os("PATH").is_some_and(|p| {
        std::env::split_paths(&p).any(|d| d.join("sinfo").is_file() && d.join("sbatch").is_file())
    });
    if !found {
        return Some("no sinfo and sbatch on PATH".to_owned());
    }
    let mut sinfo = Command::new("sinfo");
    sinfo.args(["-h", "-o", "%T"]);
    match run_with_limit("sinfo", sinfo, QUERY_LIMIT) {
        (st, _, err) if !st.success() => Some(format!("sinfo fails: {}", err.trim())),
        (_, states, _) => {
            let usable = states
                .lines()
                .any(|s| s.starts_with("idle") || s.starts_with("mixed") || s.starts_with("alloc"));
            (!usable).then(|| format!("no node takes jobs (states: {})", states.trim()))
        }
    }
}

fn script(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/slurm")
        .join(name)
}

/// Cancels every job of this name when dropped: nothing the test submitted outlives it.
struct CancelOnDrop(String);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        let mut c = Command::new("scancel");
        c.arg(format!("--name={}", self.0));
        // No panic in a drop: a scancel that cannot start or does not return is let go.
        if let Ok(mut g) = ChildGuard::spawn("scancel", &mut c) {
            let _ = g.wait_or_kill(QUERY_LIMIT);
        }
    }
}

#[test]
#[ignore = "needs a Slurm cluster: bash scripts/cluster/slurm-single-node.sh, then \
            cargo test -p hil-tests --test slurm -- --ignored"]
fn the_slurm_array_job_merges_into_the_unsharded_files() {
    if let Some(why) = slurm_missing() {
        panic!("no Slurm to run on: {why} (bash scripts/cluster/slurm-single-node.sh sets one up)");
    }
    let name = unique_prefix("slurm");
    let _cancel = CancelOnDrop(name.clone());
    let out = OutDir::new(&name);
    let root = out.path().join("campaign");
    let monitor = bin_dir().join("monitor");
    let mut sbatch = Command::new("sbatch");
    sbatch
        .args(["--wait", "--array=0-2", "--cpus-per-task=1", SLURM_TIME])
        .arg(format!("--job-name={name}"))
        .arg(format!("--output={}/task-%a.out", out.path().display()))
        .env("MONITOR", &monitor)
        .arg(script("sweep-array.sbatch"))
        .arg(&root)
        .args(CAMPAIGN)
        .arg("--check")
        .arg("1");
    let (st, stdout, stderr) = run_with_limit("sbatch-array", sbatch, LIMIT);
    let logs: String = (0..3)
        .map(|i| {
            std::fs::read_to_string(out.path().join(format!("task-{i}.out"))).unwrap_or_default()
        })
        .collect();
    assert!(
        st.success(),
        "the array job failed: {stdout}{stderr}\n{logs}"
    );
    for i in 0..3 {
        assert!(logs.contains(&format!("shard {i}/3")), "{logs}");
    }
    let mut merge = Command::new("sbatch");
    merge
        .args(["--wait", SLURM_TIME])
        .arg(format!("--job-name={name}"))
        .arg(format!("--output={}/merge.out", out.path().display()))
        .env("MONITOR", &monitor)
        .arg(script("merge.sbatch"))
        .arg(&root);
    let (st, stdout, stderr) = run_with_limit("sbatch-merge", merge, LIMIT);
    let log = std::fs::read_to_string(out.path().join("merge.out")).unwrap_or_default();
    assert!(
        st.success(),
        "the merge job failed: {stdout}{stderr}\n{log}"
    );

    // The same campaign, unsharded, on this machine.
    let whole = out.path().join("whole");
    let mut one = Command::new(&monitor);
    one.arg("sweep")
        .args(CAMPAIGN)
        .args(["--no-check", "--quiet", "--out"])
        .arg(&whole);
    let (st, _, stderr) = run_with_limit("sweep", one, LIMIT);
    assert!(st.success(), "{stderr}");
    assert_same_files(&whole, &root.join("merged"));
    // The one lockstep re-run of the sample was done by the task that owns it, and matched.
    let checks: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("merged/check.json")).unwrap())
            .unwrap();
    let checks = checks.as_array().unwrap();
    assert_eq!(checks.len(), 1, "{checks:?}");
    assert_eq!(checks[0]["mismatches"], serde_json::json!([]));
    assert!(checks[0]["error"].is_null(), "{}", checks[0]);
}
