//! `monitor tune` and `monitor linearize`, run as a user would.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn monitor() -> Command {
    Command::new(env!("CARGO_BIN_EXE_monitor"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("monitor-design-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json_file(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// A short search: 10 s runs, 36 evaluations.
fn tune(out: &Path, seed: &str) -> serde_json::Value {
    let o = monitor()
        .args([
            "tune",
            "--case",
            "2",
            "--duration",
            "10s",
            "--budget",
            "36",
            "--seed",
            seed,
            "--json",
            "--out",
        ])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("stdout is only tune.json")
}

#[test]
fn a_small_search_improves_on_its_start_within_the_force_limit_and_repeats_exactly() {
    let (a, b) = (tmp("tune-a"), tmp("tune-b"));
    let v = tune(&a, "5");
    assert_eq!(v, json_file(&a.join("tune.json")));
    assert_eq!(v["evaluations"].as_u64(), Some(36));
    let start = v["start"]["score"].as_f64().unwrap();
    let best = v["best"]["score"].as_f64().unwrap();
    assert!(
        best < start,
        "the search must improve on the paper's gains: {best} vs {start}"
    );
    assert_eq!(v["best"]["feasible"].as_bool(), Some(true));
    for c in ["start", "best"] {
        for r in v[c]["runs"].as_array().unwrap() {
            assert!(r["max_abs_u"].as_f64().unwrap() <= 30.0, "{c}: {r}");
            assert_eq!(r["guard_activations"].as_u64(), Some(0), "{c}: {r}");
        }
    }
    // The history is one entry per generation and the best so far never rises.
    let hist = v["history"].as_array().unwrap();
    assert!(!hist.is_empty());
    let bests: Vec<f64> = hist
        .iter()
        .map(|g| g["best_so_far"].as_f64().unwrap())
        .collect();
    assert!(bests.windows(2).all(|w| w[1] <= w[0]), "{bests:?}");
    assert_eq!(bests.last().copied(), Some(best));
    // The same seed gives the same tune.json, byte for byte; wall time lives elsewhere.
    tune(&b, "5");
    assert_eq!(
        std::fs::read(a.join("tune.json")).unwrap(),
        std::fs::read(b.join("tune.json")).unwrap()
    );
    let timing = json_file(&a.join("tune-timing.json"));
    assert!(timing["wall_s"].as_f64().is_some());
    // The tuned scenario loads, and the convergence plot is a PNG.
    let toml = std::fs::read_to_string(a.join("tuned.toml")).unwrap();
    let s = common::scenario::Scenario::from_toml_str(&toml).unwrap();
    assert!((s.duration_s - 10.0).abs() < 1e-12);
    assert!(
        std::fs::read(a.join("convergence.png"))
            .unwrap()
            .starts_with(b"\x89PNG")
    );
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn sigterm_keeps_the_best_so_far() {
    let out = tmp("tune-stop");
    let err = out.join("stderr");
    let mut child = monitor()
        .args(["tune", "--duration", "10s", "--budget", "100000", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .unwrap();
    // Wait for the first generation's progress line.
    let mut started = false;
    for _ in 0..1200 {
        if std::fs::read_to_string(&err).is_ok_and(|s| s.contains("generation 1,")) {
            started = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = Command::new("kill")
        .arg("-TERM")
        .arg(child.id().to_string())
        .status();
    let status = child.wait().unwrap();
    assert!(started, "no generation finished");
    assert_eq!(status.code(), Some(130));
    let v = json_file(&out.join("tune.json"));
    assert_eq!(v["stopped"].as_str(), Some("interrupted"));
    assert!(v["best"]["score"].as_f64().unwrap() <= v["start"]["score"].as_f64().unwrap());
    assert!(out.join("tuned.toml").exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_tune_input_exits_2_naming_the_field() {
    let out = tmp("tune-bad");
    let obj = out.join("objective.toml");
    std::fs::write(&obj, "[bounds]\nr2 = [0.5, 1.5]\n").unwrap();
    let o = monitor()
        .args(["tune", "--budget", "1", "--objective"])
        .arg(&obj)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("bounds.r2 = [0.5, 1.5]: must lie within (0, 1)"),
        "{e}"
    );
    std::fs::write(&obj, "[weights]\neci = -1\n").unwrap();
    let o = monitor()
        .args(["tune", "--budget", "1", "--objective"])
        .arg(&obj)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("weights.eci = -1"));
    let o = monitor().args(["tune", "--sigma", "2"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn linearize_json_is_clean_and_names_the_undamped_pair() {
    let out = tmp("linearize");
    let o = monitor()
        .args(["linearize", "--case", "1", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is only JSON");
    assert_eq!(v, json_file(&out.join("linearize.json")));
    let plant = v["plant"]["modes"].as_array().unwrap();
    assert!((plant[3]["re"].as_f64().unwrap() - 5.1228).abs() < 1e-3);
    // The equivalent-control loop's undamped pair, at about 2.5 rad/s.
    let pair: Vec<f64> = v["equivalent"]["modes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["class"] == "undamped")
        .map(|m| m["omega_d"].as_f64().unwrap())
        .collect();
    assert_eq!(pair.len(), 2, "{v}");
    assert!((pair[0] - 2.517).abs() < 1e-2, "{pair:?}");
    // The same pair is what only the non-Lipschitz terms damp in the whole law.
    assert_eq!(v["modes_to_damp"].as_array().unwrap().len(), 2);
    assert!(
        std::fs::read(out.join("pole_zero.png"))
            .unwrap()
            .starts_with(b"\x89PNG")
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn linearize_refuses_a_controller_model_error_by_name() {
    let out = tmp("linearize-model-error");
    let scenario = out.join("off.toml");
    std::fs::write(
        &scenario,
        "base = { case = 2 }\n[model_error]\nl_pct = 15\n",
    )
    .unwrap();
    let o = monitor()
        .args(["linearize", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("model_error.l_pct = 15"), "{err}");
    assert!(!out.join("linearize.json").exists());
}
