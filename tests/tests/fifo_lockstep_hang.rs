//! Regression test for a hang (issue 20): a short lockstep run with both children at
//! SCHED_FIFO. The two of them took both cores from the monitor's Ready to their own exit (1001
//! ticks in about 3 ms, the taps deep enough to hold the whole run), and the monitor's events
//! subscriber, not yet attached to their publishers, never got their events: it waited for the
//! plant's Stop for ever. Many such runs hung on the 2-core machine (7 of 8 at priority 99 in
//! the issue; 4 of 20 at 99 and 8 of 20 at 80 with --mlockall on the day of the fix), so the
//! test makes several runs (against the old binaries it hung at one of its 10).
//!
//! Without the permission to use SCHED_FIFO the children run at normal priority (the report
//! says so); the test then checks the same things of a normal run. The limit is a hang guard,
//! never a timing assertion.

use hil_tests::{OutDir, monitor_run, read_run, report, run_with_limit, unique_prefix};
use link::protocol::sender_of;
use link::{RunEventKind, Sender};
use std::time::Duration;

/// Per run: a hung run is killed after this and fails the test.
const LIMIT: Duration = Duration::from_secs(120);
/// Runs in a row (each one lasts well under a second when it works).
const RUNS: usize = 10;

fn assert_gapless(name: &str, seqs: impl Iterator<Item = u64>) -> u64 {
    let mut n = 0;
    for (i, s) in seqs.enumerate() {
        assert_eq!(s, i as u64, "{name}: sequence gap or reorder at index {i}");
        n += 1;
    }
    n
}

#[test]
fn a_short_lockstep_run_at_fifo_priority_ends_with_every_event_and_gapless_links() {
    for run in 0..RUNS {
        let prefix = unique_prefix(&format!("fifo-lockstep-{run}"));
        let out = OutDir::new(&prefix);
        let cmd = monitor_run(
            &prefix,
            out.path(),
            &["--clock", "lockstep", "--duration", "1s", "--rt-fifo", "99"],
        );
        let (status, _, stderr) = run_with_limit("fifo-lockstep", cmd, LIMIT);
        assert!(
            status.success(),
            "run {run}: monitor failed: {status}\n{stderr}"
        );

        let rep = report(out.path());
        if run == 0 && rep["rt"]["plant"]["fifo_priority"].is_null() {
            eprintln!("SCHED_FIFO was refused: the runs are at normal priority");
        }
        let ticks = rep["ticks"].as_u64().expect("ticks");
        assert_eq!(ticks, 1001, "run {run}: 1 s of 1 ms ticks and tick 0");
        for (link, lost) in rep["dropped"].as_object().expect("dropped") {
            assert_eq!(lost.as_u64(), Some(0), "run {run}: samples lost on {link}");
        }

        let rec = read_run(out.path());
        assert_eq!(
            assert_gapless("truth", rec.truth.iter().map(|t| t.seq)),
            ticks
        );
        for (name, n) in [
            (
                "measurement",
                assert_gapless("measurement", rec.measurement.iter().map(|m| m.seq)),
            ),
            (
                "command",
                assert_gapless("command", rec.command.iter().map(|c| c.seq)),
            ),
            (
                "telemetry",
                assert_gapless("telemetry", rec.telemetry.iter().map(|t| t.seq)),
            ),
        ] {
            assert_eq!(n, ticks, "run {run}: every tick on {name}");
        }

        // Every child's announcements reached the monitor: the controller's Ready, the
        // plant's Start, and both Stops (the plant's says how many ticks it ran).
        let has = |who: Sender, kind: RunEventKind| {
            rec.events
                .iter()
                .find(|e| sender_of(e) == Some(who) && e.event_kind() == Some(kind))
        };
        for (who, kind) in [
            (Sender::Controller, RunEventKind::Ready),
            (Sender::Plant, RunEventKind::Start),
            (Sender::Controller, RunEventKind::Stop),
        ] {
            assert!(
                has(who, kind).is_some(),
                "run {run}: no {kind:?} from the {} in run.mcap",
                who.name()
            );
        }
        let stop = has(Sender::Plant, RunEventKind::Stop)
            .unwrap_or_else(|| panic!("run {run}: no Stop from the plant in run.mcap"));
        assert_eq!(
            stop.value, ticks,
            "run {run}: the plant's Stop counts its ticks"
        );
    }
}
