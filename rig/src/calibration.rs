//! A rig's calibration (`rig.toml`): what the integers of a rig that speaks counts mean.
//!
//! A lab cart-pole's microcontroller reports raw encoder counts and takes an actuator value (a
//! PWM duty, a current setpoint), not radians and newtons. The calibration turns its counts into
//! the SI state the controller sees (the signs and units of `docs/rig-contract.md`) and the
//! controller's newtons into the actuator's unit, with the actuator's saturation and the rig's
//! own limits. The PC's driver (`rig::serial::SerialRig`) and the emulator read the same file;
//! `monitor run --rig-calibration` records it in `run.mcap`, so that an analysis knows what the
//! counts meant.
//!
//! ```toml
//! name = "bench cart-pole"
//!
//! [angle]                 # the pendulum's encoder
//! counts_per_rev = 4096   # counts per revolution (a 1024-line encoder in quadrature)
//! sign = 1                # 1: counts grow the way x1 grows (see the contract); -1: the other way
//! zero = 0                # the count at the upright
//!
//! [position]              # the cart's encoder
//! counts_per_m = 43956    # counts per metre of cart travel
//! sign = 1                # 1: counts grow towards +x3
//! zero = 0                # the count at the track's centre (x3 = 0)
//!
//! [actuator]
//! unit = "duty"           # what the value is, for reports ("duty", "mA", ...)
//! per_newton = 1000.0     # actuator units per newton on the cart (negative: wired the other way)
//! min = -30000            # its saturation: the rig is never sent less ...
//! max = 30000             # ... or more (within -32767..32767, the wire's i16; 0 is no force)
//!
//! [limits]                # the rig's own (optional)
//! force_n = 30.0          # the rig's own force limit: a command beyond it is applied clamped
//! track_m = [-0.4, 0.4]   # the rig's end stops: a scenario's safety.track_m must lie within
//! ```
//!
//! Every field is checked like a scenario's: an unknown key, a missing one or a broken rule is
//! refused naming the field and its line (`common::scenario::read_toml`). Pure but for [`Calibration::load`].

use common::check::{Check, GainError};
use common::safety::Safety;
use common::scenario::{ScenarioError, read_toml};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// The wire's actuator range (an `i16`, symmetric).
const ACTUATOR_RANGE: (i32, i32) = (-(i16::MAX as i32), i16::MAX as i32);

/// A rig's calibration: its encoders, its actuator and its own limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// A name for reports.
    #[serde(default)]
    pub name: String,
    /// The pendulum's encoder.
    pub angle: AngleEncoder,
    /// The cart's encoder.
    pub position: PositionEncoder,
    /// The force-to-actuator map and its saturation.
    pub actuator: Actuator,
    /// The rig's own limits.
    #[serde(default)]
    pub limits: RigLimits,
}

/// The pendulum's encoder: counts -> x1 [rad] and x2 [rad/s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AngleEncoder {
    /// Counts per revolution (4 times the lines of a quadrature encoder).
    pub counts_per_rev: f64,
    /// 1: counts grow the way x1 grows; -1: the other way.
    pub sign: i8,
    /// The count at the upright (x1 = 0).
    pub zero: i32,
}

/// The cart's encoder: counts -> x3 [m] and x4 [m/s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionEncoder {
    /// Counts per metre of cart travel.
    pub counts_per_m: f64,
    /// 1: counts grow towards +x3; -1: the other way.
    pub sign: i8,
    /// The count at the track's centre (x3 = 0).
    pub zero: i32,
}

/// The actuator: newtons on the cart -> the actuator's unit, and its saturation. On the wire the
/// actuator's value is a signed `i16` whose 0 is no force (what the rig's safe state applies):
/// a PWM's offset, a deadband, are the firmware's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// What the value is, for reports (`duty`, `mA`).
    #[serde(default = "default_unit")]
    pub unit: String,
    /// Actuator units per newton (negative: the motor is wired the other way).
    pub per_newton: f64,
    /// The least value the rig is ever sent.
    pub min: i32,
    /// The greatest value the rig is ever sent.
    pub max: i32,
}

fn default_unit() -> String {
    "count".to_owned()
}

/// The rig's own limits, which its firmware enforces whatever the PC sends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigLimits {
    /// The rig's own force limit [N]: a command beyond it is applied clamped to it. Absent: the
    /// actuator's saturation.
    #[serde(default)]
    pub force_n: Option<f64>,
    /// The rig's end stops [m]: a scenario's `safety.track_m` must lie within them.
    #[serde(default = "unbounded_track")]
    pub track_m: [f64; 2],
}

fn unbounded_track() -> [f64; 2] {
    [f64::NEG_INFINITY, f64::INFINITY]
}

impl Default for RigLimits {
    fn default() -> Self {
        Self {
            force_n: None,
            track_m: unbounded_track(),
        }
    }
}

impl Default for Calibration {
    /// The emulator's rig: the resolutions of a classic lab cart-pole (the Quanser IP02's
    /// manual lists 4096 counts per revolution for its pendulum and 2.275e-5 m per count for its
    /// cart, i.e. 43 956 counts/m), and an actuator of 1 mN per unit saturating at +-30 N, the
    /// paper's `u_max` (every controller clamps to it, so no command of the paper's cases is
    /// ever cut by the rig).
    fn default() -> Self {
        Self {
            name: "emulated serial cart-pole".to_owned(),
            angle: AngleEncoder {
                counts_per_rev: 4096.0,
                sign: 1,
                zero: 0,
            },
            position: PositionEncoder {
                counts_per_m: 43_956.0,
                sign: 1,
                zero: 0,
            },
            actuator: Actuator {
                unit: "mN".to_owned(),
                per_newton: 1000.0,
                min: -30_000,
                max: 30_000,
            },
            limits: RigLimits::default(),
        }
    }
}

/// One axis's counts per SI unit, sign and zero.
#[derive(Debug, Clone, Copy)]
struct Axis {
    per_unit: f64,
    sign: f64,
    zero: i32,
}

impl Axis {
    fn to_si(self, count: i32) -> f64 {
        self.sign * f64::from(count.wrapping_sub(self.zero)) / self.per_unit
    }
    fn rate_to_si(self, rate: i32) -> f64 {
        self.sign * f64::from(rate) / self.per_unit
    }
    fn to_count(self, v: f64) -> i32 {
        saturate(f64::from(self.zero) + (self.sign * v * self.per_unit).round())
    }
    fn rate_to_count(self, v: f64) -> i32 {
        saturate((self.sign * v * self.per_unit).round())
    }
}

/// The nearest `i32` (NaN: 0).
fn saturate(v: f64) -> i32 {
    if v.is_nan() {
        0
    } else {
        v.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
    }
}

impl Calibration {
    /// Parses and checks `rig.toml`; errors name the field and its line.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        read_toml(text, Self::validate)
    }

    /// Reads and checks the calibration file at `path` (at most a scenario's size).
    pub fn load(path: &std::path::Path) -> anyhow::Result<Self> {
        let text = runtime::read_text(
            path,
            "calibration file",
            common::scenario::MAX_SCENARIO_BYTES,
        )?;
        Self::from_toml_str(&text)
            .map_err(|e| anyhow::anyhow!("calibration file {}: {e}", path.display()))
    }

    /// The calibration as TOML.
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks every rule, naming the first field that breaks one.
    pub fn validate(&self) -> Result<(), GainError> {
        Check::positive("angle.counts_per_rev", self.angle.counts_per_rev)?;
        Check::positive("position.counts_per_m", self.position.counts_per_m)?;
        for (field, sign) in [
            ("angle.sign", self.angle.sign),
            ("position.sign", self.position.sign),
        ] {
            Check::rule(field, f64::from(sign), sign.abs() == 1, "must be 1 or -1")?;
        }
        let a = &self.actuator;
        Check::finite("actuator.per_newton", a.per_newton)?;
        Check::rule(
            "actuator.per_newton",
            a.per_newton,
            a.per_newton != 0.0,
            "must not be 0 (no force could be asked for)",
        )?;
        for (field, v) in [("actuator.min", a.min), ("actuator.max", a.max)] {
            Check::rule(
                field,
                f64::from(v),
                (ACTUATOR_RANGE.0..=ACTUATOR_RANGE.1).contains(&v),
                "must be within -32767..32767 (the wire carries an i16)",
            )?;
        }
        Check::rule(
            "actuator.min",
            f64::from(a.min),
            a.min < 0,
            "must be below 0 (0 is no force: the actuator must push both ways)",
        )?;
        Check::rule(
            "actuator.max",
            f64::from(a.max),
            a.max > 0,
            "must be above 0 (0 is no force: the actuator must push both ways)",
        )?;
        if let Some(f) = self.limits.force_n {
            Check::positive("limits.force_n", f)?;
            Check::rule(
                "limits.force_n",
                f,
                f <= self.saturation_n() * (1.0 + 1e-9),
                "must be within the actuator's saturation (its smaller end, in newtons)",
            )?;
        }
        let [lo, hi] = self.limits.track_m;
        Check::rule("limits.track_m[0]", lo, !lo.is_nan(), "must be a number")?;
        Check::rule("limits.track_m[1]", hi, !hi.is_nan(), "must be a number")?;
        Check::rule(
            "limits.track_m[1]",
            hi,
            lo < 0.0 && 0.0 < hi,
            "must be above 0, with track_m[0] below 0 (x3 = 0 is the track's centre)",
        )?;
        Ok(())
    }

    /// The smaller end of the actuator's saturation, in newtons: the largest force the rig can
    /// apply in both directions.
    pub fn saturation_n(&self) -> f64 {
        let a = &self.actuator;
        let ends = [a.min, a.max].map(|v| (f64::from(v) / a.per_newton).abs());
        ends[0].min(ends[1])
    }

    /// The rig's own force limit [N]: `limits.force_n`, or the actuator's saturation.
    pub fn force_limit_n(&self) -> f64 {
        self.limits.force_n.unwrap_or_else(|| self.saturation_n())
    }

    /// The actuator range the rig applies: its saturation, cut to the rig's force limit.
    pub fn actuator_range(&self) -> (i16, i16) {
        let a = &self.actuator;
        let f = self.force_limit_n();
        let ends = [-f, f].map(|u| u * a.per_newton);
        let (lo, hi) = (ends[0].min(ends[1]), ends[0].max(ends[1]));
        let lo = (lo.ceil() as i32).max(a.min);
        let hi = (hi.floor() as i32).min(a.max);
        (to_i16(lo), to_i16(hi))
    }

    /// Checks a scenario against the rig: its safety track must lie within the rig's end stops,
    /// so that the supervisor trips before the cart hits them.
    pub fn check_scenario(&self, safety: &Safety) -> Result<(), String> {
        let [lo, hi] = self.limits.track_m;
        let [s_lo, s_hi] = safety.track_m;
        if safety.enabled && (s_lo < lo || s_hi > hi) {
            return Err(format!(
                "the scenario's safety.track_m [{s_lo}, {s_hi}] m reaches beyond the rig's end \
                 stops, limits.track_m [{lo}, {hi}] m in its calibration: narrow the scenario's \
                 track"
            ));
        }
        Ok(())
    }

    fn axes(&self) -> (Axis, Axis) {
        (
            Axis {
                per_unit: self.angle.counts_per_rev / TAU,
                sign: f64::from(self.angle.sign),
                zero: self.angle.zero,
            },
            Axis {
                per_unit: self.position.counts_per_m,
                sign: f64::from(self.position.sign),
                zero: self.position.zero,
            },
        )
    }

    /// The SI state `[x1 rad, x2 rad/s, x3 m, x4 m/s]` of the counts `[angle, angle rate
    /// counts/s, position, position rate counts/s]`.
    pub fn to_state(&self, counts: [i32; 4]) -> [f64; 4] {
        let (a, p) = self.axes();
        [
            a.to_si(counts[0]),
            a.rate_to_si(counts[1]),
            p.to_si(counts[2]),
            p.rate_to_si(counts[3]),
        ]
    }

    /// The counts a rig reports for the SI state `x` (the nearest; what the emulator sends).
    pub fn to_counts(&self, x: [f64; 4]) -> [i32; 4] {
        let (a, p) = self.axes();
        [
            a.to_count(x[0]),
            a.rate_to_count(x[1]),
            p.to_count(x[2]),
            p.rate_to_count(x[3]),
        ]
    }

    /// The actuator value for `u` newtons: the nearest, within the actuator's saturation and the
    /// rig's force limit ([`actuator_range`](Self::actuator_range)). NaN asks for no force.
    pub fn to_actuator(&self, u: f64) -> i16 {
        let a = &self.actuator;
        let (lo, hi) = self.actuator_range();
        let v = if u.is_nan() {
            0.0
        } else {
            (u * a.per_newton).round()
        };
        to_i16(saturate(v).clamp(i32::from(lo), i32::from(hi)))
    }

    /// The force [N] of actuator value `v`.
    pub fn to_newtons(&self, v: i16) -> f64 {
        let a = &self.actuator;
        f64::from(v) / a.per_newton
    }
}

/// The calibration of a run on `rig`: `given` (`--rig-calibration`) read and checked, also
/// against the scenario's `safety`, for a rig that reports counts (`needs`); `fallback` (the
/// serial emulator's built-in one) when none is given. A rig that reports counts without one,
/// or one given for a rig that reports SI values, is refused. With the text as read (what the
/// run records). The error names `--rig-calibration` or `--rig` (bad input).
pub fn for_run(
    rig: &dyn std::fmt::Display,
    needs: bool,
    given: Option<&std::path::Path>,
    fallback: Option<Calibration>,
    safety: &Safety,
) -> Result<Option<(Calibration, String)>, String> {
    let found = match (given, needs, fallback) {
        (None, false, _) => return Ok(None),
        (Some(p), false, _) => {
            return Err(format!(
                "--rig-calibration {}: the rig {rig} reports SI values; a calibration is for a \
                 rig that reports counts (serial:PATH, serial-emulator)",
                p.display()
            ));
        }
        (None, true, Some(c)) => {
            let text = c.to_toml_string();
            (c, text)
        }
        (None, true, None) => {
            return Err(format!(
                "--rig {rig}: a serial rig reports counts; give its calibration with \
                 --rig-calibration rig.toml (see docs/rig-contract.md)"
            ));
        }
        (Some(p), true, _) => {
            let text = runtime::read_text(
                p,
                "--rig-calibration file",
                common::scenario::MAX_SCENARIO_BYTES,
            )
            .map_err(|e| e.to_string())?;
            let c = Calibration::from_toml_str(&text)
                .map_err(|e| format!("--rig-calibration: calibration file {}: {e}", p.display()))?;
            (c, text)
        }
    };
    found
        .0
        .check_scenario(safety)
        .map_err(|e| format!("--rig-calibration: {e}"))?;
    Ok(Some(found))
}

fn to_i16(v: i32) -> i16 {
    i16::try_from(v.clamp(ACTUATOR_RANGE.0, ACTUATOR_RANGE.1)).unwrap_or_default()
}

#[cfg(test)]
// Exact round trips are the point.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    const BENCH: &str = r#"
name = "bench"
[angle]
counts_per_rev = 4096
sign = -1
zero = 100
[position]
counts_per_m = 10000
sign = 1
zero = -5
[actuator]
unit = "duty"
per_newton = -500.0
min = -20000
max = 20000
[limits]
force_n = 12.0
track_m = [-0.35, 0.35]
"#;

    #[test]
    fn counts_become_the_contracts_signs_and_units() {
        let c = Calibration::from_toml_str(BENCH).unwrap();
        // A quarter turn the counting way is -pi/2 with sign -1; the zero is subtracted first.
        let x = c.to_state([100 + 1024, 4096, -5 + 2500, -10000]);
        assert!((x[0] + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((x[1] + TAU).abs() < 1e-12);
        assert_eq!(x[2], 0.25);
        assert_eq!(x[3], -1.0);
        assert_eq!(c.to_counts(x), [1124, 4096, 2495, -10000]);
    }

    #[test]
    fn forces_map_to_the_actuator_within_its_saturation_and_the_rigs_limit() {
        let c = Calibration::from_toml_str(BENCH).unwrap();
        // -500 per newton: +2 N is -1000.
        assert_eq!(c.to_actuator(2.0), -1000);
        assert_eq!(c.to_newtons(-1000), 2.0);
        // The rig's 12 N limit cuts before the saturation (40 N).
        assert_eq!(c.actuator_range(), (-6000, 6000));
        assert_eq!(c.to_actuator(100.0), -6000);
        assert_eq!(c.to_actuator(-100.0), 6000);
        assert_eq!(c.to_actuator(f64::NAN), 0);
        assert!((c.force_limit_n() - 12.0).abs() < 1e-12);
    }

    #[test]
    fn the_default_is_valid_and_reads_back() {
        let c = Calibration::default();
        c.validate().unwrap();
        assert_eq!(Calibration::from_toml_str(&c.to_toml_string()).unwrap(), c);
        assert_eq!(c.actuator_range(), (-30_000, 30_000));
        assert_eq!(c.to_actuator(30.0), 30_000);
        assert_eq!(c.to_actuator(-0.0004), 0);
    }

    #[test]
    fn bad_files_name_the_field_and_its_line() {
        let e = |text: &str| Calibration::from_toml_str(text).unwrap_err().to_string();
        let bad = BENCH.replace("sign = -1", "sign = 2");
        assert_eq!(e(&bad), "field angle.sign = 2: must be 1 or -1 (line 5)");
        let bad = BENCH.replace("counts_per_m = 10000", "counts_per_m = 0");
        assert!(e(&bad).contains("position.counts_per_m"), "{}", e(&bad));
        assert!(e(&bad).contains("(line 8)"), "{}", e(&bad));
        let bad = BENCH.replace("max = 20000", "max = 40000");
        assert!(e(&bad).contains("actuator.max") && e(&bad).contains("i16"));
        let bad = BENCH.replace("force_n = 12.0", "force_n = 50.0");
        assert!(e(&bad).contains("limits.force_n") && e(&bad).contains("saturation"));
        let bad = BENCH.replace("[limits]", "[limits]\nspeed = 3");
        assert!(e(&bad).contains("unknown field `speed`"), "{}", e(&bad));
        let bad = BENCH.replace("min = -20000", "min = 5");
        assert!(e(&bad).contains("actuator.min") && e(&bad).contains("both ways"));
        assert!(e("[angle\n").contains("line 1"));
    }

    #[test]
    fn a_scenario_wider_than_the_rigs_track_is_refused() {
        let c = Calibration::from_toml_str(BENCH).unwrap();
        let mut s = Safety::default();
        let e = c.check_scenario(&s).unwrap_err();
        assert!(e.contains("limits.track_m"), "{e}");
        s.track_m = [-0.3, 0.3];
        c.check_scenario(&s).unwrap();
    }
}
