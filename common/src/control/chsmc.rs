//! The conventional hierarchical SMC (eqs 62-65) with the total law of eq 24.
//!
//! `s_i = e + gamma de`; the equivalent control makes `d/dt s_i = 0`:
//! `b1 u1eq = -(f1 + de1/gamma1)`, `b2 u2eq = -(f2 + de3/gamma3)`. The reaching
//! law is eq 65, `-kappa2 sw(S)` (no proportional term). No disturbance estimate.

use super::{
    Check, Controller, Differencer, GainError, Output, Readings, Sample, Telemetry, TotalLaw,
    plain_velocities,
};
use crate::model::Params;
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

/// The CHSMC.
#[derive(Debug, Clone)]
pub struct Chsmc {
    gains: ChsmcGains,
    params: Params,
    readings: Readings,
    law: TotalLaw,
    diff: Differencer,
    guard_count: u64,
}

impl Chsmc {
    /// A CHSMC with validated gains.
    pub fn new(gains: ChsmcGains, params: Params, readings: Readings) -> Self {
        Self {
            gains,
            params,
            readings,
            law: TotalLaw {
                alpha: gains.alpha,
                kappa1: 0.0,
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

impl Controller for Chsmc {
    fn update(&mut self, y: &Sample) -> Output {
        let g = &self.gains;
        let (de1, de3) = plain_velocities(self.readings.velocity, &mut self.diff, y);
        let (e1, e3) = (y.x[0], y.x[2]);
        let k = self.params.terms(e1, de1);
        let s1 = e1 + g.gamma1 * de1;
        let s2 = e3 + g.gamma3 * de3;
        let s = g.alpha * s1 + s2;
        let b1u1 = -(k.f1 + de1 / g.gamma1);
        let b2u2 = -(k.f2 + de3 / g.gamma3);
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
