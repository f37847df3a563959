//! One run of a campaign, in process: the scenario simulated until it ends
//! or the pendulum falls, scored as `monitor run` scores a recorded run (the
//! same [`Scorer`](crate::sim::Scorer) and [`LesoErrors`] folds), so that the
//! same scenario through the real processes in lockstep gives the same row.

use super::spec::Campaign;
use crate::control::ControllerKind;
use crate::metrics::{LesoErrors, fallen};
use crate::safety::TripRule;
use crate::scenario::Scenario;
use crate::sim::{RunSummary, simulate_observed};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::ops::ControlFlow;

/// The LESO's estimation errors of one run (HRNTSMC only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LesoRow {
    /// RMS of n1_hat - n1 [rad/s^2].
    #[serde(with = "number")]
    pub n1_rms: f64,
    /// RMS of n2_hat - n2 [m/s^2].
    #[serde(with = "number")]
    pub n2_rms: f64,
    /// Largest |n1_hat - n1| [rad/s^2].
    #[serde(with = "number")]
    pub n1_max: f64,
    /// Largest |n2_hat - n2| [m/s^2].
    #[serde(with = "number")]
    pub n2_max: f64,
    /// Estimates joined with their truth.
    pub samples: u64,
}

/// The safety supervisor's trip in one run: the rule and the tick from which the force was zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TripRow {
    /// The rule that broke.
    pub rule: TripRule,
    /// The tick from which the force was zero.
    pub tick: u64,
}

/// What one run gives. Numbers that are not finite (a run that fell to a
/// state that is not a number) are NaN, written `null` in JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// IAE x1 over the 1 ms samples [rad].
    #[serde(with = "number")]
    pub iae_x1: f64,
    /// IAE x3 over the 1 ms samples [m].
    #[serde(with = "number")]
    pub iae_x3: f64,
    /// ECI over the 1 ms samples [N].
    #[serde(with = "number")]
    pub eci: f64,
    /// AICE with u every 100 ms (the published tables' reading) [N].
    #[serde(with = "number")]
    pub aice_100ms: f64,
    /// AICE with u every 1 ms [N].
    #[serde(with = "number")]
    pub aice_1ms: f64,
    /// The LESO's errors; `None` for a controller without an observer.
    pub leso: Option<LesoRow>,
    /// Largest |u| applied [N].
    #[serde(with = "number")]
    pub max_abs_u: f64,
    /// Largest |e3| [m].
    #[serde(with = "number")]
    pub peak_cart_error: f64,
    /// Stayed up for the whole run.
    pub stable: bool,
    /// When it fell [s]; the run stops there, and its indexes cover the time up to the fall.
    pub fell_at_s: Option<f64>,
    /// Ticks simulated, the first (tick 0) included.
    pub ticks: u64,
    /// Eq-24 singularity-guard activations.
    pub guard_activations: u64,
    /// Missed cycles counted by the plant.
    pub missed_cycles: u64,
    /// The safety supervisor's trip, if the base scenario is guarded and it tripped (the
    /// campaigns of a paper case run unguarded, as `monitor paper` does).
    pub trip: Option<TripRow>,
}

/// One row of a campaign's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Run number.
    pub run: u64,
    /// Point number.
    pub point: u64,
    /// Controller.
    pub controller: ControllerKind,
    /// Seed of the run's random streams.
    pub seed: u64,
    /// The point's value of each axis, in the campaign's axis order.
    pub values: Vec<f64>,
    /// What it gave.
    pub outcome: Outcome,
}

/// Runs `s` in process until it ends or the pendulum falls (the tick of the
/// fall is the last one run; a fall after a safety trip does not stop it: the
/// run then ends its trip tail after the trip, as in the plant).
pub fn evaluate(s: &Scenario) -> Outcome {
    let fall = s.fall_angle_deg.to_radians();
    let observer = s.controller.kind() == ControllerKind::Hrntsmc;
    let leso = RefCell::new(LesoErrors::default());
    let summary = simulate_observed(
        s,
        |m, out| {
            if observer {
                let t = &out.telemetry;
                leso.borrow_mut().estimate(m.seq, t.n1_hat, t.n2_hat);
            }
        },
        |step| {
            let r = &step.plant;
            // From a safety trip on, the tick is the rig's, not the controller's: the LESO's
            // errors stop there as the indexes do (`Scorer`, and the monitor's fold), and a fall
            // after it does not end the run, which ends its trip tail after the trip, as the
            // plant does.
            if observer && !r.tripped {
                leso.borrow_mut().truth(r.tick, r.n1, r.n2);
            }
            if !r.tripped && fallen(r.x[0], r.x[2], fall) {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    );
    outcome(&summary, observer.then(|| leso.borrow().values()))
}

/// The outcome of run `r` of campaign `c`.
pub fn run(c: &Campaign, r: u64) -> Row {
    let id = c.id(r);
    let s = c.scenario(r);
    Row {
        run: r,
        point: id.point,
        controller: s.controller.kind(),
        seed: s.seed,
        values: c.points()[id.point as usize].clone(),
        outcome: evaluate(&s),
    }
}

fn outcome(r: &RunSummary, leso: Option<crate::metrics::LesoErrorValues>) -> Outcome {
    let n = |v: f64| if v.is_finite() { v } else { f64::NAN };
    let i = &r.indexes;
    Outcome {
        iae_x1: n(i.iae_x1),
        iae_x3: n(i.iae_x3),
        eci: n(i.eci),
        aice_100ms: n(i.aice_100ms),
        aice_1ms: n(i.aice_1ms),
        leso: leso.map(|l| LesoRow {
            n1_rms: n(l.n1_err_rms),
            n2_rms: n(l.n2_err_rms),
            n1_max: n(l.n1_err_max),
            n2_max: n(l.n2_err_max),
            samples: l.samples,
        }),
        max_abs_u: n(r.stats.max_abs_u),
        peak_cart_error: n(r.stats.peak_cart_error),
        stable: r.stats.stable,
        fell_at_s: r.stats.fell_at_s,
        ticks: r.steps + 1,
        guard_activations: r.guard_activations,
        missed_cycles: r.missed_cycles,
        trip: r.trip.map(|t| TripRow {
            rule: t.rule,
            tick: t.tick,
        }),
    }
}

/// A number that may be NaN: `null` in JSON, NaN when read back.
pub mod number {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes a finite number as itself and anything else as `null`.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    /// Reads `null` as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::axis::{Axis, Values};
    use crate::campaign::sampling::Sampling;
    use crate::campaign::spec::Spec;
    use crate::faults::JitterKind;
    use crate::sim::simulate;

    /// A short paper run, unguarded as the campaigns of a paper case run.
    fn short(kind: ControllerKind) -> Scenario {
        let mut s = Scenario::paper(2, kind).unwrap();
        s.duration_s = 3.0;
        s.safety = crate::safety::Safety::OFF;
        s
    }

    #[test]
    fn a_stable_run_scores_as_the_simulation_does() {
        let s = short(ControllerKind::Hrntsmc);
        let o = evaluate(&s);
        let full = simulate(&s, |_| {});
        assert!(o.stable && o.fell_at_s.is_none());
        assert_eq!(o.ticks, 3001);
        assert_eq!(o.iae_x1.to_bits(), full.indexes.iae_x1.to_bits());
        assert_eq!(o.aice_100ms.to_bits(), full.indexes.aice_100ms.to_bits());
        assert_eq!(o.max_abs_u.to_bits(), full.stats.max_abs_u.to_bits());
        let l = o.leso.expect("the HRNTSMC has a LESO");
        assert!(l.n1_rms > 0.0 && l.n1_max >= l.n1_rms);
        assert!(evaluate(&short(ControllerKind::Chsmc)).leso.is_none());
    }

    #[test]
    fn a_run_that_falls_stops_at_the_fall() {
        let mut s = short(ControllerKind::Hrntsmc);
        s.duration_s = 20.0;
        s.faults.measurement_latency.fixed_us = 100_000.0;
        let o = evaluate(&s);
        let at = o.fell_at_s.expect("100 ms of latency fells it");
        assert!(!o.stable);
        // The tick of the fall is the last one run.
        assert_eq!(o.ticks, (at * 1000.0).round() as u64 + 1);
    }

    #[test]
    fn a_guarded_base_records_the_supervisors_trip() {
        // Jittered command latency bunches the commands: ticks without a fresh one.
        let mut s = short(ControllerKind::Hrntsmc);
        s.faults.command_latency.jitter_us = 3000.0;
        s.faults.command_latency.jitter = JitterKind::Exponential;
        s.safety = crate::safety::Safety {
            watchdog: std::time::Duration::from_millis(2),
            ..crate::safety::Safety::default()
        };
        let o = evaluate(&s);
        let t = o
            .trip
            .expect("two cycles without a fresh command trip a 2 ms watchdog");
        assert_eq!(t.rule, TripRule::Watchdog);
        assert!(o.missed_cycles >= 2);
        // Unguarded, the same run holds the force instead and stays up.
        s.safety = crate::safety::Safety::OFF;
        let o = evaluate(&s);
        assert_eq!(o.trip, None);
        assert!(o.stable && o.missed_cycles > 0, "{o:?}");
    }

    #[test]
    fn leso_errors_count_every_answer_when_the_latency_jitters() {
        let mut s = short(ControllerKind::Hrntsmc);
        s.faults.measurement_latency.fixed_us = 2000.0;
        s.faults.measurement_latency.jitter_us = 3000.0;
        s.faults.measurement_latency.jitter = JitterKind::Exponential;
        let mut answers = 0u64;
        let mut ticks_answering = 0u64;
        crate::sim::simulate_observed(
            &s,
            |_, _| answers += 1,
            |st| {
                ticks_answering += u64::from(st.output.is_some());
                ControlFlow::Continue(())
            },
        );
        assert!(
            answers > ticks_answering,
            "the jitter bunches answers into one tick: {answers} answers in {ticks_answering} ticks"
        );
        let o = evaluate(&s);
        let l = o.leso.expect("a LESO");
        // Every answer is joined with the truth of the tick its measurement was sensed at.
        assert_eq!(l.samples, answers);
        assert!(l.n1_rms.is_finite() && l.n1_rms > 0.0);
    }

    #[test]
    fn rows_carry_their_point_and_seed() {
        let c = Campaign::new(Spec {
            bases: vec![short(ControllerKind::Hntsmc)],
            axes: vec![(
                Axis::NoiseAngle,
                Values::parse(Axis::NoiseAngle, "0,1e-3").unwrap(),
            )],
            seeds: 2,
            sampling: Sampling::default(),
            jitter: JitterKind::Uniform,
        })
        .unwrap();
        let r = run(&c, 3);
        assert_eq!((r.point, r.seed, r.values.clone()), (1, 1, vec![1e-3]));
        assert_eq!(r, run(&c, 3), "deterministic");
        assert_ne!(r.outcome, run(&c, 2).outcome, "another seed, other noise");
        let text = serde_json::to_string(&r).unwrap();
        let back: Row = serde_json::from_str(&text).unwrap();
        assert_eq!(back, r);
    }
}
