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
//!   indexes that follow from the forces alone (ECI and AICE at 1 ms and 100 ms, over the
//!   answered measurements). The IAE needs the plant's response to the new forces, which a
//!   recording does not have: it is not computed. This is how a new controller is tried on
//!   data recorded from a real rig.
//!
//! A measurement the controller answered but the monitor did not record (lost on its link)
//! cannot be fed: the replay counts it, and from the first one on its controller state differs
//! from the recorded one's.

use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use common::control::ControllerKind;
use common::metrics::{PaperIndexValues, PaperIndexes};
use common::scenario::Scenario;
use common::sim::{ControllerLoop, Measured};
use link::{ForceCommand, Measurement, Telemetry};
use serde::Serialize;

use crate::analyze::{BadInput, RecordedRun};
use crate::record::Record;

/// Options of `monitor replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The recording (`run.mcap`).
    pub file: PathBuf,
    /// Replay into this controller (chsmc, hntsmc, hrntsmc) with the paper's gains for the
    /// recorded case, instead of the recorded one.
    #[arg(long, value_parser = parse_controller)]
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
}

fn parse_controller(s: &str) -> Result<ControllerKind, String> {
    ControllerKind::from_name(s)
        .ok_or_else(|| format!("'{s}' is not one of chsmc, hntsmc, hrntsmc"))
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
    /// Largest |replayed - recorded| force [N].
    pub max_abs_du: f64,
    /// RMS of replayed - recorded force [N].
    pub rms_du: f64,
    /// Largest |force| replayed [N].
    pub max_abs_u: f64,
    /// The indexes of the recorded forces, over the answered measurements (IAE: not used).
    pub recorded_indexes: ForceIndexes,
    /// The same for the replayed forces.
    pub replayed_indexes: ForceIndexes,
    /// Every force bit for bit as recorded (with the same controller: the verdict).
    pub reproduced: bool,
}

/// The indexes that follow from forces alone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ForceIndexes {
    /// ECI [N], 1 ms samples.
    pub eci: f64,
    /// AICE [N], u sampled every 100 ms.
    pub aice_100ms: f64,
    /// AICE [N], 1 ms samples.
    pub aice_1ms: f64,
}

impl From<PaperIndexValues> for ForceIndexes {
    fn from(v: PaperIndexValues) -> Self {
        Self {
            eci: v.eci,
            aice_100ms: v.aice_100ms,
            aice_1ms: v.aice_1ms,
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
    let mut replay = Replayer {
        ctrl: ControllerLoop::new(&scenario),
        acc: Acc::new(&run.scenario),
        measurements: BTreeMap::new(),
        telemetry: BTreeMap::new(),
        commands: VecDeque::new(),
        newest_measurement: None,
        newest_telemetry: None,
        csv,
        csv_error: None,
    };
    run.for_each(|r| replay.push(r))?;
    replay.drain(true);
    if let Some(e) = replay.csv_error {
        return Err(e.into());
    }
    if let Some(mut w) = replay.csv {
        w.flush()?;
    }
    Ok(replay.acc.finish(a, &run.scenario, &scenario, same))
}

/// Feeds the recorded measurements to the controller as the recorded commands answered them,
/// streaming: a command waits (in file order) until its measurement and its telemetry have been
/// read, or are known to be missing.
struct Replayer {
    ctrl: ControllerLoop,
    acc: Acc,
    measurements: BTreeMap<u64, Measurement>,
    telemetry: BTreeMap<u64, Telemetry>,
    commands: VecDeque<ForceCommand>,
    newest_measurement: Option<u64>,
    newest_telemetry: Option<u64>,
    csv: Option<csv::Writer<std::fs::File>>,
    csv_error: Option<csv::Error>,
}

impl Replayer {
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
            Record::Command(c, _) => self.commands.push_back(*c),
            Record::Truth(..) | Record::Event(..) => return,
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
            if !(m_known && t_known) {
                return;
            }
            self.commands.pop_front();
            let m = self.measurements.get(&c.answers_seq).copied();
            let tel = self.telemetry.get(&c.seq).copied();
            // The controller answers in order: nothing before these is needed again.
            self.measurements = self.measurements.split_off(&(c.answers_seq + 1));
            self.telemetry = self.telemetry.split_off(&(c.seq + 1));
            self.feed(m.as_ref(), &c, tel.as_ref());
        }
    }

    fn feed(&mut self, m: Option<&Measurement>, c: &ForceCommand, tel: Option<&Telemetry>) {
        let Some(m) = m else {
            self.acc.missing += 1;
            return;
        };
        let out = self.ctrl.answer(&Measured::from(m));
        self.acc.answer(m.seq, c.u, out.u);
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
    max_u: f64,
    recorded: PaperIndexes,
    replayed_ix: PaperIndexes,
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
            max_u: 0.0,
            recorded: PaperIndexes::new(s.tick_ns(), s.duration_s / 2.0),
            replayed_ix: PaperIndexes::new(s.tick_ns(), s.duration_s / 2.0),
        }
    }

    fn answer(&mut self, seq: u64, recorded: f64, replayed: f64) {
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
        self.max_u = self.max_u.max(replayed.abs());
        self.recorded.push(seq, 0.0, 0.0, recorded);
        self.replayed_ix.push(seq, 0.0, 0.0, replayed);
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

    fn finish(
        self,
        a: &ReplayArgs,
        recorded: &Scenario,
        replayed: &Scenario,
        same: bool,
    ) -> Replay {
        let n = self.replayed.max(1) as f64;
        Replay {
            file: a.file.clone(),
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
            max_abs_u: self.max_u,
            recorded_indexes: self.recorded.values().into(),
            replayed_indexes: self.replayed_ix.values().into(),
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
        let _ = writeln!(
            o,
            "force difference replayed - recorded: max |du| {:.4} N, rms {:.4} N; replayed max \
             |u| {:.3} N",
            self.max_abs_du, self.rms_du, self.max_abs_u
        );
        let (r, p) = (&self.recorded_indexes, &self.replayed_indexes);
        let _ = writeln!(
            o,
            "\n| forces over the answered measurements | ECI [N] | AICE@100ms [N] | AICE@1ms [N] \
             |\n|---|---|---|---|\n| recorded ({}) | {:.4} | {:.4} | {:.5} |\n| replayed ({}) | \
             {:.4} | {:.4} | {:.5} |",
            self.recorded_controller,
            r.eci,
            r.aice_100ms,
            r.aice_1ms,
            self.replayed_controller,
            p.eci,
            p.aice_100ms,
            p.aice_1ms
        );
        let _ = writeln!(
            o,
            "\nThe IAE needs the plant's response to the replayed forces, which the recording \
             does not have: it is not computed."
        );
        o
    }
}
