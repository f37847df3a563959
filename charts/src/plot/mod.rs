//! `monitor plot RUN.mcap --out DIR [--from T --to T | --whole]`: the figures of a recorded
//! run, each as PNG and SVG:
//!
//! | file | what |
//! |---|---|
//! | `angle_error` | the true angle error e1 = x1, and the measured x1 the controller got |
//! | `cart_error` | the true cart error e3 = x3, and the measured x3 |
//! | `force` | the force applied at each tick, and the force commanded for each measurement |
//! | `leso_n1`, `leso_n2` | the LESO's estimates n1_hat, n2_hat against the true disturbances |
//! | `timing` | tick lateness, the round trip and its segments against the period ([`timing`]) |
//! | `timing_other` | the controller's execution time, the force's age, the monitor's lag |
//!
//! Every time plot marks the run's safety trips (a line labelled with the rule), the real-time
//! plant's stalls (shaded) and the fall (a dashed line), found in the recording ([`marks`]).
//! The window drawn ([`window`]) is the one asked for, or by default the whole run; a run that
//! tripped or fell is drawn up to a second after it, so that its controlled part is not
//! flattened by the free swing, and says so (`--whole` draws all of it). A title names any
//! window that is not the whole run.
//!
//! Long runs are decimated for drawing: the plant-time span is cut into 2000 buckets and each
//! keeps its smallest and largest value, so peaks and chattering stay visible. The timing
//! distributions are of the samples `monitor analyze` times (`observe::timing::samples`), in the
//! same window.

pub mod marks;
pub mod timing;
pub mod window;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use common::text::printable;

use crate::style::{self, Rgb, SIZE};
use crate::{
    Instants, PercentileFigure, Series, Spans, TimeFigure, TimeMarks, plot, plot_percentiles,
};
use marks::{FallSource, MarkLog, Marks};
use observe::analyze::{RecordedRun, WindowArgs};
use observe::timing::{Histograms, samples};
use record::Record;
use timing::timing_figures;
use window::{PlotWindow, Why, seconds};

/// Options of `monitor plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The recording (`run.mcap`).
    pub file: PathBuf,
    /// The directory to write the figures into (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The window of plant time (default: the whole run, or for a run that tripped or fell,
    /// up to 1 s after the first trip or fall).
    #[command(flatten)]
    pub window: WindowArgs,
    /// The whole run, even one that tripped or fell (by default drawn up to 1 s after it).
    #[arg(long, conflicts_with_all = ["from", "to"])]
    pub whole: bool,
}

/// What `monitor plot` did.
#[derive(Debug)]
pub struct Plotted {
    /// The files written.
    pub files: Vec<PathBuf>,
    /// Lines to tell the user: a window cut after a trip or fall, a figure that says it has
    /// nothing to draw.
    pub notes: Vec<String>,
}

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

const TRUE: Rgb = style::BLACK;
const OTHER: Rgb = style::GREEN;
const TRIP: Rgb = style::RED;
const FALL: Rgb = style::PURPLE;
const STALL: Rgb = style::ORANGE;

/// Trips labelled one by one on a plot; more are only counted in the legend.
const MAX_LABELLED: usize = 5;

/// One curve of a figure: its data, legend, colour and dash.
type Curve<'a> = (&'a Decimated, &'static str, Rgb, bool);

/// One figure: file name, title, y label and its two curves.
struct Figure<'a> {
    name: &'static str,
    title: String,
    y_label: &'static str,
    curves: [Curve<'a>; 2],
}

/// Runs `monitor plot`: returns the files written and what to tell the user.
pub fn run(a: &PlotArgs) -> Result<Plotted> {
    let asked = a.window.window()?;
    let recorded = RecordedRun::open(&a.file)?;
    let s = &recorded.scenario;
    // The marks first, for the default window ends after the first trip or fall.
    let mut log = MarkLog::new(s);
    recorded.for_each(|r| log.push(r))?;
    let marks = log.finish();
    let w = PlotWindow::choose(&marks, asked, a.whole);
    let (from, to) = w.analysis_window().bounds_ns();
    let mut curves = Curves::new(w.from_s, w.to_s.max(w.from_s + 1e-3));
    let mut timing = Histograms::new()?;
    recorded.for_each(|r| {
        if (from..=to).contains(&r.t_ns()) {
            curves.push(r);
            for (timer, ns) in samples(r, recorded.clock).iter() {
                timing.record(timer, ns);
            }
        }
    })?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let label = format!(
        "{} ({}, {} clock)",
        printable(&s.name),
        s.controller.kind().name(),
        recorded.clock.name()
    );
    let subtitle = w.title();
    let time_marks = time_marks(&marks.within(w.from_s, w.to_s));
    let mut out = Plotted {
        files: Vec::new(),
        notes: w.note().into_iter().collect(),
    };
    let t_range = Some((w.from_s, w.to_s.max(w.from_s + 1e-3)));
    // A window cut after a trip or fall fits its y axis to the controlled part before it.
    let (fit_until, time_subtitle) = match (w.why, &subtitle) {
        (Why::Cut(loss), Some(t)) => (
            Some(loss.t_s()),
            Some(format!("{t}; the y axis fits the part before it")),
        ),
        _ => (None, subtitle.clone()),
    };
    for f in figures(&curves, &label) {
        let points = f.series_points();
        let figure = TimeFigure {
            title: &f.title,
            subtitle: time_subtitle.as_deref(),
            y_label: f.y_label,
            series: &f.series(&points, fit_until),
            marks: &time_marks,
            t_range,
        };
        draw_both(&a.out, f.name, &mut out.files, |path| {
            plot(path, SIZE, &figure)
        })?;
    }
    for t in timing_figures(&timing, recorded.clock, s.tick_ns()) {
        let title = format!("{} — {label}", t.what);
        let figure = PercentileFigure {
            title: &title,
            subtitle: subtitle.as_deref(),
            curves: &t.curves,
            period_us: t.period_us,
            notes: &t.notes,
        };
        if t.curves.is_empty() {
            out.notes.push(format!(
                "{}: nothing to draw ({}): the figure says so",
                t.name,
                t.notes.join("; ")
            ));
        }
        draw_both(&a.out, t.name, &mut out.files, |path| {
            plot_percentiles(path, SIZE, &figure)
        })?;
    }
    Ok(out)
}

/// Draws one figure as `DIR/NAME.png` and `DIR/NAME.svg` with `draw`, and adds both to
/// `written`.
fn draw_both(
    dir: &Path,
    name: &str,
    written: &mut Vec<PathBuf>,
    draw: impl Fn(&Path) -> Result<()>,
) -> Result<()> {
    for ext in ["png", "svg"] {
        let path = dir.join(format!("{name}.{ext}"));
        draw(&path).with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(())
}

/// The marks of `m` as a time chart draws them: a line per trip labelled with its rule (the
/// first [`MAX_LABELLED`]), the fall as a dashed line (unless a `fallen` trip is the fall), and
/// the stalls shaded, counted in the legend.
pub fn time_marks(m: &Marks) -> TimeMarks {
    let mut marks = TimeMarks::default();
    if !m.trips.is_empty() {
        let legend = match m.trips.len() {
            1 => "safety trip: the force is zero from here".to_owned(),
            n => format!("safety trips: {n}, the force is zero from the first"),
        };
        marks.instants.push(Instants {
            legend,
            color: TRIP,
            dashed: false,
            at: m
                .trips
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    let text = if i < MAX_LABELLED {
                        format!("trip: {}", t.rule)
                    } else {
                        String::new()
                    };
                    (t.t_s, text)
                })
                .collect(),
        });
    }
    if let Some(fall) = m.fall().filter(|f| f.source == FallSource::Angle) {
        marks.instants.push(Instants {
            legend: format!("fall: |x1| past {}°", seconds(m.fall_angle_deg)),
            color: FALL,
            dashed: true,
            at: vec![(fall.t_s, "fell".to_owned())],
        });
    }
    if !m.stalls.is_empty() {
        marks.spans = Some(Spans {
            legend: format!(
                "plant stalls: {}, {} ms in all",
                m.stalls.len(),
                seconds(m.stalled_s() * 1e3)
            ),
            color: STALL,
            ranges: m.stalls.iter().map(|s| (s.from_s, s.to_s)).collect(),
        });
    }
    marks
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

impl Figure<'_> {
    /// The points of each curve.
    fn series_points(&self) -> Vec<(Vec<f64>, Vec<f64>)> {
        self.curves.iter().map(|(d, ..)| d.points()).collect()
    }

    /// The curves with points, as a chart draws them. With `fit_until`, only the points up to
    /// it set the y range: the rest of each curve is a second piece, without a legend entry,
    /// that may leave the frame.
    fn series<'p>(
        &self,
        points: &'p [(Vec<f64>, Vec<f64>)],
        fit_until: Option<f64>,
    ) -> Vec<Series<'p>> {
        let mut out = Vec::new();
        for (&(_, label, color, dashed), (t, y)) in self.curves.iter().zip(points) {
            let piece = |label: &str, range: std::ops::Range<usize>, bounds| Series {
                label: label.to_owned(),
                t: &t[range.clone()],
                y: &y[range],
                color,
                dashed,
                bounds,
            };
            // The first point past the cut; the second piece starts at the one before it.
            let cut = fit_until.map_or(t.len(), |c| t.partition_point(|&v| v <= c));
            if cut == 0 || cut == t.len() {
                if !t.is_empty() {
                    out.push(piece(label, 0..t.len(), true));
                }
            } else {
                out.push(piece(label, 0..cut, true));
                out.push(piece("", cut - 1..t.len(), false));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::safety::TripRule;
    use marks::{StallMark, TripMark};

    fn marks(trips: &[(f64, TripRule)], stalls: usize, fell_at_s: Option<f64>) -> Marks {
        Marks {
            trips: trips
                .iter()
                .map(|&(t_s, rule)| TripMark {
                    t_s,
                    rule,
                    tick: (t_s * 1e3) as u64,
                })
                .collect(),
            // One tick each, a second apart.
            stalls: (0..stalls)
                .map(|k| StallMark {
                    from_s: k as f64,
                    to_s: k as f64 + 0.001,
                })
                .collect(),
            fell_at_s,
            fall_angle_deg: 90.0,
            end_s: 100.0,
        }
    }

    #[test]
    fn every_trip_is_a_labelled_line_the_fall_a_dashed_one_and_the_stalls_are_counted() {
        let m = marks(&[(4.246, TripRule::Watchdog)], 3000, Some(5.1));
        let t = time_marks(&m);
        assert_eq!(t.instants.len(), 2);
        let (trips, fall) = (&t.instants[0], &t.instants[1]);
        assert_eq!(trips.at, [(4.246, "trip: watchdog".to_owned())]);
        assert_eq!(trips.legend, "safety trip: the force is zero from here");
        assert!(!trips.dashed && fall.dashed);
        assert_eq!(fall.at, [(5.1, "fell".to_owned())]);
        assert_eq!(fall.legend, "fall: |x1| past 90°");
        let stalls = t.spans.expect("stalls");
        assert_eq!(stalls.ranges.len(), 3000);
        // 3000 stalls of 1 ms.
        assert_eq!(stalls.legend, "plant stalls: 3000, 3000 ms in all");
    }

    #[test]
    fn a_fallen_trip_is_the_fall_and_many_trips_are_counted_not_all_labelled() {
        // The supervisor's fallen trip is the recorded fall: no second line for it.
        let t = time_marks(&marks(&[(2.0, TripRule::Fallen)], 0, None));
        assert_eq!(t.instants.len(), 1);
        assert_eq!(t.instants[0].at, [(2.0, "trip: fallen".to_owned())]);
        assert!(t.spans.is_none());
        let many: Vec<(f64, TripRule)> = (0..7).map(|k| (f64::from(k), TripRule::Track)).collect();
        let t = time_marks(&marks(&many, 0, None));
        let labelled = t.instants[0]
            .at
            .iter()
            .filter(|(_, l)| !l.is_empty())
            .count();
        assert_eq!((t.instants[0].at.len(), labelled), (7, MAX_LABELLED));
        assert_eq!(
            t.instants[0].legend,
            "safety trips: 7, the force is zero from the first"
        );
        // Nothing to mark: no marks.
        let none = time_marks(&marks(&[], 0, None));
        assert!(none.instants.is_empty() && none.spans.is_none());
    }
}
