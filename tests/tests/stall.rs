//! End-to-end test of a stall of the real-time plant: a plant held up (here by SIGSTOP, as a
//! loaded machine holds it up) passes the ticks it missed as one stall, never a burst. The stall
//! is an event in `run.mcap` and a fact in `report.json`; the truth stays gapless, flagged on the
//! stalled ticks; no measurement is published for them, and no gap counter takes them for lost;
//! a stopped plant is not a crashed one.
//!
//! The run uses a 2 ms watchdog: a stopped plant is alive (neither the monitor nor the
//! controller declares it crashed), and the stall does not trip the watchdog (its answers come
//! while the plant is stopped, and the first tick after the stall takes them fresh). Only the stop's lower bound (the test sleeps
//! at least 300 ms between SIGSTOP and SIGCONT) enters an assertion, never a measured time.

use hil_tests::{
    KillOnDrop, OutDir, json_file, monitor_run, pid_of, read_run, report, signal, unique_prefix,
    wait_until_running,
};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);
/// How long the plant is stopped.
const STOP: Duration = Duration::from_millis(300);

#[test]
fn a_stopped_plant_stalls_once_and_never_bursts() {
    let prefix = unique_prefix("plant-stall");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut cmd = monitor_run(&prefix, out.path(), &["--duration", "6s"]);
    cmd.stdout(std::process::Stdio::null());
    cmd.stderr(std::fs::File::create(out.path().join("monitor.err")).unwrap());
    let mut monitor = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(out.path());
    let plant = pid_of(&prefix, "plant-proc");
    signal(plant, "STOP");
    std::thread::sleep(STOP);
    signal(plant, "CONT");
    let status = monitor.wait_or_kill(LIMIT).expect("the run finished");
    let stderr = std::fs::read_to_string(out.path().join("monitor.err")).unwrap_or_default();
    let rep = report(out.path());
    println!("stalls {}; exit {status}", rep["stalls"]);

    // The stall is recorded, as one event per stall, and in the report.
    let rec = read_run(out.path());
    let stalls: Vec<_> = rec
        .events
        .iter()
        .filter(|e| e.event_kind() == Some(link::RunEventKind::Stall))
        .collect();
    assert!(!stalls.is_empty(), "no stall event: {stderr}");
    for e in &stalls {
        println!("stall event: {} (value {})", e.text_str(), e.value);
        assert!(e.text_str().contains("ticks stalled"), "{}", e.text_str());
    }
    let stalled_ticks: u64 = stalls.iter().map(|e| e.value).sum();
    // Stopped for at least 300 ms at 1 kHz: at least 299 ticks more than a period late.
    assert!(stalled_ticks >= 299, "{stalled_ticks}");
    assert_eq!(rep["stalls"]["count"], stalls.len());
    assert_eq!(rep["stalls"]["ticks"], stalled_ticks);
    assert_eq!(
        rep["overruns"], stalled_ticks,
        "every overrun is a tick of a stall"
    );
    let plant_json = json_file(&out.path().join("plant.json"));
    assert_eq!(plant_json["overruns"], stalled_ticks);

    // The truth is gapless, the stalled ticks flagged; no measurement was published for them.
    let ticks = rep["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 6001);
    assert_eq!(rec.truth.len() as u64, ticks);
    assert!(rec.truth.iter().enumerate().all(|(i, t)| t.seq == i as u64));
    let flagged: Vec<u64> = rec
        .truth
        .iter()
        .filter(|t| t.stalled())
        .map(|t| t.seq)
        .collect();
    assert_eq!(flagged.len() as u64, stalled_ticks);
    assert_eq!(rep["stalls"]["first_tick"], flagged[0]);
    assert!(rec.measurement.iter().all(|m| !flagged.contains(&m.seq)));
    assert_eq!(rec.measurement.len() as u64 + stalled_ticks, ticks);
    // The first measurement after a stall declares the seqs just before it as skipped, and
    // they are exactly stalled ticks; only a stall that ends the run is declared by none.
    let flagged_set: std::collections::BTreeSet<u64> = flagged.iter().copied().collect();
    for m in rec.measurement.iter().filter(|m| m.skipped > 0) {
        let skipped = m.seq - u64::from(m.skipped)..m.seq;
        assert!(skipped.clone().all(|s| flagged_set.contains(&s)), "{m:?}");
    }
    let declared: u64 = rec.measurement.iter().map(|m| u64::from(m.skipped)).sum();
    let last_measured = rec.measurement.last().map_or(0, |m| m.seq);
    let trailing = flagged.iter().filter(|&&s| s > last_measured).count() as u64;
    assert_eq!(declared + trailing, stalled_ticks);

    // No burst (the measurements above are one per unstalled tick): nothing lost on the
    // monitor's lossless links. The controller's link holds 64 samples, which a burst of the
    // stalled ticks would overflow; it can still overflow when the machine starves the
    // controller itself (39 lost in one CI run whose whole machine was held up: 186 stalls in
    // 6 s), counted, and then the declarations that the lost samples carried are not seen.
    assert_eq!(rep["dropped"]["measurement@monitor"], 0, "{rep}");
    assert_eq!(rep["dropped"]["truth@monitor"], 0, "{rep}");
    let controller = json_file(&out.path().join("controller.json"));
    let at_controller = &controller["links"]["measurement"];
    assert_eq!(
        rep["dropped"]["measurement@controller"], at_controller["lost"],
        "{controller}"
    );
    let skipped = at_controller["skipped"].as_u64().unwrap();
    if at_controller["lost"] == 0 {
        assert_eq!(skipped, declared, "{controller}");
    } else {
        assert!(skipped <= declared, "{controller}");
    }

    // A stopped plant is not a crashed one. `monitor_run` passes `--allow-fall`, so a fall here
    // is the run's outcome, not a broken limit (tests/tests/soak.rs has the fall that breaks one).
    assert!(rep["crash"].is_null(), "{rep}");
    if let Some(t) = rep["fell_at_s"].as_f64() {
        println!("the pendulum fell at {t} s");
    }
    assert!(status.success(), "{stderr}");
}
