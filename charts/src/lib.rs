//! Every chart of the project, drawn with `plotters` in one style. No other crate names
//! `plotters`: the chart functions here take plain data (slices, and small structs of numbers,
//! labels and colours defined here).
//!
//! | module | what |
//! |---|---|
//! | `style` | the one style: figure size, colours ([`Rgb`] and the palette), text sizes, grid, legend box |
//! | `font` | the embedded DejaVu Sans every chart is set in |
//! | `labels` | numbers as the axes write them (and the sweep's result files beside its maps) |
//! | `chart` | a time series with marks, spans and a legend ([`TimeFigure`]: `monitor plot`, the paper's Figures 4-14), and a percentile chart ([`PercentileFigure`]) |
//! | `convergence` | a search's scores against the evaluation count ([`Convergence`]: `monitor tune`) |
//! | `pole_zero` | poles and zeros in the s-plane ([`PoleZeroMap`]: `monitor linearize`) |
//! | `heat_map` | a value over two axes, a panel per kind of run ([`HeatMap`]: the sweep's maps) |
//! | `plot` | `monitor plot`: a recorded run's figures (errors, force, LESO estimates, timing), as PNG and SVG |
//!
//! `lab` gathers the data of the paper's figures, the tuner's convergence, the pole-zero map
//! and the sweep's heat maps, and draws them with these. This crate may use `common`, `link`,
//! `record` and `observe`; it starts no process.

pub mod chart;
pub mod command;
pub mod convergence;
pub mod font;
pub mod heat_map;
pub mod labels;
pub mod plot;
pub mod pole_zero;
pub mod style;

pub use chart::{
    Instants, PercentileFigure, Percentiles, Series, Spans, TimeFigure, TimeMarks, plot,
    plot_percentiles,
};
pub use convergence::{Convergence, plot_convergence};
pub use font::{FONT, register_font};
pub use heat_map::{HeatMap, plot_heat_map};
pub use pole_zero::{PoleZeroMap, Roots, plot_pole_zero};
pub use style::{Rgb, SIZE};
