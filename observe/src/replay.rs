//! `monitor replay RUN.mcap [--controller NAME] [--scenario FILE]`: the recorded measurements
//! fed into a controller, in the order the recorded controller answered them.
//!
//! The recorded commands say which measurement each answered (`answers_seq`); the replay feeds
//! exactly those, in that order, through the same `common::sim::ControllerLoop` the controller
//! process runs, and sets each force it computes beside the recorded one.
//! * With the recorded controller and gains (the default), the forces, and the sliding surface
//!   and the LESO's estimates of the telemetry, must come out bit for bit; the replay says
//!   whether they did, and where the first one differs if not.
//! * With another controller (`--controller`, the paper's gains for the recorded case) or other
//!   gains (`--scenario FILE`: its controller and readings), it reports what that controller
//!   would have commanded on the same data: its forces against the recorded ones, and the
//!   indexes that follow from the forces alone (ECI and AICE at 1 ms and 100 ms, max |u|). The
//!   IAE needs the plant's response to the new forces, which a recording does not have: it is
//!   not computed. This is how a new controller is tried on data recorded from a real rig.
//!
//! # Applied and commanded force
//!
//! Every force figure is labelled with the force it is of:
//! * **applied**: what the plant's truth says the rig applied (`u_applied`), over its ticks: the
//!   figures `monitor analyze` reports (`metrics.eci`, …, `max_abs_u`), from the same fold
//!   (`common::sim::Scorer` over every truth, in file order), so the two always agree;
//! * **commanded**: what the recorded controller commanded, and what the replayed one would
//!   have, over the answered measurements. They part where the rig did not apply the command
//!   (a force it clamped).
//!
//! The span is the same for both: a commanded force is scored at the tick of the measurement it
//! answers, joined with that tick's truth, through the same `Scorer` (the force put in the
//! place of the applied one). The ticks the `Scorer` leaves out of the indexes, those from a
//! safety trip on (their truth flagged `TRIPPED`), it leaves out of the commanded figures too
//! ([`Replay::cut_at_tick`]). A measurement whose truth the recording lacks (lost on its link)
//! is not scored.
//!
//! # Live gain changes
//!
//! A run whose gains were changed while it ran (`monitor run --set`, a viewer's parameter) has
//! each change in its events, as the controller applied it (`link::protocol::param_of`). The
//! replay reads those first, then applies each applied one before the first measurement of its
//! tick, as the controller did (`common::sim::ControllerLoop::schedule`), so the forces are
//! reproduced across the changes too. A refused change is not applied. Into another controller
//! (`--controller`), the recorded changes are not applied: they are the recorded controller's.
//!
//! A measurement the controller answered but the monitor did not record (lost on its link)
//! cannot be fed: the replay counts it, and from the first one on its controller state differs
//! from the recorded one's.

use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use common::control::ControllerKind;
use common::params::ParamChange;
use common::scenario::Scenario;
use common::sim::{ControllerLoop, Measured, RunSummary, Scorer, TickRecord};
use common::text::printable;
use link::protocol::{Sender, param_of, sender_of, trip_of};
use link::{ForceCommand, Measurement, PlantTruth, Telemetry};
use serde::Serialize;

use crate::BadInput;
use crate::analyze::RecordedRun;
use record::Record;

/// Options of `monitor replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The recording (`run.mcap`).
    pub file: PathBuf,
    /// Replay into this controller (chsmc, hntsmc, hrntsmc) with the paper's gains for the
    /// recorded case, instead of the recorded one.
    #[arg(long, value_parser = knobs::parse_controller)]
    pub controller: Option<ControllerKind>,
    /// Replay into the controller and readings of this scenario file instead.
    #[arg(long, conflicts_with = "controller", value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Print the result as JSON on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Also write every force, recorded and replayed, to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Replay as if no parameter had been changed during the run (`--set`, a live view): the
    /// forces then part from the recorded ones at the first change's tick (and the exit code
    /// is 4, as for any replay that does not reproduce them).
    #[arg(long)]
    pub ignore_changes: bool,
}

/// The first force that differs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Divergence {
    /// The measurement answered.
    pub seq: u64,
    /// The recorded force [N].
    pub recorded_u: f64,
    /// The replayed force [N].
    pub replayed_u: f64,
}

/// What a replay found.
#[derive(Debug, Clone, Serialize)]
pub struct Replay {
    /// The file.
    pub file: PathBuf,
    /// The recorded controller.
    pub recorded_controller: &'static str,
    /// The controller replayed into.
    pub replayed_controller: &'static str,
    /// Whether the replayed controller and gains are the recorded ones.
    pub same_controller: bool,
    /// Measurements fed (= commands replayed).
    pub replayed: u64,
    /// Commands whose measurement the recording lacks (lost on the monitor's link).
    pub missing_measurements: u64,
    /// Replayed forces equal to the recorded ones, bit for bit.
    pub identical_forces: u64,
    /// Replayed telemetry (sliding surface, LESO estimates, force before saturation) equal to
    /// the recorded, bit for bit.
    pub identical_telemetry: u64,
    /// Telemetry samples compared.
    pub telemetry_compared: u64,
    /// The first force that differs, if any.
    pub first_divergence: Option<Divergence>,
    /// Largest |replayed - recorded| commanded force, over every command replayed [N].
    pub max_abs_du: f64,
    /// RMS of replayed - recorded commanded force, over every command replayed [N].
    pub rms_du: f64,
    /// The first safety trip the recording's events announce (its text: rule, tick, what), if
    /// any: from its tick on, the plant applied zero force whatever was commanded.
    pub trip: Option<String>,
    /// The first tick left out of every force figure below (`common::sim::RunSummary::
    /// cut_at_tick`): the safety trip's, whose truth is flagged `TRIPPED`; `None` when every
    /// tick is in them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cut_at_tick: Option<u64>,
    /// The force the plant applied, from its truth: the figures `monitor analyze` reports.
    pub applied_indexes: ForceIndexes,
    /// The force the recorded controller commanded, over the answered measurements.
    pub recorded_indexes: ForceIndexes,
    /// The force the replayed controller commanded, over the same measurements.
    pub replayed_indexes: ForceIndexes,
    /// The recorded gain changes the replay applied at their ticks (the controller's applied
    /// `ParamChange` events; none into another controller).
    pub gain_changes: u64,
    /// Every force bit for bit as recorded (with the same controller: the verdict).
    pub reproduced: bool,
}

/// Which force a figure is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Force {
    /// The force the plant applied (its truth's `u_applied`).
    Applied,
    /// The force a controller commanded.
    Commanded,
}

/// The indexes that follow from forces alone, of one force.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ForceIndexes {
    /// The force they are of.
    pub force: Force,
    /// The 1 ms samples scored: ticks (applied) or answered measurements (commanded).
    pub samples: u64,
    /// ECI [N], 1 ms samples.
    pub eci: f64,
    /// AICE [N], u sampled every 100 ms.
    pub aice_100ms: f64,
    /// AICE [N], 1 ms samples.
    pub aice_1ms: f64,
    /// Largest |u| [N].
    pub max_abs_u: f64,
}

impl ForceIndexes {
    /// The force figures of a `Scorer`'s summary.
    fn of(force: Force, s: &RunSummary) -> Self {
        Self {
            force,
            samples: s.indexes.at_1ms.n,
            eci: s.indexes.eci,
            aice_100ms: s.indexes.aice_100ms,
            aice_1ms: s.indexes.aice_1ms,
            max_abs_u: s.stats.max_abs_u,
        }
    }
}

/// Commands wait this many measurements for theirs before it counts as missing.
const WAIT_FOR: u64 = 4096;

/// The scenario to replay into: the recorded one, with another controller or other gains.
fn replay_scenario(recorded: &Scenario, a: &ReplayArgs) -> Result<Scenario> {
    let mut s = recorded.clone();
    if let Some(kind) = a.controller {
        // The paper's gains for the recorded case (Table 2 for case 3, Table 1 otherwise).
        let preset = Scenario::paper(recorded.case.unwrap_or(1), kind)?;
        s.controller = preset.controller;
        if kind != ControllerKind::Hrntsmc {
            s.readings.velocity = common::control::VelocitySource::Measured;
        }
    }
    if let Some(path) = &a.scenario {
        let other = runtime::load_scenario(path)?;
        s.controller = other.controller;
        s.readings = other.readings;
    }
    s.validate()
        .map_err(|e| BadInput(format!("the replay's scenario field {e}")))?;
    Ok(s)
}

/// Runs `monitor replay`.
pub fn run(a: &ReplayArgs) -> Result<Replay> {
    let run = RecordedRun::open(&a.file)?;
    let scenario = replay_scenario(&run.scenario, a)?;
    let same = scenario.controller == run.scenario.controller
        && scenario.readings == run.scenario.readings;
    let csv = a
        .csv
        .as_ref()
        .map(|p| -> Result<_> {
            let mut w =
                csv::Writer::from_path(p).with_context(|| format!("creating {}", p.display()))?;
            w.write_record(["seq", "t [s]", "u_recorded [N]", "u_replayed [N]"])?;
            Ok(w)
        })
        .transpose()?;
    let mut replay = Replayer::new(&run.scenario, &scenario, csv);
    // A first pass for the gain changes: each must be scheduled before the measurement of its
    // tick is fed, and its event may come after that measurement in the file.
    let tick_ns = run.scenario.tick_ns();
    let mut changes = Vec::new();
    if !a.ignore_changes && scenario.controller.kind() == run.scenario.controller.kind() {
        run.for_each(|r| {
            if let Record::Event(e, _) = r
                && sender_of(e) == Some(Sender::Controller)
                && let Some(c) = param_of(e, tick_ns)
                && c.applied()
            {
                changes.push(c);
            }
        })?;
    }
    for (seq, c) in changes.into_iter().enumerate() {
        replay.ctrl.schedule(ParamChange {
            seq: seq as u64,
            tick: c.tick,
            name: c.name,
            value: c.new,
        });
        replay.acc.gain_changes += 1;
    }
    run.for_each(|r| replay.push(r))?;
    replay.drain(true);
    if let Some(e) = replay.csv_error {
        return Err(e.into());
    }
    if let Some(mut w) = replay.csv {
        w.flush()?;
    }
    Ok(replay
        .acc
        .finish(a.file.clone(), &run.scenario, &scenario, same))
}

/// Feeds the recorded measurements to the controller as the recorded commands answered them,
/// streaming: a command waits (in file order) until its measurement, its telemetry and the truth
/// of its measurement's tick have been read, or are known to be missing.
struct Replayer {
    ctrl: ControllerLoop,
    acc: Acc,
    measurements: BTreeMap<u64, Measurement>,
    telemetry: BTreeMap<u64, Telemetry>,
    /// The truth of the ticks whose commands may still come, by tick.
    truths: BTreeMap<u64, PlantTruth>,
    commands: VecDeque<ForceCommand>,
    newest_measurement: Option<u64>,
    newest_telemetry: Option<u64>,
    newest_truth: Option<u64>,
    csv: Option<csv::Writer<std::fs::File>>,
    csv_error: Option<csv::Error>,
}

impl Replayer {
    /// A replay of a run of `recorded` into the controller of `replayed`.
    fn new(
        recorded: &Scenario,
        replayed: &Scenario,
        csv: Option<csv::Writer<std::fs::File>>,
    ) -> Self {
        Self {
            ctrl: ControllerLoop::new(replayed),
            acc: Acc::new(recorded),
            measurements: BTreeMap::new(),
            telemetry: BTreeMap::new(),
            truths: BTreeMap::new(),
            commands: VecDeque::new(),
            newest_measurement: None,
            newest_telemetry: None,
            newest_truth: None,
            csv,
            csv_error: None,
        }
    }

    fn push(&mut self, r: &Record) {
        match r {
            Record::Measurement(m, _) => {
                self.newest_measurement = self.newest_measurement.max(Some(m.seq));
                self.measurements.insert(m.seq, *m);
            }
            Record::Telemetry(t, _) => {
                self.newest_telemetry = self.newest_telemetry.max(Some(t.seq));
                self.telemetry.insert(t.seq, *t);
            }
            Record::Truth(t, _) => {
                self.acc.applied.push(&TickRecord::from(t));
                let newest = self.newest_truth.max(Some(t.seq)).unwrap_or(t.seq);
                self.newest_truth = Some(newest);
                self.truths.insert(t.seq, *t);
                // A command that has not come within WAIT_FOR ticks finds its truth missing.
                while let Some(e) = self.truths.first_entry()
                    && *e.key() + WAIT_FOR < newest
                {
                    e.remove();
                }
            }
            Record::Command(c, _) => self.commands.push_back(*c),
            Record::Event(e, _) => {
                if let Some((_, _, text)) = trip_of(e) {
                    self.acc.trip.get_or_insert(text);
                }
                return;
            }
        }
        self.drain(false);
    }

    /// Replays the commands that are ready (all of them at the end of the file).
    fn drain(&mut self, end: bool) {
        while let Some(c) = self.commands.front().copied() {
            let m_known = self.measurements.contains_key(&c.answers_seq)
                || end
                || self
                    .newest_measurement
                    .is_some_and(|n| n > c.answers_seq + WAIT_FOR);
            let t_known = self.telemetry.contains_key(&c.seq)
                || end
                || self.newest_telemetry.is_some_and(|n| n > c.seq);
            let truth_known = self.truths.contains_key(&c.answers_seq)
                || end
                || self
                    .newest_truth
                    .is_some_and(|n| n > c.answers_seq + WAIT_FOR);
            if !(m_known && t_known && truth_known) {
                return;
            }
            self.commands.pop_front();
            let m = self.measurements.get(&c.answers_seq).copied();
            let tel = self.telemetry.get(&c.seq).copied();
            let truth = self.truths.get(&c.answers_seq).copied();
            // The controller answers in order: nothing before these is needed again.
            self.measurements = self.measurements.split_off(&(c.answers_seq + 1));
            self.telemetry = self.telemetry.split_off(&(c.seq + 1));
            self.truths = self.truths.split_off(&(c.answers_seq + 1));
            self.feed(m.as_ref(), &c, tel.as_ref(), truth.as_ref());
        }
    }

    fn feed(
        &mut self,
        m: Option<&Measurement>,
        c: &ForceCommand,
        tel: Option<&Telemetry>,
        truth: Option<&PlantTruth>,
    ) {
        let Some(m) = m else {
            self.acc.missing += 1;
            return;
        };
        let out = self.ctrl.answer(&Measured::from(m));
        self.acc.answer(m.seq, c.u, out.u, truth);
        if let Some(t) = tel {
            self.acc.telemetry(t, &out);
        }
        if let Some(w) = &mut self.csv
            && self.csv_error.is_none()
            && let Err(e) = w.write_record([
                m.seq.to_string(),
                format!("{:?}", m.t_ns as f64 * 1e-9),
                format!("{:?}", c.u),
                format!("{:?}", out.u),
            ])
        {
            self.csv_error = Some(e);
        }
    }
}

/// The replay's running sums.
struct Acc {
    replayed: u64,
    missing: u64,
    identical: u64,
    identical_telemetry: u64,
    telemetry_compared: u64,
    first: Option<Divergence>,
    max_du: f64,
    sum_du2: f64,
    /// The applied force, over every truth: `monitor analyze`'s fold of it.
    applied: Scorer,
    /// The recorded commanded force, each at its measurement's tick.
    recorded: Scorer,
    /// The replayed commanded force, the same.
    replayed_ix: Scorer,
    /// The first trip's text.
    trip: Option<String>,
    /// Recorded gain changes scheduled.
    gain_changes: u64,
}

impl Acc {
    fn new(s: &Scenario) -> Self {
        Self {
            replayed: 0,
            missing: 0,
            identical: 0,
            identical_telemetry: 0,
            telemetry_compared: 0,
            first: None,
            max_du: 0.0,
            sum_du2: 0.0,
            applied: Scorer::new(s),
            recorded: Scorer::new(s),
            replayed_ix: Scorer::new(s),
            trip: None,
            gain_changes: 0,
        }
    }

    /// One replayed command: the `recorded` force commanded for measurement `seq`, the
    /// `replayed` one, and the truth of its tick, if the recording has it.
    fn answer(&mut self, seq: u64, recorded: f64, replayed: f64, truth: Option<&PlantTruth>) {
        self.replayed += 1;
        if recorded.to_bits() == replayed.to_bits() {
            self.identical += 1;
        } else if self.first.is_none() {
            self.first = Some(Divergence {
                seq,
                recorded_u: recorded,
                replayed_u: replayed,
            });
        }
        let du = replayed - recorded;
        self.max_du = self.max_du.max(du.abs());
        self.sum_du2 += du * du;
        if let Some(t) = truth {
            // Scored as the applied force of its tick is, so the same ticks are left out.
            let tick = TickRecord::from(t);
            for (scorer, u) in [
                (&mut self.recorded, recorded),
                (&mut self.replayed_ix, replayed),
            ] {
                scorer.push(&TickRecord {
                    u_applied: u,
                    ..tick
                });
            }
        }
    }

    fn telemetry(&mut self, t: &Telemetry, out: &common::control::Output) {
        self.telemetry_compared += 1;
        let o = &out.telemetry;
        let same = [
            (t.s_total, o.s_total),
            (t.n1_hat, o.n1_hat),
            (t.n2_hat, o.n2_hat),
            (t.u_unsat, out.u_unsat),
        ]
        .iter()
        .all(|(a, b)| a.to_bits() == b.to_bits());
        self.identical_telemetry += u64::from(same);
    }

    fn finish(self, file: PathBuf, recorded: &Scenario, replayed: &Scenario, same: bool) -> Replay {
        let n = self.replayed.max(1) as f64;
        let applied = self.applied.summary(0);
        Replay {
            file,
            recorded_controller: recorded.controller.kind().name(),
            replayed_controller: replayed.controller.kind().name(),
            same_controller: same,
            replayed: self.replayed,
            missing_measurements: self.missing,
            identical_forces: self.identical,
            identical_telemetry: self.identical_telemetry,
            telemetry_compared: self.telemetry_compared,
            first_divergence: self.first,
            max_abs_du: self.max_du,
            rms_du: (self.sum_du2 / n).sqrt(),
            trip: self.trip,
            cut_at_tick: applied.cut_at_tick,
            applied_indexes: ForceIndexes::of(Force::Applied, &applied),
            recorded_indexes: ForceIndexes::of(Force::Commanded, &self.recorded.summary(0)),
            replayed_indexes: ForceIndexes::of(Force::Commanded, &self.replayed_ix.summary(0)),
            gain_changes: self.gain_changes,
            reproduced: same
                && self.missing == 0
                && self.replayed > 0
                && self.identical == self.replayed
                && self.identical_telemetry == self.telemetry_compared,
        }
    }
}

impl Replay {
    /// A human summary.
    pub fn summary(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "replayed {} recorded measurements of {} (recorded with {}) into {}{}",
            self.replayed,
            self.file.display(),
            self.recorded_controller,
            self.replayed_controller,
            if self.same_controller {
                " with the recorded gains"
            } else {
                ""
            }
        );
        if self.gain_changes > 0 {
            let _ = writeln!(
                o,
                "{} recorded gain change(s) applied at their ticks",
                self.gain_changes
            );
        }
        if self.missing_measurements > 0 {
            let _ = writeln!(
                o,
                "{} answered measurements are not in the recording (lost on the monitor's \
                 link): from the first on, the replayed controller's state differs",
                self.missing_measurements
            );
        }
        if self.same_controller {
            if self.reproduced {
                let _ = writeln!(
                    o,
                    "REPRODUCED: all {} forces and {} telemetry samples bit for bit",
                    self.identical_forces, self.identical_telemetry
                );
            } else {
                let _ = writeln!(
                    o,
                    "NOT REPRODUCED: {} of {} forces and {} of {} telemetry samples bit for bit",
                    self.identical_forces,
                    self.replayed,
                    self.identical_telemetry,
                    self.telemetry_compared
                );
            }
        }
        if let Some(d) = &self.first_divergence {
            let _ = writeln!(
                o,
                "first different force: measurement {}: recorded {} N, replayed {} N",
                d.seq, d.recorded_u, d.replayed_u
            );
        }
        if let Some(t) = &self.trip {
            let _ = writeln!(
                o,
                "SAFETY TRIP: {}: from its tick on, the plant applied zero force whatever was \
                 commanded",
                printable(t)
            );
        }
        if let Some(k) = self.cut_at_tick {
            let _ = writeln!(
                o,
                "the force figures below stop before tick {k}, the trip's, as analyze's do: from \
                 it on the force is zero and the pendulum the rig's, not the controller's"
            );
        }
        let _ = writeln!(
            o,
            "commanded force, replayed - recorded, over every command: max |du| {:.4} N, rms \
             {:.4} N",
            self.max_abs_du, self.rms_du
        );
        self.markdown_forces(&mut o);
        o
    }

    /// The table of the force figures, applied and commanded, for [`summary`](Self::summary).
    fn markdown_forces(&self, o: &mut String) {
        let _ = writeln!(
            o,
            "\n| force | samples | ECI [N] | AICE@100ms [N] | AICE@1ms [N] | max \\|u\\| [N] \
             |\n|---|---|---|---|---|---|"
        );
        for (what, unit, ix) in [
            (
                "applied (the plant's truth: analyze's figures)".to_owned(),
                "ticks",
                &self.applied_indexes,
            ),
            (
                format!("commanded, recorded ({})", self.recorded_controller),
                "measurements",
                &self.recorded_indexes,
            ),
            (
                format!("commanded, replayed ({})", self.replayed_controller),
                "measurements",
                &self.replayed_indexes,
            ),
        ] {
            let _ = writeln!(
                o,
                "| {what} | {} {unit} | {:.4} | {:.4} | {:.5} | {:.2} |",
                ix.samples, ix.eci, ix.aice_100ms, ix.aice_1ms, ix.max_abs_u
            );
        }
        let _ = writeln!(
            o,
            "\nApplied is the force the rig applied; commanded, the force a controller commanded \
             for each answered measurement, scored at its tick. They part where the rig did not \
             apply the command: a force it clamped, or after a safety trip in a recording whose \
             truth does not flag it (zero force). The IAE needs the plant's response to the \
             replayed forces, which the recording does not have: it is not computed."
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::{RunEvent, RunEventKind};

    /// A run of 10 ticks whose controller commanded 2 N for measurements 0..=3 and 3 N from 4
    /// on, and whose plant applied each at its tick until a watchdog trip at tick 5 and zero
    /// from then on; the truth of tick 3 is lost. With `flagged`, the truth flags every tick
    /// from the trip on `TRIPPED` (a recording of today); without, the trip is only an event
    /// (a recording from before the flag).
    fn replayed_tripped_run(flagged: bool) -> Replay {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let mut r = Replayer::new(&s, &s, None);
        for k in 0..10_u64 {
            let t_ns = k * 1_000_000;
            let x = [0.01, 0.0, 0.0, 0.0];
            let u = if k < 4 { 2.0 } else { 3.0 };
            r.push(&Record::Measurement(
                Measurement {
                    seq: k,
                    t_ns,
                    x,
                    valid: 0b1111,
                    ..Measurement::default()
                },
                t_ns,
            ));
            r.push(&Record::Command(
                ForceCommand {
                    seq: k,
                    answers_seq: k,
                    t_ns,
                    u,
                    ..ForceCommand::default()
                },
                t_ns,
            ));
            if k == 5 {
                let mut e = RunEvent::new(
                    RunEventKind::Trip,
                    "watchdog at tick 5: no fresh command for 100 ms",
                );
                e.value = 5;
                r.push(&Record::Event(e, t_ns));
            }
            if k != 3 {
                let tripped = k >= 5;
                let t = PlantTruth {
                    seq: k,
                    t_ns,
                    x,
                    u_applied: if tripped { 0.0 } else { u },
                    flags: if tripped && flagged {
                        PlantTruth::TRIPPED
                    } else {
                        0
                    },
                    ..PlantTruth::default()
                };
                r.push(&Record::Truth(t, t_ns));
            }
        }
        r.drain(true);
        r.acc.finish(PathBuf::from("run.mcap"), &s, &s, true)
    }

    #[test]
    fn applied_and_commanded_force_are_scored_over_the_same_ticks_up_to_the_trip() {
        let r = replayed_tripped_run(true);
        assert_eq!(r.replayed, 10);
        let (a, c) = (r.applied_indexes, r.recorded_indexes);
        assert_eq!((a.force, c.force), (Force::Applied, Force::Commanded));
        // Ticks 0, 1, 2 and 4 (3's truth is lost; 5 on are the trip's): 2, 2, 2, 3 N applied
        // and commanded alike. ECI = 9 N / 4; AICE = the one step of 1 N / 4.
        for ix in [a, c, r.replayed_indexes] {
            assert_eq!(ix.samples, 4, "{ix:?}");
        }
        for ix in [a, c] {
            assert!((ix.eci - 2.25).abs() < 1e-12, "{ix:?}");
            assert!((ix.aice_1ms - 0.25).abs() < 1e-12, "{ix:?}");
            assert!((ix.max_abs_u - 3.0).abs() < 1e-12, "{ix:?}");
        }
        assert_eq!(
            r.trip.as_deref(),
            Some("watchdog at tick 5: no fresh command for 100 ms")
        );
    }

    #[test]
    fn the_figures_say_where_they_stop() {
        assert_eq!(replayed_tripped_run(true).cut_at_tick, Some(5));
        assert_eq!(replayed_tripped_run(false).cut_at_tick, None);
        let text = replayed_tripped_run(true).summary();
        assert!(
            text.contains("the force figures below stop before tick 5, the trip's"),
            "{text}"
        );
    }

    #[test]
    fn without_the_trip_flag_applied_and_commanded_part_at_the_trip() {
        let r = replayed_tripped_run(false);
        let (a, c) = (r.applied_indexes, r.recorded_indexes);
        // All 9 ticks with a truth: applied 2, 2, 2, 3, then 0 five times; commanded 3 N
        // from tick 4 on. ECI applied = 9 N / 9; commanded = (3 * 2 + 6 * 3) N / 9.
        assert_eq!((a.samples, c.samples), (9, 9));
        assert!((a.eci - 1.0).abs() < 1e-12, "{a:?}");
        assert!((c.eci - 24.0 / 9.0).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn the_summary_labels_every_force_figure() {
        let text = replayed_tripped_run(true).summary();
        assert!(
            text.contains("SAFETY TRIP: watchdog at tick 5: no fresh command for 100 ms"),
            "{text}"
        );
        assert!(
            text.contains("| applied (the plant's truth: analyze's figures) | 4 ticks | 2.2500 |"),
            "{text}"
        );
        assert!(
            text.contains("| commanded, recorded (hrntsmc) | 4 measurements | 2.2500 |"),
            "{text}"
        );
        assert!(text.contains("| commanded, replayed (hrntsmc) | 4 measurements |"));
        assert!(text.contains("commanded force, replayed - recorded, over every command"));
    }
}
