//! End-to-end over a serial line: `monitor run --rig serial-emulator` (rig-emulator --serial on a
//! pseudo-terminal, the plant's `SerialRig` on its slave) against the simulation, the counts in
//! the recording, and the calibration's bad input.
//!
//! Each test runs the real binaries on its own prefix and kills whatever is left of them when it
//! ends. They assert values and counts, never times.

use hil_tests::{OutDir, monitor_run, read_run, report, run_with_limit, unique_prefix};
use link::PlantTruth;
use rig::calibration::Calibration;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

/// A lockstep run of 5 s of the default scenario (case 2, HRNTSMC) on `rig`; its report.
fn lockstep(tag: &str, rig: &str, extra: &[&str]) -> (OutDir, serde_json::Value) {
    let prefix = unique_prefix(tag);
    let out = OutDir::new(&prefix);
    let mut args = vec!["--clock", "lockstep", "--duration", "5s", "--rig", rig];
    args.extend(extra);
    let (status, _, stderr) =
        run_with_limit("monitor", monitor_run(&prefix, out.path(), &args), LIMIT);
    assert!(status.success(), "{rig}: {status}\n{stderr}");
    let r = report(out.path());
    (out, r)
}

#[test]
fn a_lockstep_run_through_the_serial_line_differs_from_the_simulation_by_the_counts_alone() {
    let (_sim_out, sim) = lockstep("serial-vs-sim", "sim", &[]);
    let (out, serial) = lockstep("serial-vs-serial", "serial-emulator", &[]);
    // The model is the same; what differs is what the counts imply: 4096 counts a turn (half a
    // count is 0.77 mrad), 43 956 counts a metre, 1 mN an actuator step. Measured on this
    // machine's main: IAE x1 +0.04 %, IAE x3 +0.05 %, ECI +0.05 %, AICE(100 ms) -0.06 %; the
    // 1 ms chattering index doubles (the counts' steps reach the force at every tick).
    for key in ["iae_x1", "iae_x3", "eci", "aice_100ms"] {
        let (a, b) = (
            sim["metrics"][key].as_f64().unwrap(),
            serial["metrics"][key].as_f64().unwrap(),
        );
        assert!(
            a.is_finite() && (b - a).abs() <= 0.01 * a.abs(),
            "{key}: sim {a}, serial {b}"
        );
        assert_ne!(
            a.to_bits(),
            b.to_bits(),
            "{key}: the counts changed nothing?"
        );
    }
    // Every tick of the truth carries the rig's counts, and the state recorded is theirs
    // through the run's calibration, bit for bit.
    let cal =
        Calibration::from_toml_str(&std::fs::read_to_string(out.path().join("rig.toml")).unwrap())
            .unwrap();
    let run = read_run(out.path());
    assert!(run.truth.len() >= 5000, "{} ticks", run.truth.len());
    for t in &run.truth {
        assert!(t.flags & PlantTruth::RAW != 0, "tick {}: no counts", t.seq);
        assert_eq!(
            cal.to_state(t.raw_counts).map(f64::to_bits),
            t.x.map(f64::to_bits),
            "tick {}",
            t.seq
        );
    }
    let rig = hil_tests::json_file(&out.path().join("rig.json"));
    // One sample a tick, and one more for each request asked again (a lockstep driver asks
    // again after 50 ms without an answer, which a loaded machine can take).
    let plant = hil_tests::json_file(&out.path().join("plant.json"));
    let again = plant["rig_stats"]["retransmits"].as_u64().unwrap();
    let samples = rig["samples"].as_u64().unwrap();
    let ticks = run.truth.len() as u64;
    assert!(
        (ticks..=ticks + again).contains(&samples),
        "{samples} samples, {ticks} ticks, {again} asked again: {rig}"
    );
    assert_eq!(rig["line"]["flipped"], 0, "{rig}");
}

#[test]
fn a_bad_calibration_is_bad_input_naming_the_field_and_its_line() {
    let prefix = unique_prefix("serial-bad-cal");
    let out = OutDir::new(&prefix);
    let cal = out.path().join("bench.toml");
    let text = Calibration::default()
        .to_toml_string()
        .replace("counts_per_rev = 4096.0", "counts_per_rev = -4096.0");
    std::fs::write(&cal, &text).unwrap();
    let line = text
        .lines()
        .position(|l| l.starts_with("counts_per_rev"))
        .unwrap()
        + 1;
    let run_dir = out.path().join("run");
    let cal_arg = cal.display().to_string();
    for (rig, want) in [
        (
            "serial-emulator",
            format!("angle.counts_per_rev = -4096: must be > 0 (line {line})"),
        ),
        ("sim", "reports SI values".to_owned()),
        ("serial:/dev/null", format!("(line {line})")),
    ] {
        let (status, _, stderr) = run_with_limit(
            "monitor",
            monitor_run(
                &prefix,
                &run_dir,
                &[
                    "--rig",
                    rig,
                    "--rig-calibration",
                    &cal_arg,
                    "--duration",
                    "1s",
                ],
            ),
            LIMIT,
        );
        assert_eq!(status.code(), Some(2), "{rig}: {stderr}");
        assert!(stderr.contains("--rig-calibration"), "{rig}: {stderr}");
        assert!(stderr.contains(&want), "{rig}: wanted '{want}' in {stderr}");
        assert!(!run_dir.join("run.mcap").exists(), "{rig}: it started");
    }
    // A serial rig without its calibration.
    let (status, _, stderr) = run_with_limit(
        "monitor",
        monitor_run(&prefix, &run_dir, &["--rig", "serial:/dev/ttyACM9"]),
        LIMIT,
    );
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--rig-calibration rig.toml"), "{stderr}");
}
