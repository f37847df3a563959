//! Every chart of the project, drawn with `plotters` in one style.
//!
//! | module | what |
//! |---|---|
//! | `font` | the embedded DejaVu Sans every chart is set in |
//! | `chart` | the chart kinds: a time series with marks, spans and a legend ([`TimeFigure`]), and a percentile chart ([`PercentileFigure`]) |
//! | `plot` | `monitor plot`: a recorded run's figures (errors, force, LESO estimates, timing), as PNG and SVG |
//!
//! The paper's figures (`lab::figures`), the tuner's convergence, the pole-zero map and the
//! sweep's heat maps use `font` and `chart` from here. It may use `common`, `link`, `record`
//! and `observe`; it starts no process.

pub mod chart;
pub mod command;
pub mod font;
pub mod plot;

pub use chart::{
    Instants, PercentileFigure, Percentiles, Series, Spans, TimeFigure, TimeMarks, plot,
    plot_percentiles,
};
pub use font::{FONT, register_font};
