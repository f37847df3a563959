//! Scenarios: the paper's three cases as presets, or a TOML file.
//!
//! A TOML file may name a preset with `base = { case = 2, controller = "hrntsmc" }`
//! and override any field of it; without `base` every field must be given.
//! Unknown keys are refused, and validation names the field and the rule.

use crate::check::{Check, GainError};
use crate::control::{ChsmcGains, ControllerKind, Gains, HntsmcGains, HrntsmcGains, Readings};
use crate::faults::Faults;
use crate::model::{Disturbance, ModelError, Params};
use crate::safety::Safety;
use serde::{Deserialize, Serialize};
use thiserror::Error;

mod source;

use source::Source;
pub use source::{EXCERPT_CHARS, excerpt};

/// Largest scenario file accepted [bytes]: a scenario is a few kB.
pub const MAX_SCENARIO_BYTES: usize = 1 << 20;
/// Longest scenario name [characters]: it goes into every output.
pub const MAX_NAME_CHARS: usize = 128;
/// The largest whole number a TOML file holds (a signed 64-bit integer): the bound of every
/// count a scenario has (`seed`, `faults.stall.at_seq`, ...).
pub const MAX_FILE_INTEGER: u64 = i64::MAX as u64;

/// Why a scenario could not be loaded. Each names the field (or the place) and, where the
/// file says it, the line; none quotes more than [`EXCERPT_CHARS`] characters of the input.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The text is not TOML.
    #[error("line {line}, column {column}: {message}: `{excerpt}`")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the TOML parser expected.
        message: String,
        /// The line around the error, cut to a short excerpt.
        excerpt: String,
    },
    /// A key is unknown, missing or of the wrong type.
    #[error("field {field}{}: {message}", at(*line))]
    Field {
        /// The dotted path of the key (`controller.k1`; empty for the top level).
        field: String,
        /// Its line, if the file has it.
        line: Option<usize>,
        /// What is wrong with it.
        message: String,
    },
    /// A value breaks a rule. (Shown, not chained: the message already names the field.)
    #[error("field {error}{}", at(*line))]
    Invalid {
        /// The field, its value and the rule.
        error: GainError,
        /// Its line, if the file sets it (else it comes from the `base` preset).
        line: Option<usize>,
    },
    /// The file is far larger than any scenario.
    #[error("is {bytes} bytes long; a scenario file has at most {MAX_SCENARIO_BYTES}")]
    TooLarge {
        /// Its size.
        bytes: usize,
    },
}

/// Reads the watchdog of a scenario written before it was a time: `safety.watchdog_cycles = N`
/// (which every recording's scenario of before 2026-12-21 has) becomes `safety.watchdog`, N
/// ticks of the file's `rate_hz` (1 kHz when absent: the rate of every preset a `base` names),
/// so that those recordings still load and mean what they meant. A file with both keys is
/// refused.
fn legacy_watchdog_cycles(table: &mut toml::Table) -> Result<(), String> {
    let rate_hz = table
        .get("rate_hz")
        .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        .unwrap_or(1_000.0);
    let Some(safety) = table.get_mut("safety").and_then(toml::Value::as_table_mut) else {
        return Ok(());
    };
    let Some(cycles) = safety.remove("watchdog_cycles") else {
        return Ok(());
    };
    if safety.contains_key("watchdog") {
        return Err(
            "give safety.watchdog (a time, e.g. \"100ms\") alone; watchdog_cycles is its \
             older form"
                .to_owned(),
        );
    }
    let n = cycles
        .as_integer()
        .filter(|n| *n >= 1)
        .ok_or("must be a whole number of cycles >= 1 (or give safety.watchdog, a time)")?;
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Ok(()); // rate_hz's own check names it
    }
    let ns = (n as f64 * 1e9 / rate_hz).round();
    let d = std::time::Duration::from_nanos(if ns < 1.8e19 { ns as u64 } else { u64::MAX });
    safety.insert(
        "watchdog".to_owned(),
        toml::Value::String(humantime::format_duration(d).to_string()),
    );
    Ok(())
}

fn at(line: Option<usize>) -> String {
    line.map_or_else(String::new, |l| format!(" (line {l})"))
}

impl From<GainError> for ScenarioError {
    fn from(error: GainError) -> Self {
        Self::Invalid { error, line: None }
    }
}

impl Source<'_> {
    /// A TOML syntax error, with its line, column and a short excerpt.
    fn syntax(&self, e: &toml::de::Error) -> ScenarioError {
        let offset = e.span().map_or(0, |s| s.start);
        let (column, excerpt) = self.around(offset);
        ScenarioError::Syntax {
            line: self.line_at(offset),
            column,
            message: source::excerpt(&source::shorten_quotes(e.message()), 200),
            excerpt,
        }
    }

    /// A deserialization error below `within` (`base`, or the top level), with the field it is
    /// about and its line.
    fn field(&self, within: &str, e: &toml::de::Error) -> ScenarioError {
        // toml names the keys down to the failing value in a last line "in `a.b`".
        let shown = e.to_string();
        let keys = shown
            .lines()
            .rev()
            .find_map(|l| l.strip_prefix("in `").and_then(|l| l.strip_suffix('`')))
            .unwrap_or_default();
        let mut field = [within, keys]
            .iter()
            .filter(|p| !p.is_empty())
            .copied()
            .collect::<Vec<_>>()
            .join(".");
        let mut message = e.message().to_owned();
        // The key itself, for an unknown or missing one.
        for what in ["unknown field `", "missing field `"] {
            if let Some(rest) = message.strip_prefix(what)
                && let Some(key) = rest.split('`').next()
            {
                field = if field.is_empty() {
                    key.to_owned()
                } else {
                    format!("{field}.{key}")
                };
            }
        }
        if field == "controller" && message.starts_with("invalid type") {
            // The controller's gains are a tagged table, which toml cannot see into.
            if let Some(f) = self.non_number_in("controller") {
                field = f;
            }
        }
        if within.is_empty() && keys.is_empty() {
            if message.starts_with("unknown field") {
                // `base` is taken out before the rest is read: it is a key all the same.
                message.push_str(", or `base`");
            } else if message.starts_with("missing field") {
                message.push_str(
                    " (a file without `base = { case = N }` must give every field; with a base, \
                     only those it changes)",
                );
            }
        }
        // The line is looked up with the whole key; the message quotes only an excerpt of it.
        ScenarioError::Field {
            line: self.line_of(&field),
            field: source::quoted(&field),
            message: source::excerpt(&source::shorten_quotes(&message), 300),
        }
    }

    /// A value that breaks a rule, with its line.
    fn invalid(&self, error: GainError) -> ScenarioError {
        ScenarioError::Invalid {
            line: self.line_of(&error.field),
            error,
        }
    }
}

/// Reads one of the harness's other TOML files (a rig's calibration, `rig::calibration`) into
/// `T` with a scenario's errors: a syntax error with its line and column, an unknown, missing or
/// mistyped key with its field and line, and the first rule `validate` finds broken with its
/// field and line. At most [`MAX_SCENARIO_BYTES`] of text.
pub fn read_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    validate: impl FnOnce(&T) -> Result<(), GainError>,
) -> Result<T, ScenarioError> {
    if text.len() > MAX_SCENARIO_BYTES {
        return Err(ScenarioError::TooLarge { bytes: text.len() });
    }
    let src = Source::new(text);
    let table: toml::Table = toml::from_str(text).map_err(|e| src.syntax(&e))?;
    let value: T = table
        .try_into()
        .map_err(|e: toml::de::Error| src.field("", &e))?;
    validate(&value).map_err(|e| src.invalid(e))?;
    Ok(value)
}

/// The preset a scenario file starts from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Base {
    /// Paper case 1, 2 or 3.
    pub case: u8,
    /// Controller of the preset.
    #[serde(default)]
    pub controller: ControllerKind,
}

/// Everything one run needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A name for reports.
    pub name: String,
    /// The paper case this corresponds to, if any (1-3).
    #[serde(default)]
    pub case: Option<u8>,
    /// Run length [s], 100 in the paper.
    pub duration_s: f64,
    /// Plant tick and sample rate [Hz], 1000 in the paper.
    pub rate_hz: f64,
    /// Seed of every random stream (noise, dropout, latency jitter).
    #[serde(default)]
    pub seed: u64,
    /// Initial state `[x1 rad, x2 rad/s, x3 m, x4 m/s]`.
    pub initial_state: [f64; 4],
    /// Physical parameters.
    #[serde(default)]
    pub plant: Params,
    /// The controller's model of the plant, off from `plant` by a percentage
    /// per parameter; none by default (and then left out of the file).
    #[serde(default, skip_serializing_if = "ModelError::is_zero")]
    pub model_error: ModelError,
    /// Lumped disturbances; `None` for case 1.
    #[serde(default)]
    pub disturbance: Option<Disturbance>,
    /// The controller and its gains.
    pub controller: Gains,
    /// Readings of the paper's unstated settings.
    #[serde(default)]
    pub readings: Readings,
    /// Injected faults; none by default.
    #[serde(default)]
    pub faults: Faults,
    /// |x1| beyond which the pendulum counts as fallen [deg], typically 90.
    #[serde(default = "default_fall_angle")]
    pub fall_angle_deg: f64,
    /// The safety supervisor's limits; on by default.
    #[serde(default)]
    pub safety: Safety,
}

fn default_fall_angle() -> f64 {
    90.0
}

impl Scenario {
    /// Paper case `case` (1-3) with `controller` and the gains of Table 1 (cases 1-2) or Table 2 (case 3).
    pub fn paper(case: u8, controller: ControllerKind) -> Result<Self, GainError> {
        let table1 = case != 3;
        let x1 = match case {
            1 | 2 => -std::f64::consts::PI / 15.0,
            3 => -std::f64::consts::PI / 3.0,
            _ => {
                return Err(GainError {
                    field: "case".into(),
                    rule: "must be 1, 2 or 3",
                    value: f64::from(case),
                });
            }
        };
        let controller = match (controller, table1) {
            (ControllerKind::Chsmc, true) => Gains::Chsmc(ChsmcGains::TABLE1),
            (ControllerKind::Chsmc, false) => Gains::Chsmc(ChsmcGains::TABLE2),
            (ControllerKind::Hntsmc, true) => Gains::Hntsmc(HntsmcGains::TABLE1),
            (ControllerKind::Hntsmc, false) => Gains::Hntsmc(HntsmcGains::TABLE2),
            (ControllerKind::Hrntsmc, true) => Gains::Hrntsmc(HrntsmcGains::TABLE1),
            (ControllerKind::Hrntsmc, false) => Gains::Hrntsmc(HrntsmcGains::TABLE2),
        };
        Ok(Self {
            name: format!("case{case}-{}", controller.kind()),
            case: Some(case),
            duration_s: 100.0,
            rate_hz: 1000.0,
            seed: 0,
            initial_state: [x1, 0.0, 0.0, 0.0],
            plant: Params::default(),
            model_error: ModelError::default(),
            disturbance: (case != 1).then_some(Disturbance::PAPER),
            controller,
            readings: Readings::default(),
            faults: Faults::default(),
            fall_angle_deg: default_fall_angle(),
            safety: Safety::default(),
        })
    }

    /// Parses and validates a scenario from TOML text. Errors name the field and its line
    /// and quote at most a short excerpt of the text ([`ScenarioError`]).
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        if text.len() > MAX_SCENARIO_BYTES {
            return Err(ScenarioError::TooLarge { bytes: text.len() });
        }
        let src = Source::new(text);
        let mut table: toml::Table = toml::from_str(text).map_err(|e| src.syntax(&e))?;
        legacy_watchdog_cycles(&mut table).map_err(|message| ScenarioError::Field {
            field: "safety.watchdog_cycles".to_owned(),
            line: src.line_of("safety.watchdog_cycles"),
            message,
        })?;
        let merged = match table.remove("base") {
            None => table,
            Some(base) => {
                let base: Base = base
                    .try_into()
                    .map_err(|e: toml::de::Error| src.field("base", &e))?;
                let preset = Self::paper(base.case, base.controller)
                    .map_err(|e| src.invalid(e.within("base")))?;
                let mut preset_table =
                    toml::Table::try_from(&preset).map_err(|e| ScenarioError::Field {
                        field: "base".to_owned(),
                        line: src.line_of("base"),
                        message: e.to_string(),
                    })?;
                merge(&mut preset_table, table);
                preset_table
            }
        };
        let s: Self = merged
            .try_into()
            .map_err(|e: toml::de::Error| src.field("", &e))?;
        let chars = s.name.chars().count();
        if chars > MAX_NAME_CHARS {
            return Err(ScenarioError::Field {
                field: "name".to_owned(),
                line: src.line_of("name"),
                message: format!(
                    "is {chars} characters long; a name has at most {MAX_NAME_CHARS} (it goes \
                     into every output)"
                ),
            });
        }
        s.validate().map_err(|e| src.invalid(e))?;
        Ok(s)
    }

    /// The scenario as TOML (complete, no `base`).
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// The scenario as the TOML file another process reads (`monitor run` writes it for its
    /// children), checked to read back as this very scenario: what the writer accepts, the
    /// readers accept too. An error names what does not (a validated scenario always reads
    /// back; this is the check that it does).
    pub fn to_toml_checked(&self) -> Result<String, ScenarioError> {
        let text = toml::to_string_pretty(self).map_err(|e| ScenarioError::Field {
            field: "(the whole scenario)".to_owned(),
            line: None,
            message: format!(
                "cannot be written as TOML: {}",
                source::excerpt(&e.to_string(), 200)
            ),
        })?;
        match Self::from_toml_str(&text) {
            Ok(back) if back == *self => Ok(text),
            Ok(_) => Err(ScenarioError::Field {
                field: "(the whole scenario)".to_owned(),
                line: None,
                message: "does not read back from its TOML as written".to_owned(),
            }),
            Err(e) => Err(e),
        }
    }

    /// Validates every field, naming the first that breaks a rule.
    pub fn validate(&self) -> Result<(), GainError> {
        Check::positive("duration_s", self.duration_s)?;
        Check::positive("rate_hz", self.rate_hz)?;
        Check::rule(
            "rate_hz",
            self.rate_hz,
            self.rate_hz <= 100_000.0,
            "must be <= 100000 (a tick of at least 10 us)",
        )?;
        let ticks = self.duration_s * self.rate_hz;
        Check::rule(
            "duration_s",
            self.duration_s,
            ticks >= 1.0,
            "must cover at least one tick",
        )?;
        Check::rule(
            "duration_s",
            self.duration_s,
            ticks < 1e12,
            "is too long for the tick counter",
        )?;
        if let Some(c) = self.case {
            Check::rule(
                "case",
                f64::from(c),
                (1..=3).contains(&c),
                "must be 1, 2 or 3",
            )?;
        }
        for (i, v) in self.initial_state.iter().enumerate() {
            Check::finite(&format!("initial_state[{i}]"), *v)?;
        }
        let p = &self.plant;
        Check::positive("plant.g", p.g)?;
        Check::positive("plant.m_t", p.m_t)?;
        Check::positive("plant.m_p", p.m_p)?;
        Check::positive("plant.l", p.l)?;
        Check::rule(
            "plant.m_p",
            p.m_p,
            p.m_p < p.m_t,
            "must be < plant.m_t (m_t includes the pendulum)",
        )?;
        self.validate_model_error()?;
        if let Some(d) = &self.disturbance {
            Check::finite("disturbance.amplitude", d.amplitude)?;
            Check::finite("disturbance.omega", d.omega)?;
            Check::finite("disturbance.state_gain", d.state_gain)?;
        }
        self.controller
            .validate()
            .map_err(|e| e.within("controller"))?;
        self.readings.validate().map_err(|e| e.within("readings"))?;
        if self.readings.velocity == crate::control::VelocitySource::Leso
            && self.controller.kind() != ControllerKind::Hrntsmc
        {
            return Err(GainError {
                field: "readings.velocity".into(),
                rule: "'leso' needs the hrntsmc controller, the only one with an observer",
                value: f64::NAN,
            });
        }
        self.faults.validate().map_err(|e| e.within("faults"))?;
        // A latency as long as the run delivers nothing: every index would be of an open loop.
        let run_us = self.duration_s * 1e6;
        for (name, l) in [
            (
                "faults.measurement_latency",
                &self.faults.measurement_latency,
            ),
            ("faults.command_latency", &self.faults.command_latency),
        ] {
            let longest = l.fixed_us + l.jitter_us;
            Check::rule(
                &format!("{name}.fixed_us"),
                l.fixed_us,
                longest < run_us,
                "plus jitter_us must be below the run length (duration_s in us): no sample \
                 would arrive in time",
            )?;
        }
        self.validate_integers()?;
        self.safety
            .validate(&self.initial_state, self.tick_ns(), self.readings.u_max)
            .map_err(|e| e.within("safety"))?;
        Check::positive("fall_angle_deg", self.fall_angle_deg)
    }

    /// The whole numbers: each one a TOML file can hold (the monitor writes the scenario for its
    /// children, who would refuse what it cannot), and a stall within the run.
    fn validate_integers(&self) -> Result<(), GainError> {
        Check::rule(
            "seed",
            self.seed as f64,
            self.seed <= MAX_FILE_INTEGER,
            "must be <= 9223372036854775807, the largest whole number a TOML file holds",
        )?;
        if let Some(stall) = &self.faults.stall {
            let steps = self.steps();
            Check::rule(
                "faults.stall.at_seq",
                stall.at_seq as f64,
                stall.at_seq <= steps,
                "must be a tick of the run (at most duration_s * rate_hz): a stall after the \
                 run's end never happens",
            )?;
            Check::rule(
                "faults.stall.ticks",
                stall.ticks as f64,
                stall.ticks <= steps + 1,
                "must be at most the run's ticks (duration_s * rate_hz + 1)",
            )?;
        }
        Ok(())
    }

    /// The controller's model error: each percentage finite and above -100, and the controller's
    /// m_p still below its m_t.
    fn validate_model_error(&self) -> Result<(), GainError> {
        let e = &self.model_error;
        for (name, pct) in [
            ("model_error.m_p_pct", e.m_p_pct),
            ("model_error.m_t_pct", e.m_t_pct),
            ("model_error.l_pct", e.l_pct),
        ] {
            Check::finite(name, pct)?;
            Check::rule(
                name,
                pct,
                pct > -100.0,
                "must be > -100 (the controller's parameter must stay positive)",
            )?;
        }
        let c = self.controller_params();
        Check::rule(
            "model_error.m_p_pct",
            e.m_p_pct,
            c.m_p < c.m_t,
            "gives the controller an m_p that is not < its m_t (m_t includes the pendulum)",
        )?;
        Ok(())
    }

    /// Plant tick [ns].
    pub fn tick_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    /// Number of integration steps; samples are taken at ticks `0..=steps`.
    pub fn steps(&self) -> u64 {
        (self.duration_s * self.rate_hz).round() as u64
    }

    /// The parameters the controller is built with: the plant's, with the model error.
    pub fn controller_params(&self) -> Params {
        self.model_error.apply(self.plant)
    }

    /// The disturbance acting on the plant (zero when absent).
    pub fn plant_disturbance(&self) -> Disturbance {
        self.disturbance.unwrap_or(Disturbance::NONE)
    }
}

/// Overlays `over` onto `base`, table by table. A controller of another kind
/// replaces the preset's controller whole.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => {
                let other_kind = k == "controller"
                    && o.get("kind")
                        .is_some_and(|kind| Some(kind) != b.get("kind"));
                if other_kind {
                    *b = o;
                } else {
                    merge(b, o);
                }
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
// Expected values here are exact by construction (0, +-1, clamps, powers of two).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate() {
        for case in 1..=3 {
            for k in ControllerKind::ALL {
                Scenario::paper(case, k).unwrap().validate().unwrap();
            }
        }
        assert!(Scenario::paper(4, ControllerKind::Chsmc).is_err());
    }

    #[test]
    fn toml_round_trip() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let back = Scenario::from_toml_str(&s.to_toml_string()).unwrap();
        assert_eq!(s, back);
    }

    #[test]
    fn base_with_overrides() {
        let s = Scenario::from_toml_str(
            "base = { case = 2 }\nseed = 9\n[controller]\nkappa2 = 0.02\n[faults.noise]\nstd = [1e-3, 0, 0, 0]\n",
        )
        .unwrap();
        assert_eq!(s.seed, 9);
        let Gains::Hrntsmc(g) = s.controller else {
            panic!("kind")
        };
        assert_eq!(g.kappa2, 0.02);
        assert_eq!(g.k1, 2.0);
        assert_eq!(s.faults.noise.std[0], 1e-3);
    }

    #[test]
    fn the_watchdog_is_a_time_and_its_older_form_in_cycles_still_reads() {
        use std::time::Duration;
        let s = Scenario::from_toml_str("base = { case = 2 }\n[safety]\nwatchdog = \"20ms\"\n")
            .unwrap();
        assert_eq!(s.safety.watchdog, Duration::from_millis(20));
        assert_eq!(Scenario::from_toml_str(&s.to_toml_string()).unwrap(), s);
        // The default, and a recording's scenario of before it was a time: 2 cycles at 1 kHz
        // and at 500 Hz.
        let d = Scenario::from_toml_str("base = { case = 2 }\n").unwrap();
        assert_eq!(d.safety.watchdog, crate::safety::DEFAULT_WATCHDOG);
        let old = Scenario::from_toml_str("base = { case = 2 }\n[safety]\nwatchdog_cycles = 2\n")
            .unwrap();
        assert_eq!(old.safety.watchdog, Duration::from_millis(2));
        let old = Scenario::from_toml_str(
            "base = { case = 2 }\nrate_hz = 500.0\n[safety]\nwatchdog_cycles = 2\n",
        )
        .unwrap();
        assert_eq!(old.safety.watchdog, Duration::from_millis(4));
        // Errors name the field and the line.
        let e = |t: &str| Scenario::from_toml_str(t).unwrap_err().to_string();
        let both = e("base = { case = 2 }\n[safety]\nwatchdog = \"5ms\"\nwatchdog_cycles = 2\n");
        assert!(
            both.starts_with("field safety.watchdog_cycles (line 4)"),
            "{both}"
        );
        let zero = e("base = { case = 2 }\n[safety]\nwatchdog_cycles = 0\n");
        assert!(
            zero.contains("safety.watchdog_cycles") && zero.contains(">= 1"),
            "{zero}"
        );
        let unit = e("base = { case = 2 }\n[safety]\nwatchdog = \"100\"\n");
        assert!(
            unit.contains("safety.watchdog") && unit.contains("unit"),
            "{unit}"
        );
        let short = e("base = { case = 2 }\n[safety]\nwatchdog = \"500us\"\n");
        assert!(
            short.contains("safety.watchdog") && short.contains("one tick"),
            "{short}"
        );
        let huge = e("base = { case = 2 }\n[safety]\nwatchdog = \"99999999999999999999s\"\n");
        assert!(huge.contains("safety.watchdog"), "{huge}");
    }

    #[test]
    fn a_stall_is_part_of_the_scenario_file() {
        let s = Scenario::from_toml_str(
            "base = { case = 2 }\n[faults.stall]\nat_seq = 2000\nticks = 25\n",
        )
        .unwrap();
        let stall = s.faults.stall.expect("stall");
        assert_eq!((stall.at_seq, stall.ticks), (2000, 25));
        // It survives the round trip through the TOML the monitor writes and records.
        let text = s.to_toml_string();
        assert!(text.contains("[faults.stall]"), "{text}");
        assert_eq!(Scenario::from_toml_str(&text).unwrap(), s);
        // No stall: no table at all.
        let plain = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        assert!(!plain.to_toml_string().contains("stall"));
        let e =
            Scenario::from_toml_str("base = { case = 2 }\n[faults.stall]\nat_seq = 1\nticks = 0\n")
                .unwrap_err();
        assert_eq!(
            e.to_string(),
            "field faults.stall.ticks = 0: must be >= 1 tick (line 4)"
        );
        let e = Scenario::from_toml_str("base = { case = 2 }\n[faults.stall]\nat = 1\nticks = 2\n")
            .unwrap_err();
        assert!(e.to_string().contains("at"), "{e}");
    }

    #[test]
    fn a_model_error_is_part_of_the_file_and_validated() {
        let s = Scenario::from_toml_str(
            "base = { case = 2 }\n[model_error]\nm_p_pct = 20\nl_pct = -10\n",
        )
        .unwrap();
        assert_eq!(s.model_error.m_p_pct, 20.0);
        assert_eq!(s.model_error.m_t_pct, 0.0);
        // The plant keeps its parameters; only the controller's model is off.
        assert_eq!(s.plant, Params::default());
        assert!((s.controller_params().m_p - 0.188 * 1.2).abs() < 1e-15);
        assert!((s.controller_params().l - 0.34 * 0.9).abs() < 1e-15);
        let text = s.to_toml_string();
        assert!(text.contains("[model_error]"), "{text}");
        assert_eq!(Scenario::from_toml_str(&text).unwrap(), s);
        // No error: no table, and the controller gets the plant's own parameters.
        let plain = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        assert!(!plain.to_toml_string().contains("model_error"));
        assert_eq!(plain.controller_params(), plain.plant);
        let e = Scenario::from_toml_str("base = { case = 2 }\n[model_error]\nl_pct = -100\n")
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "field model_error.l_pct = -100: must be > -100 (the controller's parameter must stay \
             positive) (line 3)"
        );
        // 0.188 * 5 = 0.94 > 0.8
        let e = Scenario::from_toml_str("base = { case = 2 }\n[model_error]\nm_p_pct = 400\n")
            .unwrap_err();
        assert!(e.to_string().contains("model_error.m_p_pct = 400"), "{e}");
        let e =
            Scenario::from_toml_str("base = { case = 2 }\n[model_error]\nm_p = 4\n").unwrap_err();
        assert!(e.to_string().contains("m_p"), "{e}");
    }

    #[test]
    fn errors_name_field_and_rule() {
        let e =
            Scenario::from_toml_str("base = { case = 1 }\n[controller]\nr1 = 0.9\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "field controller.r1 = 0.9: must be > 1 (line 3)"
        );
        let e =
            Scenario::from_toml_str("base = { case = 1 }\n[controller]\nr2 = 1.5\n").unwrap_err();
        assert!(e.to_string().contains("controller.r2"), "{e}");
        let e = Scenario::from_toml_str("base = { case = 1 }\nrate_hz = -5\n").unwrap_err();
        assert!(e.to_string().contains("rate_hz = -5: must be > 0"), "{e}");
        let e = Scenario::from_toml_str("base = { case = 1 }\nduraton_s = 5\n").unwrap_err();
        assert!(e.to_string().contains("duraton_s"), "{e}");
        let e =
            Scenario::from_toml_str("base = { case = 1 }\n[faults.noise]\nstd = [1, 2, 3, -1]\n")
                .unwrap_err();
        assert!(e.to_string().contains("faults.noise.std[3]"), "{e}");
        let e =
            Scenario::from_toml_str("base = { case = 1 }\n[controller]\nbogus = 1\n").unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
    }

    #[test]
    fn errors_give_the_line_and_the_field_of_mistyped_and_unknown_keys() {
        let e = |text: &str| Scenario::from_toml_str(text).unwrap_err().to_string();
        assert_eq!(
            e("base = { case = 2 }\n\n[controller]\nk1 = \"x\"\n"),
            "field controller.k1 (line 4): invalid type: string \"x\", expected f64"
        );
        assert_eq!(
            e("base = { case = 2 }\n[faults.dropout]\nburst = 4.5\n"),
            "field faults.dropout.burst (line 3): invalid type: floating point `4.5`, expected u32"
        );
        let unknown = e("base = { case = 2 }\nduraton_s = 5\n");
        assert!(
            unknown.starts_with("field duraton_s (line 2): unknown field `duraton_s`, expected"),
            "{unknown}"
        );
        assert!(unknown.ends_with(", or `base`"), "{unknown}");
        assert!(
            !unknown.contains("scenario file"),
            "no doubled prefix: {unknown}"
        );
        // A value from the preset has no line; one in the file has.
        assert_eq!(
            e("base = { case = 2 }\n[faults.noise]\nstd = [1, 2, 3, -1]\n"),
            "field faults.noise.std[3] = -1: must be >= 0 (line 3)"
        );
        assert_eq!(
            e("base = { case = 7 }\n"),
            "field base.case = 7: must be 1, 2 or 3 (line 1)"
        );
        // Without a base, the first missing field is named, with what a file must give.
        let missing = e("duration_s = 5\n");
        assert!(
            missing.starts_with("field name: missing field `name`"),
            "{missing}"
        );
        assert!(missing.contains("without `base"), "{missing}");
    }

    #[test]
    fn values_have_bounds() {
        let e = |text: &str| Scenario::from_toml_str(text).unwrap_err().to_string();
        // 1e8 us of latency on a 3 s run: nothing would ever arrive.
        assert_eq!(
            e(
                "base = { case = 2 }\nduration_s = 3\n[faults.measurement_latency]\nfixed_us = 1e8\n"
            ),
            "field faults.measurement_latency.fixed_us = 100000000: plus jitter_us must be below \
             the run length (duration_s in us): no sample would arrive in time (line 4)"
        );
        assert!(
            e("base = { case = 2 }\nduration_s = 3\n[faults.command_latency]\nfixed_us = 2e6\njitter_us = 1e6\n")
                .starts_with("field faults.command_latency.fixed_us = 2000000: plus jitter_us")
        );
        Scenario::from_toml_str(
            "base = { case = 2 }\nduration_s = 3\n[faults.measurement_latency]\nfixed_us = 2e6\n",
        )
        .unwrap();
        assert_eq!(
            e("base = { case = 2 }\n[faults.quantization]\nencoder_counts_per_rev = 4096.5\n"),
            "field faults.quantization.encoder_counts_per_rev = 4096.5: must be a whole number \
             of counts (line 3)"
        );
        let long = format!("base = {{ case = 2 }}\nname = \"{}\"\n", "n".repeat(129));
        assert_eq!(
            e(&long),
            "field name (line 2): is 129 characters long; a name has at most 128 (it goes into \
             every output)"
        );
        let ok = format!("base = {{ case = 2 }}\nname = \"{}\"\n", "n".repeat(128));
        Scenario::from_toml_str(&ok).unwrap();
    }

    #[test]
    fn counts_a_file_cannot_hold_and_stalls_outside_the_run_are_refused() {
        let e = |text: &str| Scenario::from_toml_str(text).unwrap_err().to_string();
        let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        // 2^63: TOML has no such integer, so the processes could not read it back. (The value
        // is shown as the f64 nearest to it.)
        s.seed = 1 << 63;
        let err = s.validate().unwrap_err().to_string();
        assert!(
            err.starts_with("seed = 9.223372036854776e18: must be <= 9223372036854775807"),
            "{err}"
        );
        s.seed = MAX_FILE_INTEGER;
        s.validate().unwrap();
        assert_eq!(s.to_toml_checked().unwrap(), s.to_toml_string());
        // A stall at the run's last tick is in the run; one after it is not.
        s.duration_s = 1.0;
        s.faults.stall = Some(crate::faults::Stall {
            at_seq: 1000,
            ticks: 1001,
        });
        s.validate().unwrap();
        s.faults.stall = Some(crate::faults::Stall {
            at_seq: 1 << 63,
            ticks: 1,
        });
        assert!(
            s.validate().unwrap_err().to_string().starts_with(
                "faults.stall.at_seq = 9.223372036854776e18: must be a tick of the run"
            )
        );
        s.faults.stall = Some(crate::faults::Stall {
            at_seq: 5,
            ticks: 1002,
        });
        assert!(
            s.validate()
                .unwrap_err()
                .to_string()
                .starts_with("faults.stall.ticks = 1002: must be at most the run's ticks")
        );
        assert_eq!(
            e("base = { case = 2 }
duration_s = 1
[faults.stall]
at_seq = 1001
ticks = 1
"),
            "field faults.stall.at_seq = 1001: must be a tick of the run (at most duration_s * \
             rate_hz): a stall after the run's end never happens (line 4)"
        );
    }

    #[test]
    fn safety_limits_that_would_switch_their_rule_off_are_refused_in_a_file() {
        let e = |text: &str| Scenario::from_toml_str(text).unwrap_err().to_string();
        assert!(
            e("base = { case = 2 }\n[safety]\nforce_limit_n = 1e308\n")
                .starts_with("field safety.force_limit_n = 1e308: must be <= readings.u_max")
        );
        assert!(
            e("base = { case = 2 }\n[safety]\nforce_limit_n = 30.5\n")
                .contains("must be <= readings.u_max, the controller's saturation")
        );
        // A lower saturation lowers the largest limit with it; a tighter limit is what a bench
        // rig sets.
        assert!(
            e("base = { case = 2 }\n[readings]\nu_max = 10\n")
                .starts_with("field safety.force_limit_n = 30: must be <= readings.u_max")
        );
        Scenario::from_toml_str(
            "base = { case = 2 }\n[readings]\nu_max = 10\n[safety]\nforce_limit_n = 10\n",
        )
        .unwrap();
        Scenario::from_toml_str("base = { case = 2 }\n[safety]\nforce_limit_n = 5\n").unwrap();
        assert_eq!(
            e("base = { case = 2 }\n[safety]\ntrack_m = [-6.0, 6.5]\n"),
            "field safety.track_m[1] = 6.5: must be within +-6 m, the simulated track (a limit \
             beyond the track could never trip) (line 3)"
        );
        assert!(
            e("base = { case = 2 }\n[safety]\ntrack_m = [-1e308, 1e308]\n")
                .starts_with("field safety.track_m[0]")
        );
        // An unguarded scenario has no limits to check.
        Scenario::from_toml_str(
            "base = { case = 2 }\n[safety]\nenabled = false\nforce_limit_n = 1e308\n",
        )
        .unwrap();
    }

    #[test]
    fn errors_quote_only_a_short_excerpt_of_a_huge_input() {
        // 1 MB of text on one line, and a 1 MB string value: the message stays short.
        let text = "x".repeat(1 << 20);
        let msg = Scenario::from_toml_str(&text).unwrap_err().to_string();
        assert!(msg.len() < 200, "{} bytes: {msg}", msg.len());
        assert!(msg.starts_with("line 1, column "), "{msg}");
        let text = format!(
            "base = {{ case = 2 }}\nseed = \"{}\"\n",
            "s".repeat(1 << 19)
        );
        let msg = Scenario::from_toml_str(&text).unwrap_err().to_string();
        assert!(msg.len() < 400, "{} bytes: {msg}", msg.len());
        assert!(
            msg.starts_with("field seed (line 2): invalid type"),
            "{msg}"
        );
        // Past 1 MiB, a file is refused by its size alone.
        let msg = Scenario::from_toml_str(&"#".repeat(MAX_SCENARIO_BYTES + 1))
            .unwrap_err()
            .to_string();
        assert_eq!(
            msg,
            "is 1048577 bytes long; a scenario file has at most 1048576"
        );
        // A syntax error in the middle of a long line shows the place, not the line.
        let text = format!(
            "name = \"a\"\nseed = {}!{}\n",
            "1".repeat(500),
            "2".repeat(500)
        );
        let msg = Scenario::from_toml_str(&text).unwrap_err().to_string();
        assert!(msg.starts_with("line 2, column "), "{msg}");
        assert!(msg.len() < 250, "{msg}");
    }

    #[test]
    fn errors_quote_at_most_an_excerpt_of_a_huge_key_or_value() {
        let key = "k".repeat(900_000);
        let value = "v".repeat(900_000);
        let too_long = "k".repeat(EXCERPT_CHARS + 1);
        let too_long_value = "v".repeat(EXCERPT_CHARS + 1);
        for (text, starts) in [
            // An unknown key at the top, in a table, in the controller's tagged table, and a
            // table of that name.
            (format!("base = {{ case = 2 }}\n{key} = 1\n"), "field kkkk"),
            (
                format!("base = {{ case = 2 }}\n[safety]\n{key} = 1\n"),
                "field safety.kkkk",
            ),
            (
                format!("base = {{ case = 2 }}\n[controller]\n{key} = \"x\"\n"),
                "field controller.kkkk",
            ),
            (
                format!("base = {{ case = 2 }}\n[{key}]\na = 1\n"),
                "field kkkk",
            ),
            // A value of the wrong type.
            (
                format!("base = {{ case = 2 }}\nseed = \"{value}\"\n"),
                "field seed (line 2): invalid type: string \"vvvv",
            ),
        ] {
            let msg = Scenario::from_toml_str(&text).unwrap_err().to_string();
            assert!(msg.starts_with(starts), "{msg}");
            assert!(msg.contains("(line "), "{msg}");
            assert!(
                !msg.contains(&too_long) && !msg.contains(&too_long_value),
                "quotes more than {EXCERPT_CHARS} characters: {msg}"
            );
            assert!(msg.len() < 400, "{} bytes: {msg}", msg.len());
        }
    }

    #[test]
    fn errors_escape_the_control_characters_of_the_input() {
        let msg = Scenario::from_toml_str("base = { case = 2 }\n\"\\u001b[2J\\u0000\" = 1\n")
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("field \\u{1b}[2J\\0 (line 2): unknown field `\\u{1b}[2J\\0`"),
            "{msg}"
        );
        assert!(!msg.chars().any(char::is_control), "{msg:?}");
        let msg = Scenario::from_toml_str("base = { case = 2 }\nseed = \"\\u001b[2J\"\n")
            .unwrap_err()
            .to_string();
        assert!(!msg.chars().any(char::is_control), "{msg:?}");
        let msg = Scenario::from_toml_str("name = \"a\"\nseed = 1\u{1b}[2J\n")
            .unwrap_err()
            .to_string();
        assert!(!msg.chars().any(char::is_control), "{msg:?}");
    }
}
