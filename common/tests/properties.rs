//! Properties of the model, the controllers and the LESO, checked with proptest.

use approx::relative_eq;
use common::control::{Controller, ControllerKind, Readings, Sample, Switching};
use common::estimation::{Leso, LesoGains, Observer, ObserverInput, Schedule};
use common::model::{Disturbance, Params, Plant, State};
use common::scenario::Scenario;
use proptest::prelude::*;

fn controller(kind: ControllerKind, case: u8, readings: Readings) -> Box<dyn Controller> {
    let s = Scenario::paper(case, kind).unwrap();
    s.controller.build(s.plant, readings)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// RK4 at 1 ms conserves the energy of the unforced, undisturbed pendulum over 10 s.
    #[test]
    fn rk4_conserves_energy(x1 in -3.0..3.0f64, x2 in -3.0..3.0f64, x4 in -2.0..2.0f64) {
        let plant = Plant { params: Params::default(), disturbance: Disturbance::NONE };
        let mut x = State::new(x1, x2, 0.0, x4);
        let e0 = plant.params.energy(&x);
        for k in 0..10_000 {
            x = plant.rk4_step(f64::from(k) * 1e-3, &x, 0.0, 1e-3);
        }
        let e1 = plant.params.energy(&x);
        // Scale: the energy swing of the pendulum, never below 1 mJ.
        let scale = (2.0 * 0.188 * 9.8 * 0.34f64).max(e0.abs());
        prop_assert!((e1 - e0).abs() / scale < 1e-6, "drift {} of {}", e1 - e0, e0);
    }

    /// Each controller is odd: a mirrored state sequence gives the mirrored forces.
    #[test]
    fn mirrored_state_gives_mirrored_force(
        x in prop::array::uniform4(-1.0..1.0f64),
        v in prop::array::uniform4(-0.5..0.5f64),
        case in 1u8..=3,
        sat in any::<bool>(),
    ) {
        let readings = Readings {
            switching: if sat { Switching::Sat { delta: 0.05 } } else { Switching::Sign },
            ..Readings::default()
        };
        for kind in ControllerKind::ALL {
            let (mut a, mut b) = (controller(kind, case, readings), controller(kind, case, readings));
            for k in 0..50u64 {
                let kf = k as f64 * 0.01;
                let y: [f64; 4] = std::array::from_fn(|i| x[i] + v[i] * kf);
                let ua = a.update(&Sample { t_ns: k * 1_000_000, x: y }).u;
                let ub = b.update(&Sample { t_ns: k * 1_000_000, x: y.map(|c| -c) }).u;
                prop_assert!(relative_eq!(ua, -ub, epsilon = 1e-12, max_relative = 1e-12),
                    "{kind} step {k}: {ua} vs {ub}");
            }
        }
    }

    /// |u| never exceeds the limit for any finite input, even far outside the envelope.
    #[test]
    fn force_is_bounded_for_finite_input(
        x in prop::array::uniform4(-1e6..1e6f64),
        small in prop::array::uniform4(-2.0..2.0f64),
        t_ns in 0u64..200_000_000_000,
        case in 1u8..=3,
    ) {
        for kind in ControllerKind::ALL {
            let mut c = controller(kind, case, Readings::default());
            for y in [x, small] {
                let out = c.update(&Sample { t_ns, x: y });
                prop_assert!(out.u.abs() <= 30.0, "{kind}: u = {}", out.u);
                let out = c.update(&Sample { t_ns: t_ns + 1_000_000, x: y });
                prop_assert!(out.u.abs() <= 30.0, "{kind}: u = {}", out.u);
            }
        }
    }

    /// The LESO converges to a constant disturbance.
    #[test]
    fn leso_converges_to_constant_disturbance(
        n in -5.0..5.0f64, f in -2.0..2.0f64, b in 0.5..4.0f64, u in -3.0..3.0f64,
    ) {
        let mut leso = Leso::new(LesoGains::PAPER, Schedule::default());
        let acc = f + b * u + n;
        for k in 0..=10_000u32 {
            let t = f64::from(k) * 1e-3;
            if k > 0 {
                leso.advance(1e-3);
            }
            leso.latch(&ObserverInput { t, y: 0.5 * acc * t * t, f, b, u });
        }
        let e = leso.estimate();
        prop_assert!((e.n - n).abs() < 1e-3 * (1.0 + n.abs()), "n_hat {} vs {n}", e.n);
    }
}
