//! The axes of the fault space a campaign sweeps, and the values each takes.
//!
//! Each axis is a knob of the scenario ([`crate::knob`], where its name, unit, bounds and
//! field are defined once, for `monitor run`'s options too).
//!
//! Values are written as text, on the command line and in a campaign file:
//! - `A..B:S`, a range from A to B by steps of S (B included; it must land on
//!   the grid), e.g. `0ms..20ms:1ms` or `0..2e-3:5e-4`;
//! - `A..B`, a continuous range, for random and Latin-hypercube sampling;
//! - `a,b,c`, a list, e.g. `1024,4096,16384`;
//! - `a`, a single value: a fixed setting of the whole campaign.
//!
//! Latency axes need a unit on each number (`ns`, `us`, `ms`, `s`).

use serde::{Deserialize, Serialize};

/// One dimension of the fault space: a knob a sweep may vary ([`Knob::axes`]).
pub use crate::knob::Knob as Axis;

/// The values of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Values {
    /// From `start` to `end` by `step` (both ends included).
    Grid {
        /// First value.
        start: f64,
        /// Last value.
        end: f64,
        /// Step.
        step: f64,
        /// Number of values.
        count: u64,
    },
    /// Anywhere within `[start, end]` (random and Latin-hypercube sampling only).
    Continuous {
        /// Lower end.
        start: f64,
        /// Upper end.
        end: f64,
    },
    /// These values.
    List(Vec<f64>),
}

impl Values {
    /// Parses `A..B:S`, `A..B`, `a,b,c` or `a` for `axis`, checking every value.
    pub fn parse(axis: Axis, text: &str) -> Result<Self, String> {
        let text = text.trim();
        let num = |t: &str| axis.parse_number(t);
        let values = if let Some((a, rest)) = text.split_once("..") {
            let (b, step) = match rest.split_once(':') {
                Some((b, s)) => (b, Some(s)),
                None => (rest, None),
            };
            let (start, end) = (num(a)?, num(b)?);
            if end < start {
                return Err(format!(
                    "'{text}': the end {end} is below the start {start}"
                ));
            }
            match step {
                None => Self::Continuous { start, end },
                Some(s) => {
                    let step = num(s)?;
                    if step <= 0.0 {
                        return Err(format!("'{text}': the step must be > 0"));
                    }
                    let n = ((end - start) / step).round();
                    let tol = 1e-9 * step.max(end.abs());
                    if (start + n * step - end).abs() > tol {
                        return Err(format!(
                            "'{text}': the steps of {step} from {start} do not land on {end}"
                        ));
                    }
                    if n >= 1e6 {
                        return Err(format!("'{text}': more than a million values"));
                    }
                    Self::Grid {
                        start,
                        end,
                        step,
                        count: n as u64 + 1,
                    }
                }
            }
        } else {
            let v: Vec<f64> = text.split(',').map(num).collect::<Result<_, _>>()?;
            Self::List(v)
        };
        for v in values.grid().unwrap_or_default() {
            axis.check(v).map_err(|e| format!("'{text}': {e}"))?;
        }
        if let Self::Continuous { start, end } = values {
            for v in [start, end] {
                axis.check(v).map_err(|e| format!("'{text}': {e}"))?;
            }
            if axis.is_integer() {
                return Err(format!(
                    "'{text}': {axis} takes whole numbers: give a step or a list"
                ));
            }
        }
        Ok(values)
    }

    /// The discrete values, in order; `None` for a continuous range. The steps of a range are
    /// the decimals they name: `0..2e-2:2e-3` has 0.018, not `9 * 0.002` = 0.018000000000000002.
    pub fn grid(&self) -> Option<Vec<f64>> {
        match self {
            Self::Grid {
                start, step, count, ..
            } => Some(
                (0..*count)
                    .map(|i| decimal(start + i as f64 * step))
                    .collect(),
            ),
            Self::List(v) => Some(v.clone()),
            Self::Continuous { .. } => None,
        }
    }

    /// The smallest and largest value.
    pub fn bounds(&self) -> (f64, f64) {
        match self {
            Self::Grid { start, end, .. } | Self::Continuous { start, end } => (*start, *end),
            Self::List(v) => v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                    (lo.min(x), hi.max(x))
                }),
        }
    }

    /// How the values read, e.g. `0..20:1 (21 values)`.
    pub fn describe(&self, axis: Axis) -> String {
        let u = if axis.unit() == "ms" { " ms" } else { "" };
        match self {
            Self::Grid {
                start,
                end,
                step,
                count,
            } => format!("{start}..{end}{u} by {step} ({count} values)"),
            Self::Continuous { start, end } => format!("{start}..{end}{u}, continuous"),
            Self::List(v) => format!(
                "{}{u}",
                v.iter().map(f64::to_string).collect::<Vec<_>>().join(", ")
            ),
        }
    }
}

/// `v` rounded to 15 significant digits (as many as an f64 always holds): the decimal a sum of
/// decimal steps was meant to be.
fn decimal(v: f64) -> f64 {
    format!("{v:.14e}").parse().unwrap_or(v)
}

#[cfg(test)]
// Expected values here are exact by construction.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn ranges_lists_and_units() {
        let v = Values::parse(Axis::MeasLatency, "0ms..20ms:1ms").unwrap();
        let g = v.grid().unwrap();
        assert_eq!(g.len(), 21);
        assert_eq!((g[0], g[3], g[20]), (0.0, 3.0, 20.0));
        let v = Values::parse(Axis::CmdLatency, "500us,2ms").unwrap();
        assert_eq!(v.grid().unwrap(), [0.5, 2.0]);
        let v = Values::parse(Axis::NoiseAngle, "0..2e-3:5e-4").unwrap();
        assert_eq!(v.grid().unwrap().len(), 5);
        // The decimals named, not the sums of steps: 9 * 0.002 is 0.018000000000000002.
        let v = Values::parse(Axis::NoiseAngle, "0..2e-2:2e-3").unwrap();
        assert_eq!(v.grid().unwrap()[9], 0.018);
        assert_eq!(v.grid().unwrap()[3], 0.006);
        let v = Values::parse(Axis::EncoderCpr, "1024,4096,16384").unwrap();
        assert_eq!(v.bounds(), (1024.0, 16384.0));
        assert_eq!(
            Values::parse(Axis::NoiseAngle, "0..1e-3").unwrap(),
            Values::Continuous {
                start: 0.0,
                end: 1e-3
            }
        );
        assert_eq!(
            Values::parse(Axis::ModelL, "-20").unwrap().grid().unwrap(),
            [-20.0]
        );
    }

    #[test]
    fn bad_values_say_why() {
        let e = Values::parse(Axis::MeasLatency, "0ms..20ms:3ms").unwrap_err();
        assert!(e.contains("do not land on 20"), "{e}");
        let e = Values::parse(Axis::MeasLatency, "0..20:1").unwrap_err();
        assert!(e.contains("needs a unit"), "{e}");
        let e = Values::parse(Axis::DropoutProb, "0..2:0.5").unwrap_err();
        assert!(e.contains("within [0, 1]"), "{e}");
        let e = Values::parse(Axis::NoiseAngle, "-1e-3").unwrap_err();
        assert!(e.contains(">= 0"), "{e}");
        let e = Values::parse(Axis::ModelMp, "-100,0").unwrap_err();
        assert!(e.contains("> -100"), "{e}");
        let e = Values::parse(Axis::DropoutBurst, "1..4").unwrap_err();
        assert!(e.contains("whole numbers"), "{e}");
        let e = Values::parse(Axis::DropoutBurst, "1.5").unwrap_err();
        assert!(e.contains("whole number"), "{e}");
        let e = Values::parse(Axis::NoiseAngle, "2e-3..1e-3:1e-4").unwrap_err();
        assert!(e.contains("below the start"), "{e}");
        let e = Values::parse(Axis::NoiseAngle, "abc").unwrap_err();
        assert!(e.contains("expected a number"), "{e}");
    }
}
