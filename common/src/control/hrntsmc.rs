//! The proposed hierarchical recursive nonsingular terminal SMC
//! (eqs 12-26 with the LESO-based equivalent controls of eqs 41-42).
//!
//! ```text
//! s1     = de1 + k1 e1 + gamma1 sig(e1)^r1                    (12)
//! sigma1 = s1 + gamma2 * integral sig(s1)^r2                  (13)
//! b1 u1eq = -(f1 + n1_hat + k1 de1 + gamma1 r1 |e1|^(r1-1) de1 + gamma2 sig(s1)^r2)   (41)
//! ```
//! and likewise for the cart with k2, gamma3, r3, gamma4, r4 (eqs 16-17, 42;
//! eq 19's `r2` read as `r3`). `S = alpha sigma1 + sigma2` (eq 20) and the
//! total law is eq 24 with the reaching law `-kappa1 S - kappa2 sw(S)`.
//!
//! The two integrals and the two LESOs are advanced once per sample by
//! explicit Euler over the interval between sample stamps.

use super::{
    Controller, Differencer, Gains, LesoInit, LesoTerms, Output, Readings, Sample, Telemetry,
    TotalLaw, VelocitySource, sig,
};
use crate::check::{Check, GainError};
use crate::estimation::{Estimate, Leso, LesoGains, Observer, ObserverInput, Schedule};
use crate::model::Params;
use serde::{Deserialize, Serialize};

/// HRNTSMC gains (Table 1 or 2), including its two LESOs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HrntsmcGains {
    /// Pendulum linear surface gain k1 [1/s], 2 (Table 1) or 0.1 (Table 2).
    pub k1: f64,
    /// Pendulum terminal gain gamma1, 3 (Table 1) or 0.1 (Table 2).
    pub gamma1: f64,
    /// Pendulum terminal exponent r1 > 1, 5/3 in the paper.
    pub r1: f64,
    /// Pendulum recursive gain gamma2, 2 in the paper.
    pub gamma2: f64,
    /// Pendulum recursive exponent r2 in (0, 1), 0.7 in the paper.
    pub r2: f64,
    /// Cart linear surface gain k2 [1/s], equal to k1 in the paper.
    pub k2: f64,
    /// Cart terminal gain gamma3, equal to gamma1 in the paper.
    pub gamma3: f64,
    /// Cart terminal exponent r3 > 1, equal to r1 in the paper.
    pub r3: f64,
    /// Cart recursive gain gamma4, equal to gamma2 in the paper.
    pub gamma4: f64,
    /// Cart recursive exponent r4 in (0, 1), equal to r2 in the paper.
    pub r4: f64,
    /// Second-level weight alpha, -2 in the paper (multiplies sigma1).
    pub alpha: f64,
    /// Proportional reaching gain kappa1 [1/s], 2 (Table 1) or 0.2 (Table 2).
    pub kappa1: f64,
    /// Switching gain kappa2, 0.01 in the paper.
    pub kappa2: f64,
    /// Pendulum LESO a1, a2, a3: 3, 3, 1 in the paper.
    pub a1: f64,
    /// See `a1`.
    pub a2: f64,
    /// See `a1`.
    pub a3: f64,
    /// Cart LESO a4, a5, a6: equal to a1, a2, a3 in the paper.
    pub a4: f64,
    /// See `a4`.
    pub a5: f64,
    /// See `a4`.
    pub a6: f64,
    /// The eq-36 schedule, shared by both LESOs (xi2 = xi1).
    #[serde(default)]
    pub schedule: Schedule,
}

impl HrntsmcGains {
    /// Table 1 (cases 1-2).
    pub const TABLE1: Self = Self {
        k1: 2.0,
        gamma1: 3.0,
        r1: 5.0 / 3.0,
        gamma2: 2.0,
        r2: 0.7,
        k2: 2.0,
        gamma3: 3.0,
        r3: 5.0 / 3.0,
        gamma4: 2.0,
        r4: 0.7,
        alpha: -2.0,
        kappa1: 2.0,
        kappa2: 0.01,
        a1: 3.0,
        a2: 3.0,
        a3: 1.0,
        a4: 3.0,
        a5: 3.0,
        a6: 1.0,
        schedule: Schedule {
            r_max: 10.0,
            t_ramp: 1.0,
        },
    };
    /// Table 2 (case 3).
    pub const TABLE2: Self = Self {
        k1: 0.1,
        gamma1: 0.1,
        k2: 0.1,
        gamma3: 0.1,
        kappa1: 0.2,
        ..Self::TABLE1
    };

    /// The pendulum LESO's coefficients.
    pub fn leso1(&self) -> LesoGains {
        LesoGains {
            a1: self.a1,
            a2: self.a2,
            a3: self.a3,
        }
    }

    /// The cart LESO's coefficients.
    pub fn leso2(&self) -> LesoGains {
        LesoGains {
            a1: self.a4,
            a2: self.a5,
            a3: self.a6,
        }
    }

    /// r1, r3 > 1; 0 < r2, r4 < 1; gains >= 0; alpha non-zero; Hurwitz LESOs.
    pub fn validate(&self) -> Result<(), GainError> {
        for (name, r) in [("r1", self.r1), ("r3", self.r3)] {
            Check::finite(name, r)?;
            Check::rule(name, r, r > 1.0, "must be > 1")?;
        }
        for (name, r) in [("r2", self.r2), ("r4", self.r4)] {
            Check::finite(name, r)?;
            Check::rule(name, r, r > 0.0 && r < 1.0, "must satisfy 0 < r < 1")?;
        }
        for (name, v) in [
            ("k1", self.k1),
            ("k2", self.k2),
            ("gamma1", self.gamma1),
            ("gamma2", self.gamma2),
            ("gamma3", self.gamma3),
            ("gamma4", self.gamma4),
            ("kappa1", self.kappa1),
            ("kappa2", self.kappa2),
        ] {
            Check::non_negative(name, v)?;
        }
        Check::finite("alpha", self.alpha)?;
        Check::rule("alpha", self.alpha, self.alpha != 0.0, "must be non-zero")?;
        self.leso1().validate()?;
        self.leso2().validate().map_err(|e| {
            let renamed = match e.field.as_str() {
                "a1" => "a4",
                "a2" => "a5",
                _ => "a6",
            };
            GainError {
                field: renamed.to_owned(),
                ..e
            }
        })?;
        self.schedule.validate().map_err(|e| e.within("schedule"))
    }
}

/// The HRNTSMC: its surfaces' integrals and its two LESOs.
#[derive(Debug, Clone)]
pub struct Hrntsmc {
    gains: HrntsmcGains,
    params: Params,
    readings: Readings,
    law: TotalLaw,
    leso1: Leso,
    leso2: Leso,
    /// `integral sig(s1)^r2` and `integral sig(s2)^r4` at the current sample.
    integral: (f64, f64),
    /// Their integrands at the previous sample.
    integrand: (f64, f64),
    prev_t_ns: Option<u64>,
    diff: Differencer,
    guard_count: u64,
}

impl Hrntsmc {
    /// An HRNTSMC with validated gains.
    pub fn new(gains: HrntsmcGains, params: Params, readings: Readings) -> Self {
        Self {
            gains,
            params,
            readings,
            law: Self::law(&gains, &readings),
            leso1: Leso::new(gains.leso1(), gains.schedule),
            leso2: Leso::new(gains.leso2(), gains.schedule),
            integral: (0.0, 0.0),
            integrand: (0.0, 0.0),
            prev_t_ns: None,
            diff: Differencer::default(),
            guard_count: 0,
        }
    }

    fn law(gains: &HrntsmcGains, readings: &Readings) -> TotalLaw {
        TotalLaw {
            alpha: gains.alpha,
            kappa1: gains.kappa1,
            kappa2: gains.kappa2,
            switching: readings.switching,
            guard_min_den: readings.guard_min_den,
            u_max: readings.u_max,
        }
    }

    /// Advances the integrals and the LESOs from the previous sample to `y`,
    /// or sets the initial state on the first sample.
    fn advance_to(&mut self, y: &Sample) {
        match self.prev_t_ns {
            Some(p) if y.t_ns > p => {
                let dt = (y.t_ns - p) as f64 * 1e-9;
                self.integral.0 += dt * self.integrand.0;
                self.integral.1 += dt * self.integrand.1;
                self.leso1.advance(dt);
                self.leso2.advance(dt);
            }
            Some(_) => {}
            None => {
                if self.readings.leso_init == LesoInit::Measured {
                    self.leso1.set(Estimate {
                        y: y.x[0],
                        rate: y.x[1],
                        n: 0.0,
                    });
                    self.leso2.set(Estimate {
                        y: y.x[2],
                        rate: y.x[3],
                        n: 0.0,
                    });
                }
            }
        }
        self.prev_t_ns = Some(y.t_ns);
    }
}

impl Controller for Hrntsmc {
    fn update(&mut self, y: &Sample) -> Output {
        self.advance_to(y);
        let g = &self.gains;
        let (h1, h2) = (self.leso1.estimate(), self.leso2.estimate());
        let (de1, de3) = match self.readings.velocity {
            VelocitySource::Measured => (y.x[1], y.x[3]),
            VelocitySource::Leso => (h1.rate, h2.rate),
            VelocitySource::Differenced => self.diff.rates(y),
        };
        let (e1, e3) = (y.x[0], y.x[2]);
        let k = self.params.terms(e1, de1);

        // |e|^(r-1) once: sig(e)^r = |e|^(r-1) * e.
        let p1 = e1.abs().powf(g.r1 - 1.0);
        let p3 = e3.abs().powf(g.r3 - 1.0);
        let s1 = de1 + g.k1 * e1 + g.gamma1 * p1 * e1;
        let s2 = de3 + g.k2 * e3 + g.gamma3 * p3 * e3;
        let q1 = sig(s1, g.r2);
        let q2 = sig(s2, g.r4);
        let sigma1 = s1 + g.gamma2 * self.integral.0;
        let sigma2 = s2 + g.gamma4 * self.integral.1;
        let b1u1 = -(k.f1 + h1.n + g.k1 * de1 + g.gamma1 * g.r1 * p1 * de1 + g.gamma2 * q1);
        let b2u2 = -(k.f2 + h2.n + g.k2 * de3 + g.gamma3 * g.r3 * p3 * de3 + g.gamma4 * q2);
        let s = g.alpha * sigma1 + sigma2;
        let out = self.law.apply(&k, b1u1, b2u2, s);
        self.guard_count += u64::from(out.guard);

        self.integrand = (q1, q2);
        let kl = match self.readings.leso_terms {
            LesoTerms::Measured => k,
            LesoTerms::Estimated => self.params.terms(h1.y, h1.rate),
        };
        let t = y.t();
        self.leso1.latch(&ObserverInput {
            t,
            y: e1,
            f: kl.f1,
            b: kl.b1,
            u: out.u,
        });
        self.leso2.latch(&ObserverInput {
            t,
            y: e3,
            f: kl.f2,
            b: kl.b2,
            u: out.u,
        });

        Output {
            u: out.u,
            u_unsat: out.u_unsat,
            telemetry: Telemetry {
                s1,
                s2,
                sigma1,
                sigma2,
                s_total: s,
                n1_hat: h1.n,
                n2_hat: h2.n,
                x_hat: [h1.y, h1.rate, h2.y, h2.rate],
                ueq: out.ueq,
                usw: out.usw,
                guard_active: out.guard,
            },
        }
    }

    fn reset(&mut self) {
        *self = Self::new(self.gains, self.params, self.readings);
    }

    fn guard_activations(&self) -> u64 {
        self.guard_count
    }

    fn retune(&mut self, gains: &Gains) -> bool {
        let Gains::Hrntsmc(g) = *gains else {
            return false;
        };
        self.gains = g;
        self.law = Self::law(&g, &self.readings);
        self.leso1.retune(g.leso1(), g.schedule);
        self.leso2.retune(g.leso2(), g.schedule);
        true
    }
}
