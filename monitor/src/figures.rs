//! The paper's Figures 4-14 as PNG files, drawn with `plotters` from the
//! decimated traces of `monitor paper`.
//!
//! Figures 4-6, 7-9 and 12-14 overlay the three controllers' angle error e1,
//! cart error e3 and force u in cases 1, 2 and 3; case 3 also overlays the runs
//! under other readings (`PaperRun::variant`), dashed. Figures 10-11 set the
//! LESO's estimates of n1 and n2 against the truth in the case-2 HRNTSMC run.
//! A run that fell is marked "(fell)" and the y range follows the runs that
//! stayed up, so a diverged curve leaves the frame instead of flattening the
//! others. A figure none of whose runs is given is skipped.
//!
//! Text is set in DejaVu Sans, embedded by the `dejavu` crate: no font is read
//! from the system.
//!
//! The chart drawing here (a time series with a legend, and a percentile chart) is also what
//! `monitor plot` draws a recorded run with; a path ending in `.svg` gets an SVG file, any
//! other a PNG.

use crate::paper::{PaperRun, Trace};
use anyhow::{Context, Result};
use common::control::ControllerKind;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Size of every figure [px].
const SIZE: (u32, u32) = (1000, 600);
/// The family name the embedded font is registered under.
pub(crate) const FONT: &str = "sans-serif";
/// Colours of the variant runs, in turn.
const VARIANT_COLORS: [RGBColor; 3] = [
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

/// Which signal a figure of Figures 4-9, 12-14 shows: file-name slug, what the
/// title says, y label and how to pick it from a trace.
type Signal = (
    &'static str,
    &'static str,
    &'static str,
    fn(&Trace) -> &[f64],
);

/// The three signals of each case, in the paper's order.
const SIGNALS: [Signal; 3] = [
    ("angle_error", "angle error e1", "e1 [rad]", |tr| {
        tr.e1.as_slice()
    }),
    ("cart_error", "cart error e3", "e3 [m]", |tr| {
        tr.e3.as_slice()
    }),
    ("force", "control force u", "u [N]", |tr| tr.u.as_slice()),
];

/// One labelled curve of a chart.
pub(crate) struct Series<'a> {
    /// Legend entry.
    pub label: String,
    /// Time [s].
    pub t: &'a [f64],
    /// Values, one per time.
    pub y: &'a [f64],
    /// Line colour.
    pub color: RGBColor,
    /// Dashed instead of solid.
    pub dashed: bool,
    /// Whether the curve sets the y range (false for a run that fell).
    pub bounds: bool,
}

/// Writes Figures 4-14 into `dir` (which must exist) and returns the paths written.
pub fn write_paper_figures(dir: &Path, runs: &[PaperRun]) -> Result<Vec<PathBuf>> {
    write_figures(dir, runs, SIZE)
}

/// `write_paper_figures` at `size` [px] (the tests draw small ones: it is faster).
fn write_figures(dir: &Path, runs: &[PaperRun], size: (u32, u32)) -> Result<Vec<PathBuf>> {
    register_font()?;
    let mut figures: Vec<(String, String, &str, Vec<Series>)> = Vec::new();
    for (case, first) in [(1_u8, 4_usize), (2, 7), (3, 12)] {
        for (k, &(slug, what, y_label, pick)) in SIGNALS.iter().enumerate() {
            let n = first + k;
            figures.push((
                format!("fig{n:02}_case{case}_{slug}.png"),
                format!("Figure {n} — case {case}: {what}"),
                y_label,
                case_series(runs, case, pick),
            ));
        }
    }
    let hrntsmc = runs
        .iter()
        .find(|r| r.case == 2 && r.controller == ControllerKind::Hrntsmc && r.variant.is_none());
    if let Some(tr) = hrntsmc.map(|r| &r.trace) {
        let estimates = [
            (10, "n1", "n1 [rad/s²]", &tr.n1, &tr.n1_hat),
            (11, "n2", "n2 [m/s²]", &tr.n2, &tr.n2_hat),
        ];
        for (n, name, y_label, truth, estimate) in estimates {
            let curves = [
                (format!("{name} (true)"), truth, BLACK, false),
                (
                    format!("{name}_hat (HRNTSMC LESO)"),
                    estimate,
                    controller_color(ControllerKind::Hrntsmc),
                    true,
                ),
            ];
            figures.push((
                format!("fig{n}_case2_{name}_estimate.png"),
                format!("Figure {n} — case 2: LESO estimate of the lumped disturbance {name}"),
                y_label,
                curves
                    .into_iter()
                    .map(|(label, y, color, dashed)| Series {
                        label,
                        t: &tr.t,
                        y,
                        color,
                        dashed,
                        bounds: true,
                    })
                    .collect(),
            ));
        }
    }
    figures.sort_by(|a, b| a.0.cmp(&b.0));
    let mut written = Vec::new();
    for (file, title, y_label, series) in figures.into_iter().filter(|f| !f.3.is_empty()) {
        let path = dir.join(&file);
        plot(&path, size, &title, y_label, &series)
            .with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// Registers the embedded DejaVu Sans under `FONT`, once per process.
pub(crate) fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    anyhow::ensure!(
        ok,
        "registering the embedded DejaVu Sans font: not a valid font"
    );
    Ok(())
}

/// The curves of one signal in one case: the three controllers, then (in case 3)
/// every variant run, dashed.
fn case_series(runs: &[PaperRun], case: u8, pick: fn(&Trace) -> &[f64]) -> Vec<Series<'_>> {
    let defaults = ControllerKind::ALL.iter().filter_map(|&k| {
        let run = runs
            .iter()
            .find(|r| r.case == case && r.controller == k && r.variant.is_none());
        run.map(|r| (r, controller_color(k)))
    });
    let variants = runs
        .iter()
        .filter(|r| case == 3 && r.case == case && r.variant.is_some());
    let variants = variants
        .zip(VARIANT_COLORS.iter().cycle())
        .map(|(r, &c)| (r, c));
    defaults
        .chain(variants)
        .map(|(r, color)| {
            let name = r.controller.name().to_uppercase();
            let label = r.variant.map_or(name.clone(), |v| format!("{name}, {v}"));
            let fell = if r.summary.stats.stable {
                ""
            } else {
                " (fell)"
            };
            Series {
                label: label + fell,
                t: &r.trace.t,
                y: pick(&r.trace),
                color,
                dashed: r.variant.is_some(),
                bounds: r.summary.stats.stable,
            }
        })
        .collect()
}

/// The line colour of a controller.
fn controller_color(k: ControllerKind) -> RGBColor {
    match k {
        ControllerKind::Chsmc => RGBColor(214, 39, 40),
        ControllerKind::Hntsmc => RGBColor(31, 119, 180),
        ControllerKind::Hrntsmc => RGBColor(44, 160, 44),
    }
}

/// A chart that can be drawn on any plotters backend.
trait Chart {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Draws `chart` into `path`: SVG if it ends in `.svg`, else PNG.
fn render(path: &Path, size: (u32, u32), chart: &impl Chart) -> Result<()> {
    if path.extension().is_some_and(|e| e == "svg") {
        chart.draw_on(&SVGBackend::new(path, size).into_drawing_area())
    } else {
        chart.draw_on(&BitMapBackend::new(path, size).into_drawing_area())
    }
}

/// A time-series chart (see [`plot`]).
struct TimeChart<'a> {
    size: (u32, u32),
    title: &'a str,
    y_label: &'a str,
    series: &'a [Series<'a>],
}

impl Chart for TimeChart<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw(root, self.size, self.title, self.y_label, self.series)
    }
}

/// Draws `series` on one chart with a title, axis labels, fine grid and legend, into `path`
/// (SVG if it ends in `.svg`, else PNG).
pub(crate) fn plot(
    path: &Path,
    size: (u32, u32),
    title: &str,
    y_label: &str,
    series: &[Series],
) -> Result<()> {
    let chart = TimeChart {
        size,
        title,
        y_label,
        series,
    };
    render(path, size, &chart)
}

/// A chart's frame: its title, margins and label areas.
fn builder<'a, 'b, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(root);
    b.caption(title, (FONT, 26))
        .margin(18)
        .margin_right(35)
        .x_label_area_size(55)
        .y_label_area_size(90);
    b
}

/// [`plot`] on any backend.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    size: (u32, u32),
    title: &str,
    y_label: &str,
    series: &[Series],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let ts = || {
        series
            .iter()
            .flat_map(|s| s.t.iter().copied())
            .filter(|v| v.is_finite())
    };
    let (t0, t1) = (ts().fold(0.0_f64, f64::min), ts().fold(0.0_f64, f64::max));
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    root.fill(&WHITE)?;
    // The legend box as fractions of the plot area (about the size left by the
    // margins, label areas and caption below), to keep the curves clear of it.
    let legend_font: TextStyle = (FONT, 16).into();
    let mut text_w = 0;
    for s in series {
        text_w = text_w.max(root.estimate_text_size(&s.label, &legend_font)?.0);
    }
    let (plot_w, plot_h) = (
        f64::from(size.0.saturating_sub(160)),
        f64::from(size.1.saturating_sub(140)),
    );
    let box_w = (f64::from(text_w) + 60.0) / plot_w.max(1.0);
    let box_h = (20.0 * series.len() as f64 + 32.0) / plot_h.max(1.0);
    let (lo, hi) = y_range(series, (t1 - box_w * (t1 - t0), box_h.min(0.5)));
    let mut chart = builder(root, title).build_cartesian_2d(t0..t1, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_label)
        .axis_desc_style((FONT, 20))
        .label_style((FONT, 15))
        .x_labels(11)
        .y_labels(11)
        .x_label_formatter(&|v| tick_label(*v, t1 - t0))
        .y_label_formatter(&|v| tick_label(*v, hi - lo))
        .bold_line_style(RGBColor(190, 190, 190))
        .light_line_style(RGBColor(232, 232, 232))
        .max_light_lines(4)
        .draw()?;
    for s in series {
        // One pixel: plotters draws wider lines as polygons, which leave gaps
        // in a chattering force.
        let (style, mark) = (s.color.stroke_width(1), s.color.stroke_width(2));
        let pieces = clip(s.t, s.y, lo, hi);
        let anno = if s.dashed {
            chart.draw_series(
                pieces
                    .iter()
                    .map(|p| DashedPathElement::new(p.iter().copied(), 9, 5, style)),
            )?
        } else {
            chart.draw_series(pieces.into_iter().map(|p| PathElement::new(p, style)))?
        };
        let gap = if s.dashed { 3 } else { 0 };
        anno.label(&s.label).legend(move |(x, y)| {
            EmptyElement::at((x, y))
                + PathElement::new(vec![(0, 0), (12 - gap, 0)], mark)
                + PathElement::new(vec![(12 + gap, 0), (24, 0)], mark)
        });
    }
    chart
        .configure_series_labels()
        .label_font(legend_font)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

/// One curve of a percentile chart: `(percentile as 1/(1-q), value)` points.
pub(crate) struct Percentiles {
    /// Legend entry.
    pub label: String,
    /// The points, `x = 1/(1-q)` (1 at the median's left end, 10 at p90, 100 at p99, ...).
    pub points: Vec<(f64, f64)>,
    /// Line colour.
    pub color: RGBColor,
}

/// A percentile chart (see [`plot_percentiles`]).
struct PercentileChart<'a> {
    title: &'a str,
    y_label: &'a str,
    curves: &'a [Percentiles],
}

impl Chart for PercentileChart<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw_percentiles(root, self.title, self.y_label, self.curves)
    }
}

/// Draws latency distributions as HdrHistogram's percentile plots: the value against the
/// percentile, on a log axis of `1/(1-q)` labelled 0 %, 90 %, 99 %, 99.9 %, ..., into `path`
/// (SVG if it ends in `.svg`, else PNG).
pub(crate) fn plot_percentiles(
    path: &Path,
    size: (u32, u32),
    title: &str,
    y_label: &str,
    curves: &[Percentiles],
) -> Result<()> {
    let chart = PercentileChart {
        title,
        y_label,
        curves,
    };
    render(path, size, &chart)
}

fn draw_percentiles<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    y_label: &str,
    curves: &[Percentiles],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let x_max = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0))
        .fold(100.0_f64, f64::max)
        .min(1e7);
    let decades = x_max.log10().ceil().max(2.0);
    let x_max = 10_f64.powf(decades);
    let y_max = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max)
        .max(1e-3)
        * 1.05;
    let mut chart =
        builder(root, title).build_cartesian_2d((1.0..x_max).log_scale(), 0.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc(y_label)
        .axis_desc_style((FONT, 20))
        .label_style((FONT, 15))
        .x_labels(decades as usize + 1)
        .x_label_formatter(&|x| {
            // x = 1/(1-q): 1 -> 0 %, 10 -> 90 %, 100 -> 99 %, ...
            let q = 100.0 * (1.0 - 1.0 / x);
            let decimals = (x.log10().round() as usize).saturating_sub(2);
            format!("{q:.decimals$} %")
        })
        .y_label_formatter(&|v| tick_label(*v, y_max))
        .bold_line_style(RGBColor(190, 190, 190))
        .light_line_style(RGBColor(232, 232, 232))
        .draw()?;
    for c in curves {
        let style = c.color.stroke_width(2);
        chart
            .draw_series(std::iter::once(PathElement::new(c.points.clone(), style)))?
            .label(&c.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()?;
    Ok(())
}

/// The y range: that of the finite values of the curves that set it (of all if
/// none does), with a 5 % margin, and the top raised if needed so that the
/// legend, over `t >= legend.0` and the top fraction `legend.1` of the range,
/// covers none of them.
fn y_range(series: &[Series], legend: (f64, f64)) -> (f64, f64) {
    let any_bounds = series.iter().any(|s| s.bounds);
    let points = || {
        series
            .iter()
            .filter(|s| s.bounds || !any_bounds)
            .flat_map(|s| s.t.iter().copied().zip(s.y.iter().copied()))
            .filter(|(t, y)| t.is_finite() && y.is_finite())
    };
    let (lo, hi) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, y)| {
        (lo.min(y), hi.max(y))
    });
    if lo > hi {
        return (-1.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * hi.abs().max(1e-3)
    };
    let (lo, hi) = (lo - pad, hi + pad);
    let under_legend = points()
        .filter(|&(t, _)| t >= legend.0)
        .fold(lo, |top, (_, y)| top.max(y));
    // The legend spans the top fraction h of [lo, top']: top' - under >= h (top' - lo).
    (
        lo,
        hi.max((under_legend - legend.1 * lo) / (1.0 - legend.1)),
    )
}

/// A tick label on an axis spanning `span`: as many decimals as a tenth of the
/// span needs, without trailing zeros or "-0".
fn tick_label(v: f64, span: f64) -> String {
    let decimals = (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize;
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

/// The pieces of the polyline (t, y) within `lo <= y <= hi`: cut where it
/// crosses a bound (at the crossing) and around values that are not finite.
fn clip(t: &[f64], y: &[f64], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    fn flush(pieces: &mut Vec<Vec<(f64, f64)>>, cur: &mut Vec<(f64, f64)>) {
        if cur.len() > 1 {
            pieces.push(std::mem::take(cur));
        }
        cur.clear();
    }
    let points: Vec<(f64, f64)> = t.iter().copied().zip(y.iter().copied()).collect();
    let (mut pieces, mut cur) = (Vec::new(), Vec::new());
    for w in points.windows(2) {
        let ((t0, y0), (t1, y1)) = (w[0], w[1]);
        let dy = y1 - y0;
        // The part [s0, s1] of the segment, as fractions of it, inside the band.
        let (s0, s1) = if !(t0.is_finite() && t1.is_finite() && dy.is_finite()) {
            (1.0, 0.0)
        } else if dy.abs() > 0.0 {
            let (a, b) = ((lo - y0) / dy, (hi - y0) / dy);
            (a.min(b).max(0.0), a.max(b).min(1.0))
        } else if (lo..=hi).contains(&y0) {
            (0.0, 1.0)
        } else {
            (1.0, 0.0)
        };
        if s0 > s1 {
            flush(&mut pieces, &mut cur);
            continue;
        }
        let at = |s: f64| (t0 + s * (t1 - t0), y0 + s * dy);
        if s0 > 0.0 || cur.is_empty() {
            flush(&mut pieces, &mut cur);
            cur.push(at(s0));
        }
        cur.push(at(s1));
        if s1 < 1.0 {
            flush(&mut pieces, &mut cur);
        }
    }
    flush(&mut pieces, &mut cur);
    pieces
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::PaperRun;
    use common::scenario::Scenario;

    /// A trace of `n` points over 2 s with e1, e3, u, n1, n2 from `f` and estimates near them.
    fn trace(n: usize, f: impl Fn(f64) -> f64) -> Trace {
        let t: Vec<f64> = (0..n).map(|i| 2.0 * i as f64 / (n - 1) as f64).collect();
        let y: Vec<f64> = t.iter().map(|&t| f(t)).collect();
        let hat: Vec<f64> = y.iter().map(|v| 0.9 * v).collect();
        Trace {
            e1: y.iter().map(|v| 0.1 * v).collect(),
            e3: y.clone(),
            u: y.iter().map(|v| 10.0 * v).collect(),
            n1: y.clone(),
            n2: y,
            n1_hat: hat.clone(),
            n2_hat: hat,
            t,
        }
    }

    /// The eleven files, in order.
    const FILES: [&str; 11] = [
        "fig04_case1_angle_error.png",
        "fig05_case1_cart_error.png",
        "fig06_case1_force.png",
        "fig07_case2_angle_error.png",
        "fig08_case2_cart_error.png",
        "fig09_case2_force.png",
        "fig10_case2_n1_estimate.png",
        "fig11_case2_n2_estimate.png",
        "fig12_case3_angle_error.png",
        "fig13_case3_cart_error.png",
        "fig14_case3_force.png",
    ];

    #[test]
    fn writes_all_eleven_figures_as_png() {
        let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        s.duration_s = 2.0;
        let summary = common::sim::simulate(&s, |_| {});
        let run = |controller, case, variant, stable, f: &dyn Fn(f64) -> f64| {
            let mut summary = summary;
            summary.stats.stable = stable;
            let trace = trace(200, f);
            PaperRun {
                controller,
                case,
                variant,
                summary,
                trace,
            }
        };
        let mut runs = Vec::new();
        for case in 1..=3_u8 {
            for (i, k) in ControllerKind::ALL.into_iter().enumerate() {
                let decay = move |t: f64| (-(t + i as f64)).exp() * (5.0 * t).cos();
                // The case-3 HRNTSMC falls and diverges: it must not set the y range.
                runs.push(if case == 3 && k == ControllerKind::Hrntsmc {
                    run(k, case, None, false, &|t| (8.0 * t).exp())
                } else {
                    run(k, case, None, true, &decay)
                });
            }
        }
        runs.push(run(
            ControllerKind::Hrntsmc,
            3,
            Some("LESO from x(0)"),
            true,
            &|t| (-t).exp(),
        ));

        let dir = std::env::temp_dir().join(format!("pendulum-figures-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Small figures: drawing 1000x600 ones takes ~0.5 s each in a debug build.
        let files = write_figures(&dir, &runs, (400, 240)).unwrap();
        let expected: Vec<PathBuf> = FILES.iter().map(|f| dir.join(f)).collect();
        assert_eq!(files, expected);
        for f in &files {
            let png = std::fs::read(f).unwrap();
            assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", f.display());
            // IHDR: width and height, big-endian, at bytes 16-23.
            assert_eq!(png[16..24], [0, 0, 1, 144, 0, 0, 0, 240], "{}", f.display());
        }
        // A missing directory is an error naming the file, not a panic.
        let err = write_figures(&dir.join("missing"), &runs, (400, 240)).unwrap_err();
        assert!(
            format!("{err:#}").contains("missing/fig04_case1_angle_error.png: "),
            "{err:#}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn clip_cuts_at_the_bounds() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let y = [0.0, 2.0, 0.0, f64::NAN, 0.5];
        let pieces = clip(&t, &y, -1.0, 1.0);
        assert_eq!(
            pieces,
            vec![vec![(0.0, 0.0), (0.5, 1.0)], vec![(1.5, 1.0), (2.0, 0.0)]]
        );
        assert_eq!(y_range(&[], (0.0, 0.2)), (-1.0, 1.0));
        assert_eq!(tick_label(-0.0001, 0.5), "0");
        assert_eq!(tick_label(0.150, 0.5), "0.15");
        assert_eq!(tick_label(40.0, 100.0), "40");
    }

    #[test]
    fn a_missing_run_skips_its_figures() {
        let dir = std::env::temp_dir();
        assert!(write_paper_figures(&dir, &[]).unwrap().is_empty());
    }
}
