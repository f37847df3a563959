//! What a run writes to MCAP: [`RecordMode`] (full, decimated, timing only) and the file
//! rotation of `--split`, with their command-line options ([`RecordArgs`]). Only what is
//! *written* changes: the live analysis, the timing log and the drop counts see every sample in
//! every mode.

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::{Record, RunMetadata};

/// Run metadata key naming the recording mode (`full`, `decimate:N`, `timing`).
pub const RECORD_MODE_KEY: &str = "record_mode";

/// The metadata key of a run whose plant and controller ran on another host than the monitor
/// (`monitor run --remote`): the rig box's endpoint. Its fold leaves out the timers that
/// compare the two hosts' clocks.
pub const REMOTE_KEY: &str = "remote";
/// Run metadata key of the rotation period in plant time [s], only in split recordings.
pub const SPLIT_KEY: &str = "split_s";
/// Run metadata key of a split file's index (0, 1, …), only in split recordings.
pub const FILE_INDEX_KEY: &str = "file_index";

/// Which samples a run writes to MCAP. Events are always written in full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RecordMode {
    /// Every sample of every link.
    #[default]
    Full,
    /// On `/measurement`, `/truth`, `/command` and `/telemetry`, only samples whose own `seq`
    /// is a multiple of N (N ≥ 2); every event.
    Decimate(u64),
    /// No samples: the events, the run metadata, the scenario and the provenance only. The
    /// report and `timing.hlog` come from the live fold, which sees every sample.
    Timing,
}

impl RecordMode {
    /// Whether `r` is written.
    pub fn keeps(self, r: &Record) -> bool {
        match (self, r) {
            (Self::Full, _) | (_, Record::Event(..)) => true,
            (Self::Decimate(n), r) => r.seq() % n == 0,
            (Self::Timing, _) => false,
        }
    }

    /// The name stored under [`RECORD_MODE_KEY`], which [`parse`](Self::parse) reads back.
    pub fn name(self) -> String {
        match self {
            Self::Full => "full".to_owned(),
            Self::Decimate(n) => format!("decimate:{n}"),
            Self::Timing => "timing".to_owned(),
        }
    }

    /// Parses `full`, `timing` or `decimate:N` (N ≥ 2).
    ///
    /// # Errors
    /// A message naming the problem.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "full" => Ok(Self::Full),
            "timing" => Ok(Self::Timing),
            _ => {
                let n = s.strip_prefix("decimate:").ok_or_else(|| {
                    format!("'{s}' is not one of full, decimate:N (N >= 2), timing")
                })?;
                match n.parse::<u64>() {
                    Ok(n) if n >= 2 => Ok(Self::Decimate(n)),
                    _ => Err(format!(
                        "'{s}': N of decimate:N must be an integer >= 2 (decimate:1 is full)"
                    )),
                }
            }
        }
    }

    /// The mode a recording's run metadata names; a file without the key is a full recording
    /// (every file written before the key existed was).
    ///
    /// # Errors
    /// A message naming the key and its value.
    pub fn of(meta: &RunMetadata) -> Result<Self, String> {
        meta.get(RECORD_MODE_KEY).map_or(Ok(Self::Full), |v| {
            Self::parse(v).map_err(|e| format!("run metadata {RECORD_MODE_KEY}: {e}"))
        })
    }
}

/// How a run records: `--record` and `--split`. Flattened into `monitor run` (and `monitor
/// soak`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RecordArgs {
    /// What goes into the MCAP recording: full (every sample), decimate:N (every N-th sample of
    /// the four high-rate links, every event; `monitor analyze` then leaves out the paper
    /// indexes), or timing (events, metadata and provenance only; the report and timing.hlog
    /// stay complete).
    #[arg(long = "record", value_name = "MODE", default_value = "full", value_parser = RecordMode::parse)]
    pub mode: RecordMode,
    /// Rotate the recording every this much plant time (e.g. 10m): run-000.mcap,
    /// run-001.mcap, …, each a complete MCAP file; `monitor analyze DIR` reads them as one run.
    #[arg(long, value_name = "DURATION", value_parser = parse_split)]
    pub split: Option<Duration>,
    /// Chunk compression of the recording: zstd, or none (default: zstd in real time, none in
    /// lockstep, where compressing every sample would cost the run most of its speed; a file
    /// is then about 2.3 times larger, and `monitor recover` rewrites it compressed).
    #[arg(long, value_name = "KIND")]
    pub compression: Option<Chunks>,
}

/// How the chunks of a recording are compressed (`--compression`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Chunks {
    /// Zstandard at its default level, on the writer thread.
    Zstd,
    /// Stored as they are.
    None,
}

impl Chunks {
    /// The default of a clock: zstd in real time (1 kHz costs the writer little), none in
    /// lockstep.
    pub const fn default_for(lockstep: bool) -> Self {
        if lockstep { Self::None } else { Self::Zstd }
    }

    /// The name on the command line and in the run metadata ([`COMPRESSION_KEY`]).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Zstd => "zstd",
            Self::None => "none",
        }
    }
}

/// Run metadata key of the chunk compression (`zstd`, `none`).
pub const COMPRESSION_KEY: &str = "compression";

fn parse_split(s: &str) -> Result<Duration, String> {
    let d = humantime::parse_duration(s).map_err(|e| format!("'{s}': {e}"))?;
    if d.as_millis() < 1 {
        return Err(format!(
            "'{s}': a split must be at least 1 ms of plant time"
        ));
    }
    Ok(d)
}

/// The file of index `index` of a split recording whose unsplit name is `base`
/// (`DIR/run.mcap` → `DIR/run-003.mcap`).
pub fn split_path(base: &Path, index: u32) -> PathBuf {
    let stem = base
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    base.with_file_name(format!("{stem}-{index:03}.mcap"))
}

/// The split files `run-NNN.mcap` in `dir`, in index order (numerically: `run-1000` follows
/// `run-999`); empty if there are none or `dir` cannot be read.
pub fn split_files(dir: &Path) -> Vec<PathBuf> {
    indexed_files(dir, split_index)
}

/// [`split_files`] and the temporary files of split files (`run-NNN.mcap.tmp`, which a monitor
/// killed while opening one leaves), in index order: what a new run in `dir` must remove.
pub fn split_files_and_tmp(dir: &Path) -> Vec<PathBuf> {
    indexed_files(dir, |name| {
        split_index(name.strip_suffix(".tmp").unwrap_or(name))
    })
}

/// The files in `dir` whose names `index_of` gives an index, in index order.
fn indexed_files(dir: &Path, index_of: impl Fn(&str) -> Option<u64>) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found: Vec<(u64, PathBuf)> = entries
        .filter_map(Result::ok)
        .filter_map(|e| Some((index_of(e.file_name().to_str()?)?, e.path())))
        .collect();
    found.sort();
    found.into_iter().map(|(_, p)| p).collect()
}

/// The index of a split file's name (`run-007.mcap` is 7); `None` for any other name.
fn split_index(name: &str) -> Option<u64> {
    let digits = name.strip_prefix("run-")?.strip_suffix(".mcap")?;
    if digits.len() >= 3 && digits.bytes().all(|b| b.is_ascii_digit()) {
        digits.parse().ok()
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::{PlantTruth, RunEvent, RunEventKind};

    #[test]
    fn modes_parse_and_name_themselves() {
        for m in [
            RecordMode::Full,
            RecordMode::Decimate(10),
            RecordMode::Timing,
        ] {
            assert_eq!(RecordMode::parse(&m.name()), Ok(m));
        }
        for bad in ["decimate:1", "decimate:0", "decimate:x", "decimate", "all"] {
            let e = RecordMode::parse(bad).unwrap_err();
            assert!(e.contains(bad), "{e}");
        }
        assert_eq!(RecordMode::of(&RunMetadata::new()), Ok(RecordMode::Full));
        let meta = RunMetadata::from([(RECORD_MODE_KEY.to_owned(), "bogus".to_owned())]);
        assert!(RecordMode::of(&meta).unwrap_err().contains(RECORD_MODE_KEY));
        assert!(parse_split("0s").is_err());
        assert_eq!(parse_split("10m"), Ok(Duration::from_secs(600)));
    }

    #[test]
    fn decimation_keeps_every_nth_sample_and_every_event() {
        let truth = |seq| {
            Record::Truth(
                PlantTruth {
                    seq,
                    ..PlantTruth::default()
                },
                0,
            )
        };
        let mode = RecordMode::Decimate(4);
        // Of seq 0..10: 0, 4, 8.
        assert_eq!((0..10).filter(|&s| mode.keeps(&truth(s))).count(), 3);
        let mut e = RunEvent::new(RunEventKind::Stop, "x");
        e.seq = 3;
        assert!(mode.keeps(&Record::Event(e, 0)));
        assert!(RecordMode::Timing.keeps(&Record::Event(e, 0)));
        assert!(!RecordMode::Timing.keeps(&truth(0)));
        assert!(RecordMode::Full.keeps(&truth(3)));
    }

    #[test]
    fn split_files_are_found_in_index_order() {
        let dir = std::env::temp_dir().join(format!("split-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for i in [1000, 2, 0, 1] {
            std::fs::write(split_path(&dir.join("run.mcap"), i), b"").unwrap();
        }
        std::fs::write(dir.join("run-x.mcap"), b"").unwrap();
        std::fs::write(dir.join("run.mcap"), b"").unwrap();
        let names: Vec<String> = split_files(&dir)
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "run-000.mcap",
                "run-001.mcap",
                "run-002.mcap",
                "run-1000.mcap"
            ]
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}
