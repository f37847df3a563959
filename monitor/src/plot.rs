//! `monitor plot RUN.mcap --out DIR [--from T --to T]`: the figures of a recorded run, each as
//! PNG and SVG:
//!
//! | file | what |
//! |---|---|
//! | `angle_error` | the true angle error e1 = x1, and the measured x1 the controller got |
//! | `cart_error` | the true cart error e3 = x3, and the measured x3 |
//! | `force` | the force applied at each tick, and the force commanded for each measurement |
//! | `leso_n1`, `leso_n2` | the LESO's estimates n1_hat, n2_hat against the true disturbances |
//! | `timing` | every timer's distribution as a percentile plot (HdrHistogram's convention) |
//!
//! Long runs are decimated for drawing: the plant-time span is cut into 2000 buckets and each
//! keeps its smallest and largest value, so peaks and chattering stay visible. The timing
//! distributions come from the same analysis as `monitor analyze` (in the same window).

use std::path::PathBuf;

use anyhow::{Context, Result};
use common::text::printable;
use plotters::style::RGBColor;

use crate::analysis::RunAnalysis;
use crate::analyze::{RecordedRun, WindowArgs};
use crate::figures::{Percentiles, Series, plot, plot_percentiles, register_font};
use crate::record::Record;
use crate::timing::Timer;

/// Options of `monitor plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The recording (`run.mcap`).
    pub file: PathBuf,
    /// The directory to write the figures into (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The window of plant time.
    #[command(flatten)]
    pub window: WindowArgs,
}

/// Size of every figure [px].
const SIZE: (u32, u32) = (1000, 600);

/// Buckets of plant time per curve.
const BUCKETS: usize = 2000;

/// The smallest and the largest point of a bucket, `(t, y)` each.
type Extremes = ((f64, f64), (f64, f64));

/// A curve decimated to the smallest and largest value of each bucket of plant time.
struct Decimated {
    t0: f64,
    width: f64,
    buckets: Vec<Option<Extremes>>,
}

impl Decimated {
    fn new(t0: f64, t1: f64) -> Self {
        Self {
            t0,
            width: ((t1 - t0) / BUCKETS as f64).max(1e-9),
            buckets: vec![None; BUCKETS],
        }
    }

    fn push(&mut self, t: f64, y: f64) {
        if !(t.is_finite() && y.is_finite()) {
            return;
        }
        let i = (((t - self.t0) / self.width) as usize).min(BUCKETS - 1);
        let b = &mut self.buckets[i];
        match b {
            None => *b = Some(((t, y), (t, y))),
            Some((lo, hi)) => {
                if y < lo.1 {
                    *lo = (t, y);
                }
                if y > hi.1 {
                    *hi = (t, y);
                }
            }
        }
    }

    /// The points, in time order.
    fn points(&self) -> (Vec<f64>, Vec<f64>) {
        let mut t = Vec::new();
        let mut y = Vec::new();
        for &(lo, hi) in self.buckets.iter().flatten() {
            let (a, b) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
            t.push(a.0);
            y.push(a.1);
            if b != a {
                t.push(b.0);
                y.push(b.1);
            }
        }
        (t, y)
    }
}

/// The curves of the figures, by name.
struct Curves {
    e1: Decimated,
    x1_measured: Decimated,
    e3: Decimated,
    x3_measured: Decimated,
    u_applied: Decimated,
    u_commanded: Decimated,
    n1: Decimated,
    n1_hat: Decimated,
    n2: Decimated,
    n2_hat: Decimated,
}

impl Curves {
    fn new(t0: f64, t1: f64) -> Self {
        let d = || Decimated::new(t0, t1);
        Self {
            e1: d(),
            x1_measured: d(),
            e3: d(),
            x3_measured: d(),
            u_applied: d(),
            u_commanded: d(),
            n1: d(),
            n1_hat: d(),
            n2: d(),
            n2_hat: d(),
        }
    }

    fn push(&mut self, r: &Record) {
        let t = r.t_ns() as f64 * 1e-9;
        match r {
            Record::Truth(x, _) => {
                self.e1.push(t, x.x[0]);
                self.e3.push(t, x.x[2]);
                self.u_applied.push(t, x.u_applied);
                self.n1.push(t, x.n1);
                self.n2.push(t, x.n2);
            }
            Record::Measurement(m, _) => {
                if m.valid & 1 != 0 {
                    self.x1_measured.push(t, m.x[0]);
                }
                if m.valid & 4 != 0 {
                    self.x3_measured.push(t, m.x[2]);
                }
            }
            Record::Command(c, _) => self.u_commanded.push(t, c.u),
            Record::Telemetry(tel, _) => {
                self.n1_hat.push(t, tel.n1_hat);
                self.n2_hat.push(t, tel.n2_hat);
            }
            Record::Event(..) => {}
        }
    }
}

const TRUE: RGBColor = RGBColor(0, 0, 0);
const OTHER: RGBColor = RGBColor(44, 160, 44);
const TIMER_COLORS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
];

/// One curve of a figure: its data, legend, colour and dash.
type Curve<'a> = (&'a Decimated, &'static str, RGBColor, bool);

/// One figure: file name, title, y label and its two curves.
struct Figure<'a> {
    name: &'static str,
    title: String,
    y_label: &'static str,
    curves: [Curve<'a>; 2],
}

/// Runs `monitor plot`: returns the files written.
pub fn run(a: &PlotArgs) -> Result<Vec<PathBuf>> {
    let w = a.window.window()?;
    let recorded = RecordedRun::open(&a.file)?;
    let s = &recorded.scenario;
    let t0 = w.from_s.unwrap_or(0.0);
    let t1 = w.to_s.unwrap_or(s.duration_s).max(t0 + 1e-3);
    let (from, to) = w.bounds_ns();
    let mut curves = Curves::new(t0, t1);
    let mut fold = RunAnalysis::new(s, recorded.clock).with_window(w);
    recorded.for_each(|r| {
        fold.push(r);
        if (from..=to).contains(&r.t_ns()) {
            curves.push(r);
        }
    })?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    register_font()?;
    let label = format!(
        "{} ({}, {} clock)",
        printable(&s.name),
        s.controller.kind().name(),
        recorded.clock.name()
    );
    let mut written = Vec::new();
    for f in figures(&curves, &label) {
        draw_figure(&a.out, &f, &mut written)?;
    }
    let timing = timing_curves(&fold);
    for ext in ["png", "svg"] {
        let path = a.out.join(format!("timing.{ext}"));
        plot_percentiles(
            &path,
            SIZE,
            &format!("timing — {label}"),
            "latency [us]",
            &timing,
        )
        .with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// The time-series figures.
fn figures<'a>(c: &'a Curves, label: &str) -> [Figure<'a>; 5] {
    let f = |name, what: &str, y_label, curves| Figure {
        name,
        title: format!("{what} — {label}"),
        y_label,
        curves,
    };
    [
        f(
            "angle_error",
            "angle error e1",
            "e1 [rad]",
            [
                (&c.e1, "x1 (true)", TRUE, false),
                (&c.x1_measured, "x1 (measured)", OTHER, true),
            ],
        ),
        f(
            "cart_error",
            "cart error e3",
            "e3 [m]",
            [
                (&c.e3, "x3 (true)", TRUE, false),
                (&c.x3_measured, "x3 (measured)", OTHER, true),
            ],
        ),
        f(
            "force",
            "force u",
            "u [N]",
            [
                (&c.u_applied, "u applied (plant)", TRUE, false),
                (&c.u_commanded, "u commanded (controller)", OTHER, true),
            ],
        ),
        f(
            "leso_n1",
            "LESO estimate of n1",
            "n1 [rad/s²]",
            [
                (&c.n1, "n1 (true)", TRUE, false),
                (&c.n1_hat, "n1_hat (LESO)", OTHER, true),
            ],
        ),
        f(
            "leso_n2",
            "LESO estimate of n2",
            "n2 [m/s²]",
            [
                (&c.n2, "n2 (true)", TRUE, false),
                (&c.n2_hat, "n2_hat (LESO)", OTHER, true),
            ],
        ),
    ]
}

/// Draws one figure as PNG and SVG into `dir`.
fn draw_figure(dir: &std::path::Path, f: &Figure<'_>, written: &mut Vec<PathBuf>) -> Result<()> {
    let points: Vec<(Vec<f64>, Vec<f64>)> = f.curves.iter().map(|(d, ..)| d.points()).collect();
    let series: Vec<Series> = f
        .curves
        .iter()
        .zip(&points)
        .filter(|(_, (t, _))| !t.is_empty())
        .map(|((_, label, color, dashed), (t, y))| Series {
            label: (*label).to_owned(),
            t,
            y,
            color: *color,
            dashed: *dashed,
            bounds: true,
        })
        .collect();
    for ext in ["png", "svg"] {
        let path = dir.join(format!("{}.{ext}", f.name));
        plot(&path, SIZE, &f.title, f.y_label, &series)
            .with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(())
}

/// Every timer with values, as a percentile curve in microseconds.
fn timing_curves(fold: &RunAnalysis) -> Vec<Percentiles> {
    let h = fold.histograms();
    Timer::ALL
        .iter()
        .zip(TIMER_COLORS)
        .filter(|(t, _)| !h.histogram(**t).is_empty())
        .map(|(t, color)| {
            let hist = h.histogram(*t);
            // n values resolve percentiles up to 1 - 1/n: the last point is the maximum there.
            let x_max = (hist.len() as f64).max(10.0);
            let mut points: Vec<(f64, f64)> = hist
                .iter_quantiles(1)
                .map(|v| {
                    let q = v.quantile_iterated_to();
                    let x = (1.0 / (1.0 - q).max(1e-12)).min(x_max);
                    (x, v.value_iterated_to() as f64 / 1_000.0)
                })
                .collect();
            points.insert(0, (1.0, hist.min() as f64 / 1_000.0));
            Percentiles {
                label: format!("{} (n = {})", t.tag(), hist.len()),
                points,
                color,
            }
        })
        .collect()
}
