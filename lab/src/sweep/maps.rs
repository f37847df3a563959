//! Heat maps of a campaign: for each index and each pair of axes, one PNG
//! with a panel per controller. A cell is one level of each axis (its value,
//! or a bin of a continuous axis); its colour is the index's mean over the
//! runs in it that stayed up (all seeds, and the other axes whatever their
//! value), on a log scale shared by the panels. A dark grey cell is one where
//! every run fell. The black line is the stability boundary: it separates the
//! cells where at least half the runs stayed up from those where fewer did.
//! `stable__A__B.png` shows the fraction that stayed up itself.

use anyhow::{Context, Result};
use charts::heat_map::{self, HeatMap, Scale, plot_heat_map};
use common::campaign::aggregate::{self, Group, Levels, Metric};
use common::campaign::{Campaign, Row};
use common::control::ControllerKind;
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

/// The line under a map's title.
const NOTE: &str = "mean over seeds and the other axes, runs that stayed up; grey: every run fell; \
                    black line: stability boundary (half the runs up)";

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

/// An axis as the map shows it: its name and unit, and each level's value.
fn axis(l: &Levels) -> heat_map::Axis {
    heat_map::Axis {
        label: format!("{} [{}]", l.axis.name(), l.axis.unit()),
        levels: (0..l.len()).map(|k| l.value(k)).collect(),
    }
}

/// One map of `what` over `lx` x `ly`, a panel per controller, into `path`.
fn draw(path: &Path, what: Shown, panels: &[&Panel], lx: &Levels, ly: &Levels) -> Result<()> {
    let title = match what {
        Shown::Stable => format!(
            "fraction of runs that stayed up over {} x {}",
            lx.axis, ly.axis
        ),
        Shown::Index(m) => format!("{} over {} x {}", m.label(), lx.axis, ly.axis),
    };
    let panels: Vec<heat_map::Panel> = panels
        .iter()
        .map(|p| heat_map::Panel {
            title: p.kind.name().to_uppercase(),
            cells: p
                .cells
                .iter()
                .map(|col| {
                    col.iter()
                        .map(|g| {
                            g.as_ref().map(|g| heat_map::Cell {
                                value: cell_value(what, g),
                                up: g.stable_fraction() >= 0.5,
                            })
                        })
                        .collect()
                })
                .collect(),
        })
        .collect();
    let map = HeatMap {
        title: &title,
        note: NOTE,
        x: &axis(lx),
        y: &axis(ly),
        panels: &panels.iter().collect::<Vec<_>>(),
        scale: match what {
            Shown::Stable => Scale::Fraction,
            Shown::Index(_) => Scale::Log,
        },
    };
    plot_heat_map(path, &map)
}
