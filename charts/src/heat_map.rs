//! A heat map (the sweep's `maps/*.png`): a value over the levels of two axes, one panel per
//! kind of run (a controller, say) side by side, with one colour bar for them all. A cell is
//! one level of each axis; its colour is its value on the scale shared by the panels, or dark
//! grey where it has none (every run in it fell). A thick black line runs between the cells
//! that are "up" and those that are not (a stability boundary).

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::path::Path;

use crate::FONT;
use crate::labels::{sig, tidy};
use crate::style::NOTE_COLOUR;

/// Pixels per panel, and of the colour bar.
const PANEL: (u32, u32) = (430, 470);
const BAR: u32 = 150;
const MIN_WIDTH: u32 = 800;
/// A cell without a value.
const FELL: RGBColor = RGBColor(85, 85, 85);

/// One cell of a panel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Its value; `None` is drawn dark grey (every run in it fell).
    pub value: Option<f64>,
    /// On the good side of the boundary (at least half its runs stayed up, say).
    pub up: bool,
}

/// One panel: a title over it and its cells, `cells[x][y]` for the x and y axes' levels;
/// `None` where no run fell in the cell (left white).
pub struct Panel {
    /// Its title (a controller's name, say).
    pub title: String,
    /// The cells, by x level then y level.
    pub cells: Vec<Vec<Option<Cell>>>,
}

/// An axis of a map: its label and the value of each level (a bin's middle for a binned
/// axis), its ticks.
pub struct Axis {
    /// Its description, name and unit.
    pub label: String,
    /// Each level's value, labelled as [`tidy`] writes it (the axis says the unit).
    pub levels: Vec<f64>,
}

/// How the values become colours, on a scale shared by every panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// A fraction: 0 to 1, linear, the bar labelled with one decimal.
    Fraction,
    /// Positive values: log10 of their range over every panel, the bar labelled with the
    /// values themselves (four significant digits).
    Log,
}

/// A heat map (see [`plot_heat_map`]).
pub struct HeatMap<'a> {
    /// The title.
    pub title: &'a str,
    /// A line under the title, saying how the cells are made.
    pub note: &'a str,
    /// The horizontal axis.
    pub x: &'a Axis,
    /// The vertical axis.
    pub y: &'a Axis,
    /// The panels, left to right.
    pub panels: &'a [&'a Panel],
    /// The colour scale.
    pub scale: Scale,
}

/// Draws `map` into the PNG `path`: a panel of 430 x 470 px each and a colour bar, the title
/// and note over them, at least 800 px wide.
pub fn plot_heat_map(path: &Path, map: &HeatMap) -> Result<()> {
    crate::register_font()?;
    let n = map.panels.len() as u32;
    // Wide enough for the title and the note above the panels, whatever their number.
    let size = ((PANEL.0 * n + BAR).max(MIN_WIDTH), PANEL.1 + 70);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(70);
    head.draw(&Text::new(map.title, (16, 10), (FONT, 22)))?;
    head.draw(&Text::new(
        map.note,
        (16, 42),
        (FONT, 13).into_font().color(&NOTE_COLOUR),
    ))?;
    let (maps, rest) = body.split_horizontally(PANEL.0 * n);
    let (bar, _) = rest.split_horizontally(BAR);
    let range = range(map.scale, map.panels);
    for (p, area) in map.panels.iter().zip(maps.split_evenly((1, n as usize))) {
        draw_panel(&area, map, p, range)?;
    }
    draw_bar(&bar, map.scale, range)
}

/// The colour scale's range: log10 of the values' range over every panel, or 0..1 for a
/// fraction.
fn range(scale: Scale, panels: &[&Panel]) -> (f64, f64) {
    if scale == Scale::Fraction {
        return (0.0, 1.0);
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in panels
        .iter()
        .flat_map(|p| p.cells.iter().flatten().flatten())
        .filter_map(|c| c.value)
    {
        lo = lo.min(v.log10());
        hi = hi.max(v.log10());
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

/// The colour of `v` on the scale over `(lo, hi)`.
fn colour(scale: Scale, v: f64, (lo, hi): (f64, f64)) -> RGBColor {
    let x = match scale {
        Scale::Fraction => v,
        Scale::Log => v.log10(),
    };
    ViridisRGB::get_color(((x - lo) / (hi - lo)).clamp(0.0, 1.0))
}

/// The tick label of the level at `v`, if `v` is one (a whole number within the levels).
fn level_label(axis: &Axis, v: f64) -> String {
    let k = v.round();
    if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < axis.levels.len() {
        tidy(axis.levels[k as usize])
    } else {
        String::new()
    }
}

/// One panel: its cells, coloured, and the boundary between those up and those not.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    map: &HeatMap,
    p: &Panel,
    range: (f64, f64),
) -> Result<()> {
    let (nx, ny) = (map.x.levels.len(), map.y.levels.len());
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, 18))
        .margin(10)
        .x_label_area_size(48)
        .y_label_area_size(78)
        .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(nx.min(10))
        .y_labels(ny.min(12))
        .x_label_formatter(&|v| level_label(map.x, *v))
        .y_label_formatter(&|v| level_label(map.y, *v))
        .x_desc(&map.x.label)
        .y_desc(&map.y.label)
        .axis_desc_style((FONT, 15))
        .label_style((FONT, 12))
        .draw()?;
    let mut rects = Vec::new();
    for (x, col) in p.cells.iter().enumerate() {
        for (y, cell) in col.iter().enumerate() {
            let Some(cell) = cell else { continue };
            let fill = cell.value.map_or(FELL, |v| colour(map.scale, v, range));
            let (x, y) = (x as f64, y as f64);
            rects.push(Rectangle::new(
                [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                fill.filled(),
            ));
        }
    }
    chart.draw_series(rects)?;
    chart.draw_series(
        boundary(&p.cells)
            .into_iter()
            .map(|e| PathElement::new(e, BLACK.stroke_width(3))),
    )?;
    Ok(())
}

/// The boundary: the cell edges between a cell up and its neighbour not.
fn boundary(cells: &[Vec<Option<Cell>>]) -> Vec<Vec<(f64, f64)>> {
    let (nx, ny) = (cells.len(), cells.first().map_or(0, Vec::len));
    let up = |x: usize, y: usize| cells[x][y].map(|c| c.up);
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
    edges
}

/// The colour bar over `(lo, hi)`, labelled in the values' units.
fn draw_bar(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    scale: Scale,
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
        .y_label_formatter(&|v| match scale {
            Scale::Fraction => format!("{v:.1}"),
            Scale::Log => tidy(sig(10f64.powf(*v)).parse().unwrap_or(f64::NAN)),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_boundary_runs_between_cells_up_and_not() {
        let cell = |up| Some(Cell { value: None, up });
        // x 0: up, up; x 1: down, (empty).
        let cells = vec![vec![cell(true), cell(true)], vec![cell(false), None]];
        assert_eq!(boundary(&cells), vec![vec![(0.5, -0.5), (0.5, 0.5)]]);
        let panel = Panel {
            title: String::new(),
            cells: vec![vec![Some(Cell {
                value: Some(100.0),
                up: true,
            })]],
        };
        let (lo, hi) = range(Scale::Log, &[&panel]);
        assert!((lo - 1.95).abs() < 1e-12 && (hi - 2.05).abs() < 1e-12);
        assert_eq!(range(Scale::Fraction, &[&panel]), (0.0, 1.0));
    }
}
