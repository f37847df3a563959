//! The searched box: which gains the tuner moves, their bounds, and the map
//! between the optimiser's unbounded coordinates and a gain set.
//!
//! Each searched parameter is one [`Dim`] with bounds `[lo, hi]`, searched on
//! a log scale when both bounds are positive and they span more than a
//! factor of 4, linearly otherwise. The optimiser works in unbounded
//! coordinates `z`; [`reflect`] folds each into `[0, 1]` (a mirror at each
//! face of the box, so the map is continuous and every `z` is a gain set
//! inside the box), and `[0, 1]` maps onto `[lo, hi]`.
//!
//! The HRNTSMC box (16 dimensions; the paper's Table 1 gains lie inside it):
//!
//! | parameter | bounds | scale | meaning |
//! |---|---|---|---|
//! | k1, k2 | 0.05-20 | log | linear surface gains [1/s] |
//! | gamma1, gamma3 | 0.01-20 | log | terminal gains |
//! | r1, r3 | 1.05-2.5 | linear | terminal exponents (> 1) |
//! | gamma2, gamma4 | 0.05-20 | log | recursive gains |
//! | r2, r4 | 0.3-0.95 | linear | recursive exponents (0 < r < 1) |
//! | alpha | -8 to -0.5 | linear | second-level weight (negative, as printed) |
//! | kappa1 | 0.05-20 | log | proportional reaching gain [1/s] |
//! | kappa2 | 1e-4-1 | log | switching gain |
//! | leso_cart_omega | 0.25-4 | log | cart LESO polynomial `(s + w)^3`: a4 = 3w, a5 = 3w^2, a6 = w^3 (paper: 1) |
//! | r_max | 1-100 | log | eq 36: final R = 1/xi [1/s], shared by both LESOs (paper: 10) |
//! | t_ramp | 0.05-5 | log | eq 36: length of the cubic ramp of R [s] (paper: 1) |
//!
//! The pendulum LESO keeps `(s + 1)^3` (a1..a3 = 3, 3, 1): its bandwidth is
//! `r_max` itself, since the gains are `a_i R^i`, and a second pendulum
//! bandwidth would only duplicate `r_max`.

use crate::control::{ChsmcGains, ControllerKind, Gains, HntsmcGains, HrntsmcGains};
use serde::{Deserialize, Serialize};

/// One searched parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dim {
    /// Its name, as in the scenario file (`k1`, `kappa2`, ...) or a derived one
    /// (`leso_cart_omega`, `r_max`, `t_ramp`).
    pub name: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Searched on a log scale.
    pub log: bool,
}

impl Dim {
    fn new(name: &str, lo: f64, hi: f64) -> Self {
        Self {
            name: name.to_owned(),
            lo,
            hi,
            log: Self::is_log(lo, hi),
        }
    }

    fn is_log(lo: f64, hi: f64) -> bool {
        lo > 0.0 && hi / lo > 4.0
    }

    /// The value at `u` in `[0, 1]`.
    pub fn at(&self, u: f64) -> f64 {
        if self.log {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }

    /// Where `v` lies in `[0, 1]` (clamped to the box).
    pub fn position(&self, v: f64) -> f64 {
        let u = if self.log {
            (v.max(self.lo).ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        u.clamp(0.0, 1.0)
    }
}

/// Why a box could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpaceError {
    /// A bound names a parameter the controller's box does not have.
    #[error("bounds.{name}: not a searched parameter of the {kind} box (it has: {known})")]
    Unknown {
        /// The name given.
        name: String,
        /// The controller.
        kind: ControllerKind,
        /// The names it has.
        known: String,
    },
    /// A bound pair breaks a rule.
    #[error("bounds.{name} = [{lo}, {hi}]: {rule}")]
    Invalid {
        /// The parameter.
        name: String,
        /// Lower bound given.
        lo: f64,
        /// Upper bound given.
        hi: f64,
        /// The rule broken.
        rule: &'static str,
    },
}

/// The box of one controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Space {
    /// The controller whose gains are searched.
    pub kind: ControllerKind,
    /// The searched parameters, in the order of the optimiser's coordinates.
    pub dims: Vec<Dim>,
}

impl Space {
    /// The documented box of `kind` (see the module docs).
    pub fn default_for(kind: ControllerKind) -> Self {
        let d = Dim::new;
        let dims = match kind {
            ControllerKind::Chsmc => vec![
                d("gamma1", 0.05, 20.0),
                d("gamma3", 0.05, 20.0),
                d("alpha", -8.0, -0.5),
                d("kappa2", 1e-3, 10.0),
            ],
            ControllerKind::Hntsmc => vec![
                d("gamma1", 0.01, 20.0),
                d("r1", 1.05, 1.95),
                d("gamma3", 0.01, 20.0),
                d("r3", 1.05, 1.95),
                d("alpha", -8.0, -0.5),
                d("kappa1", 0.05, 20.0),
                d("kappa2", 1e-3, 10.0),
            ],
            ControllerKind::Hrntsmc => vec![
                d("k1", 0.05, 20.0),
                d("gamma1", 0.01, 20.0),
                d("r1", 1.05, 2.5),
                d("gamma2", 0.05, 20.0),
                d("r2", 0.3, 0.95),
                d("k2", 0.05, 20.0),
                d("gamma3", 0.01, 20.0),
                d("r3", 1.05, 2.5),
                d("gamma4", 0.05, 20.0),
                d("r4", 0.3, 0.95),
                d("alpha", -8.0, -0.5),
                d("kappa1", 0.05, 20.0),
                d("kappa2", 1e-4, 1.0),
                d("leso_cart_omega", 0.25, 4.0),
                d("r_max", 1.0, 100.0),
                d("t_ramp", 0.05, 5.0),
            ],
        };
        Self { kind, dims }
    }

    /// The default box with some bounds replaced. Each new pair must keep
    /// the parameter's own rule (r1 > 1, 0 < r2 < 1, gains >= 0, alpha != 0).
    pub fn with_bounds<'a>(
        kind: ControllerKind,
        bounds: impl IntoIterator<Item = (&'a str, [f64; 2])>,
    ) -> Result<Self, SpaceError> {
        let mut s = Self::default_for(kind);
        for (name, [lo, hi]) in bounds {
            let known = s
                .dims
                .iter()
                .map(|d| d.name.as_str())
                .collect::<Vec<_>>()
                .join(", ");
            let Some(dim) = s.dims.iter_mut().find(|d| d.name == name) else {
                return Err(SpaceError::Unknown {
                    name: name.to_owned(),
                    kind,
                    known,
                });
            };
            let bad = |rule| SpaceError::Invalid {
                name: name.to_owned(),
                lo,
                hi,
                rule,
            };
            if !(lo.is_finite() && hi.is_finite()) {
                return Err(bad("bounds must be finite numbers"));
            }
            if lo >= hi {
                return Err(bad("must have lo < hi"));
            }
            let rule_ok = match name {
                "r1" | "r3" => lo > 1.0,
                "r2" | "r4" => lo > 0.0 && hi < 1.0,
                "alpha" => hi < 0.0 || lo > 0.0,
                _ => lo > 0.0,
            };
            if !rule_ok {
                return Err(bad(match name {
                    "r1" | "r3" => "must lie above 1",
                    "r2" | "r4" => "must lie within (0, 1)",
                    "alpha" => "must not contain 0",
                    _ => "must lie above 0",
                }));
            }
            *dim = Dim::new(name, lo, hi);
        }
        Ok(s)
    }

    /// Number of searched parameters.
    pub fn len(&self) -> usize {
        self.dims.len()
    }

    /// Whether nothing is searched.
    pub fn is_empty(&self) -> bool {
        self.dims.is_empty()
    }

    /// The parameter values at the optimiser's coordinates `z` (folded into the box).
    pub fn values(&self, z: &[f64]) -> Vec<f64> {
        self.dims
            .iter()
            .zip(z)
            .map(|(d, &z)| d.at(reflect(z)))
            .collect()
    }

    /// The coordinates in `[0, 1]` of the parameters of `gains` (clamped to the box).
    /// `gains` must be of this box's controller.
    pub fn coordinates(&self, gains: &Gains) -> Vec<f64> {
        self.dims
            .iter()
            .map(|d| d.position(read(gains, &d.name)))
            .collect()
    }

    /// `base` with the searched parameters set to `values` (from [`Self::values`]).
    /// Parameters outside the box keep their value in `base`.
    pub fn apply(&self, base: &Gains, values: &[f64]) -> Gains {
        let mut g = *base;
        for (d, &v) in self.dims.iter().zip(values) {
            write(&mut g, &d.name, v);
        }
        g
    }
}

/// Folds an unbounded coordinate into `[0, 1]`: a triangle wave of period 2
/// (identity on `[0, 1]`, mirrored beyond each face).
pub fn reflect(z: f64) -> f64 {
    if !z.is_finite() {
        return 0.5;
    }
    let m = z.rem_euclid(2.0);
    if m <= 1.0 { m } else { 2.0 - m }
}

/// The cart LESO's `w` of `(s + w)^3` from a4 (the paper's a4 = 3 gives w = 1).
fn cart_omega(g: &HrntsmcGains) -> f64 {
    g.a4 / 3.0
}

fn read(gains: &Gains, name: &str) -> f64 {
    match gains {
        Gains::Chsmc(g) => read_chsmc(g, name),
        Gains::Hntsmc(g) => read_hntsmc(g, name),
        Gains::Hrntsmc(g) => read_hrntsmc(g, name),
    }
}

fn write(gains: &mut Gains, name: &str, v: f64) {
    match gains {
        Gains::Chsmc(g) => *slot_chsmc(g, name) = v,
        Gains::Hntsmc(g) => *slot_hntsmc(g, name) = v,
        Gains::Hrntsmc(g) => match name {
            "leso_cart_omega" => {
                g.a4 = 3.0 * v;
                g.a5 = 3.0 * v * v;
                g.a6 = v * v * v;
            }
            "r_max" => g.schedule.r_max = v,
            "t_ramp" => g.schedule.t_ramp = v,
            _ => *slot_hrntsmc(g, name) = v,
        },
    }
}

fn read_chsmc(g: &ChsmcGains, name: &str) -> f64 {
    let mut g = *g;
    *slot_chsmc(&mut g, name)
}

fn read_hntsmc(g: &HntsmcGains, name: &str) -> f64 {
    let mut g = *g;
    *slot_hntsmc(&mut g, name)
}

fn read_hrntsmc(g: &HrntsmcGains, name: &str) -> f64 {
    match name {
        "leso_cart_omega" => cart_omega(g),
        "r_max" => g.schedule.r_max,
        "t_ramp" => g.schedule.t_ramp,
        _ => {
            let mut g = *g;
            *slot_hrntsmc(&mut g, name)
        }
    }
}

// The slot functions panic on a name outside the box: `Space` only holds names
// from `default_for`, and `with_bounds` refuses any other.
fn slot_chsmc<'a>(g: &'a mut ChsmcGains, name: &str) -> &'a mut f64 {
    match name {
        "gamma1" => &mut g.gamma1,
        "gamma3" => &mut g.gamma3,
        "alpha" => &mut g.alpha,
        "kappa2" => &mut g.kappa2,
        _ => unreachable!("{name} is not in the chsmc box"),
    }
}

fn slot_hntsmc<'a>(g: &'a mut HntsmcGains, name: &str) -> &'a mut f64 {
    match name {
        "gamma1" => &mut g.gamma1,
        "r1" => &mut g.r1,
        "gamma3" => &mut g.gamma3,
        "r3" => &mut g.r3,
        "alpha" => &mut g.alpha,
        "kappa1" => &mut g.kappa1,
        "kappa2" => &mut g.kappa2,
        _ => unreachable!("{name} is not in the hntsmc box"),
    }
}

fn slot_hrntsmc<'a>(g: &'a mut HrntsmcGains, name: &str) -> &'a mut f64 {
    match name {
        "k1" => &mut g.k1,
        "gamma1" => &mut g.gamma1,
        "r1" => &mut g.r1,
        "gamma2" => &mut g.gamma2,
        "r2" => &mut g.r2,
        "k2" => &mut g.k2,
        "gamma3" => &mut g.gamma3,
        "r3" => &mut g.r3,
        "gamma4" => &mut g.gamma4,
        "r4" => &mut g.r4,
        "alpha" => &mut g.alpha,
        "kappa1" => &mut g.kappa1,
        "kappa2" => &mut g.kappa2,
        _ => unreachable!("{name} is not in the hrntsmc box"),
    }
}

#[cfg(test)]
// Expected values here are exact by construction (0, +-1, clamps, powers of two).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn reflect_is_a_mirror_at_each_face() {
        assert_eq!(reflect(0.25), 0.25);
        assert_eq!(reflect(1.25), 0.75);
        assert_eq!(reflect(-0.25), 0.25);
        assert_eq!(reflect(2.5), 0.5);
        assert_eq!(reflect(f64::NAN), 0.5);
    }

    #[test]
    fn paper_gains_lie_inside_and_round_trip() {
        for kind in ControllerKind::ALL {
            let base = crate::scenario::Scenario::paper(2, kind)
                .unwrap()
                .controller;
            let space = Space::default_for(kind);
            let u = space.coordinates(&base);
            assert!(u.iter().all(|&u| u > 0.0 && u < 1.0), "{kind}: {u:?}");
            let back = space.apply(&base, &space.values(&u));
            let (Gains::Hrntsmc(a), Gains::Hrntsmc(b)) = (base, back) else {
                continue;
            };
            for (x, y) in [
                (a.k1, b.k1),
                (a.a5, b.a5),
                (a.schedule.r_max, b.schedule.r_max),
            ] {
                assert!((x - y).abs() < 1e-12 * x.abs().max(1.0), "{x} {y}");
            }
        }
    }

    #[test]
    fn log_scale_and_bounds_rules() {
        let s = Space::default_for(ControllerKind::Hrntsmc);
        let k1 = &s.dims[0];
        assert!(k1.log);
        // 0.05 * (20/0.05)^0.5 = 0.05 * 20 = 1
        assert!((k1.at(0.5) - 1.0).abs() < 1e-12);
        let e = Space::with_bounds(ControllerKind::Hrntsmc, [("r2", [0.5, 1.2])]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bounds.r2 = [0.5, 1.2]: must lie within (0, 1)"
        );
        let e = Space::with_bounds(ControllerKind::Chsmc, [("k1", [1.0, 2.0])]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("bounds.k1: not a searched parameter")
        );
        let s = Space::with_bounds(ControllerKind::Hrntsmc, [("alpha", [-3.0, -1.0])]).unwrap();
        assert_eq!(s.dims[10].at(1.0), -1.0);
    }
}
