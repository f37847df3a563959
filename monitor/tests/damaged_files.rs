//! Damaged recordings against the reader, with bounded memory: random bit flips anywhere in a
//! file, and truncations at (and around) every record boundary of its data section. The reader
//! must return an error or exactly the original data; it must never panic, abort or allocate
//! past the limit. The process runs under an address-space limit of 4 GiB (set with
//! `prlimit` on itself), so an allocation sized by a damaged length field (the 4.5 PB one that
//! aborted the old reader, or a 4 GiB string) fails the test instead of passing unnoticed.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use link::{ForceCommand, Measurement, PlantTruth, RunEvent, RunEventKind, Telemetry};
use proptest::prelude::*;
use record::{Item, ReadError, Record, Recorder, RunFile, RunMetadata, WhenFull, scan};

/// The address-space limit of this test process [bytes].
const MEMORY_LIMIT: u64 = 4 << 30;

/// A finished recording of several chunks, its bytes and records.
struct Base {
    dir: PathBuf,
    bytes: Vec<u8>,
    records: Vec<Record>,
    /// Byte offsets of the data section's records (opcode, u64 length, body), and of its end.
    boundaries: Vec<usize>,
    /// The messages a scan of it finds.
    scanned: Vec<(u16, u64, Vec<u8>)>,
}

fn limit_memory() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        let pid = std::process::id().to_string();
        let limit = MEMORY_LIMIT.to_string();
        let ok = std::process::Command::new("prlimit")
            .args(["--pid", &pid, &format!("--as={limit}:{limit}")])
            .status()
            .is_ok_and(|s| s.success());
        assert!(
            ok,
            "prlimit (util-linux) could not limit this test's memory"
        );
    });
}

/// Awkward but plausible values, different for every record.
fn v(i: u64, k: u64) -> f64 {
    ((i * 7 + k) as f64 * 0.001).sin() * (1.0 + k as f64)
}

fn records(n: u64) -> Vec<Record> {
    let mut out = Vec::new();
    for i in 0..n {
        let t = 9_000_000_000 + i * 1_000_000;
        let m = Measurement {
            seq: i,
            t_ns: i * 1_000_000,
            stamp_ns: t,
            x: [v(i, 0), v(i, 1), v(i, 2), v(i, 3)],
            valid: 0b1111,
            skipped: 0,
            skipped_total: 0,
        };
        let truth = PlantTruth {
            seq: i,
            t_ns: i * 1_000_000,
            stamp_ns: t + 3,
            x: [v(i, 4), v(i, 5), v(i, 6), v(i, 7)],
            sensed: m.x,
            valid: 0b1111,
            n1: v(i, 8),
            n2: v(i, 9),
            u_applied: v(i, 10),
            command_seq: i.saturating_sub(1),
            round_trip_ns: 60_000 + i % 977,
            ..PlantTruth::default()
        };
        let c = ForceCommand {
            seq: i,
            answers_seq: i,
            t_ns: i * 1_000_000,
            u: v(i, 11),
            u_unsat: v(i, 12),
            recv_stamp_ns: t + 10_000,
            send_stamp_ns: t + 20_000,
            ..ForceCommand::default()
        };
        let tel = Telemetry {
            seq: i,
            answers_seq: i,
            t_ns: i * 1_000_000,
            s1: v(i, 13),
            n1_hat: v(i, 14),
            x_hat: [v(i, 15), v(i, 16), v(i, 17), v(i, 18)],
            exec_ns: 15_000 + i % 131,
            ..Telemetry::default()
        };
        out.push(Record::Measurement(m, t + 50_000));
        out.push(Record::Truth(truth, t + 51_000));
        out.push(Record::Command(c, t + 52_000));
        out.push(Record::Telemetry(tel, t + 53_000));
        if i % 1000 == 0 {
            let mut e = RunEvent::new(RunEventKind::MissedCycles, &format!("tick {i}"));
            e.seq = i / 1000;
            out.push(Record::Event(e, t + 54_000));
        }
    }
    out
}

fn base() -> &'static Base {
    static BASE: OnceLock<Base> = OnceLock::new();
    BASE.get_or_init(|| {
        limit_memory();
        let dir = std::env::temp_dir().join(format!("pendulum-hil-damaged-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("base.mcap");
        let written = records(6000);
        let meta = RunMetadata::from([("clock".to_owned(), "lockstep".to_owned())]);
        let mut rec =
            Recorder::create(&path, meta, "name = \"damaged\"\n", WhenFull::Wait).unwrap();
        for r in &written {
            assert!(rec.push(*r));
        }
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let records = RunFile::open(&path).unwrap().read_all().unwrap();
        assert_eq!(records.len(), written.len());
        let mut boundaries = Vec::new();
        let mut at = 8;
        while at + 9 <= bytes.len() {
            boundaries.push(at);
            let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
            at += 9 + len;
            if bytes[boundaries[boundaries.len() - 1]] == 0x0f {
                break; // DataEnd: the summary follows
            }
        }
        boundaries.push(at);
        let chunks = boundaries
            .iter()
            .filter(|&&b| bytes.get(b) == Some(&0x06))
            .count();
        assert!(
            chunks >= 3,
            "{chunks} chunks: the base file should have several"
        );
        let scanned = scanned(&path);
        Base {
            dir,
            bytes,
            records,
            boundaries,
            scanned,
        }
    })
}

/// Bit-level equality of two record lists (the CDR encoding holds every bit of a payload).
fn same(a: &[Record], b: &[Record]) -> bool {
    let enc = |r: &Record| {
        let mut out = Vec::new();
        r.encode_into(&mut out);
        (r.topic(), r.log_time_ns(), out)
    };
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| enc(x) == enc(y))
}

fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let p = base().dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Reads `path` as a user would; `Ok` only with every record.
fn read(path: &Path) -> Result<Vec<Record>, ReadError> {
    let f = RunFile::open(path)?;
    // Metadata and the scenario too: they are parsed from bytes no CRC has checked yet.
    let _ = f.run_metadata()?;
    let _ = f.scenario_toml()?;
    f.read_all()
}

/// The messages a scan finds, in order.
fn scanned(path: &Path) -> Vec<(u16, u64, Vec<u8>)> {
    let mut out = Vec::new();
    let _ = scan(path, |item| {
        if let Item::Message {
            channel,
            log_time,
            data,
            ..
        } = item
        {
            out.push((channel, log_time, data.to_vec()));
        }
    });
    out
}

/// A copy of the base file, to flip bytes of in place (one byte written per case, then put
/// back).
fn flip_file() -> &'static (PathBuf, std::fs::File) {
    static FILE: OnceLock<(PathBuf, std::fs::File)> = OnceLock::new();
    FILE.get_or_init(|| {
        let path = write("flip.mcap", &base().bytes);
        let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        (path, f)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn a_bit_flipped_anywhere_is_an_error_or_the_same_data(at in any::<usize>(), bit in 0_u8..8) {
        use std::os::unix::fs::FileExt;
        let b = base();
        let (path, file) = flip_file();
        let at = at % b.bytes.len();
        file.write_all_at(&[b.bytes[at] ^ (1 << bit)], at as u64).unwrap();
        let result = read(path);
        // The linear scan (recover's) never aborts either, and finds no more than there is.
        let found = scanned(path);
        file.write_all_at(&b.bytes[at..=at], at as u64).unwrap();
        match result {
            Ok(records) => prop_assert!(same(&records, &b.records), "byte {at} bit {bit}: wrong data"),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        prop_assert!(found.len() <= b.scanned.len());
    }
}

#[test]
fn every_byte_of_the_index_and_the_file_ends_flipped_is_an_error_or_the_same_data() {
    use std::os::unix::fs::FileExt;
    let b = base();
    let data_end = *b.boundaries.last().unwrap();
    // The summary, the footer and the end magic, every byte; the start (magic, header, run
    // metadata, attachment, schemas), every 23rd byte.
    let targets: Vec<usize> = (data_end - 13..b.bytes.len())
        .chain((0..b.boundaries[4].min(3000)).step_by(23))
        .collect();
    let path = write("index.mcap", &b.bytes);
    let file = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
    for at in targets {
        let flipped = b.bytes[at] ^ (1 << (at % 8));
        file.write_all_at(&[flipped], at as u64).unwrap();
        if let Ok(records) = read(&path) {
            assert!(same(&records, &b.records), "byte {at}: wrong data");
        }
        file.write_all_at(&b.bytes[at..=at], at as u64).unwrap();
    }
}

#[test]
fn a_file_cut_at_or_around_any_record_boundary_is_refused_and_scans_to_a_prefix() {
    let b = base();
    let whole = &b.scanned;
    let chunk_starts: Vec<usize> = b
        .boundaries
        .iter()
        .copied()
        .filter(|&o| b.bytes.get(o) == Some(&0x06))
        .collect();
    let mut cuts: Vec<usize> = Vec::new();
    for &o in &b.boundaries {
        cuts.extend([o, o + 1, o + 9]);
    }
    for &o in &chunk_starts {
        cuts.extend([o.saturating_sub(1), o + 100]);
    }
    cuts.extend([0, 1, 7, 8, b.bytes.len() - 1, b.bytes.len() - 8]);
    cuts.retain(|&c| c < b.bytes.len());
    cuts.sort_unstable();
    cuts.dedup();
    let mut kept = std::collections::BTreeMap::new();
    for cut in cuts {
        let path = write("cut.mcap", &b.bytes[..cut]);
        let err = read(&path).expect_err("a cut file has no footer");
        assert!(
            matches!(
                err,
                ReadError::Unfinished { .. } | ReadError::NotARecording { .. }
            ),
            "cut at {cut}: {err}"
        );
        // The scan keeps a prefix of the whole.
        let found = scanned(&path);
        assert_eq!(found[..], whole[..found.len()], "cut at {cut}");
        kept.insert(cut, found.len());
    }
    // Monotone in the cut, and every complete chunk is kept: a chunk torn 100 bytes in adds
    // nothing, a cut just before the next chunk (its message indexes torn) keeps all of it.
    let mut last = 0;
    for (&cut, &n) in &kept {
        assert!(
            n >= last,
            "cut at {cut} keeps {n}, fewer than {last} before"
        );
        last = n;
    }
    for pair in chunk_starts.windows(2) {
        let (this, next) = (pair[0], pair[1]);
        assert_eq!(kept[&(this + 100)], kept[&this], "chunk at {this} torn");
        assert!(kept[&(next - 1)] >= kept[&this], "chunk at {this}");
        assert_eq!(kept[&(next - 1)], kept[&next], "chunk at {this} complete");
    }
    assert!(kept[chunk_starts.last().unwrap()] < whole.len());
}

#[test]
fn random_bytes_and_empty_files_are_errors() {
    let b = base();
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut random = vec![0_u8; 100_000];
    for byte in &mut random {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        *byte = x as u8;
    }
    assert!(read(&write("random.mcap", &random)).is_err());
    // The MCAP magic and then noise.
    random[..8].copy_from_slice(&b.bytes[..8]);
    assert!(read(&write("noise.mcap", &random)).is_err());
    let _ = scanned(&write("noise2.mcap", &random));
    assert!(read(&write("empty.mcap", &[])).is_err());
    assert!(read(&b.dir).is_err());
}

#[test]
fn the_memory_limit_is_in_force() {
    base();
    // What a damaged length field would ask for fails here instead of succeeding quietly.
    let mut v: Vec<u8> = Vec::new();
    assert!(v.try_reserve_exact(MEMORY_LIMIT as usize).is_err());
    assert!(v.try_reserve_exact(1 << 20).is_ok());
}

/// A finished recording of a real scenario, uncompressed as a lockstep run writes it: the
/// [`records`] of `ticks` ticks (a truth stamped 3 ns after its measurement, a command and a
/// telemetry sample answering it), which the analysis joins.
fn analysable(path: &Path, ticks: u64) {
    use common::control::ControllerKind;
    use common::scenario::Scenario;
    use record::Chunks;
    let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
    let meta = RunMetadata::from([("clock".to_owned(), "lockstep".to_owned())]);
    let _ = std::fs::remove_file(path);
    let mut rec = Recorder::create_for_run(
        path,
        meta,
        &s.to_toml_string(),
        &[],
        WhenFull::Wait,
        None,
        Chunks::None,
    )
    .unwrap();
    for r in records(ticks) {
        assert!(rec.push(r));
    }
    rec.finish().unwrap();
}

/// The byte offsets of the records of the data section of `bytes` (from the first after the
/// magic up to and including the `DataEnd` record).
fn data_records(bytes: &[u8]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        out.push(at);
        if bytes[at] == 0x0f {
            break;
        }
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        at += 9 + len;
    }
    out
}

#[test]
fn zeroed_crcs_in_a_file_of_ours_and_the_gaps_of_a_flipped_bit_are_stated_by_the_report() {
    let dir = &base().dir;
    let path = dir.join("zeroed.mcap");
    analysable(&path, 6000);
    let intact = std::fs::read(&path).unwrap();
    let report_of = |bytes: &[u8]| -> (serde_json::Value, Option<i32>, String) {
        std::fs::write(&path, bytes).unwrap();
        let (report, _) = observe::analyze::RecordedRun::open(&path)
            .unwrap()
            .report(observe::analysis::Window::default())
            .unwrap();
        let json: serde_json::Value = serde_json::from_str(&report.json().unwrap()).unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_monitor"))
            .arg("analyze")
            .arg(&path)
            .output()
            .unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        (json, o.status.code(), text)
    };
    // Intact: nothing to say, exit 0.
    let (v, code, text) = report_of(&intact);
    assert_eq!(code, Some(0), "{text}");
    assert!(v.get("integrity").is_none(), "{v}");
    assert!(v.get("sequence_gaps").is_none(), "{v}");
    assert_eq!(v["leso"]["samples"], 6000);

    // Every chunk's CRC and the data section's zeroed, as no file of ours is written.
    let mut zeroed = intact.clone();
    let offsets = data_records(&intact);
    let chunks: Vec<usize> = offsets
        .iter()
        .copied()
        .filter(|&o| intact[o] == 0x06)
        .collect();
    assert!(chunks.len() >= 3, "{} chunks", chunks.len());
    for &c in &chunks {
        // Opcode and length, then start and end time and the uncompressed size: the CRC.
        zeroed[c + 9 + 24..c + 9 + 28].fill(0);
    }
    let data_end = *offsets.last().unwrap();
    assert_eq!(intact[data_end], 0x0f);
    zeroed[data_end + 9..data_end + 13].fill(0);
    let (v, code, text) = report_of(&zeroed);
    println!("zeroed CRCs:\n{text}");
    let integrity = v["integrity"].as_array().expect("an integrity finding");
    let said = integrity
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect::<Vec<_>>()
        .join(" ");
    assert!(
        said.contains(&format!("{} of {} chunks", chunks.len(), chunks.len()))
            && said.contains("data section")
            && said.contains("zero"),
        "{said}"
    );
    assert!(text.contains("INTEGRITY"), "{text}");
    assert_eq!(
        code,
        Some(2),
        "a file of ours altered after it was written: {text}"
    );
    assert!(v.get("sequence_gaps").is_none(), "{v}");

    // And one bit flipped in the sequence number of the truth of tick 3000: nothing checks it
    // now, so it is read as data, and the gaps it makes are stated, on its link.
    let k: u64 = 3000;
    let mut pattern = record::CDR_LE_HEADER.to_vec();
    pattern.extend(k.to_le_bytes());
    pattern.extend((k * 1_000_000).to_le_bytes());
    pattern.extend((9_000_000_000 + k * 1_000_000 + 3).to_le_bytes());
    let at = zeroed
        .windows(pattern.len())
        .position(|w| w == pattern.as_slice())
        .expect("the truth of tick 3000");
    zeroed[at + 4 + 5] ^= 1; // bit 40 of its seq
    let (v, code, text) = report_of(&zeroed);
    println!("zeroed CRCs and a flipped bit:\n{text}");
    assert_eq!(code, Some(2), "{text}");
    assert!(
        v["integrity"].as_array().is_some_and(|a| !a.is_empty()),
        "{v}"
    );
    let truth = &v["sequence_gaps"]["truth"];
    assert!(truth["lost"].as_u64().unwrap() >= 1 << 40, "{v}");
    assert_eq!(truth["out_of_order"].as_u64(), Some(6000 - k - 1), "{v}");
    assert!(v["sequence_gaps"].get("telemetry").is_none(), "{v}");
    assert!(text.contains("SEQUENCE GAPS"), "{text}");
}
