//! The hierarchical nonsingular terminal SMC (eqs 58-61) with the total law of eq 24.
//!
//! `s_i = e + gamma sig(de)^r`; the equivalent control makes `d/dt s_i = 0`:
//! `b1 u1eq = -(f1 + sig(de1)^(2-r1) / (gamma1 r1))`, likewise for the cart.
//! The reaching law is eq 61, `-kappa1 S - kappa2 sw(S)`. No disturbance estimate.

use super::{Gains, Plain, Surfaces, sig};
use crate::check::{Check, GainError};
use crate::model::Terms;
use serde::{Deserialize, Serialize};

/// HNTSMC gains (Table 1 or 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HntsmcGains {
    /// Pendulum surface gain gamma1, 3 (Table 1) or 0.1 (Table 2).
    pub gamma1: f64,
    /// Pendulum exponent r1, in (1, 2); 5/3 in the paper.
    pub r1: f64,
    /// Cart surface gain gamma3, equal to gamma1 in the paper.
    pub gamma3: f64,
    /// Cart exponent r3, in (1, 2); equal to r1 in the paper.
    pub r3: f64,
    /// Second-level weight alpha, -2 in the paper.
    pub alpha: f64,
    /// Proportional reaching gain kappa1 [1/s], 2 (Table 1) or 0.2 (Table 2).
    pub kappa1: f64,
    /// Switching gain kappa2, 1 in the paper.
    pub kappa2: f64,
}

impl HntsmcGains {
    /// Table 1 (cases 1-2).
    pub const TABLE1: Self = Self {
        gamma1: 3.0,
        r1: 5.0 / 3.0,
        gamma3: 3.0,
        r3: 5.0 / 3.0,
        alpha: -2.0,
        kappa1: 2.0,
        kappa2: 1.0,
    };
    /// Table 2 (case 3).
    pub const TABLE2: Self = Self {
        gamma1: 0.1,
        gamma3: 0.1,
        kappa1: 0.2,
        ..Self::TABLE1
    };

    /// gamma > 0, 1 < r < 2, alpha finite and non-zero, kappas >= 0.
    pub fn validate(&self) -> Result<(), GainError> {
        Check::positive("gamma1", self.gamma1)?;
        Check::positive("gamma3", self.gamma3)?;
        for (name, r) in [("r1", self.r1), ("r3", self.r3)] {
            Check::finite(name, r)?;
            Check::rule(name, r, r > 1.0, "must be > 1")?;
            Check::rule(
                name,
                r,
                r < 2.0,
                "must be < 2 (nonsingular terminal surface)",
            )?;
        }
        Check::finite("alpha", self.alpha)?;
        Check::rule("alpha", self.alpha, self.alpha != 0.0, "must be non-zero")?;
        Check::non_negative("kappa1", self.kappa1)?;
        Check::non_negative("kappa2", self.kappa2)
    }
}

/// The HNTSMC: eq 24 over the surfaces of [`HntsmcGains`].
pub type Hntsmc = Plain<HntsmcGains>;

impl Surfaces for HntsmcGains {
    fn alpha(&self) -> f64 {
        self.alpha
    }
    fn kappa1(&self) -> f64 {
        self.kappa1
    }
    fn kappa2(&self) -> f64 {
        self.kappa2
    }
    fn surfaces(&self, e: [f64; 4], k: &Terms) -> (f64, f64, f64, f64) {
        let [e1, de1, e3, de3] = e;
        (
            e1 + self.gamma1 * sig(de1, self.r1),
            e3 + self.gamma3 * sig(de3, self.r3),
            -(k.f1 + sig(de1, 2.0 - self.r1) / (self.gamma1 * self.r1)),
            -(k.f2 + sig(de3, 2.0 - self.r3) / (self.gamma3 * self.r3)),
        )
    }
    fn of(g: &Gains) -> Option<Self> {
        match g {
            Gains::Hntsmc(g) => Some(*g),
            _ => None,
        }
    }
}
