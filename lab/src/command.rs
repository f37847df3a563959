//! `monitor paper`, `tune`, `linearize`, `sweep` and `merge` as one call each from the options
//! to what they print and how they exit ([`runtime::Done`]).

use crate::{figures, linearize, paper, sweep, tune};
use anyhow::{Context, Result};
use runtime::{Done, Exit, Shutdown};
use std::path::PathBuf;

/// Options of `monitor paper`.
#[derive(Debug, clap::Args)]
pub struct PaperArgs {
    /// Output directory for paper.json and the PNG figures.
    #[arg(long, default_value = "out/paper")]
    pub out: PathBuf,
    /// Print the records as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Skip the PNG figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// `monitor paper`.
pub fn paper(a: &PaperArgs) -> Result<Done> {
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
    Ok(Done::ok(if a.json {
        format!("{}\n", paper::json(&runs)?)
    } else {
        format!(
            "{}\n{} runs of {} s simulated in {:.3} s; wrote {} and {} figures to {}\n",
            paper::table(&runs),
            runs.len(),
            100,
            compute.as_secs_f64(),
            files[0].display(),
            figures.len(),
            a.out.display()
        )
    }))
}

/// `monitor tune`. Exit codes: 0 done, 1 an error, 2 bad input, 130 stopped by Ctrl-C or
/// SIGTERM (the best so far is written).
pub fn tune(a: &tune::TuneArgs) -> Result<Done> {
    let shutdown = Shutdown::install().context("installing the signal handler")?;
    let o = tune::tune(a, &shutdown)?;
    let done = Done::ok(if a.json {
        format!("{}\n", serde_json::to_string_pretty(&o.result)?)
    } else {
        tune::table(&o)
    });
    Ok(if o.interrupted {
        done.exit(Exit::Interrupted)
    } else {
        done
    })
}

/// `monitor linearize`.
pub fn linearize(a: &linearize::LinearizeArgs) -> Result<Done> {
    let (l, files) = linearize::linearize(a)?;
    Ok(Done::ok(if a.json {
        format!("{}\n", serde_json::to_string_pretty(&l)?)
    } else {
        linearize::table(&l, &files)
    }))
}

/// `monitor sweep`. Exit codes: 0 done (and every lockstep check matched), 1 an error or a
/// lockstep check that did not match, 2 bad input, 130 stopped by Ctrl-C or SIGTERM (every
/// finished run is kept; `--resume` continues).
pub fn sweep(a: &sweep::SweepArgs) -> Result<Done> {
    let shutdown = Shutdown::install().context("installing the signal handler")?;
    let o = sweep::sweep(a, &shutdown)?;
    let dir = a.out.display();
    let mut done = Done::ok("");
    if o.finished == o.total {
        done.print(&std::fs::read_to_string(a.out.join("summary.txt")).unwrap_or_default());
    }
    let t = &o.timing;
    done.print(&format!(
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
    ));
    if !o.checks.is_empty() {
        let ok = o.checks.iter().filter(|c| c.matched()).count();
        done.line(format_args!(
            "lockstep check: {ok} of {} re-runs through plant-proc and controller-proc match their rows bit for bit ({dir}/check.json)",
            o.checks.len()
        ));
    }
    if o.interrupted {
        return Ok(done
            .note(format!(
                "interrupted; {} of {} runs are kept in {dir}/rows.jsonl: continue with --resume",
                o.finished, o.total
            ))
            .exit(Exit::Interrupted));
    }
    let failed = o.failed_checks();
    if failed.is_empty() {
        return Ok(done);
    }
    for c in failed {
        let what = c.error.clone().unwrap_or_else(|| {
            c.mismatches
                .iter()
                .map(|(k, ours, theirs)| format!("{k}: {ours} in process, {theirs} in lockstep"))
                .collect::<Vec<_>>()
                .join("; ")
        });
        done = done.note(format!(
            "lockstep check of run {} does not match: {what}",
            c.run
        ));
    }
    Ok(done.exit(Exit::Failed))
}

/// `monitor merge`.
pub fn merge(a: &sweep::MergeArgs) -> Result<Done> {
    let files = sweep::merge(a)?;
    let mut done = Done::ok(std::fs::read_to_string(a.out.join("summary.txt")).unwrap_or_default());
    done.print(&format!(
        "\nmerged {} shards into {} ({} files)\n",
        a.dirs.len(),
        a.out.display(),
        files.len()
    ));
    Ok(done)
}
