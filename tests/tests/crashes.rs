//! End-to-end tests of dead and stopped processes: a monitor killed with SIGKILL takes its
//! children down with it (the plant in its safe state), a monitor stopped with SIGSTOP is not a
//! dead one (lockstep waits and loses nothing, real time counts every loss per link), a killed
//! plant is noticed by the controller, which exits cleanly, and a run on the prefix of a run
//! whose every process was killed starts without any manual step.
//!
//! Each test runs the real binaries on its own prefix and kills whatever is left of them when
//! it ends, also when it fails. Times are printed; they are checked only against generous hang
//! guards, never asserted.

use hil_tests::{
    KillOnDrop, OutDir, json_file, kill9, monitor_run, pid_of, read_run, report, run_with_limit,
    signal, unique_prefix, wait_no_children, wait_until_running,
};
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(300);
/// A hang guard: far longer than the 1 s the processes take.
const HANG_GUARD: Duration = Duration::from_secs(20);

/// Starts `monitor run` with `args` (stderr to `DIR/monitor.err`) and waits until it records.
fn start(prefix: &str, out: &OutDir, args: &[&str]) -> runtime::ChildGuard {
    let mut cmd = monitor_run(prefix, out.path(), args);
    cmd.stdout(std::process::Stdio::null());
    cmd.stderr(std::fs::File::create(out.path().join("monitor.err")).unwrap());
    let g = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(out.path());
    g
}

/// Kills the monitor of a run over the rig emulator and checks that every process stops and
/// that the plant's safe stop reached the rig.
fn kill_the_monitor(test: &str, clock: &str) {
    let prefix = unique_prefix(test);
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    // A watchdog that cannot trip: the plant's safe stop is the one it makes when it stops (or,
    // if its controller is seen gone first, the `controller_lost` trip's).
    let mut monitor = start(
        &prefix,
        &out,
        &[
            "--clock",
            clock,
            "--rig",
            "emulator",
            "--duration",
            "600s",
            "--watchdog-cycles",
            "1000000",
        ],
    );
    let t0 = Instant::now();
    kill9(monitor.id().unwrap());
    assert!(monitor.wait_or_kill(HANG_GUARD).is_some());
    assert!(
        wait_no_children(&prefix, HANG_GUARD).is_some(),
        "children outlived their monitor: {prefix}"
    );
    let gone = t0.elapsed();
    println!("{clock}: every child of the killed monitor was gone {gone:?} after the SIGKILL");

    let plant = json_file(&out.path().join("plant.json"));
    assert_eq!(plant["end"], "interrupted", "{plant}");
    assert_eq!(plant["safe_stopped"], true, "{plant}");
    assert!(plant["ticks"].as_u64().unwrap() < 600_001, "{plant}");
    let controller = json_file(&out.path().join("controller.json"));
    assert!(
        controller["stop"] == "shutdown" || controller["stop"] == "plant_stop",
        "{controller}"
    );
    // The rig ended safe. In lockstep (no silence watchdog on the rig) by the plant's own
    // SafeStop; in real time the rig's 1 s silence watchdog may also have stopped it first, if
    // the loaded machine held the plant back that long.
    let rig = json_file(&out.path().join("rig.json"));
    println!("{clock}: the rig counted {rig}");
    if clock == "lockstep" {
        assert_eq!(rig["safe_stops"], 1, "{rig}");
        assert_eq!(rig["idle_stops"], 0, "{rig}");
    } else {
        let stops = rig["safe_stops"].as_u64().unwrap() + rig["idle_stops"].as_u64().unwrap();
        assert!(stops >= 1, "{rig}");
    }
}

#[test]
fn sigkill_of_the_monitor_stops_its_children_with_the_rig_safe_in_real_time() {
    kill_the_monitor("kill-monitor-rt", "realtime");
}

#[test]
fn sigkill_of_the_monitor_stops_its_children_with_the_rig_safe_in_lockstep() {
    // In lockstep the plant is often blocked on the dead monitor's full queue: the stop
    // request ends that wait too.
    kill_the_monitor("kill-monitor-ls", "lockstep");
}

#[test]
fn a_monitor_stopped_with_sigstop_holds_a_lockstep_run_back_and_loses_nothing() {
    let prefix = unique_prefix("sigstop-ls");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut monitor = start(&prefix, &out, &["--clock", "lockstep", "--duration", "40s"]);
    let pid = monitor.id().unwrap();
    signal(pid, "STOP");
    std::thread::sleep(Duration::from_secs(3));
    signal(pid, "CONT");
    let status = monitor.wait_or_kill(LIMIT).expect("the run finished");
    assert!(
        status.success(),
        "{}",
        std::fs::read_to_string(out.path().join("monitor.err")).unwrap_or_default()
    );
    let rep = report(out.path());
    assert_eq!(rep["ticks"], 40_001);
    for (link, lost) in rep["dropped"].as_object().unwrap() {
        assert_eq!(lost, 0, "{link}");
    }
    let rec = read_run(out.path());
    assert_eq!(rec.truth.len(), 40_001);
    assert!(rec.truth.iter().enumerate().all(|(i, t)| t.seq == i as u64));
}

#[test]
fn a_monitor_stopped_with_sigstop_in_real_time_counts_every_loss_per_link() {
    let prefix = unique_prefix("sigstop-rt");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    // A watchdog that cannot trip: this test is about the monitor's losses only.
    let mut monitor = start(
        &prefix,
        &out,
        &["--duration", "14s", "--watchdog-cycles", "1000000"],
    );
    let pid = monitor.id().unwrap();
    // Longer than the monitor's 4096-sample queues last at 1 kHz.
    signal(pid, "STOP");
    // A stall of the plant while the monitor is stopped: the measurement that declares its
    // ticks skipped is overwritten in the monitor's queue by the 4096 after it, long before the
    // monitor reads again. Its ticks are still skipped, not lost: every measurement carries the
    // plant's running total of skipped ticks.
    std::thread::sleep(Duration::from_secs(1));
    let plant = pid_of(&prefix, "plant-proc");
    signal(plant, "STOP");
    std::thread::sleep(Duration::from_millis(300));
    signal(plant, "CONT");
    std::thread::sleep(Duration::from_millis(6700));
    signal(pid, "CONT");
    let status = monitor.wait_or_kill(LIMIT).expect("the run finished");
    assert!(
        status.success(),
        "{status}: {}",
        std::fs::read_to_string(out.path().join("monitor.err")).unwrap_or_default()
    );
    let rep = report(out.path());
    let ticks = rep["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 14_001);
    let lost = |link: &str| rep["dropped"][format!("{link}@monitor")].as_u64().unwrap();
    let received = |link: &str| rep["samples"][link].as_u64().unwrap();
    println!(
        "stopped 8 s: lost {} truth and {} measurement samples; the recorder's queue dropped {}",
        lost("truth"),
        lost("measurement"),
        rep["dropped"]["recorder_queue"]
    );
    // Every tick's truth is received or counted lost (a stalled tick's truth is published too).
    assert_eq!(received("truth") + lost("truth"), ticks);
    // A stalled tick has no measurement (the one forced above, and a loaded machine stalls the
    // plant now and then); the gap count credits it as skipped, even when the measurement that
    // declared it was itself lost in the stop. So each tick is received, lost or stalled,
    // exactly, and none is counted twice. (The plant's own count of stalled ticks, its
    // overruns: the stall events of the stop missed the monitor's full subscriber, and its gap
    // count on the events link has them.)
    let stalled = rep["overruns"].as_u64().unwrap();
    println!(
        "{stalled} ticks stalled; {} measurements received, {} lost",
        received("measurement"),
        lost("measurement")
    );
    assert!(
        stalled >= 250,
        "the plant stopped for 300 ms stalled: {stalled}"
    );
    assert_eq!(
        received("measurement") + lost("measurement") + stalled,
        ticks,
        "measurements received + lost + stalled ticks"
    );
    assert!(
        lost("truth") > 0,
        "an 8 s stop overflows a 4096-sample queue"
    );
    // And what was received but is not in the file is what the recorder's queue counted.
    let rec = read_run(out.path());
    let in_file = [
        ("truth", rec.truth.len()),
        ("measurement", rec.measurement.len()),
        ("command", rec.command.len()),
        ("telemetry", rec.telemetry.len()),
        ("events", rec.events.len()),
    ];
    let not_recorded: u64 = in_file
        .iter()
        .map(|(link, n)| received(link) - *n as u64)
        .sum();
    assert_eq!(
        Some(not_recorded),
        rep["dropped"]["recorder_queue"].as_u64()
    );
}

#[test]
fn sigkill_of_the_plant_lets_the_controller_exit_cleanly_and_fails_the_run() {
    let prefix = unique_prefix("kill-plant");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut monitor = start(&prefix, &out, &["--duration", "60s"]);
    kill9(pid_of(&prefix, "plant-proc"));
    let status = monitor.wait_or_kill(LIMIT).expect("the monitor stopped");
    assert_eq!(status.code(), Some(1), "a killed plant fails the run");
    let stderr = std::fs::read_to_string(out.path().join("monitor.err")).unwrap();
    assert!(
        stderr.contains("plant-proc was killed by signal 9 (SIGKILL)"),
        "{stderr}"
    );
    let controller = json_file(&out.path().join("controller.json"));
    assert_eq!(controller["stop"], "plant_gone", "{controller}");
    let rep = report(out.path());
    assert_eq!(rep["exits"]["controller-proc"], "exit status: 0", "{rep}");
    assert!(wait_no_children(&prefix, HANG_GUARD).is_some());
}

#[test]
fn a_run_on_the_prefix_of_a_run_killed_outright_starts_without_manual_steps() {
    let prefix = unique_prefix("restart");
    let _cleanup = KillOnDrop(prefix.clone());
    let first = OutDir::new(&format!("{prefix}-first"));
    // Every process killed at once: nothing cleans up, every node and service is left stale.
    let mut monitor = start(&prefix, &first, &["--duration", "600s"]);
    let pids = [
        pid_of(&prefix, "plant-proc"),
        pid_of(&prefix, "controller-proc"),
        monitor.id().unwrap(),
    ];
    for pid in pids {
        signal(pid, "STOP");
    }
    for pid in pids {
        kill9(pid);
    }
    assert!(monitor.wait_or_kill(HANG_GUARD).is_some());
    assert!(wait_no_children(&prefix, HANG_GUARD).is_some());
    // A killed process loses its command line before it closes its files (and the iceoryx2
    // node's lock with them): wait until each is a zombie or gone, i.e. killed outright.
    let t0 = Instant::now();
    while pids.iter().any(|pid| {
        std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
            s.rsplit(')')
                .next()
                .is_some_and(|r| !r.trim_start().starts_with('Z'))
        })
    }) {
        assert!(
            t0.elapsed() < HANG_GUARD,
            "the killed processes did not exit"
        );
        std::thread::sleep(Duration::from_millis(5));
    }

    // The other clock (other service settings), the same prefix: the dead nodes' resources are
    // removed by the new run itself, and none of the old run's samples reaches it.
    let second = OutDir::new(&format!("{prefix}-second"));
    let (status, _, stderr) = run_with_limit(
        "restart",
        monitor_run(
            &prefix,
            second.path(),
            &["--clock", "lockstep", "--duration", "3s"],
        ),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let rec = read_run(second.path());
    assert_eq!(rec.truth.len(), 3001);
    assert!(rec.truth.iter().enumerate().all(|(i, t)| t.seq == i as u64));
    assert_eq!(rec.measurement.len(), 3001);
}
