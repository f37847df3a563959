//! A pole-zero map (`monitor linearize`'s `pole_zero.png`): poles as crosses and zeros as
//! circles in the s-plane, on square axes about the origin with the imaginary axis drawn.

use anyhow::Result;
use plotters::prelude::*;
use std::path::Path;

use crate::style::{self, Rgb, TextSizes};

/// Size of the map [px].
const SIZE: (u32, u32) = (900, 800);

/// Its text, a little smaller than a time series'.
const TEXT: TextSizes = TextSizes {
    title: 24,
    axis: 18,
    ticks: 14,
    legend: 15,
};

/// Points of one kind in the s-plane: the poles of a system, or the zeros of a channel.
pub struct Roots {
    /// Legend entry, after "poles: " or "zeros: ".
    pub label: String,
    /// Their colour.
    pub color: Rgb,
    /// Each as `(re, im)`.
    pub at: Vec<(f64, f64)>,
}

/// A pole-zero map (see [`plot_pole_zero`]).
pub struct PoleZeroMap<'a> {
    /// The title.
    pub title: &'a str,
    /// The poles, by system.
    pub poles: &'a [Roots],
    /// The zeros, by channel.
    pub zeros: &'a [Roots],
}

/// Draws each of `roots` (`&[Roots]`) on `chart` as `marker`s (`Cross`, `Circle`), in the legend
/// as "`what`: its label".
macro_rules! roots {
    ($chart:expr, $roots:expr, $what:literal, $marker:ident) => {
        for roots in $roots {
            let c = RGBColor::from(roots.color);
            $chart
                .draw_series(
                    roots
                        .at
                        .iter()
                        .map(move |&p| $marker::new(p, 6, c.stroke_width(2))),
                )?
                .label(format!("{}: {}", $what, roots.label))
                .legend(move |(x, y)| $marker::new((x + 10, y), 5, c.stroke_width(2)));
        }
    };
}

/// Draws `map` into the PNG `path`: both axes from -r to r, r 15 % beyond the largest |re| or
/// |im| (at least 1, at most 10^4), the legend at the upper left.
pub fn plot_pole_zero(path: &Path, map: &PoleZeroMap) -> Result<()> {
    crate::register_font()?;
    let r = map
        .poles
        .iter()
        .chain(map.zeros)
        .flat_map(|roots| roots.at.iter())
        .map(|(x, y)| x.abs().max(y.abs()))
        .fold(1.0_f64, f64::max)
        .min(1e4)
        * 1.15;
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(map.title, (crate::FONT, TEXT.title))
        .margin(18)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(-r..r, -r..r)?;
    style::axes(&mut chart.configure_mesh(), TEXT)
        .x_desc("Re [1/s]")
        .y_desc("Im [rad/s]")
        .draw()?;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, -r), (0.0, r)],
        BLACK.stroke_width(1),
    )))?;
    roots!(chart, map.poles, "poles", Cross);
    roots!(chart, map.zeros, "zeros", Circle);
    style::legend(&mut chart, TEXT.legend, SeriesLabelPosition::UpperLeft)?;
    root.present()?;
    Ok(())
}
