//! The closed loop linearised about the upright equilibrium `x = 0`.
//!
//! Three linear systems are built, each as the Jacobian (central
//! differences) of a continuous-time vector field at the origin:
//!
//! 1. **The plant alone**, `u = 0`: eqs 1-8 with the state-dependent part of
//!    the scenario's disturbance (`k sin x1`, `k sin x3` of eqs 56-57; the
//!    time-varying part `A sin(w t)` is an input, not a state term).
//! 2. **The equivalent control applied, the surface held constant**: `u =
//!    u_eq` (eq 25) with the disturbance known exactly (`n_hat = n`, as eqs
//!    22-23 write it) and no reaching law. Then `d/dt S = 0`: the direction of
//!    `S` is a pole at 0, and the other modes are the motion on the surface.
//! 3. **The Lipschitz part of the whole law**: eq 24 with the proportional
//!    reaching term `-kappa1 S`, and, for the HRNTSMC, its two LESOs
//!    (eqs 32-40 at `R = r_max`, fed the same force), so `n_hat` is the
//!    observer's rather than the truth.
//!
//! The terms that are not Lipschitz at the origin have no linearisation and
//! are left out: `kappa2 sign(S)` in all three controllers; the HRNTSMC's
//! `gamma2 sig(s1)^r2` and `gamma4 sig(s2)^r4` (r < 1), in the recursive
//! surfaces and in the equivalent controls; the HNTSMC's
//! `sig(de)^(2-r) / (gamma r)` (2 - r < 1) in its equivalent controls. The
//! terms `gamma sig(e)^r` with `r > 1` are differentiable with slope 0 at the
//! origin, so they drop out too. What is left, about `e = 0`, is
//!
//! ```text
//! s1 = c11 e1 + c12 de1      s2 = c21 e3 + c22 de3       S = alpha s1 + s2
//! b1 u1eq = -(f1 + n1_hat + p1 de1)   b2 u2eq = -(f2 + n2_hat + p2 de3)
//! u = (alpha b1 u1eq + b2 u2eq - kappa1 S) / (alpha b1 + b2)
//! ```
//! with `(c11, c12, p1) = (k1, 1, k1)` for the HRNTSMC, `(1, gamma1, 1/gamma1)`
//! for the CHSMC and `(1, 0, 0)` for the HNTSMC (and the cart's likewise).
//! `f_i` and `b_i` stay the model's own (eqs 5-8, via [`Params::terms`]), so
//! the Jacobian is exact up to the differencing.
//!
//! A mode of system 3 that is not damped (its real part not below
//! `-UNDAMPED_RE`) is one that only the left-out terms can make converge:
//! those are the modes the fractional powers and the switching term must damp.

use crate::control::{ControllerKind, Gains};
use crate::estimation::{Estimate, Leso, Observer, ObserverInput};
use crate::model::{Disturbance, Params, Plant, State};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

/// Central-difference step for the Jacobians.
const STEP: f64 = 1e-6;

/// A mode with real part above `-UNDAMPED_RE` [1/s] counts as undamped.
pub const UNDAMPED_RE: f64 = 1e-3;

/// One eigenvalue with its damping ratio and frequencies.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mode {
    /// Real part [1/s].
    pub re: f64,
    /// Imaginary part [rad/s].
    pub im: f64,
    /// Natural frequency |lambda| [rad/s].
    pub omega_n: f64,
    /// Damped frequency |Im lambda| [rad/s].
    pub omega_d: f64,
    /// Damping ratio `-Re / |lambda|` (1 for a stable real pole, -1 for an
    /// unstable one, 0 on the imaginary axis; 1 for a pole at 0 by convention: not oscillating).
    pub zeta: f64,
    /// Share of the mode's eigenvector in each state, normalised to sum 1
    /// (x1, x2, x3, x4, then any observer states).
    pub shares: Vec<f64>,
    /// A word for it: "unstable", "undamped", "integrator", "lightly damped" (zeta < 0.1) or "damped".
    pub class: &'static str,
}

/// A linear system `x' = A x` with its modes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinearSystem {
    /// What it is.
    pub name: &'static str,
    /// State names, in order.
    pub states: Vec<&'static str>,
    /// The matrix A, row by row.
    pub a: Vec<Vec<f64>>,
    /// Its eigenvalues, sorted by real part, then imaginary part.
    pub modes: Vec<Mode>,
}

/// Zeros of one single-input single-output channel of a system.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Channel {
    /// Which system.
    pub system: &'static str,
    /// The input, e.g. "u" or "n2".
    pub input: &'static str,
    /// The output, e.g. "x3".
    pub output: &'static str,
    /// The transmission zeros (re, im).
    pub zeros: Vec<[f64; 2]>,
}

/// The whole analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    /// The controller.
    pub controller: ControllerKind,
    /// The plant alone.
    pub plant: LinearSystem,
    /// The equivalent control applied, S held constant.
    pub equivalent: LinearSystem,
    /// The Lipschitz part of the whole law (reaching law kappa1, LESOs).
    pub lipschitz: LinearSystem,
    /// Zeros of the plant u -> x3 and of the closed loop n2 -> x3.
    pub channels: Vec<Channel>,
    /// The terms left out of the linearisation, as formulas.
    pub non_lipschitz_terms: Vec<&'static str>,
    /// Indexes into `lipschitz.modes` of the modes only those terms can damp.
    pub modes_to_damp: Vec<usize>,
}

/// The linear part of one controller's surfaces: `(c11, c12, p1, c21, c22, p2, alpha, kappa1)`.
struct LinearLaw {
    c1: [f64; 2],
    p1: f64,
    c2: [f64; 2],
    p2: f64,
    alpha: f64,
    kappa1: f64,
}

impl LinearLaw {
    fn of(g: &Gains) -> Self {
        match g {
            Gains::Chsmc(g) => Self {
                c1: [1.0, g.gamma1],
                p1: 1.0 / g.gamma1,
                c2: [1.0, g.gamma3],
                p2: 1.0 / g.gamma3,
                alpha: g.alpha,
                kappa1: 0.0,
            },
            Gains::Hntsmc(g) => Self {
                c1: [1.0, 0.0],
                p1: 0.0,
                c2: [1.0, 0.0],
                p2: 0.0,
                alpha: g.alpha,
                kappa1: g.kappa1,
            },
            Gains::Hrntsmc(g) => Self {
                c1: [g.k1, 1.0],
                p1: g.k1,
                c2: [g.k2, 1.0],
                p2: g.k2,
                alpha: g.alpha,
                kappa1: g.kappa1,
            },
        }
    }

    /// `u` at plant state `x` with estimates `n_hat`; `kappa1` on or off.
    fn force(&self, p: &Params, x: &State, n_hat: (f64, f64), reaching: bool) -> f64 {
        let k = p.terms(x[0], x[1]);
        let s1 = self.c1[0] * x[0] + self.c1[1] * x[1];
        let s2 = self.c2[0] * x[2] + self.c2[1] * x[3];
        let s = self.alpha * s1 + s2;
        let b1u1 = -(k.f1 + n_hat.0 + self.p1 * x[1]);
        let b2u2 = -(k.f2 + n_hat.1 + self.p2 * x[3]);
        let kappa1 = if reaching { self.kappa1 } else { 0.0 };
        (self.alpha * b1u1 + b2u2 - kappa1 * s) / (self.alpha * k.b1 + k.b2)
    }
}

/// The non-Lipschitz terms of a controller, as formulas.
fn non_lipschitz(kind: ControllerKind) -> Vec<&'static str> {
    match kind {
        ControllerKind::Chsmc => vec!["kappa2 sign(S) (eq 65)"],
        ControllerKind::Hntsmc => vec![
            "sig(de1)^(2-r1) / (gamma1 r1) and sig(de3)^(2-r3) / (gamma3 r3) in the equivalent controls (2 - r < 1)",
            "kappa2 sign(S) (eq 61)",
        ],
        ControllerKind::Hrntsmc => vec![
            "gamma2 sig(s1)^r2 and gamma4 sig(s2)^r4 (r2, r4 < 1): the integrals of eqs 13 and 17, and in eqs 41-42",
            "kappa2 sign(S) (eq 24)",
        ],
    }
}

/// The Jacobian of `f` at the origin of `R^n`, by central differences.
fn jacobian(n: usize, f: impl Fn(&DVector<f64>) -> DVector<f64>) -> DMatrix<f64> {
    let mut a = DMatrix::zeros(n, n);
    for j in 0..n {
        let mut xp = DVector::zeros(n);
        let mut xm = DVector::zeros(n);
        xp[j] = STEP;
        xm[j] = -STEP;
        let col = (f(&xp) - f(&xm)) / (2.0 * STEP);
        a.set_column(j, &col);
    }
    a
}

/// The modes of `a`, sorted.
fn modes(a: &DMatrix<f64>) -> Vec<Mode> {
    let mut ev: Vec<Complex<f64>> = a.complex_eigenvalues().iter().copied().collect();
    // Eigenvalues of a real matrix come in conjugate pairs; clean the rounding of real ones.
    for l in &mut ev {
        if l.im.abs() < 1e-9 * l.norm().max(1.0) {
            l.im = 0.0;
        }
    }
    ev.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    ev.into_iter()
        .map(|l| {
            let omega_n = l.norm();
            let zeta = if omega_n > 1e-12 {
                -l.re / omega_n
            } else {
                1.0
            };
            let class = if l.re > UNDAMPED_RE {
                "unstable"
            } else if omega_n <= UNDAMPED_RE {
                "integrator"
            } else if l.re > -UNDAMPED_RE {
                "undamped"
            } else if zeta < 0.1 {
                "lightly damped"
            } else {
                "damped"
            };
            Mode {
                re: l.re,
                im: l.im,
                omega_n,
                omega_d: l.im.abs(),
                zeta,
                shares: shares(a, l),
                class,
            }
        })
        .collect()
}

/// The normalised magnitudes of the eigenvector of `a` for `lambda`: the
/// right singular vector of `A - lambda I` with the smallest singular value.
fn shares(a: &DMatrix<f64>, lambda: Complex<f64>) -> Vec<f64> {
    let n = a.nrows();
    let m = DMatrix::from_fn(n, n, |i, j| {
        Complex::new(a[(i, j)], 0.0)
            - if i == j {
                lambda
            } else {
                Complex::new(0.0, 0.0)
            }
    });
    let svd = m.svd(false, true);
    let Some(vt) = svd.v_t else {
        return vec![f64::NAN; n];
    };
    let (k, _) =
        svd.singular_values
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |best, (i, &s)| {
                    if s < best.1 { (i, s) } else { best }
                },
            );
    let v: Vec<f64> = (0..n).map(|j| vt[(k, j)].norm()).collect();
    let total: f64 = v.iter().sum();
    v.into_iter().map(|x| x / total.max(1e-300)).collect()
}

fn system(name: &'static str, states: Vec<&'static str>, a: &DMatrix<f64>) -> LinearSystem {
    LinearSystem {
        name,
        states,
        a: (0..a.nrows())
            .map(|i| (0..a.ncols()).map(|j| a[(i, j)]).collect())
            .collect(),
        modes: modes(a),
    }
}

/// The transmission zeros of `(A, b, c)`: the roots of
/// `N(s) = det [[sI - A, -b], [c, 0]]`, a polynomial of degree below n. Its
/// coefficients come from its values on a circle (a discrete Fourier
/// transform), its roots from the companion matrix.
fn zeros(a: &DMatrix<f64>, b: &DVector<f64>, c: &DVector<f64>) -> Vec<[f64; 2]> {
    let n = a.nrows();
    // A radius of the order of the poles keeps the transform well conditioned.
    let radius = a
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(1.0, f64::max);
    let values: Vec<Complex<f64>> = (0..n)
        .map(|k| {
            let s = Complex::from_polar(radius, std::f64::consts::TAU * k as f64 / n as f64);
            let m = DMatrix::from_fn(n + 1, n + 1, |i, j| match (i < n, j < n) {
                (true, true) => {
                    let d = if i == j { s } else { Complex::new(0.0, 0.0) };
                    d - Complex::new(a[(i, j)], 0.0)
                }
                (true, false) => Complex::new(-b[i], 0.0),
                (false, true) => Complex::new(c[j], 0.0),
                (false, false) => Complex::new(0.0, 0.0),
            });
            m.determinant()
        })
        .collect();
    // N(s_k) = sum_m q_m radius^m w^(k m): invert the DFT.
    let coef: Vec<f64> = (0..n)
        .map(|m| {
            let sum: Complex<f64> = values
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    v * Complex::from_polar(1.0, -std::f64::consts::TAU * (k * m) as f64 / n as f64)
                })
                .sum();
            (sum / (n as f64)).re / radius.powf(m as f64)
        })
        .collect();
    // Trim coefficients that are rounding noise relative to the largest.
    let scale = coef
        .iter()
        .enumerate()
        .map(|(m, q)| q.abs() * radius.powf(m as f64))
        .fold(0.0, f64::max);
    let Some(deg) = (0..n)
        .rev()
        .find(|&m| coef[m].abs() * radius.powf(m as f64) > 1e-9 * scale)
    else {
        return Vec::new();
    };
    if deg == 0 {
        return Vec::new();
    }
    let lead = coef[deg];
    let companion = DMatrix::from_fn(deg, deg, |i, j| {
        if i == 0 {
            -coef[deg - 1 - j] / lead
        } else if i == j + 1 {
            1.0
        } else {
            0.0
        }
    });
    let mut z: Vec<[f64; 2]> = companion
        .complex_eigenvalues()
        .iter()
        .map(|l| {
            let im = if l.im.abs() < 1e-9 * l.norm().max(1.0) {
                0.0
            } else {
                l.im
            };
            [l.re, im]
        })
        .collect();
    z.sort_by(|x, y| x[0].total_cmp(&y[0]).then(x[1].total_cmp(&y[1])));
    z
}

/// Linearises the loop of `gains` on the plant `params` with disturbance
/// `disturbance` about the upright (see the module docs).
pub fn analyse(params: Params, disturbance: Disturbance, gains: &Gains) -> Analysis {
    let plant = Plant {
        params,
        disturbance,
    };
    let law = LinearLaw::of(gains);
    let x_of = |v: &DVector<f64>| State::new(v[0], v[1], v[2], v[3]);
    let to_dv = |s: State| DVector::from_column_slice(s.as_slice());

    let a_plant = jacobian(4, |v| to_dv(plant.derivative(0.0, &x_of(v), 0.0)));
    let a_eq = jacobian(4, |v| {
        let x = x_of(v);
        let n = disturbance.eval(0.0, &x);
        to_dv(plant.derivative(0.0, &x, law.force(&params, &x, n, false)))
    });

    let x_names = vec!["x1", "x2", "x3", "x4"];
    let (a_lip, lip_names) = match gains {
        Gains::Hrntsmc(g) => (
            with_leso(&plant, &law, g),
            vec![
                "x1", "x2", "x3", "x4", "x1_hat", "x2_hat", "n1_hat", "x3_hat", "x4_hat", "n2_hat",
            ],
        ),
        _ => (
            jacobian(4, |v| {
                let x = x_of(v);
                let n = disturbance.eval(0.0, &x);
                to_dv(plant.derivative(0.0, &x, law.force(&params, &x, n, true)))
            }),
            x_names.clone(),
        ),
    };

    // Channels: the plant's u -> x3, and the closed loop's cart disturbance n2 -> x3.
    let unit = |n: usize, i: usize| {
        let mut v = DVector::zeros(n);
        v[i] = 1.0;
        v
    };
    let b_u = jacobian_input(|u| to_dv(plant.derivative(0.0, &State::zeros(), u)));
    let nl = a_lip.nrows();
    let channels = vec![
        Channel {
            system: "plant",
            input: "u",
            output: "x3",
            zeros: zeros(&a_plant, &b_u, &unit(4, 2)),
        },
        Channel {
            system: "lipschitz",
            input: "n2",
            output: "x3",
            zeros: zeros(&a_lip, &unit(nl, 3), &unit(nl, 2)),
        },
    ];

    let lipschitz = system("lipschitz part of the law", lip_names, &a_lip);
    let modes_to_damp = lipschitz
        .modes
        .iter()
        .enumerate()
        .filter(|(_, m)| m.re > -UNDAMPED_RE)
        .map(|(i, _)| i)
        .collect();
    Analysis {
        controller: gains.kind(),
        plant: system("plant alone", x_names.clone(), &a_plant),
        equivalent: system("equivalent control, S held constant", x_names, &a_eq),
        lipschitz,
        channels,
        non_lipschitz_terms: non_lipschitz(gains.kind()),
        modes_to_damp,
    }
}

/// The oscillation a run actually shows over its second half, to set beside the modes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Observed {
    /// The run stayed up.
    pub stable: bool,
    /// Upward zero crossings of e3 in the second half.
    pub e3_crossings: usize,
    /// Their mean angular frequency `2 pi / period` [rad/s] (NaN with fewer than two).
    pub e3_frequency_rad_s: f64,
    /// Largest |e3| in the second half [m].
    pub e3_amplitude_m: f64,
    /// Largest |e1| in the second half [rad].
    pub e1_amplitude_rad: f64,
}

/// Simulates `s` in process and measures the oscillation of its second half.
pub fn observe(s: &crate::scenario::Scenario) -> Observed {
    let half = s.duration_s / 2.0;
    let (mut prev, mut ups, mut e3_amp, mut e1_amp) = (0.0_f64, Vec::new(), 0.0_f64, 0.0_f64);
    let summary = crate::sim::simulate(s, |st| {
        let t = st.plant.t_ns as f64 * 1e-9;
        let e3 = st.plant.x[2];
        if t >= half {
            if prev < 0.0 && e3 >= 0.0 {
                ups.push(t);
            }
            e3_amp = e3_amp.max(e3.abs());
            e1_amp = e1_amp.max(st.plant.x[0].abs());
        }
        prev = e3;
    });
    let n = ups.len();
    let frequency = if n > 1 {
        std::f64::consts::TAU * (n - 1) as f64 / (ups[n - 1] - ups[0])
    } else {
        f64::NAN
    };
    Observed {
        stable: summary.stats.stable,
        e3_crossings: n,
        e3_frequency_rad_s: frequency,
        e3_amplitude_m: e3_amp,
        e1_amplitude_rad: e1_amp,
    }
}

/// The Jacobian of the HRNTSMC loop with its two LESOs at `R = r_max`: the
/// plant states, then each LESO's `[y_hat, rate_hat, n_hat]`.
fn with_leso(plant: &Plant, law: &LinearLaw, g: &crate::control::HrntsmcGains) -> DMatrix<f64> {
    let params = plant.params;
    let t = g.schedule.t_ramp.max(0.0) + 1.0;
    jacobian(10, |v| {
        let x = State::new(v[0], v[1], v[2], v[3]);
        let mut l1 = Leso::new(g.leso1(), g.schedule);
        let mut l2 = Leso::new(g.leso2(), g.schedule);
        l1.set(Estimate {
            y: v[4],
            rate: v[5],
            n: v[6],
        });
        l2.set(Estimate {
            y: v[7],
            rate: v[8],
            n: v[9],
        });
        let u = law.force(&params, &x, (v[6], v[9]), true);
        let k = params.terms(x[0], x[1]);
        let d1 = l1.derivative(&ObserverInput {
            t,
            y: x[0],
            f: k.f1,
            b: k.b1,
            u,
        });
        let d2 = l2.derivative(&ObserverInput {
            t,
            y: x[2],
            f: k.f2,
            b: k.b2,
            u,
        });
        let dx = plant.derivative(0.0, &x, u);
        DVector::from_vec(vec![
            dx[0], dx[1], dx[2], dx[3], d1.y, d1.rate, d1.n, d2.y, d2.rate, d2.n,
        ])
    })
}

/// `d f / d u` at `u = 0`, by central differences.
fn jacobian_input(f: impl Fn(f64) -> DVector<f64>) -> DVector<f64> {
    (f(STEP) - f(-STEP)) / (2.0 * STEP)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{ControllerKind, Sample};
    use crate::scenario::Scenario;
    use approx::assert_relative_eq;

    #[test]
    fn plant_alone_unstable_pole_by_hand() {
        // Paper parameters, no disturbance. Near the upright, with u = 0:
        //   x2' = f1 = m_t g x1 / (L d0),  d0 = 4/3 m_t - m_p
        //   d0 = 4/3 * 0.8 - 0.188 = 1.0666667 - 0.188 = 0.8786667
        //   L d0 = 0.34 * 0.8786667 = 0.2987467
        //   m_t g = 0.8 * 9.8 = 7.84
        //   lambda^2 = 7.84 / 0.2987467 = 26.243 -> lambda = +-5.12280 rad/s
        // The cart (x3, x4) is a double integrator: two poles at 0.
        let s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
        let an = analyse(s.plant, s.plant_disturbance(), &s.controller);
        let m = &an.plant.modes;
        assert_eq!(m.len(), 4);
        assert_relative_eq!(m[3].re, 5.122_80, max_relative = 1e-5);
        assert_eq!(m[3].class, "unstable");
        assert_relative_eq!(m[0].re, -5.122_80, max_relative = 1e-5);
        assert!(m[1].omega_n < 1e-6 && m[2].omega_n < 1e-6, "{m:?}");
        // With eqs 56-57 (case 2), k sin x1 adds 0.5 to lambda^2: sqrt(26.743) = 5.17137,
        // and k sin x3 makes the cart a saddle: +-sqrt(0.5) = +-0.70711.
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let an = analyse(s.plant, s.plant_disturbance(), &s.controller);
        let re: Vec<f64> = an.plant.modes.iter().map(|m| m.re).collect();
        assert_relative_eq!(re[3], 5.171_37, max_relative = 1e-5);
        assert_relative_eq!(re[2], 0.5_f64.sqrt(), max_relative = 1e-5);
    }

    #[test]
    fn the_linear_law_is_the_controllers_own_near_the_upright() {
        // With the non-Lipschitz terms switched off by their gains, the real
        // controllers' force near x = 0 matches the linear law's (LESO and integrals at 0).
        let x = [1e-4, -2e-4, 3e-4, 1e-4];
        let p = Params::default();
        let mut gains = Vec::new();
        let mut hr = crate::control::HrntsmcGains::TABLE1;
        hr.gamma1 = 0.0;
        hr.gamma2 = 0.0;
        hr.gamma4 = 0.0;
        hr.gamma3 = 0.0;
        hr.kappa2 = 0.0;
        gains.push(Gains::Hrntsmc(hr));
        let mut ch = crate::control::ChsmcGains::TABLE1;
        ch.kappa2 = 0.0;
        gains.push(Gains::Chsmc(ch));
        for g in gains {
            let mut c = g.build(p, crate::control::Readings::default());
            let u = c.update(&Sample { t_ns: 0, x }).u;
            let lin = LinearLaw::of(&g).force(&p, &State::from(x), (0.0, 0.0), true);
            assert_relative_eq!(u, lin, max_relative = 1e-12);
        }
    }

    #[test]
    fn equivalent_control_holds_s_and_leaves_an_undamped_pair() {
        let s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
        let an = analyse(s.plant, s.plant_disturbance(), &s.controller);
        let eq = &an.equivalent.modes;
        // One pole at 0: S itself.
        assert!(eq.iter().any(|m| m.class == "integrator"), "{eq:?}");
        // An undamped pair. By hand (paper parameters, d0 = 0.8786667, L d0 = 0.2987467):
        //   a  = m_t g / (L d0) = 26.24296     b1 = 1 / (L d0)   = 3.347317
        //   c  = m_p g / d0     = 2.096813     b2 = 4 / (3 d0)   = 1.517451
        // Its frequency is the plant's u -> x3 zero z scaled by b2 / |alpha b1 + b2|:
        //   z^2 = a - c b1 / b2 = 26.24296 - 4.625382 = 21.61758  (z = 4.64947 rad/s)
        //   den = alpha b1 + b2 = -6.694634 + 1.517451 = -5.177183
        //   w^2 = b2 z^2 / -den = 32.80362 / 5.177183 = 6.33619 -> w = 2.517179 rad/s,
        let pair: Vec<&Mode> = eq.iter().filter(|m| m.class == "undamped").collect();
        assert_eq!(pair.len(), 2, "{eq:?}");
        assert_relative_eq!(pair[0].omega_d, 2.517_179, max_relative = 1e-5);
        // With the paper's tie k2 = k1 = k the loop is {-k, 0, +-w j}, w as above;
        // untied, k1 > k2 damps the pair and k1 < k2 destabilises it.
        let eq_modes = |k1: f64, k2: f64| {
            let mut g = crate::control::HrntsmcGains::TABLE1;
            g.k1 = k1;
            g.k2 = k2;
            analyse(s.plant, s.plant_disturbance(), &Gains::Hrntsmc(g))
                .equivalent
                .modes
        };
        for k in [0.1, 5.0] {
            let m = eq_modes(k, k);
            let pair: Vec<&Mode> = m.iter().filter(|m| m.class == "undamped").collect();
            assert_relative_eq!(pair[0].omega_d, 2.517_179, max_relative = 1e-5);
            assert!(m.iter().any(|m| (m.re + k).abs() < 1e-6), "{m:?}");
        }
        let oscillating = |m: Vec<Mode>| m.into_iter().find(|m| m.omega_d > 0.1).unwrap();
        assert!(oscillating(eq_modes(2.0, 1.0)).re < -0.1);
        assert!(oscillating(eq_modes(0.3, 5.0)).re > 0.1);
    }

    #[test]
    fn zeros_of_a_known_channel() {
        // G(s) = (s - 2)(s + 3) / (s^3 + ...): A companion of s^3 + 2s^2 + 3s + 4,
        // b = e3, c = [-6, 1, 1] gives N(s) = s^2 + s - 6.
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -4.0, -3.0, -2.0]);
        let b = DVector::from_vec(vec![0.0, 0.0, 1.0]);
        let c = DVector::from_vec(vec![-6.0, 1.0, 1.0]);
        let z = zeros(&a, &b, &c);
        assert_eq!(z.len(), 2);
        assert_relative_eq!(z[0][0], -3.0, epsilon = 1e-9);
        assert_relative_eq!(z[1][0], 2.0, epsilon = 1e-9);
    }
}
