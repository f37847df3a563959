//! `monitor`: runs the paper's reproduction, and (with `run`) supervises a
//! HIL run of `plant-proc` and `controller-proc`, recording every link.
//!
//! The binary is thin: it parses options, calls into `common` for the math
//! and into its own modules for reports, figures and recording.

use charts::plot;
use lab::{figures, linearize, paper, sweep, tune};
use observe::{analyze, compare, export, recover, replay};
use supervise::{baseline, run, soak};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// pendulum-hil monitor.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Runs the nine (controller, case) runs of the paper in process (and case 3's HRNTSMC
    /// again with its LESO started at x(0): ten runs in all) and
    /// prints their indexes beside Tables 3-5; writes paper.json and figures.
    Paper(PaperArgs),
    /// Starts plant-proc and controller-proc on a scenario, records every link
    /// to DIR/run.mcap and the loop timing to DIR/timing.hlog, and writes
    /// DIR/report.json and DIR/report.md. Default: case 2, HRNTSMC, real time.
    Run(Box<run::RunArgs>),
    /// Runs the real-time loop for as long as asked (default 1h) with a live
    /// status, after measuring the machine's floor, and judges it against
    /// tail limits (lateness, round trip, missed cycles, drops, overruns,
    /// trips, the fall): exit 0 when every limit held, 3 when one broke.
    Soak(Box<soak::SoakArgs>),
    /// One process of `monitor soak --load cpu:N` (spins until stopped).
    #[command(hide = true)]
    LoadWorker(runtime::ParentArgs),
    /// Measures the machine's own timer jitter: a bare loop on the plant's
    /// pacer with the same real-time options, and nothing else.
    Baseline(baseline::BaselineArgs),
    /// Searches the controller's gains with CMA-ES against the four Table 4
    /// indexes (optionally under fault scenarios); writes tuned.toml,
    /// tune.json and convergence.png.
    Tune(Box<tune::TuneArgs>),
    /// Linearises the closed loop about the upright: plant poles, the
    /// equivalent-control loop, the modes only the non-Lipschitz terms damp;
    /// writes linearize.json and pole_zero.png.
    Linearize(linearize::LinearizeArgs),
    /// Recomputes a run's report from its recording alone (the same analysis
    /// `run` does live; equal to its report.json on the same run).
    Analyze(analyze::AnalyzeArgs),
    /// Rebuilds a recording whose writer was killed (no footer, a torn last
    /// chunk) or whose index is damaged into a finished, indexed file with
    /// every complete chunk, and says how many messages it kept.
    Recover(recover::RecoverArgs),
    /// Sets several recorded runs side by side: indexes, LESO errors, timing
    /// and losses, with their differences from the first run.
    Compare(compare::CompareArgs),
    /// Feeds a run's recorded measurements into a controller: the recorded
    /// one reproduces its forces bit for bit; another shows what it would have
    /// commanded on the same data.
    Replay(replay::ReplayArgs),
    /// Draws a recorded run's figures (errors, force, LESO estimates with the
    /// trips, stalls and fall marked; timing percentiles against the period) as
    /// PNG and SVG.
    ///
    /// A run that tripped or fell is drawn up to 1 s after its first trip or
    /// fall, and says so; --whole draws all of it, --from/--to a window.
    Plot(plot::PlotArgs),
    /// Writes one CSV file per channel of a recorded run, with a header row
    /// naming each field and unit.
    Export(export::ExportArgs),
    /// Runs a stress campaign over latency, noise, quantization, dropout and
    /// the controller's model error, in process on every core; checks a
    /// sample in lockstep through the real processes; writes sweep.csv,
    /// sweep.json, points.csv, summary.txt and heat maps.
    Sweep(Box<sweep::SweepArgs>),
    /// Merges the directories of a sharded sweep into the files one
    /// unsharded run writes, byte for byte.
    Merge(sweep::MergeArgs),
}

#[derive(Debug, clap::Args)]
struct PaperArgs {
    /// Output directory for paper.json and the PNG figures.
    #[arg(long, default_value = "out/paper")]
    out: PathBuf,
    /// Print the records as JSON on stdout instead of the table.
    #[arg(long)]
    json: bool,
    /// Skip the PNG figures.
    #[arg(long)]
    no_figures: bool,
}

fn paper(a: &PaperArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let t0 = std::time::Instant::now();
    let runs = paper::run_all()?;
    let compute = t0.elapsed();
    let files = paper::write_json(&a.out, &runs)?;
    let figures = if a.no_figures {
        Vec::new()
    } else {
        figures::write_paper_figures(&a.out, &runs)?
    };
    if a.json {
        emit(&format!("{}\n", paper::json(&runs)?))?;
    } else {
        emit(&paper::table(&runs))?;
        emit(&format!(
            "\n{} runs of {} s simulated in {:.3} s; wrote {} and {} figures to {}\n",
            runs.len(),
            100,
            compute.as_secs_f64(),
            files[0].display(),
            figures.len(),
            a.out.display()
        ))?;
    }
    Ok(())
}

/// Exit codes: 0 success, 1 a run failed (a crashed peer, an I/O error),
/// 2 bad input, 3 a limit (`--max-missed-cycles`, `--max-dropped`, a fall, a safety trip) was
/// broken,
/// 130 stopped early by Ctrl-C or SIGTERM (everything up to the stop is recorded).
fn run_cmd(a: &run::RunArgs) -> Result<ExitCode> {
    let shutdown = runtime::Shutdown::install().context("installing the signal handler")?;
    let outcome = run::run(a, &shutdown)?;
    if a.json {
        emit(&format!("{}\n", outcome.report.json()?))?;
    } else {
        emit(&outcome.report.markdown())?;
        let mcap = if a.record.split.is_some() {
            "run-NNN.mcap"
        } else {
            "run.mcap"
        };
        emit(&format!(
            "\nwrote {}/{{{mcap}, timing.hlog, report.json, report.md}}\n",
            a.out.display()
        ))?;
    }
    if outcome.report.interrupted {
        eprintln!("monitor: interrupted; the files hold everything recorded up to the stop");
        Ok(ExitCode::from(130))
    } else if outcome.violations.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        for v in &outcome.violations {
            eprintln!("monitor: limit broken: {v}");
        }
        Ok(ExitCode::from(3))
    }
}

/// Exit codes as `monitor run`'s; Ctrl-C gives the verdict so far (3 if a limit is broken
/// already, else 130).
fn soak_cmd(a: &soak::SoakArgs) -> Result<ExitCode> {
    let shutdown = runtime::Shutdown::install().context("installing the signal handler")?;
    let outcome = soak::soak(a, &shutdown)?;
    if a.run.json {
        emit(&format!("{}\n", outcome.report.json()?))?;
    } else {
        emit(&outcome.report.markdown())?;
        emit(&format!(
            "\nwrote {}/{{run.mcap, timing.hlog, report.json, report.md}}\n",
            a.run.out.display()
        ))?;
    }
    for v in &outcome.violations {
        eprintln!("monitor: limit broken: {v}");
    }
    Ok(if !outcome.violations.is_empty() {
        ExitCode::from(3)
    } else if outcome.report.interrupted {
        eprintln!("monitor: interrupted; every limit held so far");
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

fn load_worker_cmd(a: runtime::ParentArgs) -> Result<ExitCode> {
    let shutdown = runtime::Shutdown::install_with_parent(a.parent_pid)
        .context("installing the signal handler")?;
    soak::load_worker(&shutdown);
    Ok(ExitCode::SUCCESS)
}

/// Exit codes: 0 done, 1 an error, 2 bad input (an option, a file that is not a readable
/// recording, or a file of this harness whose CRCs were zeroed after it was written: its report
/// is still printed, and written with `--out`, with the finding).
fn analyze_cmd(a: &analyze::AnalyzeArgs) -> Result<ExitCode> {
    let (report, counts) = analyze::run(a)?;
    if a.json {
        emit(&format!("{}\n", report.json()?))?;
    } else {
        emit(&report.markdown())?;
        emit(&format!(
            "\nread {} messages in {} chunks from {}\n",
            counts.total() + counts.other,
            counts.chunks,
            a.files
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(" ")
        ))?;
    }
    if report.integrity.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        for f in &report.integrity {
            eprintln!("monitor: error: {f}");
        }
        Ok(ExitCode::from(2))
    }
}

fn recover_cmd(a: &recover::RecoverArgs) -> Result<ExitCode> {
    let r = recover::run(a)?;
    if a.json {
        emit(&format!("{}\n", recover::json(&r)?))?;
    } else {
        emit(&r.summary())?;
    }
    Ok(ExitCode::SUCCESS)
}

fn compare_cmd(a: &compare::CompareArgs) -> Result<ExitCode> {
    let c = compare::run(a)?;
    if a.json {
        emit(&format!("{}\n", serde_json::to_string_pretty(&c)?))?;
    } else {
        emit(&c.markdown())?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Exit code 4: the recorded controller was replayed and did not reproduce its forces.
fn replay_cmd(a: &replay::ReplayArgs) -> Result<ExitCode> {
    let r = replay::run(a)?;
    if a.json {
        emit(&format!("{}\n", serde_json::to_string_pretty(&r)?))?;
    } else {
        emit(&r.summary())?;
    }
    Ok(if r.same_controller && !r.reproduced {
        ExitCode::from(4)
    } else {
        ExitCode::SUCCESS
    })
}

fn plot_cmd(a: &plot::PlotArgs) -> Result<ExitCode> {
    let plotted = plot::run(a)?;
    for note in &plotted.notes {
        emit(&format!("{note}\n"))?;
    }
    emit(&format!(
        "wrote {} figures to {}\n",
        plotted.files.len(),
        a.out.display()
    ))?;
    Ok(ExitCode::SUCCESS)
}

fn export_cmd(a: &export::ExportArgs) -> Result<ExitCode> {
    for w in export::run(a)? {
        emit(&format!("{} ({} rows)\n", w.path.display(), w.rows))?;
    }
    Ok(ExitCode::SUCCESS)
}

fn baseline_cmd(a: &baseline::BaselineArgs) -> Result<ExitCode> {
    let shutdown = runtime::Shutdown::install().context("installing the signal handler")?;
    let b = baseline::run(a, &shutdown)?;
    if a.json {
        emit(&format!("{}\n", serde_json::to_string_pretty(&b)?))?;
    } else {
        let q = &b.lateness;
        emit(&format!(
            "bare {} Hz loop, {} ticks: lateness p50 {:.1} us, p90 {:.1}, p99 {:.1}, p99.9 {:.1}, max {:.1}; {} overruns\n",
            b.rate_hz, b.ticks, q.p50, q.p90, q.p99, q.p999, q.max, b.overruns
        ))?;
    }
    Ok(if shutdown.requested() {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// Exit codes: 0 done, 1 an error, 2 bad input, 130 stopped by Ctrl-C or SIGTERM
/// (the best so far is written).
fn tune_cmd(a: &tune::TuneArgs) -> Result<ExitCode> {
    let shutdown = runtime::Shutdown::install().context("installing the signal handler")?;
    let o = tune::tune(a, &shutdown)?;
    if a.json {
        emit(&format!("{}\n", serde_json::to_string_pretty(&o.result)?))?;
    } else {
        emit(&tune::table(&o))?;
    }
    Ok(if o.interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

fn linearize_cmd(a: &linearize::LinearizeArgs) -> Result<()> {
    let (l, files) = linearize::linearize(a)?;
    if a.json {
        emit(&format!("{}\n", serde_json::to_string_pretty(&l)?))
    } else {
        emit(&linearize::table(&l, &files))
    }
}

/// Exit codes: 0 done (and every lockstep check matched), 1 an error or a
/// lockstep check that did not match, 2 bad input, 130 stopped by Ctrl-C or
/// SIGTERM (every finished run is kept; `--resume` continues).
fn sweep_cmd(a: &sweep::SweepArgs) -> Result<ExitCode> {
    let shutdown = runtime::Shutdown::install().context("installing the signal handler")?;
    let o = sweep::sweep(a, &shutdown)?;
    let dir = a.out.display();
    if o.finished == o.total {
        let summary = std::fs::read_to_string(a.out.join("summary.txt")).unwrap_or_default();
        emit(&summary)?;
    }
    let t = &o.timing;
    emit(&format!(
        "\n{} of {} runs in {dir} (shard {}/{}); this time {} runs in {:.1} s on {} threads: \
         {:.0} runs/min, {:.0} runs of 100 s/min, {:.2} M ticks/s per thread\n",
        o.finished,
        o.total,
        o.shard.index,
        o.shard.count,
        t.runs,
        t.wall_s,
        t.threads,
        t.runs_per_min,
        t.runs_of_100s_per_min,
        t.ticks_per_s_per_thread / 1e6
    ))?;
    if !o.checks.is_empty() {
        let ok = o.checks.iter().filter(|c| c.matched()).count();
        emit(&format!(
            "lockstep check: {ok} of {} re-runs through plant-proc and controller-proc match their rows bit for bit ({dir}/check.json)\n",
            o.checks.len()
        ))?;
    }
    if o.interrupted {
        eprintln!(
            "monitor: interrupted; {} of {} runs are kept in {dir}/rows.jsonl: continue with --resume",
            o.finished, o.total
        );
        return Ok(ExitCode::from(130));
    }
    let failed = o.failed_checks();
    if failed.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        for c in failed {
            let what = c.error.clone().unwrap_or_else(|| {
                c.mismatches
                    .iter()
                    .map(|(k, ours, theirs)| {
                        format!("{k}: {ours} in process, {theirs} in lockstep")
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            });
            eprintln!(
                "monitor: lockstep check of run {} does not match: {what}",
                c.run
            );
        }
        Ok(ExitCode::from(1))
    }
}

fn merge_cmd(a: &sweep::MergeArgs) -> Result<()> {
    let files = sweep::merge(a)?;
    if let Ok(summary) = std::fs::read_to_string(a.out.join("summary.txt")) {
        emit(&summary)?;
    }
    emit(&format!(
        "\nmerged {} shards into {} ({} files)\n",
        a.dirs.len(),
        a.out.display(),
        files.len()
    ))
}

/// Writes to stdout. A closed pipe (`monitor paper | head`) means the reader is done, not
/// an error.
fn emit(text: &str) -> Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("writing to stdout"),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match &cli.cmd {
        Cmd::Paper(a) => paper(a).map(|()| ExitCode::SUCCESS),
        Cmd::Run(a) => run_cmd(a),
        Cmd::Soak(a) => soak_cmd(a),
        Cmd::LoadWorker(a) => load_worker_cmd(*a),
        Cmd::Baseline(a) => baseline_cmd(a),
        Cmd::Tune(a) => tune_cmd(a),
        Cmd::Linearize(a) => linearize_cmd(a).map(|()| ExitCode::SUCCESS),
        Cmd::Analyze(a) => analyze_cmd(a),
        Cmd::Recover(a) => recover_cmd(a),
        Cmd::Compare(a) => compare_cmd(a),
        Cmd::Replay(a) => replay_cmd(a),
        Cmd::Plot(a) => plot_cmd(a),
        Cmd::Export(a) => export_cmd(a),
        Cmd::Sweep(a) => sweep_cmd(a),
        Cmd::Merge(a) => merge_cmd(a).map(|()| ExitCode::SUCCESS),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            // The error may quote a file, a name or a child's log line: printed escaped.
            eprintln!(
                "monitor: error: {}",
                common::text::printable(&format!("{e:#}"))
            );
            // Bad input (a scenario or option that breaks a rule, a file that is not a
            // readable recording) is 2; anything else 1.
            let bad_input = e.chain().any(|c| {
                c.downcast_ref::<common::scenario::ScenarioError>()
                    .is_some()
                    || c.downcast_ref::<common::control::GainError>().is_some()
                    || c.downcast_ref::<common::design::ObjectiveError>().is_some()
                    || c.downcast_ref::<common::design::SpaceError>().is_some()
                    || c.downcast_ref::<runtime::LoadError>().is_some()
                    || c.downcast_ref::<runtime::ReadError>().is_some()
                    || c.downcast_ref::<record::ReadError>().is_some()
                    || c.downcast_ref::<analyze::BadInput>().is_some()
                    || c.downcast_ref::<common::campaign::CampaignError>()
                        .is_some()
                    || c.downcast_ref::<sweep::InputError>().is_some()
            });
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}
