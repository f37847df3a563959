//! The gains `monitor tune` finds, checked through the real processes: its
//! tuned scenario files run by `monitor run --clock lockstep` give the very
//! indexes (bit for bit) that the search computed in process.

use hil_tests::{OutDir, bin_dir, monitor_run, run_with_limit, unique_prefix};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(600);

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn tuned_scenarios_give_the_in_process_indexes_in_lockstep() {
    let prefix = unique_prefix("tune");
    let out = OutDir::new(&prefix);
    let tune_dir = out.path().join("tune");
    let rig = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/rig-faults.toml");
    let mut tune = Command::new(bin_dir().join("monitor"));
    tune.args([
        "tune",
        "--case",
        "2",
        "--duration",
        "10s",
        "--budget",
        "24",
        "--seed",
        "2",
        "--quiet",
        "--robust",
    ])
    .arg(&rig)
    .arg("--out")
    .arg(&tune_dir);
    let (status, _, stderr) = run_with_limit("tune", tune, LIMIT);
    assert!(status.success(), "monitor tune failed: {stderr}");
    let result = json(&tune_dir.join("tune.json"));
    let best = &result["best"];
    assert!(best["score"].as_f64().unwrap() < result["start"]["score"].as_f64().unwrap());

    let runs = best["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2, "the case and the rig-faults scenario");
    for (file, run) in [
        ("tuned.toml", &runs[0]),
        ("tuned-rig-faults.toml", &runs[1]),
    ] {
        let run_prefix = unique_prefix("tuned-run");
        let run_dir = out.path().join(file);
        let scenario = tune_dir.join(file);
        let s = scenario.to_string_lossy().to_string();
        let (status, stdout, stderr) = run_with_limit(
            "tuned-run",
            monitor_run(
                &run_prefix,
                &run_dir,
                &["--clock", "lockstep", "--scenario", &s, "--json"],
            ),
            LIMIT,
        );
        assert!(status.success(), "{file}: monitor run failed: {stderr}");
        let rep: serde_json::Value = serde_json::from_str(&stdout).expect("the JSON report");
        let m = &rep["metrics"];
        for k in ["iae_x1", "iae_x3", "eci", "aice_100ms"] {
            let ours = m[k].as_f64().unwrap();
            let tuned = run["indexes"][k].as_f64().unwrap();
            assert_eq!(
                ours.to_bits(),
                tuned.to_bits(),
                "{file}: {k} {ours} in lockstep, {tuned} in process"
            );
        }
        assert_eq!(
            m["aice_1ms"].as_f64().map(f64::to_bits),
            run["aice_1ms"].as_f64().map(f64::to_bits),
            "{file}: aice_1ms"
        );
        assert!(run["max_abs_u"].as_f64().unwrap() <= 30.0);
    }
}
