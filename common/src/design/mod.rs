//! Controller design: the pure half of `monitor tune`.
//!
//! - [`space`]: the documented box of each controller's gains (and the
//!   HRNTSMC's LESO schedule), and the map from the optimiser's coordinates
//!   into it;
//! - [`objective`]: a candidate's runs and score against the four Table 4
//!   indexes, with feasibility (no fall, no singularity guard, |u| within
//!   its limit);
//! - [`Problem`]: both together over a set of scenarios, one call per
//!   candidate, deterministic and safe to call from many threads.
//!
//! The optimiser itself (CMA-ES, from the `cmaes` crate) and everything that
//! touches files, threads or the clock live in the monitor.

pub mod objective;
pub mod space;

pub use objective::{
    Aggregate, Evaluation, INDEX_NAMES, Infeasible, Objective, ObjectiveError, ReferenceKind,
    RunOutcome, run_candidate,
};
pub use space::{Dim, Space, SpaceError};

use crate::control::Gains;
use crate::scenario::Scenario;

/// A tuning problem: scenarios to score over, the box, the objective, and
/// the reference indexes of each scenario.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The scenarios every candidate runs, the tuned case first.
    pub scenarios: Vec<Scenario>,
    /// The searched box.
    pub space: Space,
    /// The objective.
    pub objective: Objective,
    /// The gains outside the box come from here (the paper's).
    pub base: Gains,
    /// Reference indexes per scenario ([`INDEX_NAMES`] order).
    pub references: Vec<[f64; 4]>,
}

/// One evaluated candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The optimiser's coordinates.
    pub z: Vec<f64>,
    /// The parameter values in the box, in [`Space::dims`] order.
    pub values: Vec<f64>,
    /// The gain set.
    pub gains: Gains,
    /// One run per scenario.
    pub runs: Vec<RunOutcome>,
    /// The score.
    pub evaluation: Evaluation,
}

impl Problem {
    /// The optimiser's coordinates of the base gains (each in `[0, 1]`).
    pub fn start(&self) -> Vec<f64> {
        self.space.coordinates(&self.base)
    }

    /// Runs and scores the candidate at coordinates `z`.
    pub fn evaluate(&self, z: &[f64]) -> Candidate {
        let values = self.space.values(z);
        let gains = self.space.apply(&self.base, &values);
        self.evaluate_gains(z.to_vec(), values, gains)
    }

    /// Runs and scores a given gain set (`z`, `values` are recorded as given).
    pub fn evaluate_gains(&self, z: Vec<f64>, values: Vec<f64>, gains: Gains) -> Candidate {
        let runs: Vec<RunOutcome> = self
            .scenarios
            .iter()
            .map(|s| run_candidate(s, &gains))
            .collect();
        let evaluation = self.objective.score(&runs, &self.references);
        Candidate {
            z,
            values,
            gains,
            runs,
            evaluation,
        }
    }
}
