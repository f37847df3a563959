//! `monitor paper`: the nine (controller, case) runs of the paper, their
//! indexes beside Tables 3-5, `paper.json` and the figures.

use common::control::ControllerKind;
use common::sim::RunSummary;

/// A decimated time series of one run, for the figures.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Time [s].
    pub t: Vec<f64>,
    /// Angle error e1 = x1 [rad].
    pub e1: Vec<f64>,
    /// Cart error e3 = x3 [m].
    pub e3: Vec<f64>,
    /// Applied force u [N].
    pub u: Vec<f64>,
    /// True disturbances n1, n2.
    pub n1: Vec<f64>,
    /// See `n1`.
    pub n2: Vec<f64>,
    /// LESO estimates (zero for controllers without an observer).
    pub n1_hat: Vec<f64>,
    /// See `n1_hat`.
    pub n2_hat: Vec<f64>,
}

/// One run of `monitor paper`.
#[derive(Debug, Clone)]
pub struct PaperRun {
    /// Controller.
    pub controller: ControllerKind,
    /// Paper case 1-3.
    pub case: u8,
    /// Label of the readings when they differ from the defaults, e.g. "LESO from x(0)".
    pub variant: Option<&'static str>,
    /// Indexes and statistics.
    pub summary: RunSummary,
    /// Decimated signals.
    pub trace: Trace,
}

use anyhow::{Context, Result};
use common::control::LesoInit;
use common::scenario::Scenario;
use common::sim::simulate;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

impl PaperRun {
    /// The run's name in tables: the controller, and its variant in brackets.
    pub fn label(&self) -> String {
        match self.variant {
            Some(v) => format!("{} [{v}]", self.controller.name().to_uppercase()),
            None => self.controller.name().to_uppercase(),
        }
    }
}

/// Trace decimation: one point every 10 ticks (10 ms).
const TRACE_EVERY: u64 = 10;

/// The published indexes: IAE x1, IAE x3, ECI, AICE (Tables 3, 4, 5).
pub fn published(controller: ControllerKind, case: u8) -> [f64; 4] {
    match (case, controller) {
        (1, ControllerKind::Chsmc) => [0.1214, 0.2445, 1.1972, 0.3294],
        (1, ControllerKind::Hntsmc) => [0.0381, 0.0601, 0.5212, 0.2814],
        (1, ControllerKind::Hrntsmc) => [0.0217, 0.0448, 0.2156, 0.0605],
        (2, ControllerKind::Chsmc) => [0.1303, 0.2629, 1.2877, 0.3322],
        (2, ControllerKind::Hntsmc) => [0.0411, 0.0651, 0.5471, 0.3117],
        (2, ControllerKind::Hrntsmc) => [0.0263, 0.0555, 0.2672, 0.0629],
        (_, ControllerKind::Chsmc) => [0.6058, 1.2271, 9.2318, 4.0046],
        (_, ControllerKind::Hntsmc) => [0.0807, 0.8674, 0.9029, 0.6959],
        (_, ControllerKind::Hrntsmc) => [0.0746, 0.1816, 1.0154, 0.4238],
    }
}

/// The label of the one alternative reading that `monitor paper` also runs.
pub const LESO_FROM_X0: &str = "LESO from x(0)";

/// Runs one scenario and keeps a decimated trace.
pub fn run_one(
    s: &Scenario,
    controller: ControllerKind,
    case: u8,
    variant: Option<&'static str>,
) -> PaperRun {
    let mut trace = Trace::default();
    let summary = simulate(s, |step| {
        let r = &step.plant;
        if r.tick % TRACE_EVERY == 0 {
            trace.t.push(r.t_ns as f64 * 1e-9);
            trace.e1.push(r.x[0]);
            trace.e3.push(r.x[2]);
            trace.u.push(r.u_applied);
            trace.n1.push(r.n1);
            trace.n2.push(r.n2);
            let tel = step.output.map(|o| o.telemetry).unwrap_or_default();
            trace.n1_hat.push(tel.n1_hat);
            trace.n2_hat.push(tel.n2_hat);
        }
    });
    PaperRun {
        controller,
        case,
        variant,
        summary,
        trace,
    }
}

/// A paper run: the preset, unguarded. The paper's math has no safety supervisor, and a fallen
/// pendulum is one of its results.
fn paper_scenario(case: u8, k: ControllerKind) -> Result<Scenario> {
    let mut s = Scenario::paper(case, k)?;
    s.safety = common::safety::Safety::OFF;
    Ok(s)
}

/// The nine runs of the paper plus the case-3 HRNTSMC with the LESO started
/// at x(0), run on all cores, unguarded.
pub fn run_all() -> Result<Vec<PaperRun>> {
    let mut jobs = Vec::new();
    for case in 1..=3u8 {
        for k in ControllerKind::ALL {
            jobs.push((paper_scenario(case, k)?, k, case, None));
        }
    }
    let mut alt = paper_scenario(3, ControllerKind::Hrntsmc)?;
    alt.readings.leso_init = LesoInit::Measured;
    jobs.push((alt, ControllerKind::Hrntsmc, 3, Some(LESO_FROM_X0)));

    let workers = std::thread::available_parallelism()
        .map_or(1, usize::from)
        .min(jobs.len());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut done: Vec<(usize, PaperRun)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some((s, k, case, variant)) = jobs.get(i) else {
                            break;
                        };
                        mine.push((i, run_one(s, *k, *case, *variant)));
                    }
                    mine
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    anyhow::ensure!(done.len() == jobs.len(), "a simulation worker panicked");
    done.sort_by_key(|(i, _)| *i);
    Ok(done.into_iter().map(|(_, r)| r).collect())
}

/// One object of `paper.json`.
#[derive(Debug, Serialize)]
pub struct PaperRecord {
    controller: &'static str,
    case: u8,
    iae_x1: f64,
    iae_x3: f64,
    eci: f64,
    aice_100ms: f64,
    aice_1ms: f64,
    max_abs_u: f64,
    peak_cart_error: f64,
    stable: bool,
    fell_at_s: Option<f64>,
    settle_5cm_s: Option<f64>,
    settle_1cm_s: Option<f64>,
    guard_activations: u64,
    window_50_100s_iae_x1: f64,
    window_50_100s_iae_x3: f64,
    samples_1ms: u64,
    samples_100ms: u64,
    readings: &'static str,
    paper: PublishedRecord,
}

/// The published values beside ours, with ratios ours / paper.
#[derive(Debug, Serialize)]
pub struct PublishedRecord {
    iae_x1: f64,
    iae_x3: f64,
    eci: f64,
    aice: f64,
    ratio_iae_x1: f64,
    ratio_iae_x3: f64,
    ratio_eci: f64,
    ratio_aice_100ms: f64,
}

impl PaperRecord {
    /// The record of one run.
    pub fn new(r: &PaperRun) -> Self {
        let i = &r.summary.indexes;
        let st = &r.summary.stats;
        let p = published(r.controller, r.case);
        Self {
            controller: r.controller.name(),
            case: r.case,
            iae_x1: i.iae_x1,
            iae_x3: i.iae_x3,
            eci: i.eci,
            aice_100ms: i.aice_100ms,
            aice_1ms: i.aice_1ms,
            max_abs_u: st.max_abs_u,
            peak_cart_error: st.peak_cart_error,
            stable: st.stable,
            fell_at_s: st.fell_at_s,
            settle_5cm_s: st.settle_5cm_s,
            settle_1cm_s: st.settle_1cm_s,
            guard_activations: r.summary.guard_activations,
            window_50_100s_iae_x1: i.at_1ms.window_iae_x1,
            window_50_100s_iae_x3: i.at_1ms.window_iae_x3,
            samples_1ms: i.at_1ms.n,
            samples_100ms: i.at_100ms.n,
            readings: if r.variant.is_some() {
                "leso_init=measured"
            } else {
                "paper-notes defaults"
            },
            paper: PublishedRecord {
                iae_x1: p[0],
                iae_x3: p[1],
                eci: p[2],
                aice: p[3],
                ratio_iae_x1: i.iae_x1 / p[0],
                ratio_iae_x3: i.iae_x3 / p[1],
                ratio_eci: i.eci / p[2],
                ratio_aice_100ms: i.aice_100ms / p[3],
            },
        }
    }
}

fn opt_s(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_owned(), |t| format!("{t:.1}"))
}

/// The human-readable table: ours beside Tables 3-5, then per-run details.
pub fn table(runs: &[PaperRun]) -> String {
    let mut o = String::new();
    for case in 1..=3u8 {
        let _ = writeln!(
            o,
            "\nCase {case} (Table {}): ours / paper (ratio)",
            case + 2
        );
        let _ = writeln!(
            o,
            "{:<26} {:>26} {:>26} {:>26} {:>26} {:>12}",
            "controller", "IAE x1 [rad]", "IAE x3 [m]", "ECI [N]", "AICE@100ms [N]", "AICE@1ms [N]"
        );
        for r in runs.iter().filter(|r| r.case == case) {
            let i = &r.summary.indexes;
            let p = published(r.controller, case);
            let cell =
                |ours: f64, paper: f64| format!("{ours:.4} / {paper:.4} ({:.2})", ours / paper);
            let name = r.label();
            let _ = writeln!(
                o,
                "{name:<26} {:>26} {:>26} {:>26} {:>26} {:>12.5}",
                cell(i.iae_x1, p[0]),
                cell(i.iae_x3, p[1]),
                cell(i.eci, p[2]),
                cell(i.aice_100ms, p[3]),
                i.aice_1ms
            );
        }
    }
    let _ = writeln!(
        o,
        "\n{:<26} {:>4} {:>7} {:>10} {:>14} {:>13} {:>13} {:>6}",
        "run", "case", "stable", "max|u| [N]", "peak |e3| [m]", "e3<5cm [s]", "e3<1cm [s]", "guard"
    );
    for r in runs {
        let st = &r.summary.stats;
        let name = r.label();
        let stable = match st.fell_at_s {
            None => "yes".to_owned(),
            Some(t) => format!("fell {t:.1}s"),
        };
        let _ = writeln!(
            o,
            "{name:<26} {:>4} {stable:>7} {:>10.2} {:>14.3} {:>13} {:>13} {:>6}",
            r.case,
            st.max_abs_u,
            st.peak_cart_error,
            opt_s(st.settle_5cm_s),
            opt_s(st.settle_1cm_s),
            r.summary.guard_activations
        );
    }
    o.push_str(
        "\nIAE and ECI are means over the 1 ms samples (N = 100001); AICE@100ms samples u every 0.1 s \
         (N = 1001), the reading that matches the published tables; AICE@1ms uses every sample.\n",
    );
    o
}

/// Writes `paper.json` (the nine runs of the paper's readings) and
/// `paper-alternatives.json` (the other readings), returning their paths.
pub fn write_json(dir: &Path, runs: &[PaperRun]) -> Result<[PathBuf; 2]> {
    let main: Vec<_> = runs
        .iter()
        .filter(|r| r.variant.is_none())
        .map(PaperRecord::new)
        .collect();
    let alt: Vec<_> = runs
        .iter()
        .filter(|r| r.variant.is_some())
        .map(PaperRecord::new)
        .collect();
    let a = dir.join("paper.json");
    let b = dir.join("paper-alternatives.json");
    std::fs::write(&a, serde_json::to_string_pretty(&main)?)
        .with_context(|| format!("writing {}", a.display()))?;
    std::fs::write(&b, serde_json::to_string_pretty(&alt)?)
        .with_context(|| format!("writing {}", b.display()))?;
    Ok([a, b])
}

/// The JSON printed on stdout with `--json`: the same records as `paper.json`.
pub fn json(runs: &[PaperRun]) -> Result<String> {
    let main: Vec<_> = runs
        .iter()
        .filter(|r| r.variant.is_none())
        .map(PaperRecord::new)
        .collect();
    Ok(serde_json::to_string_pretty(&main)?)
}
