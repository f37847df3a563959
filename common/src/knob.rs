//! The fault and safety knobs of a scenario, each defined once: its name, unit, kind of value,
//! bounds and the scenario field it sets ([`Knob::apply`]).
//!
//! One table serves every place a knob is set from outside a scenario file: `monitor run`'s
//! options (`--cmd-latency 2ms`), the axes of `monitor sweep` (`--cmd-latency 0ms..20ms:1ms`)
//! and of its campaign files (`cmd_latency = "0ms..20ms:1ms"`). A knob has one name everywhere:
//! with underscores in files, with dashes on the command line. The names earlier versions used
//! are still read ([`Knob::from_name`]).
//!
//! Units are chosen for reading: milliseconds for link latencies, written with a unit on each
//! number (`ns`, `us`, `ms`, `s`); the scenario's own units for noise and quantization; a
//! probability and samples for dropout; per cent for the controller's model error; durations
//! with a unit for the safety supervisor's times; and ticks or sequence numbers for the injected
//! stall.

use crate::faults::{JitterKind, Latency, Stall};
use crate::scenario::{MAX_FILE_INTEGER, Scenario};

/// The largest whole number a knob's value holds exactly (2^53, as an f64 does). A count above
/// it is refused: a stall at tick 2^53 of a 1 kHz run would start after 285 000 years, and every
/// scenario file's integer is below `MAX_FILE_INTEGER` (2^63 - 1) anyway.
const MAX_EXACT: f64 = 9_007_199_254_740_992.0;
const _: () = assert!(MAX_EXACT < MAX_FILE_INTEGER as f64);
use serde::{Deserialize, Serialize};
use std::fmt;
use std::time::Duration;

/// One fault or safety setting of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Knob {
    /// Fixed latency of the measurement link (plant -> controller) [ms].
    MeasLatency,
    /// Fixed latency of the command link (controller -> plant) [ms].
    CmdLatency,
    /// Jitter scale of the measurement link [ms] (distribution: `--jitter`, or a campaign's
    /// `jitter`).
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
    #[serde(alias = "quant_cpr")]
    EncoderCpr,
    /// Cart position resolution [m] (0 = no quantization).
    CartResolution,
    /// Probability that a dropout burst starts at a sample.
    #[serde(alias = "dropout")]
    DropoutProb,
    /// Dropout burst length [samples].
    DropoutBurst,
    /// Error of the controller's model of m_p [%].
    ModelMp,
    /// Error of the controller's model of m_t [%].
    ModelMt,
    /// Error of the controller's model of L [%].
    ModelL,
    /// Safety: the longest time without a fresh command before the force is zeroed [ms].
    Watchdog,
    /// Safety: the watchdog in ticks of the plant.
    WatchdogCycles,
    /// Safety: the cart track is [-M, M] [m].
    TrackLimit,
    /// Safety: the largest force a command may ask for [N].
    ForceLimit,
    /// Safety: the angle beyond which the pendulum has fallen [deg].
    FallenAngle,
    /// Safety: how long the run goes on after a trip before it ends [ms].
    TripTail,
    /// The measurement sequence number an injected controller stall starts at.
    StallAt,
    /// Length of the injected stall [ticks].
    StallTicks,
}

/// What a knob's values are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A time, written with a unit (`2ms`, `500us`), held in milliseconds.
    Time,
    /// A real number.
    Real,
    /// A whole number.
    Count,
}

/// The row of the table for one knob.
#[derive(Debug, Clone, Copy)]
pub struct Spec {
    /// The knob.
    pub knob: Knob,
    /// Its name (underscores; dashes on the command line).
    pub name: &'static str,
    /// Names earlier versions used, still read.
    pub aliases: &'static [&'static str],
    /// The unit of its values, as help and columns show it.
    pub unit: &'static str,
    /// The kind of its values.
    pub kind: Kind,
    /// Whether a sweep may vary it (an axis of the fault space; the safety knobs and the
    /// injected stall are settings of a run, not axes).
    pub axis: bool,
    /// One line of help.
    pub help: &'static str,
}

const fn spec(
    knob: Knob,
    name: &'static str,
    unit: &'static str,
    kind: Kind,
    axis: bool,
    help: &'static str,
) -> Spec {
    Spec {
        knob,
        name,
        aliases: &[],
        unit,
        kind,
        axis,
        help,
    }
}

/// Every knob, in the order help and result files list them.
pub const TABLE: [Spec; 23] = {
    use Kind::{Count, Real, Time};
    use Knob as K;
    [
        Spec {
            aliases: &["latency"],
            ..spec(
                K::MeasLatency,
                "meas_latency",
                "ms",
                Time,
                true,
                "Fixed latency of the measurement link, plant -> controller (e.g. 2ms, 500us)",
            )
        },
        spec(
            K::CmdLatency,
            "cmd_latency",
            "ms",
            Time,
            true,
            "Fixed latency of the command link, controller -> plant (e.g. 2ms, 500us)",
        ),
        spec(
            K::MeasJitter,
            "meas_jitter",
            "ms",
            Time,
            true,
            "Jitter scale of the measurement link (see --jitter)",
        ),
        spec(
            K::CmdJitter,
            "cmd_jitter",
            "ms",
            Time,
            true,
            "Jitter scale of the command link (see --jitter)",
        ),
        spec(
            K::NoiseAngle,
            "noise_angle",
            "rad",
            Real,
            true,
            "Gaussian noise std on the angle x1 [rad]",
        ),
        spec(
            K::NoiseRate,
            "noise_rate",
            "rad/s",
            Real,
            true,
            "Gaussian noise std on the angular rate x2 [rad/s]",
        ),
        spec(
            K::NoiseCart,
            "noise_cart",
            "m",
            Real,
            true,
            "Gaussian noise std on the cart position x3 [m]",
        ),
        spec(
            K::NoiseCartVel,
            "noise_cart_vel",
            "m/s",
            Real,
            true,
            "Gaussian noise std on the cart velocity x4 [m/s]",
        ),
        Spec {
            aliases: &["quant_cpr"],
            ..spec(
                K::EncoderCpr,
                "encoder_cpr",
                "counts/rev",
                Real,
                true,
                "Angle encoder counts per revolution (0 = no quantization)",
            )
        },
        spec(
            K::CartResolution,
            "cart_resolution",
            "m",
            Real,
            true,
            "Cart position resolution [m] (0 = no quantization)",
        ),
        Spec {
            aliases: &["dropout"],
            ..spec(
                K::DropoutProb,
                "dropout_prob",
                "probability",
                Real,
                true,
                "Probability that a dropout burst starts at a sample",
            )
        },
        spec(
            K::DropoutBurst,
            "dropout_burst",
            "samples",
            Count,
            true,
            "Dropout burst length [samples]",
        ),
        spec(
            K::ModelMp,
            "model_mp",
            "%",
            Real,
            true,
            "Error of the controller's model of m_p [%]",
        ),
        spec(
            K::ModelMt,
            "model_mt",
            "%",
            Real,
            true,
            "Error of the controller's model of m_t [%]",
        ),
        spec(
            K::ModelL,
            "model_l",
            "%",
            Real,
            true,
            "Error of the controller's model of L [%]",
        ),
        spec(
            K::Watchdog,
            "watchdog",
            "ms",
            Time,
            false,
            "Safety: the longest time without a fresh command before the force is zeroed and \
             the rig stopped, on the plant's clock (e.g. 20ms, 1s; default 100ms, the evidence \
             in docs/rig-contract.md). A dead controller is caught at the next tick without it",
        ),
        spec(
            K::WatchdogCycles,
            "watchdog_cycles",
            "ticks",
            Count,
            false,
            "Safety: the watchdog in ticks (its older form: N ticks of 1/rate_hz)",
        ),
        Spec {
            aliases: &["track_limit_m"],
            ..spec(
                K::TrackLimit,
                "track_limit",
                "m",
                Real,
                false,
                "Safety: the cart track is [-M, M] metres (default 6)",
            )
        },
        Spec {
            aliases: &["force_limit_n"],
            ..spec(
                K::ForceLimit,
                "force_limit",
                "N",
                Real,
                false,
                "Safety: the largest force a command may ask for [N] (default 30)",
            )
        },
        Spec {
            aliases: &["fallen_angle_deg"],
            ..spec(
                K::FallenAngle,
                "fallen_angle",
                "deg",
                Real,
                false,
                "Safety: the angle beyond which the pendulum has fallen [deg] (default 90)",
            )
        },
        spec(
            K::TripTail,
            "trip_tail",
            "ms",
            Time,
            false,
            "Safety: how long the run goes on after a trip before it ends, on the plant's clock \
             (default 1s: the safe stop and the start of the fall; `[safety] trip_tail`)",
        ),
        spec(
            K::StallAt,
            "stall_at",
            "seq",
            Count,
            false,
            "Inject a controller stall before answering this measurement sequence number (the \
             scenario's `faults.stall.at_seq`), a tick of the run",
        ),
        spec(
            K::StallTicks,
            "stall_ticks",
            "ticks",
            Count,
            false,
            "Length of the injected stall [ticks] (`faults.stall.ticks`), 1 by default; needs \
             stall_at",
        ),
    ]
};

impl Knob {
    /// Every knob, in table order.
    pub const ALL: [Self; 23] = {
        let mut all = [Self::MeasLatency; 23];
        let mut i = 0;
        while i < TABLE.len() {
            all[i] = TABLE[i].knob;
            i += 1;
        }
        all
    };

    /// The axes a sweep may vary, in table order.
    pub fn axes() -> impl Iterator<Item = Self> {
        Self::ALL.into_iter().filter(|k| k.spec().axis)
    }

    /// Its row of the table.
    pub fn spec(self) -> &'static Spec {
        &TABLE[self as usize]
    }

    /// The name in campaign files (`meas_latency`); on the command line with dashes.
    pub fn name(self) -> &'static str {
        self.spec().name
    }

    /// The option on the command line (`meas-latency`).
    pub fn flag(self) -> String {
        self.name().replace('_', "-")
    }

    /// Parses a name or an earlier name (`meas_latency` or `meas-latency`; `latency` is
    /// `meas_latency`, `quant_cpr` is `encoder_cpr`).
    pub fn from_name(s: &str) -> Option<Self> {
        let s = s.replace('-', "_");
        TABLE
            .iter()
            .find(|r| r.name == s || r.aliases.contains(&s.as_str()))
            .map(|r| r.knob)
    }

    /// The unit of its values.
    pub fn unit(self) -> &'static str {
        self.spec().unit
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
        self.spec().kind == Kind::Time
    }

    /// Whether values must be whole numbers.
    pub fn is_integer(self) -> bool {
        self.spec().kind == Kind::Count
    }

    /// Whether it is a latency or jitter of a link.
    pub fn is_latency(self) -> bool {
        matches!(
            self,
            Self::MeasLatency | Self::CmdLatency | Self::MeasJitter | Self::CmdJitter
        )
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
            Self::EncoderCpr => {
                let key = |v: f64| if v == 0.0 { f64::INFINITY } else { v };
                key(a) > key(b)
            }
            Self::ModelMp | Self::ModelMt | Self::ModelL => a.abs() < b.abs(),
            _ => a < b,
        }
    }

    /// Parses one value as its text (a time with its unit, as milliseconds; a number
    /// otherwise) and checks its type: finite, and for counts a whole number in the count's
    /// range. What the field accepts beyond that is the scenario's one check
    /// (`Scenario::validate`, which names the field), the same for an option and a file.
    pub fn parse(self, text: &str) -> Result<f64, String> {
        let v = self.parse_number(text)?;
        self.check_type(v)?;
        Ok(v)
    }

    /// One number for this knob, not checked: a time with its unit (as ms) for time knobs, a
    /// plain number otherwise.
    pub fn parse_number(self, t: &str) -> Result<f64, String> {
        let t = t.trim();
        if self.is_time() {
            if t == "0" {
                return Ok(0.0);
            }
            let d: Duration = humantime::parse_duration(t)
                .map_err(|e| format!("'{t}': {e} (a time needs a unit, e.g. 2ms or 500us)"))?;
            Ok(d.as_nanos() as f64 / 1e6)
        } else {
            t.parse::<f64>()
                .map_err(|e| format!("'{t}': {e} (expected a number)"))
        }
    }

    /// Checks that a value is of the knob's type: a finite number, and for counts a whole
    /// number within the count's range.
    pub fn check_type(self, v: f64) -> Result<(), String> {
        if !v.is_finite() {
            return Err(format!("{v}: must be a finite number"));
        }
        // A time is held as whole nanoseconds in the scenario (`u64`, and at most
        // `MAX_FILE_INTEGER` in its file): a longer one is refused, not clipped.
        if self.is_time() && v * 1e6 > MAX_FILE_INTEGER as f64 {
            return Err(format!(
                "{v} ms: a time must be under 2^63 ns (about 292 years)"
            ));
        }
        let whole = |lo: f64, hi: f64, what: &str| {
            if v < lo || v.fract() != 0.0 || v > hi {
                Err(format!("{v}: {what}"))
            } else {
                Ok(())
            }
        };
        match self {
            Self::DropoutBurst => whole(
                1.0,
                f64::from(u32::MAX),
                "a burst length must be a whole number >= 1",
            ),
            Self::WatchdogCycles => whole(
                0.0,
                f64::from(u32::MAX),
                "a number of ticks must be a whole number >= 0",
            ),
            Self::StallAt => whole(
                0.0,
                MAX_EXACT,
                "a sequence number must be a whole number within [0, 2^53]",
            ),
            Self::StallTicks => whole(
                1.0,
                MAX_EXACT,
                "a stall's length must be a whole number of ticks within [1, 2^53]",
            ),
            _ => Ok(()),
        }
    }

    /// Checks one value against what the field accepts (a sweep's values, before any run).
    pub fn check(self, v: f64) -> Result<(), String> {
        self.check_type(v)?;
        match self {
            Self::DropoutProb if !(0.0..=1.0).contains(&v) => {
                Err(format!("{v}: a probability must be within [0, 1]"))
            }
            Self::ModelMp | Self::ModelMt | Self::ModelL if v <= -100.0 => Err(format!(
                "{v}: must be > -100 (the controller's parameter must stay positive)"
            )),
            Self::ModelMp | Self::ModelMt | Self::ModelL => Ok(()),
            _ if v < 0.0 => Err(format!("{v}: must be >= 0")),
            _ => Ok(()),
        }
    }

    /// Sets this knob's field of `s` to `v` (in the knob's unit). Jitter knobs also set the
    /// link's jitter distribution to `jitter` where it has none.
    pub fn apply(self, s: &mut Scenario, v: f64, jitter: JitterKind) {
        let f = &mut s.faults;
        let set_jitter = |l: &mut Latency| {
            l.jitter_us = v * 1e3;
            if l.jitter == JitterKind::None {
                l.jitter = jitter;
            }
        };
        let ms = |v: f64| Duration::from_nanos((v * 1e6).round() as u64);
        match self {
            Self::MeasLatency => f.measurement_latency.fixed_us = v * 1e3,
            Self::CmdLatency => f.command_latency.fixed_us = v * 1e3,
            Self::MeasJitter => set_jitter(&mut f.measurement_latency),
            Self::CmdJitter => set_jitter(&mut f.command_latency),
            Self::NoiseAngle => f.noise.std[0] = v,
            Self::NoiseRate => f.noise.std[1] = v,
            Self::NoiseCart => f.noise.std[2] = v,
            Self::NoiseCartVel => f.noise.std[3] = v,
            Self::EncoderCpr => f.quantization.encoder_counts_per_rev = v,
            Self::CartResolution => f.quantization.cart_resolution_m = v,
            Self::DropoutProb => f.dropout.probability = v,
            Self::DropoutBurst => f.dropout.burst = v as u32,
            Self::StallAt => {
                let ticks = f.stall.map_or(1, |st| st.ticks);
                f.stall = Some(Stall {
                    at_seq: v as u64,
                    ticks,
                });
            }
            Self::StallTicks => {
                if let Some(st) = &mut f.stall {
                    st.ticks = v as u64;
                }
            }
            Self::ModelMp => s.model_error.m_p_pct = v,
            Self::ModelMt => s.model_error.m_t_pct = v,
            Self::ModelL => s.model_error.l_pct = v,
            Self::Watchdog => s.safety.watchdog = ms(v),
            Self::WatchdogCycles => {
                s.safety.watchdog = Duration::from_nanos((v as u64).saturating_mul(s.tick_ns()));
            }
            Self::TrackLimit => s.safety.track_m = [-v, v],
            Self::ForceLimit => s.safety.force_limit_n = v,
            Self::FallenAngle => s.safety.fallen_angle_deg = v,
            Self::TripTail => s.safety.trip_tail = ms(v),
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

impl fmt::Display for Knob {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
// Expected values here are exact by construction.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    /// The live limits of the safety supervisor are its knobs, by the same names and units.
    #[test]
    fn the_live_safety_limits_are_knobs_of_the_same_name_and_unit() {
        let units = ["N", "m", "deg", "ms"];
        for (name, unit) in crate::safety::LIVE_LIMITS.iter().zip(units) {
            let knob = Knob::from_name(name).unwrap();
            assert_eq!((knob.name(), knob.unit()), (*name, unit));
        }
    }
    use crate::control::ControllerKind;

    #[test]
    fn the_table_is_in_enum_order_and_names_are_unique() {
        for (i, row) in TABLE.iter().enumerate() {
            assert_eq!(row.knob as usize, i, "{}", row.name);
            assert_eq!(Knob::from_name(row.name), Some(row.knob));
            assert_eq!(Knob::from_name(&row.knob.flag()), Some(row.knob));
            for a in row.aliases {
                assert_eq!(Knob::from_name(a), Some(row.knob), "{a}");
            }
        }
        let mut names: Vec<&str> = TABLE
            .iter()
            .flat_map(|r| std::iter::once(r.name).chain(r.aliases.iter().copied()))
            .collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n, "a name or alias is used twice");
        assert_eq!(Knob::axes().count(), 15);
    }

    #[test]
    fn names_and_least_fault() {
        assert_eq!(Knob::from_name("latency"), Some(Knob::MeasLatency));
        assert_eq!(Knob::from_name("noise-angle"), Some(Knob::NoiseAngle));
        assert_eq!(Knob::from_name("bogus"), None);
        assert_eq!(Knob::MeasLatency.column(), "meas_latency_ms");
        assert_eq!(Knob::ModelL.column(), "model_l_pct");
        assert!(Knob::EncoderCpr.less_fault(0.0, 16384.0));
        assert!(Knob::EncoderCpr.less_fault(16384.0, 1024.0));
        assert!(Knob::ModelMp.less_fault(-5.0, 10.0));
        assert!(Knob::NoiseAngle.less_fault(0.0, 1e-4));
    }

    #[test]
    fn earlier_names_still_read() {
        assert_eq!(Knob::from_name("quant_cpr"), Some(Knob::EncoderCpr));
        assert_eq!(Knob::from_name("dropout"), Some(Knob::DropoutProb));
        assert_eq!(Knob::from_name("force-limit-n"), Some(Knob::ForceLimit));
        assert_eq!(Knob::from_name("latency"), Some(Knob::MeasLatency));
        let k: Knob = serde_json::from_str("\"quant_cpr\"").unwrap();
        assert_eq!(k, Knob::EncoderCpr);
        assert_eq!(serde_json::to_string(&k).unwrap(), "\"encoder_cpr\"");
    }

    #[test]
    fn values_parse_in_their_unit_and_are_checked() {
        assert_eq!(Knob::CmdLatency.parse("2500us"), Ok(2.5));
        assert_eq!(Knob::Watchdog.parse("1s"), Ok(1000.0));
        assert!(
            Knob::CmdLatency
                .parse("2")
                .unwrap_err()
                .contains("needs a unit")
        );
        assert_eq!(
            Knob::DropoutProb.parse("1.5"),
            Ok(1.5),
            "the scenario checks the field"
        );
        assert!(
            Knob::DropoutProb
                .check(1.5)
                .unwrap_err()
                .contains("probability")
        );
        assert!(Knob::StallAt.parse("9223372036854775808").is_err());
        // 100 000 000 h does not fit in the scenario's nanoseconds: refused, not clipped.
        assert!(
            Knob::Watchdog
                .parse("100000000h")
                .unwrap_err()
                .contains("292 years")
        );
        assert_eq!(Knob::Watchdog.parse("8760h"), Ok(8760.0 * 3600e3));
        assert!(Knob::StallTicks.parse("0").is_err());
        assert!(Knob::DropoutBurst.parse("2.5").is_err());
        assert!(Knob::ForceLimit.check(-1.0).is_err());
        assert!(Knob::NoiseAngle.parse("nan").is_err());
    }

    #[test]
    fn apply_sets_the_field_in_its_unit() {
        let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        Knob::MeasLatency.apply(&mut s, 2.5, JitterKind::Uniform);
        Knob::CmdJitter.apply(&mut s, 0.5, JitterKind::Exponential);
        Knob::NoiseCart.apply(&mut s, 1e-4, JitterKind::None);
        Knob::DropoutBurst.apply(&mut s, 3.0, JitterKind::None);
        Knob::ModelMt.apply(&mut s, -10.0, JitterKind::None);
        Knob::StallTicks.apply(&mut s, 7.0, JitterKind::None);
        assert_eq!(s.faults.stall, None, "stall_ticks alone sets no stall");
        Knob::StallAt.apply(&mut s, 500.0, JitterKind::None);
        Knob::StallTicks.apply(&mut s, 7.0, JitterKind::None);
        Knob::WatchdogCycles.apply(&mut s, 20.0, JitterKind::None);
        Knob::TrackLimit.apply(&mut s, 0.5, JitterKind::None);
        Knob::TripTail.apply(&mut s, 250.0, JitterKind::None);
        assert_eq!(s.faults.measurement_latency.fixed_us, 2500.0);
        assert_eq!(s.faults.command_latency.jitter_us, 500.0);
        assert_eq!(s.faults.command_latency.jitter, JitterKind::Exponential);
        assert_eq!(s.faults.noise.std[2], 1e-4);
        assert_eq!(s.faults.dropout.burst, 3);
        assert_eq!(s.model_error.m_t_pct, -10.0);
        assert_eq!(
            s.faults.stall,
            Some(Stall {
                at_seq: 500,
                ticks: 7
            })
        );
        // 20 ticks of 1 ms.
        assert_eq!(s.safety.watchdog, Duration::from_millis(20));
        assert_eq!(s.safety.track_m, [-0.5, 0.5]);
        assert_eq!(s.safety.trip_tail, Duration::from_millis(250));
        s.validate().unwrap();
    }
}
