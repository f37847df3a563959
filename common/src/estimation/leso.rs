//! The linear extended state observer of eqs 32-40 with the gain schedule of eq 36.
//!
//! With `1/zeta = R(t)` (paper-notes: zeta1 and xi1 are one symbol):
//! ```text
//! eps     = y - y_hat
//! y_hat'  = rate_hat + a1 R eps
//! rate_hat' = f + b u + n_hat + a2 R^2 eps
//! n_hat'  = a3 R^3 eps
//! ```
//! `R(t) = r_max (t / t_ramp)^3` for `t <= t_ramp`, `r_max` after; the paper
//! uses `r_max = 10`, `t_ramp = 1 s`, so the gains start at zero.

use super::{Estimate, Observer, ObserverInput};
use crate::check::{Check, GainError};
use serde::{Deserialize, Serialize};

/// The gain schedule of eq 36.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Schedule {
    /// Final value of R = 1/zeta [1/s], 10 in the paper: the observer bandwidth.
    pub r_max: f64,
    /// Duration of the cubic ramp [s], 1 in the paper; 0 means no ramp.
    pub t_ramp: f64,
}

impl Default for Schedule {
    fn default() -> Self {
        Self {
            r_max: 10.0,
            t_ramp: 1.0,
        }
    }
}

impl Schedule {
    /// R(t) of eq 36.
    #[inline]
    pub fn r(&self, t: f64) -> f64 {
        if t >= self.t_ramp {
            self.r_max
        } else if t <= 0.0 {
            0.0
        } else {
            let q = t / self.t_ramp;
            self.r_max * q * q * q
        }
    }

    /// Validates the schedule.
    pub fn validate(&self) -> Result<(), GainError> {
        Check::positive("r_max", self.r_max)?;
        Check::non_negative("t_ramp", self.t_ramp)
    }
}

/// The LESO's coefficients: `s^3 + a1 s^2 + a2 s + a3` must be Hurwitz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LesoGains {
    /// a1 [-], 3 in Tables 1-2.
    pub a1: f64,
    /// a2 [-], 3 in Tables 1-2.
    pub a2: f64,
    /// a3 [-], 1 in Tables 1-2.
    pub a3: f64,
}

impl LesoGains {
    /// Tables 1-2: `(s + 1)^3` scaled by R.
    pub const PAPER: Self = Self {
        a1: 3.0,
        a2: 3.0,
        a3: 1.0,
    };

    /// Checks positivity and the Routh-Hurwitz condition `a1 a2 > a3`.
    pub fn validate(&self) -> Result<(), GainError> {
        Check::positive("a1", self.a1)?;
        Check::positive("a2", self.a2)?;
        Check::positive("a3", self.a3)?;
        Check::rule(
            "a3",
            self.a3,
            self.a1 * self.a2 > self.a3,
            "must be < a1*a2 so that s^3 + a1 s^2 + a2 s + a3 is Hurwitz",
        )
    }
}

/// One LESO for one channel (pendulum: eqs 32-35; cart: eqs 37-40).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leso {
    gains: LesoGains,
    schedule: Schedule,
    est: Estimate,
    latched: Option<ObserverInput>,
}

impl Leso {
    /// A LESO at zero with the given gains and schedule.
    pub fn new(gains: LesoGains, schedule: Schedule) -> Self {
        Self {
            gains,
            schedule,
            est: Estimate::default(),
            latched: None,
        }
    }

    /// New coefficients and schedule, keeping the estimates and the latched input: the next
    /// [`advance`](Observer::advance) uses them.
    pub fn retune(&mut self, gains: LesoGains, schedule: Schedule) {
        self.gains = gains;
        self.schedule = schedule;
    }

    /// Back to zero, with nothing latched.
    pub fn reset(&mut self) {
        self.est = Estimate::default();
        self.latched = None;
    }

    /// The time derivative of the estimates for the given inputs (eqs 33-35).
    pub fn derivative(&self, i: &ObserverInput) -> Estimate {
        let r = self.schedule.r(i.t);
        let eps = i.y - self.est.y;
        let g = &self.gains;
        Estimate {
            y: self.est.rate + g.a1 * r * eps,
            rate: i.f + i.b * i.u + self.est.n + g.a2 * r * r * eps,
            n: g.a3 * r * r * r * eps,
        }
    }
}

impl Observer for Leso {
    fn advance(&mut self, dt: f64) {
        if let Some(i) = self.latched {
            let d = self.derivative(&i);
            self.est.y += dt * d.y;
            self.est.rate += dt * d.rate;
            self.est.n += dt * d.n;
        }
    }

    fn latch(&mut self, input: &ObserverInput) {
        self.latched = Some(*input);
    }

    fn estimate(&self) -> Estimate {
        self.est
    }

    fn set(&mut self, e: Estimate) {
        self.est = e;
    }
}

#[cfg(test)]
// Expected values here are exact by construction (0, +-1, clamps, powers of two).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn schedule_of_eq_36() {
        let s = Schedule::default();
        assert_eq!(s.r(0.0), 0.0);
        // 10 * 0.5^3 = 1.25
        assert!((s.r(0.5) - 1.25).abs() < 1e-12);
        assert_eq!(s.r(1.0), 10.0);
        assert_eq!(s.r(7.0), 10.0);
    }

    #[test]
    fn one_step_by_hand() {
        let mut l = Leso::new(LesoGains::PAPER, Schedule::default());
        l.set(Estimate {
            y: 0.1,
            rate: 0.2,
            n: 0.3,
        });
        // t = 2 s: R = 10. eps = 0.15 - 0.1 = 0.05.
        // y'    = 0.2 + 3*10*0.05            = 1.7
        // rate' = 1.0 + 2.0*0.5 + 0.3 + 3*100*0.05 = 17.3
        // n'    = 1*1000*0.05                = 50
        l.latch(&ObserverInput {
            t: 2.0,
            y: 0.15,
            f: 1.0,
            b: 2.0,
            u: 0.5,
        });
        l.advance(0.001);
        let e = l.estimate();
        assert!((e.y - (0.1 + 0.0017)).abs() < 1e-12);
        assert!((e.rate - (0.2 + 0.0173)).abs() < 1e-12);
        assert!((e.n - (0.3 + 0.05)).abs() < 1e-12);
    }

    #[test]
    fn hurwitz_rule_names_field() {
        let g = LesoGains {
            a1: 1.0,
            a2: 1.0,
            a3: 2.0,
        };
        let e = g.validate().unwrap_err();
        assert_eq!(e.field, "a3");
        assert!(e.to_string().contains("Hurwitz"));
    }
}
