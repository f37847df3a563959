//! The hierarchical nonsingular terminal SMC (eqs 58-61) with the total law of eq 24.
//!
//! `s_i = e + gamma sig(de)^r`; the equivalent control makes `d/dt s_i = 0`:
//! `b1 u1eq = -(f1 + sig(de1)^(2-r1) / (gamma1 r1))`, likewise for the cart.
//! The reaching law is eq 61, `-kappa1 S - kappa2 sw(S)`. No disturbance estimate.

use super::{
    Check, Controller, Differencer, GainError, Output, Readings, Sample, Telemetry, TotalLaw,
    plain_velocities, sig,
};
use crate::model::Params;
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

/// The HNTSMC.
#[derive(Debug, Clone)]
pub struct Hntsmc {
    gains: HntsmcGains,
    params: Params,
    readings: Readings,
    law: TotalLaw,
    diff: Differencer,
    guard_count: u64,
}

impl Hntsmc {
    /// An HNTSMC with validated gains.
    pub fn new(gains: HntsmcGains, params: Params, readings: Readings) -> Self {
        Self {
            gains,
            params,
            readings,
            law: TotalLaw {
                alpha: gains.alpha,
                kappa1: gains.kappa1,
                kappa2: gains.kappa2,
                switching: readings.switching,
                guard_min_den: readings.guard_min_den,
                u_max: readings.u_max,
            },
            diff: Differencer::default(),
            guard_count: 0,
        }
    }
}

impl Controller for Hntsmc {
    fn update(&mut self, y: &Sample) -> Output {
        let g = &self.gains;
        let (de1, de3) = plain_velocities(self.readings.velocity, &mut self.diff, y);
        let (e1, e3) = (y.x[0], y.x[2]);
        let k = self.params.terms(e1, de1);
        let s1 = e1 + g.gamma1 * sig(de1, g.r1);
        let s2 = e3 + g.gamma3 * sig(de3, g.r3);
        let s = g.alpha * s1 + s2;
        let b1u1 = -(k.f1 + sig(de1, 2.0 - g.r1) / (g.gamma1 * g.r1));
        let b2u2 = -(k.f2 + sig(de3, 2.0 - g.r3) / (g.gamma3 * g.r3));
        let out = self.law.apply(&k, b1u1, b2u2, s);
        self.guard_count += u64::from(out.guard);
        Output {
            u: out.u,
            u_unsat: out.u_unsat,
            telemetry: Telemetry {
                s1,
                s2,
                sigma1: s1,
                sigma2: s2,
                s_total: s,
                n1_hat: 0.0,
                n2_hat: 0.0,
                x_hat: [e1, de1, e3, de3],
                ueq: out.ueq,
                usw: out.usw,
                guard_active: out.guard,
            },
        }
    }

    fn reset(&mut self) {
        self.diff = Differencer::default();
        self.guard_count = 0;
    }

    fn guard_activations(&self) -> u64 {
        self.guard_count
    }
}
