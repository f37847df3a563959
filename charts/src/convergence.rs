//! A search's convergence (`monitor tune`'s `convergence.png`): every feasible score and the
//! best so far against the evaluation count, on a log axis, with a reference line.

use anyhow::Result;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::Path;

use crate::style::{self, BLUE, PALE_GREY, RED, SIZE, TEXT};

/// A search's scores (see [`plot_convergence`]).
pub struct Convergence<'a> {
    /// The title.
    pub title: &'a str,
    /// The score axis' label.
    pub y_label: &'a str,
    /// Each evaluation's number (from 1) and score, in the order run.
    pub scores: &'a [(usize, f64)],
    /// The score of the start (evaluation 0).
    pub start: f64,
    /// A score at or above this is of an infeasible candidate: not drawn.
    pub infeasible: f64,
    /// A dashed horizontal line: its score and its legend.
    pub reference: (f64, &'a str),
}

/// Draws every feasible score (grey points), the best so far from the start on (blue) and
/// the reference (dashed) against the evaluation count, on a log score axis, into the PNG
/// `path` of the style's size.
pub fn plot_convergence(path: &Path, c: &Convergence) -> Result<()> {
    crate::register_font()?;
    let feasible: Vec<(f64, f64)> = c
        .scores
        .iter()
        .filter(|(_, s)| *s < c.infeasible)
        .map(|&(i, s)| (i as f64, s))
        .collect();
    let best = best_so_far(c);
    let values = || {
        feasible
            .iter()
            .chain(&best)
            .map(|p| p.1)
            .chain((c.start < c.infeasible).then_some(c.start))
    };
    let lo = values().fold(f64::INFINITY, f64::min).min(0.9);
    let hi = values().fold(0.0_f64, f64::max).max(1.1);
    let hi = hi.min(lo * 1e4);
    let x_max = (c.scores.len().max(1)) as f64;
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = style::frame(&root)
        .caption(c.title, (crate::FONT, TEXT.title))
        .build_cartesian_2d(0.0..x_max, (lo * 0.95..hi * 1.05).log_scale())?;
    style::axes(&mut chart.configure_mesh(), TEXT)
        .x_desc("evaluation")
        .y_desc(c.y_label)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    let grey = RGBColor::from(PALE_GREY);
    chart
        .draw_series(
            feasible
                .iter()
                .filter(|p| p.1 <= hi)
                .map(|&p| Circle::new(p, 2, grey.filled())),
        )?
        .label("feasible candidates")
        .legend(move |(x, y)| Circle::new((x + 12, y), 3, grey.filled()));
    let blue = RGBColor::from(BLUE);
    chart
        .draw_series(LineSeries::new(best.iter().copied(), blue.stroke_width(2)))?
        .label("best so far")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], blue.stroke_width(2)));
    let red = RGBColor::from(RED);
    let (at, label) = c.reference;
    chart
        .draw_series(std::iter::once(DashedPathElement::new(
            vec![(0.0, at), (x_max, at)],
            9,
            5,
            red.stroke_width(1),
        )))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], red.stroke_width(1)));
    style::legend(&mut chart, TEXT.legend, SeriesLabelPosition::UpperRight)?;
    root.present()?;
    Ok(())
}

/// The best score so far, from the start (at 0) on, at each evaluation where it is feasible.
fn best_so_far(c: &Convergence) -> Vec<(f64, f64)> {
    let mut best = Vec::new();
    let mut b = c.start;
    if b < c.infeasible {
        best.push((0.0, b));
    }
    for &(i, s) in c.scores {
        if s < b {
            b = s;
        }
        if b < c.infeasible {
            best.push((i as f64, b));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_so_far_starts_at_the_start_and_skips_the_infeasible() {
        let c = Convergence {
            title: "",
            y_label: "",
            scores: &[(1, 5.0), (2, 0.5), (3, 0.8), (4, 0.25)],
            start: 10.0,
            infeasible: 2.0,
            reference: (1.0, ""),
        };
        assert_eq!(best_so_far(&c), [(2.0, 0.5), (3.0, 0.5), (4.0, 0.25)]);
        let c = Convergence { start: 1.5, ..c };
        assert_eq!(best_so_far(&c)[..2], [(0.0, 1.5), (1.0, 1.5)]);
    }
}
