//! `report.json` and `report.md` of a run, and the summary printed at the end: the run's
//! [`Analysis`] (the fold over its records) and its [`RunFacts`] (the supervisor's provenance),
//! the same whether built live by `monitor run` or from the file by `monitor analyze`.

use crate::analysis::events::{EventSummary, MAX_LISTED, ParamChangeLine, StallSummary};
use crate::analysis::{Analysis, Window};
use crate::baseline::Baseline;
use crate::limits::Verdict;
use crate::provenance::{Resident, RunFacts};
use crate::timing::{Quantiles, Timer, segment_not_measured};
use anyhow::{Context, Result};
use common::metrics::LesoErrorValues;
use common::round_trip::Cause;
use common::safety::TripRule;
use common::scenario::Scenario;
use common::text::printable;
use link::Clock;
use link::protocol::{ControllerStats, PlantStats};
use runtime::{InForce, Machine};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The indexes of eqs 66-68.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// IAE of x1 over the 1 ms samples [rad].
    pub iae_x1: f64,
    /// IAE of x3 over the 1 ms samples [m].
    pub iae_x3: f64,
    /// ECI of the force applied (the truth's `u_applied`) over the 1 ms samples [N].
    pub eci: f64,
    /// AICE of the force applied, sampled every 100 ms [N].
    pub aice_100ms: f64,
    /// AICE of the force applied, sampled every 1 ms [N].
    pub aice_1ms: f64,
}

/// A safety trip, as reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TripLine {
    /// The rule that tripped.
    pub rule: TripRule,
    /// The tick from which the force was zero.
    pub tick: u64,
    /// The plant's description.
    pub text: String,
}

/// `report.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: &'static str,
    /// Paper case, if any.
    pub case: Option<u8>,
    /// `realtime` or `lockstep`.
    pub clock: &'static str,
    /// Scenario duration [s].
    pub duration_s: f64,
    /// Seed of every random stream.
    pub seed: u64,
    /// The indexes.
    pub metrics: Metrics,
    /// LESO estimation errors.
    pub leso: LesoErrorValues,
    /// Timing quantiles [us] by tag.
    pub timing: BTreeMap<&'static str, Quantiles>,
    /// Ticks released on time (late by at most a period; a stalled tick is not) per second of
    /// wall time.
    pub achieved_rate_hz: f64,
    /// Missed cycles counted by the plant.
    pub missed_cycles: u64,
    /// Ticks the real-time plant released more than a period late (each a tick of a stall),
    /// from its own counters; `None` when they are unknown (no provenance record).
    pub overruns: Option<u64>,
    /// The plant's stalls, from their events.
    pub stalls: StallSummary,
    /// The missed cycles per cause (`late_release`, `wake`, `compute`, `delivery`,
    /// `unanswered`; see `common::round_trip`), summing to `missed_cycles`; real time only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub missed_by_cause: Option<BTreeMap<&'static str, u64>>,
    /// Samples lost per link, from sequence gaps at every subscriber, and at the recorder.
    pub dropped: BTreeMap<String, u64>,
    /// Samples received by the monitor per link.
    pub samples: BTreeMap<String, u64>,
    /// The links whose sequence numbers, as the monitor received them (or as the file holds
    /// them), have gaps: numbers missing (`lost`, also in `dropped`) or going backwards
    /// (`out_of_order`: a sample that came late, or a damaged number). Absent when every link
    /// is gapless.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub sequence_gaps: BTreeMap<String, SequenceGaps>,
    /// Ticks.
    pub ticks: u64,
    /// The pendulum stayed up.
    pub stable: bool,
    /// When it fell [s], if it did.
    pub fell_at_s: Option<f64>,
    /// The indexes (`metrics`) and the LESO errors stop before this plant time [s], and the
    /// statistics of the truth (`stable`, `fell_at_s`, `max_abs_u`, `peak_cart_error`) end with
    /// it: the safety supervisor tripped at it, and from it on the force is zero and the
    /// pendulum the rig's, not the controller's (`common::sim::Scorer`). Absent when they cover
    /// every tick. The counts and the timing cover the whole run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub indexes_cut_at_s: Option<f64>,
    /// Largest |u| applied [N].
    pub max_abs_u: f64,
    /// Largest |e3| [m].
    pub peak_cart_error: f64,
    /// Eq-24 singularity-guard activations.
    pub guard_activations: u64,
    /// The safety supervisor's trips (at most one per run: the trip latches), from the trip
    /// events of the run.
    pub trips: Vec<TripLine>,
    /// The live parameter changes (`monitor run --set`, a viewer's), each as the process that
    /// held the parameter ended it: tick, time, name, old and new value, applied or refused.
    /// Absent when there was none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub param_changes: Vec<ParamChangeLine>,
    /// The safety rules that were off for the whole run, each a sentence that starts with the
    /// rule (`common::safety::Safety::rules_off`: the supervisor disabled, a watchdog not
    /// shorter than the run); absent when every rule was on.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub safety_off: Vec<String>,
    /// Stopped early by Ctrl-C or SIGTERM.
    pub interrupted: bool,
    /// Why a child crashed, if one did.
    pub crash: Option<String>,
    /// Exit status of each child.
    pub exits: BTreeMap<String, String>,
    /// Start-up [ms]: from the start of `monitor run` (the top of `run::run_plan`, after the
    /// options were parsed) to the plant's first tick (the stamp of its first truth), both on the
    /// `CLOCK_MONOTONIC` every process reads; typically 30-60 ms. Measured live only: a
    /// recording does not hold it (`monitor analyze` leaves it out), nor a run without a tick.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub startup_ms: Option<f64>,
    /// Shutdown [ms]: from the plant's last tick (the stamp of its last truth) to just before
    /// this report is written: the Stop handshake, the children's exits, the timing log and the
    /// recording finished and synced; typically 20-60 ms. Writing report.json and report.md and
    /// the monitor's own exit come after it. Live only, as `startup_ms`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shutdown_ms: Option<f64>,
    /// The real-time settings each child applied.
    pub rt: BTreeMap<String, serde_json::Value>,
    /// The injected faults (the stall included).
    pub faults: common::faults::Faults,
    /// Every event of the run.
    pub events: EventSummary,
    /// The plant-time window analysed, when not the whole run.
    #[serde(skip_serializing_if = "Window::is_all")]
    pub window: Window,
    /// The rig the plant drove and what it counted, from the plant's counters (unknown without
    /// a provenance record).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig: Option<RigReport>,
    /// The rig's calibration recorded with the run (`monitor run --rig-calibration`): what
    /// gives the truth's `raw_*` counts their meaning, attached to `run.mcap` as `rig.toml`.
    /// Set by the caller (the run from its plan, `monitor analyze` from the attachment).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig_calibration: Option<RigCalibration>,
    /// The machine the run ran on, when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub machine: Option<Machine>,
    /// Each process's scheduling as the OS reported it (policy, priority, affinity, locked
    /// memory, timer slack, debug build), when known.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub in_force: BTreeMap<String, InForce>,
    /// Resident memory of each process at the start and at the end [kB].
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub resident_kb: BTreeMap<String, Resident>,
    /// The machine's floor measured just before, in the same sitting (`monitor soak`), and the
    /// plant's lateness as a ratio to it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub floor: Option<Floor>,
    /// The competing load that ran beside the loop (`--load`), if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load: Option<String>,
    /// The verdict against the run's limits, when it was judged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verdict: Option<Verdict>,
    /// What this report could not know, or where it differs from the live one.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// The live view (`--live`): where it served and what each viewer was sent and missed.
    /// A viewer's misses are its own, never a lost sample of the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<LiveViewers>,
    /// A run across two hosts (`monitor run --remote`): the rig box, what each bridge moved
    /// and lost, and the network's round trip on the monitor's clock. Every timing figure
    /// of [`timing`](Self::timing) is then the rig box's alone: `monitor_lag`, which would
    /// compare the two hosts' clocks, is left out (`crate::timing::crosses_hosts`), and
    /// `startup_ms`/`shutdown_ms` are the monitor's, the network's delay included.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remote: Option<link::protocol::remote::BridgeStats>,
    /// Findings about the recording itself (`monitor analyze`): CRCs that a file of this
    /// harness always has but this one lacks, so that nothing checked the bytes its numbers
    /// come from. Absent for an intact file and for a live run.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub integrity: Vec<String>,
}

/// The live view of a run ([`Report::live`]).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct LiveViewers {
    /// The address it served.
    pub addr: String,
    /// Messages the loop could not hand to the server (real time, its queue full).
    pub hub_dropped: u64,
    /// Connections refused (not a Foxglove viewer, too many, a failed handshake).
    pub refused: u64,
    /// Every viewer, in the order they came.
    pub viewers: Vec<Viewer>,
}

/// One viewer of a live run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Viewer {
    /// Its address.
    pub addr: String,
    /// Messages queued for it.
    pub sent: u64,
    /// Messages it missed: its queue was full, since it read too slowly or stopped reading.
    pub dropped: u64,
    /// Parameter changes it asked for.
    pub set_requests: u64,
    /// Why it went, if it did before the end.
    pub closed: Option<String>,
}

/// The gaps in one link's sequence numbers ([`Report::sequence_gaps`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SequenceGaps {
    /// Numbers missing.
    pub lost: u64,
    /// Samples with a number below the next one expected.
    pub out_of_order: u64,
}

/// A rig calibration recorded with a run: which attachment, how long, its CRC, so that two
/// runs' calibrations compare at a glance.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RigCalibration {
    /// The attachment of `run.mcap` (and file of the output directory) that holds it:
    /// `rig.toml`.
    pub file: String,
    /// Its length [bytes].
    pub bytes: u64,
    /// Its CRC-32/ISO-HDLC (the zlib CRC, the one MCAP uses), as `0x` and 8 hex digits.
    pub crc32: String,
}

impl RigCalibration {
    /// The calibration `data` recorded as `file`.
    pub fn of(file: &str, data: &[u8]) -> Self {
        Self {
            file: file.to_owned(),
            bytes: data.len() as u64,
            crc32: format!("{:#010x}", crc32fast::hash(data)),
        }
    }
}

/// The rig of a run, as the plant saw it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RigReport {
    /// The rig, as given to `--rig` (`sim`, `udp://127.0.0.1:9100`, ...).
    pub rig: String,
    /// What the plant's driver counted: reads, writes, readings missing (recorded invalid),
    /// requests sent again, packets refused by reason.
    pub counts: common::rig::RigStats,
    /// A wire driver's read round trips [us] (a benchmark number); `None` for the simulation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub round_trip_us: Option<common::rig::RoundTrip>,
    /// Whether the plant left the rig with zero force and its safe stop.
    pub safe_stopped: bool,
    /// What the rig itself counted, when it was the emulator `monitor run` started (a real
    /// rig's own counters are its firmware's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig_side: Option<rig::emulator::EmulatorStats>,
}

impl RigReport {
    fn of(p: &PlantStats, rig_side: Option<rig::emulator::EmulatorStats>) -> Self {
        Self {
            rig: p.rig.clone(),
            counts: p.rig_stats,
            round_trip_us: p.rig_round_trip,
            safe_stopped: p.safe_stopped,
            rig_side,
        }
    }

    /// `- the rig (emulator) counted: 1 session, ...`, when it did.
    fn markdown_rig_side(&self, o: &mut String) {
        let Some(e) = &self.rig_side else { return };
        let others: Vec<String> = [
            ("takeovers refused (another PC's Hello)", e.refused.busy),
            (
                "packets of another session (never applied)",
                e.rejected.foreign,
            ),
            ("forces clamped to its limit", e.refused.clamped),
            ("forces of no finite value refused", e.refused.non_finite),
            ("requests outside its tick window", e.refused.out_of_window),
            (
                "malformed, damaged or repeated packets",
                e.rejected.total() - e.rejected.foreign,
            ),
        ]
        .into_iter()
        .filter(|(_, n)| *n > 0)
        .map(|(k, n)| format!("{n} {k}"))
        .collect();
        let _ = writeln!(
            o,
            "- the rig (emulator) counted: {} sessions, {} samples answered, {} forces, {} safe \
             stops, {} ended by silence; {}",
            e.sessions,
            e.samples,
            e.forces,
            e.safe_stops,
            e.idle_stops,
            if others.is_empty() {
                "nothing refused".to_owned()
            } else {
                others.join(", ")
            }
        );
    }

    /// `- rig: udp://...: 20001 reads, 186 readings missing (recorded invalid), ...`.
    fn markdown(&self, o: &mut String) {
        let c = &self.counts;
        let r = &c.rejected;
        let _ = write!(
            o,
            "- rig: {}: {} reads, {} readings missing (recorded invalid), {} writes",
            printable(&self.rig),
            c.reads,
            c.missing,
            c.writes
        );
        if self.round_trip_us.is_some() || c.retransmits > 0 || r.total() > 0 {
            let _ = write!(
                o,
                ", {} requests sent again, {} packets refused",
                c.retransmits,
                r.total()
            );
            let reasons: Vec<String> = [
                ("malformed", r.malformed),
                ("truncated", r.truncated),
                ("wrong version", r.wrong_version),
                ("bad checksum", r.bad_checksum),
                ("duplicate", r.duplicate),
                ("out of order", r.out_of_order),
                ("unexpected", r.unexpected),
                ("of another session", r.foreign),
                ("broken frames", r.framing),
            ]
            .into_iter()
            .filter(|(_, n)| *n > 0)
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
            if !reasons.is_empty() {
                let _ = write!(o, " ({})", reasons.join(", "));
            }
        }
        if c.unconfirmed > 0 {
            let _ = write!(
                o,
                ", {} writes unconfirmed (the force written recorded, flagged)",
                c.unconfirmed
            );
        }
        if c.refused.total() > 0 {
            let f = &c.refused;
            let _ = write!(
                o,
                ", the rig refused {} (busy {}, out of window {}, non-finite {}, clamped {})",
                f.total(),
                f.busy,
                f.out_of_window,
                f.non_finite,
                f.clamped
            );
        }
        if let Some(rt) = &self.round_trip_us {
            let _ = write!(
                o,
                "; wire round trip p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us ({} answered)",
                rt.p50_us, rt.p99_us, rt.p999_us, rt.max_us, rt.count
            );
        }
        let _ = writeln!(
            o,
            "; {}",
            if self.safe_stopped {
                "left with zero force in its safe stop"
            } else {
                "NOT LEFT IN ITS SAFE STOP"
            }
        );
    }
}

/// The bare loop's lateness beside the plant's: how much of the plant's lateness is the
/// machine's own.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Floor {
    /// The bare loop (`monitor baseline`), run just before with the plant's settings.
    pub baseline: Baseline,
    /// Plant lateness / bare-loop lateness at p50, p99, p99.9 and max (`None` where the bare
    /// loop measured 0).
    pub lateness_ratio: BTreeMap<&'static str, Option<f64>>,
}

impl Floor {
    fn of(baseline: &Baseline, plant: Option<&Quantiles>) -> Self {
        let b = &baseline.lateness;
        let ratio = |p: f64, f: f64| (f > 0.0).then(|| p / f);
        let lateness_ratio = plant.map_or_else(BTreeMap::new, |p| {
            BTreeMap::from([
                ("p50", ratio(p.p50, b.p50)),
                ("p99", ratio(p.p99, b.p99)),
                ("p99.9", ratio(p.p999, b.p999)),
                ("max", ratio(p.max, b.max)),
            ])
        });
        Self {
            baseline: baseline.clone(),
            lateness_ratio,
        }
    }
}

/// A link's samples after the last one the monitor received, which a process's own count shows
/// existed: what a process killed with samples in its tap took with it (lockstep), or what the
/// monitor stopped too early to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Tail {
    /// The link's topic stem.
    link: &'static str,
    /// Samples (kept samples, in a decimated file).
    n: u64,
    /// Whose count shows them.
    counted_by: &'static str,
}

/// The tail of each sample link that the monitor never received, from the processes' counters:
/// the truth from the plant's count of truth sent; the measurements from the controller's count
/// of those it received; the commands from the plant's count of those it received (or, if the
/// plant left no counters, the controller's of those it sent); the telemetry from the
/// controller's count of it sent, or, if the controller left no counters (killed), in lockstep
/// from the plant's count of commands, each of which the controller sent after making its
/// telemetry. A link without such a count, or an analysis through a window, gives none.
///
/// Each tail found gets a note, and so does a lockstep run whose plant left no counters.
fn unseen_tails(
    a: &Analysis,
    clock: Clock,
    facts: Option<&RunFacts>,
    notes: &mut Vec<String>,
) -> Vec<Tail> {
    let plant = facts.and_then(|f| f.plant_stats.as_ref());
    let controller = facts.and_then(|f| f.controller_stats.as_ref());
    if facts.is_some() && plant.is_none() && clock == Clock::Lockstep {
        notes.push(
            "plant-proc left no counters (it was killed?): truth@monitor is a lower bound, for \
             the truth still in its tap when it ended (up to one batch) is counted by no one"
                .to_owned(),
        );
    }
    let commands_received = plant.map(|p| p.links.command.numbered());
    let counts = [
        (
            "truth",
            plant.map(|p| (p.links.truth.sent, "plant-proc's count of truth sent")),
        ),
        (
            "measurement",
            controller.map(|c| {
                (
                    c.links.measurement.numbered(),
                    "controller-proc's count of measurements received",
                )
            }),
        ),
        (
            "command",
            commands_received
                .map(|n| (n, "plant-proc's count of commands received"))
                .or_else(|| {
                    controller.map(|c| (c.links.command.sent, "controller-proc's count sent"))
                }),
        ),
        (
            "telemetry",
            controller
                .map(|c| (c.links.telemetry.sent, "controller-proc's count sent"))
                .or_else(|| {
                    commands_received
                        .filter(|_| clock == Clock::Lockstep)
                        .map(|n| {
                            (
                                n,
                                "plant-proc's count of commands received, one telemetry sample \
                             made before each",
                            )
                        })
                }),
        ),
    ];
    let tails: Vec<Tail> = counts
        .into_iter()
        .filter_map(|(link, count)| {
            let (sent, counted_by) = count?;
            let n = a.unseen_tail(link, sent)?;
            (n > 0).then_some(Tail {
                link,
                n,
                counted_by,
            })
        })
        .collect();
    for t in &tails {
        notes.push(format!(
            "{n} {link} sample(s) after the last one the monitor received never reached it \
             ({by} shows them; a process killed with them in its tap takes them along): counted \
             lost on {link}@monitor",
            n = t.n,
            link = t.link,
            by = t.counted_by
        ));
    }
    tails
}

/// Samples lost per link: from sequence gaps at the monitor, and the `tails` it never received
/// (both counted on `LINK@monitor`), at each child (from its counters), and at the recorder.
fn losses(a: &Analysis, facts: Option<&RunFacts>, tails: &[Tail]) -> BTreeMap<String, u64> {
    let mut dropped: BTreeMap<String, u64> = a
        .links
        .iter()
        .map(|(k, v)| (format!("{k}@monitor"), v.lost))
        .collect();
    for t in tails {
        *dropped.entry(format!("{}@monitor", t.link)).or_default() += t.n;
    }
    if let Some(f) = facts {
        dropped.insert("recorder_queue".to_owned(), f.recorder_dropped);
    }
    if let Some(c) = facts.and_then(|f| f.controller_stats.as_ref()) {
        dropped.insert(
            "measurement@controller".to_owned(),
            c.links.measurement.lost,
        );
    }
    if let Some(p) = facts.and_then(|f| f.plant_stats.as_ref()) {
        dropped.insert("command@plant".to_owned(), p.links.command.lost);
    }
    dropped
}

/// The lines of a remote run: the hosts, which figures cross them, the network, what each
/// bridge moved and lost.
fn markdown_remote(r: &link::protocol::remote::BridgeStats, o: &mut String) {
    use link::protocol::remote::ControllerOn;
    let (host, rig) = r
        .rig_box
        .as_ref()
        .map_or(("an unknown host", "unknown"), |a| {
            (a.host.as_str(), a.rig.as_str())
        });
    let (who, here, clocks) = match r.controller_on {
        ControllerOn::RigBox => (
            "the plant and the controller ran on the rig box",
            "the monitor",
            "Every timing figure above is the rig box's clock alone; monitor_lag would compare \
             the two hosts' clocks and is left out",
        ),
        ControllerOn::Workstation => (
            "the plant ran on the rig box",
            "the controller and the monitor",
            "Every measurement and its command crossed the network. tick_lateness, round_trip, \
             force_age and the segments late_release and network are the plant's clock \
             (network: the round trip but late_release and compute, both ways across the \
             network and both bridges); compute and controller_exec are the controller's; wake \
             and delivery would compare the two clocks and are not measured, nor is monitor_lag",
        ),
    };
    let _ = writeln!(
        o,
        "- remote: {who} {} ({}, rig {}), {here} on {}. {clocks}; start-up and shutdown are the \
         monitor's clock, the network's delay included",
        printable(host),
        printable(&r.endpoint),
        printable(rig),
        printable(&r.monitor_host)
    );
    let n = &r.network;
    let _ = writeln!(
        o,
        "- network round trip (the monitor's clock, a query to the rig box's bridge every \
         100 ms): p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us ({} answered, {} \
         unanswered)",
        n.p50, n.p99, n.p999, n.max, n.count, n.unanswered
    );
    for (side, routes) in [("rig box", &r.rig), ("monitor", &r.monitor)] {
        let moved: Vec<String> = routes
            .iter()
            .map(|c| {
                let link = c.service.rsplit('/').next().unwrap_or(&c.service);
                let mut s = format!("{link} {} {}", c.way, c.forwarded);
                if c.lost > 0 {
                    let _ = write!(s, " ({} LOST at the bridge)", c.lost);
                }
                if c.undecodable > 0 {
                    let _ = write!(s, " ({} UNDECODABLE)", c.undecodable);
                }
                s
            })
            .collect();
        if moved.is_empty() {
            let _ = writeln!(o, "- {side}'s bridge: no counts (its link was lost first)");
        } else {
            let _ = writeln!(o, "- {side}'s bridge: {}", moved.join(", "));
        }
    }
    if let Some(why) = &r.stopped_because {
        let _ = writeln!(o, "- the rig box stopped the run: {}", printable(why));
    }
    if let Some(why) = &r.failure {
        let _ = writeln!(o, "- THE MONITOR'S BRIDGE FAILED: {}", printable(why));
    }
}

/// The links with gaps in their sequence numbers ([`Report::sequence_gaps`]).
fn sequence_gaps(a: &Analysis) -> BTreeMap<String, SequenceGaps> {
    a.links
        .iter()
        .filter(|(_, v)| v.lost > 0 || v.out_of_order > 0)
        .map(|(k, v)| {
            (
                (*k).to_owned(),
                SequenceGaps {
                    lost: v.lost,
                    out_of_order: v.out_of_order,
                },
            )
        })
        .collect()
}

/// Each process's scheduling in force, and a note for each debug build.
fn in_force(
    plant: Option<&PlantStats>,
    controller: Option<&ControllerStats>,
    facts: Option<&RunFacts>,
    notes: &mut Vec<String>,
) -> BTreeMap<String, InForce> {
    let mut in_force = BTreeMap::new();
    let forces = [
        ("plant", plant.and_then(|p| p.rt.in_force.clone())),
        ("controller", controller.and_then(|c| c.rt.in_force.clone())),
        ("monitor", facts.and_then(|f| f.monitor_in_force.clone())),
    ];
    for (name, f) in forces {
        if let Some(f) = f {
            if f.debug_build {
                notes.push(format!(
                    "DEBUG BUILD: the {name} was built without optimisation; its timing \
                     says little about a release build (cargo build --release)"
                ));
            }
            in_force.insert(name.to_owned(), f);
        }
    }
    in_force
}

/// The analysis's misses per cause, summing to `missed` (the plant's count): the plant may
/// have counted misses whose truth the recording lacks, never answered within the records.
fn misses_by_cause(a: &Analysis, missed: u64) -> Option<BTreeMap<&'static str, u64>> {
    a.missed_by_cause.clone().map(|mut by| {
        let extra = missed.saturating_sub(by.values().sum());
        *by.entry(Cause::Unanswered.name()).or_default() += extra;
        by
    })
}

/// What a report cannot know from the start: the facts a file without a provenance record
/// lacks, and what a window of plant time means.
fn first_notes(a: &Analysis, facts: Option<&RunFacts>) -> Vec<String> {
    let mut notes = Vec::new();
    if facts.is_none() {
        notes.push(
            "no provenance record (the monitor did not finish the file: it was killed, or the \
             file was recovered): the processes' own counters, exit statuses and real-time \
             settings are unknown, and the losses are only those the recording shows"
                .to_owned(),
        );
    }
    if !a.window.is_all() {
        notes.push(
            "restricted to a window of plant time: the indexes are means over its samples, the \
             processes' counters are for the whole run"
                .to_owned(),
        );
    }
    notes
}

/// Events other than start, ready and stop listed in `report.md` (all are in `report.json`).
const MARKDOWN_EVENTS: usize = 20;

impl Report {
    /// Builds the report of a run of `scenario` under `clock` from its analysis and, when they
    /// are known, the supervisor's facts (a file whose writer was killed has none).
    pub fn build(
        scenario: &Scenario,
        clock: Clock,
        a: &Analysis,
        facts: Option<&RunFacts>,
    ) -> Self {
        let ix = &a.summary.indexes;
        let st = &a.summary.stats;
        let mut notes = first_notes(a, facts);
        let plant_stats = facts.and_then(|f| f.plant_stats.as_ref());
        let controller_stats = facts.and_then(|f| f.controller_stats.as_ref());
        let tails = unseen_tails(a, clock, facts, &mut notes);
        let dropped = losses(a, facts, &tails);
        let missed = plant_stats.map_or(a.summary.missed_cycles, |p| p.missed_cycles);
        let in_force = in_force(plant_stats, controller_stats, facts, &mut notes);
        let rt = [
            ("plant", plant_stats.map(|p| &p.rt)),
            ("controller", controller_stats.map(|c| &c.rt)),
        ]
        .into_iter()
        .filter_map(|(name, applied)| Some((name.to_owned(), serde_json::to_value(applied?).ok()?)))
        .collect();
        let mut report = Self {
            scenario: scenario.name.clone(),
            controller: scenario.controller.kind().name(),
            case: scenario.case,
            clock: clock.name(),
            duration_s: scenario.duration_s,
            seed: scenario.seed,
            metrics: Metrics {
                iae_x1: ix.iae_x1,
                iae_x3: ix.iae_x3,
                eci: ix.eci,
                aice_100ms: ix.aice_100ms,
                aice_1ms: ix.aice_1ms,
            },
            leso: a.leso,
            timing: a.timing.clone(),
            achieved_rate_hz: a.achieved_rate_hz,
            missed_cycles: missed,
            overruns: plant_stats.map(|p| p.overruns),
            stalls: a.stalls,
            missed_by_cause: misses_by_cause(a, missed),
            dropped,
            samples: a
                .links
                .iter()
                .map(|(k, v)| ((*k).to_owned(), v.received))
                .collect(),
            sequence_gaps: sequence_gaps(a),
            ticks: a.ticks,
            stable: st.stable,
            fell_at_s: st.fell_at_s,
            indexes_cut_at_s: a
                .summary
                .cut_at_tick
                .map(|k| (k * scenario.tick_ns()) as f64 / 1e9),
            max_abs_u: st.max_abs_u,
            peak_cart_error: st.peak_cart_error,
            guard_activations: a.guard_activations,
            trips: a
                .trips
                .iter()
                .map(|(rule, tick, text)| TripLine {
                    rule: *rule,
                    tick: *tick,
                    text: text.clone(),
                })
                .collect(),
            param_changes: a.param_changes.clone(),
            safety_off: scenario
                .safety
                .rules_off(scenario.steps(), scenario.tick_ns()),
            interrupted: facts.is_some_and(|f| f.interrupted),
            crash: facts.and_then(|f| f.crash.clone()),
            exits: facts.map(|f| f.exits.clone()).unwrap_or_default(),
            startup_ms: None,
            shutdown_ms: None,
            rt,
            faults: scenario.faults,
            events: a.events.clone(),
            window: a.window,
            rig: plant_stats.map(|p| RigReport::of(p, facts.and_then(|f| f.rig_emulator_stats))),
            rig_calibration: None,
            machine: facts.and_then(|f| f.machine.clone()),
            in_force,
            resident_kb: facts.map(|f| f.resident.clone()).unwrap_or_default(),
            floor: facts
                .and_then(|f| f.baseline.as_ref())
                .map(|b| Floor::of(b, a.timing.get("tick_lateness"))),
            load: facts.and_then(|f| f.load.clone()),
            verdict: None,
            notes,
            live: None,
            remote: facts.and_then(|f| f.bridge.clone()),
            integrity: Vec::new(),
        };
        // Judged last, from the report itself: the same verdict live and offline.
        report.verdict = facts
            .and_then(|f| f.limits.as_ref())
            .map(|l| l.judge(&report));
        report
    }

    /// The Markdown summary (also what is printed).
    pub fn markdown(&self) -> String {
        let mut o = String::new();
        let m = &self.metrics;
        let _ = writeln!(
            o,
            "# Run report: {} ({}, case {}, {} clock, {} s)\n",
            printable(&self.scenario),
            self.controller,
            self.case.map_or_else(|| "-".to_owned(), |c| c.to_string()),
            self.clock,
            self.duration_s
        );
        let _ = writeln!(
            o,
            "| IAE x1 [rad] | IAE x3 [m] | ECI applied [N] | AICE@100ms applied [N] | AICE@1ms applied [N] |\n|---|---|---|---|---|\n| {:.4} | {:.4} | {:.4} | {:.4} | {:.5} |\n",
            m.iae_x1, m.iae_x3, m.eci, m.aice_100ms, m.aice_1ms
        );
        let _ = writeln!(
            o,
            "- stable: {}{}; max |u| applied {:.2} N; peak |e3| {:.3} m; guard activations {}",
            self.stable,
            self.fell_at_s
                .map_or_else(String::new, |t| format!(" (fell at {t:.2} s)")),
            self.max_abs_u,
            self.peak_cart_error,
            self.guard_activations
        );
        let _ = writeln!(
            o,
            "- LESO error: n1 rms {:.4} max {:.4}; n2 rms {:.4} max {:.4} ({} samples)",
            self.leso.n1_err_rms,
            self.leso.n1_err_max,
            self.leso.n2_err_rms,
            self.leso.n2_err_max,
            self.leso.samples
        );
        if let Some(t) = self.indexes_cut_at_s {
            let _ = writeln!(
                o,
                "- the indexes and the figures above stop at the safety trip at {t:.3} s: from \
                 it on the force is zero and the pendulum is the rig's, not the controller's"
            );
        }
        self.markdown_ticks(&mut o);
        if let Some(r) = &self.rig {
            r.markdown(&mut o);
            r.markdown_rig_side(&mut o);
        }
        if let Some(c) = &self.rig_calibration {
            let _ = writeln!(
                o,
                "- rig calibration recorded: {} ({} bytes, CRC-32 {}), attached to the run's \
                 MCAP: it gives the truth's raw_* counts their units",
                printable(&c.file),
                c.bytes,
                c.crc32
            );
        }
        if let Some(r) = &self.remote {
            markdown_remote(r, &mut o);
        }
        self.markdown_start_and_stop(&mut o);
        self.markdown_losses(&mut o);
        self.markdown_trips_and_ends(&mut o);
        self.markdown_notes_and_events(&mut o);
        self.markdown_timing(&mut o);
        self.markdown_conditions(&mut o);
        self.markdown_segments(&mut o);
        for (name, rt) in &self.rt {
            if let Some(w) = rt
                .get("warnings")
                .and_then(|w| w.as_array())
                .filter(|w| !w.is_empty())
            {
                let _ = writeln!(
                    o,
                    "\n- {name} real-time warnings: {}",
                    printable(
                        &w.iter()
                            .filter_map(|x| x.as_str())
                            .collect::<Vec<_>>()
                            .join("; ")
                    )
                );
            }
        }
        if let Some(v) = &self.verdict {
            let _ = write!(o, "\n{}", v.markdown());
        }
        o
    }

    /// The trips, the rules that were off, an interruption and a crash, for
    /// [`markdown`](Self::markdown).
    fn markdown_trips_and_ends(&self, o: &mut String) {
        for t in &self.trips {
            let _ = writeln!(
                o,
                "- SAFETY TRIP: rule {} at tick {}: {}",
                t.rule,
                t.tick,
                printable(link::protocol::trip_detail(&t.text))
            );
        }
        if !self.param_changes.is_empty() {
            let _ = writeln!(o, "- parameter changes: {}", self.param_changes.len());
            let _ = writeln!(
                o,
                "\n  | tick | t [s] | by | parameter | old | new | outcome |\n  |---|---|---|---|---|---|---|"
            );
            for c in &self.param_changes {
                let outcome = c.refused_because.as_ref().map_or_else(
                    || "applied".to_owned(),
                    |why| format!("refused: {}", printable(why)),
                );
                let _ = writeln!(
                    o,
                    "  | {} | {:.3} | {} | {} | {:?} | {:?} | {outcome} |",
                    c.tick,
                    c.t_s,
                    c.by,
                    printable(&c.name),
                    c.old,
                    c.new
                );
            }
            let _ = writeln!(o);
        }
        for off in &self.safety_off {
            let _ = writeln!(o, "- SAFETY RULE OFF for the whole run: {off}");
        }
        if self.interrupted {
            let _ = writeln!(
                o,
                "- interrupted: the run was stopped early; everything up to the stop is recorded"
            );
        }
        if let Some(c) = &self.crash {
            let _ = writeln!(o, "- CRASH: {}", printable(c));
        }
    }

    /// The conditions of the run (machine, scheduling in force, memory, floor, load), for
    /// [`markdown`](Self::markdown).
    fn markdown_conditions(&self, o: &mut String) {
        if let Some(m) = &self.machine {
            let _ = writeln!(o, "\n- machine: {}", printable(&m.summary()));
        }
        for (name, f) in &self.in_force {
            let _ = writeln!(o, "- {name}: {}", f.summary());
        }
        for (name, r) in &self.resident_kb {
            let _ = writeln!(
                o,
                "- {name} resident memory: {} kB at the start, {} kB at the end",
                r.start_kb, r.end_kb
            );
        }
        if let Some(l) = &self.load {
            let _ = writeln!(o, "- competing load: {l}");
        }
        if let Some(f) = &self.floor {
            let b = &f.baseline.lateness;
            let r = |k: &str| {
                f.lateness_ratio
                    .get(k)
                    .copied()
                    .flatten()
                    .map_or_else(|| "-".to_owned(), |x| format!("{x:.1}x"))
            };
            let _ = writeln!(
                o,
                "- machine floor (bare loop, {} ticks, {} overruns): lateness p50 {:.1} us, \
                 p99 {:.1} us, p99.9 {:.1} us, max {:.1} us; the plant's is {}, {}, {}, {} of it",
                f.baseline.ticks,
                f.baseline.overruns,
                b.p50,
                b.p99,
                b.p999,
                b.max,
                r("p50"),
                r("p99"),
                r("p99.9"),
                r("max")
            );
        }
    }

    /// The ticks, the rate, the missed cycles, overruns and stalls, for [`markdown`](Self::markdown).
    fn markdown_ticks(&self, o: &mut String) {
        let _ = writeln!(
            o,
            "- ticks {}; achieved rate {:.1} Hz (ticks released on time); missed cycles {}; \
             overruns {}",
            self.ticks,
            self.achieved_rate_hz,
            self.missed_cycles,
            self.overruns
                .map_or_else(|| "unknown".to_owned(), |n| n.to_string())
        );
        let st = &self.stalls;
        if let Some(first) = st.first_tick {
            let _ = writeln!(
                o,
                "- STALLS: {} ({} ticks, {:.1} ms in all, the longest {:.1} ms), the first at \
                 tick {first}",
                st.count, st.ticks, st.total_ms, st.longest_ms
            );
        }
    }

    /// The supervisor's start-up and shutdown, when measured (live), for
    /// [`markdown`](Self::markdown).
    fn markdown_start_and_stop(&self, o: &mut String) {
        let ms = |v: Option<f64>| v.map_or_else(|| "unknown".to_owned(), |v| format!("{v:.1} ms"));
        if self.startup_ms.is_some() || self.shutdown_ms.is_some() {
            let _ = writeln!(
                o,
                "- start-up {} (monitor start to the plant's first tick); shutdown {} (the \
                 plant's last tick to this report)",
                ms(self.startup_ms),
                ms(self.shutdown_ms)
            );
        }
    }

    /// The timing table, for [`markdown`](Self::markdown).
    fn markdown_timing(&self, o: &mut String) {
        let _ = writeln!(
            o,
            "\n| timing [us] | p50 | p90 | p99 | p99.9 | max | count |\n|---|---|---|---|---|---|---|"
        );
        for (k, q) in &self.timing {
            if Timer::from_tag(k).is_some_and(|t| self.not_measured(t)) {
                continue;
            }
            let _ = writeln!(
                o,
                "| {k} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} |",
                q.p50, q.p90, q.p99, q.p999, q.max, q.count
            );
        }
    }

    /// Whether `timer` is a round-trip segment this run's layout does not measure, and has no
    /// values: `network` on one host; `wake` and `delivery` with the controller on another
    /// host, where `network` stands for them (`common::round_trip::Segments::across_hosts`).
    fn not_measured(&self, timer: Timer) -> bool {
        let values = |t: Timer| self.timing.get(t.tag()).map_or(0, |q| q.count);
        values(timer) == 0 && segment_not_measured(timer, values(Timer::Network) > 0)
    }

    /// The round trip's segments and the misses attributed to each (real time only), for
    /// [`markdown`](Self::markdown). The plant's late release is shown by `tick_lateness`.
    fn markdown_segments(&self, o: &mut String) {
        let Some(by) = &self.missed_by_cause else {
            return;
        };
        let _ = writeln!(
            o,
            "\n| round trip, segment [us] | p50 | p99 | p99.9 | max | misses |\n|---|---|---|---|---|---|"
        );
        for cause in Cause::ALL {
            let timer = match cause {
                Cause::LateRelease => Some(Timer::TickLateness),
                Cause::Wake => Some(Timer::Wake),
                Cause::Compute => Some(Timer::Compute),
                Cause::Delivery => Some(Timer::Delivery),
                Cause::Network => Some(Timer::Network),
                Cause::Unanswered => None,
            };
            let misses = by.get(cause.name()).copied().unwrap_or(0);
            if misses == 0 && timer.is_some_and(|t| self.not_measured(t)) {
                continue;
            }
            match timer.and_then(|t| self.timing.get(t.tag())) {
                Some(q) => {
                    let _ = writeln!(
                        o,
                        "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {misses} |",
                        cause.name(),
                        q.p50,
                        q.p99,
                        q.p999,
                        q.max
                    );
                }
                None => {
                    let _ = writeln!(o, "| {} | - | - | - | - | {misses} |", cause.name());
                }
            }
        }
    }

    /// The losses, the sequence gaps and the integrity findings, for
    /// [`markdown`](Self::markdown).
    fn markdown_losses(&self, o: &mut String) {
        let drops: Vec<String> = self
            .dropped
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        let _ = writeln!(o, "- lost samples: {}", drops.join(", "));
        if let Some(l) = &self.live {
            let viewers: Vec<String> = l
                .viewers
                .iter()
                .map(|v| {
                    format!(
                        "{} sent {}, missed {}{}{}",
                        v.addr,
                        v.sent,
                        v.dropped,
                        if v.set_requests > 0 {
                            format!(", {} parameter changes asked", v.set_requests)
                        } else {
                            String::new()
                        },
                        v.closed
                            .as_ref()
                            .map_or_else(String::new, |c| format!(" ({c})"))
                    )
                })
                .collect();
            let _ = writeln!(
                o,
                "- live view at ws://{}: {} viewer(s){}; not handed to the server {}, \
                 connections refused {} (a viewer's misses are its own, not the run's)",
                l.addr,
                l.viewers.len(),
                if viewers.is_empty() {
                    String::new()
                } else {
                    format!(": {}", viewers.join("; "))
                },
                l.hub_dropped,
                l.refused
            );
        }
        if !self.sequence_gaps.is_empty() {
            let gaps: Vec<String> = self
                .sequence_gaps
                .iter()
                .map(|(link, g)| format!("{link} {} lost, {} out of order", g.lost, g.out_of_order))
                .collect();
            let _ = writeln!(o, "- SEQUENCE GAPS: {}", gaps.join("; "));
        }
        for f in &self.integrity {
            let _ = writeln!(o, "- INTEGRITY: {f}");
        }
    }

    /// The notes and the events, for [`markdown`](Self::markdown).
    fn markdown_notes_and_events(&self, o: &mut String) {
        for n in &self.notes {
            let _ = writeln!(o, "- note: {}", printable(n));
        }
        let kinds: Vec<String> = self
            .events
            .by_kind
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        let _ = writeln!(o, "- events: {} ({})", self.events.count, kinds.join(", "));
        // Every event that is not part of the start-up and stop handshake, one line each, up to
        // MARKDOWN_EVENTS; how many more there are (of every kind, listed or omitted in
        // report.json) from the counts per kind.
        let routine = ["ready", "start", "stop"];
        let notable = self.events.count
            - routine
                .iter()
                .filter_map(|k| self.events.by_kind.get(*k))
                .sum::<u64>();
        let mut shown = 0;
        for e in self
            .events
            .list
            .iter()
            .filter(|e| !routine.contains(&e.kind.as_str()))
            .take(MARKDOWN_EVENTS)
        {
            let _ = writeln!(
                o,
                "  - {:.3} s, {} {}: {} (value {})",
                e.t_s,
                e.sender,
                e.kind,
                printable(&e.text),
                e.value
            );
            shown += 1;
        }
        if notable > shown {
            let _ = writeln!(
                o,
                "  - … and {} more (report.json lists the first {MAX_LISTED} events)",
                notable - shown
            );
        }
    }

    /// Writes `report.json` and `report.md` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let j = dir.join("report.json");
        runtime::write_whole(&j, serde_json::to_string_pretty(self)?.as_bytes())
            .with_context(|| format!("writing {}", j.display()))?;
        let m = dir.join("report.md");
        runtime::write_whole(&m, self.markdown().as_bytes())
            .with_context(|| format!("writing {}", m.display()))?;
        Ok(())
    }

    /// `report.json` as a string.
    pub fn json(&self) -> Result<String> {
        Ok(serde_json::to_string_pretty(self)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::RunAnalysis;
    use common::control::ControllerKind;
    use link::{RunEvent, RunEventKind};
    use record::Record;

    /// The report of a lockstep run whose only records are a start, `n` missed-cycles events
    /// and a stop.
    fn report_with_events(n: u64) -> Report {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let mut fold = RunAnalysis::new(&s, Clock::Lockstep);
        let event = |kind, seq| {
            Record::Event(
                RunEvent {
                    seq,
                    ..RunEvent::new(kind, "x")
                },
                seq,
            )
        };
        fold.push(&event(RunEventKind::Start, 0));
        for k in 1..=n {
            fold.push(&event(RunEventKind::MissedCycles, k));
        }
        fold.push(&event(RunEventKind::Stop, n + 1));
        Report::build(&s, Clock::Lockstep, &fold.analysis(), None)
    }

    #[test]
    fn the_event_list_says_how_many_more_events_there_are() {
        // 1200 notable events: 20 listed, the rest counted, those past report.json's list too.
        let md = report_with_events(1200).markdown();
        assert_eq!(
            md.matches("missed-cycles: x (value 0)").count(),
            MARKDOWN_EVENTS
        );
        assert!(
            md.contains("  - … and 1180 more (report.json lists the first 1000 events)\n"),
            "{md}"
        );
        // All of them listed: no such line.
        let md = report_with_events(MARKDOWN_EVENTS as u64).markdown();
        assert_eq!(
            md.matches("missed-cycles: x (value 0)").count(),
            MARKDOWN_EVENTS
        );
        assert!(!md.contains("more (report.json"), "{md}");
    }
}
