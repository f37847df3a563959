//! Every kind of MCAP file the project writes opens in the standard readers, with their CRC
//! checks on, and decodes to the same values as our reader: the Python `mcap` package (with
//! `mcap-ros2-support`) and Foxglove's (`@mcap/core` with `@foxglove/rosmsg2-serialization`),
//! through `scripts/readers/check_mcap.py` and `check-mcap.mjs`. Every field of every topic must
//! be a number (or the events' text), so Foxglove plots it by its message path.
//!
//! The files: a lockstep run (with faults and a stall), a real-time run, and a file rebuilt by
//! `monitor recover` from a copy of the lockstep run cut in the middle of a chunk.
//!
//! The readers are not part of a fresh clone, so both tests are `#[ignore]`d: `cargo test
//! --workspace` lists them as ignored, with the reason, instead of passing them. `.ci/run`
//! installs both readers (`pip install --target target/ci-tools/python -r
//! scripts/readers/requirements.txt`, `npm ci --prefix scripts/readers`) and runs them with
//! `cargo test -p hil-tests --test standard_readers -- --ignored`, where a reader that is missing
//! fails the test with what to install.

use hil_tests::{OutDir, monitor_cmd, monitor_run, run_with_limit, unique_prefix, workspace};
use record::{Record, RunFile, Topic};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

/// The Python reader's command, or why it cannot run.
fn python() -> Result<Command, String> {
    let site = workspace().join("target/ci-tools/python");
    let mut probe = Command::new("python3");
    probe
        .env("PYTHONPATH", &site)
        .args(["-c", "import mcap, mcap_ros2"]);
    match probe.output() {
        Ok(o) if o.status.success() => {
            let mut c = Command::new("python3");
            c.env("PYTHONPATH", &site)
                .arg(workspace().join("scripts/readers/check_mcap.py"));
            Ok(c)
        }
        Ok(o) => Err(format!(
            "python3 has no `mcap`/`mcap-ros2-support` ({}); install them with `pip install \
             --target target/ci-tools/python -r scripts/readers/requirements.txt`",
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Err(e) => Err(format!("no python3 ({e})")),
    }
}

/// The Foxglove reader's command, or why it cannot run.
fn node() -> Result<Command, String> {
    let dir = workspace().join("scripts/readers");
    if !dir.join("node_modules/@mcap/core").exists() {
        return Err(
            "scripts/readers/node_modules has no @mcap/core; install it with `npm ci --prefix \
             scripts/readers`"
                .to_owned(),
        );
    }
    match Command::new("node").arg("--version").output() {
        Ok(o) if o.status.success() => {
            let mut c = Command::new("node");
            c.arg(dir.join("check-mcap.mjs"));
            Ok(c)
        }
        Ok(_) | Err(_) => Err("no node".to_owned()),
    }
}

/// The two readers, by name.
const READERS: [&str; 2] = ["python mcap", "foxglove @mcap/core"];

/// A reader's command; a reader that is missing fails the test that asked for it (`--ignored`),
/// with what to install.
fn reader(name: &str) -> Command {
    let found = match name {
        "python mcap" => python(),
        _ => node(),
    };
    found.unwrap_or_else(|why| panic!("the {name} reader is missing: {why}"))
}

/// Runs a reader on `file`; its JSON.
fn read_with(mut reader: Command, file: &Path) -> serde_json::Value {
    let o = reader.arg(file).output().expect("the reader starts");
    assert!(
        o.status.success(),
        "{} refused {}: {}",
        reader.get_program().display(),
        file.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("the reader prints JSON")
}

/// What a standard reader found must be what ours finds.
fn same_as_ours(file: &Path, theirs: &serde_json::Value, provenance: bool) {
    let f = RunFile::open(file).expect("our reader opens it");
    let records = f.read_all().expect("our reader reads it");
    let reader = theirs["reader"].as_str().unwrap_or("?");
    for topic in Topic::ALL {
        let ours = records.iter().filter(|r| r.topic() == topic).count() as u64;
        let n = theirs["counts"][topic.name()].as_u64().unwrap_or(0);
        assert_eq!(n, ours, "{reader}: {} messages on {}", n, topic.name());
        if ours > 0 {
            // Foxglove's message paths are our columns, every one a number (or the text).
            let paths: Vec<String> = theirs["fields"][topic.name()]
                .as_array()
                .expect("fields")
                .iter()
                .map(|p| p.as_str().unwrap().to_owned())
                .collect();
            let columns: Vec<String> = topic
                .columns()
                .iter()
                .map(|c| format!(".{}", c.name))
                .collect();
            assert_eq!(
                paths,
                columns,
                "{reader}: message paths of {}",
                topic.name()
            );
        }
    }
    // The same values, bit for bit, in the first measurement and event.
    let Some(Record::Measurement(m, _)) = records.iter().find(|r| r.topic() == Topic::Measurement)
    else {
        panic!("no measurement");
    };
    let x: Vec<u64> = theirs["first"]["/measurement"]["x"]
        .as_array()
        .expect("x")
        .iter()
        .map(|v| v.as_f64().expect("a number").to_bits())
        .collect();
    assert_eq!(
        x,
        m.x.map(f64::to_bits),
        "{reader}: the first measurement's x"
    );
    let Some(Record::Event(e, _)) = records.iter().find(|r| r.topic() == Topic::Events) else {
        panic!("no event");
    };
    assert_eq!(theirs["first"]["/events"]["text"], e.text_str(), "{reader}");
    assert_eq!(
        theirs["attachments"],
        serde_json::json!(["scenario.toml"]),
        "{reader}"
    );
    let metadata = if provenance {
        serde_json::json!(["provenance", "run"])
    } else {
        serde_json::json!(["run"])
    };
    assert_eq!(theirs["metadata"], metadata, "{reader}");
}

fn run(test: &str, args: &[&str]) -> OutDir {
    let prefix = unique_prefix(test);
    let out = OutDir::new(&prefix);
    let (status, _, stderr) = run_with_limit(test, monitor_run(&prefix, out.path(), args), LIMIT);
    assert!(status.success(), "{stderr}");
    out
}

#[test]
#[ignore = "needs the Python and Foxglove MCAP readers (see the file's doc): \
            cargo test -p hil-tests --test standard_readers -- --ignored"]
fn every_file_the_project_writes_opens_in_the_python_and_foxglove_readers() {
    for name in READERS {
        drop(reader(name));
    }
    let lockstep = run(
        "readers-lockstep",
        &[
            "--clock",
            "lockstep",
            "--duration",
            "4s",
            "--noise-angle",
            "1e-3",
            "--stall-at",
            "1500",
            "--stall-ticks",
            "10",
        ],
    );
    let realtime = run("readers-realtime", &["--duration", "1s"]);
    // A copy of the lockstep file cut in the middle of its last chunk, recovered.
    let whole = std::fs::read(lockstep.path().join("run.mcap")).unwrap();
    let cut = lockstep.path().join("cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() * 3 / 4]).unwrap();
    let fixed = lockstep.path().join("fixed.mcap");
    let (status, _, stderr) = run_with_limit(
        "recover",
        monitor_cmd(&[
            "recover".to_owned(),
            cut.display().to_string(),
            fixed.display().to_string(),
        ]),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let files = [
        (lockstep.path().join("run.mcap"), true),
        (realtime.path().join("run.mcap"), true),
        (fixed, false),
    ];
    for name in READERS {
        for (file, provenance) in &files {
            let theirs = read_with(reader(name), file);
            same_as_ours(file, &theirs, *provenance);
        }
    }
}

#[test]
#[ignore = "needs the Python and Foxglove MCAP readers (see the file's doc): \
            cargo test -p hil-tests --test standard_readers -- --ignored"]
fn the_standard_readers_refuse_a_flipped_bit_in_a_chunk_as_ours_does() {
    for name in READERS {
        drop(reader(name));
    }
    let run = run("readers-crc", &["--clock", "lockstep", "--duration", "3s"]);
    let path = run.path().join("run.mcap");
    let mut bytes = std::fs::read(&path).unwrap();
    // The middle of the largest chunk's compressed records (walking the records from the start:
    // opcode, u64 length, body; 0x06 is a chunk).
    let (mut at, mut best) = (8_usize, (0_usize, 0_usize));
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 && len > best.1 {
            best = (at, len);
        }
        if bytes[at] == 0x0f {
            break; // DataEnd
        }
        at += 9 + len;
    }
    assert!(best.1 > 1000, "no chunk found");
    bytes[best.0 + 9 + best.1 / 2] ^= 0x10;
    let bad = run.path().join("flipped.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let ours = RunFile::open(&bad).and_then(|f| f.for_each(|_| {}));
    assert!(ours.is_err(), "our reader took a flipped bit");
    for name in READERS {
        let o = reader(name).arg(&bad).output().unwrap();
        assert!(!o.status.success(), "{name} took a flipped bit in a chunk");
    }
}
