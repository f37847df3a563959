//! The cart-pole of eqs 1-8, its lumped disturbances (eqs 56-57) and a
//! fixed-step RK4 integrator with the force held over each step.
//!
//! State `x = [x1, x2, x3, x4]`: pendulum angle from the upright [rad],
//! its rate [rad/s], cart position [m], cart velocity [m/s]. The model is the
//! classic cart-pole with the cart axis and the force pointing the other way,
//! which is why `b1 > 0` near the upright.

use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

/// The plant's state vector `[x1, x2, x3, x4]`.
pub type State = Vector4<f64>;

/// Physical parameters of the cart-pole (section 4.1 of the paper).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Gravity g [m/s^2], 9.8 in the paper.
    pub g: f64,
    /// Total mass m_t of cart and pendulum [kg], 0.8 in the paper.
    pub m_t: f64,
    /// Pendulum mass m_p [kg], 0.188 in the paper; must be below `m_t`.
    pub m_p: f64,
    /// Half-length L of the pendulum [m], 0.34 in the paper.
    pub l: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            g: 9.8,
            m_t: 0.8,
            m_p: 0.188,
            l: 0.34,
        }
    }
}

/// The controller's model of the plant, off from the plant's own parameters
/// by a percentage each: what a controller tuned on a mis-measured rig sees.
/// `Default` is no error: the controller's model is the plant, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ModelError {
    /// Error of the controller's pendulum mass m_p [%], typically -30..30:
    /// +10 means the controller takes the pendulum for 10% heavier than it is.
    pub m_p_pct: f64,
    /// Error of the controller's total mass m_t [%], typically -30..30.
    pub m_t_pct: f64,
    /// Error of the controller's half-length L [%], typically -30..30.
    pub l_pct: f64,
}

impl ModelError {
    /// Whether the controller's model is the plant's.
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }

    /// The controller's parameters for a plant with `plant`: each of m_p,
    /// m_t and L scaled by `1 + pct/100` (g is known). No error returns
    /// `plant` exactly.
    pub fn apply(&self, plant: Params) -> Params {
        if self.is_zero() {
            return plant;
        }
        let scale = |v: f64, pct: f64| v * (1.0 + pct / 100.0);
        Params {
            g: plant.g,
            m_t: scale(plant.m_t, self.m_t_pct),
            m_p: scale(plant.m_p, self.m_p_pct),
            l: scale(plant.l, self.l_pct),
        }
    }
}

/// The nominal terms of eqs 5-8 at one state: `x2' = f1 + b1 u`, `x4' = f2 + b2 u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    /// f1 [rad/s^2], eq 5.
    pub f1: f64,
    /// b1 [rad/(s^2 N)], eq 6.
    pub b1: f64,
    /// f2 [m/s^2], eq 7.
    pub f2: f64,
    /// b2 [m/(s^2 N)], eq 8.
    pub b2: f64,
}

impl Params {
    /// Evaluates f1, b1, f2, b2 (eqs 5-8) at angle `x1` and rate `x2`.
    pub fn terms(&self, x1: f64, x2: f64) -> Terms {
        let (s, c) = x1.sin_cos();
        self.terms_sin_cos(s, c, x2)
    }

    /// [`Params::terms`] from `sin x1` and `cos x1` already computed (the
    /// plant shares `sin x1` with the disturbance of eq 56).
    #[inline]
    pub fn terms_sin_cos(&self, s: f64, c: f64, x2: f64) -> Terms {
        let d = 4.0 / 3.0 * self.m_t - self.m_p * c * c;
        Terms {
            f1: (self.m_t * self.g * s - self.m_p * self.l * s * c * x2 * x2) / (self.l * d),
            b1: c / (self.l * d),
            f2: (-4.0 / 3.0 * self.m_p * self.l * x2 * x2 * s + self.m_p * self.g * s * c) / d,
            b2: 4.0 / (3.0 * d),
        }
    }

    /// Mechanical energy [J] of the unforced pendulum: the conserved quantity
    /// of eqs 1-8 with `u = n1 = n2 = 0`.
    ///
    /// `E = m_t x4^2 / 2 - m_p L x2 x4 cos x1 + 2/3 m_p L^2 x2^2 + m_p g L cos x1`.
    pub fn energy(&self, x: &State) -> f64 {
        let (x1, x2, x4) = (x[0], x[1], x[3]);
        0.5 * self.m_t * x4 * x4 - self.m_p * self.l * x2 * x4 * x1.cos()
            + 2.0 / 3.0 * self.m_p * self.l * self.l * x2 * x2
            + self.m_p * self.g * self.l * x1.cos()
    }

    /// The angle [rad] where the eq-24 denominator `alpha b1 + b2` vanishes:
    /// `cos x1 = 4 L / (3 |alpha|)`, 76.9 deg for the paper's values.
    pub fn singular_angle(&self, alpha: f64) -> Option<f64> {
        let c = 4.0 * self.l / (3.0 * alpha.abs());
        (alpha < 0.0 && c <= 1.0).then(|| c.acos())
    }
}

/// The lumped disturbances of eqs 56-57:
/// `n1 = A sin(w t) + k sin(x1)`, `n2 = A sin(w t) + k sin(x3)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Disturbance {
    /// Amplitude A of the time-varying part [rad/s^2 and m/s^2], 0.0873 in the paper.
    pub amplitude: f64,
    /// Angular frequency w [rad/s], 1 in the paper.
    pub omega: f64,
    /// State-dependent gain k [rad/s^2 and m/s^2], 0.5 in the paper.
    pub state_gain: f64,
}

impl Default for Disturbance {
    fn default() -> Self {
        Self::PAPER
    }
}

impl Disturbance {
    /// Eqs 56-57 as printed.
    pub const PAPER: Self = Self {
        amplitude: 0.0873,
        omega: 1.0,
        state_gain: 0.5,
    };
    /// No disturbance (case 1).
    pub const NONE: Self = Self {
        amplitude: 0.0,
        omega: 0.0,
        state_gain: 0.0,
    };

    /// `(n1, n2)` at time `t` [s] and state `x`.
    pub fn eval(&self, t: f64, x: &State) -> (f64, f64) {
        self.from_parts(self.time_part(t), x[0].sin(), x[2].sin())
    }

    /// The time-varying part `A sin(w t)`, shared by n1 and n2.
    #[inline]
    pub fn time_part(&self, t: f64) -> f64 {
        self.amplitude * (self.omega * t).sin()
    }

    /// `(n1, n2)` from the time part and `sin x1`, `sin x3` already computed.
    #[inline]
    pub fn from_parts(&self, time_part: f64, sin_x1: f64, sin_x3: f64) -> (f64, f64) {
        (
            time_part + self.state_gain * sin_x1,
            time_part + self.state_gain * sin_x3,
        )
    }
}

/// The simulated plant: parameters, disturbances and the RK4 step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    /// Physical parameters.
    pub params: Params,
    /// Lumped disturbances acting on the plant.
    pub disturbance: Disturbance,
}

/// The part of `dx/dt` at one time and state that does not depend on the force: the terms of
/// eqs 5-8 and the disturbances of eqs 56-57. `sin x1` is computed once for both:
/// `f64::sin_cos` is `(sin, cos)`, so sharing it changes no bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage {
    /// The terms of eqs 5-8.
    pub terms: Terms,
    /// The matched disturbance n1 [rad/s^2], eq 56.
    pub n1: f64,
    /// The unmatched disturbance n2 [m/s^2], eq 57.
    pub n2: f64,
}

impl Stage {
    /// `dx/dt` at this stage's state `x` with force `u` [N].
    #[inline]
    pub fn derivative(&self, x: &State, u: f64) -> State {
        let k = &self.terms;
        State::new(
            x[1],
            k.f1 + k.b1 * u + self.n1,
            x[3],
            k.f2 + k.b2 * u + self.n2,
        )
    }
}

impl Plant {
    /// `dx/dt` at time `t` [s] with force `u` [N].
    pub fn derivative(&self, t: f64, x: &State, u: f64) -> State {
        self.stage(t, x).derivative(x, u)
    }

    /// The force-free part of `dx/dt` at time `t` [s] and state `x`.
    pub fn stage(&self, t: f64, x: &State) -> Stage {
        self.stage_with(self.disturbance.time_part(t), x)
    }

    /// [`Plant::stage`] with the disturbance's time part already computed.
    #[inline]
    fn stage_with(&self, time_part: f64, x: &State) -> Stage {
        let (s, c) = x[0].sin_cos();
        let terms = self.params.terms_sin_cos(s, c, x[1]);
        let (n1, n2) = self.disturbance.from_parts(time_part, s, x[2].sin());
        Stage { terms, n1, n2 }
    }

    /// One classic RK4 step of length `dt` [s] from time `t` with `u` held
    /// constant over the step (zero-order hold).
    pub fn rk4_step(&self, t: f64, x: &State, u: f64, dt: f64) -> State {
        self.rk4_step_from(t, x, &self.stage(t, x), u, dt)
    }

    /// [`Plant::rk4_step`] with its first stage, `self.stage(t, x)`, already evaluated (the
    /// simulated rig evaluates it when it reads the state, for the true disturbances). The two
    /// half-step stages share `sin(w (t + h))`.
    pub fn rk4_step_from(&self, t: f64, x: &State, first: &Stage, u: f64, dt: f64) -> State {
        let h = 0.5 * dt;
        let d = &self.disturbance;
        let k1 = first.derivative(x, u);
        let mid = d.time_part(t + h);
        let x2 = x + k1 * h;
        let k2 = self.stage_with(mid, &x2).derivative(&x2, u);
        let x3 = x + k2 * h;
        let k3 = self.stage_with(mid, &x3).derivative(&x3, u);
        let x4 = x + k3 * dt;
        let k4 = self.stage_with(d.time_part(t + dt), &x4).derivative(&x4, u);
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
    }
}

#[cfg(test)]
// Expected values here are exact by construction (0, +-1, clamps, powers of two).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn terms_at_hand_computed_state() {
        // x1 = 0.1 rad, x2 = 0.5 rad/s, paper parameters.
        // c = cos 0.1 = 0.99500417, s = sin 0.1 = 0.09983342
        // d = 4/3*0.8 - 0.188*c^2 = 1.06666667 - 0.18612626 = 0.88054041
        // f1 = (0.8*9.8*s - 0.188*0.34*s*c*0.25) / (0.34*d)
        //    = (0.78269399 - 0.00158737) / 0.29938374 = 2.6090482
        // b1 = c / (0.34*d) = 0.99500417 / 0.29938374 = 3.3235077
        // f2 = (-4/3*0.188*0.34*0.25*s + 0.188*9.8*s*c) / d
        //    = (-0.00212712 + 0.18301419) / 0.88054041 = 0.2054273
        // b2 = 4 / (3*d) = 1.5142216
        let k = Params::default().terms(0.1, 0.5);
        assert_relative_eq!(k.f1, 2.609_048_2, max_relative = 1e-7);
        assert_relative_eq!(k.b1, 3.323_507_7, max_relative = 1e-7);
        assert_relative_eq!(k.f2, 0.205_427_3, max_relative = 1e-6);
        assert_relative_eq!(k.b2, 1.514_221_6, max_relative = 1e-7);
    }

    #[test]
    fn model_error_scales_each_parameter_and_none_is_the_plant_itself() {
        let p = Params::default();
        assert_eq!(ModelError::default().apply(p), p);
        let e = ModelError {
            m_p_pct: 10.0,
            m_t_pct: -25.0,
            l_pct: 50.0,
        };
        let c = e.apply(p);
        // 0.188 * 1.1 = 0.2068; 0.8 * 0.75 = 0.6; 0.34 * 1.5 = 0.51; g is known.
        assert_relative_eq!(c.m_p, 0.2068, max_relative = 1e-15);
        assert_relative_eq!(c.m_t, 0.6, max_relative = 1e-15);
        assert_relative_eq!(c.l, 0.51, max_relative = 1e-15);
        assert_eq!(c.g, p.g);
    }

    #[test]
    fn singular_angle_is_76_9_degrees() {
        let a = Params::default().singular_angle(-2.0).unwrap();
        assert_relative_eq!(a.to_degrees(), 76.9, epsilon = 0.05);
        let k = Params::default().terms(a, 0.0);
        assert!((-2.0 * k.b1 + k.b2).abs() < 1e-12);
    }

    /// The RK4 step as first written: eq 5-8 and eqs 56-57 evaluated apart at
    /// every stage. The shared `sin x1` and time part must not change a bit.
    fn rk4_as_written(p: &Plant, t: f64, x: &State, u: f64, dt: f64) -> State {
        let der = |t: f64, x: &State| {
            let k = p.params.terms(x[0], x[1]);
            let (n1, n2) = p.disturbance.eval(t, x);
            State::new(x[1], k.f1 + k.b1 * u + n1, x[3], k.f2 + k.b2 * u + n2)
        };
        let h = 0.5 * dt;
        let k1 = der(t, x);
        let k2 = der(t + h, &(x + k1 * h));
        let k3 = der(t + h, &(x + k2 * h));
        let k4 = der(t + dt, &(x + k3 * dt));
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
    }

    proptest::proptest! {
        #[test]
        fn rk4_keeps_every_bit_of_the_step_as_written(
            x1 in -3.0..3.0f64, x2 in -5.0..5.0f64, x3 in -2.0..2.0f64, x4 in -3.0..3.0f64,
            u in -30.0..30.0f64, k in 0u64..200_000,
        ) {
            let p = Plant { params: Params::default(), disturbance: Disturbance::PAPER };
            let x = State::new(x1, x2, x3, x4);
            let t = (k * 1_000_000) as f64 * 1e-9;
            let next = p.rk4_step(t, &x, u, 1e-3);
            let want = rk4_as_written(&p, t, &x, u, 1e-3);
            for i in 0..4 {
                proptest::prop_assert_eq!(next[i].to_bits(), want[i].to_bits());
            }
            let Stage { n1, n2, .. } = p.stage(t, &x);
            let (w1, w2) = p.disturbance.eval(t, &x);
            proptest::prop_assert_eq!((n1.to_bits(), n2.to_bits()), (w1.to_bits(), w2.to_bits()));
            proptest::prop_assert_eq!(p.derivative(t, &x, u), {
                let k = p.params.terms(x1, x2);
                State::new(x2, k.f1 + k.b1 * u + w1, x4, k.f2 + k.b2 * u + w2)
            });
        }
    }

    #[test]
    fn disturbance_matches_eqs_56_57() {
        let x = State::new(0.2, 0.0, -0.3, 0.0);
        let (n1, n2) = Disturbance::PAPER.eval(1.5, &x);
        // 0.0873*sin(1.5) + 0.5*sin(0.2) = 0.0870822 + 0.0993347
        assert_relative_eq!(n1, 0.186_417, max_relative = 1e-5);
        // 0.0873*sin(1.5) + 0.5*sin(-0.3) = 0.0870822 - 0.1477601
        assert_relative_eq!(n2, -0.060_678, max_relative = 1e-4);
    }
}
