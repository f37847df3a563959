//! The analysis of a run: one fold over its records, used live by `monitor run` (receive →
//! analysis → recorder) and offline by `monitor analyze` (file → analysis), so both give the
//! same numbers, bit for bit.
//!
//! [`RunAnalysis::push`] takes the records in the order they were received (which is the order
//! the recorder writes them, and so the order a reader returns them). It owns:
//! * the scorer of eqs 66-68 and the run statistics, from the plant's truth
//!   (`common::sim::Scorer`), up to a safety trip (the first truth flagged
//!   `PlantTruth::TRIPPED`; the LESO errors stop there too);
//! * the LESO errors, truth joined with telemetry on the measurement sequence number
//!   (`common::metrics::LesoErrors`);
//! * the timing quantiles, from the stamps in the records ([`crate::timing::samples`]);
//! * the sequence gaps per link (`common::metrics::SeqGaps`: what the monitor's subscribers
//!   count live is what a reader finds in the file);
//! * the missed cycles per cause (`common::round_trip`), from the running counts in the
//!   plant's truth (real time only);
//! * the singularity-guard activations, from the telemetry;
//! * every event, known kinds by name and unknown ones by number ([`events`]), and the safety
//!   supervisor's trips and the plant's stalls among them;
//! * the achieved rate, of the ticks released on time only: a tick of a stall
//!   (`PlantTruth::STALLED`) or released more than a period late does not count.
//!
//! [`RunAnalysis::analysis`] takes a snapshot at any time without ending the fold (a live status
//! line can show the quantiles so far); `crate::report::Report::build` turns a snapshot and the
//! run's provenance into `report.json`.

pub mod events;

use std::collections::BTreeMap;

use common::metrics::{LesoErrorValues, LesoErrors, SeqGaps};
use common::round_trip::{Cause, MissCounts};
use common::safety::TripRule;
use common::scenario::Scenario;
use common::sim::{RunSummary, Scorer, TickRecord};
use link::protocol::trip_of;
use serde::Serialize;

use crate::timing::{Histograms, Quantiles};
use events::{EventLog, EventSummary, ParamChangeLine, ParamLog, StallLog, StallSummary};
use link::Clock;
use record::{Record, Topic};

/// A window of plant time: only records whose plant time (`Record::t_ns`) lies in
/// `[from, to]` enter the fold.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Window {
    /// Start [s], inclusive; `None`: from the start.
    pub from_s: Option<f64>,
    /// End [s], inclusive; `None`: to the end.
    pub to_s: Option<f64>,
}

impl Window {
    /// Whether the window is the whole run.
    pub fn is_all(&self) -> bool {
        self.from_s.is_none() && self.to_s.is_none()
    }

    /// The window in plant nanoseconds.
    pub fn bounds_ns(&self) -> (u64, u64) {
        let ns = |s: f64| (s * 1e9).round() as u64;
        (self.from_s.map_or(0, ns), self.to_s.map_or(u64::MAX, ns))
    }
}

/// What the fold found so far; see [`RunAnalysis::analysis`].
#[derive(Debug, Clone)]
pub struct Analysis {
    /// Indexes and statistics from the truth.
    pub summary: RunSummary,
    /// LESO errors.
    pub leso: LesoErrorValues,
    /// Timing quantiles [us] by tag.
    pub timing: BTreeMap<&'static str, Quantiles>,
    /// Sequence accounting per link, by topic stem (`measurement`, …).
    pub links: BTreeMap<&'static str, SeqGaps>,
    /// Ticks released on time (a stalled tick, or one released more than a period late, is
    /// not) per second of the plant's stamps between the first and the last truth.
    pub achieved_rate_hz: f64,
    /// Ticks of the truth not released on time: stalled, or more than a period late.
    pub late_ticks: u64,
    /// The plant's stalls.
    pub stalls: StallSummary,
    /// Ticks from the first truth to the last, both included (0 without truth).
    pub ticks: u64,
    /// Telemetry samples with the singularity guard active.
    pub guard_activations: u64,
    /// Missed cycles per cause, by `Cause::name` (real time only; `None` in lockstep, whose
    /// ticks are not paced). They sum to `summary.missed_cycles`: the misses of the last truth
    /// still waiting for their answer (an interrupted run, a truth lost at the end) count as
    /// `unanswered`, for their answer never came within the records.
    pub missed_by_cause: Option<BTreeMap<&'static str, u64>>,
    /// The events.
    pub events: EventSummary,
    /// The safety trips the events announce: rule, tick, text (`link::protocol::trip_of`).
    pub trips: Vec<(TripRule, u64, String)>,
    /// The live parameter changes, applied or refused (`link::protocol::param_of`).
    pub param_changes: Vec<ParamChangeLine>,
    /// The window the fold was restricted to.
    pub window: Window,
    /// Records that entered the fold.
    pub records: u64,
    /// The sample links' gaps are counted in steps of this many sequence numbers (a decimated
    /// recording; 1 otherwise).
    pub seq_step: u64,
}

impl Analysis {
    /// Of the first `sent` samples of the sample link `stem` (numbered 0 up to `sent - 1` by
    /// their sender, as the commands, the telemetry and the truth are), how many came after the
    /// last one the fold saw: a tail no gap shows, which only the sender's (or the receiving
    /// peer's) own count reveals. In samples of the fold (kept samples, in a decimated file).
    /// `None` through a window, which cuts every link short on purpose.
    pub fn unseen_tail(&self, stem: &str, sent: u64) -> Option<u64> {
        if !self.window.is_all() {
            return None;
        }
        let seen = self.links.get(stem)?.expected_next().unwrap_or(0);
        Some(sent.div_ceil(self.seq_step.max(1)).saturating_sub(seen))
    }
}

/// The fold; see the module docs.
#[derive(Debug, Clone)]
pub struct RunAnalysis {
    clock: Clock,
    window: (u64, u64),
    window_s: Window,
    scorer: Scorer,
    leso: LesoErrors,
    timing: Histograms,
    links: [SeqGaps; Topic::ALL.len()],
    guard_activations: u64,
    missed_by_cause: MissCounts,
    events: EventLog,
    stalls: StallLog,
    tick_ns: u64,
    late_ticks: u64,
    trips: Vec<(TripRule, u64, String)>,
    params: ParamLog,
    first_truth_stamp: Option<u64>,
    last_truth_stamp: u64,
    first_tick: Option<u64>,
    last_tick: Option<u64>,
    records: u64,
    /// Sample links count gaps in units of this many sequence numbers (a decimated recording).
    seq_step: u64,
    /// The monitor ran on another host than the plant and the controller (`with_hosts`).
    across_hosts: bool,
    /// The monitor's receive times of the first and the last truth.
    first_truth_received: Option<u64>,
    last_truth_received: u64,
}

impl RunAnalysis {
    /// A fold for a run of the validated `scenario` under `clock`.
    ///
    /// # Panics
    /// Never in practice: the histograms' bounds are constants that hdrhistogram accepts.
    pub fn new(scenario: &Scenario, clock: Clock) -> Self {
        Self {
            clock,
            window: Window::default().bounds_ns(),
            window_s: Window::default(),
            scorer: Scorer::new(scenario),
            leso: LesoErrors::default(),
            timing: Histograms::new().expect("constant histogram bounds"),
            links: [SeqGaps::default(); Topic::ALL.len()],
            guard_activations: 0,
            missed_by_cause: MissCounts::default(),
            events: EventLog::default(),
            stalls: StallLog::new(scenario.tick_ns()),
            tick_ns: scenario.tick_ns(),
            late_ticks: 0,
            trips: Vec::new(),
            params: ParamLog::new(scenario.tick_ns()),
            first_truth_stamp: None,
            last_truth_stamp: 0,
            first_tick: None,
            last_tick: None,
            records: 0,
            seq_step: 1,
            across_hosts: false,
            first_truth_received: None,
            last_truth_received: 0,
        }
    }

    /// The same fold for a run whose monitor was on another host than its plant and
    /// controller (`monitor run --remote`): the timers that compare a sender's stamp with the
    /// monitor's receive time (`monitor_lag`) would compare two hosts' clocks, and are left
    /// out; every other timer is the rig box's alone (`crate::timing::crosses_hosts`).
    #[must_use]
    pub fn across_hosts(mut self, across: bool) -> Self {
        self.across_hosts = across;
        self
    }

    /// The same fold for a recording that keeps only the samples whose `seq` is a multiple of
    /// `n` on the four sample links (`--record decimate:N`): their gaps are counted in steps of
    /// `n`, so a missing kept sample is one lost and the decimation itself is none. Events are
    /// counted as they are.
    #[must_use]
    pub fn with_decimation(mut self, n: u64) -> Self {
        self.seq_step = n.max(1);
        self
    }

    /// The same fold restricted to `window` of plant time.
    #[must_use]
    pub fn with_window(mut self, window: Window) -> Self {
        self.window = window.bounds_ns();
        self.window_s = window;
        self
    }

    /// Folds in one record.
    pub fn push(&mut self, r: &Record) {
        self.push_timed(r, &crate::timing::samples(r, self.clock));
    }

    /// Folds in one record whose timing samples (`crate::timing::samples` of it, under this
    /// fold's clock) the caller has already taken, for the timing log.
    pub fn push_timed(&mut self, r: &Record, samples: &crate::timing::Samples) {
        let t = r.t_ns();
        if t < self.window.0 || t > self.window.1 {
            return;
        }
        self.records += 1;
        let gaps = &mut self.links[r.topic().index()];
        let seq = match r {
            Record::Event(..) => r.seq(),
            _ => r.seq() / self.seq_step,
        };
        if gaps.received == 0 && !self.window_s.is_all() {
            // Seen through a window, a link starts at its first sample in it.
            *gaps = SeqGaps::starting_at(seq);
        }
        if self.seq_step == 1 {
            gaps.push_declared(seq, r.skipped_total());
        } else {
            // A stall's declaration rides on the first measurement after it, which a decimated
            // file keeps only if its seq is a multiple of the step (a known limit, see
            // docs/offline-analysis.md).
            gaps.push(seq);
        }
        for (timer, ns) in samples.iter() {
            if !(self.across_hosts && crate::timing::crosses_hosts(timer)) {
                self.timing.record(timer, ns);
            }
        }
        match r {
            Record::Truth(truth, _) => {
                self.scorer.push(&TickRecord::from(truth));
                // The LESO's errors stop at a trip with the indexes: from it on the force it
                // is told of is not the one applied.
                if !truth.tripped() {
                    self.leso.truth(truth.seq, truth.n1, truth.n2);
                }
                self.first_truth_stamp.get_or_insert(truth.stamp_ns);
                self.last_truth_stamp = truth.stamp_ns;
                self.first_truth_received.get_or_insert(r.log_time_ns());
                self.last_truth_received = r.log_time_ns();
                self.first_tick.get_or_insert(truth.seq);
                self.last_tick = Some(truth.seq);
                self.late_ticks += u64::from(
                    truth.stalled()
                        || self.clock == Clock::Realtime && truth.tick_lateness_ns > self.tick_ns,
                );
                self.missed_by_cause = truth.missed_by_cause;
            }
            Record::Telemetry(tel, _) => {
                self.guard_activations += u64::from(tel.guard_active != 0);
                self.leso.estimate(tel.answers_seq, tel.n1_hat, tel.n2_hat);
            }
            Record::Event(e, log_time) => {
                self.events.push(e, *log_time);
                self.stalls.push(e);
                self.trips.extend(trip_of(e));
                self.params.push(e);
            }
            Record::Measurement(..) | Record::Command(..) => {}
        }
    }

    /// The first safety trip the events announced so far: rule, tick, text.
    pub fn first_trip(&self) -> Option<&(TripRule, u64, String)> {
        self.trips.first()
    }

    /// The timing histograms so far (values in ns).
    pub fn histograms(&self) -> &Histograms {
        &self.timing
    }

    /// Wall time between the first and the last truth so far [s] (the plant's stamps).
    pub fn truth_span_s(&self) -> f64 {
        self.last_truth_stamp
            .saturating_sub(self.first_truth_stamp.unwrap_or(self.last_truth_stamp)) as f64
            * 1e-9
    }

    /// The plant's stamps of the first and the last truth so far [ns of `CLOCK_MONOTONIC`]
    /// (`None` without truth): when its first and its last tick ended. Across hosts, when the
    /// monitor received them instead (its own clock; the network's delay included), since
    /// the caller compares them with the monitor's clock.
    pub fn truth_stamps(&self) -> Option<(u64, u64)> {
        if self.across_hosts {
            return self
                .first_truth_received
                .map(|first| (first, self.last_truth_received));
        }
        self.first_truth_stamp
            .map(|first| (first, self.last_truth_stamp))
    }

    /// Ticks from the first truth to the last so far, both included (0 without truth).
    pub fn ticks_so_far(&self) -> u64 {
        self.last_tick
            .map_or(0, |t| t - self.first_tick.unwrap_or(t) + 1)
    }

    /// Samples lost so far on the links the monitor receives (cheap, for a live status).
    pub fn lost_so_far(&self) -> u64 {
        self.links.iter().map(|g| g.lost).sum()
    }

    /// The missed cycles per cause so far, summing to `missed` (the plant's count; see
    /// [`Analysis::missed_by_cause`]): `None` in lockstep.
    pub fn missed_by_cause_so_far(&self, missed: u64) -> Option<BTreeMap<&'static str, u64>> {
        if self.clock != Clock::Realtime {
            return None;
        }
        let mut counts = self.missed_by_cause;
        let attributed: u64 = counts.iter().sum();
        counts[Cause::Unanswered.index()] += missed.saturating_sub(attributed);
        Some(
            Cause::ALL
                .iter()
                .map(|c| (c.name(), counts[c.index()]))
                .collect(),
        )
    }

    /// The analysis so far (the fold goes on).
    pub fn analysis(&self) -> Analysis {
        let summary = self.scorer.summary(self.guard_activations);
        let first_tick = self.first_tick.unwrap_or(0);
        let last_tick = self.last_tick.unwrap_or(0);
        let wall_s = self.truth_span_s();
        Analysis {
            missed_by_cause: self.missed_by_cause_so_far(summary.missed_cycles),
            summary,
            leso: self.leso.values(),
            timing: self.timing.quantiles(),
            links: Topic::ALL
                .iter()
                .map(|t| (t.stem(), self.links[t.index()]))
                .collect(),
            achieved_rate_hz: if wall_s > 0.0 {
                (last_tick - first_tick).saturating_sub(self.late_ticks) as f64 / wall_s
            } else {
                0.0
            },
            late_ticks: self.late_ticks,
            stalls: self.stalls.summary(),
            ticks: self.ticks_so_far(),
            guard_activations: self.guard_activations,
            events: self.events.summary(),
            trips: self.trips.clone(),
            param_changes: self.params.lines().to_vec(),
            window: self.window_s,
            records: self.records,
            seq_step: self.seq_step,
        }
    }
}

#[cfg(test)]
// Expected values here are exact by construction (0.5 = 1.0 - 0.5).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use common::control::ControllerKind;
    use link::{PlantTruth, RunEvent, RunEventKind, Telemetry};

    fn truth(seq: u64, stamp_ns: u64) -> PlantTruth {
        PlantTruth {
            seq,
            t_ns: seq * 1_000_000,
            stamp_ns,
            x: [0.1, 0.0, -0.2, 0.0],
            n1: 0.5,
            n2: 0.25,
            u_applied: 2.0,
            command_seq: seq.checked_sub(1).unwrap_or(link::NO_COMMAND),
            u_age_ns: 1_000_000,
            round_trip_ns: if seq > 0 { 70_000 } else { 0 },
            tick_lateness_ns: 5_000,
            ..PlantTruth::default()
        }
    }

    #[test]
    fn the_fold_counts_gaps_joins_the_leso_and_times_the_links() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let mut a = RunAnalysis::new(&s, Clock::Realtime);
        // Ticks 0..10 with tick 4 lost; telemetry answers ticks 0..10 with n1_hat off by 0.5.
        for k in (0..10).filter(|&k| k != 4) {
            let stamp = 1_000_000_000 + k * 1_000_000;
            a.push(&Record::Truth(truth(k, stamp), stamp + 40_000));
            let tel = Telemetry {
                seq: k,
                answers_seq: k,
                t_ns: k * 1_000_000,
                n1_hat: 1.0,
                n2_hat: 0.25,
                guard_active: u32::from(k == 7),
                exec_ns: 20_000,
                ..Telemetry::default()
            };
            a.push(&Record::Telemetry(tel, stamp + 50_000));
        }
        let mut e = RunEvent::new(RunEventKind::Stop, "plant stopped");
        e.code = link::protocol::Sender::Plant.code();
        a.push(&Record::Event(e, 2_000_000_000));
        let v = a.analysis();
        assert_eq!(v.ticks, 10);
        assert_eq!(v.links["truth"].lost, 1);
        assert_eq!(v.links["truth"].received, 9);
        // Telemetry numbers itself 0..10 with 4 missing too.
        assert_eq!(v.links["telemetry"].lost, 1);
        assert_eq!(v.leso.samples, 9);
        assert_eq!(v.leso.n1_err_max, 0.5);
        assert_eq!(v.leso.n2_err_max, 0.0);
        assert_eq!(v.guard_activations, 1);
        // 9 ticks over 9 ms of truth stamps.
        assert!((v.achieved_rate_hz - 1000.0).abs() < 1e-9);
        assert_eq!(v.timing["tick_lateness"].count, 9);
        assert_eq!(v.timing["round_trip"].count, 8);
        assert_eq!(v.timing["force_age"].count, 8);
        assert_eq!(v.timing["monitor_lag"].count, 9);
        assert_eq!(v.timing["controller_exec"].count, 9);
        assert_eq!(v.events.count, 1);
        assert_eq!(v.events.by_kind["stop"], 1);
        // In lockstep, ticks are not paced: no lateness.
        let mut l = RunAnalysis::new(&s, Clock::Lockstep);
        l.push(&Record::Truth(truth(0, 5), 6));
        assert_eq!(l.analysis().timing["tick_lateness"].count, 0);
    }

    #[test]
    fn an_unseen_tail_is_what_a_senders_count_has_beyond_the_last_sample_seen() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let tel = |k: u64| {
            Record::Telemetry(
                Telemetry {
                    seq: k,
                    answers_seq: k,
                    t_ns: k * 1_000_000,
                    ..Telemetry::default()
                },
                k,
            )
        };
        let mut a = RunAnalysis::new(&s, Clock::Lockstep);
        for k in 0..6 {
            a.push(&tel(k));
        }
        let v = a.analysis();
        // Seen 0..=5 of the 10 the sender counted: 6..=9 never came.
        assert_eq!(v.unseen_tail("telemetry", 10), Some(4));
        assert_eq!(v.unseen_tail("telemetry", 6), Some(0));
        assert_eq!(v.unseen_tail("telemetry", 3), Some(0));
        assert_eq!(v.unseen_tail("command", 2), Some(2));
        // Decimated by 4, the file keeps 0 and 4 of 0..=5; of a sender's 10 it would keep 0, 4
        // and 8: one kept sample, ceil(10 / 4) - 2, never came.
        let mut d = RunAnalysis::new(&s, Clock::Lockstep).with_decimation(4);
        d.push(&tel(0));
        d.push(&tel(4));
        assert_eq!(d.analysis().unseen_tail("telemetry", 10), Some(1));
        assert_eq!(d.analysis().unseen_tail("telemetry", 5), Some(0));
        // A window cuts every link short on purpose: no tail is counted through one.
        let mut w = RunAnalysis::new(&s, Clock::Lockstep).with_window(Window {
            from_s: Some(0.0),
            to_s: None,
        });
        w.push(&tel(0));
        assert_eq!(w.analysis().unseen_tail("telemetry", 10), None);
    }

    #[test]
    fn the_segments_of_the_fresh_command_and_the_misses_by_cause_join() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let mut a = RunAnalysis::new(&s, Clock::Realtime);
        // Ticks 0..6: fresh commands at 1, 2, 3 and 5; tick 4 missed (answer to 3 late, its
        // wake took the time), attributed at tick 5, and the miss at tick 6 still waits.
        for k in 0..7_u64 {
            let stamp = 1_000_000_000 + k * 1_000_000;
            let fresh = matches!(k, 1 | 2 | 3 | 5);
            let t = PlantTruth {
                round_trip_ns: if fresh { 70_000 + k } else { 0 },
                wake_ns: if fresh { 30_000 + k } else { 0 },
                compute_ns: if fresh { 20_000 + k } else { 0 },
                delivery_ns: if fresh { 10_000 + k } else { 0 },
                missed_cycles: u64::from(k >= 4) + u64::from(k >= 6),
                missed_by_cause: if k >= 5 { [0, 1, 0, 0, 0, 0] } else { [0; 6] },
                ..truth(k, stamp)
            };
            let m = link::Measurement {
                seq: k,
                t_ns: k * 1_000_000,
                stamp_ns: stamp,
                ..link::Measurement::default()
            };
            a.push(&Record::Measurement(m, stamp + 30_000));
            a.push(&Record::Truth(t, stamp + 40_000));
        }
        let v = a.analysis();
        for tag in ["round_trip", "wake", "compute", "delivery"] {
            assert_eq!(v.timing[tag].count, 4, "{tag}");
        }
        // The segments are the truth's own: wake 30 us + k, k = 1..5.
        assert!(
            (v.timing["wake"].max - 30.005).abs() < 0.05,
            "{:?}",
            v.timing["wake"]
        );
        assert!((v.timing["delivery"].p50 - 10.002).abs() < 0.05);
        let by = v.missed_by_cause.expect("real time attributes misses");
        assert_eq!(by.values().sum::<u64>(), v.summary.missed_cycles);
        assert_eq!(v.summary.missed_cycles, 2);
        // The one waiting at the end is unanswered.
        assert_eq!((by["wake"], by["unanswered"], by["compute"]), (1, 1, 0));
        assert_eq!(by.len(), Cause::ALL.len());
        assert_eq!(v.timing["network"].count, 0);
        // The controller on another host: the plant joined compute and network only.
        let mut across = RunAnalysis::new(&s, Clock::Realtime);
        for k in 0..4_u64 {
            let stamp = 1_000_000_000 + k * 1_000_000;
            across.push(&Record::Truth(
                PlantTruth {
                    round_trip_ns: 900_000,
                    compute_ns: 20_000,
                    network_ns: 870_000 + k,
                    ..truth(k, stamp)
                },
                stamp + 40_000,
            ));
        }
        let av = across.analysis();
        assert_eq!(
            ["wake", "compute", "delivery", "network"].map(|t| av.timing[t].count),
            [0, 4, 0, 4]
        );
        assert!((av.timing["network"].p50 - 870.0).abs() < 1.0);
        // Lockstep: no segments, no attribution.
        let mut l = RunAnalysis::new(&s, Clock::Lockstep);
        l.push(&Record::Truth(truth(1, 5), 6));
        let lv = l.analysis();
        assert_eq!(
            (lv.timing["round_trip"].count, lv.timing["wake"].count),
            (1, 0)
        );
        assert!(lv.missed_by_cause.is_none());
    }

    #[test]
    fn a_decimated_stream_counts_only_missing_kept_samples() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let mut a = RunAnalysis::new(&s, Clock::Lockstep).with_decimation(5);
        // Kept: 0, 5, 10, …, 45, with 25 lost on the way: one lost.
        for k in (0..50).step_by(5).filter(|&k| k != 25) {
            a.push(&Record::Truth(truth(k, k), k));
        }
        let v = a.analysis();
        assert_eq!(v.links["truth"].received, 9);
        assert_eq!(v.links["truth"].lost, 1);
        // The ticks still span the run: 0..=45.
        assert_eq!(v.ticks, 46);
        // Undecimated, the same stream lost 37 (46 - 9).
        let mut full = RunAnalysis::new(&s, Clock::Lockstep);
        for k in (0..50).step_by(5).filter(|&k| k != 25) {
            full.push(&Record::Truth(truth(k, k), k));
        }
        assert_eq!(full.analysis().links["truth"].lost, 37);
    }

    #[test]
    fn a_window_keeps_only_its_plant_time() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let window = Window {
            from_s: Some(0.003),
            to_s: Some(0.006),
        };
        let mut a = RunAnalysis::new(&s, Clock::Lockstep).with_window(window);
        for k in 0..10 {
            a.push(&Record::Truth(truth(k, k), k));
        }
        let v = a.analysis();
        assert_eq!(v.records, 4);
        assert_eq!(v.ticks, 4);
        assert_eq!(v.summary.indexes.at_1ms.n, 4);
        // Seen through the window, the link starts at tick 3: nothing is lost.
        assert_eq!(v.links["truth"].lost, 0);
        assert_eq!(v.links["truth"].received, 4);
        assert!(!v.window.is_all());
    }

    #[test]
    fn a_stall_is_credited_on_the_measurement_link_and_not_counted_on_time() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let mut a = RunAnalysis::new(&s, Clock::Realtime);
        // Ticks 0..=10 over 10 ms of stamps; 3, 4 and 5 are a stall (truth, no measurement),
        // measurement 6 declares them; measurement 8 is really lost.
        for k in 0..=10 {
            let stamp = 1_000_000_000 + k * 1_000_000;
            let stalled = (3..=5).contains(&k);
            let t = PlantTruth {
                flags: if stalled { PlantTruth::STALLED } else { 0 },
                tick_lateness_ns: if stalled { 2_000_000 } else { 5_000 },
                ..truth(k, stamp)
            };
            a.push(&Record::Truth(t, stamp + 10));
            if !stalled && k != 8 {
                let m = link::Measurement {
                    seq: k,
                    t_ns: k * 1_000_000,
                    stamp_ns: stamp,
                    skipped: if k == 6 { 3 } else { 0 },
                    skipped_total: if k >= 6 { 3 } else { 0 },
                    ..link::Measurement::default()
                };
                a.push(&Record::Measurement(m, stamp + 10));
            }
        }
        let mut e = RunEvent::new(RunEventKind::Stall, "woke 3.0 ms late");
        e.t_ns = 3_000_000;
        e.value = 3;
        a.push(&Record::Event(e, 1));
        let v = a.analysis();
        assert_eq!(v.links["measurement"].lost, 1);
        assert_eq!(v.links["measurement"].skipped, 3);
        assert_eq!(v.links["truth"].lost, 0);
        // 10 intervals, 3 of them not on time, over 10 ms: 700 Hz.
        assert_eq!(v.late_ticks, 3);
        assert!((v.achieved_rate_hz - 700.0).abs() < 1e-9);
        // Stalled ticks are late (all 11 ticks have a lateness, the stall's 2 ms the max), and
        // no other timer's samples.
        assert_eq!(v.timing["tick_lateness"].count, 11);
        assert!((v.timing["tick_lateness"].max - 2000.0).abs() < 2.0);
        assert_eq!(v.timing["force_age"].count, 7);
        assert_eq!(
            (v.stalls.count, v.stalls.ticks, v.stalls.first_tick),
            (1, 3, Some(3))
        );
    }
}
