//! `monitor analyze RUN.mcap`: the report of a recorded run, from the file alone.
//!
//! It reads the scenario and the clock the file carries, folds every record through the same
//! [`RunAnalysis`] that `monitor run` fed live, and takes the supervisor's facts from the
//! file's provenance record. On a finished file the result is the live `report.json`, bit for
//! bit; on a recovered one (no provenance) it says what it cannot know.
//!
//! A split recording (`--split`: `run-000.mcap`, `run-001.mcap`, …) is read as one run: the
//! run directory, or its files in order, are folded one after the other through one fold, so a
//! file boundary is no gap. A decimated recording (`--record decimate:N`) counts its gaps in
//! steps of N, and its report leaves out the paper indexes (IAE, ECI, AICE: `null` in JSON),
//! which need every tick; the live `report.json` has them. A timing-only recording
//! (`--record timing`) holds no samples and is refused: its report is the live one.

use std::path::{Path, PathBuf};

use crate::BadInput;
use anyhow::{Context, Result, anyhow};
use common::scenario::Scenario;

use crate::analysis::{RunAnalysis, Window};
use crate::provenance::RunFacts;
use crate::report::{Metrics, Report, RigCalibration};
use link::Clock;
use record::{
    Counts, FILE_INDEX_KEY, PROVENANCE_METADATA_NAME, RIG_CALIBRATION_ATTACHMENT, ReadError,
    Record, RecordMode, RunFile, RunMetadata, split_files,
};

/// Options of `monitor analyze`.
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// The recording: `run.mcap`, a run directory (its `run.mcap` or its split files), or the
    /// split files of one run in order.
    #[arg(required = true, num_args = 1.., value_name = "FILE|DIR")]
    pub files: Vec<PathBuf>,
    /// Print report.json on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// The window of plant time.
    #[command(flatten)]
    pub window: WindowArgs,
    /// Also write report.json and report.md into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `--from T --to T`: a window of plant time, for every offline command that takes one.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct WindowArgs {
    /// Only plant time from here on (seconds, or a duration such as 50s or 1m).
    #[arg(long, value_parser = parse_time, value_name = "T")]
    pub from: Option<f64>,
    /// Only plant time up to here (seconds, or a duration such as 50s or 1m).
    #[arg(long, value_parser = parse_time, value_name = "T")]
    pub to: Option<f64>,
}

impl WindowArgs {
    /// The window, checked.
    pub fn window(&self) -> Result<Window, BadInput> {
        window(self.from, self.to)
    }
}

/// A time on the command line: seconds (`12.5`) or a duration (`50s`, `1m30s`, `250ms`).
pub fn parse_time(s: &str) -> Result<f64, String> {
    if let Ok(v) = s.parse::<f64>() {
        return if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(format!("'{s}' is not a time >= 0"))
        };
    }
    humantime::parse_duration(s)
        .map(|d| d.as_secs_f64())
        .map_err(|e| format!("'{s}' is neither seconds nor a duration such as 50s: {e}"))
}

/// A window from `--from`/`--to`, checked.
pub fn window(from: Option<f64>, to: Option<f64>) -> Result<Window, BadInput> {
    if let (Some(f), Some(t)) = (from, to)
        && f > t
    {
        return Err(BadInput(format!("--from {f} s is after --to {t} s")));
    }
    Ok(Window {
        from_s: from,
        to_s: to,
    })
}

/// A recording opened for analysis: the checked file and what it says about its run.
#[derive(Debug)]
pub struct RecordedRun {
    /// The file (the first of a split recording).
    pub file: RunFile,
    /// The later files of a split recording, in order.
    pub more: Vec<RunFile>,
    /// What the recording keeps.
    pub mode: RecordMode,
    /// Its `run` metadata.
    pub meta: RunMetadata,
    /// The scenario it carries.
    pub scenario: Scenario,
    /// The clock that drove it.
    pub clock: Clock,
    /// The supervisor's facts, if the file has its provenance record.
    pub facts: Option<RunFacts>,
    /// What in the provenance record could not be read.
    pub unread: Vec<String>,
    /// The rig calibration attached to the first file (`rig.toml`), if the run had one.
    pub rig_calibration: Option<RigCalibration>,
}

/// The files of the recording at `path`: the file itself, or in a run directory its
/// `run.mcap` or else its split files in order.
///
/// # Errors
/// A directory holding neither, or holding both.
pub fn recording_files(path: &Path) -> Result<Vec<PathBuf>, BadInput> {
    if !path.is_dir() {
        return Ok(vec![path.to_owned()]);
    }
    let single = path.join("run.mcap");
    let split = split_files(path);
    match (single.exists(), split.is_empty()) {
        (true, true) => Ok(vec![single]),
        (false, false) => Ok(split),
        (true, false) => Err(BadInput(format!(
            "{}: holds both run.mcap and split files (run-NNN.mcap): name the files to read",
            path.display()
        ))),
        (false, true) => Err(BadInput(format!(
            "{}: is a directory without run.mcap or split files (run-NNN.mcap)",
            path.display()
        ))),
    }
}

impl RecordedRun {
    /// Opens and checks the recording at `path` (a file or a run directory, see
    /// [`recording_files`]), and reads its metadata, scenario and provenance.
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_files(&recording_files(path)?)
    }

    /// Opens the files of one recording, in order: one file, a run directory, or the split
    /// files of one run (checked: the same run, file indexes 0, 1, … in order). The metadata
    /// and scenario are the first file's; the provenance is the last file's.
    pub fn open_files(paths: &[PathBuf]) -> Result<Self> {
        let paths = match paths {
            [one] => recording_files(one)?,
            many => many.to_vec(),
        };
        let [path, rest @ ..] = paths.as_slice() else {
            return Err(anyhow!(BadInput("no recording named".to_owned())));
        };
        let file = RunFile::open(path)?;
        let meta = file.run_metadata()?;
        let mode =
            RecordMode::of(&meta).map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
        let mut more = Vec::new();
        let mut last = &file;
        for (i, p) in rest.iter().enumerate() {
            let next = RunFile::open(p)?;
            check_next_file(&meta, &next.run_metadata()?, i + 1, p)?;
            more.push(next);
        }
        if let Some(f) = more.last() {
            last = f;
        }
        let provenance = last.metadata(PROVENANCE_METADATA_NAME)?;
        let clock_name = meta.get("clock").map_or("", String::as_str);
        let clock = [Clock::Realtime, Clock::Lockstep]
            .into_iter()
            .find(|c| c.name() == clock_name)
            .ok_or_else(|| {
                BadInput(format!(
                    "{}: its run metadata names the clock {clock_name:?}, not realtime or lockstep",
                    path.display()
                ))
            })?;
        let toml = file.scenario_toml()?;
        let rig_calibration = file
            .attachment(RIG_CALIBRATION_ATTACHMENT)?
            .map(|data| RigCalibration::of(RIG_CALIBRATION_ATTACHMENT, &data));
        let scenario = Scenario::from_toml_str(&toml)
            .with_context(|| format!("the scenario recorded in {}", path.display()))?;
        let (facts, unread) = match provenance {
            Some(m) => {
                let (facts, unread) = RunFacts::from_metadata(&m);
                (Some(facts), unread)
            }
            None => (None, Vec::new()),
        };
        Ok(Self {
            file,
            more,
            mode,
            meta,
            scenario,
            clock,
            facts,
            unread,
            rig_calibration,
        })
    }

    /// Folds every record in `window` through the run's analysis; returns the report and what
    /// was read.
    pub fn report(&self, window: Window) -> Result<(Report, Counts)> {
        let mut fold = RunAnalysis::new(&self.scenario, self.clock)
            .with_window(window)
            .across_hosts(self.meta.contains_key(record::REMOTE_KEY));
        if let RecordMode::Decimate(n) = self.mode {
            fold = fold.with_decimation(n);
        }
        let (counts, unchecked) = self.for_each_checked(|r| fold.push(r))?;
        let mut report = Report::build(
            &self.scenario,
            self.clock,
            &fold.analysis(),
            self.facts.as_ref(),
        );
        report.notes.extend(self.unread.iter().cloned());
        report.rig_calibration.clone_from(&self.rig_calibration);
        // A zero CRC in a file of this harness, whose writer computes every one, is a finding
        // about the file itself; in another writer's file, a fact of its writer.
        for u in unchecked {
            if u.ours {
                report.integrity.push(u.text);
            } else {
                report.notes.push(u.text);
            }
        }
        if let RecordMode::Decimate(n) = self.mode {
            // Not the paper's indexes at a lower rate: eqs 66-68 sum every tick (AICE at 1 ms).
            report.metrics = Metrics {
                iae_x1: f64::NAN,
                iae_x3: f64::NAN,
                eci: f64::NAN,
                aice_100ms: f64::NAN,
                aice_1ms: f64::NAN,
            };
            report.notes.push(format!(
                "a decimated recording (--record decimate:{n}: every {n}th sample of the \
                 sample links, every event): the paper indexes need every tick and are left \
                 out (null), the live report.json has them; the samples, timing quantiles, \
                 peaks and stability are of the recorded samples, and a link's losses are \
                 counted in steps of {n} (the decimation itself is no loss)"
            ));
        }
        if let Some(f) = &self.facts
            && f.recorder_dropped > 0
        {
            report.notes.push(format!(
                "the recorder dropped {} records during the run (its queue was full): this \
                 analysis of the file lacks them, the live report had them",
                f.recorder_dropped
            ));
        }
        Ok((report, counts))
    }

    /// Calls `f` with every record of every file, in order; returns the counts of all.
    pub fn for_each(&self, f: impl FnMut(&Record)) -> Result<Counts, ReadError> {
        self.for_each_checked(f).map(|(counts, _)| counts)
    }

    /// [`for_each`](Self::for_each), and what each file's CRCs left unchecked
    /// (`RunFile::unchecked`).
    pub fn for_each_checked(
        &self,
        mut f: impl FnMut(&Record),
    ) -> Result<(Counts, Vec<Unchecked>), ReadError> {
        let mut total = Counts::default();
        let mut unchecked = Vec::new();
        for file in std::iter::once(&self.file).chain(&self.more) {
            let c = file.for_each(&mut f)?;
            if let Some(text) = file.unchecked(&c) {
                unchecked.push(Unchecked {
                    ours: file.written_by_this_harness(),
                    text,
                });
            }
            for (topic, n) in c.per_topic {
                *total.per_topic.entry(topic).or_insert(0) += n;
            }
            total.other += c.other;
            total.chunks += c.chunks;
            total.zero_crc_chunks.extend(c.zero_crc_chunks);
        }
        Ok((total, unchecked))
    }

    /// The files read, for messages (`run.mcap`, or `run-000.mcap … run-004.mcap`).
    pub fn describe(&self) -> String {
        let first = self.file.path().display();
        match self.more.last() {
            None => first.to_string(),
            Some(last) => format!(
                "{first} … {} ({} files)",
                last.path().display(),
                self.more.len() + 1
            ),
        }
    }
}

/// What one file's CRCs left unchecked ([`RecordedRun::for_each_checked`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unchecked {
    /// This harness wrote the file (so a zero CRC was put there afterwards).
    pub ours: bool,
    /// What is zero and what that leaves unchecked, naming the file.
    pub text: String,
}

/// Checks that `next`, the `index`-th file named, continues the run whose first file has
/// `first`'s metadata.
fn check_next_file(
    first: &RunMetadata,
    next: &RunMetadata,
    index: usize,
    path: &Path,
) -> Result<(), BadInput> {
    let same = |key: &str| first.get(key) == next.get(key);
    if !same("prefix") || !same("seed") || !same("scenario") {
        return Err(BadInput(format!(
            "{}: not of the same run as the first file (its run metadata names another \
             prefix, seed or scenario)",
            path.display()
        )));
    }
    let want = index.to_string();
    let got = next.get(FILE_INDEX_KEY).map_or("none", String::as_str);
    if got != want {
        return Err(BadInput(format!(
            "{}: is split file {got} of its run, but comes {want} in the list: name the \
             split files in order, with none left out (or name the run directory)",
            path.display()
        )));
    }
    Ok(())
}

/// Runs `monitor analyze`: the report, and the counts of what was read.
pub fn run(a: &AnalyzeArgs) -> Result<(Report, Counts)> {
    let w = a.window.window()?;
    let run = RecordedRun::open_files(&a.files)?;
    if run.mode == RecordMode::Timing {
        return Err(anyhow!(BadInput(format!(
            "{}: a timing-only recording (--record timing) holds the events and metadata but \
             no samples: its report is the report.json of the run, and its timing is in \
             timing.hlog",
            run.describe()
        ))));
    }
    let (report, counts) = run.report(w)?;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        report.write(dir)?;
    }
    if counts.total() == 0 {
        return Err(anyhow!(BadInput(format!(
            "{}: the recording holds no message",
            run.describe()
        ))));
    }
    Ok((report, counts))
}
