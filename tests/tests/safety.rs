//! End-to-end safety: a controller killed with SIGKILL, a rig emulator killed mid-run, a rig
//! that never answers. The real binaries run on a unique prefix each; the tests assert ticks,
//! forces and rules from the recorded truth and the report, never times.

// Forces after a trip are exactly zero: exact comparison is the point.
#![allow(clippy::float_cmp)]

use hil_tests::{
    OutDir, assert_no_children, kill9, monitor_run, pid_of, read_run, report, run_with_limit,
    unique_prefix, wait_until_running,
};
use link::{PlantTruth, RunEventKind};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

/// The tick of the last fresh command in the truth: the last tick whose applied command
/// differs from the tick before's.
fn last_fresh(truth: &[PlantTruth]) -> usize {
    truth
        .windows(2)
        .rposition(|w| w[1].command_seq != w[0].command_seq)
        .map(|i| i + 1)
        .expect("some command was applied")
}

/// Runs `monitor run` with `args`, kills `victim` once it records, and returns the exit code
/// and the monitor's stderr; prints how long the monitor took to exit after the kill.
fn run_and_kill(
    test: &str,
    out: &OutDir,
    prefix: &str,
    args: &[&str],
    victim: &str,
) -> (i32, String) {
    let err = out.path().join("monitor.err");
    let mut cmd = monitor_run(prefix, out.path(), args);
    cmd.stdout(std::process::Stdio::null());
    cmd.stderr(std::fs::File::create(&err).unwrap());
    let mut g = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(out.path());
    let t0 = std::time::Instant::now();
    kill9(pid_of(prefix, victim));
    let status = g
        .wait_or_kill(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("{test}: the monitor did not stop within 60 s"));
    println!(
        "{test}: the monitor exited {:?} after the SIGKILL of {victim}",
        t0.elapsed()
    );
    assert_no_children(prefix);
    (
        status.code().unwrap_or(-1),
        std::fs::read_to_string(err).unwrap(),
    )
}

/// The crash is named by the monitor on stderr and in a `Fault` event of its own in the file.
fn assert_crash_named(victim: &str, stderr: &str, events: &[link::RunEvent]) {
    let named = format!("{victim} was killed by signal 9 (SIGKILL)");
    assert!(stderr.contains(&named), "{stderr}");
    // The cause, not buried: no routine status lines joined to it, no empty log tail.
    assert!(
        !stderr.contains("missed cycles") && !stderr.contains(" | ") && !stderr.contains(": ;"),
        "{stderr}"
    );
    assert!(
        events
            .iter()
            .any(|e| e.event_kind() == Some(RunEventKind::Fault)
                && e.code == link::Sender::Monitor.code()
                && e.text_str().starts_with(&named)),
        "no Fault event of the monitor naming {victim}"
    );
}

#[test]
fn sigkill_of_the_controller_zeroes_the_force_at_the_tick_it_is_found_gone_whatever_the_watchdog() {
    let prefix = unique_prefix("kill-controller");
    let out = OutDir::new(&prefix);
    // A watchdog of 1 s (1000 ticks): it is not what catches the dead controller.
    let (code, stderr) = run_and_kill(
        "kill-controller",
        &out,
        &prefix,
        // The defaults' real-time settings, asked for: the SIGKILL of a SCHED_FIFO controller.
        &[
            "--duration",
            "60s",
            "--watchdog",
            "1s",
            "--rt-fifo",
            "80",
            "--mlockall",
        ],
        "controller-proc",
    );
    assert_eq!(code, 1, "a killed controller fails the run");
    let rec = read_run(out.path());
    assert_crash_named("controller-proc", &stderr, &rec.events);
    let rep = report(out.path());
    let trip = &rep["trips"][0];
    // The plant looks at the controller's process (its pidfd) at every tick: the first tick at
    // which the process is gone trips `controller_lost`, long before the watchdog's 1000 ticks.
    // Between the last fresh command and that tick the force is the held one (the process was
    // still exiting); from it on, zero, until the plant stopped after that tick.
    assert_eq!(trip["rule"], "controller_lost", "{trip}");
    let at = usize::try_from(trip["tick"].as_u64().unwrap()).unwrap();
    // The last fresh command before the trip (one taken at the trip's tick is not applied).
    let j = last_fresh(&rec.truth[..at]);
    println!(
        "last fresh command at tick {j} ({} N); controller_lost at tick {at}: {} ticks held; \
         {} ticks recorded after the last command",
        rec.truth[j].u_applied,
        at - j - 1,
        rec.truth.len() - 1 - j
    );
    assert!(at > j, "tripped at {at}, before the last command at {j}");
    assert!(
        rec.truth.len() > at,
        "the plant recorded no tick at its trip (tick {at})"
    );
    for t in &rec.truth[j + 1..at] {
        assert_eq!(t.u_applied, rec.truth[j].u_applied, "tick {}: held", t.seq);
    }
    for t in &rec.truth[at..] {
        assert_eq!(
            t.u_applied, 0.0,
            "tick {}: force after the controller was found gone",
            t.seq
        );
    }
    assert!(
        rec.events
            .iter()
            .any(|e| e.event_kind() == Some(RunEventKind::Trip)),
        "a Trip event in the recording"
    );
}

#[test]
fn lockstep_sigkill_of_the_controller_trips_controller_lost_with_zero_force_at_the_next_tick() {
    let prefix = unique_prefix("kill-controller-lockstep");
    let out = OutDir::new(&prefix);
    let (code, stderr) = run_and_kill(
        "kill-controller-lockstep",
        &out,
        &prefix,
        &[
            "--clock",
            "lockstep",
            "--duration",
            "600s",
            "--watchdog",
            "1s",
        ],
        "controller-proc",
    );
    assert_eq!(code, 1, "a killed controller fails the run");
    let rec = read_run(out.path());
    assert_crash_named("controller-proc", &stderr, &rec.events);
    let last = rec.truth.last().expect("truth");
    // Lockstep: the plant waited for the answer of its last tick, found the controller gone,
    // and finished that tick with zero force.
    assert_eq!(last.u_applied, 0.0);
    assert_eq!(rec.truth.len() - 1, last_fresh(&rec.truth) + 1);
    let rep = report(out.path());
    assert_eq!(rep["trips"][0]["rule"], "controller_lost");
    assert_eq!(rep["trips"][0]["tick"].as_u64(), Some(last.seq));
}

#[test]
fn a_killed_rig_emulator_is_a_lost_link_that_trips_the_supervisor_and_fails_the_run() {
    let prefix = unique_prefix("kill-emulator");
    let out = OutDir::new(&prefix);
    // Only the lost link may trip here: a watchdog longer than the run.
    let (code, stderr) = run_and_kill(
        "kill-emulator",
        &out,
        &prefix,
        &[
            "--rig",
            "emulator",
            "--duration",
            "8s",
            "--watchdog-cycles",
            "100000",
        ],
        "rig-emulator",
    );
    // The plant finishes its run, safely; the trip fails the run (exit code 3), named.
    assert_eq!(code, 3, "{stderr}");
    assert!(
        stderr.contains("limit broken: safety trips <= 0 (allowed: fallen): 1 (link_lost at tick"),
        "{stderr}"
    );
    let rep = report(out.path());
    assert_eq!(rep["trips"][0]["rule"], "link_lost", "{}", rep["trips"]);
    let tick = rep["trips"][0]["tick"].as_u64().unwrap() as usize;
    let rec = read_run(out.path());
    assert!(rec.truth[tick..].iter().all(|t| t.u_applied == 0.0));
    // The readings that did not come are invalid in the truth, and counted by the plant.
    let plant: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("plant.json")).unwrap())
            .unwrap();
    let missing = plant["rig_stats"]["missing"].as_u64().unwrap();
    // The report says what the rig saw: the rig, its counts and the wire's round trip.
    assert_eq!(rep["rig"]["rig"], plant["rig"], "{}", rep["rig"]);
    assert!(rep["rig"]["rig"].as_str().unwrap().starts_with("udp://"));
    assert_eq!(rep["rig"]["counts"], plant["rig_stats"]);
    assert!(rep["rig"]["round_trip_us"]["count"].as_u64() > Some(0));
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(
        md.contains(&format!("{missing} readings missing (recorded invalid)")),
        "{md}"
    );
    // A stalled tick senses nothing (its truth is invalid whatever the rig did), and reads the
    // rig only when it has a model (the emulator reports one): so every invalid tick that was not
    // stalled is a missing reading, and the other missing readings are of stalled ticks. (A dead
    // link's reads wait out their timeout, so this run stalls a lot on a loaded machine.)
    let invalid = rec
        .truth
        .iter()
        .filter(|t| t.valid == 0 && !t.stalled())
        .count() as u64;
    let stalled = rec.truth.iter().filter(|t| t.stalled()).count() as u64;
    assert!(
        invalid <= missing && missing <= invalid + stalled,
        "{invalid} invalid unstalled ticks, {stalled} stalled, {missing} missing readings"
    );
    assert!(missing >= 10, "{missing}");
}

#[test]
fn a_rig_that_does_not_answer_is_a_clear_failure() {
    let prefix = unique_prefix("no-rig");
    let out = OutDir::new(&prefix);
    // Nothing listens on port 9 (discard) of loopback.
    let (status, _, stderr) = run_with_limit(
        "no-rig",
        monitor_run(&prefix, out.path(), &["--rig", "udp://127.0.0.1:9"]),
        LIMIT,
    );
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("no rig answers at udp://127.0.0.1:9"),
        "{stderr}"
    );
    assert_no_children(&prefix);
}

/// A controller killed in lockstep takes the telemetry still in its tap with it; the commands
/// the plant received are all recorded (the plant taps them as it takes them), and the telemetry
/// the monitor never received is counted, from the plant's count of commands: received plus
/// counted lost is what the plant saw, on both links.
#[test]
fn lockstep_sigkill_of_the_controller_records_every_command_the_plant_received_and_counts_the_lost_telemetry()
 {
    let prefix = unique_prefix("kill-controller-lockstep-rec");
    let out = OutDir::new(&prefix);
    let (code, _stderr) = run_and_kill(
        "kill-controller-lockstep-rec",
        &out,
        &prefix,
        &["--clock", "lockstep", "--duration", "600s"],
        "controller-proc",
    );
    assert_eq!(code, 1, "a killed controller fails the run");
    let plant = hil_tests::json_file(&out.path().join("plant.json"));
    let seen = plant["links"]["command"]["received"].as_u64().unwrap();
    let rec = read_run(out.path());
    let rep = report(out.path());
    let lost = |link: &str| rep["dropped"][format!("{link}@monitor")].as_u64().unwrap();
    println!(
        "the plant received {seen} commands; run.mcap holds {} commands and {} telemetry \
         samples; counted lost: {} commands, {} telemetry",
        rec.command.len(),
        rec.telemetry.len(),
        lost("command"),
        lost("telemetry"),
    );
    assert!(seen > 0, "{plant}");
    assert_eq!(
        rec.command.len() as u64,
        seen,
        "every command the plant received is recorded"
    );
    assert_eq!(lost("command"), 0);
    assert!(
        rec.command
            .iter()
            .enumerate()
            .all(|(i, c)| c.seq == i as u64),
        "the commands are recorded in order, without gaps"
    );
    assert_eq!(
        rec.telemetry.len() as u64 + lost("telemetry"),
        seen,
        "telemetry received + counted lost is one per command the plant received"
    );
    assert_eq!(
        rep["samples"]["telemetry"].as_u64(),
        Some(rec.telemetry.len() as u64)
    );
    // The truth and the measurements are the plant's, which outlived its controller: complete.
    assert_eq!(lost("truth"), 0);
    assert_eq!(lost("measurement"), 0);
    assert_eq!(rec.truth.len() as u64, plant["ticks"].as_u64().unwrap());
    if lost("telemetry") > 0 {
        assert!(
            rep["notes"].as_array().unwrap().iter().any(|n| n
                .as_str()
                .unwrap()
                .contains("counted lost on telemetry@monitor")),
            "{}",
            rep["notes"]
        );
    }
}
