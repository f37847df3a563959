//! `monitor run`, `soak`, `baseline` (and the hidden load worker of `soak --load`) as one call
//! each from the options to what they print and how they exit ([`runtime::Done`]).

use crate::{baseline, run, soak};
use anyhow::{Context, Result};
use runtime::{Done, Exit, Shutdown};

/// The report as JSON, or as Markdown and the files written.
fn report_text(report: &observe::report::Report, json: bool, files: &str) -> Result<Done> {
    Ok(Done::ok(if json {
        format!("{}\n", report.json()?)
    } else {
        format!("{}\nwrote {files}\n", report.markdown())
    }))
}

/// `monitor run`. Exit codes: 0 success, 1 a run failed (a crashed peer, an I/O error), 2 bad
/// input, 3 a limit (`--max-missed-cycles`, `--max-dropped`, a fall, a safety trip) was broken,
/// 130 stopped early by Ctrl-C or SIGTERM (everything up to the stop is recorded).
pub fn run(a: &run::RunArgs) -> Result<Done> {
    let shutdown = Shutdown::install().context("installing the signal handler")?;
    let outcome = run::run(a, &shutdown)?;
    let mcap = if a.record.split.is_some() {
        "run-NNN.mcap"
    } else {
        "run.mcap"
    };
    let files = format!(
        "{}/{{{mcap}, timing.hlog, report.json, report.md}}",
        a.out.display()
    );
    let mut done = report_text(&outcome.report, a.json, &files)?;
    if outcome.report.interrupted {
        done = done
            .note("interrupted; the files hold everything recorded up to the stop")
            .exit(Exit::Interrupted);
    } else if !outcome.violations.is_empty() {
        for v in &outcome.violations {
            done = done.note(format!("limit broken: {v}"));
        }
        done = done.exit(Exit::LimitBroken);
    }
    Ok(done)
}

/// `monitor soak`. Exit codes as `monitor run`'s; Ctrl-C gives the verdict so far (3 if a
/// limit is broken already, else 130).
pub fn soak(a: &soak::SoakArgs) -> Result<Done> {
    let shutdown = Shutdown::install().context("installing the signal handler")?;
    let outcome = soak::soak(a, &shutdown)?;
    let files = format!(
        "{}/{{run.mcap, timing.hlog, report.json, report.md}}",
        a.run.out.display()
    );
    let mut done = report_text(&outcome.report, a.run.json, &files)?;
    for v in &outcome.violations {
        done = done.note(format!("limit broken: {v}"));
    }
    Ok(if !outcome.violations.is_empty() {
        done.exit(Exit::LimitBroken)
    } else if outcome.report.interrupted {
        done.note("interrupted; every limit held so far")
            .exit(Exit::Interrupted)
    } else {
        done
    })
}

/// One process of `monitor soak --load cpu:N`: spins until stopped or its parent is gone.
pub fn load_worker(a: runtime::ParentArgs) -> Result<Done> {
    let shutdown =
        Shutdown::install_with_parent(a.parent_pid).context("installing the signal handler")?;
    soak::load_worker(&shutdown);
    Ok(Done::ok(""))
}

/// `monitor baseline`. Exit codes: 0 done, 130 stopped by Ctrl-C or SIGTERM.
pub fn baseline(a: &baseline::BaselineArgs) -> Result<Done> {
    let shutdown = Shutdown::install().context("installing the signal handler")?;
    let b = baseline::run(a, &shutdown)?;
    let done = if a.json {
        Done::ok(format!("{}\n", serde_json::to_string_pretty(&b)?))
    } else {
        let q = &b.lateness;
        Done::ok(format!(
            "bare {} Hz loop, {} ticks: lateness p50 {:.1} us, p90 {:.1}, p99 {:.1}, p99.9 {:.1}, max {:.1}; {} overruns\n",
            b.rate_hz, b.ticks, q.p50, q.p90, q.p99, q.p999, q.max, b.overruns
        ))
    };
    Ok(if shutdown.requested() {
        done.exit(Exit::Interrupted)
    } else {
        done
    })
}

/// `monitor replay --live`: the recording `file` streamed to the live view (see
/// [`crate::stream`]).
pub fn stream(file: &std::path::Path, a: &crate::stream::StreamArgs) -> Result<Done> {
    let shutdown = Shutdown::install().context("installing the signal handler")?;
    crate::stream::run(file, a, &shutdown)
}
