//! The three hierarchical sliding-mode controllers behind one small trait.
//!
//! All three share the total law of eq 24: the pendulum and cart equivalent
//! controls are combined through the second-level surface
//! `S = alpha * sigma1 + sigma2` (eq 20), a reaching law
//! `-kappa1 S - kappa2 sw(S)` is added, and the sum is divided by
//! `alpha b1 + b2`. `b_i u_ieq` is formed directly, so `1/b1` never appears
//! (paper-notes, "Singularities"). The force is saturated at `u_max`.

mod chsmc;
mod hntsmc;
mod hrntsmc;
mod plain;
mod tunable;

pub use chsmc::{Chsmc, ChsmcGains};
pub use hntsmc::{Hntsmc, HntsmcGains};
pub use hrntsmc::{Hrntsmc, HrntsmcGains};
pub use plain::{Plain, Surfaces};

use crate::check::Check;
// The validation of every setting lives below all of them, in `check`; the error keeps its path
// here too.
pub use crate::check::{GainError, ParamError};
use crate::model::{Params, Terms};
use serde::{Deserialize, Serialize};

/// `sig(e)^a = |e|^a sign(e)` (eq 9), with `sig(0) = 0`.
#[inline]
pub fn sig(e: f64, a: f64) -> f64 {
    sign(e) * e.abs().powf(a)
}

/// The signum of the paper, with `sign(0) = 0`.
#[inline]
pub fn sign(s: f64) -> f64 {
    if s > 0.0 {
        1.0
    } else if s < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The boundary-layer saturation of eq 55: `s / delta` inside `|s| <= delta`, `sign(s)` outside.
#[inline]
pub fn sat(s: f64, delta: f64) -> f64 {
    if s.abs() <= delta { s / delta } else { sign(s) }
}

/// The switching function of the reaching law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Switching {
    /// `sign(S)`, as in the reaching laws of eqs 24, 61 and 65.
    Sign,
    /// `sat(S)` of eq 55 with boundary layer `delta` [same unit as S], typically 0.01-0.5.
    Sat {
        /// Boundary-layer half-width delta.
        delta: f64,
    },
}

impl Switching {
    /// The switching term for surface value `s`.
    #[inline]
    pub fn eval(self, s: f64) -> f64 {
        match self {
            Self::Sign => sign(s),
            Self::Sat { delta } => sat(s, delta),
        }
    }
}

/// Where the controller takes the velocities `x2`, `x4` from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum VelocitySource {
    /// The measured x2 and x4 (the paper's simulation: full state feedback).
    #[default]
    Measured,
    /// The LESO estimates x2_hat and x4_hat (HRNTSMC only).
    Leso,
    /// Backward differences of the measured positions over the sample interval.
    Differenced,
}

/// The LESO's initial state (paper-notes, "The LESO").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LesoInit {
    /// All estimates start at zero: reproduces cases 1-2.
    #[default]
    Zero,
    /// Positions and velocities start at the first measurement, disturbance at zero:
    /// the only reading that keeps case 3 up.
    Measured,
}

/// The state at which the LESO evaluates `f_i` and `b_i` in eqs 34 and 39.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LesoTerms {
    /// At the measured state.
    #[default]
    Measured,
    /// At the LESO's own estimates `(x1_hat, x2_hat)` and `(x3_hat, x4_hat)`.
    Estimated,
}

/// The readings of unstated settings, each a named option (see `paper-notes.md`).
/// `Default` gives the reading that reproduces the published HRNTSMC numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Readings {
    /// LESO initial state; default `zero`.
    pub leso_init: LesoInit,
    /// State at which the LESO evaluates f and b; default `measured`.
    pub leso_terms: LesoTerms,
    /// Velocity source of the control law; default `measured`.
    pub velocity: VelocitySource,
    /// Reaching-law switching function; default `sign`.
    pub switching: Switching,
    /// Smallest allowed `|alpha b1 + b2|` [1/kg], typically 0.05-0.5. The
    /// denominator of eq 24 vanishes at |x1| = 76.9 deg; below this magnitude it
    /// is clamped (keeping its sign) and the activation is counted.
    pub guard_min_den: f64,
    /// Force limit [N], 30 in the paper.
    pub u_max: f64,
}

impl Default for Readings {
    fn default() -> Self {
        Self {
            leso_init: LesoInit::Zero,
            leso_terms: LesoTerms::Measured,
            velocity: VelocitySource::Measured,
            switching: Switching::Sign,
            guard_min_den: 0.1,
            u_max: 30.0,
        }
    }
}

impl Readings {
    /// Validates the readings.
    pub fn validate(&self) -> Result<(), GainError> {
        Check::positive("guard_min_den", self.guard_min_den)?;
        Check::positive("u_max", self.u_max)?;
        if let Switching::Sat { delta } = self.switching {
            Check::positive("switching.delta", delta)?;
        }
        Ok(())
    }
}

/// One measured sample, as the controller sees it: plant time and the four channels.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Plant time of the sample [ns].
    pub t_ns: u64,
    /// Sensed `[x1, x2, x3, x4]`.
    pub x: [f64; 4],
}

impl Sample {
    /// Plant time [s].
    pub fn t(&self) -> f64 {
        self.t_ns as f64 * 1e-9
    }
}

/// Internal signals of one update, for telemetry and plots.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Telemetry {
    /// First-level pendulum surface s1.
    pub s1: f64,
    /// First-level cart surface s2.
    pub s2: f64,
    /// Recursive pendulum surface sigma1 (equal to s1 for CHSMC and HNTSMC).
    pub sigma1: f64,
    /// Recursive cart surface sigma2 (equal to s2 for CHSMC and HNTSMC).
    pub sigma2: f64,
    /// Second-level surface S.
    pub s_total: f64,
    /// Estimated pendulum disturbance n1_hat (0 without an observer).
    pub n1_hat: f64,
    /// Estimated cart disturbance n2_hat (0 without an observer).
    pub n2_hat: f64,
    /// The state the law used, or the LESO's estimates where it has them.
    pub x_hat: [f64; 4],
    /// Equivalent part u_eq of eq 25 [N].
    pub ueq: f64,
    /// Switching part u_sw of eq 26 [N].
    pub usw: f64,
    /// Whether the eq-24 singularity guard acted on this update.
    pub guard_active: bool,
}

/// The result of one controller update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Output {
    /// The force to apply [N], saturated at `u_max`.
    pub u: f64,
    /// The force before saturation [N].
    pub u_unsat: f64,
    /// Internal signals.
    pub telemetry: Telemetry,
}

/// A controller: one update per measured sample. Never fails, never allocates.
pub trait Controller: Send {
    /// Computes the force for sample `y`, using the sample's own time stamp.
    fn update(&mut self, y: &Sample) -> Output;
    /// Returns to the initial state, as before the first sample.
    fn reset(&mut self);
    /// How often the eq-24 singularity guard has acted since the last reset.
    fn guard_activations(&self) -> u64;
    /// Takes new, validated gains between two updates, keeping every state: the integrals, the
    /// LESOs' estimates and latched inputs, the differencer, the guard count. The next update
    /// uses them throughout (the Euler step of the observer and the integrals into its sample
    /// included). `false`, and nothing changed, when they are another controller's gains.
    fn retune(&mut self, gains: &Gains) -> bool;
}

/// The shared tail of eq 24: reaching law, singularity guard, saturation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TotalLaw {
    pub alpha: f64,
    pub kappa1: f64,
    pub kappa2: f64,
    pub switching: Switching,
    pub guard_min_den: f64,
    pub u_max: f64,
}

/// What eq 24 produces.
pub(crate) struct LawOut {
    pub u: f64,
    pub u_unsat: f64,
    pub ueq: f64,
    pub usw: f64,
    pub guard: bool,
}

impl TotalLaw {
    /// Eq 24 with `b1u1 = b1 u1eq` and `b2u2 = b2 u2eq` formed by the caller.
    pub(crate) fn apply(&self, k: &Terms, b1u1: f64, b2u2: f64, s: f64) -> LawOut {
        let mut den = self.alpha * k.b1 + k.b2;
        let guard = den.is_nan() || den.abs() < self.guard_min_den;
        if guard {
            // Keep the side of the singularity the state is on; at exactly zero
            // (or NaN) take the side of the upright, where alpha*b1 dominates.
            let side = if den > 0.0 || (den == 0.0 && self.alpha > 0.0) {
                1.0
            } else {
                -1.0
            };
            den = side * self.guard_min_den;
        }
        let ueq = (self.alpha * b1u1 + b2u2) / den;
        let usw = (-self.kappa1 * s - self.kappa2 * self.switching.eval(s)) / den;
        let u_unsat = ueq + usw;
        // A non-finite input must not reach the actuator: NaN maps to no force.
        let u = if u_unsat.is_nan() {
            0.0
        } else {
            u_unsat.clamp(-self.u_max, self.u_max)
        };
        LawOut {
            u,
            u_unsat,
            ueq,
            usw,
            guard,
        }
    }
}

/// The controller's view of the state: measured positions, velocities from
/// the chosen source. Shared by all three controllers.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Differencer {
    prev: Option<Sample>,
}

impl Differencer {
    /// `(dx1/dt, dx3/dt)` by backward difference; zero on the first sample
    /// or when the stamp did not advance.
    pub(crate) fn rates(&mut self, y: &Sample) -> (f64, f64) {
        let out = match self.prev {
            Some(p) if y.t_ns > p.t_ns => {
                let dt = (y.t_ns - p.t_ns) as f64 * 1e-9;
                ((y.x[0] - p.x[0]) / dt, (y.x[2] - p.x[2]) / dt)
            }
            _ => (0.0, 0.0),
        };
        self.prev = Some(*y);
        out
    }
}

/// Velocities for the two controllers that have no observer.
pub(crate) fn plain_velocities(
    source: VelocitySource,
    diff: &mut Differencer,
    y: &Sample,
) -> (f64, f64) {
    match source {
        VelocitySource::Measured | VelocitySource::Leso => (y.x[1], y.x[3]),
        VelocitySource::Differenced => diff.rates(y),
    }
}

/// Which controller, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Conventional hierarchical SMC, eqs 62-65.
    Chsmc,
    /// Hierarchical nonsingular terminal SMC, eqs 58-61.
    Hntsmc,
    /// The proposed hierarchical recursive NTSMC, eqs 12-26, 41-42.
    #[default]
    Hrntsmc,
}

impl ControllerKind {
    /// All three, in the paper's table order.
    pub const ALL: [Self; 3] = [Self::Chsmc, Self::Hntsmc, Self::Hrntsmc];

    /// The lower-case name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Chsmc => "chsmc",
            Self::Hntsmc => "hntsmc",
            Self::Hrntsmc => "hrntsmc",
        }
    }

    /// Parses a lower-case name.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Gains of any of the three controllers, as written in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Gains {
    /// CHSMC gains.
    Chsmc(ChsmcGains),
    /// HNTSMC gains.
    Hntsmc(HntsmcGains),
    /// HRNTSMC gains.
    Hrntsmc(HrntsmcGains),
}

impl Gains {
    /// Which controller these gains are for.
    pub fn kind(&self) -> ControllerKind {
        match self {
            Self::Chsmc(_) => ControllerKind::Chsmc,
            Self::Hntsmc(_) => ControllerKind::Hntsmc,
            Self::Hrntsmc(_) => ControllerKind::Hrntsmc,
        }
    }

    /// Validates the gains (field names are relative, e.g. `r1`).
    pub fn validate(&self) -> Result<(), GainError> {
        match self {
            Self::Chsmc(g) => g.validate(),
            Self::Hntsmc(g) => g.validate(),
            Self::Hrntsmc(g) => g.validate(),
        }
    }

    /// Builds the controller. Gains and readings must have been validated.
    pub fn build(&self, params: Params, readings: Readings) -> Box<dyn Controller> {
        match *self {
            Self::Chsmc(g) => Box::new(Chsmc::new(g, params, readings)),
            Self::Hntsmc(g) => Box::new(Hntsmc::new(g, params, readings)),
            Self::Hrntsmc(g) => Box::new(Hrntsmc::new(g, params, readings)),
        }
    }
}

#[cfg(test)]
// Expected values here are exact by construction (0, +-1, clamps, powers of two).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn sig_sign_sat_by_hand() {
        assert_eq!(sig(0.0, 0.7), 0.0);
        // 8^(1/3) = 2
        assert!((sig(-8.0, 1.0 / 3.0) + 2.0).abs() < 1e-12);
        // 0.25^0.5 = 0.5
        assert!((sig(0.25, 0.5) - 0.5).abs() < 1e-15);
        assert_eq!(sign(0.0), 0.0);
        assert_eq!(sign(-3.0), -1.0);
        // inside the layer: 0.02 / 0.05 = 0.4
        assert!((sat(0.02, 0.05) - 0.4).abs() < 1e-15);
        assert_eq!(sat(-0.2, 0.05), -1.0);
        assert_eq!(sat(0.0, 0.05), 0.0);
    }

    #[test]
    fn guard_clamps_and_keeps_sign() {
        let law = TotalLaw {
            alpha: -2.0,
            kappa1: 0.0,
            kappa2: 0.0,
            switching: Switching::Sign,
            guard_min_den: 0.1,
            u_max: 30.0,
        };
        // alpha*b1 + b2 = -2*0.52 + 1.0 = -0.04: guarded to -0.1.
        let k = Terms {
            f1: 0.0,
            b1: 0.52,
            f2: 0.0,
            b2: 1.0,
        };
        let out = law.apply(&k, 0.0, 0.5, 0.0);
        assert!(out.guard);
        assert!((out.ueq - (0.5 / -0.1)).abs() < 1e-12);
        let out = law.apply(&k, 0.0, 1e9, 0.0);
        assert_eq!(out.u, -30.0);
    }
}
