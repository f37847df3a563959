//! The options the monitor's commands share, each defined once: the case / controller /
//! scenario choice (`case`), and the fault and safety knobs of `common::knob` as `monitor run`'s
//! options and `monitor sweep`'s axes (`faults`), generated from the knobs' one table.
//!
//! It may use `common` and `runtime`, and is used by `supervise` and `lab` alike, which do not
//! use each other.

pub mod case;
pub mod faults;

pub use case::{CaseArgs, parse_controller};
pub use faults::{AxisArgs, KnobArgs, parse_jitter};
