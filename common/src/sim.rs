//! The plant side of the loop, tick by tick, and the in-process closed-loop
//! simulation built on it.
//!
//! [`PlantLoop`] is the one definition of what happens in a tick, above the
//! [`Rig`]: read the rig, check the reading with the safety supervisor, inject
//! noise, quantization and dropout, delay the measurement, accept the
//! controller's commands, delay them, apply the newest due command (holding
//! the last one otherwise), let the supervisor decide the force and write it to
//! the rig (which, simulated, integrates one RK4 step). The in-process
//! simulation and `plant-proc` in lockstep both drive this same type, which is
//! what makes their results bit-identical; `plant-proc` in real time drives it
//! too, with latencies in nanoseconds ([`Timebase::Nanos`]).
//!
//! In lockstep, latency is in whole ticks: a measurement sensed at tick j is
//! delivered at tick `j + Lm`; its command, produced then, arrives at
//! `j + Lm + Lc` and acts from that tick on.

use crate::control::{Controller, Gains, Output, Sample};
use crate::faults::{ALL_VALID, DelayLine, LatencyModel, Sensor};
use crate::metrics::{PaperIndexValues, PaperIndexes, RunStatValues, RunStats};
use crate::model::Plant;
use crate::params::{ChangeQueue, ChangeRecord, Outcome, ParamChange, late};
use crate::rig::{ModelTruth, RawReading, Reading, Rig, SimRig};
use crate::safety::{Supervisor, Trip};
use crate::scenario::Scenario;
use serde::Serialize;
use std::ops::ControlFlow;

/// A measurement as published by the plant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measured {
    /// Sequence number: the tick at which it was sensed.
    pub seq: u64,
    /// Plant time of sensing [ns].
    pub t_ns: u64,
    /// Perturbed channels.
    pub x: [f64; 4],
    /// Validity mask (bit i: channel i).
    pub valid: u32,
    /// Sequence numbers the plant left out on purpose just before this one: the ticks of a
    /// stall ([`PlantLoop::stall`]), which are never sensed. A gap counter credits them
    /// instead of counting them as lost (through [`skipped_total`](Self::skipped_total),
    /// `metrics::SeqGaps::push_declared`). 0 in lockstep.
    pub skipped: u64,
    /// The plant's running total of sequence numbers left out on purpose, up to this one (all
    /// its stalls so far, this one's `skipped` included). A gap counter credits the difference
    /// between the totals of two samples it received, so the ticks of a stall are skipped even
    /// when the measurement declaring them was lost on the way. 0 in lockstep.
    pub skipped_total: u64,
}

/// A force command as received by the plant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Sequence number of the measurement it answers.
    pub answers: u64,
    /// Saturated force [N].
    pub u: f64,
    /// The controller missed this cycle (an injected stall): the plant holds
    /// the last force and counts a missed cycle.
    pub missed: bool,
}

/// Everything the plant knows about one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickRecord {
    /// Tick index.
    pub tick: u64,
    /// Plant time [ns].
    pub t_ns: u64,
    /// True state at this tick.
    pub x: [f64; 4],
    /// True disturbances at this tick.
    pub n1: f64,
    /// See `n1`.
    pub n2: f64,
    /// The measurement sensed at this tick (before latency).
    pub sensed: Measured,
    /// Force applied from this tick to the next [N]: the force the rig reports applying
    /// ([`Rig::applied`]), which differs from the force written when the rig clamps or refuses
    /// a command, or when it is in its safe state; the force written when the rig did not say
    /// (then [`u_unreported`](Self::u_unreported)).
    pub u_applied: f64,
    /// The rig did not report the force it applied (in time): `u_applied` is the force written
    /// to it.
    pub u_unreported: bool,
    /// Measurement sequence number answered by the applied command, if any yet.
    pub command_seq: Option<u64>,
    /// Age of the applied force in ticks: this tick minus the tick its measurement was sensed.
    pub age_ticks: u64,
    /// Running count of missed cycles.
    pub missed_cycles: u64,
    /// A tick of a stall ([`PlantLoop::stall`]): not sensed, no command taken, the force held.
    pub stalled: bool,
    /// The safety supervisor had tripped by this tick (it is the trip's tick or a later one):
    /// the force is zero and the rig in its safe stop, so the tick is no longer the
    /// controller's and the [`Scorer`] leaves it out.
    pub tripped: bool,
    /// The rig's integers behind this tick's reading and the actuator value in effect from its
    /// write on ([`Rig::raw`], asked after the write), for a rig that reports counts; `None`
    /// for a model or an SI rig. A stalled tick writes nothing to the rig and repeats the last
    /// one, as its truth does for a rig without a model.
    pub raw: Option<RawReading>,
}

/// What the plant did across a stall ([`PlantLoop::stall`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StallRecord {
    /// The first stalled tick.
    pub first_tick: u64,
    /// Stalled ticks.
    pub ticks: u64,
    /// The force held over the stall [N]: the last one applied before it (as the rig reported
    /// it).
    pub held_u: f64,
    /// True state at the first stalled tick.
    pub x_first: [f64; 4],
    /// True state at the last stalled tick.
    pub x_last: [f64; 4],
}

/// The unit of the delivery times in a [`PlantLoop`]: how latency becomes a due time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timebase {
    /// Lockstep (and `simulate`): `now` is the tick index, latencies are rounded to whole ticks.
    Ticks,
    /// Real time: `now` is a `CLOCK_MONOTONIC` reading [ns], latencies are applied in
    /// nanoseconds.
    Nanos,
}

/// The plant side of the loop, above a [`Rig`]: the one definition of a tick for every rig and
/// both clocks.
///
/// Per tick, in this order: [`sense_at`](Self::sense_at) (apply the safety changes due,
/// [`schedule`](Self::schedule); read the rig, check the reading with
/// the supervisor, inject noise, quantization and dropout, queue the measurement behind its
/// latency), [`deliver_at`](Self::deliver_at) until `None` (the measurements due for the
/// controller now), [`submit_at`](Self::submit_at) for each command as it arrives (queued behind
/// the command latency), and [`finish_tick_at`](Self::finish_tick_at) (apply the newest due
/// command or hold the last one, let the supervisor decide the force, write it to the rig).
/// `now` is in the loop's [`Timebase`]; the methods without `_at` are the lockstep ones, with
/// `now` = the tick.
#[derive(Debug, Clone)]
pub struct PlantLoop<R: Rig = SimRig> {
    rig: R,
    supervisor: Supervisor,
    timebase: Timebase,
    tick: u64,
    steps: u64,
    tick_ns: u64,
    /// Ticks the run goes on after a trip's tick ([`Safety::trip_tail_ticks`]).
    trip_tail: Option<u64>,
    sensor: Sensor,
    meas_latency: LatencyModel,
    cmd_latency: LatencyModel,
    meas_line: DelayLine<Measured>,
    cmd_line: DelayLine<Command>,
    truth: ModelTruth,
    reading: Reading,
    sensed: Measured,
    applied: Option<Command>,
    u: f64,
    /// The force last written to the rig [N].
    written: f64,
    /// The force the rig reported applying from the last write on, if it said so
    /// ([`Rig::applied`]): what its amplifier holds across a stall.
    reported: Option<f64>,
    /// The rig's counts after the last write ([`Rig::raw`]).
    raw: Option<RawReading>,
    /// Ticks stalled since the last sensed measurement (declared by the next one).
    skipped: u64,
    /// Ticks stalled since the start ([`Measured::skipped_total`]).
    skipped_total: u64,
    missed: u64,
    stopped: bool,
    /// Changes of the safety limits waiting for their tick.
    changes: ChangeQueue,
    /// Changes applied or refused since the last [`take_changes`](PlantLoop::take_changes).
    changed: Vec<ChangeRecord>,
}

impl SimRig {
    /// The plant of a validated scenario, at rest in its initial state at tick 0. Defined here,
    /// where scenarios meet rigs, so that `rig` does not depend on `scenario`.
    pub fn new(s: &Scenario) -> Self {
        let plant = Plant {
            params: s.plant,
            disturbance: s.plant_disturbance(),
        };
        Self::from_parts(plant, s.initial_state, s.tick_ns())
    }
}

impl PlantLoop<SimRig> {
    /// The simulated cart-pole of a validated scenario at tick 0, in lockstep.
    pub fn new(s: &Scenario) -> Self {
        Self::with_rig(s, SimRig::new(s), Timebase::Ticks)
    }
}

impl<R: Rig> PlantLoop<R> {
    /// The loop of a validated scenario around `rig`, at tick 0.
    pub fn with_rig(s: &Scenario, rig: R, timebase: Timebase) -> Self {
        let reported = rig.applied();
        Self {
            rig,
            supervisor: Supervisor::new(s.safety, s.tick_ns()),
            timebase,
            tick: 0,
            steps: s.steps(),
            tick_ns: s.tick_ns(),
            trip_tail: s.safety.trip_tail_ticks(s.tick_ns()),
            sensor: Sensor::new(&s.faults, s.seed),
            meas_latency: LatencyModel::measurement(&s.faults, s.seed),
            cmd_latency: LatencyModel::command(&s.faults, s.seed),
            meas_line: DelayLine::default(),
            cmd_line: DelayLine::default(),
            truth: ModelTruth {
                x: s.initial_state,
                n1: 0.0,
                n2: 0.0,
            },
            reading: Reading::MISSING,
            sensed: Measured::default(),
            applied: None,
            u: 0.0,
            written: 0.0,
            reported,
            raw: None,
            skipped: 0,
            skipped_total: 0,
            missed: 0,
            stopped: false,
            changes: ChangeQueue::default(),
            changed: Vec::new(),
        }
    }

    /// The current tick.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The scenario's last tick (samples are taken at `0..=steps` unless a trip ends the run
    /// before, see [`last_tick`](Self::last_tick)).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The last tick the run will finish: the scenario's last, or, once the supervisor has
    /// tripped, the trip's tick plus its tail ([`Safety::trip_tail`]) if that comes first
    /// (unless [`Safety::continue_after_trip`]).
    pub fn last_tick(&self) -> u64 {
        match (self.supervisor.trip(), self.trip_tail) {
            (Some(t), Some(tail)) => self.steps.min(t.tick.saturating_add(tail)),
            _ => self.steps,
        }
    }

    /// Whether a trip ended the run before the scenario's last tick.
    pub fn ended_by_trip(&self) -> bool {
        self.done() && self.last_tick() < self.steps
    }

    /// Plant time of the current tick [ns].
    pub fn t_ns(&self) -> u64 {
        self.tick * self.tick_ns
    }

    /// Whether the run is over (its [`last_tick`](Self::last_tick) has been finished).
    pub fn done(&self) -> bool {
        self.tick > self.last_tick()
    }

    /// The rig.
    pub fn rig(&self) -> &R {
        &self.rig
    }

    /// What the rig read at the last [`sense_at`](Self::sense_at), before any injected fault.
    pub fn last_reading(&self) -> Reading {
        self.reading
    }

    /// The supervisor's latched trip, if it tripped.
    pub fn trip(&self) -> Option<Trip> {
        self.supervisor.trip()
    }

    /// The safety settings in force.
    pub fn safety(&self) -> &crate::safety::Safety {
        self.supervisor.settings()
    }

    /// Takes a change of a live safety limit (`crate::params`, [`Safety::tightened`]) to apply
    /// before its tick is sensed. A change whose tick has been sensed already is refused at once
    /// (as a record for [`take_changes`](Self::take_changes)).
    ///
    /// [`Safety::tightened`]: crate::safety::Safety::tightened
    pub fn schedule(&mut self, c: ParamChange) {
        let passed = self.changes.passed();
        if let Err(c) = self.changes.push(c) {
            let why = late(&c, passed);
            let r = self.limit_refused(c, why);
            self.changed.push(r);
        }
    }

    /// The changes applied or refused since the last call, in order: each becomes an event.
    pub fn take_changes(&mut self) -> Vec<ChangeRecord> {
        std::mem::take(&mut self.changed)
    }

    fn limit_refused(&self, c: ParamChange, why: String) -> ChangeRecord {
        let old = self.safety().param(&c.name).unwrap_or(f64::NAN);
        ChangeRecord::of(c, old, Outcome::Refused(why))
    }

    /// Applies the changes due at the current tick, before it is sensed.
    fn apply_changes(&mut self) {
        for c in self.changes.due(self.tick) {
            let r = match self.safety().tightened(&c.name, c.value) {
                Ok(cfg) => {
                    let old = self.safety().param(&c.name).unwrap_or(f64::NAN);
                    self.supervisor.retune(cfg);
                    ChangeRecord::of(c, old, Outcome::Applied)
                }
                Err(e) => {
                    let why = e.to_string();
                    self.limit_refused(c, why)
                }
            };
            self.changed.push(r);
        }
    }

    /// Senses the current tick (lockstep). Call once per tick, first.
    pub fn sense(&mut self) -> Measured {
        self.sense_at(self.tick)
    }

    /// Applies the safety changes due at this tick ([`schedule`](Self::schedule)), reads the rig
    /// at the current tick, checks the reading with the supervisor, perturbs it
    /// (noise, quantization, dropout; a channel the rig marked invalid stays invalid) and queues
    /// the measurement on the measurement link, due `now` plus its latency. Call once per tick,
    /// first.
    pub fn sense_at(&mut self, now: u64) -> Measured {
        self.apply_changes();
        let r = self.rig.read(self.tick);
        self.truth = self.rig.truth().unwrap_or(ModelTruth {
            x: r.x,
            n1: f64::NAN,
            n2: f64::NAN,
        });
        self.supervisor.check_reading(self.tick, &r);
        self.reading = r;
        let (x, valid) = self.sensor.sense(&r.x);
        let m = Measured {
            seq: self.tick,
            t_ns: self.t_ns(),
            x,
            valid: valid & r.valid,
            skipped: std::mem::take(&mut self.skipped),
            skipped_total: self.skipped_total,
        };
        let due = self.due(now, Link::Measurement);
        self.meas_line.push(due, m);
        self.sensed = m;
        m
    }

    /// The next measurement due for delivery to the controller at this tick (lockstep).
    pub fn deliver(&mut self) -> Option<Measured> {
        self.deliver_at(self.tick)
    }

    /// The next measurement due at `now`, in order.
    pub fn deliver_at(&mut self, now: u64) -> Option<Measured> {
        self.meas_line.pop_due(now)
    }

    /// When the next measurement is due, if one is in flight (to sleep until then).
    pub fn next_delivery(&self) -> Option<u64> {
        self.meas_line.next_due()
    }

    /// Hands the plant the controller's answer to a delivered measurement (lockstep).
    pub fn submit(&mut self, c: Command) {
        self.submit_at(c, self.tick);
    }

    /// Hands the plant a command received at `now`; it is due `now` plus its latency.
    pub fn submit_at(&mut self, c: Command, now: u64) {
        let due = self.due(now, Link::Command);
        self.cmd_line.push(due, c);
    }

    /// The controller is gone: the supervisor trips at the tick finished next.
    pub fn controller_lost(&mut self) {
        self.supervisor.controller_lost(self.tick);
    }

    /// Finishes the current tick (lockstep).
    pub fn finish_tick(&mut self) -> TickRecord {
        self.finish_tick_at(self.tick)
    }

    /// Applies the newest command due at `now` (or holds the last), lets the supervisor decide
    /// the force, writes it to the rig, records the tick and moves to the next one.
    pub fn finish_tick_at(&mut self, now: u64) -> TickRecord {
        let mut fresh = false;
        while let Some(c) = self.cmd_line.pop_due(now) {
            if c.missed {
                continue;
            }
            fresh = true;
            self.u = c.u;
            self.applied = Some(c);
        }
        // A cycle is missed when a command was expected by now and none came:
        // expected once the first command has arrived, i.e. a hold after start-up.
        if !fresh && self.applied.is_some() {
            self.missed += 1;
        }
        self.supervisor.check_faults(self.tick, self.rig.faults());
        let u = self.supervisor.force(self.tick, self.u, fresh);
        self.rig.write(self.tick, u);
        self.written = u;
        self.reported = self.rig.applied();
        self.raw = self.rig.raw();
        if self.supervisor.tripped() && !self.stopped {
            self.rig.safe_stop();
            self.stopped = true;
        }
        let rec = self.record(self.sensed, false);
        self.tick += 1;
        rec
    }

    /// The force the rig applies from the last write on, as it reported it, or the force
    /// written when it did not say.
    fn u_in_effect(&self) -> f64 {
        self.reported.unwrap_or(self.written)
    }

    /// The record of the current tick: its truth, the force in effect from the last write, the
    /// command applied and the counts so far, with what it `sensed` and whether it was
    /// `stalled`.
    fn record(&self, sensed: Measured, stalled: bool) -> TickRecord {
        TickRecord {
            tick: self.tick,
            t_ns: self.t_ns(),
            x: self.truth.x,
            n1: self.truth.n1,
            n2: self.truth.n2,
            sensed,
            u_applied: self.u_in_effect(),
            u_unreported: self.reported.is_none(),
            command_seq: self.applied.map(|c| c.answers),
            age_ticks: self.applied.map_or(0, |c| self.tick - c.answers),
            missed_cycles: self.missed,
            stalled,
            tripped: self.supervisor.tripped(),
            raw: self.raw,
        }
    }

    /// Passes `n` ticks (at most those left) as a stall: the computer did not run them (the
    /// real-time plant woke more than a period late for each), while the rig went on moving
    /// with its amplifier holding the last force. For each stalled tick, in order: a rig with
    /// a model (the simulated one) is read at that tick, which integrates it there with the
    /// held force (the same fixed-step RK4, tick by tick); a rig without one (a driver over a
    /// wire) is not read, and its truth repeats the last one. A modelled rig that gives no
    /// reading for a stalled tick (the emulator over a dead link) is not read again in this
    /// stall: each such read waits out the driver's reply timeout, and a stall that waited for
    /// every tick took longer than its ticks, so that the plant fell into stall after stall and
    /// never ran its supervisor again (seen: a killed emulator under load, 5780 ticks stalled
    /// and no `link_lost` trip). Nothing is sensed, no command is
    /// taken, the supervisor does not run (it checks the first reading after the stall), a
    /// missed cycle is counted once commands are expected, and `each` gets the tick's record
    /// (flagged [`TickRecord::stalled`]). The next measurement sensed declares the stalled
    /// ticks as skipped ([`Measured::skipped`]).
    ///
    /// # Errors
    /// The first error of `each`; the ticks before it are passed.
    pub fn stall<E>(
        &mut self,
        n: u64,
        mut each: impl FnMut(&TickRecord) -> Result<(), E>,
    ) -> Result<StallRecord, E> {
        let n = n.min((self.last_tick() + 1).saturating_sub(self.tick));
        let mut out = StallRecord {
            first_tick: self.tick,
            ticks: 0,
            held_u: self.u_in_effect(),
            x_first: self.truth.x,
            x_last: self.truth.x,
        };
        let mut modelled = self.rig.truth().is_some();
        for i in 0..n {
            if modelled {
                self.reading = self.rig.read(self.tick);
                if let Some(t) = self.rig.truth() {
                    self.truth = t;
                }
                modelled = self.reading.valid != 0;
            }
            if i == 0 {
                out.x_first = self.truth.x;
            }
            out.x_last = self.truth.x;
            if self.applied.is_some() {
                self.missed += 1;
            }
            let nothing = Measured {
                seq: self.tick,
                t_ns: self.t_ns(),
                ..Measured::default()
            };
            let rec = self.record(nothing, true);
            self.tick += 1;
            self.skipped += 1;
            self.skipped_total += 1;
            out.ticks += 1;
            each(&rec)?;
        }
        Ok(out)
    }

    /// Whether the rig has had its safe stop (from a trip, or from [`shut_down`](Self::shut_down)).
    pub fn safe_stopped(&self) -> bool {
        self.stopped
    }

    /// Leaves the rig safe at the end of a run, whatever ended it: zero force, safe stop.
    pub fn shut_down(&mut self) {
        if !self.stopped {
            self.rig.write(self.tick, 0.0);
            self.rig.safe_stop();
            self.stopped = true;
        }
    }

    fn due(&mut self, now: u64, link: Link) -> u64 {
        let model = match link {
            Link::Measurement => &mut self.meas_latency,
            Link::Command => &mut self.cmd_latency,
        };
        match self.timebase {
            Timebase::Ticks => now + model.draw_samples(self.tick_ns),
            Timebase::Nanos => now + (model.draw_us() * 1e3).round() as u64,
        }
    }
}

/// The two delayed links of a [`PlantLoop`].
#[derive(Debug, Clone, Copy)]
enum Link {
    Measurement,
    Command,
}

/// Holds the last valid value of each channel for the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorHold {
    last: [f64; 4],
}

impl SensorHold {
    /// Starts from `initial` (used until a channel is first valid).
    pub fn new(initial: [f64; 4]) -> Self {
        Self { last: initial }
    }

    /// The controller's sample: valid channels as measured, invalid ones held.
    pub fn apply(&mut self, m: &Measured) -> Sample {
        for i in 0..4 {
            if m.valid & (1 << i) != 0 {
                self.last[i] = m.x[i];
            }
        }
        Sample {
            t_ns: m.t_ns,
            x: self.last,
        }
    }
}

/// The controller side of one measurement: take the gain changes due, hold invalid channels,
/// update. Shared by the simulation, `controller-proc` and the replay.
pub struct ControllerLoop {
    controller: Box<dyn Controller>,
    hold: SensorHold,
    gains: Gains,
    changes: ChangeQueue,
}

impl ControllerLoop {
    /// A controller for a validated scenario, built on its model of the
    /// plant ([`Scenario::controller_params`]). Invalid channels before the
    /// first valid one read as zero.
    pub fn new(s: &Scenario) -> Self {
        Self {
            controller: s.controller.build(s.controller_params(), s.readings),
            hold: SensorHold::new([0.0; 4]),
            gains: s.controller,
            changes: ChangeQueue::default(),
        }
    }

    /// The gains in force.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// Takes a change of a gain (`crate::params`) to apply before the first measurement sensed
    /// at its tick or later is answered. A change whose tick has passed (a measurement of that
    /// tick or a later one was answered) is refused at once: its record is returned.
    pub fn schedule(&mut self, c: ParamChange) -> Option<ChangeRecord> {
        let passed = self.changes.passed();
        self.changes.push(c).err().map(|c| {
            let why = late(&c, passed);
            self.refused(c, why)
        })
    }

    fn refused(&self, c: ParamChange, why: String) -> ChangeRecord {
        let old = self.gains.param(&c.name).unwrap_or(f64::NAN);
        ChangeRecord::of(c, old, Outcome::Refused(why))
    }

    /// Answers one measurement.
    pub fn answer(&mut self, m: &Measured) -> Output {
        self.answer_logged(m, |_| {})
    }

    /// Answers one measurement, first applying the gain changes due at its tick (in order,
    /// each validated with the gains then in force, [`Gains::with_param`]), each handed to
    /// `log` as applied or refused. The controller keeps its state across a change
    /// ([`Controller::retune`]).
    pub fn answer_logged(&mut self, m: &Measured, mut log: impl FnMut(ChangeRecord)) -> Output {
        for c in self.changes.due(m.seq) {
            log(self.apply(c));
        }
        let y = self.hold.apply(m);
        self.controller.update(&y)
    }

    fn apply(&mut self, c: ParamChange) -> ChangeRecord {
        match self.gains.with_param(&c.name, c.value) {
            Ok(g) => {
                let old = self.gains.param(&c.name).unwrap_or(f64::NAN);
                self.controller.retune(&g);
                self.gains = g;
                ChangeRecord::of(c, old, Outcome::Applied)
            }
            Err(e) => {
                let why = e.to_string();
                self.refused(c, why)
            }
        }
    }

    /// Eq-24 guard activations so far.
    pub fn guard_activations(&self) -> u64 {
        self.controller.guard_activations()
    }
}

/// One tick of a closed-loop run, for observers of the simulation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    /// The plant's record.
    pub plant: TickRecord,
    /// The controller output of the newest measurement answered this tick, if any.
    pub output: Option<Output>,
}

/// The summary of a closed-loop run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunSummary {
    /// Indexes at 1 ms and 100 ms.
    pub indexes: PaperIndexValues,
    /// Stability, peaks, settling.
    pub stats: RunStatValues,
    /// Eq-24 singularity-guard activations.
    pub guard_activations: u64,
    /// Missed cycles counted by the plant.
    pub missed_cycles: u64,
    /// Ticks simulated (samples = ticks + 1).
    pub steps: u64,
    /// The safety supervisor's trip, if it tripped.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trip: Option<Trip>,
    /// The first tick left out of `indexes`, and the last in `stats` (its state is what the
    /// controller's forces brought about): the supervisor had tripped at it
    /// ([`TickRecord::tripped`]), and from it on the force is zero and the pendulum the rig's,
    /// not the controller's. `None`: every tick is in them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cut_at_tick: Option<u64>,
}

/// Folds tick records into indexes and statistics. The monitor uses it on
/// recorded truth, the simulation on its own ticks.
#[derive(Debug, Clone, Copy)]
pub struct Scorer {
    indexes: PaperIndexes,
    stats: RunStats,
    missed: u64,
    steps: u64,
    cut_at_tick: Option<u64>,
}

impl Scorer {
    /// The late window of the text's "50-100 s" errors opens at half the run.
    pub fn new(s: &Scenario) -> Self {
        Self {
            indexes: PaperIndexes::new(s.tick_ns(), s.duration_s / 2.0),
            stats: RunStats::new(s.tick_ns() as f64 * 1e-9, s.fall_angle_deg.to_radians()),
            missed: 0,
            steps: 0,
            cut_at_tick: None,
        }
    }

    /// Folds in one tick. The indexes and statistics stop at the first tick of a trip
    /// ([`TickRecord::tripped`]): they never mix a controlled run with the falling one after it.
    /// The trip's own tick is in the statistics with its state, which the controller's forces
    /// brought about (a `fallen` trip's angle is the fall), and out of the indexes, whose force
    /// at it is the supervisor's zero.
    pub fn push(&mut self, r: &TickRecord) {
        self.missed = r.missed_cycles;
        self.steps = r.tick;
        if self.cut_at_tick.is_some() {
            return;
        }
        let (e1, e3) = (r.x[0], r.x[2]);
        self.stats.push(r.t_ns as f64 * 1e-9, e1, e3, r.u_applied);
        if r.tripped {
            self.cut_at_tick = Some(r.tick);
            return;
        }
        self.indexes.push(r.tick, e1, e3, r.u_applied);
    }

    /// Whether the pendulum has fallen.
    pub fn fell(&self) -> bool {
        self.stats.fell()
    }

    /// The summary so far.
    pub fn summary(&self, guard_activations: u64) -> RunSummary {
        RunSummary {
            indexes: self.indexes.values(),
            stats: self.stats.values(),
            guard_activations,
            missed_cycles: self.missed,
            steps: self.steps,
            trip: None,
            cut_at_tick: self.cut_at_tick,
        }
    }
}

/// Runs a validated scenario in process, calling `observe` once per tick.
/// Deterministic: the same scenario gives bit-identical results. An injected stall
/// ([`Stall`](crate::faults::Stall)) withholds forces exactly as it does in lockstep.
pub fn simulate(s: &Scenario, mut observe: impl FnMut(&Step)) -> RunSummary {
    simulate_until(s, |step| {
        observe(step);
        ControlFlow::Continue(())
    })
}

/// [`simulate`], stopped early when `observe` breaks (the tuner stops a run
/// once the pendulum has fallen). The summary covers the ticks run; its
/// `steps` is the last of them.
pub fn simulate_until(s: &Scenario, observe: impl FnMut(&Step) -> ControlFlow<()>) -> RunSummary {
    simulate_observed(s, |_, _| {}, observe)
}

/// [`simulate_until`], also handing `answered` every measurement the
/// controller answers with its output, in order (a tick can answer several,
/// or none, when the latency jitters): what `controller-proc` publishes as
/// telemetry.
pub fn simulate_observed(
    s: &Scenario,
    mut answered: impl FnMut(&Measured, &Output),
    mut observe: impl FnMut(&Step) -> ControlFlow<()>,
) -> RunSummary {
    let mut plant = PlantLoop::new(s);
    let mut ctrl = ControllerLoop::new(s);
    let mut score = Scorer::new(s);
    let stall = s.faults.stall;
    while !plant.done() {
        plant.sense();
        let mut output = None;
        while let Some(m) = plant.deliver() {
            let out = ctrl.answer(&m);
            answered(&m, &out);
            plant.submit(Command {
                answers: m.seq,
                u: out.u,
                // A stall withholds the force, as in lockstep; the controller still updated.
                missed: stall.is_some_and(|st| st.withholds(m.seq)),
            });
            output = Some(out);
        }
        let rec = plant.finish_tick();
        score.push(&rec);
        if observe(&Step { plant: rec, output }).is_break() {
            break;
        }
    }
    RunSummary {
        trip: plant.trip(),
        ..score.summary(ctrl.guard_activations())
    }
}

/// Whether `valid` marks every channel valid.
pub fn all_valid(valid: u32) -> bool {
    valid & ALL_VALID == ALL_VALID
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerKind;
    use crate::faults::Stall;
    use crate::rig::RigFaults;

    /// A simulated rig that answers reads up to `dies_at` and none after, as the emulator
    /// over a link that died, counting its reads.
    struct DyingRig {
        sim: SimRig,
        dies_at: u64,
        reads: u64,
    }

    impl Rig for DyingRig {
        fn read(&mut self, tick: u64) -> Reading {
            self.reads += 1;
            if tick < self.dies_at {
                self.sim.read(tick)
            } else {
                Reading::MISSING
            }
        }
        fn write(&mut self, tick: u64, u: f64) {
            self.sim.write(tick, u);
        }
        fn faults(&self) -> RigFaults {
            self.sim.faults()
        }
        fn safe_stop(&mut self) {
            self.sim.safe_stop();
        }
        fn truth(&self) -> Option<ModelTruth> {
            self.sim.truth()
        }
    }

    fn k1_at(tick: u64, value: f64) -> ParamChange {
        ParamChange {
            seq: 0,
            tick,
            name: "k1".to_owned(),
            value,
        }
    }

    /// A gain changed at tick 1000 leaves every answer before it bit for bit as it was, and
    /// changes the force from its tick on; the LESO's estimates and the integrals carry over
    /// (the estimates at the tick are those of the unchanged run, not a fresh observer's).
    #[test]
    #[allow(clippy::float_cmp)] // bit-identical by construction
    fn a_gain_change_keeps_the_observer_and_changes_the_force_from_its_tick() {
        let s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
        let mut measured = Vec::new();
        let mut probe = s.clone();
        probe.duration_s = 1.5;
        simulate_observed(
            &probe,
            |m, _| measured.push(*m),
            |_| ControlFlow::Continue(()),
        );
        let mut plain = ControllerLoop::new(&s);
        let mut tuned = ControllerLoop::new(&s);
        assert!(tuned.schedule(k1_at(1000, 2.5)).is_none());
        let mut fresh_gains = s.clone();
        fresh_gains.controller = s.controller.with_param("k1", 2.5).unwrap();
        let mut fresh = ControllerLoop::new(&fresh_gains);
        let mut log = Vec::new();
        for m in &measured {
            let a = plain.answer(m);
            let b = tuned.answer_logged(m, |r| log.push((m.seq, r)));
            let c = fresh.answer(m);
            if m.seq < 1000 {
                assert_eq!(a.u.to_bits(), b.u.to_bits(), "seq {}", m.seq);
            } else if m.seq == 1000 {
                assert_ne!(a.u, b.u, "the force changes at the tick");
                // The observer was not reset: its estimates are the unchanged run's...
                assert_eq!(a.telemetry.x_hat, b.telemetry.x_hat);
                assert_eq!(a.telemetry.n1_hat, b.telemetry.n1_hat);
                assert_ne!(b.telemetry.n1_hat, 0.0);
                // ...and the integral of sig(s1)^r2 too: sigma1 - s1 is gamma2 times it.
                let integral = |o: &Output| o.telemetry.sigma1 - o.telemetry.s1;
                assert_eq!(integral(&a), integral(&b));
                // A controller that ran with k1 = 2.5 from the start is elsewhere.
                assert_ne!(c.telemetry.n1_hat, b.telemetry.n1_hat);
            }
        }
        assert_eq!(tuned.gains().param("k1"), Some(2.5));
        assert_eq!(log.len(), 1);
        let (seq, r) = &log[0];
        assert_eq!((*seq, r.tick, r.old, r.new), (1000, 1000, 2.0, 2.5));
        assert!(r.applied());
        // Its tick has passed now: refused, and the gains stay.
        let late = tuned.schedule(k1_at(1200, 3.0)).unwrap();
        assert_eq!(
            late.outcome,
            Outcome::Refused("tick 1200 had passed (at 1500)".to_owned())
        );
        assert_eq!((late.old, late.new), (2.5, 3.0));
        // A value that breaks a rule is refused at its tick, naming the field.
        let mut bad = ControllerLoop::new(&s);
        bad.schedule(ParamChange {
            name: "r2".to_owned(),
            value: 1.5,
            ..k1_at(3, 0.0)
        });
        let mut refused = Vec::new();
        for m in &measured[..5] {
            bad.answer_logged(m, |r| refused.push(r));
        }
        assert_eq!(
            refused[0].outcome,
            Outcome::Refused("r2 = 1.5: must satisfy 0 < r < 1".to_owned())
        );
        assert_eq!(bad.gains(), &s.controller);
    }

    /// A safety limit tightened at tick 500 is in force from that tick: a force limit below
    /// the commands trips the supervisor exactly there.
    #[test]
    #[allow(clippy::float_cmp)] // limits copied in and out
    fn a_tightened_limit_is_checked_from_its_tick() {
        let mut s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
        s.duration_s = 1.0;
        let mut plant = PlantLoop::new(&s);
        let mut ctrl = ControllerLoop::new(&s);
        plant.schedule(ParamChange {
            seq: 0,
            tick: 500,
            name: "force_limit".to_owned(),
            value: 1e-3,
        });
        let mut changed = Vec::new();
        while !plant.done() {
            plant.sense();
            changed.extend(plant.take_changes());
            while let Some(m) = plant.deliver() {
                let out = ctrl.answer(&m);
                plant.submit(Command {
                    answers: m.seq,
                    u: out.u,
                    missed: false,
                });
            }
            plant.finish_tick();
        }
        let trip = plant.trip().unwrap();
        assert_eq!(
            (trip.rule, trip.tick),
            (crate::safety::TripRule::Force, 500)
        );
        assert_eq!(changed.len(), 1);
        assert!(changed[0].applied());
        assert_eq!((changed[0].old, changed[0].new), (30.0, 1e-3));
        // A loosening is refused at its tick; a change for a tick sensed already at once.
        let mut plant = PlantLoop::new(&s);
        plant.schedule(ParamChange {
            seq: 1,
            tick: 0,
            name: "force_limit".to_owned(),
            value: 40.0,
        });
        plant.sense();
        plant.schedule(ParamChange {
            seq: 2,
            tick: 0,
            name: "watchdog".to_owned(),
            value: 50.0,
        });
        let r = plant.take_changes();
        assert!(matches!(&r[0].outcome, Outcome::Refused(w) if w.contains("loosens")));
        assert_eq!(
            r[1].outcome,
            Outcome::Refused("tick 0 had passed (at 0)".to_owned())
        );
        assert_eq!(plant.safety().force_limit_n, 30.0);
    }

    #[test]
    fn a_stall_reads_a_modelled_rig_that_gives_no_reading_once_not_for_every_tick() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let rig = DyingRig {
            sim: SimRig::new(&s),
            dies_at: 10,
            reads: 0,
        };
        let mut p = PlantLoop::with_rig(&s, rig, Timebase::Ticks);
        let ok = |_: &TickRecord| Ok::<(), ()>(());
        // While the rig answers, every stalled tick is read (the model integrates each).
        p.stall(5, ok).unwrap();
        assert_eq!(p.rig.reads, 5);
        p.stall(4, ok).unwrap();
        assert_eq!(p.rig.reads, 9);
        // Tick 9 answers, tick 10 does not: the rest of that stall is not read. (Each read of
        // a dead link waits out the driver's reply timeout: 100 such reads took longer than
        // the 100 ticks, and the plant stalled again at once, for ever.)
        p.stall(100, ok).unwrap();
        assert_eq!(p.rig.reads, 11);
        // A later stall tries once more, and gives up again.
        p.stall(100, ok).unwrap();
        assert_eq!(p.rig.reads, 12);
        assert_eq!(p.tick(), 209);
    }

    #[test]
    fn a_trip_ends_the_run_its_tail_after_it_and_the_indexes_stop_at_the_trip() {
        let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        s.duration_s = 5.0;
        // Commands withheld for the default watchdog (100 ticks) from tick 2000: the last fresh
        // command answers 1999, and the watchdog zeroes the force from 2099 on.
        s.faults.stall = Some(crate::faults::Stall {
            at_seq: 2000,
            ticks: 100,
        });
        let mut ticks = 0;
        let ended = simulate(&s, |_| ticks += 1);
        let trip = ended.trip.expect("the watchdog trips");
        assert_eq!(
            (trip.rule, trip.tick),
            (crate::safety::TripRule::Watchdog, 2099)
        );
        // Its 1 s tail, then the end: ticks 0..=3099.
        assert_eq!((ended.steps, ticks), (3099, 3100));
        assert_eq!(ended.cut_at_tick, Some(2099));

        s.safety.trip_tail = std::time::Duration::from_millis(250);
        let short = simulate(&s, |_| {});
        assert_eq!(short.steps, 2349);

        s.safety.continue_after_trip = true;
        let mut tripped = Vec::new();
        let all = simulate(&s, |st| tripped.push(st.plant.tripped));
        assert_eq!(all.steps, 5000);
        // Every tick from the trip's on is flagged, none before.
        assert!(!tripped[..2099].iter().any(|&t| t) && tripped[2099..].iter().all(|&t| t));
        // The indexes and statistics stop at the trip: what the free swing after it does
        // (here 2.9 s of it against 1 s) changes none of them.
        assert_eq!(all.cut_at_tick, Some(2099));
        assert_eq!(all.indexes, ended.indexes);
        assert_eq!(all.stats, ended.stats);
        assert_eq!(all.indexes, short.indexes);
    }

    /// The evidence for [`crate::safety::DEFAULT_TRIP_TAIL`]: after a watchdog trip (commands
    /// withheld from 5 s on), the paper's pendulum passes the supervisor's 90 deg within the
    /// tail, so a tripped run's recording ends with the whole fall in it.
    #[test]
    fn the_default_trip_tail_holds_the_fall_that_follows_a_watchdog_trip() {
        let tail = crate::safety::DEFAULT_TRIP_TAIL.as_millis() as usize;
        for (case, falls_after) in [(1, 660), (2, 973)] {
            let mut s = Scenario::paper(case, ControllerKind::Hrntsmc).unwrap();
            s.duration_s = 8.0;
            s.faults.stall = Some(crate::faults::Stall {
                at_seq: 5000,
                ticks: 2000,
            });
            s.safety.continue_after_trip = true;
            let mut x1 = Vec::new();
            let run = simulate(&s, |st| x1.push(st.plant.x[0]));
            let trip = run.trip.expect("the watchdog trips").tick as usize;
            assert_eq!(trip, 5099, "case {case}");
            let fallen = (trip..x1.len())
                .find(|&k| x1[k].abs() > std::f64::consts::FRAC_PI_2)
                .expect("it falls");
            assert_eq!(
                fallen - trip,
                falls_after,
                "case {case}: ticks from the trip to 90 deg"
            );
            assert!(falls_after < tail);
        }
    }

    #[test]
    fn a_stall_in_the_scenario_gives_exactly_its_missed_cycles() {
        let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        s.duration_s = 3.0;
        // A watchdog longer than the stall: the force is held over all of it.
        s.safety.watchdog = std::time::Duration::from_millis(30);
        let plain = simulate(&s, |_| {});
        assert_eq!(plain.missed_cycles, 0);
        s.faults.stall = Some(Stall {
            at_seq: 1000,
            ticks: 25,
        });
        let mut held = 0;
        let mut last = None;
        let stalled = simulate(&s, |st| {
            if st.plant.command_seq == last && last.is_some() {
                held += 1;
            }
            last = st.plant.command_seq;
        });
        assert_eq!(stalled.missed_cycles, 25);
        assert_eq!(held, 25);
        // The forces differ only from the stall on.
        assert_ne!(stalled.indexes.eci.to_bits(), plain.indexes.eci.to_bits());
    }

    /// A stall passes its ticks with the held force on the same integrator: the truth of each
    /// stalled tick is that of the rig read tick by tick, nothing is sensed, every stalled tick
    /// is a missed cycle, and the next measurement declares them skipped.
    #[test]
    #[allow(clippy::float_cmp)] // bit-identical by construction: the same RK4 steps
    fn a_stall_holds_the_force_and_integrates_tick_by_tick() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let mut plant = PlantLoop::new(&s);
        let mut ctrl = ControllerLoop::new(&s);
        let mut last = TickRecord::default();
        for _ in 0..50 {
            plant.sense();
            while let Some(m) = plant.deliver() {
                let out = ctrl.answer(&m);
                plant.submit(Command {
                    answers: m.seq,
                    u: out.u,
                    missed: false,
                });
            }
            last = plant.finish_tick();
        }
        let before = last.u_applied;
        assert_ne!(before, 0.0);
        let missed = plant.missed;
        let mut reference = plant.rig().clone();
        let mut records = Vec::new();
        let st = plant
            .stall(30, |r| {
                records.push(*r);
                Ok::<_, ()>(())
            })
            .unwrap();
        assert_eq!((st.first_tick, st.ticks, st.held_u), (50, 30, before));
        assert_eq!(plant.tick(), 80);
        assert_eq!(plant.missed, missed + 30);
        for (r, k) in records.iter().zip(50..) {
            reference.read(k);
            let t = reference.truth().unwrap();
            assert_eq!((r.tick, r.stalled, r.u_applied), (k, true, before));
            assert_eq!(r.x, t.x, "tick {k}");
            assert_eq!(r.sensed.valid, 0);
        }
        assert_eq!(records.len(), 30);
        assert_eq!((st.x_first, st.x_last), (records[0].x, records[29].x));
        // The force was held: the rig moved on (it is not frozen).
        assert_ne!(st.x_first, st.x_last);
        let m = plant.sense();
        assert_eq!((m.seq, m.skipped, m.skipped_total), (80, 30, 30));
        plant.finish_tick();
        let m = plant.sense();
        assert_eq!(m.skipped, 0, "declared once");
        assert_eq!(m.skipped_total, 30, "and carried in the running total");
        // A stall longer than the run passes only the ticks left.
        let left = plant.steps() + 1 - plant.tick();
        plant.finish_tick();
        let st = plant.stall(u64::MAX, |_| Ok::<_, ()>(())).unwrap();
        assert_eq!(st.ticks, left - 1);
        assert!(plant.done());
    }

    /// A rig with a limit of its own (1 N), below the commands: it clamps them and says so, in
    /// its answer to the write and in its next reading. `said` = false: a rig that does not
    /// report what it applies.
    struct Clamping {
        model: SimRig,
        said: bool,
    }

    impl Rig for Clamping {
        fn read(&mut self, tick: u64) -> Reading {
            self.model.read(tick)
        }
        fn write(&mut self, tick: u64, u: f64) {
            self.model.write(tick, u.clamp(-1.0, 1.0));
        }
        fn faults(&self) -> crate::rig::RigFaults {
            self.model.faults()
        }
        fn safe_stop(&mut self) {
            self.model.safe_stop();
        }
        fn truth(&self) -> Option<crate::rig::ModelTruth> {
            self.model.truth()
        }
        fn applied(&self) -> Option<f64> {
            self.said.then(|| self.model.applied()).flatten()
        }
    }

    /// The record's force is the one the rig applied, as it reported it, not the one written:
    /// 2 N written to a rig that clamps at 1 N is recorded as 1 N, which its next reading also
    /// reports; a rig that does not say has the force written recorded, flagged.
    #[test]
    #[allow(clippy::float_cmp)] // the rig's own number, copied
    fn the_recorded_force_is_the_one_the_rig_reports_applying() {
        let mut s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
        s.initial_state = [0.0; 4];
        for said in [true, false] {
            let rig = Clamping {
                model: SimRig::new(&s),
                said,
            };
            let mut plant = PlantLoop::with_rig(&s, rig, Timebase::Ticks);
            let mut records: Vec<TickRecord> = Vec::new();
            for k in 0..20 {
                plant.sense();
                if let Some(last) = records.last() {
                    // The reading of tick k reports the force applied since tick k - 1.
                    assert_eq!(plant.last_reading().force, 1.0, "tick {k}");
                    assert_eq!(last.u_applied, if said { 1.0 } else { 2.0 });
                    assert_eq!(last.u_unreported, !said);
                }
                while let Some(m) = plant.deliver() {
                    plant.submit(Command {
                        answers: m.seq,
                        u: 2.0,
                        missed: false,
                    });
                }
                records.push(plant.finish_tick());
            }
        }
    }

    /// A rig that reports counts: the model's readings, with the tick as every count, the force
    /// written in centinewtons as its actuator value and the tick in ms as its clock.
    struct Counting {
        model: SimRig,
        tick: u64,
        actuator: i32,
    }

    impl Rig for Counting {
        fn read(&mut self, tick: u64) -> Reading {
            self.tick = tick;
            self.model.read(tick)
        }
        fn write(&mut self, tick: u64, u: f64) {
            self.actuator = (u * 100.0).round() as i32;
            self.model.write(tick, u);
        }
        fn faults(&self) -> crate::rig::RigFaults {
            self.model.faults()
        }
        fn safe_stop(&mut self) {
            self.model.safe_stop();
        }
        fn raw(&self) -> Option<RawReading> {
            let k = self.tick as i32;
            Some(RawReading {
                counts: [k, -k, 2 * k, 0],
                valid: 0b0111,
                actuator: self.actuator,
                rig_us: (self.tick * 1000) as u32,
            })
        }
    }

    /// Each tick's record carries the counts the rig gave for that tick, with the actuator
    /// value of that tick's write (asked after it); a stalled tick repeats the last counts; a
    /// model gives none.
    #[test]
    fn a_counting_rigs_raw_reading_is_in_each_tick_record() {
        let mut s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
        s.initial_state = [0.0; 4];
        let rig = Counting {
            model: SimRig::new(&s),
            tick: 0,
            actuator: 0,
        };
        let mut plant = PlantLoop::with_rig(&s, rig, Timebase::Ticks);
        for k in 0..5_i32 {
            plant.sense();
            while let Some(m) = plant.deliver() {
                plant.submit(Command {
                    answers: m.seq,
                    u: 0.25,
                    missed: false,
                });
            }
            let rec = plant.finish_tick();
            let raw = rec.raw.expect("a counting rig gives counts");
            assert_eq!(raw.counts, [k, -k, 2 * k, 0]);
            assert_eq!(raw.valid, 0b0111);
            // 0.25 N * 100 = 25: each tick's command is due at once in lockstep.
            assert_eq!(raw.actuator, 25);
            assert_eq!(raw.rig_us, k as u32 * 1000);
        }
        let mut stalled = Vec::new();
        plant
            .stall(2, |r| {
                stalled.push(*r);
                Ok::<(), ()>(())
            })
            .unwrap();
        assert_eq!(stalled.len(), 2);
        assert!(
            stalled
                .iter()
                .all(|r| r.raw.unwrap().counts == [4, -4, 8, 0])
        );

        let mut model = PlantLoop::new(&s);
        model.sense();
        assert_eq!(model.finish_tick().raw, None);
    }
}
