//! `rig-emulator`'s own rules are bad input when they make no sense: exit code 2 and a message
//! naming the option, before it listens.

use std::process::Command;

#[test]
fn rules_without_sense_exit_2_naming_the_option() {
    let scenario =
        std::env::temp_dir().join(format!("rig-emulator-cli-{}.toml", std::process::id()));
    std::fs::write(&scenario, "base = { case = 1 }\n").unwrap();
    for (arg, named) in [
        ("--force-limit-n=nan", "--force-limit-n"),
        ("--force-limit-n=inf", "--force-limit-n"),
        ("--force-limit-n=0", "--force-limit-n"),
        ("--force-limit-n=-5", "--force-limit-n"),
        ("--max-ahead=0s", "--max-ahead"),
        ("--max-ahead=500us", "--max-ahead"),
        ("--idle-timeout=0s", "--idle-timeout"),
    ] {
        check(&scenario, &[arg], named);
    }
    for (args, named) in [
        (&["--serial", "--flip-prob=2"][..], "--flip-prob"),
        (&["--serial", "--drop-prob=-0.1"], "--drop-prob"),
        (&["--serial", "--noise-prob=nan"], "--noise-prob"),
        (&["--serial", "--baud=10"], "--baud"),
        (
            &["--serial", "--pause-every=10ms", "--pause-for=50ms"],
            "--pause-every",
        ),
        (
            &["--serial", "--calibration=/nonexistent/rig.toml"],
            "--calibration",
        ),
        // An option of the serial line without --serial.
        (&["--baud=115200"], "--serial"),
    ] {
        check(&scenario, args, named);
    }
    let _ = std::fs::remove_file(&scenario);
}

#[test]
fn a_bad_calibration_names_its_field_and_line() {
    let dir = std::env::temp_dir().join(format!("rig-emulator-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, "base = { case = 1 }\n").unwrap();
    let cal = dir.join("rig.toml");
    let text = rig::calibration::Calibration::default()
        .to_toml_string()
        .replace("sign = 1", "sign = 0");
    std::fs::write(&cal, &text).unwrap();
    let arg = format!("--calibration={}", cal.display());
    check(
        &scenario,
        &["--serial", &arg],
        "angle.sign = 0: must be 1 or -1 (line",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rig-emulator --scenario SCENARIO ARGS` exits 2, naming `named`, and serves nothing.
fn check(scenario: &std::path::Path, args: &[&str], named: &str) {
    {
        let arg = args.join(" ");
        let out = Command::new(env!("CARGO_BIN_EXE_rig-emulator"))
            .arg("--scenario")
            .arg(scenario)
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{arg}: {err}");
        assert!(err.contains(named), "{arg}: {err}");
        assert!(out.stdout.is_empty(), "{arg}: it must not listen");
    }
}
