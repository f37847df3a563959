//! The real-time round trip taken apart (`common::round_trip`): the report carries the three
//! segment timers, and every missed cycle is attributed to exactly one cause, an injected
//! controller stall to the cause its definition gives. Counts, never times.

use common::round_trip::Cause;
use hil_tests::{
    OutDir, monitor_cmd, monitor_run, read_run, report, run_with_limit, unique_prefix,
};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

const SEGMENTS: [&str; 3] = ["wake", "compute", "delivery"];
/// The causes of a missed cycle, as the report names them.
const CAUSES: [&str; Cause::ALL.len()] = {
    let mut names = [""; Cause::ALL.len()];
    let mut i = 0;
    while i < Cause::ALL.len() {
        names[i] = Cause::ALL[i].name();
        i += 1;
    }
    names
};

/// A real-time run of 2 s with `extra` arguments; its directory and report.
fn real_time_run(test: &str, extra: &[&str]) -> (OutDir, serde_json::Value) {
    let prefix = unique_prefix(test);
    let out = OutDir::new(&prefix);
    let mut args = vec!["--duration", "2s"];
    args.extend_from_slice(extra);
    let (status, _, stderr) = run_with_limit(test, monitor_run(&prefix, out.path(), &args), LIMIT);
    assert!(status.success(), "{stderr}");
    let rep = report(out.path());
    (out, rep)
}

/// The misses per cause; asserts there are exactly the six and that they sum to the missed
/// cycles, and that none is the network's (one host: the controller's stamps are the plant's
/// clock, so there is no network segment).
fn misses_by_cause(rep: &serde_json::Value) -> Vec<u64> {
    let by = rep["missed_by_cause"]
        .as_object()
        .unwrap_or_else(|| panic!("no missed_by_cause in {rep}"));
    assert_eq!(by.len(), CAUSES.len(), "{by:?}");
    let counts: Vec<u64> = CAUSES.iter().map(|c| by[*c].as_u64().unwrap()).collect();
    assert_eq!(
        counts.iter().sum::<u64>(),
        rep["missed_cycles"].as_u64().unwrap(),
        "{by:?}"
    );
    assert_eq!(by["network"], 0, "{by:?}");
    counts
}

#[test]
fn a_real_time_report_has_the_segments_and_attributes_every_miss() {
    let (out, rep) = real_time_run("rt-segments", &[]);
    // How many of the 2001 ticks had their answer in time is the machine's (832 in one CI run
    // on a busy machine); that some did, and that the report counts exactly those, is not.
    let round_trips = rep["timing"]["round_trip"]["count"].as_u64().unwrap();
    assert!(round_trips > 0, "{}", rep["timing"]);
    // One segment of each kind per round trip: the same commands.
    for tag in SEGMENTS {
        assert_eq!(
            rep["timing"][tag]["count"].as_u64(),
            Some(round_trips),
            "{tag}"
        );
    }
    misses_by_cause(&rep);
    // In the truth: the segments are there exactly where a round trip is, and the running
    // counts never exceed the misses.
    let rec = read_run(out.path());
    let timed = rec.truth.iter().filter(|t| t.round_trip_ns > 0).count();
    assert_eq!(timed as u64, round_trips);
    for t in &rec.truth {
        let has = [t.wake_ns, t.compute_ns, t.delivery_ns]
            .iter()
            .any(|&v| v > 0);
        assert!(!has || t.round_trip_ns > 0, "tick {}: {t:?}", t.seq);
        assert_eq!(t.network_ns, 0, "tick {}: {t:?}", t.seq);
        assert!(t.missed_by_cause.iter().sum::<u64>() <= t.missed_cycles);
    }
    // The report lists each segment measured with its misses (on one host, not `network`).
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    for cause in CAUSES {
        let listed = md.contains(&format!("| {cause} |"));
        assert_eq!(listed, cause != "network", "{cause}:\n{md}");
    }
    // `monitor analyze` recomputes the same from the file.
    let args = [
        "analyze".to_owned(),
        out.path().join("run.mcap").display().to_string(),
        "--json".to_owned(),
    ];
    let (status, stdout, stderr) = run_with_limit("rt-segments-analyze", monitor_cmd(&args), LIMIT);
    assert!(status.success(), "{stderr}");
    let offline: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(offline["missed_by_cause"], rep["missed_by_cause"]);
    for tag in SEGMENTS {
        assert_eq!(offline["timing"][tag], rep["timing"][tag], "{tag}");
    }
}

#[test]
fn a_real_time_controller_stall_lands_on_compute_then_wake() {
    // The controller sleeps 50 periods before answering measurement 1000; 1001..=1049 wait
    // behind it (fewer than the 64 a link holds). The plant misses ticks 1001..=1050: the answer
    // to 1000 spent the stall in compute, those to 1001..=1049 in wake (the controller took them
    // only after it).
    let (out, rep) = real_time_run(
        "rt-stall-causes",
        &[
            "--stall-at",
            "1000",
            "--stall-ticks",
            "50",
            "--watchdog-cycles",
            "300",
        ],
    );
    let missed = rep["missed_cycles"].as_u64().unwrap();
    assert!(missed >= 50, "{missed} missed");
    let [_, wake, compute, _, _, unanswered] = misses_by_cause(&rep)[..] else {
        unreachable!("six causes")
    };
    let by = &rep["missed_by_cause"];
    // On a loaded machine a link can still overflow (counted): an answer lost is unanswered.
    let lost = rep["dropped"]["command@plant"].as_u64().unwrap()
        + rep["dropped"]["measurement@controller"].as_u64().unwrap();
    // And the plant itself can stall in the window (a loaded machine): a stalled tick's miss is
    // its own late release, whatever the controller did.
    let rec = read_run(out.path());
    let stalled = rec
        .truth
        .iter()
        .filter(|t| (1000..=1050).contains(&t.seq) && t.stalled())
        .count() as u64;
    if lost == 0 && stalled == 0 {
        assert!(compute >= 1, "{by}");
    }
    assert!(
        compute + wake + unanswered + stalled >= 25,
        "{by}; {stalled} stalled ticks in 1000..=1050"
    );
}
