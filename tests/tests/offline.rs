//! End-to-end tests of the offline tools on runs recorded by the real processes: `monitor
//! analyze` gives the live report bit for bit, in lockstep and in real time.

use hil_tests::{OutDir, monitor_cmd, monitor_run, report, run_with_limit, unique_prefix};
use std::path::Path;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

/// Runs `monitor run` with `args` into a fresh directory; panics unless it succeeds.
fn recorded_run(test: &str, args: &[&str]) -> OutDir {
    let prefix = unique_prefix(test);
    let out = OutDir::new(&prefix);
    let (status, _, stderr) = run_with_limit(test, monitor_run(&prefix, out.path(), args), LIMIT);
    assert!(status.success(), "monitor run failed: {status}\n{stderr}");
    out
}

/// `monitor analyze FILE --json`, parsed.
fn analyze(file: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "analyze".to_owned(),
        file.display().to_string(),
        "--json".to_owned(),
    ];
    args.extend(extra.iter().map(|s| (*s).to_owned()));
    let (status, stdout, stderr) = run_with_limit("analyze", monitor_cmd(&args), LIMIT);
    assert!(
        status.success(),
        "monitor analyze failed: {status}\n{stderr}"
    );
    serde_json::from_str(&stdout).expect("stdout is only the JSON report")
}

/// The indexes and every other number of the offline report equal the live one's, bit for bit
/// (serde_json writes and reads f64 exactly).
fn assert_same_report(live: &serde_json::Value, offline: &serde_json::Value) {
    for k in ["iae_x1", "iae_x3", "eci", "aice_100ms", "aice_1ms"] {
        let (a, b) = (live["metrics"][k].as_f64(), offline["metrics"][k].as_f64());
        assert!(a.is_some(), "no {k} in the live report");
        assert_eq!(
            a.map(f64::to_bits),
            b.map(f64::to_bits),
            "index {k}: live {a:?}, analyze {b:?}"
        );
    }
    let keys: Vec<&String> = live.as_object().expect("an object").keys().collect();
    for k in keys {
        assert_eq!(live[k], offline[k], "report field {k} differs");
    }
    assert_eq!(live, offline);
}

#[test]
fn analyze_gives_the_live_report_bit_for_bit_in_lockstep_with_faults_and_a_stall() {
    let out = recorded_run(
        "analyze-lockstep",
        &[
            "--clock",
            "lockstep",
            "--duration",
            "8s",
            "--seed",
            "5",
            "--meas-latency-us",
            "2000",
            "--noise-angle",
            "1e-3",
            "--encoder-cpr",
            "4096",
            "--dropout-prob",
            "0.01",
            "--stall-at",
            "3000",
            "--stall-ticks",
            "20",
        ],
    );
    let live = report(out.path());
    assert_eq!(live["missed_cycles"].as_u64(), Some(20));
    let offline = analyze(&out.path().join("run.mcap"), &[]);
    assert_same_report(&live, &offline);
    // The stall is in the report, from the scenario the file carries.
    assert_eq!(offline["faults"]["stall"]["ticks"].as_u64(), Some(20));
    // The events are listed, the monitor's own with a real stamp.
    let events = offline["events"]["list"].as_array().expect("events");
    let ready = events
        .iter()
        .find(|e| e["sender"] == "monitor" && e["kind"] == "ready")
        .expect("the monitor's ready event");
    assert!(ready["stamp_ns"].as_u64().unwrap() > 0);

    // A window: the means over its samples only.
    let window = analyze(&out.path().join("run.mcap"), &["--from", "2s", "--to", "4"]);
    assert_ne!(window["metrics"]["iae_x1"], live["metrics"]["iae_x1"]);
    assert_eq!(window["window"]["from_s"].as_f64(), Some(2.0));
    assert!(window["notes"].as_array().is_some_and(|n| !n.is_empty()));
}

#[test]
fn analyze_gives_the_live_report_bit_for_bit_in_real_time() {
    let out = recorded_run("analyze-realtime", &["--duration", "2s"]);
    let live = report(out.path());
    // Precondition: the recorder kept everything (its queue holds 13 s; the run is 2 s).
    assert_eq!(live["dropped"]["recorder_queue"].as_u64(), Some(0));
    let offline = analyze(&out.path().join("run.mcap"), &[]);
    assert_same_report(&live, &offline);
    assert!(
        offline["timing"]["tick_lateness"]["count"]
            .as_u64()
            .unwrap()
            > 0
    );
}
