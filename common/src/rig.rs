//! The boundary at the hardware: a [`Rig`] is the thing being controlled, seen from the PC.
//!
//! A rig reads its sensors at a tick (each channel with its own validity), takes the force to
//! hold until the next tick, reports its own faults, and has a safe stop. That is all a driver
//! for a real cart-pole implements. Everything else lives once, above the rig, in
//! [`PlantLoop`](crate::sim::PlantLoop): the injected faults (noise, quantization, dropout,
//! latency), the delivery of measurements and commands, the hold rule for missed cycles, and
//! the safety supervisor ([`crate::safety`]).
//!
//! [`SimRig`] is the simulated cart-pole of eqs 1-8 (RK4 at the scenario's rate, the force held
//! over each step). A driver over a wire is another implementation (`pendulum-rig`'s `UdpRig`);
//! `docs/rig-contract.md` says what a driver must do, and the conformance suite checks it.
//!
//! Conventions (those of [`crate::model`]): `x = [x1, x2, x3, x4]` = pendulum angle from the
//! upright [rad], its rate [rad/s], cart position [m], cart velocity [m/s]; a positive force
//! `u` [N] accelerates the cart towards positive x3 (`b2 > 0`) and, near the upright, turns the
//! pendulum towards positive x1 (`b1 > 0`).

use serde::{Deserialize, Serialize};

use crate::faults::ALL_VALID;
use crate::model::{Plant, Stage, State};

/// What a rig's sensors read at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// `[x1 rad, x2 rad/s, x3 m, x4 m/s]` as the rig measures them.
    pub x: [f64; 4],
    /// Bit `i` set: channel `x[i]` is valid (an encoder read, a velocity estimate the rig
    /// trusts). An invalid channel's value is not used by the controller (it holds the last
    /// valid one) nor by the supervisor.
    pub valid: u32,
    /// The force the rig reports it is applying now [N] (an echo of its last accepted command,
    /// or its current sensor); NaN when the rig cannot tell.
    pub force: f64,
}

impl Reading {
    /// No channel valid, nothing known: what a driver returns when no reading arrived in time.
    pub const MISSING: Self = Self {
        x: [0.0; 4],
        valid: 0,
        force: f64::NAN,
    };

    /// Whether channel `i` is valid.
    pub fn is_valid(&self, i: usize) -> bool {
        self.valid & (1 << i) != 0
    }
}

/// A rig's own faults, as a bit set; 0 is healthy. Any fault trips the supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct RigFaults(pub u32);

impl RigFaults {
    /// No fault.
    pub const NONE: Self = Self(0);
    /// The driver lost its link to the rig (no valid reading for too long).
    pub const LINK_LOST: Self = Self(1);
    /// A sensor failed (the rig says so).
    pub const SENSOR: Self = Self(1 << 1);
    /// The motor amplifier failed or is disabled (the rig says so).
    pub const AMPLIFIER: Self = Self(1 << 2);
    /// The rig's emergency stop is pressed.
    pub const EMERGENCY_STOP: Self = Self(1 << 3);
    /// The rig is in its own safe state (after a safe stop, until a new session).
    pub const SAFE_STATE: Self = Self(1 << 4);

    /// Whether any fault is set.
    pub const fn any(self) -> bool {
        self.0 != 0
    }

    /// Whether every bit of `other` is set.
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    /// The union.
    #[must_use]
    pub const fn with(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    /// The faults by name, e.g. `"link_lost+sensor"`; `"none"` when healthy.
    pub fn names(self) -> String {
        let named = [
            (Self::LINK_LOST, "link_lost"),
            (Self::SENSOR, "sensor"),
            (Self::AMPLIFIER, "amplifier"),
            (Self::EMERGENCY_STOP, "emergency_stop"),
            (Self::SAFE_STATE, "safe_state"),
        ];
        let mut out: Vec<String> = named
            .iter()
            .filter(|(f, _)| self.contains(*f))
            .map(|(_, n)| (*n).to_owned())
            .collect();
        let known = named.iter().fold(0, |acc, (f, _)| acc | f.0);
        if self.0 & !known != 0 {
            out.push(format!("0x{:x}", self.0 & !known));
        }
        if out.is_empty() {
            "none".to_owned()
        } else {
            out.join("+")
        }
    }
}

/// What a model-backed rig (the simulation, an emulator) knows beyond its sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelTruth {
    /// The true state.
    pub x: [f64; 4],
    /// The true matched disturbance n1 [rad/s^2].
    pub n1: f64,
    /// The true unmatched disturbance n2 [m/s^2].
    pub n2: f64,
}

/// The rig's own integers behind its SI [`Reading`], for a rig that reports counts (a
/// microcontroller on a serial line): what the encoders and the actuator said before its
/// calibration turned them into radians, metres and newtons, so a recording keeps them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RawReading {
    /// Angle counts, angle rate [counts/s], position counts, position rate [counts/s]: the
    /// integers behind `x1..x4`.
    pub counts: [i32; 4],
    /// Bit `i` set: `counts[i]` is valid (bits 4-7 are 0).
    pub valid: u8,
    /// The actuator value in effect (a PWM duty or a current setpoint count: the rig's unit, as
    /// its calibration defines it).
    pub actuator: i32,
    /// The rig's own microsecond clock at the sample (wrapping u32, about 71.6 min a turn).
    pub rig_us: u32,
}

/// Packets a wire driver refused, by reason. Each was counted and never applied.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejected {
    /// Not a packet of the protocol (bad magic, unknown kind, wrong length).
    pub malformed: u64,
    /// Shorter than its kind requires.
    pub truncated: u64,
    /// Another protocol version.
    pub wrong_version: u64,
    /// The checksum does not match.
    pub bad_checksum: u64,
    /// A sequence number already accepted.
    pub duplicate: u64,
    /// A sequence number older than one already accepted (a late or reordered packet).
    pub out_of_order: u64,
    /// A well-formed packet nobody asked for (e.g. an answer to a request never sent).
    pub unexpected: u64,
    /// A packet of another session: from an address other than the session's, or without its
    /// token (a stale or stray peer). Added with wire protocol version 2.
    #[serde(default)]
    pub foreign: u64,
}

impl Rejected {
    /// All rejected packets.
    pub fn total(&self) -> u64 {
        self.malformed
            + self.truncated
            + self.wrong_version
            + self.bad_checksum
            + self.duplicate
            + self.out_of_order
            + self.unexpected
            + self.foreign
    }
}

/// Requests a rig refused, or clamped, by its own rules (`docs/rig-contract.md`, "The wire
/// protocol"): counted by the rig, and by a wire driver from the rig's answers. A refused
/// request is never applied.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Refused {
    /// `Hello`s refused while another PC's session was live (a takeover).
    pub busy: u64,
    /// Requests for a tick outside the rig's window: behind its tick, or further ahead than it
    /// allows.
    pub out_of_window: u64,
    /// Forces of no finite value (NaN, inf): not applied, the force in effect held.
    pub non_finite: u64,
    /// Forces beyond the rig's own limit: applied clamped to it.
    pub clamped: u64,
}

impl Refused {
    /// All refused (and clamped) requests.
    pub fn total(&self) -> u64 {
        self.busy + self.out_of_window + self.non_finite + self.clamped
    }
}

/// What a rig counted over a run: counts, never times.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RigStats {
    /// Sensor reads (one per tick).
    pub reads: u64,
    /// Force writes (one per tick).
    pub writes: u64,
    /// Reads that got no valid reading in time (all channels then invalid).
    pub missing: u64,
    /// Requests sent again because their answer did not come (wire drivers).
    pub retransmits: u64,
    /// Packets refused (wire drivers).
    pub rejected: Rejected,
    /// Writes whose applied force the rig did not report in time (wire drivers): the plant
    /// recorded the force it wrote instead, flagged.
    #[serde(default)]
    pub unconfirmed: u64,
    /// Requests the rig refused or clamped, as it answered them (wire drivers).
    #[serde(default)]
    pub refused: Refused,
}

/// How long a wire driver's reads took, request to accepted answer [us]: a benchmark number
/// for the plant's stats file and the benchmarks, never asserted by a test.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RoundTrip {
    /// Answered reads.
    pub count: u64,
    /// Median [us].
    pub p50_us: f64,
    /// 90th percentile [us].
    pub p90_us: f64,
    /// 99th percentile [us].
    pub p99_us: f64,
    /// 99.9th percentile [us].
    pub p999_us: f64,
    /// Largest [us].
    pub max_us: f64,
}

/// The thing being controlled. [`PlantLoop`](crate::sim::PlantLoop) calls, for every tick `k`
/// and in this order, [`read`](Rig::read)`(k)` once, then [`write`](Rig::write)`(k, u)` once;
/// [`faults`](Rig::faults) between the two; [`safe_stop`](Rig::safe_stop) once the supervisor
/// trips and at the end of every run.
///
/// A rig never blocks for long and never panics: a reading that did not come in time is
/// [`Reading::MISSING`] (counted in [`RigStats::missing`]), a lost link is
/// [`RigFaults::LINK_LOST`]. Both clocks drive the same trait; only a driver's patience differs
/// (in lockstep it waits for each answer, in real time at most a fraction of a tick).
pub trait Rig {
    /// Samples the sensors at the start of tick `tick` (0, 1, 2, ...).
    fn read(&mut self, tick: u64) -> Reading;
    /// Applies force `u` [N] from tick `tick` until the next write. After a safe stop the rig
    /// ignores it and applies zero.
    fn write(&mut self, tick: u64, u: f64);
    /// The rig's own faults now.
    fn faults(&self) -> RigFaults;
    /// Zero force and the rig's safe state (amplifier off, brake on), latched until a new
    /// session. Idempotent.
    fn safe_stop(&mut self);
    /// The true state and disturbances at the last read, if the rig runs a model.
    fn truth(&self) -> Option<ModelTruth> {
        None
    }
    /// The force the rig reports applying since the last [`write`](Rig::write) [N], if it said
    /// so: a model knows it; a driver over a wire has it from the rig's answer to the write (the
    /// command, clamped to the rig's own limit; the force it held when it refused one; zero in
    /// its safe state). Before the first write: the force at rest. `None`: the rig did not say
    /// (in time); the plant then records the force it wrote, flagged
    /// ([`TickRecord::u_unreported`](crate::sim::TickRecord::u_unreported)).
    fn applied(&self) -> Option<f64> {
        None
    }
    /// What the rig counted so far.
    fn stats(&self) -> RigStats {
        RigStats::default()
    }
    /// How long its reads took, for a driver over a wire; `None` for a rig in process.
    fn round_trip(&self) -> Option<RoundTrip> {
        None
    }
    /// The integers behind the last reading, for a rig that reports counts (called after
    /// [`write`](Rig::write), so `actuator` is the value in effect from that write on as far as
    /// the rig has said); a model or an SI rig returns `None`.
    fn raw(&self) -> Option<RawReading> {
        None
    }
}

impl<R: Rig + ?Sized> Rig for Box<R> {
    fn read(&mut self, tick: u64) -> Reading {
        (**self).read(tick)
    }
    fn write(&mut self, tick: u64, u: f64) {
        (**self).write(tick, u);
    }
    fn faults(&self) -> RigFaults {
        (**self).faults()
    }
    fn safe_stop(&mut self) {
        (**self).safe_stop();
    }
    fn truth(&self) -> Option<ModelTruth> {
        (**self).truth()
    }
    fn applied(&self) -> Option<f64> {
        (**self).applied()
    }
    fn stats(&self) -> RigStats {
        (**self).stats()
    }
    fn round_trip(&self) -> Option<RoundTrip> {
        (**self).round_trip()
    }
    fn raw(&self) -> Option<RawReading> {
        (**self).raw()
    }
}

/// The simulated cart-pole: eqs 1-8 with the scenario's disturbance, one RK4 step per tick with
/// the force held over it. Model time is the tick index, so the simulation neither drifts nor
/// depends on when it is asked: a read of a later tick first integrates up to it, holding the
/// force (as the hardware would keep pushing).
#[derive(Debug, Clone)]
pub struct SimRig {
    plant: Plant,
    x: State,
    tick: u64,
    tick_ns: u64,
    u: f64,
    stopped: bool,
    truth: ModelTruth,
    /// The force-free part of `dx/dt` at the current tick, once a read has evaluated it (for
    /// the true disturbances): the first RK4 stage of the next step.
    stage: Option<Stage>,
    stats: RigStats,
}

impl SimRig {
    /// `plant` in `initial_state` at tick 0, with no force yet, one RK4 step of `tick_ns` per
    /// tick. That of a scenario is [`SimRig::new`] (defined in [`crate::sim`], which knows
    /// scenarios: this module does not).
    pub fn from_parts(plant: Plant, initial_state: [f64; 4], tick_ns: u64) -> Self {
        Self {
            plant,
            x: State::from(initial_state),
            tick: 0,
            tick_ns,
            u: 0.0,
            stopped: false,
            truth: ModelTruth {
                x: initial_state,
                n1: 0.0,
                n2: 0.0,
            },
            stage: None,
            stats: RigStats::default(),
        }
    }

    /// The tick the model is at.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Whether a safe stop latched zero force.
    pub fn stopped(&self) -> bool {
        self.stopped
    }

    /// Integrates, holding the force, up to tick `tick` (never backwards).
    fn advance_to(&mut self, tick: u64) {
        let dt = self.tick_ns as f64 * 1e-9;
        while self.tick < tick {
            let t = (self.tick * self.tick_ns) as f64 * 1e-9;
            let first = self
                .stage
                .take()
                .unwrap_or_else(|| self.plant.stage(t, &self.x));
            self.x = self.plant.rk4_step_from(t, &self.x, &first, self.u, dt);
            self.tick += 1;
        }
    }
}

impl Rig for SimRig {
    fn read(&mut self, tick: u64) -> Reading {
        self.advance_to(tick);
        self.stats.reads += 1;
        let t = (self.tick * self.tick_ns) as f64 * 1e-9;
        // Eqs 56-57 at this tick are also the next step's first RK4 stage: evaluated once.
        let stage = self.plant.stage(t, &self.x);
        self.stage = Some(stage);
        self.truth = ModelTruth {
            x: self.x.into(),
            n1: stage.n1,
            n2: stage.n2,
        };
        Reading {
            x: self.truth.x,
            valid: ALL_VALID,
            force: self.u,
        }
    }

    fn write(&mut self, tick: u64, u: f64) {
        self.advance_to(tick);
        self.stats.writes += 1;
        if !self.stopped {
            self.u = u;
        }
    }

    fn faults(&self) -> RigFaults {
        if self.stopped {
            RigFaults::SAFE_STATE
        } else {
            RigFaults::NONE
        }
    }

    fn safe_stop(&mut self) {
        self.u = 0.0;
        self.stopped = true;
    }

    fn truth(&self) -> Option<ModelTruth> {
        Some(self.truth)
    }

    fn applied(&self) -> Option<f64> {
        Some(self.u)
    }

    fn stats(&self) -> RigStats {
        self.stats
    }
}

#[cfg(test)]
// Forces and states here are copied, not computed: exact comparison is the point.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::control::ControllerKind;
    use crate::scenario::Scenario;

    fn rest() -> Scenario {
        let mut s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
        s.initial_state = [0.0; 4];
        s
    }

    #[test]
    fn a_positive_force_moves_the_cart_and_the_pendulum_positive() {
        let s = rest();
        let mut rig = SimRig::new(&s);
        for k in 0..100 {
            rig.read(k);
            rig.write(k, 1.0);
        }
        let r = rig.read(100);
        // 0.1 s of 1 N from rest: x3 ~ b2 u t^2 / 2 = 4/(3 (4/3 0.8 - 0.188)) 0.005 = 0.0076 m.
        assert!((r.x[2] - 0.0076).abs() < 0.0005, "{:?}", r.x);
        assert!(r.x[3] > 0.0 && r.x[0] > 0.0 && r.x[1] > 0.0, "{:?}", r.x);
        assert_eq!(r.force, 1.0);
    }

    #[test]
    fn a_later_read_integrates_up_to_it_holding_the_force() {
        let s = rest();
        let (mut a, mut b) = (SimRig::new(&s), SimRig::new(&s));
        a.write(0, 2.0);
        for k in 1..10 {
            a.read(k);
            a.write(k, 2.0);
        }
        b.write(0, 2.0);
        assert_eq!(a.read(10), b.read(10));
        assert_eq!(b.tick(), 10);
        // Never backwards.
        assert_eq!(b.read(3).x, a.read(10).x);
    }

    #[test]
    fn a_safe_stop_latches_zero_force() {
        let mut rig = SimRig::new(&rest());
        rig.write(0, 5.0);
        rig.safe_stop();
        rig.write(1, 5.0);
        assert_eq!(rig.read(2).force, 0.0);
        assert!(rig.stopped());
        assert_eq!(rig.faults(), RigFaults::SAFE_STATE);
        assert_eq!(rig.stats().writes, 2);
    }

    #[test]
    fn fault_names() {
        assert_eq!(RigFaults::NONE.names(), "none");
        assert_eq!(
            RigFaults::LINK_LOST.with(RigFaults::SENSOR).names(),
            "link_lost+sensor"
        );
        assert_eq!(RigFaults(1 << 20).names(), "0x100000");
    }
}
