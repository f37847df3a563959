//! The two charts `monitor plot` and the paper's figures are drawn as, on any `plotters`
//! backend (a path ending in `.svg` gets an SVG file, any other a PNG):
//!
//! * a time series ([`plot`]): curves against plant time, with marks at instants (vertical
//!   lines with a label, a safety trip say) and over spans of time (shaded, a stall say), and a
//!   legend saying what each is;
//! * a percentile chart ([`plot_percentiles`]), HdrHistogram's: latency against percentile, both
//!   on log axes (the percentile as its "number of nines", 1/(1-q)), with the period as a line.
//!
//! Both take a title and an optional second line under it (the window drawn, say).

use anyhow::Result;
use plotters::coord::Shift;
use plotters::coord::combinators::LogCoord;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

use crate::font::FONT;
use crate::labels::{duration_label, tick_label};
use crate::style::{self, NOTE_COLOUR, Rgb, TEXT};

/// One labelled curve of a chart.
pub struct Series<'a> {
    /// Legend entry; none if empty (a second piece of a curve).
    pub label: String,
    /// Time [s].
    pub t: &'a [f64],
    /// Values, one per time.
    pub y: &'a [f64],
    /// Line colour.
    pub color: Rgb,
    /// Dashed instead of solid.
    pub dashed: bool,
    /// Whether the curve sets the y range (false for a run that fell).
    pub bounds: bool,
}

/// Vertical lines at instants, all of one kind: one legend entry for them, and each its own
/// label on the chart.
pub struct Instants {
    /// Legend entry.
    pub legend: String,
    /// Line colour.
    pub color: Rgb,
    /// Dashed instead of solid.
    pub dashed: bool,
    /// Each line: its time [s] and its label on the chart (none if empty).
    pub at: Vec<(f64, String)>,
}

/// Spans of time shaded lightly, all of one kind, with one legend entry. A span narrower than
/// two pixels is drawn two pixels wide, so that every one shows.
pub struct Spans {
    /// Legend entry.
    pub legend: String,
    /// Shade colour (drawn at about a third of its strength).
    pub color: Rgb,
    /// The spans, `(from, to)` [s].
    pub ranges: Vec<(f64, f64)>,
}

/// What a time chart marks besides its curves.
#[derive(Default)]
pub struct TimeMarks {
    /// Vertical lines, by kind.
    pub instants: Vec<Instants>,
    /// Shaded spans, if any.
    pub spans: Option<Spans>,
}

impl TimeMarks {
    /// Legend entries the marks add.
    fn legend_entries(&self) -> usize {
        self.instants.len() + usize::from(self.spans.is_some())
    }
}

/// A time-series figure (see [`plot`]).
pub struct TimeFigure<'a> {
    /// The title.
    pub title: &'a str,
    /// A second, smaller line under the title.
    pub subtitle: Option<&'a str>,
    /// The y axis' label.
    pub y_label: &'a str,
    /// The curves.
    pub series: &'a [Series<'a>],
    /// The marks.
    pub marks: &'a TimeMarks,
    /// The time axis' range [s]; that of the curves if `None`.
    pub t_range: Option<(f64, f64)>,
}

/// One curve of a percentile chart: `(percentile as 1/(1-q), value)` points.
#[derive(Debug)]
pub struct Percentiles {
    /// Legend entry.
    pub label: String,
    /// The points, `x = 1/(1-q)` (1 at the median's left end, 10 at p90, 100 at p99, ...).
    pub points: Vec<(f64, f64)>,
    /// Line colour.
    pub color: Rgb,
}

/// A percentile figure (see [`plot_percentiles`]).
pub struct PercentileFigure<'a> {
    /// The title.
    pub title: &'a str,
    /// A second, smaller line under the title.
    pub subtitle: Option<&'a str>,
    /// The curves, values in microseconds.
    pub curves: &'a [Percentiles],
    /// The period [us], drawn as a horizontal line labelled with it.
    pub period_us: Option<f64>,
    /// Lines set under the chart: what it does not show, and why. Without curves they are
    /// all the figure says.
    pub notes: &'a [String],
}

/// A chart that can be drawn on any plotters backend.
trait Chart {
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

impl Chart for TimeFigure<'_> {
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw_time(root, self)
    }
}

impl Chart for PercentileFigure<'_> {
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw_percentiles(root, self)
    }
}

/// Draws `chart` into `path`: SVG if it ends in `.svg`, else PNG.
fn render(path: &Path, size: (u32, u32), chart: &impl Chart) -> Result<()> {
    crate::register_font()?;
    if path.extension().is_some_and(|e| e == "svg") {
        chart.draw_on(&SVGBackend::new(path, size).into_drawing_area())
    } else {
        chart.draw_on(&BitMapBackend::new(path, size).into_drawing_area())
    }
}

/// Draws `figure` on one chart with a title, axis labels, fine grid, marks and legend, into
/// `path` (SVG if it ends in `.svg`, else PNG) of `size` [px].
pub fn plot(path: &Path, size: (u32, u32), figure: &TimeFigure) -> Result<()> {
    render(path, size, figure)
}

/// Draws latency distributions as HdrHistogram's percentile plots: the value against the
/// percentile, on a log axis of `1/(1-q)` labelled 0 %, 90 %, 99 %, 99.9 %, ..., and a log
/// latency axis, into `path` (SVG if it ends in `.svg`, else PNG) of `size` [px].
pub fn plot_percentiles(path: &Path, size: (u32, u32), figure: &PercentileFigure) -> Result<()> {
    render(path, size, figure)
}

/// Height of the title line and of the subtitle line [px].
const TITLE_PX: (u32, u32) = (36, 24);

/// Fills `root` white, sets the title and the subtitle at its top, and returns the area
/// below them.
fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    subtitle: Option<&str>,
) -> Result<DrawingArea<DB, Shift>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let height = TITLE_PX.0 + subtitle.map_or(0, |_| TITLE_PX.1) + 8;
    let (top, rest) = root.split_vertically(height);
    let x = i32::try_from(root.dim_in_pixel().0 / 2)?;
    let center = |px: i32| (x, px);
    let style =
        |size| TextStyle::from((FONT, size).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
    top.draw_text(title, &style(TEXT.title), center(8))?;
    if let Some(s) = subtitle {
        top.draw_text(
            s,
            &style(18).color(&NOTE_COLOUR),
            center(8 + i32::try_from(TITLE_PX.0)?),
        )?;
    }
    Ok(rest)
}

/// A chart's frame under [`titled`]'s title: the style's, close under the title.
fn builder<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>) -> ChartBuilder<'_, 'static, DB> {
    let mut b = style::frame(root);
    b.margin_top(4);
    b
}

/// The range of the finite values of `values`, or `None` if there are none.
fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    (lo <= hi).then_some((lo, hi))
}

/// A legend's sample of a line at `at`, solid or dashed, 24 px wide.
macro_rules! legend_line {
    ($at:expr, $style:expr, $dashed:expr) => {{
        let gap = if $dashed { 3 } else { 0 };
        EmptyElement::at($at)
            + PathElement::new(vec![(0, 0), (12 - gap, 0)], $style)
            + PathElement::new(vec![(12 + gap, 0), (24, 0)], $style)
    }};
}

/// [`plot`] on any backend.
fn draw_time<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &TimeFigure) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = titled(root, f.title, f.subtitle)?;
    let (t0, t1) = f
        .t_range
        .or_else(|| finite_range(f.series.iter().flat_map(|s| s.t.iter().copied())))
        .unwrap_or((0.0, 1.0));
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    // The legend box as fractions of the plot area (about the size left by the margins and
    // label areas), to keep the curves clear of it.
    let legend_font: TextStyle = (FONT, TEXT.legend).into();
    let labels = f
        .series
        .iter()
        .map(|s| &s.label)
        .chain(f.marks.instants.iter().map(|i| &i.legend))
        .chain(f.marks.spans.iter().map(|s| &s.legend));
    let mut text_w = 0;
    for l in labels {
        text_w = text_w.max(root.estimate_text_size(l, &legend_font)?.0);
    }
    let (w, h) = area.dim_in_pixel();
    let (plot_w, plot_h) = (
        f64::from(w.saturating_sub(143)),
        f64::from(h.saturating_sub(77)),
    );
    let entries =
        f.series.iter().filter(|s| !s.label.is_empty()).count() + f.marks.legend_entries();
    let box_w = (f64::from(text_w) + 60.0) / plot_w.max(1.0);
    let box_h = (20.0 * entries as f64 + 32.0) / plot_h.max(1.0);
    let (lo, hi) = y_range(f.series, (t1 - box_w * (t1 - t0), box_h.min(0.5)));
    let mut chart = builder(&area).build_cartesian_2d(t0..t1, lo..hi)?;
    style::axes(&mut chart.configure_mesh(), TEXT)
        .x_desc("t [s]")
        .y_desc(f.y_label)
        .x_labels(11)
        .y_labels(11)
        .x_label_formatter(&|v| tick_label(*v, t1 - t0))
        .y_label_formatter(&|v| tick_label(*v, hi - lo))
        .max_light_lines(4)
        .draw()?;
    // Under the curves: the spans; over them, the lines at instants.
    if let Some(sp) = &f.marks.spans {
        draw_spans(&mut chart, sp, 2.0 * (t1 - t0) / plot_w.max(1.0))?;
    }
    for s in f.series {
        // One pixel: plotters draws wider lines as polygons, which leave gaps
        // in a chattering force.
        let color = RGBColor::from(s.color);
        let (style, mark) = (color.stroke_width(1), color.stroke_width(2));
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
        if !s.label.is_empty() {
            anno.label(&s.label)
                .legend(move |(x, y)| legend_line!((x, y), mark, s.dashed));
        }
    }
    draw_instants(root, &mut chart, &f.marks.instants)?;
    style::legend(&mut chart, TEXT.legend, SeriesLabelPosition::UpperRight)?;
    root.present()?;
    Ok(())
}

/// A time chart's plotting coordinates.
type TimeChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Shades `spans` over the chart's height, each at least `min_width` [s] wide, the overlapping
/// ones as one.
fn draw_spans<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    sp: &Spans,
    min_width: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (x, y) = (chart.x_range(), chart.y_range());
    let fill = RGBColor::from(sp.color).mix(0.35).filled();
    let merged = merge_spans(&sp.ranges, min_width, (x.start, x.end));
    chart
        .draw_series(
            merged
                .into_iter()
                .map(|(a, b)| Rectangle::new([(a, y.start), (b, y.end)], fill)),
        )?
        .label(&sp.legend)
        .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], fill));
    Ok(())
}

/// Draws the lines at `instants` over the chart's height, each labelled at its foot (stacked
/// when they are close), to the right of it or, near the right edge, to its left.
fn draw_instants<'a, DB: DrawingBackend + 'a>(
    root: &DrawingArea<DB, Shift>,
    chart: &mut TimeChart<'a, DB>,
    instants: &[Instants],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (lo, hi) = (chart.y_range().start, chart.y_range().end);
    let t1 = chart.x_range().end;
    let label_font: TextStyle = (FONT, 15).into();
    let mut placed: Vec<(i32, i32)> = Vec::new();
    for kind in instants {
        let style = RGBColor::from(kind.color).stroke_width(2);
        let lines = kind.at.iter().map(|&(t, _)| vec![(t, lo), (t, hi)]);
        let anno = if kind.dashed {
            chart.draw_series(lines.map(|p| DashedPathElement::new(p, 8, 5, style)))?
        } else {
            chart.draw_series(lines.map(|p| PathElement::new(p, style)))?
        };
        let dashed = kind.dashed;
        anno.label(&kind.legend)
            .legend(move |(x, y)| legend_line!((x, y), style, dashed));
        for (t, text) in kind.at.iter().filter(|(_, text)| !text.is_empty()) {
            let (tw, th) = root.estimate_text_size(text, &label_font)?;
            let (tw, th) = (i32::try_from(tw)?, i32::try_from(th)?);
            let (x, _) = chart.backend_coord(&(*t, lo));
            let right_edge = chart.backend_coord(&(t1, lo)).0;
            let dx = if x + tw + 10 > right_edge { -tw - 6 } else { 6 };
            let span = (x + dx - 2, x + dx + tw + 2);
            let stack = placed
                .iter()
                .filter(|p| p.0 < span.1 && span.0 < p.1)
                .count();
            placed.push(span);
            let dy = -8 - (th + 6) * (i32::try_from(stack)? + 1);
            let color = RGBColor::from(kind.color);
            chart.plotting_area().draw(
                &(EmptyElement::at((*t, lo))
                    + Rectangle::new(
                        [(dx - 3, dy - 2), (dx + tw + 3, dy + th + 3)],
                        WHITE.mix(0.85).filled(),
                    )
                    + Text::new(text.clone(), (dx, dy), label_font.color(&color))),
            )?;
        }
    }
    Ok(())
}

/// The spans within `range`, each widened to at least `min_width`, in order, overlapping ones
/// merged into one.
fn merge_spans(spans: &[(f64, f64)], min_width: f64, range: (f64, f64)) -> Vec<(f64, f64)> {
    let mut sorted: Vec<(f64, f64)> = spans
        .iter()
        .filter(|(a, b)| a.is_finite() && b.is_finite() && *b >= range.0 && *a <= range.1)
        .map(|&(a, b)| (a.max(range.0), b.max(a + min_width).min(range.1)))
        .collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, f64)> = Vec::new();
    for (a, b) in sorted {
        match merged.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => merged.push((a, b)),
        }
    }
    merged
}

/// [`plot_percentiles`] on any backend.
fn draw_percentiles<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    f: &PercentileFigure,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = titled(root, f.title, f.subtitle)?;
    let note_font: TextStyle = (FONT, 16).into();
    let note_px = 22;
    if f.curves.is_empty() {
        // Nothing to draw: the notes say why, in the middle, rather than empty axes.
        draw_message(root, &area, f.notes)?;
        root.present()?;
        return Ok(());
    }
    let (w, h) = area.dim_in_pixel();
    let notes = wrap(root, f.notes, &note_font, w.saturating_sub(140))?;
    let (area, notes_area) = if notes.is_empty() {
        (area, None)
    } else {
        let lines = u32::try_from(notes.len())?;
        let (a, n) = area.split_vertically(h.saturating_sub(note_px * lines + 6));
        (a, Some(n))
    };
    let x_max = f
        .curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0))
        .fold(100.0_f64, f64::max)
        .min(1e7);
    // n values reach 1/(1-q) = n: 10 001 of them end the axis at 99.99 %, not 99.999 %.
    let decades = (x_max.log10() - 0.01).ceil().max(2.0);
    let x_max = 10_f64.powf(decades);
    let legend_font: TextStyle = (FONT, TEXT.legend).into();
    let mut text_w = 0;
    for c in f.curves {
        text_w = text_w.max(root.estimate_text_size(&c.label, &legend_font)?.0);
    }
    let (w, h) = area.dim_in_pixel();
    let (plot_w, plot_h) = (
        f64::from(w.saturating_sub(143)),
        f64::from(h.saturating_sub(77)),
    );
    let entries = f.curves.len() + usize::from(f.period_us.is_some());
    let box_w = (f64::from(text_w) + 60.0) / plot_w.max(1.0);
    let box_h = (20.0 * entries as f64 + 32.0) / plot_h.max(1.0);
    let legend_x = 10_f64.powf(decades * box_w.min(1.0));
    let (y_lo, y_hi) = log_y_range(f.curves, f.period_us, (legend_x, box_h.min(0.6)));
    let y_decades = (y_hi / y_lo).log10().ceil().max(1.0);
    let mut chart =
        builder(&area).build_cartesian_2d((1.0..x_max).log_scale(), (y_lo..y_hi).log_scale())?;
    style::axes(&mut chart.configure_mesh(), TEXT)
        .x_desc("percentile")
        .y_desc("latency")
        .x_labels(decades as usize + 1)
        .y_labels(y_decades as usize + 1)
        .x_label_formatter(&|x| {
            // x = 1/(1-q): 1 -> 0 %, 10 -> 90 %, 100 -> 99 %, ...
            let q = 100.0 * (1.0 - 1.0 / x);
            let decimals = (x.log10().round() as usize).saturating_sub(2);
            format!("{q:.decimals$} %")
        })
        .y_label_formatter(&|v| duration_label(*v))
        .draw()?;
    for c in f.curves {
        let style = RGBColor::from(c.color).stroke_width(2);
        // A value below the axis (0 on a log axis) is drawn at its floor.
        let points = c.points.iter().map(|&(x, y)| (x.min(x_max), y.max(y_lo)));
        chart
            .draw_series(std::iter::once(PathElement::new(
                points.collect::<Vec<_>>(),
                style,
            )))?
            .label(&c.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
    }
    // Over the curves, so that its label reads.
    if let Some(p) = f.period_us {
        draw_period(root, &mut chart, p)?;
    }
    style::legend(&mut chart, TEXT.legend, SeriesLabelPosition::UpperLeft)?;
    if let Some(n) = notes_area {
        let style = note_font.color(&NOTE_COLOUR);
        for (i, l) in notes.iter().enumerate() {
            n.draw_text(
                l,
                &style,
                (110, i32::try_from(note_px)? * i32::try_from(i)?),
            )?;
        }
    }
    root.present()?;
    Ok(())
}

/// `notes` (or that there are no values) in the middle of `area`, for a chart with nothing to
/// draw.
fn draw_message<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    area: &DrawingArea<DB, Shift>,
    notes: &[String],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (w, h) = area.dim_in_pixel();
    let centre = TextStyle::from((FONT, 18).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
    let said = ["no timing values in this window".to_owned()];
    let notes = if notes.is_empty() { &said[..] } else { notes };
    let lines = wrap(root, notes, &centre, w.saturating_sub(140))?;
    let top = i32::try_from(h / 3)?;
    for (i, l) in lines.iter().enumerate() {
        area.draw_text(
            l,
            &centre,
            (i32::try_from(w / 2)?, top + 28 * i32::try_from(i)?),
        )?;
    }
    Ok(())
}

/// A percentile chart's plotting coordinates.
type PercentileChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// The period `p` [us] as a dashed line across the chart, in the legend and labelled at its
/// right end.
fn draw_period<'a, DB: DrawingBackend + 'a>(
    root: &DrawingArea<DB, Shift>,
    chart: &mut PercentileChart<'a, DB>,
    p: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let x_max = chart.x_range().end;
    let style = BLACK.stroke_width(2);
    let label = format!("period {}", duration_label(p));
    chart
        .draw_series(std::iter::once(DashedPathElement::new(
            vec![(1.0, p), (x_max, p)],
            10,
            6,
            style,
        )))?
        .label(&label)
        .legend(move |(x, y)| legend_line!((x, y), style, true));
    let font: TextStyle = (FONT, 16).into();
    let (tw, th) = root.estimate_text_size(&label, &font)?;
    let (tw, th) = (i32::try_from(tw)?, i32::try_from(th)?);
    chart.plotting_area().draw(
        &(EmptyElement::at((x_max, p))
            + Rectangle::new([(-tw - 12, -th - 8), (-4, -3)], WHITE.mix(0.85).filled())
            + Text::new(label.clone(), (-tw - 8, -th - 6), font)),
    )?;
    Ok(())
}

/// `texts` broken into lines at most `width` px wide in `font` (at spaces; a longer word
/// stays whole).
fn wrap<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    texts: &[String],
    font: &TextStyle,
    width: u32,
) -> Result<Vec<String>>
where
    DB::ErrorType: 'static,
{
    let mut lines = Vec::new();
    for text in texts {
        let mut line = String::new();
        for word in text.split(' ') {
            let longer = if line.is_empty() {
                word.to_owned()
            } else {
                format!("{line} {word}")
            };
            if !line.is_empty() && root.estimate_text_size(&longer, font)?.0 > width {
                lines.push(std::mem::replace(&mut line, word.to_owned()));
            } else {
                line = longer;
            }
        }
        lines.push(line);
    }
    Ok(lines)
}

/// The latency axis of a percentile chart [us]: from the decade at or below the smallest
/// positive value to above the largest value and the period, raised if needed so that the
/// legend, over `x <= legend.0` and the top fraction `legend.1` of the (log) axis, covers none
/// of the curves.
fn log_y_range(curves: &[Percentiles], period_us: Option<f64>, legend: (f64, f64)) -> (f64, f64) {
    let values = || curves.iter().flat_map(|c| c.points.iter().copied());
    let positive = finite_range(values().map(|p| p.1).filter(|&v| v > 0.0));
    let (min, max) = positive.unwrap_or((1.0, 1.0));
    let top = period_us.map_or(max, |p| max.max(p));
    // A hair below the decade, so that the axis labels the decade itself.
    let lo = 10_f64.powf(min.log10().floor()) * 0.999;
    // Room above the highest line for its label: a factor 2 (0.3 decades).
    let hi = top * 2.0;
    let under_legend = values()
        .filter(|&(x, _)| x <= legend.0)
        .map(|(_, y)| y.max(lo))
        .fold(lo, f64::max);
    // In log units: log(hi') - log(under) >= h (log(hi') - log(lo)).
    let (l_lo, l_under) = (lo.log10(), under_legend.log10());
    let needed = (l_under - legend.1 * l_lo) / (1.0 - legend.1);
    (lo, hi.max(10_f64.powf(needed) * 1.2))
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
    let Some((lo, hi)) = finite_range(points().map(|(_, y)| y)) else {
        return (-1.0, 1.0);
    };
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
// Expected values here are exact by construction (binary fractions, or computed the same way).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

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
    }

    #[test]
    fn spans_are_widened_to_a_pixel_cut_to_the_range_and_merged() {
        // A pixel is 0.125 s: the 1 ms stalls at 1 and 1.0625 s are a pixel wide each, and
        // overlap: one span 1-1.1875 s. The one past 6 s is cut at 6 s, the one at 20 s left out.
        let spans = [
            (5.0, 7.0),
            (1.0625, 1.0635),
            (1.0, 1.001),
            (3.0, 3.5),
            (20.0, 21.0),
        ];
        assert_eq!(
            merge_spans(&spans, 0.125, (0.0, 6.0)),
            vec![(1.0, 1.1875), (3.0, 3.5), (5.0, 6.0)]
        );
        assert!(merge_spans(&[(f64::NAN, 1.0)], 0.1, (0.0, 6.0)).is_empty());
    }

    #[test]
    fn the_latency_axis_spans_the_decades_of_the_values_and_the_period() {
        let curve = |points: Vec<(f64, f64)>| Percentiles {
            label: String::new(),
            points,
            color: crate::style::BLACK,
        };
        // 12 us to 9 ms with a 0 (drawn at the floor): from just below 10 us up to twice 9 ms.
        let c = [curve(vec![
            (1.0, 0.0),
            (1.0, 12.0),
            (10.0, 300.0),
            (1e4, 9000.0),
        ])];
        let (lo, hi) = log_y_range(&c, Some(1000.0), (1.0, 0.0));
        assert!(
            (lo - 9.99).abs() < 1e-9 && (hi - 18_000.0).abs() < 1e-6,
            "{lo} {hi}"
        );
        // All below the period: the period's line sets the top.
        let c = [curve(vec![(1.0, 20.0), (100.0, 80.0)])];
        assert_eq!(log_y_range(&c, Some(1000.0), (1.0, 0.0)).1, 2000.0);
        // A legend over the top half, as far right as the 80 us: the top rises clear of it,
        // log(hi / 1.2) - log(80) = log(80) - log(9.99), so hi = 1.2 * 80^2 / 9.99 = 768.8 us.
        let (_, hi) = log_y_range(&c, None, (200.0, 0.5));
        assert!((hi - 1.2 * 6400.0 / 9.99).abs() < 1e-6, "{hi}");
    }
}
