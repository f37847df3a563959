//! The one style every chart is drawn in: the size of a figure, its colours, its text sizes,
//! its grid and its legend box. The chart kinds (`chart`, `convergence`, `pole_zero`,
//! `heat_map`) take them from here; the font is `font`'s, the numbers of the tick labels
//! `labels`'.

use plotters::chart::MeshStyle;
use plotters::coord::Shift;
use plotters::prelude::*;

/// A colour, as its red, green and blue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl From<Rgb> for RGBColor {
    fn from(c: Rgb) -> Self {
        RGBColor(c.0, c.1, c.2)
    }
}

// The palette: black, and matplotlib's "tab10" colours by name.

/// Black: a true value, a reference line.
pub const BLACK: Rgb = Rgb(0, 0, 0);
/// tab10's first colour.
pub const BLUE: Rgb = Rgb(31, 119, 180);
/// tab10's second colour.
pub const ORANGE: Rgb = Rgb(255, 127, 14);
/// tab10's third colour.
pub const GREEN: Rgb = Rgb(44, 160, 44);
/// tab10's fourth colour.
pub const RED: Rgb = Rgb(214, 39, 40);
/// tab10's fifth colour.
pub const PURPLE: Rgb = Rgb(148, 103, 189);
/// tab10's sixth colour.
pub const BROWN: Rgb = Rgb(140, 86, 75);
/// tab10's tenth colour.
pub const CYAN: Rgb = Rgb(23, 190, 207);
/// Grey: what the others are set against (the plant alone, say).
pub const GREY: Rgb = Rgb(120, 120, 120);
/// A paler grey: many points in the background.
pub const PALE_GREY: Rgb = Rgb(150, 150, 150);

/// The size of a figure [px] (a time series, a percentile chart, the tuner's convergence).
pub const SIZE: (u32, u32) = (1000, 600);

/// Secondary text: a subtitle, notes under or over a chart.
pub(crate) const NOTE_COLOUR: RGBColor = RGBColor(80, 80, 80);

/// Text sizes [px] of a title, an axis' description, its tick labels and the legend.
#[derive(Clone, Copy)]
pub(crate) struct TextSizes {
    pub title: u32,
    pub axis: u32,
    pub ticks: u32,
    pub legend: u32,
}

/// The text of a figure of [`SIZE`].
pub(crate) const TEXT: TextSizes = TextSizes {
    title: 26,
    axis: 20,
    ticks: 15,
    legend: 16,
};

/// A chart's frame in a figure of [`SIZE`]: its margins and the room for the axes' labels.
pub(crate) fn frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
) -> ChartBuilder<'_, 'static, DB> {
    let mut b = ChartBuilder::on(root);
    b.margin(18)
        .margin_right(35)
        .x_label_area_size(55)
        .y_label_area_size(90);
    b
}

/// The axes' look: their descriptions and tick labels in `text`'s sizes, and the grid, a line
/// at each tick and fainter ones between.
pub(crate) fn axes<'m, 'a, 'b, X: Ranged, Y: Ranged, DB: DrawingBackend>(
    mesh: &'m mut MeshStyle<'a, 'b, X, Y, DB>,
    text: TextSizes,
) -> &'m mut MeshStyle<'a, 'b, X, Y, DB> {
    mesh.axis_desc_style((crate::FONT, text.axis))
        .label_style((crate::FONT, text.ticks))
        .bold_line_style(RGBColor(190, 190, 190))
        .light_line_style(RGBColor(232, 232, 232))
}

/// The legend of every series drawn with a label, in a box at `position`, in `size` [px].
pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    size: u32,
    position: SeriesLabelPosition,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .label_font((crate::FONT, size))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor::from(BLACK))
        .position(position)
        .draw()?;
    Ok(())
}
