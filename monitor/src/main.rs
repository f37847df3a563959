//! `monitor`: runs the paper's reproduction, and (with `run`) supervises a
//! HIL run of `plant-proc` and `controller-proc`, recording every link.
//!
//! The binary is thin: it parses options, calls into `common` for the math
//! and into its own modules for reports, figures and recording.

mod figures;
mod paper;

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
    /// Runs the nine (controller, case) runs of the paper in process and
    /// prints their indexes beside Tables 3-5; writes paper.json and figures.
    Paper(PaperArgs),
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
        println!("{}", paper::json(&runs)?);
    } else {
        print!("{}", paper::table(&runs));
        println!(
            "\n{} runs of {} s simulated in {:.3} s; wrote {} and {} figures to {}",
            runs.len(),
            100,
            compute.as_secs_f64(),
            files[0].display(),
            figures.len(),
            a.out.display()
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match &cli.cmd {
        Cmd::Paper(a) => paper(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("monitor: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
