//! End-to-end tests of the offline tools on runs recorded by the real processes: `monitor
//! analyze` gives the live report bit for bit, in lockstep and in real time; `monitor recover`
//! keeps all but about the last second of a monitor killed with SIGKILL.

use hil_tests::{
    KillOnDrop, OutDir, assert_no_children, monitor_cmd, monitor_run, pid_of, pids_with_arg,
    report, report_as_recorded, run_with_limit, signal, unique_prefix, wait_until_running,
};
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

/// The indexes and every other number of the offline report equal the live one's (read with
/// `report_as_recorded`: without the supervisor's own start-up and shutdown), bit for bit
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
            "--meas-latency",
            "2ms",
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
            "--watchdog",
            "5ms",
            // The trip is this test's: allowed, so the run ends well.
            "--allow-trip",
            "watchdog",
        ],
    );
    let live = report_as_recorded(out.path());
    assert_eq!(live["missed_cycles"].as_u64(), Some(20));
    let offline = analyze(&out.path().join("run.mcap"), &[]);
    assert_same_report(&live, &offline);
    // The stall is in the report, from the scenario the file carries; the 20-tick stall trips
    // the 5 ms watchdog, and the trip comes back from the file's events.
    assert_eq!(offline["faults"]["stall"]["ticks"].as_u64(), Some(20));
    assert_eq!(
        offline["trips"][0]["rule"], "watchdog",
        "{}",
        offline["trips"]
    );
    assert_eq!(offline["events"]["by_kind"]["trip"].as_u64(), Some(1));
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
    let out = recorded_run(
        "analyze-realtime",
        // A loaded machine can hold a real-time controller back for the watchdog's 100 ms: its
        // trip is part of what this test analyses, not a failure of it.
        &["--duration", "2s", "--allow-trip", "watchdog"],
    );
    let live = report_as_recorded(out.path());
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

#[test]
fn recover_keeps_all_but_about_the_last_second_of_a_monitor_killed_with_sigkill() {
    let prefix = unique_prefix("sigkill");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut cmd = monitor_run(&prefix, out.path(), &["--duration", "60s"]);
    let mut monitor = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(out.path());
    // A few flush intervals of data.
    std::thread::sleep(Duration::from_secs(3));
    let plant = pid_of(&prefix, "plant-proc");
    // Freeze the plant's tick count, then kill the recording monitor outright: no finish, no
    // footer, whatever it had not flushed is gone.
    signal(plant, "STOP");
    signal(monitor.id().expect("monitor pid"), "KILL");
    let status = monitor
        .wait_or_kill(Duration::from_secs(30))
        .expect("the monitor died");
    assert!(!status.success());
    // Let the plant stop (it writes its counters), and the controller after it.
    signal(plant, "TERM");
    signal(plant, "CONT");
    for _ in 0..600 {
        if pids_with_arg(&prefix).is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_no_children(&prefix);
    let plant_stats: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("plant.json")).expect("plant.json"),
    )
    .expect("plant.json is JSON");
    let sent = plant_stats["links"]["truth"]["sent"]
        .as_u64()
        .expect("truth samples the plant sent");

    // The killed file is refused, with a pointer to recover.
    let broken = out.path().join("run.mcap");
    let (status, _, stderr) = run_with_limit(
        "analyze-broken",
        monitor_cmd(&["analyze".to_owned(), broken.display().to_string()]),
        LIMIT,
    );
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("monitor recover"), "{stderr}");

    let fixed = out.path().join("fixed.mcap");
    let (status, stdout, stderr) = run_with_limit(
        "recover",
        monitor_cmd(&[
            "recover".to_owned(),
            broken.display().to_string(),
            fixed.display().to_string(),
            "--json".to_owned(),
        ]),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let r: serde_json::Value = serde_json::from_str(&stdout).expect("stdout is only JSON");
    let kept = r["kept"]["messages"]["/truth"]
        .as_u64()
        .expect("truth kept");
    let lost = sent - kept;
    println!(
        "the plant sent {sent} truth samples; recover kept {kept} ({lost} lost, {:.2} s at 1 kHz)",
        lost as f64 / 1000.0
    );
    assert!(kept > 2000, "kept only {kept} of {sent}");
    // A file flushed every second loses about a second: 1000 ticks, plus the records still in
    // the monitor's hand-over batch and its subscribers' queues.
    assert!(
        lost <= 1250,
        "{lost} of {sent} truth samples lost: more than about a second"
    );
    // Everything kept is a gapless prefix of the run: every complete chunk, in order.
    let records = record::read_records(&fixed).expect("the fixed file reads back");
    let truth: Vec<u64> = records
        .iter()
        .filter_map(|r| match r {
            record::Record::Truth(t, _) => Some(t.seq),
            _ => None,
        })
        .collect();
    assert_eq!(truth.len() as u64, kept);
    assert!(truth.iter().enumerate().all(|(i, s)| *s == i as u64));
    // And it analyses, saying what it cannot know.
    let rep = analyze(&fixed, &[]);
    assert_eq!(rep["ticks"].as_u64(), Some(kept));
    assert!(rep["notes"][0].as_str().unwrap().contains("no provenance"));
}

/// `monitor ARGS`; its exit code and stdout.
fn monitor(args: &[String]) -> (Option<i32>, String, String) {
    let (status, stdout, stderr) = run_with_limit("monitor", monitor_cmd(args), LIMIT);
    (status.code(), stdout, stderr)
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| (*s).to_owned()).collect()
}

fn json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout).expect("stdout is only JSON")
}

#[test]
fn replay_compare_export_and_plot_on_lockstep_runs() {
    let common = [
        "--clock",
        "lockstep",
        "--duration",
        "5s",
        "--seed",
        "3",
        "--noise-angle",
        "1e-3",
        "--meas-latency",
        "2ms",
        "--dropout-prob",
        "0.01",
        "--stall-at",
        "1000",
        "--stall-ticks",
        "5",
    ];
    let a = recorded_run("tools-hrntsmc", &common);
    let mut with_chsmc = common.to_vec();
    with_chsmc.extend(["--controller", "chsmc"]);
    let b = recorded_run("tools-chsmc", &with_chsmc);
    check_replay(&a);
    check_compare(&a, &b);
    check_export(&a);
    check_plot(&a);
}

fn check_replay(a: &OutDir) {
    let fa = a.path().join("run.mcap");
    let fa_s = fa.display().to_string();
    let commands = record::read_counts(&fa).unwrap()["/command"];
    // Replay into the recorded controller: every force and telemetry sample, bit for bit.
    let (code, out, err) = monitor(&args(&["replay", &fa_s, "--json"]));
    assert_eq!(code, Some(0), "{err}");
    let r = json(&out);
    assert_eq!(r["same_controller"], true);
    assert_eq!(r["reproduced"], true, "{r}");
    assert_eq!(r["replayed"].as_u64(), Some(commands));
    assert_eq!(r["identical_forces"].as_u64(), Some(commands));
    assert_eq!(r["missing_measurements"].as_u64(), Some(0));
    let (code, out, _) = monitor(&args(&["replay", &fa_s]));
    assert_eq!(code, Some(0));
    assert!(out.contains("REPRODUCED"), "{out}");

    // Into another controller: what it would have commanded on the same data.
    let (code, out, err) = monitor(&args(&["replay", &fa_s, "--controller", "chsmc", "--json"]));
    assert_eq!(code, Some(0), "{err}");
    let r = json(&out);
    assert_eq!(r["same_controller"], false);
    assert_eq!(r["replayed_controller"], "chsmc");
    assert_eq!(r["replayed"].as_u64(), Some(commands));
    assert!(r["identical_forces"].as_u64().unwrap() < commands);
    assert!(r["max_abs_du"].as_f64().unwrap() > 0.0);
    assert_ne!(r["replayed_indexes"]["eci"], r["recorded_indexes"]["eci"]);
    // Other gains from a scenario file.
    let gains = a.path().join("gains.toml");
    std::fs::write(&gains, "base = { case = 2 }\n[controller]\nkappa2 = 0.05\n").unwrap();
    let csv = a.path().join("forces.csv");
    let (code, out, err) = monitor(&args(&[
        "replay",
        &fa_s,
        "--scenario",
        &gains.display().to_string(),
        "--csv",
        &csv.display().to_string(),
        "--json",
    ]));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(json(&out)["same_controller"], false);
    let lines = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(lines.lines().count() as u64, commands + 1);
    assert!(lines.starts_with("seq,t [s],u_recorded [N],u_replayed [N]\n"));
    // A bad controller name is bad input.
    let (code, _, err) = monitor(&args(&["replay", &fa_s, "--controller", "pid"]));
    assert_eq!(code, Some(2), "{err}");
}

fn check_compare(a: &OutDir, b: &OutDir) {
    let fa_s = a.path().join("run.mcap").display().to_string();
    let fb = b.path().join("run.mcap");
    // Compare: the numbers side by side, the differences from the first, what differs.
    let (code, out, err) = monitor(&args(&[
        "compare",
        &fa_s,
        &fb.display().to_string(),
        "--json",
    ]));
    assert_eq!(code, Some(0), "{err}");
    let c = json(&out);
    let row = c["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["metric"] == "IAE x1 [rad]")
        .expect("an IAE x1 row");
    let (va, vb) = (
        row["values"][0].as_f64().unwrap(),
        row["values"][1].as_f64().unwrap(),
    );
    assert_eq!(
        va.to_bits(),
        report(a.path())["metrics"]["iae_x1"]
            .as_f64()
            .unwrap()
            .to_bits()
    );
    assert_eq!(
        vb.to_bits(),
        report(b.path())["metrics"]["iae_x1"]
            .as_f64()
            .unwrap()
            .to_bits()
    );
    assert_eq!(row["delta"][1].as_f64(), Some(vb - va));
    let differs: Vec<&str> = c["scenario_differences"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d[0].as_str().unwrap())
        .collect();
    assert!(differs.contains(&"controller.kind"), "{differs:?}");
    assert!(!differs.contains(&"seed"), "{differs:?}");
    let (code, out, _) = monitor(&args(&["compare", &fa_s, &fb.display().to_string()]));
    assert_eq!(code, Some(0));
    assert!(
        out.contains("| IAE x1 [rad] |") && out.contains("controller.kind"),
        "{out}"
    );
    let (code, _, _) = monitor(&args(&["compare", &fa_s]));
    assert_eq!(code, Some(2), "one file is not a comparison");
}

fn check_export(a: &OutDir) {
    let fa = a.path().join("run.mcap");
    let fa_s = fa.display().to_string();
    let counts = record::read_counts(&fa).unwrap();
    // Export: one CSV per channel, a header naming fields and units, every value exact.
    let dir = a.path().join("csv");
    let (code, _, err) = monitor(&args(&[
        "export",
        &fa_s,
        "--csv",
        &dir.display().to_string(),
    ]));
    assert_eq!(code, Some(0), "{err}");
    let records = record::read_records(&fa).unwrap();
    for (stem, topic) in [
        ("measurement", "/measurement"),
        ("truth", "/truth"),
        ("command", "/command"),
        ("telemetry", "/telemetry"),
        ("events", "/events"),
    ] {
        let text = std::fs::read_to_string(dir.join(format!("{stem}.csv"))).unwrap();
        assert_eq!(text.lines().count() as u64, counts[topic] + 1, "{stem}");
        assert!(text.starts_with("log_time_ns [ns],seq,"), "{stem}");
    }
    let truth = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
    let header: Vec<&str> = truth.lines().next().unwrap().split(',').collect();
    assert_eq!(
        &header[4..8],
        ["x[0] [rad]", "x[1] [rad/s]", "x[2] [m]", "x[3] [m/s]"]
    );
    assert!(header.contains(&"u_applied [N]"));
    let last: Vec<&str> = truth.lines().last().unwrap().split(',').collect();
    let recorded_last = records
        .iter()
        .rev()
        .find_map(|r| match r {
            record::Record::Truth(t, _) => Some(*t),
            _ => None,
        })
        .unwrap();
    for (i, x) in recorded_last.x.iter().enumerate() {
        assert_eq!(last[4 + i].parse::<f64>().unwrap().to_bits(), x.to_bits());
    }
}

fn check_plot(a: &OutDir) {
    let fa_s = a.path().join("run.mcap").display().to_string();
    // Plot: PNG and SVG of each figure.
    let figs = a.path().join("figures");
    let (code, _, err) = monitor(&args(&[
        "plot",
        &fa_s,
        "--out",
        &figs.display().to_string(),
    ]));
    assert_eq!(code, Some(0), "{err}");
    for name in [
        "angle_error",
        "cart_error",
        "force",
        "leso_n1",
        "leso_n2",
        "timing",
    ] {
        let png = std::fs::read(figs.join(format!("{name}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{name}.png");
        let svg = std::fs::read_to_string(figs.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("</svg>"),
            "{name}.svg"
        );
    }
}

#[test]
fn replay_of_a_real_time_run_reproduces_every_force_it_can_feed() {
    let out = recorded_run(
        "replay-realtime",
        // A loaded machine can hold a real-time controller back for the watchdog's 100 ms: its
        // trip is part of what this test analyses, not a failure of it.
        &["--duration", "2s", "--allow-trip", "watchdog"],
    );
    let file = out.path().join("run.mcap");
    let (code, stdout, err) = monitor(&args(&["replay", &file.display().to_string(), "--json"]));
    let r = json(&stdout);
    let missing = r["missing_measurements"].as_u64().unwrap();
    // The controller's state follows from the measurements it answered: with every one of them
    // recorded, the replay reproduces every force; a lost one is counted (and then exit 4).
    if missing == 0 {
        assert_eq!(code, Some(0), "{err}");
        assert_eq!(r["reproduced"], true, "{r}");
    } else {
        assert_eq!(code, Some(4), "{err}");
        assert!(
            report(out.path())["dropped"]["measurement@monitor"]
                .as_u64()
                .unwrap()
                > 0
        );
    }
    assert_eq!(
        r["replayed"].as_u64().unwrap() + missing,
        record::read_counts(&file).unwrap()["/command"]
    );
}

/// The row of `metric` in `compare --json`'s rows.
fn compared_row<'a>(c: &'a serde_json::Value, metric: &str) -> &'a serde_json::Value {
    c["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["metric"] == metric)
        .unwrap_or_else(|| panic!("no row {metric} in {c}"))
}

#[test]
fn replay_and_analyze_agree_on_the_applied_force_of_a_tripped_run() {
    // A controller stall of 300 ticks: the watchdog trips 100 ms into it, the plant applies
    // zero force from then on, and the pendulum falls while the controller commands its limit.
    let out = recorded_run(
        "replay-tripped",
        &[
            "--clock",
            "lockstep",
            "--duration",
            "5s",
            "--stall-at",
            "2000",
            "--stall-ticks",
            "300",
            "--allow-trip",
            "watchdog",
        ],
    );
    let file = out.path().join("run.mcap");
    let file_s = file.display().to_string();
    let analyzed = analyze(&file, &[]);
    let (code, stdout, err) = monitor(&args(&["replay", &file_s, "--json"]));
    assert_eq!(code, Some(0), "{err}");
    let r = json(&stdout);
    assert!(
        r["trip"]
            .as_str()
            .unwrap()
            .starts_with("watchdog at tick 2099"),
        "{r}"
    );
    // Both stop at the trip, and say so.
    assert_eq!(r["cut_at_tick"].as_u64(), Some(2099), "{r}");
    assert_eq!(analyzed["indexes_cut_at_s"].as_f64(), Some(2.099));
    // The applied force, as both measure it: the same numbers, bit for bit.
    let applied = &r["applied_indexes"];
    assert_eq!(applied["samples"].as_u64(), Some(2099), "{applied}");
    assert_eq!(applied["force"], "applied");
    for (replayed, analyzed) in [
        (&applied["eci"], &analyzed["metrics"]["eci"]),
        (&applied["aice_100ms"], &analyzed["metrics"]["aice_100ms"]),
        (&applied["aice_1ms"], &analyzed["metrics"]["aice_1ms"]),
        (&applied["max_abs_u"], &analyzed["max_abs_u"]),
    ] {
        assert_eq!(
            replayed.as_f64().map(f64::to_bits),
            analyzed.as_f64().map(f64::to_bits),
            "replay {replayed}, analyze {analyzed}"
        );
    }
    for k in ["recorded_indexes", "replayed_indexes"] {
        assert_eq!(r[k]["force"], "commanded", "{k}");
    }
    // And as they print it: analyze's ECI is replay's applied one, each labelled.
    let (code, text, err) = monitor(&args(&["replay", &file_s]));
    assert_eq!(code, Some(0), "{err}");
    let eci = format!("{:.4}", analyzed["metrics"]["eci"].as_f64().unwrap());
    assert!(
        text.contains(&format!(
            "| applied (the plant's truth: analyze's figures) | {} ticks | {eci} |",
            applied["samples"]
        )),
        "{text}"
    );
    assert!(text.contains("| commanded, recorded (hrntsmc) |"), "{text}");
    assert!(
        text.contains("SAFETY TRIP: watchdog at tick 2099"),
        "{text}"
    );
    assert!(
        text.contains("the force figures below stop before tick 2099, the trip's"),
        "{text}"
    );
    let (code, report, err) = monitor(&args(&["analyze", &file_s]));
    assert_eq!(code, Some(0), "{err}");
    assert!(report.contains("| ECI applied [N] |"), "{report}");
    assert!(report.contains(&format!("| {eci} |")), "{report}");
    assert!(report.contains("; max |u| applied "), "{report}");
}

#[test]
fn compare_names_the_rig_and_shows_what_a_clock_lacks_as_na() {
    let sim = recorded_run("compare-sim", &["--duration", "1s"]);
    let lockstep = recorded_run(
        "compare-lockstep",
        &["--clock", "lockstep", "--duration", "1s"],
    );
    // Lockstep, so that a loaded machine loses no reading (real time over the wire can trip
    // link_lost beside other tests).
    let emulator = recorded_run(
        "compare-emulator",
        &[
            "--clock",
            "lockstep",
            "--duration",
            "1s",
            "--rig",
            "emulator",
        ],
    );
    let file = |o: &OutDir| o.path().join("run.mcap").display().to_string();

    // Real time against lockstep: the clock differs, lockstep's paced timing is n/a.
    let (code, out, err) = monitor(&args(&["compare", &file(&sim), &file(&lockstep), "--json"]));
    assert_eq!(code, Some(0), "{err}");
    let c = json(&out);
    assert_eq!(
        c["run_differences"],
        serde_json::json!([["clock", ["realtime", "lockstep"]]])
    );
    for metric in [
        "tick_lateness p99.9 [us]",
        "wake p50 [us]",
        "achieved rate [Hz]",
    ] {
        let row = compared_row(&c, metric);
        assert!(row["values"][0].as_f64().is_some(), "{row}");
        assert_eq!(row["values"][1], serde_json::Value::Null, "{row}");
        assert_eq!(row["delta_pct"][1], serde_json::Value::Null, "{row}");
    }
    let ticks = compared_row(&c, "ticks");
    assert_eq!(ticks["kind"], "count");
    assert_eq!(ticks["values"][1].as_f64(), Some(1001.0));
    let (code, md, err) = monitor(&args(&["compare", &file(&sim), &file(&lockstep)]));
    assert_eq!(code, Some(0), "{err}");
    assert!(md.contains("- clock: realtime | lockstep\n"), "{md}");
    assert!(
        md.lines()
            .any(|l| l.starts_with("| tick_lateness p50 [us] |")
                && l.ends_with("| n/a | n/a | n/a |")),
        "{md}"
    );
    assert!(
        md.lines()
            .any(|l| l.starts_with("| ticks |") && l.contains("| 1001 |")),
        "{md}"
    );
    assert!(!md.contains("-100.0 |\n| tick_lateness"), "{md}");

    // The simulation against the emulator: the rig differs and is named, with its wire.
    let (code, out, err) = monitor(&args(&[
        "compare",
        &file(&lockstep),
        &file(&emulator),
        "--json",
    ]));
    assert_eq!(code, Some(0), "{err}");
    let c = json(&out);
    assert_eq!(
        c["run_differences"],
        serde_json::json!([["rig", ["sim", "emulator"]]])
    );
    assert_eq!(c["rigs"][0]["rig"], "sim");
    let over = c["rigs"][1]["over"].as_str().unwrap();
    assert!(
        over.starts_with("udp://127.0.0.1:") && !over.contains('?'),
        "{over}"
    );
    let wire = compared_row(&c, "wire round trip p50 [us]");
    assert_eq!(wire["values"][0], serde_json::Value::Null, "{wire}");
    assert!(wire["values"][1].as_f64().unwrap() > 0.0, "{wire}");
    let (code, md, err) = monitor(&args(&["compare", &file(&lockstep), &file(&emulator)]));
    assert_eq!(code, Some(0), "{err}");
    assert!(md.contains("), rig sim in plant-proc\n"), "{md}");
    assert!(
        md.contains(&format!("), rig emulator over {over}\n")),
        "{md}"
    );
    assert!(md.contains("- rig: sim | emulator\n"), "{md}");
    assert!(md.contains("| wire round trip p99.9 [us] | n/a |"), "{md}");
}

/// The texts of an SVG file written by `plotters` (each `<text …>` element's content).
fn svg_texts(path: &Path) -> Vec<String> {
    let svg = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let (_, rest) = t.split_once('>')?;
            Some(rest.split("</text>").next()?.trim().to_owned())
        })
        .collect()
}

/// `monitor plot FILE --out DIR EXTRA…`: exit code, stdout, stderr.
fn plot_into(file: &Path, dir: &Path, extra: &[&str]) -> (Option<i32>, String, String) {
    let mut a = args(&[
        "plot",
        &file.display().to_string(),
        "--out",
        &dir.display().to_string(),
    ]);
    a.extend(args(extra));
    monitor(&a)
}

#[test]
fn plot_marks_a_trip_and_by_default_ends_a_second_after_it() {
    // A 20-tick controller stall at tick 2000 trips the 5 ms watchdog; the pendulum then
    // falls (`monitor_run` allows it). Whether the run goes on after its trip, and how long, is not this test's: it
    // takes the run's end from the file.
    let prefix = unique_prefix("plot-trip");
    let out = OutDir::new(&prefix);
    let run = monitor_run(
        &prefix,
        out.path(),
        &[
            "--clock",
            "lockstep",
            "--duration",
            "6s",
            "--stall-at",
            "2000",
            "--stall-ticks",
            "20",
            "--watchdog",
            "5ms",
            "--allow-trip",
            "watchdog",
        ],
    );
    let (status, _, stderr) = run_with_limit("plot-trip", run, LIMIT);
    assert!(
        matches!(status.code(), Some(0 | 3)),
        "monitor run: {status}\n{stderr}"
    );
    let file = out.path().join("run.mcap");
    let live = report(out.path());
    let trips = live["trips"].as_array().expect("trips");
    assert_eq!(trips.len(), 1, "{}", live["trips"]);
    assert_eq!(trips[0]["rule"], "watchdog");
    // 1 kHz: the trip's tick in ms is its plant time.
    let trip_s = trips[0]["tick"].as_u64().unwrap() as f64 * 1e-3;
    let end_s = record::read_records(&file)
        .unwrap()
        .iter()
        .filter_map(|r| match r {
            record::Record::Truth(t, _) => Some(t.t_ns),
            _ => None,
        })
        .max()
        .unwrap() as f64
        * 1e-9;
    let secs = |s: f64| {
        let t = format!("{s:.3}");
        t.trim_end_matches('0').trim_end_matches('.').to_owned()
    };

    // By default: up to 1 s after the trip, said on stdout and in every title.
    let figs = out.path().join("figures");
    let (code, stdout, err) = plot_into(&file, &figs, &[]);
    assert_eq!(code, Some(0), "{err}");
    let angle = svg_texts(&figs.join("angle_error.svg"));
    let window = format!(
        "0-{} s of {} s: until 1 s after the trip",
        secs(trip_s + 1.0),
        secs(end_s)
    );
    if trip_s + 1.0 < end_s {
        assert!(
            stdout.contains(&format!(
                "the run tripped (watchdog) at {trip_s:.3} s: plotted 0-{} s",
                secs(trip_s + 1.0)
            )) && stdout.contains("--whole plots the whole run"),
            "{stdout}"
        );
        assert!(
            angle.iter().any(|t| t.starts_with(&window)),
            "no {window:?} in {angle:?}"
        );
        assert!(
            svg_texts(&figs.join("timing.svg")).contains(&window),
            "the timing's title names the window too"
        );
    } else {
        // The run ended within a second of its trip: nothing to cut.
        assert!(!stdout.contains("plotted"), "{stdout}");
    }
    // Every time plot marks the run's one trip, labelled with its rule, and says what the
    // mark is.
    for name in ["angle_error", "cart_error", "force", "leso_n1", "leso_n2"] {
        let texts = svg_texts(&figs.join(format!("{name}.svg")));
        let marks = texts.iter().filter(|t| t.starts_with("trip: ")).count();
        assert_eq!(marks, trips.len(), "{name}: {texts:?}");
        assert!(texts.contains(&"trip: watchdog".to_owned()), "{name}");
        assert!(
            texts.iter().any(|t| t.starts_with("safety trip")),
            "{name}: no legend entry for the trip"
        );
    }
    // Lockstep: the timing figure says why it has no lateness, segments or period.
    let timing = svg_texts(&figs.join("timing.svg")).join(" ");
    assert!(
        timing.contains("lockstep clock: ticks are not paced"),
        "{timing}"
    );
    assert!(!timing.contains("period 1 ms"), "{timing}");

    check_plot_windows(&file, out.path(), &secs(end_s));
}

/// `--whole` draws all of the tripped run at `file`, which spans `end` seconds, and says
/// nothing; an asked window is named and marks only what is in it; both at once are refused.
fn check_plot_windows(file: &Path, out: &Path, end: &str) {
    // --whole: all of it, nothing said; an asked window is named and marks only what is in it.
    let whole = out.join("whole");
    let (code, stdout, err) = plot_into(file, &whole, &["--whole"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(!stdout.contains("plotted"), "{stdout}");
    let texts = svg_texts(&whole.join("angle_error.svg"));
    assert!(!texts.iter().any(|t| t.contains(" s of ")), "{texts:?}");
    assert!(texts.contains(&"trip: watchdog".to_owned()));
    let asked = out.join("asked");
    let (code, _, err) = plot_into(file, &asked, &["--from", "1", "--to", "1.5s"]);
    assert_eq!(code, Some(0), "{err}");
    let texts = svg_texts(&asked.join("force.svg"));
    let named = format!("1-1.5 s of {end} s");
    assert!(texts.contains(&named), "no {named:?} in {texts:?}");
    assert!(!texts.iter().any(|t| t.starts_with("trip: ")), "{texts:?}");
    // --whole with a window is refused as bad input.
    let (code, _, err) = plot_into(file, &asked, &["--whole", "--to", "3"]);
    assert_eq!(code, Some(2), "{err}");
}

#[test]
fn plot_of_a_real_time_run_draws_the_round_trip_segments_against_the_period() {
    let out = recorded_run("plot-realtime", &["--duration", "2s"]);
    let figs = out.path().join("figures");
    let (code, _, err) = plot_into(&out.path().join("run.mcap"), &figs, &[]);
    assert_eq!(code, Some(0), "{err}");
    let texts = svg_texts(&figs.join("timing.svg"));
    let legend = |name: &str| {
        texts
            .iter()
            .any(|t| t.starts_with(&format!("{name} (n = ")))
    };
    for name in [
        "tick_lateness (late_release)",
        "round_trip",
        "round_trip: wake",
        "round_trip: compute",
        "round_trip: delivery",
    ] {
        assert!(legend(name), "no {name} in {texts:?}");
    }
    // The period of the 1 kHz scenario, in the legend and on its line.
    assert_eq!(
        texts.iter().filter(|t| *t == "period 1 ms").count(),
        2,
        "{texts:?}"
    );
    let other = svg_texts(&figs.join("timing_other.svg"));
    for name in ["controller_exec", "force_age", "monitor_lag"] {
        assert!(
            other
                .iter()
                .any(|t| t.starts_with(&format!("{name} (n = "))),
            "no {name} in {other:?}"
        );
    }
}
