//! The axes of the fault space a campaign sweeps, and the values each takes.
//!
//! Each axis sets one field of the scenario (see [`Axis::apply`]), in a unit
//! chosen for reading: milliseconds for latencies, the scenario's own units
//! for noise and quantization, a probability and samples for dropout, and
//! per cent for the controller's model error.
//!
//! Values are written as text, on the command line and in a campaign file:
//! - `A..B:S`, a range from A to B by steps of S (B included; it must land on
//!   the grid), e.g. `0ms..20ms:1ms` or `0..2e-3:5e-4`;
//! - `A..B`, a continuous range, for random and Latin-hypercube sampling;
//! - `a,b,c`, a list, e.g. `1024,4096,16384`;
//! - `a`, a single value: a fixed setting of the whole campaign.
//!
//! Latency axes need a unit on each number (`ns`, `us`, `ms`, `s`).

use crate::faults::JitterKind;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::time::Duration;

/// One dimension of the fault space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// Fixed latency of the measurement link (plant -> controller) [ms].
    MeasLatency,
    /// Fixed latency of the command link (controller -> plant) [ms].
    CmdLatency,
    /// Jitter scale of the measurement link [ms] (distribution: the campaign's `jitter`).
    MeasJitter,
    /// Jitter scale of the command link [ms].
    CmdJitter,
    /// Gaussian noise std on the angle x1 [rad].
    NoiseAngle,
    /// Gaussian noise std on the angular rate x2 [rad/s].
    NoiseRate,
    /// Gaussian noise std on the cart position x3 [m].
    NoiseCart,
    /// Gaussian noise std on the cart velocity x4 [m/s].
    NoiseCartVel,
    /// Angle encoder counts per revolution (0 = no quantization).
    QuantCpr,
    /// Cart position resolution [m] (0 = no quantization).
    CartResolution,
    /// Probability that a dropout burst starts at a sample.
    Dropout,
    /// Dropout burst length [samples].
    DropoutBurst,
    /// Error of the controller's model of m_p [%].
    ModelMp,
    /// Error of the controller's model of m_t [%].
    ModelMt,
    /// Error of the controller's model of L [%].
    ModelL,
}

impl Axis {
    /// Every axis, in the order campaigns list them.
    pub const ALL: [Self; 15] = [
        Self::MeasLatency,
        Self::CmdLatency,
        Self::MeasJitter,
        Self::CmdJitter,
        Self::NoiseAngle,
        Self::NoiseRate,
        Self::NoiseCart,
        Self::NoiseCartVel,
        Self::QuantCpr,
        Self::CartResolution,
        Self::Dropout,
        Self::DropoutBurst,
        Self::ModelMp,
        Self::ModelMt,
        Self::ModelL,
    ];

    /// The name in campaign files (`meas_latency`); on the command line with dashes.
    pub fn name(self) -> &'static str {
        match self {
            Self::MeasLatency => "meas_latency",
            Self::CmdLatency => "cmd_latency",
            Self::MeasJitter => "meas_jitter",
            Self::CmdJitter => "cmd_jitter",
            Self::NoiseAngle => "noise_angle",
            Self::NoiseRate => "noise_rate",
            Self::NoiseCart => "noise_cart",
            Self::NoiseCartVel => "noise_cart_vel",
            Self::QuantCpr => "quant_cpr",
            Self::CartResolution => "cart_resolution",
            Self::Dropout => "dropout",
            Self::DropoutBurst => "dropout_burst",
            Self::ModelMp => "model_mp",
            Self::ModelMt => "model_mt",
            Self::ModelL => "model_l",
        }
    }

    /// Parses a name (`meas_latency` or `meas-latency`; `latency` is `meas_latency`).
    pub fn from_name(s: &str) -> Option<Self> {
        let s = s.replace('-', "_");
        if s == "latency" {
            return Some(Self::MeasLatency);
        }
        Self::ALL.into_iter().find(|a| a.name() == s)
    }

    /// The unit of its values.
    pub fn unit(self) -> &'static str {
        match self {
            Self::MeasLatency | Self::CmdLatency | Self::MeasJitter | Self::CmdJitter => "ms",
            Self::NoiseAngle => "rad",
            Self::NoiseRate => "rad/s",
            Self::NoiseCart | Self::CartResolution => "m",
            Self::NoiseCartVel => "m/s",
            Self::QuantCpr => "counts/rev",
            Self::Dropout => "probability",
            Self::DropoutBurst => "samples",
            Self::ModelMp | Self::ModelMt | Self::ModelL => "%",
        }
    }

    /// The column name in result files: the name with its unit, e.g. `meas_latency_ms`.
    pub fn column(self) -> String {
        let unit = match self.unit() {
            "ms" => "_ms",
            "rad" => "_rad",
            "rad/s" => "_rad_s",
            "m" => "_m",
            "m/s" => "_m_s",
            "%" => "_pct",
            _ => "",
        };
        format!("{}{unit}", self.name())
    }

    /// Whether values are times written with a unit.
    pub fn is_time(self) -> bool {
        self.unit() == "ms"
    }

    /// Whether values must be whole numbers.
    pub fn is_integer(self) -> bool {
        self == Self::DropoutBurst
    }

    /// Whether it is a latency or jitter of a link.
    pub fn is_latency(self) -> bool {
        self.is_time()
    }

    /// Whether it is sensor noise.
    pub fn is_noise(self) -> bool {
        matches!(
            self,
            Self::NoiseAngle | Self::NoiseRate | Self::NoiseCart | Self::NoiseCartVel
        )
    }

    /// Of two values, whether `a` is the smaller fault: no latency, noise,
    /// dropout or model error is least; of encoder resolutions the finest
    /// (0, no quantization, finest of all).
    pub fn less_fault(self, a: f64, b: f64) -> bool {
        match self {
            Self::QuantCpr => {
                let key = |v: f64| if v == 0.0 { f64::INFINITY } else { v };
                key(a) > key(b)
            }
            Self::ModelMp | Self::ModelMt | Self::ModelL => a.abs() < b.abs(),
            _ => a < b,
        }
    }

    /// Checks one value against what the field accepts.
    pub fn check(self, v: f64) -> Result<(), String> {
        if !v.is_finite() {
            return Err(format!("{v}: must be a finite number"));
        }
        match self {
            Self::Dropout if !(0.0..=1.0).contains(&v) => {
                Err(format!("{v}: a probability must be within [0, 1]"))
            }
            Self::DropoutBurst if v < 1.0 || v.fract() != 0.0 || v > f64::from(u32::MAX) => {
                Err(format!("{v}: a burst length must be a whole number >= 1"))
            }
            Self::ModelMp | Self::ModelMt | Self::ModelL if v <= -100.0 => Err(format!(
                "{v}: must be > -100 (the controller's parameter must stay positive)"
            )),
            Self::ModelMp | Self::ModelMt | Self::ModelL => Ok(()),
            _ if v < 0.0 => Err(format!("{v}: must be >= 0")),
            _ => Ok(()),
        }
    }

    /// Sets this axis's field of `s` to `v` (in the axis's unit). Jitter axes
    /// also set the link's jitter distribution to `jitter` where it has none.
    pub fn apply(self, s: &mut Scenario, v: f64, jitter: JitterKind) {
        let f = &mut s.faults;
        let set_jitter = |l: &mut crate::faults::Latency| {
            l.jitter_us = v * 1e3;
            if l.jitter == JitterKind::None {
                l.jitter = jitter;
            }
        };
        match self {
            Self::MeasLatency => f.measurement_latency.fixed_us = v * 1e3,
            Self::CmdLatency => f.command_latency.fixed_us = v * 1e3,
            Self::MeasJitter => set_jitter(&mut f.measurement_latency),
            Self::CmdJitter => set_jitter(&mut f.command_latency),
            Self::NoiseAngle => f.noise.std[0] = v,
            Self::NoiseRate => f.noise.std[1] = v,
            Self::NoiseCart => f.noise.std[2] = v,
            Self::NoiseCartVel => f.noise.std[3] = v,
            Self::QuantCpr => f.quantization.encoder_counts_per_rev = v,
            Self::CartResolution => f.quantization.cart_resolution_m = v,
            Self::Dropout => f.dropout.probability = v,
            Self::DropoutBurst => f.dropout.burst = v as u32,
            Self::ModelMp => s.model_error.m_p_pct = v,
            Self::ModelMt => s.model_error.m_t_pct = v,
            Self::ModelL => s.model_error.l_pct = v,
        }
    }

    /// A value for labels: times in ms, others as the shortest exact text.
    pub fn label(self, v: f64) -> String {
        if self.is_time() {
            format!("{v} ms")
        } else {
            format!("{v}")
        }
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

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
        let num = |t: &str| parse_number(axis, t);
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

/// A number for `axis`: a time with its unit for latency axes (as ms), a plain number otherwise.
fn parse_number(axis: Axis, t: &str) -> Result<f64, String> {
    let t = t.trim();
    if axis.is_time() {
        if t == "0" {
            return Ok(0.0);
        }
        let d: Duration = humantime::parse_duration(t)
            .map_err(|e| format!("'{t}': {e} (a latency needs a unit, e.g. 2ms or 500us)"))?;
        Ok(d.as_nanos() as f64 / 1e6)
    } else {
        t.parse::<f64>()
            .map_err(|e| format!("'{t}': {e} (expected a number)"))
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
        let v = Values::parse(Axis::QuantCpr, "1024,4096,16384").unwrap();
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
        let e = Values::parse(Axis::Dropout, "0..2:0.5").unwrap_err();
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

    #[test]
    fn names_and_least_fault() {
        assert_eq!(Axis::from_name("latency"), Some(Axis::MeasLatency));
        assert_eq!(Axis::from_name("noise-angle"), Some(Axis::NoiseAngle));
        assert_eq!(Axis::from_name("bogus"), None);
        assert_eq!(Axis::MeasLatency.column(), "meas_latency_ms");
        assert_eq!(Axis::ModelL.column(), "model_l_pct");
        assert!(Axis::QuantCpr.less_fault(0.0, 16384.0));
        assert!(Axis::QuantCpr.less_fault(16384.0, 1024.0));
        assert!(Axis::ModelMp.less_fault(-5.0, 10.0));
        assert!(Axis::NoiseAngle.less_fault(0.0, 1e-4));
    }

    #[test]
    fn apply_sets_the_field_in_its_unit() {
        let mut s = Scenario::paper(2, crate::control::ControllerKind::Hrntsmc).unwrap();
        Axis::MeasLatency.apply(&mut s, 2.5, JitterKind::Uniform);
        Axis::CmdJitter.apply(&mut s, 0.5, JitterKind::Exponential);
        Axis::NoiseCart.apply(&mut s, 1e-4, JitterKind::None);
        Axis::DropoutBurst.apply(&mut s, 3.0, JitterKind::None);
        Axis::ModelMt.apply(&mut s, -10.0, JitterKind::None);
        assert_eq!(s.faults.measurement_latency.fixed_us, 2500.0);
        assert_eq!(s.faults.command_latency.jitter_us, 500.0);
        assert_eq!(s.faults.command_latency.jitter, JitterKind::Exponential);
        assert_eq!(s.faults.noise.std[2], 1e-4);
        assert_eq!(s.faults.dropout.burst, 3);
        assert_eq!(s.model_error.m_t_pct, -10.0);
        s.validate().unwrap();
    }
}
