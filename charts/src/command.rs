//! `monitor plot` as one call from its options to what it prints ([`runtime::Done`]).

use crate::plot::{PlotArgs, run};
use anyhow::Result;
use runtime::Done;

/// `monitor plot`.
pub fn plot(a: &PlotArgs) -> Result<Done> {
    let plotted = run(a)?;
    let mut done = Done::ok("");
    for note in &plotted.notes {
        done.line(format_args!("{note}"));
    }
    done.line(format_args!(
        "wrote {} figures to {}",
        plotted.files.len(),
        a.out.display()
    ));
    Ok(done)
}
