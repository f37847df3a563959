//! The monitor's command line, run as a user would. (These tests also make
//! `cargo test --workspace` build the `monitor` binary that the end-to-end
//! tests in `tests/` start.)

use std::process::Command;

fn monitor() -> Command {
    Command::new(env!("CARGO_BIN_EXE_monitor"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("monitor-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn paper_json_is_clean_and_has_the_nine_runs() {
    let out = tmp("paper");
    let o = monitor()
        .args(["paper", "--json", "--no-figures", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is only JSON");
    let runs = v.as_array().expect("an array");
    assert_eq!(runs.len(), 9);
    for r in runs {
        for k in [
            "controller",
            "case",
            "iae_x1",
            "iae_x3",
            "eci",
            "aice_100ms",
            "aice_1ms",
            "max_abs_u",
            "peak_cart_error",
            "stable",
        ] {
            assert!(r.get(k).is_some(), "missing {k} in {r}");
        }
    }
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("paper.json")).unwrap()).unwrap();
    assert_eq!(on_disk, v);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn baseline_counts_every_tick() {
    let o = monitor()
        .args(["baseline", "--duration", "300ms", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is only JSON");
    assert_eq!(v["ticks"].as_u64(), Some(300));
    assert_eq!(v["lateness"]["count"].as_u64(), Some(300));
}

#[test]
fn bad_options_exit_2_with_a_message() {
    let o = monitor().args(["run", "--case", "4"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--case"));
    let o = monitor()
        .args(["run", "--noise-angle", "-1", "--out"])
        .arg(tmp("bad"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("faults.noise.std[0] = -1: must be >= 0"),
        "{err}"
    );
}

#[test]
fn missing_children_are_reported_before_anything_is_written() {
    let out = tmp("nobins");
    let run_dir = out.join("run");
    let o = monitor()
        .args(["run", "--duration", "1s", "--bin-dir"])
        .arg(out.join("no-such-dir"))
        .arg("--out")
        .arg(&run_dir)
        .output()
        .unwrap();
    // A --bin-dir without the binaries is bad input (exit 2), as every missing input file is.
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("plant-proc not found") && err.contains("cargo build --release --workspace"),
        "{err}"
    );
    assert!(
        !run_dir.exists(),
        "nothing is written when the children cannot be started"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Ticks in [`recording`]: enough for several chunks.
const TICKS: u64 = 9000;

/// A small finished recording of a real scenario, written by the recorder.
fn recording(dir: &std::path::Path) -> std::path::PathBuf {
    use record::{Record, Recorder, RunMetadata, WhenFull};
    let s = common::scenario::Scenario::paper(2, common::control::ControllerKind::Hrntsmc).unwrap();
    let path = dir.join("run.mcap");
    let meta = RunMetadata::from([("clock".to_owned(), "lockstep".to_owned())]);
    let mut rec = Recorder::create(&path, meta, &s.to_toml_string(), WhenFull::Wait).unwrap();
    for k in 0..TICKS {
        let t = link::PlantTruth {
            seq: k,
            t_ns: k * 1_000_000,
            stamp_ns: 1_000 + k * 1_000_000,
            x: [0.1 * (k as f64 * 1e-3).cos(), 0.0, 0.01, 0.0],
            ..link::PlantTruth::default()
        };
        let m = link::Measurement {
            seq: k,
            t_ns: k * 1_000_000,
            stamp_ns: t.stamp_ns,
            x: t.x,
            valid: 0b1111,
            skipped: 0,
            skipped_total: 0,
        };
        assert!(rec.push(Record::Measurement(m, t.stamp_ns + 10)));
        assert!(rec.push(Record::Truth(t, t.stamp_ns + 20)));
    }
    let mut e = link::RunEvent::new(link::RunEventKind::Start, "case2-hrntsmc");
    e.code = link::protocol::Sender::Plant.code();
    assert!(rec.push(Record::Event(e, 5)));
    rec.finish().unwrap();
    path
}

#[test]
fn offline_commands_refuse_bad_files_with_exit_2_and_a_clear_message() {
    let dir = tmp("bad-files");
    let good = recording(&dir);
    let bytes = std::fs::read(&good).unwrap();
    let write = |name: &str, b: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, b).unwrap();
        p
    };
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 3] ^= 0x20;
    let mut footer = bytes.clone();
    let n = footer.len();
    footer[n - 37 + 7] ^= 0x10; // the footer's length field
    let random: Vec<u8> = (0..4096_u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 11) as u8)
        .collect();
    let cases = [
        (write("empty.mcap", b""), "is empty"),
        (write("random.mcap", &random), "is not an MCAP file"),
        (
            write("cut.mcap", &bytes[..bytes.len() / 2]),
            "monitor recover",
        ),
        (write("flipped.mcap", &flipped), "run.mcap"),
        (write("footer.mcap", &footer), "footer record is malformed"),
        // A run directory is read (its run.mcap, or its split files); one without either is
        // refused.
        (
            {
                let empty = dir.join("empty-dir");
                std::fs::create_dir_all(&empty).unwrap();
                empty
            },
            "is a directory",
        ),
        (dir.join("missing.mcap"), "No such file"),
    ];
    let out = dir.join("out");
    for (file, expect) in &cases {
        let f = file.display().to_string();
        let o_s = out.display().to_string();
        let commands: [Vec<&str>; 6] = [
            vec!["analyze", &f],
            vec!["compare", &f, &f],
            vec!["replay", &f],
            vec!["plot", &f, "--out", &o_s],
            vec!["export", &f, "--csv", &o_s],
            vec!["recover", &f, "ignored.mcap"],
        ];
        for args in commands {
            if args[0] == "recover" && !expect.contains("directory") && !expect.contains("No such")
            {
                continue; // recover takes damaged files: tested below
            }
            let o = monitor().args(&args).output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
            assert!(err.starts_with("monitor: error: "), "{args:?}: {err}");
            let expect = if *expect == "run.mcap" {
                "chunk"
            } else {
                expect
            };
            assert!(err.contains(expect), "{args:?}: {err}");
            assert!(!err.contains("panicked"), "{args:?}: {err}");
        }
    }
    // A window that ends before it starts is bad input too.
    let g = good.display().to_string();
    let o = monitor()
        .args(["analyze", &g, "--from", "5", "--to", "2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--from 5 s is after --to 2 s"));
    // The good file analyses, as JSON only on stdout.
    let o = monitor().args(["analyze", &g, "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("only JSON");
    assert_eq!(v["ticks"].as_u64(), Some(TICKS));
    assert_eq!(v["events"]["by_kind"]["start"].as_u64(), Some(1));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `good` rewritten by the `mcap` crate's own writer with each channel passed through `keep`
/// (which may rename its schema, or drop the channel: `None`). Metadata and attachments are
/// copied.
fn rewritten(
    good: &std::path::Path,
    out: &std::path::Path,
    keep: impl Fn(&mcap::Channel) -> Option<std::sync::Arc<mcap::Channel<'static>>>,
) {
    let bytes = std::fs::read(good).unwrap();
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(out).unwrap())).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut ids: Vec<u16> = summary.channels.keys().copied().collect();
    ids.sort_unstable();
    let mut new_id = std::collections::HashMap::new();
    for id in ids {
        let Some(c) = keep(&summary.channels[&id]) else {
            continue;
        };
        let s = c.schema.as_ref().expect("our channels have schemas");
        let schema = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
        let channel = w
            .add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
            .unwrap();
        new_id.insert(id, channel);
    }
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if let Some(&channel_id) = new_id.get(&m.channel.id) {
            let header = mcap::records::MessageHeader {
                channel_id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            };
            w.write_to_known_channel(&header, &m.data).unwrap();
        }
    }
    for index in &summary.attachment_indexes {
        w.attach(&mcap::read::attachment(&bytes, index).unwrap())
            .unwrap();
    }
    for index in &summary.metadata_indexes {
        w.write_metadata(&mcap::read::metadata(&bytes, index).unwrap())
            .unwrap();
    }
    w.finish().unwrap();
}

/// An owned copy of a channel, with its schema renamed by `rename`.
fn owned(
    c: &mcap::Channel,
    rename: impl Fn(&str) -> String,
) -> std::sync::Arc<mcap::Channel<'static>> {
    std::sync::Arc::new(mcap::Channel {
        id: c.id,
        topic: c.topic.clone(),
        schema: c.schema.as_ref().map(|s| {
            std::sync::Arc::new(mcap::Schema {
                id: s.id,
                name: rename(&s.name),
                encoding: s.encoding.clone(),
                data: std::borrow::Cow::Owned(s.data.to_vec()),
            })
        }),
        message_encoding: c.message_encoding.clone(),
        metadata: c.metadata.clone(),
    })
}

#[test]
fn another_programs_file_a_missing_channel_and_an_unknown_schema_are_refused_by_name() {
    let dir = tmp("foreign");
    let good = recording(&dir);
    // Another program's file: JSON on a channel of its own.
    let other = dir.join("other.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&other).unwrap(),
        ))
        .unwrap();
        let schema = w
            .add_schema("Foo", "jsonschema", br#"{"type":"object"}"#)
            .unwrap();
        let ch = w
            .add_channel(schema, "/foo", "json", &std::collections::BTreeMap::new())
            .unwrap();
        for i in 0..100_u32 {
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i,
                log_time: u64::from(i),
                publish_time: u64::from(i),
            };
            w.write_to_known_channel(&header, format!("{{\"a\":{i}}}").as_bytes())
                .unwrap();
        }
        w.finish().unwrap();
    }
    // Our file without its /truth channel.
    let no_truth = dir.join("no-truth.mcap");
    rewritten(&good, &no_truth, |c| {
        (c.topic != "/truth").then(|| owned(c, str::to_owned))
    });
    // Our file with the measurement's schema renamed (another build's, or another program's).
    let renamed = dir.join("renamed.mcap");
    rewritten(&good, &renamed, |c| {
        Some(owned(c, |n| {
            if n.ends_with("Measurement") {
                format!("{n}9")
            } else {
                n.to_owned()
            }
        }))
    });
    // The copy with nothing changed still reads: the refusals are about what was changed.
    let same = dir.join("same.mcap");
    rewritten(&good, &same, |c| Some(owned(c, str::to_owned)));
    let o = monitor().arg("analyze").arg(&same).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cases = [
        (&other, "is not a pendulum-hil recording"),
        (&no_truth, "has no /truth channel"),
        (&renamed, "schema pendulum_hil/msg/Measurement9"),
    ];
    for (file, expect) in cases {
        for command in ["analyze", "replay", "export"] {
            let mut c = monitor();
            c.arg(command).arg(file);
            if command == "export" {
                c.arg("--csv").arg(dir.join("csv"));
            }
            let o = c.output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(
                o.status.code(),
                Some(2),
                "{command} {}: {err}",
                file.display()
            );
            assert!(err.contains(expect), "{command} {}: {err}", file.display());
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn recover_rebuilds_a_cut_file_and_refuses_to_overwrite() {
    let dir = tmp("recover");
    let good = recording(&dir);
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let fixed = dir.join("fixed.mcap");
    let o = monitor()
        .arg("recover")
        .arg(&cut)
        .arg(&fixed)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.starts_with("kept ") && out.contains("dropped the last"),
        "{out}"
    );
    let counts = record::read_counts(&fixed).unwrap();
    assert!(counts["/truth"] > 0 && counts["/truth"] < TICKS);
    // The output exists now: refused, and the input is never the output.
    let o = monitor()
        .arg("recover")
        .arg(&cut)
        .arg(&fixed)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("exists"));
    let o = monitor()
        .arg("recover")
        .arg(&cut)
        .arg(&cut)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    // A finished file recovers to an equal one.
    let again = dir.join("again.mcap");
    let o = monitor()
        .arg("recover")
        .arg(&good)
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("data section was complete"));
    assert_eq!(
        record::read_records(&again).unwrap(),
        record::read_records(&good).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
