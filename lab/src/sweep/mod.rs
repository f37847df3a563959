//! `monitor sweep`: a stress campaign over the fault space, in process on
//! every core, with a lockstep check of a sample of it through the real
//! processes; and the shared half of `monitor merge`.
//!
//! The pure half (axes, sampling, runs, scoring, summaries) is
//! `common::campaign`. Here: the options and campaign file (`args`), the
//! directory and its journal (`journal`), the parallel runs with progress
//! and Ctrl-C (through `crate::parallel`), the result files (`output`,
//! `maps`) and the lockstep check (`check`).

pub mod args;
pub mod check;
pub mod journal;
pub mod maps;
pub mod output;

pub use args::{CheckPlan, InputError, SweepArgs};

use anyhow::{Context, Result};
use common::campaign::{self, Campaign, Row, Shard};
use journal::Journal;
use runtime::Shutdown;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// The wall-clock side of a sweep: kept out of the result files, which must
/// not vary.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    /// Runs done in this invocation.
    pub runs: u64,
    /// Wall time of the in-process runs [s].
    pub wall_s: f64,
    /// Plant time simulated [s].
    pub simulated_s: f64,
    /// Ticks simulated.
    pub ticks: u64,
    /// Worker threads.
    pub threads: usize,
    /// Runs per minute.
    pub runs_per_min: f64,
    /// Plant time simulated per minute, in runs of 100 s.
    pub runs_of_100s_per_min: f64,
    /// Ticks per second of wall time, per thread.
    pub ticks_per_s_per_thread: f64,
}

/// What a sweep did.
pub struct Outcome {
    /// The campaign.
    pub campaign: Campaign,
    /// This directory's slice.
    pub shard: Shard,
    /// Runs of the slice finished, including earlier invocations'.
    pub finished: u64,
    /// Runs of the slice.
    pub total: u64,
    /// Runs finished by this invocation.
    pub timing: Timing,
    /// The lockstep checks.
    pub checks: Vec<check::Check>,
    /// The result files written.
    pub files: Vec<PathBuf>,
    /// Stopped by Ctrl-C or SIGTERM.
    pub interrupted: bool,
}

impl Outcome {
    /// The checks that did not match.
    pub fn failed_checks(&self) -> Vec<&check::Check> {
        self.checks.iter().filter(|c| !c.matched()).collect()
    }
}

fn progress(quiet: bool, total: u64, done: u64) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let p = indicatif::ProgressBar::new(total);
    p.set_style(
        indicatif::ProgressStyle::with_template(
            "sweep [{bar:36}] {pos}/{len} runs  {per_sec}  ETA {eta}  {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    p.set_position(done);
    p.reset_eta();
    p
}

/// Runs `monitor sweep`.
pub fn sweep(a: &SweepArgs, shutdown: &Shutdown) -> Result<Outcome> {
    let (c, plan) = a.campaign()?;
    let shard = a.shard.unwrap_or(Shard::ALL);
    // A run of another shard is checked by the shard that owns it: every task of a cluster
    // array gets the same options.
    if let Some(&r) = plan.runs.iter().find(|&&r| r >= c.runs()) {
        return Err(InputError(format!(
            "--check-runs {r}: not a run of this campaign (runs 0 to {})",
            c.runs() - 1
        ))
        .into());
    }
    let (mut journal, mut rows) = Journal::open(&a.out, &c, shard, a.resume)?;
    let mine: Vec<u64> = c.shard_runs(shard).collect();
    let pending: Vec<u64> = mine
        .iter()
        .copied()
        .filter(|r| !rows.contains_key(r))
        .collect();
    let bar = progress(a.quiet, mine.len() as u64, rows.len() as u64);
    if !a.quiet && !rows.is_empty() {
        bar.println(format!(
            "sweep: resuming {}: {} of {} runs already done",
            a.out.display(),
            rows.len(),
            mine.len()
        ));
    }
    let t0 = Instant::now();
    let mut fell = rows.values().filter(|r| !r.outcome.stable).count();
    let (mut done, mut ticks) = (0u64, 0u64);
    crate::parallel::stream(
        &pending,
        a.jobs,
        |&r| campaign::run(&c, r),
        || shutdown.requested(),
        |row: Row| {
            journal.append(&row)?;
            done += 1;
            ticks += row.outcome.ticks;
            fell += usize::from(!row.outcome.stable);
            bar.inc(1);
            bar.set_message(format!("{fell} fell"));
            rows.insert(row.run, row);
            Ok(())
        },
    )?;
    let wall = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let threads = crate::parallel::workers(a.jobs);
    let rate_hz = c.spec().bases[0].rate_hz;
    let simulated_s = ticks as f64 / rate_hz;
    let timing = Timing {
        runs: done,
        wall_s: wall,
        simulated_s,
        ticks,
        threads,
        runs_per_min: done as f64 / wall.max(1e-9) * 60.0,
        runs_of_100s_per_min: simulated_s / 100.0 / wall.max(1e-9) * 60.0,
        ticks_per_s_per_thread: ticks as f64 / wall.max(1e-9) / threads as f64,
    };
    let complete = rows.len() == mine.len();
    let sorted: Vec<Row> = rows.values().cloned().collect();
    let files = output::write_all(&a.out, &c, &sorted, complete, complete && !a.no_maps)?;
    journal::write(
        &a.out.join("sweep-timing.json"),
        &format!("{}\n", serde_json::to_string_pretty(&timing)?),
    )?;
    if complete {
        journal.finish(&rows)?;
    }
    let checks = if complete && !shutdown.requested() {
        checks(a, &c, shard, &rows, &plan, shutdown)?
    } else {
        Vec::new()
    };
    Ok(Outcome {
        total: mine.len() as u64,
        finished: rows.len() as u64,
        campaign: c,
        shard,
        timing,
        checks,
        files,
        interrupted: shutdown.requested(),
    })
}

/// The lockstep check of a finished slice: the sample over the whole
/// campaign that falls in this slice, and the runs asked for by number.
fn checks(
    a: &SweepArgs,
    c: &Campaign,
    shard: Shard,
    rows: &BTreeMap<u64, Row>,
    plan: &CheckPlan,
    shutdown: &Shutdown,
) -> Result<Vec<check::Check>> {
    let mut wanted: Vec<u64> = c
        .check_sample(plan.sample)
        .into_iter()
        .chain(plan.runs.iter().copied())
        .filter(|r| shard.owns(*r))
        .collect();
    wanted.sort_unstable();
    wanted.dedup();
    let sample: Vec<&Row> = wanted.iter().filter_map(|r| rows.get(r)).collect();
    if sample.is_empty() {
        return Ok(Vec::new());
    }
    if !a.quiet {
        eprintln!(
            "sweep: re-running {} of the runs through plant-proc and controller-proc in lockstep",
            sample.len()
        );
    }
    let checks = check::run(
        c,
        &sample,
        &check::CheckOptions {
            out: &a.out,
            bin_dir: a.bin_dir.as_ref(),
            shutdown,
        },
    )?;
    journal::write(
        &a.out.join("check.json"),
        &format!("{}\n", serde_json::to_string_pretty(&checks)?),
    )?;
    Ok(checks)
}

/// Options of `monitor merge`.
#[derive(Debug, Clone, clap::Args)]
pub struct MergeArgs {
    /// The shards' directories (each a `monitor sweep --shard i/N --out DIR`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output directory for the merged results.
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the heat maps.
    #[arg(long)]
    pub no_maps: bool,
}

/// Runs `monitor merge`: the shards' rows into the files one unsharded run
/// writes, byte for byte (the lockstep checks the shards did go into check.json).
pub fn merge(a: &MergeArgs) -> Result<Vec<PathBuf>> {
    let bad = |m: String| anyhow::Error::from(InputError(m));
    let mut parts = Vec::new();
    for d in &a.dirs {
        parts.push((d, journal::read(d)?));
    }
    let (first_dir, first) = &parts[0];
    let spec: common::campaign::Spec = serde_json::from_str(&first.spec_text)
        .with_context(|| format!("parsing {}/{}", first_dir.display(), journal::CAMPAIGN))?;
    let c = Campaign::new(spec)?;
    let count = first.shard.count;
    let mut seen: BTreeMap<u64, &PathBuf> = BTreeMap::new();
    let mut rows: BTreeMap<u64, Row> = BTreeMap::new();
    for (d, p) in &parts {
        if p.spec_text != first.spec_text {
            return Err(bad(format!(
                "{} and {} hold different campaigns",
                first_dir.display(),
                d.display()
            )));
        }
        if p.shard.count != count {
            return Err(bad(format!(
                "{} is shard {}/{}, but {} is one of {count}",
                d.display(),
                p.shard.index,
                p.shard.count,
                first_dir.display()
            )));
        }
        if let Some(other) = seen.insert(p.shard.index, d) {
            return Err(bad(format!(
                "{} and {} are both shard {}/{count}",
                other.display(),
                d.display(),
                p.shard.index
            )));
        }
        journal::check_rows(&c, p.shard, &p.rows, d)?;
        let want = c.shard_runs(p.shard).count();
        if p.rows.len() != want {
            return Err(bad(format!(
                "{} is unfinished: {} of its {want} runs (finish it with --resume)",
                d.display(),
                p.rows.len()
            )));
        }
        rows.extend(p.rows.iter().map(|(k, v)| (*k, v.clone())));
    }
    let missing: Vec<String> = (0..count)
        .filter(|i| !seen.contains_key(i))
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(bad(format!("missing shards: {}", missing.join(", "))));
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    journal::write(&a.out.join(journal::CAMPAIGN), &first.spec_text)?;
    journal::write(
        &a.out.join(journal::SHARD),
        &format!("{}\n", serde_json::to_string(&Shard::ALL)?),
    )?;
    let mut text = String::new();
    for r in rows.values() {
        text.push_str(&serde_json::to_string(r)?);
        text.push('\n');
    }
    journal::write(&a.out.join(journal::ROWS), &text)?;
    let sorted: Vec<Row> = rows.into_values().collect();
    let mut files = output::write_all(&a.out, &c, &sorted, true, !a.no_maps)?;
    // The shards' lockstep checks, with their directories as the shards have them.
    let mut checks: Vec<check::Check> = Vec::new();
    for (d, _) in &parts {
        if let Ok(t) = std::fs::read_to_string(d.join("check.json")) {
            let mut cs: Vec<check::Check> = serde_json::from_str(&t)
                .with_context(|| format!("parsing {}/check.json", d.display()))?;
            for ch in &mut cs {
                ch.dir = d.join(&ch.dir).display().to_string();
            }
            checks.extend(cs);
        }
    }
    checks.sort_by_key(|ch| ch.run);
    let p = a.out.join("check.json");
    journal::write(&p, &format!("{}\n", serde_json::to_string_pretty(&checks)?))?;
    files.push(p);
    Ok(files)
}
