//! The binary's command line: help, and bad input refused with exit code 2 and a message
//! that names the problem.

use std::path::PathBuf;
use std::process::{Command, Output};

fn controller(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_controller-proc"))
        .args(args)
        .output()
        .unwrap()
}

fn scenario_file(name: &str, text: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("ctrl-cli-{}-{name}.toml", std::process::id()));
    std::fs::write(&p, text).unwrap();
    p
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn help_lists_the_options() {
    let o = controller(&["--help"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for opt in [
        "--prefix",
        "--scenario",
        "--clock",
        "--wait",
        "--stall-at",
        "--stall-ticks",
        "--rt-fifo",
        "--mlockall",
        "--cpu",
        "--stats-out",
        "--startup-timeout",
    ] {
        assert!(text.contains(opt), "{opt} missing from:\n{text}");
    }
}

#[test]
fn a_bad_scenario_field_is_named_and_exits_2() {
    let p = scenario_file(
        "bad-std",
        "base = { case = 2 }\n[faults.noise]\nstd = [1, 2, 3, -1]\n",
    );
    let o = controller(&["--prefix", "cli-test", "--scenario", p.to_str().unwrap()]);
    let _ = std::fs::remove_file(&p);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("faults.noise.std[3]"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}

#[test]
fn a_missing_plant_is_a_clear_startup_error() {
    let p = scenario_file("alone", "base = { case = 1 }\n");
    let prefix = format!("ctrl-cli-alone-{}", std::process::id());
    let o = controller(&[
        "--prefix",
        &prefix,
        "--scenario",
        p.to_str().unwrap(),
        "--startup-timeout",
        "200ms",
    ]);
    let _ = std::fs::remove_file(&p);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no plant publishes"), "{}", stderr(&o));
}
