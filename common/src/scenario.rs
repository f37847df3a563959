//! Scenarios: the paper's three cases as presets, or a TOML file.
//!
//! A TOML file may name a preset with `base = { case = 2, controller = "hrntsmc" }`
//! and override any field of it; without `base` every field must be given.
//! Unknown keys are refused, and validation names the field and the rule.

use crate::control::{
    Check, ChsmcGains, ControllerKind, GainError, Gains, HntsmcGains, HrntsmcGains, Readings,
};
use crate::faults::Faults;
use crate::model::{Disturbance, ModelError, Params};
use crate::safety::Safety;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why a scenario could not be loaded.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The TOML did not parse, or had an unknown or mistyped key.
    #[error("scenario file: {0}")]
    Parse(String),
    /// A value breaks a rule. (Shown, not chained: the message already names the field.)
    #[error("scenario field {0}")]
    Invalid(GainError),
}

impl From<GainError> for ScenarioError {
    fn from(e: GainError) -> Self {
        Self::Invalid(e)
    }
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

    /// Parses and validates a scenario from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        let merged = match table.remove("base") {
            None => table,
            Some(base) => {
                let base: Base = base
                    .try_into()
                    .map_err(|e: toml::de::Error| ScenarioError::Parse(format!("base: {e}")))?;
                let preset = Self::paper(base.case, base.controller)
                    .map_err(|e| ScenarioError::Invalid(e.within("base")))?;
                let mut preset_table = toml::Table::try_from(&preset)
                    .map_err(|e| ScenarioError::Parse(e.to_string()))?;
                merge(&mut preset_table, table);
                preset_table
            }
        };
        let s: Self = merged
            .try_into()
            .map_err(|e: toml::de::Error| ScenarioError::Parse(e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// The scenario as TOML (complete, no `base`).
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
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
        self.safety
            .validate(&self.initial_state)
            .map_err(|e| e.within("safety"))?;
        Check::positive("fall_angle_deg", self.fall_angle_deg)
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
            "scenario field faults.stall.ticks = 0: must be >= 1 tick"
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
            "scenario field model_error.l_pct = -100: must be > -100 (the controller's parameter must stay positive)"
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
            "scenario field controller.r1 = 0.9: must be > 1"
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
}
