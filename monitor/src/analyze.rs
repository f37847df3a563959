//! `monitor analyze RUN.mcap`: the report of a recorded run, from the file alone.
//!
//! It reads the scenario and the clock the file carries, folds every record through the same
//! [`RunAnalysis`] that `monitor run` fed live, and takes the supervisor's facts from the
//! file's provenance record. On a finished file the result is the live `report.json`, bit for
//! bit; on a recovered one (no provenance) it says what it cannot know.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use common::scenario::Scenario;

use crate::analysis::{RunAnalysis, Window};
use crate::provenance::RunFacts;
use crate::record::{Counts, PROVENANCE_METADATA_NAME, RunFile, RunMetadata};
use crate::report::Report;
use link::Clock;

/// Options of `monitor analyze`.
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// The recording (`run.mcap`).
    pub file: PathBuf,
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

/// Input that the offline commands refuse (exit code 2): an option or a file's content.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// A recording opened for analysis: the checked file and what it says about its run.
#[derive(Debug)]
pub struct RecordedRun {
    /// The file.
    pub file: RunFile,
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
}

impl RecordedRun {
    /// Opens and checks `path`, and reads its metadata, scenario and provenance.
    pub fn open(path: &Path) -> Result<Self> {
        let file = RunFile::open(path)?;
        let meta = file.run_metadata()?;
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
        let scenario = Scenario::from_toml_str(&toml)
            .with_context(|| format!("the scenario recorded in {}", path.display()))?;
        let (facts, unread) = match file.metadata(PROVENANCE_METADATA_NAME)? {
            Some(m) => {
                let (facts, unread) = RunFacts::from_metadata(&m);
                (Some(facts), unread)
            }
            None => (None, Vec::new()),
        };
        Ok(Self {
            file,
            meta,
            scenario,
            clock,
            facts,
            unread,
        })
    }

    /// Folds every record in `window` through the run's analysis; returns the report and what
    /// was read.
    pub fn report(&self, window: Window) -> Result<(Report, Counts)> {
        let mut fold = RunAnalysis::new(&self.scenario, self.clock).with_window(window);
        let counts = self.file.for_each(|r| fold.push(r))?;
        let mut report = Report::build(
            &self.scenario,
            self.clock,
            &fold.analysis(),
            self.facts.as_ref(),
        );
        report.notes.extend(self.unread.iter().cloned());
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
}

/// Runs `monitor analyze`: the report, and the counts of what was read.
pub fn run(a: &AnalyzeArgs) -> Result<(Report, Counts)> {
    let w = a.window.window()?;
    let run = RecordedRun::open(&a.file)?;
    let (report, counts) = run.report(w)?;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        report.write(dir)?;
    }
    if counts.total() == 0 {
        return Err(anyhow!(BadInput(format!(
            "{}: the recording holds no message",
            a.file.display()
        ))));
    }
    Ok((report, counts))
}
