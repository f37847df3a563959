//! End-to-end tests: the real `monitor`, `plant-proc` and `controller-proc`
//! on a unique iceoryx2 prefix each. They assert counts, gaps and values,
//! never wall-clock timings.

// Forces are copied bit for bit, or are exactly zero after a trip: exact comparison is the point.
#![allow(clippy::float_cmp)]

use common::control::ControllerKind;
use common::scenario::Scenario;
use common::sim::{Step, simulate};
use hil_tests::{
    OutDir, assert_no_children, kill9, monitor_run, pid_of, read_run, report, run_with_limit,
    unique_prefix, wait_until_running,
};
use record::read_counts;
use std::time::Duration;

/// A hang guard, never a measure: the 100 s lockstep run of the debug build, beside this file's
/// other tests and `stress-ng --cpu 2`, took close to 300 s, and went past it with a release
/// build running on the same 2 cores as well.
const LIMIT: Duration = Duration::from_secs(900);

fn assert_gapless(name: &str, seqs: impl Iterator<Item = u64>) -> u64 {
    let mut n = 0;
    for (i, s) in seqs.enumerate() {
        assert_eq!(s, i as u64, "{name}: sequence gap or reorder at index {i}");
        n += 1;
    }
    n
}

/// Runs the scenario in process and returns every step.
fn in_process(s: &Scenario) -> (Vec<Step>, common::sim::RunSummary) {
    let mut steps = Vec::new();
    let summary = simulate(s, |st| steps.push(*st));
    (steps, summary)
}

fn lockstep_matches(test: &str, extra: &[&str], scenario: &Scenario) {
    let prefix = unique_prefix(test);
    let out = OutDir::new(&prefix);
    let mut args = vec!["--clock", "lockstep", "--json"];
    args.extend_from_slice(extra);
    let (status, stdout, stderr) =
        run_with_limit(test, monitor_run(&prefix, out.path(), &args), LIMIT);
    assert!(status.success(), "monitor failed: {status}\n{stderr}");
    // --json keeps stdout clean: it is exactly the report.
    let rep: serde_json::Value =
        serde_json::from_str(&stdout).expect("stdout is only the JSON report");

    let (steps, summary) = in_process(scenario);
    let rec = read_run(out.path());
    let ticks = steps.len() as u64;
    // With measurement latency, the last measurements are still in flight when the run ends.
    let answered = steps.iter().filter(|s| s.output.is_some()).count() as u64;
    let in_flight = (scenario.faults.measurement_latency.fixed_us * 1e3 / scenario.tick_ns() as f64)
        .round() as u64;
    assert_eq!(answered, ticks - in_flight);

    // Every link has all its sequence numbers, and nothing was lost anywhere.
    let gapless = |name, seqs: Vec<u64>| assert_gapless(name, seqs.into_iter());
    assert_eq!(
        gapless("truth", rec.truth.iter().map(|t| t.seq).collect()),
        ticks
    );
    assert_eq!(
        gapless(
            "measurement",
            rec.measurement.iter().map(|m| m.seq).collect()
        ),
        answered
    );
    assert_eq!(
        gapless("command", rec.command.iter().map(|c| c.seq).collect()),
        answered
    );
    assert_eq!(
        gapless("telemetry", rec.telemetry.iter().map(|t| t.seq).collect()),
        answered
    );
    for (link, lost) in rep["dropped"].as_object().expect("dropped") {
        assert_eq!(lost.as_u64(), Some(0), "samples lost on {link}");
    }

    // Bit-identical samples: plant truth tick by tick, controller outputs answer by answer.
    for (t, s) in rec.truth.iter().zip(&steps) {
        let p = &s.plant;
        assert_eq!(t.seq, p.tick);
        assert_eq!(
            t.x.map(f64::to_bits),
            p.x.map(f64::to_bits),
            "state differs at tick {}",
            p.tick
        );
        assert_eq!(
            t.sensed.map(f64::to_bits),
            p.sensed.x.map(f64::to_bits),
            "sensed differs at tick {}",
            p.tick
        );
        assert_eq!(
            t.u_applied.to_bits(),
            p.u_applied.to_bits(),
            "force differs at tick {}",
            p.tick
        );
        assert_eq!(t.n1.to_bits(), p.n1.to_bits());
        assert_eq!(t.missed_cycles, p.missed_cycles);
    }
    let outputs: Vec<_> = steps.iter().filter_map(|s| s.output).collect();
    assert_eq!(rec.telemetry.len(), outputs.len());
    for (t, o) in rec.telemetry.iter().zip(&outputs) {
        assert_eq!(
            t.u.to_bits(),
            o.u.to_bits(),
            "u differs at answer {}",
            t.seq
        );
        assert_eq!(t.s_total.to_bits(), o.telemetry.s_total.to_bits());
        assert_eq!(t.n1_hat.to_bits(), o.telemetry.n1_hat.to_bits());
        assert_eq!(t.n2_hat.to_bits(), o.telemetry.n2_hat.to_bits());
    }

    // Bit-identical indexes (serde_json round-trips f64 exactly).
    let m = &rep["metrics"];
    let ix = summary.indexes;
    for (k, v) in [
        ("iae_x1", ix.iae_x1),
        ("iae_x3", ix.iae_x3),
        ("eci", ix.eci),
        ("aice_100ms", ix.aice_100ms),
        ("aice_1ms", ix.aice_1ms),
    ] {
        assert_eq!(m[k].as_f64(), Some(v), "index {k}");
    }
    assert_eq!(rep["ticks"].as_u64(), Some(ticks));

    // The MCAP file has the expected channels and counts.
    let counts = read_counts(&out.path().join("run.mcap")).expect("counts");
    assert_eq!(counts.get("/truth").copied(), Some(ticks));
    for topic in ["/measurement", "/command", "/telemetry"] {
        assert_eq!(counts.get(topic).copied(), Some(answered), "{topic}");
    }
    assert!(
        counts.get("/events").copied().unwrap_or(0) >= 4,
        "start, ready and stop events: {counts:?}"
    );
}

#[test]
fn lockstep_case2_is_bit_identical_to_the_in_process_simulation() {
    let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
    lockstep_matches("lockstep-case2", &["--case", "2"], &s);
}

/// The faulty case-2 scenario of the fault tests, and the `monitor run` flags that give it.
fn faulty(duration_s: f64, seed: u64) -> (Scenario, Vec<String>) {
    let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
    s.duration_s = duration_s;
    s.seed = seed;
    let f = &mut s.faults;
    f.measurement_latency.fixed_us = 3000.0;
    f.command_latency.fixed_us = 2000.0;
    f.noise.std = [1e-4, 1e-3, 1e-4, 1e-3];
    f.quantization.encoder_counts_per_rev = 4096.0;
    f.quantization.cart_resolution_m = 1e-4;
    f.dropout.probability = 0.01;
    f.dropout.burst = 3;
    let flags = [
        ("--duration", format!("{duration_s}s")),
        ("--seed", seed.to_string()),
        ("--meas-latency", "3ms".to_owned()),
        ("--cmd-latency", "2ms".to_owned()),
        ("--noise-angle", "1e-4".to_owned()),
        ("--noise-rate", "1e-3".to_owned()),
        ("--noise-cart", "1e-4".to_owned()),
        ("--noise-cart-vel", "1e-3".to_owned()),
        ("--encoder-cpr", "4096".to_owned()),
        ("--cart-resolution", "1e-4".to_owned()),
        ("--dropout-prob", "0.01".to_owned()),
        ("--dropout-burst", "3".to_owned()),
    ];
    let args = flags
        .into_iter()
        .flat_map(|(k, v)| [k.to_owned(), v])
        .collect();
    (s, args)
}

#[test]
fn lockstep_with_latency_noise_quantization_and_dropout_is_bit_identical() {
    let (s, args) = faulty(20.0, 11);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    lockstep_matches("lockstep-faults", &args, &s);
}

#[test]
fn lockstep_over_the_wire_with_the_rig_emulator_is_bit_identical() {
    // The same faults, through UdpRig and rig-emulator instead of the in-process rig.
    let (s, mut args) = faulty(10.0, 5);
    args.extend(["--rig".to_owned(), "emulator".to_owned()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    lockstep_matches("lockstep-wire", &args, &s);
}

#[test]
fn a_bench_track_limit_trips_bit_identically_and_the_report_names_rule_and_tick() {
    // Case 2 moves the cart by up to 0.54 m: a bench track of +-0.3 m trips.
    let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
    s.duration_s = 10.0;
    s.safety.track_m = [-0.3, 0.3];
    let trip = common::sim::simulate(&s, |_| {})
        .trip
        .expect("the track limit trips in process");
    assert_eq!(trip.rule, common::safety::TripRule::Track);
    let prefix = unique_prefix("track-limit");
    let out = OutDir::new(&prefix);
    let args = [
        "--clock",
        "lockstep",
        "--duration",
        "10s",
        "--track-limit",
        "0.3",
    ];
    let (status, _, stderr) = run_with_limit(
        "track-limit",
        monitor_run(&prefix, out.path(), &args),
        LIMIT,
    );
    // The trip fails the run (exit 3), naming the rule and its tick.
    assert_eq!(status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "safety trips <= 0 (allowed: fallen): 1 (track at tick {}",
            trip.tick
        )),
        "{stderr}"
    );
    let rep = report(out.path());
    let trips = rep["trips"].as_array().expect("trips");
    assert_eq!(trips.len(), 1, "{trips:?}");
    assert_eq!(trips[0]["rule"], "track");
    assert_eq!(trips[0]["tick"].as_u64(), Some(trip.tick));
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(
        md.contains(&format!("SAFETY TRIP: rule track at tick {}", trip.tick)),
        "{md}"
    );
    let rec = read_run(out.path());
    let events: Vec<_> = rec
        .events
        .iter()
        .filter(|e| e.event_kind() == Some(link::RunEventKind::Trip))
        .collect();
    assert_eq!(events.len(), 1);
    assert_eq!(events[0].value, trip.tick);
    assert!(events[0].text_str().starts_with("track at tick"));
    let t = trip.tick as usize;
    assert!(rec.truth[t].x[2].abs() > 0.3 && rec.truth[t - 1].x[2].abs() <= 0.3);
    assert!(rec.truth[t..].iter().all(|r| r.u_applied == 0.0));
    assert!(rec.truth[t - 1].u_applied != 0.0);
}

#[test]
fn an_injected_controller_stall_gives_exactly_the_missed_cycles() {
    for (stall, expect) in [(None, 0u64), (Some(25u64), 25u64)] {
        let prefix = unique_prefix("stall");
        let out = OutDir::new(&prefix);
        // A watchdog longer than the stall: the force is held over all of it.
        let mut args = vec![
            "--clock".to_owned(),
            "lockstep".to_owned(),
            "--duration".to_owned(),
            "5s".to_owned(),
            "--watchdog".to_owned(),
            "30ms".to_owned(),
        ];
        if let Some(n) = stall {
            args.extend([
                "--stall-at".to_owned(),
                "2000".to_owned(),
                "--stall-ticks".to_owned(),
                n.to_string(),
            ]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (status, _, stderr) =
            run_with_limit("stall", monitor_run(&prefix, out.path(), &args), LIMIT);
        assert!(status.success(), "{stderr}");
        let rep = report(out.path());
        assert_eq!(
            rep["missed_cycles"].as_u64(),
            Some(expect),
            "stall {stall:?}"
        );
        let rec = read_run(out.path());
        // The force is held over exactly the stalled ticks.
        let held = rec
            .truth
            .windows(2)
            .filter(|w| w[1].command_seq == w[0].command_seq)
            .count() as u64;
        assert_eq!(held, expect);
        assert_eq!(rec.truth.last().map(|t| t.missed_cycles), Some(expect));
        assert!(
            rep["trips"].as_array().unwrap().is_empty(),
            "{}",
            rep["trips"]
        );
        // The stall is part of the scenario the MCAP carries, and the in-process simulation of
        // that scenario withholds the same forces: the indexes are bit-identical.
        let toml = record::read_scenario(&out.path().join("run.mcap")).expect("scenario");
        let recorded = Scenario::from_toml_str(&toml).expect("the recorded scenario parses");
        assert_eq!(
            recorded.faults.stall.map(|s| (s.at_seq, s.ticks)),
            stall.map(|n| (2000, n))
        );
        let (_, summary) = in_process(&recorded);
        assert_eq!(summary.missed_cycles, expect);
        assert_eq!(
            rep["metrics"]["iae_x1"].as_f64().map(f64::to_bits),
            Some(summary.indexes.iae_x1.to_bits())
        );
    }
}

/// The default watchdog, in ticks of the paper's 1 kHz.
fn default_watchdog_ticks() -> u64 {
    u64::try_from(common::safety::DEFAULT_WATCHDOG.as_millis()).unwrap()
}

#[test]
fn a_lockstep_stall_as_long_as_the_default_watchdog_trips_it_and_a_shorter_one_does_not() {
    let w = default_watchdog_ticks();
    // The trip fails the run unless allowed: a third run allows it, a fourth also runs on
    // after it (--continue-after-trip) instead of ending its tail (1 s) after it.
    for (ticks, trips, allow, run_on) in [
        (w - 1, false, false, false),
        (w, true, false, false),
        (w, true, true, false),
        (w, true, true, true),
    ] {
        let prefix = unique_prefix("stall-watchdog");
        let out = OutDir::new(&prefix);
        let ticks_arg = ticks.to_string();
        let mut args = vec![
            "--clock",
            "lockstep",
            "--duration",
            "5s",
            "--stall-at",
            "2000",
            "--stall-ticks",
            &ticks_arg,
        ];
        if allow {
            args.extend(["--allow-trip", "watchdog"]);
        }
        // The default tail, given (the tests' runs go on after a trip unless told).
        if run_on {
            args.push("--continue-after-trip");
        } else {
            args.extend(["--trip-tail", "1s"]);
        }
        let (status, _, stderr) = run_with_limit(
            "stall-watchdog",
            monitor_run(&prefix, out.path(), &args),
            LIMIT,
        );
        // A trip is a broken limit unless allowed (--allow-trip watchdog): exit code 3, named.
        let broken = trips && !allow;
        assert_eq!(status.code(), Some(if broken { 3 } else { 0 }), "{stderr}");
        assert_eq!(
            stderr.contains("limit broken: safety trips <= 0"),
            broken,
            "{stderr}"
        );
        let rep = report(out.path());
        let rec = read_run(out.path());
        // The last fresh command answers 1999: held over the stall's ticks 2000.. (the
        // answers to 2000..2000+ticks-1 are withheld).
        assert!(
            rec.truth[2000].u_applied != 0.0,
            "held at the first missed cycle"
        );
        let plant = hil_tests::json_file(&out.path().join("plant.json"));
        if trips {
            // W ticks after the last fresh command: zero from 1999 + W on.
            let at = 1999 + w;
            assert_eq!(rep["trips"][0]["rule"], "watchdog", "stall of {ticks}");
            assert_eq!(rep["trips"][0]["tick"], at, "stall of {ticks}");
            // The status names the trip as it happens, before the run's end and its verdict.
            let said = stderr
                .find(&format!(
                    "TRIPPED watchdog at {:.3} s: force zero, rig stopped",
                    at as f64 * 1e-3
                ))
                .unwrap_or_else(|| panic!("no TRIPPED status: {stderr}"));
            assert!(stderr.find("verdict:").is_none_or(|v| said < v), "{stderr}");
            // The run ends its tail (1 s) after the trip, or runs on to its end.
            let last = if run_on { 5000 } else { at + 1000 };
            assert_eq!(rep["ticks"].as_u64(), Some(last + 1), "{stderr}");
            assert_eq!(rec.truth.len() as u64, last + 1);
            assert_eq!(plant["end"], if run_on { "finished" } else { "tripped" });
            let at = usize::try_from(at).unwrap();
            assert!(rec.truth[at - 1].u_applied != 0.0, "held up to the trip");
            assert!(rec.truth[at..].iter().all(|t| t.u_applied == 0.0));
            // Every tick from the trip on is flagged, none before; the indexes stop there.
            assert!(rec.truth[at..].iter().all(link::PlantTruth::tripped));
            assert!(!rec.truth[..at].iter().any(link::PlantTruth::tripped));
            let cut = rep["indexes_cut_at_s"].as_f64().expect("cut");
            assert!((cut - at as f64 * 1e-3).abs() < 1e-9, "{cut}");
            let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
            assert!(
                md.contains("the indexes and the figures above stop at the safety trip at 2.099 s"),
                "{md}"
            );
            // The in-process simulation of the recorded scenario trips, ends and cuts its
            // indexes at the same ticks: bit-identical.
            let toml = record::read_scenario(&out.path().join("run.mcap")).expect("scenario");
            let recorded = Scenario::from_toml_str(&toml).expect("the recorded scenario parses");
            let (_, summary) = in_process(&recorded);
            assert_eq!(summary.cut_at_tick, Some(at as u64));
            assert_eq!(summary.steps, last);
            assert_eq!(
                rep["metrics"]["iae_x1"].as_f64().map(f64::to_bits),
                Some(summary.indexes.iae_x1.to_bits())
            );
        } else {
            assert!(
                rep["trips"].as_array().unwrap().is_empty(),
                "stall of {ticks}: {}",
                rep["trips"]
            );
            assert_eq!(rep["missed_cycles"].as_u64(), Some(ticks));
            assert_eq!(rep["ticks"].as_u64(), Some(5001));
            assert!(rep.get("indexes_cut_at_s").is_none());
            assert!(!stderr.contains("TRIPPED"), "{stderr}");
            assert_eq!(plant["end"], "finished");
        }
    }
}

#[test]
fn a_real_time_run_whose_watchdog_trips_says_so_and_ends_its_tail_after_the_trip() {
    let prefix = unique_prefix("realtime-trip");
    let out = OutDir::new(&prefix);
    // The controller withholds 300 answers from measurement 1000 on: the watchdog (100 ms)
    // trips during them, and the run ends 1 s after it, not at 30 s.
    let (status, _, stderr) = run_with_limit(
        "realtime-trip",
        monitor_run(
            &prefix,
            out.path(),
            &[
                "--duration",
                "30s",
                "--stall-at",
                "1000",
                "--stall-ticks",
                "300",
                "--trip-tail",
                "1s",
            ],
        ),
        LIMIT,
    );
    // On a loaded machine the plant's own stalls (which the watchdog does not count) can let
    // the pendulum fall first: then the `fallen` rule trips, which `--allow-fall` allows (exit
    // 0). Either way the trip ends the run its tail after it.
    let rep = report(out.path());
    let rule = rep["trips"][0]["rule"]
        .as_str()
        .unwrap_or_else(|| panic!("no trip: {stderr}"));
    assert!(matches!(rule, "watchdog" | "fallen"), "{rule}: {stderr}");
    assert_eq!(
        status.code(),
        Some(if rule == "watchdog" { 3 } else { 0 }),
        "{stderr}"
    );
    let at = rep["trips"][0]["tick"].as_u64().expect("trip tick");
    // It ended long before its 30 s.
    assert!(at < 20_000, "{at}");
    let said = stderr
        .find(&format!("TRIPPED {rule} at {:.3} s", at as f64 * 1e-3))
        .unwrap_or_else(|| panic!("no TRIPPED status: {stderr}"));
    assert!(
        said < stderr.find("verdict").unwrap_or(stderr.len()),
        "{stderr}"
    );
    assert_eq!(rep["ticks"].as_u64(), Some(at + 1001));
    let cut = rep["indexes_cut_at_s"].as_f64().expect("cut");
    assert!((cut - at as f64 * 1e-3).abs() < 1e-9, "{cut}");
    let rec = read_run(out.path());
    assert_eq!(rec.truth.last().map(|t| t.seq), Some(at + 1000));
    let plant = hil_tests::json_file(&out.path().join("plant.json"));
    assert_eq!(plant["end"], "tripped");
}

#[test]
fn a_short_real_time_run_accounts_for_every_sample() {
    let prefix = unique_prefix("realtime");
    let out = OutDir::new(&prefix);
    let (status, _, stderr) = run_with_limit(
        "realtime",
        monitor_run(&prefix, out.path(), &["--duration", "2s"]),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let rep = report(out.path());
    let ticks = rep["ticks"].as_u64().expect("ticks");
    assert_eq!(ticks, 2001);
    let rec = read_run(out.path());
    // Received plus counted losses is every tick: nothing silent. A stalled tick (a loaded
    // machine stalls the plant now and then; the plant's overruns) publishes its truth, flagged,
    // and no measurement.
    let stalled = rep["overruns"].as_u64().expect("overruns");
    for (name, got, lost_key, never_sent) in [
        ("truth", rec.truth.len() as u64, "truth@monitor", 0),
        (
            "measurement",
            rec.measurement.len() as u64,
            "measurement@monitor",
            stalled,
        ),
    ] {
        let lost = rep["dropped"][lost_key].as_u64().expect(lost_key);
        assert_eq!(
            got + lost + never_sent,
            ticks,
            "{name}: {got} received + {lost} lost + {never_sent} stalled"
        );
    }
    let answered = rec.command.len() as u64 + rep["dropped"]["command@monitor"].as_u64().unwrap();
    let ctrl_lost = rep["dropped"]["measurement@controller"].as_u64().unwrap();
    assert_eq!(
        answered + ctrl_lost + stalled,
        ticks,
        "every measurement the controller got was answered (a stalled tick sent none)"
    );
    assert!(rep["missed_cycles"].as_u64().unwrap() < ticks);
    for tag in [
        "tick_lateness",
        "controller_exec",
        "round_trip",
        "force_age",
        "monitor_lag",
    ] {
        assert!(
            rep["timing"][tag]["count"].as_u64().unwrap() > 0,
            "no {tag} samples"
        );
    }
    // Provenance: the scenario and seed up front, the real-time settings actually applied at the end.
    let mcap = out.path().join("run.mcap");
    let run_meta = record::read_metadata(&mcap).expect("run metadata");
    assert_eq!(run_meta.get("seed").map(String::as_str), Some("0"));
    assert_eq!(run_meta.get("clock").map(String::as_str), Some("realtime"));
    let prov = record::read_metadata_named(&mcap, record::PROVENANCE_METADATA_NAME)
        .expect("provenance metadata");
    for who in ["plant", "controller"] {
        let rt = &prov[&format!("{who}_rt_applied")];
        assert!(rt.contains("timer_slack_ns"), "{who}: {rt}");
    }
    assert!(
        record::read_scenario(&mcap)
            .expect("scenario attached")
            .contains("[controller]")
    );
    let hlog =
        observe::timing::read_log(&out.path().join("timing.hlog")).expect("timing.hlog reads back");
    assert!(
        hlog.iter()
            .any(|i| i.tag.as_deref() == Some("tick_lateness"))
    );
}

#[test]
fn sigterm_stops_cleanly_and_keeps_everything_recorded() {
    let prefix = unique_prefix("sigterm");
    let out = OutDir::new(&prefix);
    let mut cmd = monitor_run(&prefix, out.path(), &["--duration", "60s"]);
    let mut g = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(out.path());
    g.terminate();
    let status = g
        .wait_or_kill(Duration::from_secs(30))
        .expect("monitor stopped within 30 s");
    assert_eq!(status.code(), Some(130), "interrupted runs exit 130");
    let counts = read_counts(&out.path().join("run.mcap")).expect("run.mcap is readable");
    assert!(counts.get("/truth").copied().unwrap_or(0) > 0);
    let rep = report(out.path());
    assert_eq!(rep["interrupted"].as_bool(), Some(true));
    assert_no_children(&prefix);
}

#[test]
fn a_crashed_plant_leaves_a_readable_recording_and_a_failure() {
    let prefix = unique_prefix("crash");
    let out = OutDir::new(&prefix);
    let mut cmd = monitor_run(&prefix, out.path(), &["--duration", "60s"]);
    let mut g = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(out.path());
    kill9(pid_of(&prefix, "plant-proc"));
    let status = g
        .wait_or_kill(Duration::from_secs(30))
        .expect("monitor stopped within 30 s");
    assert_eq!(status.code(), Some(1), "a crashed peer is a failure");
    let counts = read_counts(&out.path().join("run.mcap")).expect("run.mcap is readable");
    assert!(counts.get("/truth").copied().unwrap_or(0) > 0);
    assert!(report(out.path())["crash"].is_string());
    assert_no_children(&prefix);
}

#[test]
fn a_bad_scenario_is_refused_with_the_field_named() {
    let prefix = unique_prefix("bad");
    let out = OutDir::new(&prefix);
    let file = out.path().join("bad.toml");
    std::fs::write(&file, "base = { case = 1 }\n[controller]\nr1 = 0.9\n").unwrap();
    let f = file.to_string_lossy().to_string();
    let (status, stdout, stderr) = run_with_limit(
        "bad",
        monitor_run(&prefix, out.path(), &["--scenario", &f]),
        LIMIT,
    );
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("controller.r1 = 0.9: must be > 1"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"));
    assert!(stdout.is_empty());
}
