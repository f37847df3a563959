//! Bad input to `monitor run`: every option and scenario file is checked by the monitor
//! itself, before anything is started or written: exit code 2, an error naming the option or
//! the field (with its line, for a file), no output directory. An output directory that holds
//! another run is refused unless `--force`, which removes the old run's files first. Random
//! scenario files give an error or a valid run, never a panic.

use hil_tests::{OutDir, bin_dir, monitor_cmd, monitor_run, report, run_with_limit, unique_prefix};
use proptest::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

/// `monitor run ARGS` into `out` (a directory that does not exist yet); its exit code and
/// stderr, after checking that nothing was written.
fn refused(test: &str, out: &Path, args: &[&str]) -> String {
    let cmd = if args.contains(&"--prefix") {
        let mut c = monitor_cmd(&["run", "--no-progress", "--out"]);
        c.arg(out).args(args);
        c
    } else {
        monitor_run(&unique_prefix(test), out, args)
    };
    let (status, stdout, stderr) = run_with_limit(test, cmd, LIMIT);
    assert_eq!(status.code(), Some(2), "{args:?}: {stderr}");
    assert!(stdout.is_empty(), "{args:?}: {stdout}");
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    assert!(!out.exists(), "{args:?}: {} was created", out.display());
    stderr
}

#[test]
fn bad_options_exit_2_naming_the_option_before_anything_is_written() {
    let dir = OutDir::new(&unique_prefix("bad-options"));
    let out = dir.path().join("never");
    let scenario_dir = dir.path().display().to_string();
    let cases: &[(&[&str], &str)] = &[
        (&["--rt-fifo", "0"], "--rt-fifo"),
        (&["--rt-fifo", "100"], "--rt-fifo"),
        (&["--rt-fifo", "1"], "--rt-fifo"),
        (&["--no-rt", "--rt-fifo", "50"], "--no-rt"),
        (&["--no-rt", "--mlockall"], "--no-rt"),
        (&["--watchdog", "100"], "--watchdog"),
        (
            &["--watchdog", "1ms", "--watchdog-cycles", "3"],
            "--watchdog",
        ),
        (&["--stall-at", "5", "--stall-ticks", "0"], "--stall-ticks"),
        (&["--stall-ticks", "3"], "--stall-at"),
        (&["--case", "4"], "--case"),
        (
            &["--controller", "pid"],
            "'pid' is not one of chsmc, hntsmc, hrntsmc",
        ),
        (&["--clock", "wall"], "--clock"),
        (&["--duration", "soon"], "--duration"),
        (&["--dropout-burst", "4.5"], "--dropout-burst"),
        (
            &["--prefix", "a b"],
            "--prefix: invalid service prefix 'a b'",
        ),
        (&["--prefix", ""], "--prefix: invalid service prefix ''"),
        (
            &["--encoder-cpr", "4096.5"],
            "faults.quantization.encoder_counts_per_rev = 4096.5: must be a whole number of counts",
        ),
        (
            &["--noise-angle", "-1"],
            "faults.noise.std[0] = -1: must be >= 0",
        ),
        (&["--dropout-prob", "2"], "faults.dropout.probability = 2"),
        (
            &["--meas-latency", "100s", "--duration", "3s"],
            "faults.measurement_latency.fixed_us = 100000000: plus jitter_us must be below the run length",
        ),
        (
            &["--cmd-latency", "5s", "--duration", "5s"],
            "faults.command_latency.fixed_us = 5000000",
        ),
        (&["--track-limit", "-1"], "safety.track_m"),
        (
            &["--watchdog-cycles", "0"],
            "safety.watchdog = 0: must be at least one tick",
        ),
        (
            &["--watchdog", "500us"],
            "safety.watchdog = 0.5: must be at least one tick",
        ),
        (&["--rig", "tcp://x"], "--rig"),
        (
            &["--scenario", "/nonexistent/s.toml"],
            "reading the scenario file /nonexistent/s.toml",
        ),
        (&["--scenario", &scenario_dir], "reading the scenario file"),
        (
            &[
                "--rig",
                "serial-emulator",
                "--rig-calibration",
                "/nonexistent/rig.toml",
            ],
            "reading the --rig-calibration file /nonexistent/rig.toml",
        ),
        (
            &[
                "--rig",
                "serial-emulator",
                "--rig-calibration",
                &scenario_dir,
            ],
            "reading the --rig-calibration file",
        ),
        // The rig of a remote run is the rig box's.
        (
            &["--remote", "tcp/127.0.0.1:7447", "--rig", "emulator"],
            "--remote with --rig",
        ),
        (
            &[
                "--remote",
                "tcp/127.0.0.1:7447",
                "--rig-calibration",
                "rig.toml",
            ],
            "--remote with --rig",
        ),
    ];
    for (args, named) in cases {
        let stderr = refused("bad-options", &out, args);
        assert!(
            stderr.contains(named),
            "{args:?} should name {named:?}: {stderr}"
        );
    }
}

#[test]
fn the_controller_on_the_workstation_needs_a_rig_box_and_real_time() {
    let dir = OutDir::new(&unique_prefix("bad-controller-on"));
    let out = dir.path().join("never");
    let cases: [(&[&str], &str); 3] = [
        (
            &["--controller-on", "workstation"],
            "--controller-on workstation without --remote",
        ),
        (
            &[
                "--remote",
                "tcp/127.0.0.1:7447",
                "--controller-on",
                "workstation",
                "--clock",
                "lockstep",
            ],
            "--controller-on workstation with --clock lockstep",
        ),
        (&["--controller-on", "moon"], "--controller-on"),
    ];
    for (args, named) in cases {
        let stderr = refused("bad-controller-on", &out, args);
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
        assert!(
            stderr.contains(named),
            "{args:?} should name {named:?}: {stderr}"
        );
    }
}

#[test]
fn values_the_children_or_the_running_loop_would_refuse_exit_2_before_anything_is_written() {
    // Each of these was accepted, written into scenario.toml or handed to a child, and failed
    // with exit 1 once the run had started, leaving files behind.
    let dir = OutDir::new(&unique_prefix("late-refusals"));
    let out = dir.path().join("never");
    let cases: &[(&[&str], &str)] = &[
        // 2^63 has no TOML integer: the children could not read the scenario back.
        (
            &["--stall-at", "9223372036854775808"],
            "'9223372036854775808' for '--stall-at",
        ),
        (
            &["--stall-at", "1", "--stall-ticks", "9223372036854775808"],
            "'9223372036854775808' for '--stall-ticks",
        ),
        (
            &["--seed", "9223372036854775808"],
            "'9223372036854775808' for '--seed",
        ),
        (
            &["--stall-at", "5000", "--duration", "1s"],
            "faults.stall.at_seq = 5000: must be a tick of the run",
        ),
        (
            &["--startup-timeout", "0s"],
            "--startup-timeout 0s: must be at least 1s",
        ),
        (
            &["--startup-timeout", "1ms"],
            "--startup-timeout 1ms: must be at least 1s",
        ),
        (
            &["--status-every", "0s"],
            "--status-every 0s: must be at least 100ms",
        ),
        (
            &["--rig", "udp://127.0.0.1:0"],
            "udp://127.0.0.1:0: port 0 is no rig's port",
        ),
        (
            &["--rig", "udp://0.0.0.0:5000"],
            "0.0.0.0 means every interface",
        ),
        (
            &["--plant-cpu", "4096"],
            "--plant-cpu 4096: not a CPU this run may use",
        ),
        (
            &["--controller-cpu", "4096"],
            "--controller-cpu 4096: not a CPU this run may use",
        ),
        // Limits that would switch their rule off.
        (
            &["--force-limit", "1e308"],
            "safety.force_limit_n = 1e308: must be <= readings.u_max",
        ),
        (
            &["--force-limit", "30.5"],
            "safety.force_limit_n = 30.5: must be <= readings.u_max",
        ),
        (
            &["--track-limit", "1e308"],
            "safety.track_m[0] = -1e308: must be within +-6 m",
        ),
        (
            &["--track-limit", "6.5"],
            "safety.track_m[0] = -6.5: must be within +-6 m",
        ),
    ];
    for (args, named) in cases {
        let stderr = refused("late-refusals", &out, args);
        assert!(
            stderr.contains(named),
            "{args:?} should name {named:?}: {stderr}"
        );
    }
}

#[test]
fn a_scenario_file_meets_the_same_safety_bounds_as_the_flags() {
    let dir = OutDir::new(&unique_prefix("file-bounds"));
    let out = dir.path().join("never");
    for (table, flag, rule) in [
        (
            "force_limit_n = 1e308",
            ["--force-limit", "1e308"],
            "must be <= readings.u_max, the controller's saturation",
        ),
        (
            "track_m = [-1e308, 1e308]",
            ["--track-limit", "1e308"],
            "must be within +-6 m, the simulated track",
        ),
    ] {
        let file = dir.path().join("bounds.toml");
        std::fs::write(&file, format!("base = {{ case = 2 }}\n[safety]\n{table}\n")).unwrap();
        let f = file.display().to_string();
        let from_file = refused("file-bounds", &out, &["--scenario", &f]);
        let from_flag = refused("file-bounds", &out, &flag);
        assert!(
            from_file.contains(rule) && from_file.contains("(line 3)"),
            "{from_file}"
        );
        assert!(from_flag.contains(rule), "{from_flag}");
    }
}

#[test]
fn a_safety_rule_its_setting_switches_off_is_said_loudly_in_the_report_and_on_the_terminal() {
    let prefix = unique_prefix("rule-off");
    let out = OutDir::new(&prefix);
    // 4294967295 ticks at 1 kHz: a watchdog of 49.7 days, which never trips in a 0.5 s run.
    let (status, stdout, stderr) = run_with_limit(
        "rule-off",
        monitor_run(
            &prefix,
            out.path(),
            &[
                "--clock",
                "lockstep",
                "--duration",
                "0.5s",
                "--watchdog-cycles",
                "4294967295",
            ],
        ),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let said = "SAFETY RULE OFF for the whole run: watchdog: ";
    assert!(
        stderr.contains(&format!("monitor: warning: {said}")),
        "warned at the start: {stderr}"
    );
    assert!(stdout.contains(said), "in the printed summary: {stdout}");
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(md.contains(said), "{md}");
    let off = report(out.path())["safety_off"].clone();
    assert!(
        off[0]
            .as_str()
            .is_some_and(|t| t.starts_with("watchdog: ") && t.contains("can never trip")),
        "{off}"
    );
    // The default watchdog is on: nothing is said.
    let prefix = unique_prefix("rule-on");
    let on = OutDir::new(&prefix);
    let (status, stdout, stderr) = run_with_limit(
        "rule-on",
        monitor_run(
            &prefix,
            on.path(),
            &["--clock", "lockstep", "--duration", "0.5s"],
        ),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    assert!(!stdout.contains("SAFETY RULE OFF") && !stderr.contains("SAFETY RULE OFF"));
    assert!(report(on.path()).get("safety_off").is_none());
}

#[test]
fn a_900000_character_key_gives_an_error_of_a_few_hundred_bytes() {
    let dir = OutDir::new(&unique_prefix("huge-key"));
    let out = dir.path().join("never");
    let file = dir.path().join("key.toml");
    std::fs::write(
        &file,
        format!("base = {{ case = 2 }}\n{} = 1\n", "k".repeat(900_000)),
    )
    .unwrap();
    let f = file.display().to_string();
    let stderr = refused("huge-key", &out, &["--scenario", &f]);
    assert!(stderr.contains("(line 2): unknown field `kkk"), "{stderr}");
    assert!(
        !stderr.contains(&"k".repeat(61)),
        "quotes at most 60 characters of it: {stderr}"
    );
    assert!(stderr.len() < 600, "{} bytes", stderr.len());
}

/// Whether `text` holds a character a terminal acts on or hides text with: a control
/// character other than the line ends of the output's own lines, or a bidirectional override.
fn raw_controls(text: &str) -> Vec<char> {
    text.chars()
        .filter(|c| (c.is_control() && *c != '\n') || ('\u{202a}'..='\u{202e}').contains(c))
        .collect()
}

#[test]
fn control_characters_of_a_scenario_name_are_escaped_in_every_report_and_message() {
    let prefix = unique_prefix("escaped");
    let out = OutDir::new(&prefix);
    let file = out.path().join("evil.toml");
    // ESC [2J clears a terminal; NUL, a newline and a right-to-left override.
    std::fs::write(
        &file,
        "base = { case = 2 }\nname = \"evil\\u001b[2J\\u0000\\nline\\u202e\"\n",
    )
    .unwrap();
    let f = file.display().to_string();
    let run_dir = out.path().join("run");
    let (status, stdout, stderr) = run_with_limit(
        "escaped",
        monitor_run(
            &prefix,
            &run_dir,
            &[
                "--scenario",
                &f,
                "--clock",
                "lockstep",
                "--duration",
                "0.3s",
            ],
        ),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let escaped = "evil\\u{1b}[2J\\0\\nline\\u{202e}";
    let md = std::fs::read_to_string(run_dir.join("report.md")).unwrap();
    for (what, text) in [("report.md", &md), ("stdout", &stdout), ("stderr", &stderr)] {
        assert_eq!(raw_controls(text), Vec::<char>::new(), "{what}: {text:?}");
    }
    assert!(
        md.starts_with(&format!("# Run report: {escaped} (")),
        "{md}"
    );
    assert!(stdout.contains(escaped), "{stdout}");
    // report.json holds the name itself, JSON-escaped.
    assert_eq!(
        report(&run_dir)["scenario"],
        "evil\u{1b}[2J\0\nline\u{202e}"
    );
    // The offline commands print it escaped too: the report again, the comparison, the plots'
    // titles.
    let mcap = run_dir.join("run.mcap").display().to_string();
    for (what, args) in [
        ("analyze", vec!["analyze", mcap.as_str()]),
        ("compare", vec!["compare", mcap.as_str(), mcap.as_str()]),
    ] {
        let (status, stdout, stderr) = run_with_limit(what, monitor_cmd(&args), LIMIT);
        assert!(status.success(), "{what}: {stderr}");
        assert_eq!(
            raw_controls(&stdout),
            Vec::<char>::new(),
            "{what}: {stdout:?}"
        );
        assert!(stdout.contains(escaped), "{what}: {stdout}");
    }
    let plots = out.path().join("plots");
    let plots_arg = plots.display().to_string();
    let (status, _, stderr) = run_with_limit(
        "plot",
        monitor_cmd(&["plot", mcap.as_str(), "--out", plots_arg.as_str()]),
        LIMIT,
    );
    assert!(status.success(), "plot: {stderr}");
    let mut titles = 0;
    for e in std::fs::read_dir(&plots).unwrap().flatten() {
        if e.path().extension().is_some_and(|x| x == "svg") {
            let svg = std::fs::read_to_string(e.path()).unwrap();
            assert_eq!(
                raw_controls(&svg),
                Vec::<char>::new(),
                "{}",
                e.path().display()
            );
            titles += usize::from(svg.contains("evil\\u{1b}[2J"));
        }
    }
    assert!(titles > 0, "the titles name the scenario");
    // An error quoting a key of a file escapes it as well.
    let bad = out.path().join("bad-key.toml");
    std::fs::write(&bad, "base = { case = 2 }\n\"\\u001b[2J\" = 1\n").unwrap();
    let b = bad.display().to_string();
    let stderr = refused(
        "escaped-key",
        &out.path().join("never"),
        &["--scenario", &b],
    );
    assert_eq!(raw_controls(&stderr), Vec::<char>::new(), "{stderr:?}");
    assert!(stderr.contains("field \\u{1b}[2J (line 2)"), "{stderr}");
}

#[test]
fn bad_scenario_files_exit_2_naming_the_field_and_its_line() {
    let dir = OutDir::new(&unique_prefix("bad-files"));
    let out = dir.path().join("never");
    let huge = format!("name = \"{}\"\n", "x".repeat(5 << 20));
    let cases: &[(&str, &str)] = &[
        (
            "base = { case = 2 }\n\n[controller]\nk1 = \"x\"\n",
            "field controller.k1 (line 4): invalid type: string \"x\", expected f64",
        ),
        (
            "base = { case = 2 }\nduraton_s = 5\n",
            "field duraton_s (line 2): unknown field `duraton_s`",
        ),
        (
            "base = { case = 2 }\n[controller]\nr1 = 0.9\n",
            "field controller.r1 = 0.9: must be > 1 (line 3)",
        ),
        (
            "duration_s = 5\n",
            "field name: missing field `name` (a file without `base",
        ),
        (
            "base = { case = 2 }\n[faults.quantization]\nencoder_counts_per_rev = 4096.5\n",
            "must be a whole number of counts (line 3)",
        ),
        (
            "base = { case = 2 }\nduration_s = 3\n[faults.measurement_latency]\nfixed_us = 1e8\n",
            "below the run length",
        ),
        ("base = { case = 2 }\nname = \"[[[\n", "line 2, column "),
        (&huge, "bytes long; a scenario file has at most 1048576"),
    ];
    for (i, (text, named)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let f = file.display().to_string();
        let stderr = refused("bad-files", &out, &["--scenario", &f]);
        assert!(stderr.contains(named), "{named:?}: {stderr}");
        assert!(
            stderr.contains(&format!("scenario file {f}, ")),
            "names the file once: {stderr}"
        );
        assert!(
            !stderr.contains("scenario file: "),
            "no doubled prefix: {stderr}"
        );
        assert!(
            stderr.len() < 1000,
            "a short message: {} bytes",
            stderr.len()
        );
    }
}

#[test]
fn monitor_run_help_lists_the_exit_codes() {
    let (status, stdout, _) = run_with_limit("help", monitor_cmd(&["run", "--help"]), LIMIT);
    assert!(status.success());
    let codes = stdout
        .split("Exit codes: ")
        .nth(1)
        .unwrap_or_else(|| panic!("no exit codes in:\n{stdout}"));
    for code in [
        "0 success",
        "1 a failed run",
        "2 bad input",
        "3 a limit broken",
        "130 stopped",
    ] {
        assert!(codes.contains(code), "{code}: {codes}");
    }
}

#[test]
fn options_the_help_spells_are_accepted_as_spelled() {
    let prefix = unique_prefix("spelled");
    let out = OutDir::new(&prefix);
    // The help writes HRNTSMC; --stall-at alone stalls one tick, as in the controller.
    let (status, _, stderr) = run_with_limit(
        "spelled",
        monitor_run(
            &prefix,
            out.path(),
            &[
                "--controller",
                "HRNTSMC",
                "--clock",
                "lockstep",
                "--duration",
                "1s",
                "--stall-at",
                "500",
                "--watchdog-cycles",
                "5",
            ],
        ),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let rep = report(out.path());
    assert_eq!(rep["controller"], "hrntsmc");
    assert_eq!(rep["missed_cycles"], 1, "one stalled tick");
}

#[test]
fn an_output_directory_of_another_run_is_refused_unless_force_removes_its_files() {
    let prefix = unique_prefix("reuse");
    let out = OutDir::new(&prefix);
    // Another run's files (one the temporary file of a split file, which a monitor killed
    // while opening it leaves), and one of the user's.
    for f in [
        "report.md",
        "report.json",
        "plant.json",
        "rig.json",
        "rig.log",
        "run-004.mcap.tmp",
    ] {
        std::fs::write(out.path().join(f), "another run").unwrap();
    }
    std::fs::write(out.path().join("notes.txt"), "mine").unwrap();
    let args = ["--clock", "lockstep", "--duration", "1s"];
    let (status, stdout, stderr) =
        run_with_limit("reuse", monitor_run(&prefix, out.path(), &args), LIMIT);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stdout.is_empty());
    assert!(
        stderr.contains(
            "holds another run's files (report.json, report.md, plant.json, rig.json, rig.log, \
             run-004.mcap.tmp)"
        ) && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(out.path().join("report.md")).unwrap(),
        "another run",
        "a refused run touches nothing"
    );

    let forced: Vec<&str> = args.iter().copied().chain(["--force"]).collect();
    let (status, _, stderr) = run_with_limit(
        "reuse-force",
        monitor_run(&prefix, out.path(), &forced),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    // The old run's files are gone (this run writes no rig.json), the new ones are this run's.
    assert!(!out.path().join("rig.json").exists());
    assert!(!out.path().join("rig.log").exists());
    assert!(!out.path().join("run-004.mcap.tmp").exists());
    assert!(
        std::fs::read_to_string(out.path().join("report.md"))
            .unwrap()
            .contains("lockstep clock, 1 s")
    );
    assert_eq!(report(out.path())["ticks"], 1001);
    assert_eq!(
        std::fs::read_to_string(out.path().join("notes.txt")).unwrap(),
        "mine"
    );
}

/// A random TOML value: numbers of every kind (huge, negative, not finite), strings,
/// booleans, arrays and small tables.
fn value() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        prop_oneof![
            Just("nan"),
            Just("inf"),
            Just("-inf"),
            Just("0"),
            Just("1"),
            Just("1e300")
        ]
        .prop_map(str::to_owned),
        "[a-zA-Z0-9 ]{0,12}".prop_map(|s| format!("{s:?}")),
        any::<bool>().prop_map(|b| b.to_string()),
    ];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..5).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec(("[a-z_]{1,8}", inner), 0..3).prop_map(|kv| {
                let kv: Vec<String> = kv.into_iter().map(|(k, v)| format!("{k} = {v}")).collect();
                format!("{{ {} }}", kv.join(", "))
            }),
        ]
    })
}

/// A key a scenario has, somewhere, or a made-up one.
fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "name",
            "case",
            "duration_s",
            "rate_hz",
            "seed",
            "initial_state",
            "fall_angle_deg",
            "k1",
            "r1",
            "r2",
            "kappa2",
            "kind",
            "std",
            "fixed_us",
            "jitter_us",
            "jitter",
            "encoder_counts_per_rev",
            "cart_resolution_m",
            "probability",
            "burst",
            "at_seq",
            "ticks",
            "force_limit_n",
            "track_m",
            "watchdog",
            "watchdog_cycles",
            "enabled",
            "velocity",
            "leso_init",
            "m_t",
            "m_p",
            "l",
            "g",
            "amplitude",
        ])
        .prop_map(str::to_owned),
        "[a-z_]{1,10}",
    ]
}

/// A random scenario file: maybe a base, top-level keys, and tables of the scenario's
/// sections with random keys and values; sometimes a garbage line.
fn scenario_file() -> impl Strategy<Value = String> {
    let section = prop::sample::select(vec![
        "controller",
        "readings",
        "plant",
        "disturbance",
        "safety",
        "faults.noise",
        "faults.quantization",
        "faults.measurement_latency",
        "faults.command_latency",
        "faults.dropout",
        "faults.stall",
        "bogus",
    ]);
    (
        proptest::option::of((
            0u8..5,
            prop::sample::select(vec!["chsmc", "hntsmc", "hrntsmc", "pid"]),
        )),
        prop::collection::vec((key(), value()), 0..4),
        prop::collection::vec(
            (section, prop::collection::vec((key(), value()), 0..4)),
            0..4,
        ),
        proptest::option::of("[ -~]{0,30}"),
    )
        .prop_map(|(base, top, tables, garbage)| {
            let mut t = String::new();
            if let Some((case, controller)) = base {
                let _ = writeln!(
                    t,
                    "base = {{ case = {case}, controller = \"{controller}\" }}"
                );
            }
            for (k, v) in top {
                let _ = writeln!(t, "{k} = {v}");
            }
            for (section, kv) in tables {
                let _ = writeln!(t, "[{section}]");
                for (k, v) in kv {
                    let _ = writeln!(t, "{k} = {v}");
                }
            }
            if let Some(g) = garbage {
                t.push_str(&g);
                t.push('\n');
            }
            t
        })
}

/// A random file close to a valid one: a real base, then a few overrides of real fields with
/// values in or just out of their ranges.
fn plausible_file() -> impl Strategy<Value = String> {
    (
        1u8..=3,
        prop::sample::select(vec!["chsmc", "hntsmc", "hrntsmc"]),
        any::<u32>(),
        proptest::option::of(prop::array::uniform4(-1e-3..1e-2f64)),
        proptest::option::of(prop::sample::select(vec!["0", "1024", "4096", "4096.5", "-1"])),
        proptest::option::of(-0.05..0.2f64),
        proptest::option::of(prop_oneof![
            (0u32..4).prop_map(|n| format!("watchdog_cycles = {n}")),
            prop::sample::select(vec!["0ms", "1ms", "20ms", "100", "1e3s", "x"])
                .prop_map(|d| format!("watchdog = \"{d}\"")),
        ]),
        proptest::option::of((-10.0..3000.0f64, 0.0..800.0f64)),
    )
        .prop_map(|(case, controller, seed, std, cpr, kappa2, watchdog, latency)| {
            let mut t = format!("base = {{ case = {case}, controller = \"{controller}\" }}\n");
            let _ = writeln!(t, "seed = {seed}");
            if let Some(std) = std {
                let _ = writeln!(t, "[faults.noise]\nstd = {std:?}");
            }
            if let Some(cpr) = cpr {
                let _ = writeln!(t, "[faults.quantization]\nencoder_counts_per_rev = {cpr}");
            }
            if let Some((fixed, jitter)) = latency {
                let _ = writeln!(
                    t,
                    "[faults.measurement_latency]\nfixed_us = {fixed:?}\njitter_us = {jitter:?}\njitter = \"uniform\""
                );
            }
            if let Some(k) = kappa2 {
                // Only the HRNTSMC has kappa2: another controller refuses the key.
                let _ = writeln!(t, "[controller]\nkappa2 = {k:?}");
            }
            if let Some(w) = watchdog {
                let _ = writeln!(t, "[safety]\n{w}");
            }
            t
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Every random file is an error that is short and names a place, or a scenario that
    /// validates and runs (a short run in process), never a panic.
    #[test]
    fn random_scenario_files_are_an_error_or_a_valid_run(
        text in prop_oneof![scenario_file(), plausible_file()]
    ) {
        match common::scenario::Scenario::from_toml_str(&text) {
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.len() < 700, "{} bytes: {msg}", msg.len());
                prop_assert!(
                    msg.starts_with("field ") || msg.starts_with("line "),
                    "names a field or a line: {msg}"
                );
            }
            Ok(mut s) => {
                s.validate().unwrap();
                s.duration_s = s.duration_s.min(0.05);
                let mut steps = 0u64;
                common::sim::simulate(&s, |_| steps += 1);
                prop_assert_eq!(steps, s.steps() + 1);
            }
        }
    }
}

#[test]
fn random_scenario_files_through_the_monitor_exit_0_or_2_never_a_panic() {
    use proptest::strategy::ValueTree as _;
    use proptest::test_runner::{Config, TestRng, TestRunner};
    let dir = OutDir::new(&unique_prefix("random-files"));
    // A fixed seed: the same 16 files every run.
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::deterministic_rng(Config::default().rng_algorithm),
    );
    let (mut ok, mut refused) = (0, 0);
    for i in 0..16 {
        let text = plausible_file().new_tree(&mut runner).unwrap().current();
        // Short runs only: whatever the file says, the flags cap the run.
        let file = dir.path().join(format!("random{i}.toml"));
        std::fs::write(&file, &text).unwrap();
        let out = dir.path().join(format!("out{i}"));
        let prefix = unique_prefix("random-files");
        let f = file.display().to_string();
        let (status, _, stderr) = run_with_limit(
            "random-files",
            monitor_run(
                &prefix,
                &out,
                &[
                    "--scenario",
                    &f,
                    "--clock",
                    "lockstep",
                    "--duration",
                    "0.2s",
                ],
            ),
            LIMIT,
        );
        assert!(!stderr.contains("panicked"), "{text}\n{stderr}");
        match status.code() {
            Some(0) => ok += 1,
            Some(2) => {
                refused += 1;
                assert!(!out.exists(), "{text}");
            }
            // A valid scenario whose supervisor trips breaks that limit (exit 3, named), as a
            // run of it should; anything else is a bug.
            Some(3) => {
                ok += 1;
                assert!(
                    stderr.contains("limit broken: safety trips"),
                    "{text}\n{stderr}"
                );
            }
            other => panic!("exit {other:?} for\n{text}\n{stderr}"),
        }
    }
    println!("16 random files: {ok} ran, {refused} refused");
    assert!(bin_dir().join("monitor").exists());
}

/// Damaged versions of a valid scenario file: empty, cut in the middle, a bit flipped in
/// every byte position class, bytes that are not UTF-8.
fn damaged_scenarios(dir: &Path) -> Vec<(String, std::path::PathBuf)> {
    let good = common::scenario::Scenario::paper(2, common::control::ControllerKind::Hrntsmc)
        .unwrap()
        .to_toml_string()
        .into_bytes();
    let mut cases: Vec<(String, Vec<u8>)> = vec![
        ("empty".to_owned(), Vec::new()),
        ("cut".to_owned(), good[..good.len() / 2].to_vec()),
        (
            "binary".to_owned(),
            vec![0xff, 0xfe, 0x00, 0x80, b'\n', 0xc3],
        ),
    ];
    for at in [0, 7, good.len() / 3, good.len() / 2, good.len() - 2] {
        let mut flipped = good.clone();
        flipped[at] ^= 0x20;
        cases.push((format!("flipped@{at}"), flipped));
    }
    let mut out: Vec<(String, std::path::PathBuf)> = cases
        .into_iter()
        .map(|(name, bytes)| {
            let p = dir.join(format!("{name}.toml"));
            std::fs::write(&p, bytes).unwrap();
            (name, p)
        })
        .collect();
    out.push(("a directory".to_owned(), dir.to_path_buf()));
    out.push(("missing".to_owned(), dir.join("missing.toml")));
    out
}

#[test]
fn every_command_that_reads_a_scenario_refuses_a_damaged_one_with_exit_2() {
    let dir = OutDir::new(&unique_prefix("damaged-scenarios"));
    let out = dir.path().join("never");
    let prefix = unique_prefix("damaged-scenarios");
    for (what, file) in damaged_scenarios(dir.path()) {
        let f = file.display().to_string();
        let commands: Vec<(&str, Vec<String>)> = vec![
            (
                "monitor",
                vec![
                    "run".into(),
                    "--scenario".into(),
                    f.clone(),
                    "--clock".into(),
                    "lockstep".into(),
                    "--duration".into(),
                    "0.2s".into(),
                ],
            ),
            (
                "monitor",
                vec!["linearize".into(), "--scenario".into(), f.clone()],
            ),
            (
                "monitor",
                vec![
                    "tune".into(),
                    "--budget".into(),
                    "0".into(),
                    "--robust".into(),
                    f.clone(),
                ],
            ),
            (
                "plant-proc",
                vec![
                    "--prefix".into(),
                    prefix.clone(),
                    "--scenario".into(),
                    f.clone(),
                ],
            ),
            (
                "controller-proc",
                vec![
                    "--prefix".into(),
                    prefix.clone(),
                    "--scenario".into(),
                    f.clone(),
                ],
            ),
            ("rig-emulator", vec!["--scenario".into(), f.clone()]),
        ];
        for (program, args) in commands {
            let mut c = std::process::Command::new(bin_dir().join(program));
            c.args(&args).arg("--out").arg(&out);
            if program != "monitor" {
                // Only the monitor takes --out.
                c = std::process::Command::new(bin_dir().join(program));
                c.args(&args);
            }
            let (status, _, stderr) = run_with_limit("damaged-scenario", c, LIMIT);
            // A flipped bit can leave a valid file (a changed digit of a gain): then the
            // command may run; it must still never panic.
            assert!(
                !stderr.contains("panicked"),
                "{program} {args:?} ({what}): {stderr}"
            );
            if !what.starts_with("flipped") || status.code() != Some(0) {
                assert_eq!(
                    status.code(),
                    Some(2),
                    "{program} {args:?} ({what}): {stderr}"
                );
            }
            if status.code() == Some(2) {
                assert!(!out.exists(), "{program} ({what}) wrote {}", out.display());
            }
            let _ = std::fs::remove_dir_all(&out);
        }
    }
}

#[test]
fn bridge_serve_refuses_bad_options_with_exit_2_naming_the_option() {
    let dir = OutDir::new(&unique_prefix("bad-bridge"));
    let serve_dir = dir.path().join("serve");
    let serve_dir = serve_dir.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--listen", "nonsense"],
            "--listen nonsense: not a zenoh endpoint",
        ),
        (
            &["--listen", "tcp/127.0.0.1:0", "--rig", "tcp://x"],
            "--rig",
        ),
        (
            &[
                "--listen",
                "tcp/127.0.0.1:0",
                "--rig-calibration",
                "/nonexistent/rig.toml",
            ],
            "--rig-calibration /nonexistent/rig.toml",
        ),
    ];
    for (args, named) in cases {
        let mut cmd = std::process::Command::new(hil_tests::bin_dir().join("bridge"));
        cmd.arg("serve").args(*args).args(["--dir", serve_dir]);
        let (status, _, stderr) = run_with_limit("bridge", cmd, LIMIT);
        assert_eq!(status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(named),
            "{args:?} should name {named:?}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

#[test]
fn a_remote_run_with_no_rig_box_there_exits_2_naming_the_endpoint() {
    let prefix = unique_prefix("remote-nobody");
    let dir = OutDir::new(&prefix);
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let cmd = monitor_run(
        &prefix,
        &dir.path().join("run"),
        &["--remote", &endpoint, "--startup-timeout", "2s"],
    );
    let (status, _, stderr) = run_with_limit("monitor", cmd, LIMIT);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("no rig box answered at {endpoint}")),
        "{stderr}"
    );
}
