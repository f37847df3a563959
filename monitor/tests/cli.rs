//! The monitor's command line, run as a user would. (These tests also make
//! `cargo test --workspace` build the `monitor` binary that the end-to-end
//! tests in `tests/` start.)

use std::process::Command;

fn monitor() -> Command {
    Command::new(env!("CARGO_BIN_EXE_monitor"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("monitor-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn paper_json_is_clean_and_has_the_nine_runs() {
    let out = tmp("paper");
    let o = monitor()
        .args(["paper", "--json", "--no-figures", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is only JSON");
    let runs = v.as_array().expect("an array");
    assert_eq!(runs.len(), 9);
    for r in runs {
        for k in [
            "controller",
            "case",
            "iae_x1",
            "iae_x3",
            "eci",
            "aice_100ms",
            "aice_1ms",
            "max_abs_u",
            "peak_cart_error",
            "stable",
        ] {
            assert!(r.get(k).is_some(), "missing {k} in {r}");
        }
    }
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("paper.json")).unwrap()).unwrap();
    assert_eq!(on_disk, v);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn baseline_counts_every_tick() {
    let o = monitor()
        .args(["baseline", "--duration", "300ms", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is only JSON");
    assert_eq!(v["ticks"].as_u64(), Some(300));
    assert_eq!(v["lateness"]["count"].as_u64(), Some(300));
}

#[test]
fn bad_options_exit_2_with_a_message() {
    let o = monitor().args(["run", "--case", "4"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--case"));
    let o = monitor()
        .args(["run", "--noise-angle", "-1", "--out"])
        .arg(tmp("bad"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("faults.noise.std[0] = -1: must be >= 0"),
        "{err}"
    );
}

#[test]
fn missing_children_are_reported_before_anything_is_written() {
    let out = tmp("nobins");
    let run_dir = out.join("run");
    let o = monitor()
        .args(["run", "--duration", "1s", "--bin-dir"])
        .arg(out.join("no-such-dir"))
        .arg("--out")
        .arg(&run_dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("plant-proc not found") && err.contains("cargo build --release --workspace"),
        "{err}"
    );
    assert!(
        !run_dir.exists(),
        "nothing is written when the children cannot be started"
    );
    let _ = std::fs::remove_dir_all(&out);
}
