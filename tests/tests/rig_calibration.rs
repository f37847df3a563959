//! `monitor run --rig-calibration FILE`: the rig's calibration (what turns a counting rig's
//! integers into SI units) goes with the run: copied into the output directory as `rig.toml`,
//! attached to `run.mcap` as `rig.toml` with the same bytes, passed to `plant-proc`, and named
//! in `report.json`, `report.md` and the offline analysis. An unreadable file is bad input.

use hil_tests::{OutDir, monitor_cmd, monitor_run, report, run_with_limit, unique_prefix};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

/// A calibration as a serial rig might have one (the serial emulator takes it: the run is
/// `--rig serial-emulator`), with a comment, kept verbatim.
const CALIBRATION: &str = "# bench rig 3, encoder 2048 lines x4\n\
                           [angle]\ncounts_per_rev = 8192\nsign = 1\nzero = -512\n\n\
                           [position]\ncounts_per_m = 41000.0\nsign = -1\nzero = 0\n\n\
                           [actuator]\nunit = \"pwm\"\nper_newton = 800.0\nmin = -24000\nmax = 24000\n";

#[test]
fn a_lockstep_run_records_the_rig_calibration_in_its_directory_and_its_mcap() {
    let prefix = unique_prefix("rig-calibration");
    let out = OutDir::new(&prefix);
    // Outside the output directory, so the copy is the monitor's.
    let source = out.path().with_extension("calibration.toml");
    std::fs::write(&source, CALIBRATION).unwrap();
    let source_s = source.display().to_string();
    let (status, _, stderr) = run_with_limit(
        "rig-calibration",
        monitor_run(
            &prefix,
            out.path(),
            &[
                "--clock",
                "lockstep",
                "--duration",
                "1s",
                "--rig",
                "serial-emulator",
                "--rig-calibration",
                &source_s,
            ],
        ),
        LIMIT,
    );
    let _ = std::fs::remove_file(&source);
    // The plant took `--rig-calibration` (a plant that refused it fails the run).
    assert!(status.success(), "{stderr}");

    let copied = std::fs::read(out.path().join("rig.toml")).unwrap();
    assert_eq!(copied, CALIBRATION.as_bytes());
    let run = out.path().join("run.mcap");
    let attached = record::read_attachment(&run, record::RIG_CALIBRATION_ATTACHMENT)
        .unwrap()
        .expect("run.mcap has a rig.toml attachment");
    assert_eq!(attached, CALIBRATION.as_bytes());
    // Beside the scenario, which is still what the run ran.
    assert!(
        record::read_scenario(&run)
            .unwrap()
            .contains("duration_s = 1")
    );

    let r = report(out.path());
    let c = &r["rig_calibration"];
    assert_eq!(c["file"], "rig.toml", "{c}");
    assert_eq!((CALIBRATION.len(), &c["bytes"]), (211, &211.into()), "{c}");
    // python3 -c 'import zlib; print(hex(zlib.crc32(CALIBRATION)))' (the same 211 bytes).
    let crc = "0xd5a048cc";
    assert_eq!(c["crc32"], crc, "{c}");
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(
        md.contains("- rig calibration recorded: rig.toml ("),
        "{md}"
    );

    // Offline, from the file alone: the same line, the same facts.
    let (status, stdout, stderr) = run_with_limit(
        "rig-calibration-analyze",
        monitor_cmd(&["analyze".to_owned(), run.display().to_string()]),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    assert!(
        stdout.contains(&format!(
            "- rig calibration recorded: rig.toml ({} bytes, CRC-32 {crc})",
            CALIBRATION.len()
        )),
        "{stdout}"
    );
}

#[test]
fn a_run_without_a_calibration_records_none() {
    let prefix = unique_prefix("no-rig-calibration");
    let out = OutDir::new(&prefix);
    let (status, _, stderr) = run_with_limit(
        "no-rig-calibration",
        monitor_run(
            &prefix,
            out.path(),
            &["--clock", "lockstep", "--duration", "200ms"],
        ),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    assert!(!out.path().join("rig.toml").exists());
    let run = out.path().join("run.mcap");
    assert_eq!(
        record::read_attachment(&run, record::RIG_CALIBRATION_ATTACHMENT).unwrap(),
        None
    );
    assert!(report(out.path()).get("rig_calibration").is_none());
}

#[test]
fn an_unreadable_rig_calibration_exits_2_naming_the_option_and_the_path() {
    let prefix = unique_prefix("bad-rig-calibration");
    let dir = OutDir::new(&prefix);
    let out = dir.path().join("never");
    let missing = dir.path().join("missing.toml").display().to_string();
    let a_directory = dir.path().display().to_string();
    for path in [&missing, &a_directory] {
        let (status, stdout, stderr) = run_with_limit(
            "bad-rig-calibration",
            monitor_run(
                &unique_prefix("bad-rig-calibration"),
                &out,
                &[
                    "--clock",
                    "lockstep",
                    "--duration",
                    "1s",
                    "--rig",
                    "serial-emulator",
                    "--rig-calibration",
                    path,
                ],
            ),
            LIMIT,
        );
        assert_eq!(status.code(), Some(2), "{path}: {stderr}");
        assert!(stdout.is_empty(), "{stdout}");
        assert!(
            stderr.contains(&format!("reading the --rig-calibration file {path}")),
            "{stderr}"
        );
        assert!(!out.exists(), "{} was created", out.display());
    }
}
