//! End-to-end tests of recording for hours: `--split` rotates the file without losing or
//! repeating a message, `--record decimate:N` and `--record timing` write less while the live
//! report stays complete, and `monitor analyze` reads a split run as one.

use hil_tests::{
    KillOnDrop, OutDir, monitor_cmd, monitor_run, pid_of, report, report_as_recorded,
    run_with_limit, signal, unique_prefix, wait_no_children,
};
use record::{
    FILE_INDEX_KEY, PROVENANCE_METADATA_NAME, RECORD_MODE_KEY, Record, RunFile, Topic, split_files,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(300);

/// The four high-rate links (every link but `/events`).
const SAMPLE_LINKS: [Topic; 4] = [
    Topic::Measurement,
    Topic::Truth,
    Topic::Command,
    Topic::Telemetry,
];

/// A lockstep run of 3 s of plant time (3001 ticks), seed 7, with `extra`.
fn lockstep_run(test: &str, extra: &[&str]) -> OutDir {
    let prefix = unique_prefix(test);
    let out = OutDir::new(&prefix);
    let mut args = vec!["--clock", "lockstep", "--duration", "3s", "--seed", "7"];
    args.extend_from_slice(extra);
    let (status, _, stderr) = run_with_limit(test, monitor_run(&prefix, out.path(), &args), LIMIT);
    assert!(status.success(), "monitor run failed: {status}\n{stderr}");
    out
}

/// Every record of `files`, in order.
fn records_of(files: &[PathBuf]) -> Vec<Record> {
    let mut all = Vec::new();
    for f in files {
        let file = RunFile::open(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        all.extend(file.read_all().unwrap());
    }
    all
}

/// Messages per topic.
fn counts(records: &[Record]) -> BTreeMap<Topic, u64> {
    let mut c = BTreeMap::new();
    for r in records {
        *c.entry(r.topic()).or_insert(0) += 1;
    }
    c
}

/// The sequence numbers of `topic`, in file order.
fn seqs(records: &[Record], topic: Topic) -> Vec<u64> {
    records
        .iter()
        .filter(|r| r.topic() == topic)
        .map(Record::seq)
        .collect()
}

/// `monitor analyze ARGS --json`, parsed; panics unless it succeeds.
fn analyze(args: &[&Path]) -> serde_json::Value {
    let mut a: Vec<String> = vec!["analyze".into(), "--json".into()];
    a.extend(args.iter().map(|p| p.display().to_string()));
    let (status, stdout, stderr) = run_with_limit("analyze", monitor_cmd(&a), LIMIT);
    assert!(
        status.success(),
        "monitor analyze failed: {status}\n{stderr}"
    );
    serde_json::from_str(&stdout).expect("stdout is only the JSON report")
}

/// The paper indexes of a report, as bits.
fn index_bits(report: &serde_json::Value) -> Vec<Option<u64>> {
    ["iae_x1", "iae_x3", "eci", "aice_100ms", "aice_1ms"]
        .iter()
        .map(|k| report["metrics"][k].as_f64().map(f64::to_bits))
        .collect()
}

#[test]
fn split_files_together_hold_exactly_the_messages_of_an_unsplit_run() {
    let whole = lockstep_run("rec-whole", &[]);
    let split = lockstep_run("rec-split", &["--split", "1s"]);
    assert!(
        !split.path().join("run.mcap").exists(),
        "a split run writes no run.mcap"
    );
    let files = split_files(split.path());
    // Plant time 0 .. 3 s, a file per second started by the first truth of its second: ticks
    // 0-999, 1000-1999, 2000-2999, and tick 3000 alone.
    assert_eq!(files.len(), 4, "{files:?}");
    let mut last_truth = None;
    for (i, f) in files.iter().enumerate() {
        // Each file complete on its own: checked, with its run metadata, scenario and channels.
        let file = RunFile::open(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let meta = file.run_metadata().unwrap();
        assert_eq!(meta[FILE_INDEX_KEY], i.to_string(), "{}", f.display());
        assert_eq!(meta["split_s"], "1");
        assert_eq!(meta[RECORD_MODE_KEY], "full");
        assert!(file.scenario_toml().unwrap().contains("seed = 7"));
        assert_eq!(file.channels().len(), Topic::ALL.len());
        // The provenance is in the last file.
        let provenance = file.metadata(PROVENANCE_METADATA_NAME).unwrap();
        assert_eq!(
            provenance.is_some(),
            i == files.len() - 1,
            "{}",
            f.display()
        );
        // Truth ticks follow on from the file before, with no gap and no repeat.
        let truth = seqs(&file.read_all().unwrap(), Topic::Truth);
        assert!(!truth.is_empty(), "{}", f.display());
        assert_eq!(
            truth.first().copied(),
            Some(last_truth.map_or(0, |t: u64| t + 1))
        );
        assert!(truth.windows(2).all(|w| w[1] == w[0] + 1));
        last_truth = truth.last().copied();
    }
    assert_eq!(last_truth, Some(3000));

    let split_records = records_of(&files);
    let whole_records = records_of(&[whole.path().join("run.mcap")]);
    let (split_counts, whole_counts) = (counts(&split_records), counts(&whole_records));
    for topic in SAMPLE_LINKS {
        assert_eq!(split_counts[&topic], 3001, "{}", topic.name());
        assert_eq!(
            split_counts[&topic],
            whole_counts[&topic],
            "{}",
            topic.name()
        );
    }
    // Events are the run's own (their number depends on when the monitor sees a stop), so
    // compared with the live report of the same run.
    let live = report_as_recorded(split.path());
    assert_eq!(
        live["events"]["count"],
        split_counts[&Topic::Events],
        "{}",
        live["events"]
    );
    for topic in SAMPLE_LINKS {
        let s = seqs(&split_records, topic);
        assert_eq!(s, seqs(&whole_records, topic), "{}", topic.name());
        // Gapless across the files.
        assert!(s.windows(2).all(|w| w[1] == w[0] + 1), "{}", topic.name());
    }
    // Lockstep is deterministic: the same states, bit for bit.
    let states = |records: &[Record]| -> Vec<[u64; 4]> {
        records
            .iter()
            .filter_map(|r| match r {
                Record::Truth(t, _) => Some(t.x.map(f64::to_bits)),
                _ => None,
            })
            .collect()
    };
    assert_eq!(states(&split_records), states(&whole_records));

    // Offline, the directory and the files named in order are one run: the live report, bit
    // for bit, and the unsplit run's indexes.
    let by_dir = analyze(&[split.path()]);
    assert_eq!(by_dir, live);
    let named: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
    assert_eq!(analyze(&named), live);
    assert_eq!(index_bits(&live), index_bits(&report(whole.path())));
    assert!(index_bits(&live).iter().all(Option::is_some));
    for (link, lost) in live["dropped"].as_object().unwrap() {
        assert_eq!(lost, 0, "{link}");
    }
    // Files out of order, or one left out, are refused (exit 2), naming the file.
    let (a, b) = (
        files[0].display().to_string(),
        files[2].display().to_string(),
    );
    let (status, _, stderr) = run_with_limit(
        "analyze",
        monitor_cmd(&["analyze", a.as_str(), b.as_str()]),
        LIMIT,
    );
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&b) && stderr.contains("in order"),
        "{stderr}"
    );
}

#[test]
fn a_decimated_recording_keeps_every_nth_sample_and_every_event() {
    let whole = lockstep_run("rec-full", &[]);
    let dec = lockstep_run("rec-dec", &["--record", "decimate:10"]);
    let kept = records_of(&[dec.path().join("run.mcap")]);
    let all = records_of(&[whole.path().join("run.mcap")]);
    let kept_counts = counts(&kept);
    // Truth ticks 0..=3000: 0, 10, …, 3000 are kept.
    assert_eq!(kept_counts[&Topic::Truth], 301);
    for topic in SAMPLE_LINKS {
        let s = seqs(&kept, topic);
        let want: Vec<u64> = seqs(&all, topic)
            .into_iter()
            .filter(|s| s % 10 == 0)
            .collect();
        assert_eq!(s, want, "{}", topic.name());
    }
    // Every event: as many as the live fold of the same run saw.
    let live = report(dec.path());
    assert_eq!(live["events"]["count"], kept_counts[&Topic::Events]);
    assert!(kept_counts[&Topic::Events] >= 3, "{}", live["events"]);
    let file = RunFile::open(&dec.path().join("run.mcap")).unwrap();
    assert_eq!(file.run_metadata().unwrap()[RECORD_MODE_KEY], "decimate:10");

    // The live report saw every sample: the same as the full run's.
    assert_eq!(index_bits(&live), index_bits(&report(whole.path())));
    assert_eq!(live["samples"]["truth"], 3001);
    // Offline: the decimation is no loss, and the paper indexes are left out, with a note.
    let offline = analyze(&[&dec.path().join("run.mcap")]);
    assert_eq!(offline["samples"]["truth"], 301);
    assert_eq!(offline["dropped"]["truth@monitor"], 0);
    assert_eq!(offline["dropped"]["measurement@monitor"], 0);
    assert_eq!(offline["ticks"], 3001);
    assert!(
        index_bits(&offline).iter().all(Option::is_none),
        "{}",
        offline["metrics"]
    );
    let notes = offline["notes"].to_string();
    assert!(
        notes.contains("decimate:10") && notes.contains("indexes"),
        "{notes}"
    );
}

#[test]
fn a_timing_only_recording_has_a_complete_report_and_hlog() {
    let whole = lockstep_run("rec-full2", &[]);
    let timing = lockstep_run("rec-timing", &["--record", "timing"]);
    let kept = counts(&records_of(&[timing.path().join("run.mcap")]));
    assert_eq!(kept.get(&Topic::Truth), None);
    assert_eq!(kept.get(&Topic::Measurement), None);
    let (live, full) = (report(timing.path()), report(whole.path()));
    assert_eq!(live["events"]["count"], kept[&Topic::Events]);
    assert_eq!(index_bits(&live), index_bits(&full));
    assert!(index_bits(&live).iter().all(Option::is_some));
    // The data links' counts are the run's. The events' are not all: the controller re-sends
    // Ready until the plant starts, more often on a busy machine.
    for link in ["truth", "measurement", "command", "telemetry"] {
        assert_eq!(live["samples"][link], full["samples"][link], "{link}");
    }
    let but_ready = |r: &serde_json::Value| {
        let mut kinds = r["events"]["by_kind"].clone();
        kinds
            .as_object_mut()
            .expect("events by kind")
            .remove("ready");
        kinds
    };
    assert_eq!(but_ready(&live), but_ready(&full));
    assert_eq!(live["ticks"], 3001);
    // Lockstep timing is of the machine, but the counts are the run's.
    for tag in ["round_trip", "controller_exec"] {
        assert_eq!(
            live["timing"][tag]["count"], full["timing"][tag]["count"],
            "{tag}"
        );
    }
    // timing.hlog holds every sample the full run's does.
    let logged = |d: &Path, tag: &str| -> u64 {
        observe::timing::read_log(&d.join("timing.hlog"))
            .expect("timing.hlog reads back")
            .iter()
            .filter(|i| i.tag.as_deref() == Some(tag))
            .map(|i| i.histogram.len())
            .sum()
    };
    for tag in ["round_trip", "controller_exec", "force_age"] {
        let n = logged(timing.path(), tag);
        assert!(n > 2900, "{tag}: {n}");
        assert_eq!(n, logged(whole.path(), tag), "{tag}");
        assert_eq!(live["timing"][tag]["count"], n, "{tag}");
    }
    // The MCAP is far smaller than the full run's.
    let size = |d: &Path| std::fs::metadata(d.join("run.mcap")).unwrap().len();
    assert!(size(timing.path()) * 20 < size(whole.path()));

    // Offline analysis refuses it, saying where the report is.
    let file = timing.path().join("run.mcap").display().to_string();
    let (status, _, stderr) =
        run_with_limit("analyze", monitor_cmd(&["analyze", file.as_str()]), LIMIT);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("timing-only") && stderr.contains("report.json"),
        "{stderr}"
    );
}

/// Starts a long lockstep run split every 1 s, and waits until it writes its third file.
fn start_split_run(prefix: &str, out: &OutDir) -> runtime::ChildGuard {
    let mut cmd = monitor_run(
        prefix,
        out.path(),
        &["--clock", "lockstep", "--duration", "600s", "--split", "1s"],
    );
    cmd.stdout(std::process::Stdio::null());
    cmd.stderr(std::fs::File::create(out.path().join("monitor.err")).unwrap());
    let g = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    // A hang guard, not a timing assertion.
    let t0 = Instant::now();
    while split_files(out.path()).len() < 3 {
        assert!(
            t0.elapsed() < LIMIT,
            "the split run never reached its third file"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    g
}

#[test]
fn a_split_run_stopped_by_sigterm_leaves_every_file_readable() {
    let prefix = unique_prefix("rec-term");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut monitor = start_split_run(&prefix, &out);
    signal(pid_of(&prefix, "monitor run"), "TERM");
    let status = monitor.wait_or_kill(LIMIT).expect("the monitor stops");
    assert_eq!(status.code(), Some(130));
    assert!(wait_no_children(&prefix, LIMIT).is_some());
    let files = split_files(out.path());
    assert!(files.len() >= 3, "{files:?}");
    // Every file, the last one too, is finished: the reader checks each.
    let records = records_of(&files);
    let truth = seqs(&records, Topic::Truth);
    assert!(truth.len() > 2000);
    assert!(truth.iter().enumerate().all(|(i, s)| *s == i as u64));
    let offline = analyze(&[out.path()]);
    assert_eq!(offline, report_as_recorded(out.path()));
    assert_eq!(offline["interrupted"], true);
}

#[test]
fn a_split_run_killed_with_sigkill_leaves_closed_files_readable_and_the_last_recoverable() {
    let prefix = unique_prefix("rec-kill");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut monitor = start_split_run(&prefix, &out);
    signal(pid_of(&prefix, "monitor run"), "KILL");
    assert!(monitor.wait_or_kill(LIMIT).is_some());
    assert!(wait_no_children(&prefix, LIMIT).is_some());
    let files = split_files(out.path());
    // The last file is the one being written when the monitor died, unless it died between
    // closing one file and naming the next (which leaves at most that one's `.tmp`, with no
    // message in it).
    let last = files.last().expect("split files");
    let (open, closed) = match RunFile::open(last) {
        Ok(_) => (None, &files[..]),
        Err(_) => (Some(last), &files[..files.len() - 1]),
    };
    assert!(closed.len() >= 2, "{files:?}");
    let records = records_of(closed);
    let truth = seqs(&records, Topic::Truth);
    assert!(truth.iter().enumerate().all(|(i, s)| *s == i as u64));
    let Some(open) = open else {
        return;
    };
    // The file being written has no end: `monitor recover` finishes it, and its ticks follow
    // on from the closed files'.
    let fixed = out.path().join("fixed.mcap");
    let (o, f) = (open.display().to_string(), fixed.display().to_string());
    let (status, _, stderr) = run_with_limit(
        "recover",
        monitor_cmd(&["recover", o.as_str(), f.as_str()]),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let rest = seqs(&records_of(&[fixed]), Topic::Truth);
    if let Some(first) = rest.first() {
        assert_eq!(*first, truth.len() as u64);
    }
    assert!(rest.windows(2).all(|w| w[1] == w[0] + 1));
}
