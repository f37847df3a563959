//! The options the monitor's commands share, each defined once: the case / controller /
//! scenario choice (`case`).
//!
//! It may use `common` and `runtime`, and is used by `supervise` and `lab` alike, which do not
//! use each other.

pub mod case;

pub use case::{CaseArgs, parse_controller};
