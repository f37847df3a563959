//! The shared body of the two controllers without an observer (CHSMC and
//! HNTSMC): velocities, first-level surfaces, eq 24. They differ only in
//! their surfaces and equivalent controls, which their gains type supplies.

use super::{
    Controller, Differencer, Gains, Output, Readings, Sample, Telemetry, TotalLaw, plain_velocities,
};
use crate::model::{Params, Terms};

/// The first level of a hierarchical SMC without an observer.
pub trait Surfaces: Copy + Send {
    /// Second-level weight alpha of `S = alpha s1 + s2`.
    fn alpha(&self) -> f64;
    /// Proportional reaching gain kappa1 (0 for the CHSMC's eq 65).
    fn kappa1(&self) -> f64;
    /// Switching gain kappa2.
    fn kappa2(&self) -> f64;
    /// `(s1, s2, b1 u1eq, b2 u2eq)` at errors `e = [e1, de1, e3, de3]` with nominal terms `k`.
    fn surfaces(&self, e: [f64; 4], k: &Terms) -> (f64, f64, f64, f64);
    /// These gains, out of `g`, if `g` is of this controller.
    fn of(g: &Gains) -> Option<Self>;
}

/// A hierarchical SMC with the surfaces of `G` and the total law of eq 24.
#[derive(Debug, Clone)]
pub struct Plain<G> {
    gains: G,
    params: Params,
    readings: Readings,
    law: TotalLaw,
    diff: Differencer,
    guard_count: u64,
}

impl<G: Surfaces> Plain<G> {
    /// A controller with validated gains.
    pub fn new(gains: G, params: Params, readings: Readings) -> Self {
        Self {
            gains,
            params,
            readings,
            law: Self::law(&gains, &readings),
            diff: Differencer::default(),
            guard_count: 0,
        }
    }

    fn law(gains: &G, readings: &Readings) -> TotalLaw {
        TotalLaw {
            alpha: gains.alpha(),
            kappa1: gains.kappa1(),
            kappa2: gains.kappa2(),
            switching: readings.switching,
            guard_min_den: readings.guard_min_den,
            u_max: readings.u_max,
        }
    }
}

impl<G: Surfaces> Controller for Plain<G> {
    fn update(&mut self, y: &Sample) -> Output {
        let (de1, de3) = plain_velocities(self.readings.velocity, &mut self.diff, y);
        let (e1, e3) = (y.x[0], y.x[2]);
        let k = self.params.terms(e1, de1);
        let (s1, s2, b1u1, b2u2) = self.gains.surfaces([e1, de1, e3, de3], &k);
        let s = self.gains.alpha() * s1 + s2;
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

    fn retune(&mut self, gains: &Gains) -> bool {
        let Some(g) = G::of(gains) else {
            return false;
        };
        self.gains = g;
        self.law = Self::law(&g, &self.readings);
        true
    }
}
