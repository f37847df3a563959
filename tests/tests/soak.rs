//! End-to-end tests of `monitor soak`: a short soak with generous limits passes (exit 0) with
//! its verdict, its floor, what was in force and its status lines; a plant stopped for 1.5 s in
//! the middle of a soak breaks the overrun and stall limits, which the verdict names (exit 3); a bad limits
//! file is refused before anything runs (exit 2).
//!
//! No time is asserted: the stall is a SIGSTOP of 1.5 s, which makes at least ~1500 periods
//! late whatever the machine's load, and the generous limits hold on any machine.

use hil_tests::{
    KillOnDrop, OutDir, bin_dir, pid_of, report, run_with_limit, signal, unique_prefix,
};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(300);

/// Limits no machine breaks, however loaded, except on the fall (allowed) and the trips.
const GENEROUS: [&str; 15] = [
    "--max-lateness-p999",
    "60s",
    "--max-round-trip-p99",
    "60s",
    "--max-missed",
    "100000000",
    "--max-dropped",
    "100000000",
    "--max-overruns",
    "100000000",
    "--max-stalls",
    "100000000",
    "--max-trips",
    "1",
    "--allow-fall",
];

fn soak(prefix: &str, out: &OutDir, args: &[&str]) -> Command {
    let mut c = Command::new(bin_dir().join("monitor"));
    c.arg("soak")
        .arg("--prefix")
        .arg(prefix)
        .arg("--out")
        .arg(out.path())
        .args(hil_tests::no_rt_unless_asked(args))
        .args(args)
        .stdin(Stdio::null());
    c
}

fn checks(r: &serde_json::Value) -> Vec<(String, bool)> {
    r["verdict"]["checks"]
        .as_array()
        .expect("a verdict")
        .iter()
        .map(|c| {
            (
                c["limit"].as_str().unwrap().to_owned(),
                c["held"].as_bool().unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_short_soak_with_generous_limits_passes_with_its_verdict_floor_and_status() {
    let prefix = unique_prefix("soak_pass");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut args = vec![
        "--duration",
        "4s",
        "--baseline",
        "1s",
        "--status-every",
        "500ms",
        "--load",
        "cpu:1",
    ];
    args.extend(GENEROUS);
    let (mut monitor, err) = start_and_wait(&prefix, &out, &args, 100);
    // The load runs beside the loop, as a child of the monitor, and ends with it.
    let workers = format!("load-worker --parent-pid {}", monitor.id().unwrap());
    assert_eq!(
        hil_tests::pids_with_arg(&workers).len(),
        1,
        "one load process"
    );
    let status = monitor.wait_or_kill(LIMIT).expect("the soak ends");
    let stderr = std::fs::read_to_string(&err).unwrap_or_default();
    let stdout = std::fs::read_to_string(out.path().join("report.md")).unwrap_or_default();
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert!(
        hil_tests::wait_no_children(&workers, Duration::from_secs(10)).is_some(),
        "a load process outlived its soak"
    );
    let r = report(out.path());
    assert!(r["load"].as_str().unwrap().starts_with("cpu:1"), "{r:#}");
    let c = checks(&r);
    let names: Vec<&str> = c.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "lateness p99.9",
            "round trip p99",
            "missed cycles",
            "dropped samples",
            "overruns",
            "stalls",
            "safety trips"
        ],
        "{r:#}"
    );
    assert!(c.iter().all(|(_, held)| *held), "{r:#}");
    assert!(stdout.contains("verdict: every limit held"), "{stdout}");
    // The floor: the bare loop ran for its second, in the same sitting.
    assert_eq!(r["floor"]["baseline"]["ticks"], 1000, "{r:#}");
    assert!(r["floor"]["lateness_ratio"]["p99"].is_number(), "{r:#}");
    // What was in force, for every process, and the machine.
    for p in ["plant", "controller", "monitor"] {
        assert!(r["in_force"][p]["policy"].is_string(), "{p}: {r:#}");
        assert!(
            r["resident_kb"][p]["end_kb"].as_u64().unwrap() > 0,
            "{p}: {r:#}"
        );
    }
    assert!(r["machine"]["cpus"].as_u64().unwrap() >= 1, "{r:#}");
    // Off a terminal, the status is plain lines on stderr.
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("monitor: ") && l.contains(" Hz") && l.contains("| missed "))
        .collect();
    assert!(lines.len() >= 2, "status lines: {stderr}");
}

#[test]
fn a_plant_stalled_in_a_soak_breaks_the_overrun_and_stall_limits_with_exit_3() {
    let prefix = unique_prefix("soak_stall");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut args = vec![
        "--duration",
        "8s",
        "--baseline",
        "0s",
        "--status-every",
        "100ms",
    ];
    // The limits a stall of 1.5 s must break, whatever the load: overruns (it alone is ~1500
    // periods) and stalls (a loaded machine stalls the plant for a period or two now and then,
    // but never for a second).
    for pair in GENEROUS[..14].chunks(2) {
        let limit = match pair[0] {
            "--max-overruns" => "500",
            "--max-stalls" => "0",
            _ => pair[1],
        };
        args.extend([pair[0], limit]);
    }
    args.push("--allow-fall");
    let (mut monitor, err) = start_and_wait(&prefix, &out, &args, 500);
    let plant = pid_of(&prefix, "plant-proc");
    signal(plant, "STOP");
    std::thread::sleep(Duration::from_millis(1500));
    signal(plant, "CONT");
    let status = monitor.wait_or_kill(LIMIT).expect("the soak ends");
    let text = std::fs::read_to_string(&err).unwrap_or_default();
    assert_eq!(status.code(), Some(3), "{text}");
    let r = report(out.path());
    assert!(r["overruns"].as_u64().unwrap() >= 1400, "{r:#}");
    let broken: Vec<String> = checks(&r)
        .into_iter()
        .filter(|(_, held)| !held)
        .map(|(n, _)| n)
        .collect();
    assert_eq!(broken, ["overruns", "stalls"], "{r:#}");
    assert!(text.contains("limit broken: overruns <= 500"), "{text}");
    // The stall is in the report as what it was: one of at least 1.4 s.
    assert!(
        r["stalls"]["longest_ms"].as_f64().unwrap() >= 1400.0,
        "{r:#}"
    );
    assert!(text.contains("limit broken: stalls <= 0"), "{text}");
}

/// Starts a soak with `args` (stderr to `DIR/monitor.err`) and waits until its plant has
/// ticked past `tick` (its status lines say so); the monitor's guard and the stderr file.
fn start_and_wait(
    prefix: &str,
    out: &OutDir,
    args: &[&str],
    tick: u64,
) -> (runtime::ChildGuard, std::path::PathBuf) {
    let err = out.path().join("monitor.err");
    std::fs::create_dir_all(out.path()).unwrap();
    let mut cmd = soak(prefix, out, args);
    cmd.stdout(Stdio::null())
        .stderr(std::fs::File::create(&err).unwrap());
    let mut monitor = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    let t0 = Instant::now();
    loop {
        let text = std::fs::read_to_string(&err).unwrap_or_default();
        let running = text.lines().any(|l| {
            l.split(" tick ")
                .nth(1)
                .and_then(|t| t.split('/').next())
                .and_then(|t| t.parse::<u64>().ok())
                .is_some_and(|t| t > tick)
        });
        if running {
            return (monitor, err);
        }
        assert!(
            monitor.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(120),
            "never ran:\n{text}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_soak_stopped_by_sigterm_ends_with_the_verdict_so_far() {
    let prefix = unique_prefix("soak_term");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut args = vec![
        "--duration",
        "10m",
        "--baseline",
        "0s",
        "--status-every",
        "100ms",
    ];
    args.extend(GENEROUS);
    let (mut monitor, err) = start_and_wait(&prefix, &out, &args, 300);
    signal(monitor.id().unwrap(), "TERM");
    let status = monitor.wait_or_kill(LIMIT).expect("the soak ends");
    let text = std::fs::read_to_string(&err).unwrap_or_default();
    assert_eq!(status.code(), Some(130), "{text}");
    let r = report(out.path());
    assert_eq!(r["interrupted"], true, "{r:#}");
    assert!(checks(&r).iter().all(|(_, held)| *held), "{r:#}");
    assert!(r["ticks"].as_u64().unwrap() > 300, "{r:#}");
    // Everything up to the stop is in a readable recording.
    let (status, _, stderr) = run_with_limit(
        "analyze",
        hil_tests::monitor_cmd(&["analyze", out.path().join("run.mcap").to_str().unwrap()]),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
}

#[test]
fn a_fall_and_a_trip_are_broken_limits_of_monitor_run_unless_allowed() {
    let prefix = unique_prefix("run_fall");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    // Lockstep, so each run is deterministic; the default trip tail ends each run 1 s after its
    // trip.
    let run = |extra: &[&str]| {
        let mut c = Command::new(bin_dir().join("monitor"));
        c.args(["run", "--clock", "lockstep", "--duration", "5s"])
            .args(["--no-progress", "--force", "--prefix", &prefix])
            .arg("--out")
            .arg(out.path())
            .args(extra);
        run_with_limit("monitor", c, LIMIT)
    };
    let broken = |r: &serde_json::Value| -> Vec<String> {
        checks(r)
            .into_iter()
            .filter(|(_, held)| !held)
            .map(|(n, _)| n)
            .collect()
    };
    // Case 3's HRNTSMC falls by itself (the paper's Table 5): the fall and the supervisor's
    // `fallen` trip it ends with are both broken limits; --allow-fall allows both.
    let (status, _, stderr) = run(&["--case", "3"]);
    assert_eq!(status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("limit broken: pendulum upright never falls"),
        "{stderr}"
    );
    let r = report(out.path());
    assert_eq!(broken(&r), ["safety trips", "pendulum upright"], "{r:#}");
    assert_eq!(r["trips"][0]["rule"], "fallen", "{r:#}");
    assert!(r["fell_at_s"].is_number(), "{r:#}");
    let (status, _, stderr) = run(&["--case", "3", "--allow-fall"]);
    assert_eq!(status.code(), Some(0), "{stderr}");

    // A controller stall of 5 ticks trips a 2 ms watchdog: the trip is broken, and the
    // pendulum, which falls only after the trip with zero force, counts as upright until it.
    let stall = [
        "--stall-at",
        "500",
        "--stall-ticks",
        "5",
        "--watchdog",
        "2ms",
    ];
    let (status, _, stderr) = run(&stall);
    assert_eq!(status.code(), Some(3), "{stderr}");
    assert!(
        stderr
            .contains("limit broken: safety trips <= 0 (--allow-trip RULE to allow): 1 (watchdog"),
        "{stderr}"
    );
    let r = report(out.path());
    assert_eq!(broken(&r), ["safety trips"], "{r:#}");
    assert!(r["fell_at_s"].is_null(), "{r:#}");
    assert!(
        checks(&r).iter().any(|(n, _)| n == "pendulum upright"),
        "{r:#}"
    );
    let mut allowed = stall.to_vec();
    allowed.extend(["--allow-trip", "watchdog"]);
    let (status, _, stderr) = run(&allowed);
    assert_eq!(status.code(), Some(0), "{stderr}");
}

#[test]
fn a_bad_limits_file_is_refused_before_anything_runs() {
    let prefix = unique_prefix("soak_bad");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    std::fs::create_dir_all(out.path()).unwrap();
    let limits = out.path().join("limits.toml");
    std::fs::write(&limits, "max_lateness_p999 = \"soon\"\n").unwrap();
    let (status, _, stderr) = run_with_limit(
        "monitor",
        soak(
            &prefix,
            &out,
            &["--limits", limits.to_str().unwrap(), "--duration", "1s"],
        ),
        LIMIT,
    );
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("max_lateness_p999") && stderr.contains("not a duration"),
        "{stderr}"
    );
    assert!(!out.path().join("run.mcap").exists());
    let (status, _, stderr) = run_with_limit(
        "monitor",
        soak(&prefix, &out, &["--clock", "lockstep"]),
        LIMIT,
    );
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--clock lockstep"), "{stderr}");
    let (status, _, stderr) =
        run_with_limit("monitor", soak(&prefix, &out, &["--load", "gpu:1"]), LIMIT);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("gpu"), "{stderr}");
    // A remote soak's floor and load would be this host's, its loop the rig box's.
    let (status, _, stderr) = run_with_limit(
        "monitor",
        soak(&prefix, &out, &["--remote", "tcp/127.0.0.1:7447"]),
        LIMIT,
    );
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--remote with --baseline or --load"),
        "{stderr}"
    );
    assert!(!out.path().join("run.mcap").exists());
}
