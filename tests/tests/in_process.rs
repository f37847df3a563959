//! The real plant and controller loops on two threads, each with its own iceoryx2 node as two
//! processes would have. In lockstep they are bit-identical to the in-process loop; in real
//! time they keep the causal order. The test thread plays the monitor: it opens the truth
//! service first with the monitor's depth and announces itself, so `--expect-monitor` and the
//! depth rule are exercised too. Nothing here asserts a timing maximum.

// Forces are copied bit for bit or are exactly zero: exact comparison is the point.
#![allow(clippy::float_cmp)]

use clap::Parser;
use common::safety::TripRule;
use common::scenario::Scenario;
use common::sim::{Command, ControllerLoop, PlantLoop, TickRecord, simulate};
use link::protocol::Inbox;
use link::{
    Clock, EVENT_OPTIONS, Link, NO_COMMAND, PlantTruth, RunEvent, RunEventKind, Sender,
    ServiceNames, TruthBatch, fresh_run_id,
};
use runtime::Shutdown;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The in-process reference: `simulate()`, with the answers to `stall` flagged missed.
fn reference(s: &Scenario, stall: Option<(u64, u64)>) -> Vec<TickRecord> {
    reference_and_trip(s, stall).0
}

/// The reference and the supervisor's trip.
fn reference_and_trip(
    s: &Scenario,
    stall: Option<(u64, u64)>,
) -> (Vec<TickRecord>, Option<common::safety::Trip>) {
    let mut plant = PlantLoop::new(s);
    let mut ctrl = ControllerLoop::new(s);
    let mut out = Vec::new();
    while !plant.done() {
        plant.sense();
        while let Some(m) = plant.deliver() {
            let u = ctrl.answer(&m).u;
            let missed = stall.is_some_and(|(at, n)| (at..at + n).contains(&m.seq));
            plant.submit(Command {
                answers: m.seq,
                u,
                missed,
            });
        }
        out.push(plant.finish_tick());
    }
    (out, plant.trip())
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("{}-{name}", fresh_run_id()))
}

struct Run {
    truth: Vec<PlantTruth>,
    plant: serde_json::Value,
    controller: serde_json::Value,
}

/// Runs plant and controller threads on `scenario` with `clock` and collects the truth.
fn run_threads(
    scenario: &str,
    clock: &str,
    plant_wait: &str,
    ctrl_wait: &str,
    extra: &[&str],
) -> Run {
    let prefix = format!("{}-inproc", fresh_run_id());
    let names = ServiceNames::new(&prefix).unwrap();
    let scenario_path = temp("scenario.toml");
    std::fs::write(&scenario_path, scenario).unwrap();
    let (plant_stats, ctrl_stats) = (temp("plant.json"), temp("controller.json"));

    let link = Link::open("test-monitor").unwrap();
    let link_clock = if clock == "lockstep" {
        Clock::Lockstep
    } else {
        Clock::Realtime
    };
    // As the monitor reads it: each sample in real time, the tap's batches in lockstep.
    let mut truth_rx =
        Inbox::<TruthBatch>::open(&link, names.truth(), names.truth_tap(), link_clock).unwrap();
    let mut events_tx = link
        .publisher::<RunEvent>(names.events(), EVENT_OPTIONS)
        .unwrap();

    let common = |stats: &PathBuf| {
        vec![
            "--prefix".to_owned(),
            prefix.clone(),
            "--scenario".to_owned(),
            scenario_path.display().to_string(),
            "--clock".to_owned(),
            clock.to_owned(),
            "--stats-out".to_owned(),
            stats.display().to_string(),
        ]
    };
    let mut ctrl_args = vec![
        "controller-proc".to_owned(),
        "--wait".into(),
        ctrl_wait.into(),
    ];
    ctrl_args.extend(common(&ctrl_stats));
    ctrl_args.extend(extra.iter().map(|s| (*s).to_owned()));
    let mut plant_args = vec!["plant-proc".to_owned(), "--wait".into(), plant_wait.into()];
    plant_args.extend(common(&plant_stats));
    plant_args.push("--expect-monitor".into());

    let ctrl = std::thread::spawn(move || {
        let args = controller_proc::cli::Args::try_parse_from(ctrl_args).unwrap();
        let inputs = controller_proc::inputs(&args).unwrap();
        controller_proc::run(&args, &inputs, &Shutdown::manual())
    });
    let plant = std::thread::spawn(move || {
        let args = plant_proc::cli::Args::try_parse_from(plant_args).unwrap();
        let inputs = plant_proc::inputs(&args).unwrap();
        plant_proc::run(&args, &inputs, &Shutdown::manual())
    });

    let start = Instant::now();
    while truth_rx.publisher_count() == 0 {
        assert!(start.elapsed() < Duration::from_secs(20), "no plant");
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut ready = RunEvent::new(RunEventKind::Ready, "test monitor ready");
    ready.code = Sender::Monitor.code();
    events_tx.send(&ready).unwrap();

    let mut truth = Vec::new();
    while !plant.is_finished() || truth_rx.publisher_count() > 0 {
        if !truth_rx.drain(|t| truth.push(*t)).unwrap() {
            std::thread::sleep(Duration::from_micros(100));
        }
        assert!(start.elapsed() < Duration::from_secs(120), "the run hangs");
    }
    truth_rx.drain(|t| truth.push(*t)).unwrap();
    plant.join().unwrap().unwrap();
    ctrl.join().unwrap().unwrap();
    let read = |p: &PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let run = Run {
        truth,
        plant: read(&plant_stats),
        controller: read(&ctrl_stats),
    };
    for p in [scenario_path, plant_stats, ctrl_stats] {
        let _ = std::fs::remove_file(p);
    }
    run
}

fn assert_identical(truth: &[PlantTruth], expected: &[TickRecord], tick_ns: u64) {
    assert_eq!(truth.len(), expected.len());
    for (t, r) in truth.iter().zip(expected) {
        assert_eq!(TickRecord::from(t), TickRecord { age_ticks: 0, ..*r });
        assert_eq!(t.u_age_ns, r.age_ticks * tick_ns);
        assert_eq!(t.tick_lateness_ns, 0);
    }
}

const FAULTY: &str = r#"
base = { case = 2 }
duration_s = 0.3
seed = 7
[faults.measurement_latency]
fixed_us = 2000
jitter_us = 1500
jitter = "uniform"
[faults.command_latency]
fixed_us = 1000
[faults.noise]
std = [1e-3, 1e-3, 1e-4, 1e-4]
[faults.dropout]
probability = 0.02
burst = 3
"#;

#[test]
fn lockstep_across_threads_is_bit_identical_to_simulate() {
    let s = Scenario::from_toml_str(FAULTY).unwrap();
    let mut expected = Vec::new();
    let summary = simulate(&s, |step| expected.push(step.plant));
    assert_eq!(reference(&s, None), expected);
    // The jittered latency leaves single ticks without a fresh command, never two in a row:
    // the watchdog holds.
    assert!(expected.last().unwrap().missed_cycles > 0);
    assert_eq!(summary.trip, None);

    let run = run_threads(FAULTY, "lockstep", "hybrid", "event", &[]);
    assert_identical(&run.truth, &expected, s.tick_ns());

    let p = &run.plant;
    assert_eq!(p["process"], "plant");
    assert_eq!(p["end"], "finished");
    assert_eq!(p["ticks"], expected.len() as u64);
    assert_eq!(p["missed_cycles"], expected.last().unwrap().missed_cycles);
    assert_eq!(p["links"]["command"]["lost"], 0);
    assert_eq!(p["links"]["truth"]["sent"], expected.len() as u64);
    assert!(p["trip"].is_null(), "{p}");
    let c = &run.controller;
    assert_eq!(c["process"], "controller");
    assert_eq!(c["stop"], "plant_stop");
    assert_eq!(c["answered"], p["links"]["measurement"]["sent"]);
    assert_eq!(c["links"]["measurement"]["lost"], 0);
    assert_eq!(c["answered"], p["links"]["command"]["received"]);
}

#[test]
fn a_lockstep_stall_misses_exactly_its_ticks_and_trips_the_watchdog() {
    let text = "base = { case = 2 }\nduration_s = 0.2\n[safety]\nwatchdog = \"2ms\"\n";
    let s = Scenario::from_toml_str(text).unwrap();
    let (expected, trip) = reference_and_trip(&s, Some((50, 5)));
    assert_eq!(expected.last().unwrap().missed_cycles, 5);
    // The answers to 50..55 are missing: the force is held at tick 50 and zero from 51 on.
    let trip = trip.expect("the watchdog trips");
    assert_eq!((trip.rule, trip.tick), (TripRule::Watchdog, 51));
    assert_ne!(expected[50].u_applied, 0.0);
    assert!(expected[51..].iter().all(|r| r.u_applied == 0.0));

    let run = run_threads(
        text,
        "lockstep",
        "spin",
        "spin",
        &["--stall-at", "50", "--stall-ticks", "5"],
    );
    assert_identical(&run.truth, &expected, s.tick_ns());
    assert_eq!(run.plant["missed_cycles"], 5);
    assert_eq!(run.plant["trip"]["rule"], "watchdog");
    assert_eq!(run.plant["trip"]["tick"], 51);
    assert_eq!(run.controller["flagged_missed"], 5);
}

#[test]
fn real_time_keeps_the_causal_order_under_latency() {
    // 2.5 ms on the measurement link, 0.5 ms on the command link.
    let text = "base = { case = 2 }\nduration_s = 0.3\n\
                [faults.measurement_latency]\nfixed_us = 2500\n\
                [faults.command_latency]\nfixed_us = 500\n";
    let run = run_threads(text, "realtime", "hybrid", "event", &[]);
    let ticks = run.plant["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 301);
    assert_eq!(run.plant["end"], "finished");
    assert_eq!(run.controller["stop"], "plant_stop");
    // Real time: the monitor's queue is deep enough for the whole run; nothing is lost.
    assert_eq!(run.truth.len() as u64, ticks);
    let mut applied = 0;
    for t in &run.truth {
        if t.command_seq == NO_COMMAND {
            continue;
        }
        applied += 1;
        // A command acts after the tick of its measurement, and no earlier than both
        // latencies after that measurement was published.
        assert!(t.command_seq < t.seq, "{t:?}");
        assert!(t.u_age_ns >= 3_000_000, "{t:?}");
        assert!(
            t.round_trip_ns == 0 || t.round_trip_ns >= 2_500_000,
            "{t:?}"
        );
    }
    assert!(applied > 0);
}

#[test]
fn a_real_time_stall_misses_cycles() {
    let text = "base = { case = 2 }\nduration_s = 0.2\n";
    let run = run_threads(
        text,
        "realtime",
        "hybrid",
        "event",
        &["--stall-at", "50", "--stall-ticks", "20"],
    );
    // 20 periods without an answer: the plant holds the force for most of them.
    assert!(
        run.plant["missed_cycles"].as_u64().unwrap() >= 10,
        "{}",
        run.plant
    );
    assert_eq!(run.controller["flagged_missed"], 0);
}
