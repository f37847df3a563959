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
        let out = Command::new(env!("CARGO_BIN_EXE_rig-emulator"))
            .arg("--scenario")
            .arg(&scenario)
            .arg(arg)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{arg}: {err}");
        assert!(err.contains(named), "{arg}: {err}");
        assert!(out.stdout.is_empty(), "{arg}: it must not listen");
    }
    let _ = std::fs::remove_file(&scenario);
}
