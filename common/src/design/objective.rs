//! What the tuner minimises: the four indexes of Table 4 (IAE x1, IAE x3,
//! ECI, AICE with u sampled every 0.1 s), each as a ratio to a reference
//! (by default the paper's own gains in the same scenario), over one or more
//! scenarios.
//!
//! A candidate is **infeasible** when, in any scenario, the pendulum falls
//! (|x1| beyond the scenario's fall angle, or a state that is not finite),
//! the eq-24 singularity guard acts even once, an index is not finite, or
//! |u| exceeds the force limit (the controller saturates at `u_max`, so this
//! last one is a check that the limit held, never expected to fire).
//!
//! A feasible candidate scores, per scenario `j`, with ratios
//! `r_i = index_i / reference_i` and weights `w_i`:
//! - `aggregate = "max"` (default): `max_i w_i r_i + tie_break * sum_i w_i r_i / sum_i w_i`.
//!   Below 1 with `tie_break = 0` means better than the reference on every
//!   weighted index at once, which is the goal; the small mean term (0.05)
//!   keeps improving the indexes that are not the worst.
//! - `aggregate = "sum"`: `sum_i w_i r_i / sum_i w_i`.
//!
//! and the candidate's score is the worst over its scenarios. An infeasible
//! candidate scores `1e6 + 1e3 * sum_j (1 - t_survived_j / T_j) + sum_j
//! min(guard_j, 999)`: always worse than any feasible one, and better the
//! longer it stays up. CMA-ES ranks candidates, so only this order matters.

use crate::control::Gains;
use crate::scenario::Scenario;
use crate::sim::{RunSummary, simulate_until};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

/// The names of the four Table 4 indexes, in order.
pub const INDEX_NAMES: [&str; 4] = ["iae_x1", "iae_x3", "eci", "aice_100ms"];

/// Score of an infeasible candidate before its penalties.
pub const INFEASIBLE: f64 = 1e6;

/// How the weighted ratios of one scenario combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Aggregate {
    /// The worst weighted ratio, plus `tie_break` times their mean.
    #[default]
    Max,
    /// The weighted mean of the ratios.
    Sum,
}

/// What the ratios are taken against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// The paper's gains (Table 1 or 2) simulated in the same scenario; the
    /// published table where those gains fall.
    #[default]
    PaperGains,
    /// The published Tables 3-5 (paper cases only).
    Published,
}

/// Weights of the four indexes; 0 leaves an index out.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Weights {
    /// IAE x1.
    pub iae_x1: f64,
    /// IAE x3.
    pub iae_x3: f64,
    /// ECI.
    pub eci: f64,
    /// AICE at 100 ms.
    pub aice_100ms: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Self {
            iae_x1: 1.0,
            iae_x3: 1.0,
            eci: 1.0,
            aice_100ms: 1.0,
        }
    }
}

impl Weights {
    /// As an array in [`INDEX_NAMES`] order.
    pub fn array(&self) -> [f64; 4] {
        [self.iae_x1, self.iae_x3, self.eci, self.aice_100ms]
    }
}

/// The objective, as an `--objective` TOML file gives it (every field optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Objective {
    /// How the ratios of one scenario combine.
    pub aggregate: Aggregate,
    /// Weight of the mean ratio added to the worst one with `aggregate = "max"`, typically 0-0.2.
    pub tie_break: f64,
    /// What the ratios are taken against.
    pub reference: ReferenceKind,
    /// Weights of the four indexes.
    pub weights: Weights,
    /// Bounds replacing the default box's, e.g. `k1 = [0.5, 5]`.
    pub bounds: std::collections::BTreeMap<String, [f64; 2]>,
}

impl Default for Objective {
    fn default() -> Self {
        Self {
            aggregate: Aggregate::Max,
            tie_break: 0.05,
            reference: ReferenceKind::PaperGains,
            weights: Weights::default(),
            bounds: std::collections::BTreeMap::new(),
        }
    }
}

/// An objective field that breaks a rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObjectiveError {
    /// The TOML did not parse, or had an unknown key.
    #[error("objective file: {0}")]
    Parse(String),
    /// A value breaks a rule.
    #[error("objective field {field} = {value}: {rule}")]
    Invalid {
        /// The field.
        field: String,
        /// Its value.
        value: f64,
        /// The rule.
        rule: &'static str,
    },
}

impl Objective {
    /// Parses and validates an objective from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ObjectiveError> {
        let o: Self = toml::from_str(text).map_err(|e| ObjectiveError::Parse(e.to_string()))?;
        o.validate()?;
        Ok(o)
    }

    /// Weights finite and >= 0, at least one positive; `tie_break` finite and >= 0.
    pub fn validate(&self) -> Result<(), ObjectiveError> {
        let bad = |field: &str, value, rule| ObjectiveError::Invalid {
            field: field.to_owned(),
            value,
            rule,
        };
        for (name, w) in INDEX_NAMES.iter().zip(self.weights.array()) {
            if !(w.is_finite() && w >= 0.0) {
                return Err(bad(
                    &format!("weights.{name}"),
                    w,
                    "must be a finite number >= 0",
                ));
            }
        }
        let total: f64 = self.weights.array().iter().sum();
        if total <= 0.0 {
            return Err(bad("weights", total, "at least one weight must be > 0"));
        }
        if !(self.tie_break.is_finite() && self.tie_break >= 0.0) {
            return Err(bad(
                "tie_break",
                self.tie_break,
                "must be a finite number >= 0",
            ));
        }
        Ok(())
    }

    /// The score of one feasible scenario from its ratios.
    pub fn combine(&self, ratios: &[f64; 4]) -> f64 {
        let w = self.weights.array();
        let total: f64 = w.iter().sum();
        let mean = ratios.iter().zip(w).map(|(r, w)| r * w).sum::<f64>() / total;
        match self.aggregate {
            Aggregate::Sum => mean,
            Aggregate::Max => {
                let worst = ratios
                    .iter()
                    .zip(w)
                    .filter(|(_, w)| *w > 0.0)
                    .map(|(r, w)| r * w)
                    .fold(f64::NEG_INFINITY, f64::max);
                worst + self.tie_break * mean
            }
        }
    }

    /// Scores the runs of one candidate, one per scenario, against `references`
    /// (one per scenario, in [`INDEX_NAMES`] order).
    pub fn score(&self, runs: &[RunOutcome], references: &[[f64; 4]]) -> Evaluation {
        let ratios: Vec<[f64; 4]> = runs
            .iter()
            .zip(references)
            .map(|(r, refs)| std::array::from_fn(|i| r.indexes[i] / refs[i]))
            .collect();
        let feasible = runs.iter().all(|r| r.infeasible.is_none());
        let score = if feasible {
            let worst = ratios
                .iter()
                .map(|r| self.combine(r))
                .fold(f64::NEG_INFINITY, f64::max);
            if worst.is_finite() {
                worst.min(INFEASIBLE / 10.0)
            } else {
                INFEASIBLE
            }
        } else {
            INFEASIBLE
                + runs
                    .iter()
                    .map(|r| {
                        1e3 * (1.0 - r.survived_s / r.duration_s).clamp(0.0, 1.0)
                            + r.guard_activations.min(999) as f64
                    })
                    .sum::<f64>()
        };
        Evaluation {
            score,
            feasible,
            ratios,
        }
    }
}

/// Why a run makes a candidate infeasible.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum Infeasible {
    /// The pendulum fell (or the state stopped being finite) at this time [s].
    Fell {
        /// When.
        at_s: f64,
    },
    /// The eq-24 singularity guard acted this many times.
    Guard {
        /// How often.
        activations: u64,
    },
    /// An index is not finite.
    NotFinite,
    /// |u| exceeded the force limit.
    OverLimit {
        /// The largest |u| [N].
        max_abs_u: f64,
    },
}

/// One scenario's run of a candidate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunOutcome {
    /// IAE x1, IAE x3, ECI, AICE at 100 ms ([`INDEX_NAMES`] order).
    pub indexes: [f64; 4],
    /// AICE at 1 ms [N].
    pub aice_1ms: f64,
    /// Largest |u| applied [N].
    pub max_abs_u: f64,
    /// Peak |e3| [m].
    pub peak_cart_error: f64,
    /// Eq-24 guard activations.
    pub guard_activations: u64,
    /// How long it ran before falling, or the whole duration [s].
    pub survived_s: f64,
    /// The scenario's duration [s].
    pub duration_s: f64,
    /// Why this run is infeasible, if it is.
    pub infeasible: Option<Infeasible>,
}

impl RunOutcome {
    /// The outcome of a finished (or stopped) run of `s`.
    pub fn from_summary(s: &Scenario, r: &RunSummary) -> Self {
        let i = &r.indexes;
        let indexes = [i.iae_x1, i.iae_x3, i.eci, i.aice_100ms];
        let st = &r.stats;
        let infeasible = if let Some(at_s) = st.fell_at_s {
            Some(Infeasible::Fell { at_s })
        } else if r.guard_activations > 0 {
            Some(Infeasible::Guard {
                activations: r.guard_activations,
            })
        } else if indexes.iter().any(|v| !v.is_finite()) {
            Some(Infeasible::NotFinite)
        } else if st.max_abs_u > s.readings.u_max {
            Some(Infeasible::OverLimit {
                max_abs_u: st.max_abs_u,
            })
        } else {
            None
        };
        Self {
            indexes,
            aice_1ms: i.aice_1ms,
            max_abs_u: st.max_abs_u,
            peak_cart_error: st.peak_cart_error,
            guard_activations: r.guard_activations,
            survived_s: st.fell_at_s.unwrap_or(s.duration_s),
            duration_s: s.duration_s,
            infeasible,
        }
    }
}

/// A candidate's score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// What the optimiser minimises.
    pub score: f64,
    /// No run was infeasible.
    pub feasible: bool,
    /// Index ratios to the reference, per scenario.
    pub ratios: Vec<[f64; 4]>,
}

/// Runs `s` with `gains` in process, stopping once the pendulum has fallen.
/// Invalid gains (which the box never produces) count as a fall at t = 0.
///
/// The search runs the paper's math unguarded, as `monitor paper` does (`Safety::OFF`): a
/// candidate is scored by what its controller does, a fall included, not cut short by the
/// safety supervisor. The tuned scenario keeps the scenario's `[safety]`, so `monitor run` of
/// it is guarded, and bit-identical to the search's run as long as nothing trips.
pub fn run_candidate(s: &Scenario, gains: &Gains) -> RunOutcome {
    let mut s = s.clone();
    s.controller = *gains;
    s.safety = crate::safety::Safety::OFF;
    if s.validate().is_err() {
        return RunOutcome {
            indexes: [f64::NAN; 4],
            aice_1ms: f64::NAN,
            max_abs_u: 0.0,
            peak_cart_error: 0.0,
            guard_activations: 0,
            survived_s: 0.0,
            duration_s: s.duration_s,
            infeasible: Some(Infeasible::Fell { at_s: 0.0 }),
        };
    }
    let fall = s.fall_angle_deg.to_radians();
    let summary = simulate_until(&s, |step| {
        if crate::metrics::fallen(step.plant.x[0], step.plant.x[2], fall) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    RunOutcome::from_summary(&s, &summary)
}

#[cfg(test)]
// Expected values here are exact by construction (0, +-1, clamps, powers of two).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::control::ControllerKind;

    fn outcome(indexes: [f64; 4], infeasible: Option<Infeasible>, survived_s: f64) -> RunOutcome {
        RunOutcome {
            indexes,
            aice_1ms: 0.0,
            max_abs_u: 1.0,
            peak_cart_error: 0.0,
            guard_activations: 0,
            survived_s,
            duration_s: 100.0,
            infeasible,
        }
    }

    #[test]
    fn max_aggregate_by_hand() {
        let o = Objective::default();
        // ratios 0.5, 0.8, 0.9, 0.4: worst 0.9, mean 0.65; 0.9 + 0.05 * 0.65 = 0.9325
        let e = o.score(
            &[outcome([1.0, 1.6, 0.9, 0.2], None, 100.0)],
            &[[2.0, 2.0, 1.0, 0.5]],
        );
        assert!(e.feasible);
        assert!((e.score - 0.9325).abs() < 1e-12, "{}", e.score);
        let sum = Objective {
            aggregate: Aggregate::Sum,
            ..Objective::default()
        };
        assert!((sum.combine(&[0.5, 0.8, 0.9, 0.4]) - 0.65).abs() < 1e-12);
    }

    #[test]
    fn infeasible_is_worse_and_ordered_by_survival() {
        let o = Objective::default();
        let refs = [[1.0; 4]];
        let ok = o.score(&[outcome([50.0; 4], None, 100.0)], &refs);
        let late = o.score(
            &[outcome(
                [1.0; 4],
                Some(Infeasible::Fell { at_s: 80.0 }),
                80.0,
            )],
            &refs,
        );
        let early = o.score(
            &[outcome([1.0; 4], Some(Infeasible::Fell { at_s: 2.0 }), 2.0)],
            &refs,
        );
        assert!(ok.score < late.score && late.score < early.score);
        // 1e6 + 1e3 * (1 - 80/100) = 1_000_200
        assert!((late.score - 1_000_200.0).abs() < 1e-6);
    }

    #[test]
    fn paper_gains_in_case_3_fall_and_are_infeasible() {
        let mut s = Scenario::paper(3, ControllerKind::Hrntsmc).unwrap();
        s.duration_s = 5.0;
        let r = run_candidate(&s, &s.controller.clone());
        assert!(
            matches!(r.infeasible, Some(Infeasible::Fell { .. })),
            "{r:?}"
        );
        assert!(r.survived_s < 5.0);
    }

    #[test]
    fn objective_file_errors_name_the_field() {
        let e = Objective::from_toml_str("[weights]\neci = -1\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "objective field weights.eci = -1: must be a finite number >= 0"
        );
        assert!(
            Objective::from_toml_str("agregate = \"max\"\n")
                .unwrap_err()
                .to_string()
                .contains("agregate")
        );
        let o = Objective::from_toml_str("aggregate = \"sum\"\n[bounds]\nk1 = [0.5, 5]\n").unwrap();
        assert_eq!(o.aggregate, Aggregate::Sum);
        assert_eq!(o.bounds["k1"], [0.5, 5.0]);
    }
}
