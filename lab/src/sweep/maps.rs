//! Heat maps of a campaign: for each index and each pair of axes, one PNG
//! with a panel per controller. A cell is one level of each axis (its value,
//! or a bin of a continuous axis); its colour is the index's mean over the
//! runs in it that stayed up (all seeds, and the other axes whatever their
//! value), on a log scale shared by the panels. A dark grey cell is one where
//! every run fell. The black line is the stability boundary: it separates the
//! cells where at least half the runs stayed up from those where fewer did.
//! `stable__A__B.png` shows the fraction that stayed up itself.

use anyhow::{Context, Result};
use charts::{FONT, register_font};
use common::campaign::aggregate::{self, Group, Levels, Metric};
use common::campaign::{Campaign, Row};
use common::control::ControllerKind;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::path::{Path, PathBuf};

/// The indexes mapped.
const MAPPED: [Metric; 7] = [
    Metric::IaeX1,
    Metric::IaeX3,
    Metric::Eci,
    Metric::Aice100ms,
    Metric::Aice1ms,
    Metric::LesoN1Rms,
    Metric::LesoN2Rms,
];

/// Pixels per panel, and of the colour bar.
const PANEL: (u32, u32) = (430, 470);
const BAR: u32 = 150;
const MIN_WIDTH: u32 = 800;
const FELL: RGBColor = RGBColor(85, 85, 85);

/// What a map shows.
#[derive(Clone, Copy)]
enum Shown {
    Index(Metric),
    Stable,
}

/// One panel's cells: per (x level, y level), the runs in it summarised.
struct Panel {
    kind: ControllerKind,
    cells: Vec<Vec<Option<Group>>>,
}

/// Writes every map into `dir` and returns their paths (none with fewer than two axes of two levels or more).
pub fn write(dir: &Path, c: &Campaign, rows: &[Row]) -> Result<Vec<PathBuf>> {
    let bins = aggregate::default_bins(c.points().len());
    let levels: Vec<Levels> = (0..c.axes().len())
        .map(|i| Levels::new(c, i, bins))
        .collect();
    let usable: Vec<usize> = (0..levels.len())
        .filter(|&i| levels[i].len() >= 2)
        .collect();
    if usable.len() < 2 {
        return Ok(Vec::new());
    }
    register_font()?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut files = Vec::new();
    for (n, &i) in usable.iter().enumerate() {
        for &j in &usable[n + 1..] {
            let panels = panels(c, rows, &levels, i, j);
            let (a, b) = (levels[i].axis, levels[j].axis);
            let shown =
                std::iter::once(Shown::Stable).chain(MAPPED.iter().map(|&m| Shown::Index(m)));
            for what in shown {
                let with_data: Vec<&Panel> = panels
                    .iter()
                    .filter(|p| match what {
                        Shown::Stable => true,
                        Shown::Index(m) => {
                            !matches!(m, Metric::LesoN1Rms | Metric::LesoN2Rms)
                                || p.kind == ControllerKind::Hrntsmc
                        }
                    })
                    .collect();
                if with_data.is_empty() {
                    continue;
                }
                let name = match what {
                    Shown::Stable => "stable",
                    Shown::Index(m) => m.name(),
                };
                let path = dir.join(format!("{name}__{}__{}.png", a.name(), b.name()));
                draw(&path, what, &with_data, &levels[i], &levels[j])
                    .with_context(|| format!("drawing {}", path.display()))?;
                files.push(path);
            }
        }
    }
    Ok(files)
}

fn panels(c: &Campaign, rows: &[Row], levels: &[Levels], i: usize, j: usize) -> Vec<Panel> {
    let (lx, ly) = (&levels[i], &levels[j]);
    c.controllers()
        .into_iter()
        .map(|kind| {
            let mut bucket: Vec<Vec<Vec<&Row>>> = vec![vec![Vec::new(); ly.len()]; lx.len()];
            for r in rows.iter().filter(|r| r.controller == kind) {
                bucket[lx.of(r.values[i])][ly.of(r.values[j])].push(r);
            }
            Panel {
                kind,
                cells: bucket
                    .into_iter()
                    .map(|col| {
                        col.into_iter()
                            .map(|rs| (!rs.is_empty()).then(|| Group::of(rs)))
                            .collect()
                    })
                    .collect(),
            }
        })
        .collect()
}

/// The value a cell is coloured by, if any run in it stayed up.
fn cell_value(what: Shown, g: &Group) -> Option<f64> {
    match what {
        Shown::Stable => Some(g.stable_fraction()),
        Shown::Index(m) => g.mean(m).filter(|v| v.is_finite() && *v > 0.0),
    }
}

/// The colour scale: log10 of the index's range over every panel, or 0..1 for the stable fraction.
fn scale(what: Shown, panels: &[&Panel]) -> (f64, f64) {
    if let Shown::Stable = what {
        return (0.0, 1.0);
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in panels {
        for g in p.cells.iter().flatten().flatten() {
            if let Some(v) = cell_value(what, g) {
                lo = lo.min(v.log10());
                hi = hi.max(v.log10());
            }
        }
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-6 {
        (lo - 0.05, hi + 0.05)
    } else {
        (lo, hi)
    }
}

fn colour(what: Shown, v: f64, (lo, hi): (f64, f64)) -> RGBColor {
    let x = match what {
        Shown::Stable => v,
        Shown::Index(_) => v.log10(),
    };
    ViridisRGB::get_color(((x - lo) / (hi - lo)).clamp(0.0, 1.0))
}

fn draw(path: &Path, what: Shown, panels: &[&Panel], lx: &Levels, ly: &Levels) -> Result<()> {
    let n = panels.len() as u32;
    // Wide enough for the title and the note above the panels, whatever their number.
    let size = ((PANEL.0 * n + BAR).max(MIN_WIDTH), PANEL.1 + 70);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let title = match what {
        Shown::Stable => format!(
            "fraction of runs that stayed up over {} x {}",
            lx.axis, ly.axis
        ),
        Shown::Index(m) => format!("{} over {} x {}", m.label(), lx.axis, ly.axis),
    };
    let (head, body) = root.split_vertically(70);
    head.draw(&Text::new(title, (16, 10), (FONT, 22)))?;
    head.draw(&Text::new(
        "mean over seeds and the other axes, runs that stayed up; grey: every run fell; \
         black line: stability boundary (half the runs up)",
        (16, 42),
        (FONT, 13).into_font().color(&RGBColor(90, 90, 90)),
    ))?;
    let (maps, rest) = body.split_horizontally(PANEL.0 * n);
    let (bar, _) = rest.split_horizontally(BAR);
    let range = scale(what, panels);
    let (nx, ny) = (lx.len(), ly.len());
    for (p, area) in panels.iter().zip(maps.split_evenly((1, n as usize))) {
        let mut chart = ChartBuilder::on(&area)
            .caption(p.kind.name().to_uppercase(), (FONT, 18))
            .margin(10)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)?;
        let label = |l: &Levels, v: f64| {
            let k = v.round();
            if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < l.len() {
                short(l, k as usize)
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(nx.min(10))
            .y_labels(ny.min(12))
            .x_label_formatter(&|v| label(lx, *v))
            .y_label_formatter(&|v| label(ly, *v))
            .x_desc(axis_desc(lx))
            .y_desc(axis_desc(ly))
            .axis_desc_style((FONT, 15))
            .label_style((FONT, 12))
            .draw()?;
        let mut rects = Vec::new();
        for (x, col) in p.cells.iter().enumerate() {
            for (y, g) in col.iter().enumerate() {
                let Some(g) = g else { continue };
                let fill = cell_value(what, g).map_or(FELL, |v| colour(what, v, range));
                let (x, y) = (x as f64, y as f64);
                rects.push(Rectangle::new(
                    [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                    fill.filled(),
                ));
            }
        }
        chart.draw_series(rects)?;
        // The boundary: cell edges between "at least half up" and "fewer than half up".
        let up = |x: usize, y: usize| p.cells[x][y].as_ref().map(|g| g.stable_fraction() >= 0.5);
        let mut edges = Vec::new();
        for x in 0..nx {
            for y in 0..ny {
                let Some(here) = up(x, y) else { continue };
                if x + 1 < nx && up(x + 1, y).is_some_and(|o| o != here) {
                    let e = x as f64 + 0.5;
                    edges.push(vec![(e, y as f64 - 0.5), (e, y as f64 + 0.5)]);
                }
                if y + 1 < ny && up(x, y + 1).is_some_and(|o| o != here) {
                    let e = y as f64 + 0.5;
                    edges.push(vec![(x as f64 - 0.5, e), (x as f64 + 0.5, e)]);
                }
            }
        }
        chart.draw_series(
            edges
                .into_iter()
                .map(|e| PathElement::new(e, BLACK.stroke_width(3))),
        )?;
    }
    draw_bar(&bar, what, range)
}

fn axis_desc(l: &Levels) -> String {
    format!("{} [{}]", l.axis.name(), l.axis.unit())
}

/// A level's tick label: the value (no unit: the axis says it), or the bin's middle.
fn short(l: &Levels, k: usize) -> String {
    super::numbers::tidy(l.value(k))
}

fn draw_bar(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    what: Shown,
    (lo, hi): (f64, f64),
) -> Result<()> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(58)
        .margin_right(30)
        .y_label_area_size(82)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&|v| match what {
            Shown::Stable => format!("{v:.1}"),
            Shown::Index(_) => super::numbers::tidy(
                super::numbers::sig(10f64.powf(*v))
                    .parse()
                    .unwrap_or(f64::NAN),
            ),
        })
        .label_style((FONT, 12))
        .draw()?;
    let steps = 100;
    chart.draw_series((0..steps).map(|k| {
        let a = lo + (hi - lo) * f64::from(k) / f64::from(steps);
        let b = lo + (hi - lo) * f64::from(k + 1) / f64::from(steps);
        let c = ViridisRGB::get_color(f64::from(k) / f64::from(steps - 1));
        Rectangle::new([(0.0, a), (1.0, b)], c.filled())
    }))?;
    area.present()?;
    Ok(())
}
