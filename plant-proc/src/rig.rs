//! The boundary between the plant loops and the thing being controlled.
//!
//! The lockstep and real-time loops talk only to [`Rig`], so a driver for a real cart-pole can
//! replace [`SimRig`] (the simulation, `common::sim::PlantLoop`) without touching them.

use common::scenario::Scenario;
use common::sim::{Command, Measured, PlantLoop, TickRecord};

/// One plant, tick by tick. The loops call, for every tick and in this order:
///
/// 1. [`sense`](Rig::sense) once: sample the sensors at the start of the tick. A real driver
///    reads the encoders here (`seq` = the tick index, `t_ns` = `tick * period`, `valid` = the
///    channels it could read) and returns at once; it must not wait for the hardware beyond one
///    read.
/// 2. [`deliver`](Rig::deliver) until `None`: the measurements due for the controller now, in
///    order. A rig without a simulated measurement latency returns the sensed sample once.
/// 3. [`submit`](Rig::submit) for each command that arrived for this tick, in arrival order
///    (commands flagged `missed` included: they count as no command).
/// 4. [`finish_tick`](Rig::finish_tick) once: apply the newest submitted command, or hold the
///    previous force (a missed cycle once a first command was applied), and advance to the next
///    tick. A real driver writes the force to the amplifier here and returns the tick's record
///    with the best truth it has (its sensed state as `x`, 0 for the unknown disturbances
///    `n1`, `n2`).
///
/// The loop stops once [`done`](Rig::done). A rig never blocks for long and never fails: a
/// hardware fault is the driver's to report out of band (a real driver would add an error path
/// here, which the simulation does not need).
pub trait Rig {
    /// The current tick index (0 at the start).
    fn tick(&self) -> u64;
    /// Whether the run is over.
    fn done(&self) -> bool;
    /// Samples the sensors (step 1).
    fn sense(&mut self) -> Measured;
    /// The next measurement due for the controller (step 2).
    fn deliver(&mut self) -> Option<Measured>;
    /// Hands the rig a command (step 3).
    fn submit(&mut self, c: Command);
    /// Applies the force and advances one tick (step 4).
    fn finish_tick(&mut self) -> TickRecord;
}

/// The simulated cart-pole: `common::sim::PlantLoop`, exactly as `simulate()` drives it.
#[derive(Debug, Clone)]
pub struct SimRig(PlantLoop);

impl SimRig {
    /// The plant of a validated scenario, latencies in whole ticks included (lockstep).
    pub fn new(s: &Scenario) -> Self {
        Self(PlantLoop::new(s))
    }

    /// The plant for real time: latencies are applied in microseconds by the processes, so
    /// the loop itself gets none.
    pub fn realtime(s: &Scenario) -> Self {
        Self::new(&without_latency(s))
    }
}

/// `s` with zero measurement and command latency (every other fault kept).
pub fn without_latency(s: &Scenario) -> Scenario {
    let mut s = s.clone();
    s.faults.measurement_latency = common::faults::Latency::default();
    s.faults.command_latency = common::faults::Latency::default();
    s
}

impl Rig for SimRig {
    fn tick(&self) -> u64 {
        self.0.tick()
    }
    fn done(&self) -> bool {
        self.0.done()
    }
    fn sense(&mut self) -> Measured {
        self.0.sense()
    }
    fn deliver(&mut self) -> Option<Measured> {
        self.0.deliver()
    }
    fn submit(&mut self, c: Command) {
        self.0.submit(c);
    }
    fn finish_tick(&mut self) -> TickRecord {
        self.0.finish_tick()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::control::ControllerKind;
    use common::faults::Latency;
    use common::sim::{ControllerLoop, simulate};

    fn drive(rig: &mut impl Rig, s: &Scenario) -> Vec<TickRecord> {
        let mut ctrl = ControllerLoop::new(s);
        let mut out = Vec::new();
        while !rig.done() {
            rig.sense();
            while let Some(m) = rig.deliver() {
                let u = ctrl.answer(&m).u;
                rig.submit(Command {
                    answers: m.seq,
                    u,
                    missed: false,
                });
            }
            out.push(rig.finish_tick());
        }
        out
    }

    #[test]
    fn sim_rig_through_the_trait_is_simulate() {
        let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        s.duration_s = 0.2;
        s.faults.measurement_latency = Latency {
            fixed_us: 2000.0,
            ..Latency::default()
        };
        let mut expected = Vec::new();
        simulate(&s, |step| expected.push(step.plant));
        assert_eq!(drive(&mut SimRig::new(&s), &s), expected);
        assert_eq!(expected.len(), 201);
    }

    #[test]
    fn realtime_rig_has_no_latency_but_keeps_other_faults() {
        let mut s = Scenario::paper(1, ControllerKind::Chsmc).unwrap();
        s.faults.command_latency.fixed_us = 5000.0;
        s.faults.noise.std = [1e-3, 0.0, 0.0, 0.0];
        let r = without_latency(&s);
        assert!(r.faults.command_latency.is_zero());
        assert!(r.faults.measurement_latency.is_zero());
        assert_eq!(r.faults.noise, s.faults.noise);
        let mut rig = SimRig::realtime(&s);
        let m = rig.sense();
        assert_eq!(rig.deliver(), Some(m));
    }
}
