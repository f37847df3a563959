//! `monitor`: runs the paper's reproduction, and (with `run`) supervises a
//! HIL run of `plant-proc` and `controller-proc`, recording every link.
//!
//! The binary is thin: each subcommand is an args struct of a library and one call into it
//! (`supervise::command`, `observe::command`, `charts::command`, `lab::command`), which returns
//! what to print and how to exit ([`runtime::Done`]); an error's exit code is chosen by its
//! type (`exit`).

mod exit;

use charts::plot;
use lab::command::PaperArgs;
use lab::{linearize, sweep, tune};
use observe::{analyze, compare, export, recover, replay};
use runtime::Done;
use supervise::{baseline, run, soak};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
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
    ///
    /// With --live it streams the recording to Foxglove instead, paced as
    /// recorded (or --speed times faster).
    Replay(ReplayCmd),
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

/// `monitor replay`: into a controller, or with `--live` to the live view.
#[derive(Debug, clap::Args)]
struct ReplayCmd {
    #[command(flatten)]
    replay: replay::ReplayArgs,
    #[command(flatten)]
    stream: supervise::stream::StreamArgs,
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

fn command(cmd: &Cmd) -> Result<Done> {
    match cmd {
        Cmd::Paper(a) => lab::command::paper(a),
        Cmd::Run(a) => supervise::command::run(a),
        Cmd::Soak(a) => supervise::command::soak(a),
        Cmd::LoadWorker(a) => supervise::command::load_worker(*a),
        Cmd::Baseline(a) => supervise::command::baseline(a),
        Cmd::Tune(a) => lab::command::tune(a),
        Cmd::Linearize(a) => lab::command::linearize(a),
        Cmd::Analyze(a) => observe::command::analyze(a),
        Cmd::Recover(a) => observe::command::recover(a),
        Cmd::Compare(a) => observe::command::compare(a),
        Cmd::Replay(a) if a.stream.live.is_some() => {
            supervise::command::stream(&a.replay.file, &a.stream)
        }
        Cmd::Replay(a) => observe::command::replay(&a.replay),
        Cmd::Plot(a) => charts::command::plot(a),
        Cmd::Export(a) => observe::command::export(a),
        Cmd::Sweep(a) => lab::command::sweep(a),
        Cmd::Merge(a) => lab::command::merge(a),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let done = command(&cli.cmd).and_then(|done| emit(&done.stdout).map(|()| done));
    match done {
        Ok(done) => {
            for line in &done.stderr {
                eprintln!("monitor: {line}");
            }
            ExitCode::from(done.exit.code())
        }
        Err(e) => {
            // The error may quote a file, a name or a child's log line: printed escaped.
            eprintln!(
                "monitor: error: {}",
                common::text::printable(&format!("{e:#}"))
            );
            ExitCode::from(exit::of_error(&e).code())
        }
    }
}
