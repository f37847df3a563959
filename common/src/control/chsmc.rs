//! The conventional hierarchical SMC (eqs 62-65) with the total law of eq 24.
//!
//! `s_i = e + gamma de`; the equivalent control makes `d/dt s_i = 0`:
//! `b1 u1eq = -(f1 + de1/gamma1)`, `b2 u2eq = -(f2 + de3/gamma3)`. The reaching
//! law is eq 65, `-kappa2 sw(S)` (no proportional term). No disturbance estimate.

use super::{Gains, Plain, Surfaces};
use crate::check::{Check, GainError};
use crate::model::Terms;
use serde::{Deserialize, Serialize};

/// CHSMC gains (Table 1 or 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChsmcGains {
    /// Pendulum surface gain gamma1 [s], 3 (Table 1) or 0.5 (Table 2).
    pub gamma1: f64,
    /// Cart surface gain gamma3 [s], equal to gamma1 in the paper.
    pub gamma3: f64,
    /// Second-level weight alpha [m/rad], -2 in the paper.
    pub alpha: f64,
    /// Switching gain kappa2 [m/s^2 scale of S], 0.5 in the paper.
    pub kappa2: f64,
}

impl ChsmcGains {
    /// Table 1 (cases 1-2).
    pub const TABLE1: Self = Self {
        gamma1: 3.0,
        gamma3: 3.0,
        alpha: -2.0,
        kappa2: 0.5,
    };
    /// Table 2 (case 3).
    pub const TABLE2: Self = Self {
        gamma1: 0.5,
        gamma3: 0.5,
        ..Self::TABLE1
    };

    /// gamma > 0, alpha finite and non-zero, kappa2 >= 0.
    pub fn validate(&self) -> Result<(), GainError> {
        Check::positive("gamma1", self.gamma1)?;
        Check::positive("gamma3", self.gamma3)?;
        Check::finite("alpha", self.alpha)?;
        Check::rule("alpha", self.alpha, self.alpha != 0.0, "must be non-zero")?;
        Check::non_negative("kappa2", self.kappa2)
    }
}

/// The CHSMC: eq 24 over the surfaces of [`ChsmcGains`].
pub type Chsmc = Plain<ChsmcGains>;

impl Surfaces for ChsmcGains {
    fn alpha(&self) -> f64 {
        self.alpha
    }
    fn kappa1(&self) -> f64 {
        0.0
    }
    fn kappa2(&self) -> f64 {
        self.kappa2
    }
    fn surfaces(&self, e: [f64; 4], k: &Terms) -> (f64, f64, f64, f64) {
        let [e1, de1, e3, de3] = e;
        (
            e1 + self.gamma1 * de1,
            e3 + self.gamma3 * de3,
            -(k.f1 + de1 / self.gamma1),
            -(k.f2 + de3 / self.gamma3),
        )
    }
    fn of(g: &Gains) -> Option<Self> {
        match g {
            Gains::Chsmc(g) => Some(*g),
            _ => None,
        }
    }
}
