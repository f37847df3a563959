//! The binary's command line: help, and bad input refused with exit code 2 and a message
//! that names the problem.

use std::path::PathBuf;
use std::process::{Command, Output};

fn plant(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_plant-proc"))
        .args(args)
        .output()
        .unwrap()
}

fn scenario_file(name: &str, text: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("plant-cli-{}-{name}.toml", std::process::id()));
    std::fs::write(&p, text).unwrap();
    p
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn help_lists_the_options() {
    let o = plant(&["--help"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for opt in [
        "--prefix",
        "--scenario",
        "--clock",
        "--rig",
        "--wait",
        "--expect-monitor",
        "--startup-timeout",
        "--rt-fifo",
        "--mlockall",
        "--cpu",
        "--stats-out",
    ] {
        assert!(text.contains(opt), "{opt} missing from:\n{text}");
    }
}

#[test]
fn a_bad_scenario_field_is_named_and_exits_2() {
    let p = scenario_file("bad-r1", "base = { case = 1 }\n[controller]\nr1 = 0.9\n");
    let o = plant(&["--prefix", "cli-test", "--scenario", p.to_str().unwrap()]);
    let _ = std::fs::remove_file(&p);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("controller.r1"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}

#[test]
fn an_unknown_key_is_named_and_exits_2() {
    let p = scenario_file("typo", "base = { case = 1 }\nduraton_s = 5\n");
    let o = plant(&["--prefix", "cli-test", "--scenario", p.to_str().unwrap()]);
    let _ = std::fs::remove_file(&p);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("duraton_s"), "{}", stderr(&o));
}

#[test]
fn a_missing_file_or_bad_prefix_exits_2() {
    let o = plant(&["--prefix", "cli-test", "--scenario", "/nonexistent/s.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/nonexistent/s.toml"), "{}", stderr(&o));
    let p = scenario_file("ok", "base = { case = 1 }\n");
    let o = plant(&["--prefix", "bad prefix", "--scenario", p.to_str().unwrap()]);
    let _ = std::fs::remove_file(&p);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--prefix"), "{}", stderr(&o));
}

#[test]
fn a_real_rig_without_the_supervisor_is_refused_with_exit_2() {
    let p = scenario_file(
        "unguarded",
        "base = { case = 1 }\n[safety]\nenabled = false\n",
    );
    let o = plant(&[
        "--prefix",
        "cli-test",
        "--scenario",
        p.to_str().unwrap(),
        "--rig",
        "udp://127.0.0.1:9",
    ]);
    let _ = std::fs::remove_file(&p);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("safety.enabled = false"),
        "{}",
        stderr(&o)
    );
    let o = plant(&["--prefix", "p", "--scenario", "s.toml", "--rig", "tcp://x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not a rig"), "{}", stderr(&o));
}

#[test]
fn a_missing_controller_is_a_clear_startup_error() {
    let p = scenario_file("alone", "base = { case = 1 }\nduration_s = 0.1\n");
    let stats = p.with_extension("json");
    let prefix = format!("plant-cli-alone-{}", std::process::id());
    let o = plant(&[
        "--prefix",
        &prefix,
        "--scenario",
        p.to_str().unwrap(),
        "--startup-timeout",
        "200ms",
        "--stats-out",
        stats.to_str().unwrap(),
    ]);
    let _ = std::fs::remove_file(&p);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no Ready from the controller"),
        "{}",
        stderr(&o)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let _ = std::fs::remove_file(&stats);
    assert_eq!(v["end"], "error");
    assert_eq!(v["ticks"], 0);
}
