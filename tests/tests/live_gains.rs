//! Live gains end to end: `monitor run --set NAME=VALUE@TIME` through the real processes in
//! lockstep. A gain change shows in the controller's telemetry from the tick it names and not
//! before, it is a `ParamChange` event in `run.mcap` and a line of the report, `monitor replay`
//! reproduces the run across it bit for bit, and two runs with it are bit-identical. A safety
//! limit is only tightened: a loosening is refused before anything starts (exit 2, naming the
//! parameter), a tightening is in force from its tick. In real time, changes given in advance
//! are applied at their ticks too. Counts, ticks and bits; never times.

// Values copied in and out of events: exact comparison is the point.
#![allow(clippy::float_cmp)]

use hil_tests::{
    KillOnDrop, OutDir, Recorded, monitor_cmd, monitor_run, read_run, report, run_with_limit,
    unique_prefix,
};
use link::protocol::{Sender, param_of, sender_of, trip_of};
use link::{RunEvent, RunEventKind};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);
/// The paper's 1 kHz.
const TICK_NS: u64 = 1_000_000;
/// The tick of `@1s`.
const CHANGE_TICK: u64 = 1000;

/// A lockstep run of case 1 for 2 s with `extra` options: its exit code, stderr and files.
fn lockstep(test: &str, extra: &[&str]) -> (i32, String, OutDir) {
    let prefix = unique_prefix(test);
    let _kill = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut args = vec!["--clock", "lockstep", "--case", "1", "--duration", "2s"];
    args.extend_from_slice(extra);
    let (status, _, stderr) = run_with_limit(test, monitor_run(&prefix, out.path(), &args), LIMIT);
    (status.code().unwrap_or(-1), stderr, out)
}

/// The parameter-change events of a run, with their senders.
fn changes(events: &[RunEvent]) -> Vec<(Option<Sender>, common::params::ChangeRecord)> {
    events
        .iter()
        .filter_map(|e| Some((sender_of(e), param_of(e, TICK_NS)?)))
        .collect()
}

/// The forces of a run, bit for bit: every command's and every truth's applied force.
fn forces(r: &Recorded) -> (Vec<u64>, Vec<u64>) {
    (
        r.command.iter().map(|c| c.u.to_bits()).collect(),
        r.truth.iter().map(|t| t.u_applied.to_bits()).collect(),
    )
}

#[test]
fn a_lockstep_gain_change_shows_from_its_tick_is_recorded_replays_and_repeats_bit_for_bit() {
    let (code, err, plain) = lockstep("gains-plain", &[]);
    assert_eq!(code, 0, "{err}");
    let (code, err, tuned) = lockstep("gains-k1", &["--set", "k1=2.5@1s"]);
    assert_eq!(code, 0, "{err}");
    let (code, err, again) = lockstep("gains-k1-again", &["--set", "k1=2.5@1s"]);
    assert_eq!(code, 0, "{err}");
    let (p, t) = (read_run(plain.path()), read_run(tuned.path()));

    // The telemetry: bit for bit the unchanged run's before the tick, another from it on
    // (s1 = de1 + k1 e1 + ...: k1 is in it at once).
    assert_eq!(p.telemetry.len(), t.telemetry.len());
    assert_eq!(p.telemetry.len(), 2001);
    for (a, b) in p.telemetry.iter().zip(&t.telemetry) {
        assert_eq!(a.answers_seq, b.answers_seq);
        if a.answers_seq < CHANGE_TICK {
            assert_eq!(
                (a.s1.to_bits(), a.u.to_bits(), a.n1_hat.to_bits()),
                (b.s1.to_bits(), b.u.to_bits(), b.n1_hat.to_bits()),
                "before the change, measurement {}",
                a.answers_seq
            );
        } else if a.answers_seq == CHANGE_TICK {
            assert_ne!(a.s1, b.s1, "the change acts at its tick");
            assert_ne!(a.u, b.u);
            // The observer carried over: its estimate at the tick is the unchanged run's.
            assert_eq!(a.n1_hat.to_bits(), b.n1_hat.to_bits());
        }
    }
    let after = p
        .telemetry
        .iter()
        .zip(&t.telemetry)
        .filter(|(a, b)| a.answers_seq >= CHANGE_TICK && a.u.to_bits() != b.u.to_bits())
        .count();
    assert!(after > 900, "only {after} forces differ after the change");

    // The event: one, from the controller, applied at tick 1000, 2 -> 2.5 exactly.
    let ch = changes(&t.events);
    assert_eq!(ch.len(), 1, "{ch:?}");
    let (sender, c) = &ch[0];
    assert_eq!(*sender, Some(Sender::Controller));
    assert!(c.applied(), "{c:?}");
    assert_eq!((c.tick, c.name.as_str()), (CHANGE_TICK, "k1"));
    assert_eq!(
        (c.old.to_bits(), c.new.to_bits()),
        (2.0f64.to_bits(), 2.5f64.to_bits())
    );
    let e = t
        .events
        .iter()
        .find(|e| e.event_kind() == Some(RunEventKind::ParamChange))
        .unwrap();
    assert_eq!(e.text_str(), "applied k1 2.0 -> 2.5");
    assert_eq!(e.value, 2.5f64.to_bits());
    assert!(changes(&p.events).is_empty());

    // The report lists it.
    let r = report(tuned.path());
    let listed = &r["param_changes"][0];
    assert_eq!(listed["tick"], CHANGE_TICK);
    assert_eq!(listed["name"], "k1");
    assert_eq!(listed["by"], "controller");
    assert_eq!(
        (listed["old"].as_f64(), listed["new"].as_f64()),
        (Some(2.0), Some(2.5))
    );
    assert_eq!(listed["applied"], true);
    assert!(report(plain.path()).get("param_changes").is_none());
    let md = std::fs::read_to_string(tuned.path().join("report.md")).unwrap();
    assert!(
        md.contains("| 1000 | 1.000 | controller | k1 | 2.0 | 2.5 | applied |"),
        "{md}"
    );

    // The replay applies the recorded change at its tick: every force, bit for bit.
    let file = tuned.path().join("run.mcap").display().to_string();
    let (status, stdout, stderr) = run_with_limit(
        "replay",
        monitor_cmd(&["replay", file.as_str(), "--json"]),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let replay: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(replay["reproduced"], true, "{replay}");
    assert_eq!(replay["gain_changes"], 1);
    assert_eq!(
        replay["identical_forces"].as_u64(),
        Some(t.command.len() as u64)
    );

    // Two runs with the same change: the same forces, bit for bit.
    assert_eq!(forces(&t), forces(&read_run(again.path())));
    assert_ne!(forces(&t), forces(&p));
}

#[test]
fn a_loosened_safety_limit_is_refused_naming_it_and_a_tightening_is_in_force_from_its_tick() {
    // 40 N above the 30 N limit: refused before anything starts, exit 2, naming the option,
    // the parameter and the rule; nothing is recorded.
    let (code, err, out) = lockstep("safety-loosen", &["--set", "force_limit=40@1s"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(
            "--set force_limit=40@1s: force_limit = 40: loosens the safety limit (now 30); a \
             live change may only tighten it"
        ),
        "{err}"
    );
    assert!(!out.path().join("run.mcap").exists());
    // An unknown parameter and a broken rule are refused the same way.
    let (code, err, _) = lockstep("gains-unknown", &["--set", "kappa9=1@1s"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("kappa9: not a tunable parameter"), "{err}");
    let (code, err, _) = lockstep("gains-invalid", &["--set", "r1=0.5@1s"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--set r1=0.5@1s: r1 = 0.5: must be > 1"),
        "{err}"
    );

    // Tightened to 1 mN at 1 s: applied by the plant at tick 1000, and the next command trips
    // the force rule at exactly that tick.
    let (code, err, out) = lockstep(
        "safety-tighten",
        &["--set", "force_limit=0.001@1s", "--allow-trip", "force"],
    );
    assert_eq!(code, 0, "{err}");
    let r = read_run(out.path());
    let ch = changes(&r.events);
    assert_eq!(ch.len(), 1, "{ch:?}");
    let (sender, c) = &ch[0];
    assert_eq!(*sender, Some(Sender::Plant));
    assert!(c.applied(), "{c:?}");
    assert_eq!(
        (c.tick, c.name.as_str(), c.old, c.new),
        (CHANGE_TICK, "force_limit", 30.0, 0.001)
    );
    let trip = r.events.iter().find_map(trip_of).expect("a trip");
    assert_eq!(
        (trip.0, trip.1),
        (common::safety::TripRule::Force, CHANGE_TICK)
    );
    assert_eq!(report(out.path())["param_changes"][0]["by"], "plant");
}

#[test]
fn a_realtime_run_applies_a_change_given_in_advance_at_its_tick() {
    let prefix = unique_prefix("gains-realtime");
    let _kill = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let args = [
        "--clock",
        "realtime",
        "--case",
        "1",
        "--duration",
        "1s",
        "--set",
        "schedule.r_max=12@500ms",
        "--set",
        "watchdog=80@250ms",
    ];
    let (status, _, err) = run_with_limit(
        "gains-realtime",
        monitor_run(&prefix, out.path(), &args),
        LIMIT,
    );
    assert!(status.success(), "{err}");
    let ch = changes(&read_run(out.path()).events);
    assert_eq!(ch.len(), 2, "{ch:?}");
    for (sender, c) in &ch {
        assert!(c.applied(), "{c:?}");
        match c.name.as_str() {
            "schedule.r_max" => {
                assert_eq!(
                    (*sender, c.tick, c.old, c.new),
                    (Some(Sender::Controller), 500, 10.0, 12.0)
                );
            }
            "watchdog" => {
                assert_eq!(
                    (*sender, c.tick, c.old, c.new),
                    (Some(Sender::Plant), 250, 100.0, 80.0)
                );
            }
            other => panic!("unexpected change of {other}"),
        }
    }
}
