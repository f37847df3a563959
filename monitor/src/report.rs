//! `report.json` and `report.md` of a run, and the summary printed at the end.

use crate::run::LesoErrors;
use crate::timing::Quantiles;
use anyhow::{Context, Result};
use common::safety::TripRule;
use common::scenario::Scenario;
use common::sim::RunSummary;
use link::protocol::{ControllerStats, MonitorLinks, PlantStats};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Everything the report is built from.
pub struct ReportInputs<'a> {
    /// The scenario that ran.
    pub scenario: &'a Scenario,
    /// "realtime" or "lockstep".
    pub clock: &'static str,
    /// Indexes and statistics from the recorded truth.
    pub summary: RunSummary,
    /// LESO errors joined from telemetry and truth.
    pub leso: &'a LesoErrors,
    /// Timing quantiles [us] by histogram tag.
    pub timing: BTreeMap<&'static str, Quantiles>,
    /// Ticks per second of wall time.
    pub achieved_rate_hz: f64,
    /// The monitor's subscribers: samples received and lost, per link.
    pub monitor_links: MonitorLinks,
    /// Records dropped at the recorder's full queue.
    pub recorder_dropped: u64,
    /// The plant's stats file.
    pub plant_stats: Option<PlantStats>,
    /// The controller's stats file.
    pub controller_stats: Option<ControllerStats>,
    /// The safety trips announced on the events service: rule, tick, text.
    pub trips: Vec<(TripRule, u64, String)>,
    /// Stopped by Ctrl-C or SIGTERM.
    pub interrupted: bool,
    /// Why a child crashed, if one did.
    pub crash: Option<String>,
    /// Exit status of each child.
    pub exits: BTreeMap<String, String>,
}

/// The indexes of eqs 66-68.
#[derive(Debug, Serialize)]
pub struct Metrics {
    iae_x1: f64,
    iae_x3: f64,
    eci: f64,
    aice_100ms: f64,
    aice_1ms: f64,
}

/// LESO estimation errors over the run.
#[derive(Debug, Serialize)]
pub struct Leso {
    n1_err_rms: f64,
    n2_err_rms: f64,
    n1_err_max: f64,
    n2_err_max: f64,
    samples: u64,
}

/// A safety trip, as reported.
#[derive(Debug, Serialize)]
pub struct TripLine {
    /// The rule that tripped.
    pub rule: TripRule,
    /// The tick from which the force was zero.
    pub tick: u64,
    /// The plant's description.
    pub text: String,
}

/// `report.json`.
#[derive(Debug, Serialize)]
pub struct Report {
    scenario: String,
    controller: &'static str,
    case: Option<u8>,
    clock: &'static str,
    duration_s: f64,
    seed: u64,
    metrics: Metrics,
    leso: Leso,
    timing: BTreeMap<&'static str, Quantiles>,
    achieved_rate_hz: f64,
    /// Missed cycles counted by the plant.
    pub missed_cycles: u64,
    /// Samples lost per link, from sequence gaps at every subscriber, and at the recorder.
    pub dropped: BTreeMap<String, u64>,
    samples: BTreeMap<String, u64>,
    ticks: u64,
    stable: bool,
    fell_at_s: Option<f64>,
    max_abs_u: f64,
    peak_cart_error: f64,
    guard_activations: u64,
    /// The safety supervisor's trips (at most one per run: the trip latches).
    pub trips: Vec<TripLine>,
    /// Stopped early by Ctrl-C or SIGTERM.
    pub interrupted: bool,
    crash: Option<String>,
    exits: BTreeMap<String, String>,
    rt: BTreeMap<String, serde_json::Value>,
    faults: common::faults::Faults,
}

impl Report {
    /// Builds the report.
    pub fn build(i: &ReportInputs<'_>) -> Self {
        let ix = &i.summary.indexes;
        let st = &i.summary.stats;
        let n = i.leso.n.max(1) as f64;
        let links = i.monitor_links.each();
        let mut dropped: BTreeMap<String, u64> = links
            .iter()
            .map(|(k, c)| (format!("{k}@monitor"), c.lost))
            .collect();
        dropped.insert("recorder_queue".to_owned(), i.recorder_dropped);
        if let Some(c) = &i.controller_stats {
            dropped.insert(
                "measurement@controller".to_owned(),
                c.links.measurement.lost,
            );
        }
        if let Some(p) = &i.plant_stats {
            dropped.insert("command@plant".to_owned(), p.links.command.lost);
        }
        let missed = i
            .plant_stats
            .as_ref()
            .map_or(i.summary.missed_cycles, |p| p.missed_cycles);
        let mut rt = BTreeMap::new();
        let rts = [
            ("plant", i.plant_stats.as_ref().map(|p| &p.rt)),
            ("controller", i.controller_stats.as_ref().map(|c| &c.rt)),
        ];
        for (name, applied) in rts {
            if let Some(v) = applied.and_then(|r| serde_json::to_value(r).ok()) {
                rt.insert(name.to_owned(), v);
            }
        }
        Self {
            scenario: i.scenario.name.clone(),
            controller: i.scenario.controller.kind().name(),
            case: i.scenario.case,
            clock: i.clock,
            duration_s: i.scenario.duration_s,
            seed: i.scenario.seed,
            metrics: Metrics {
                iae_x1: ix.iae_x1,
                iae_x3: ix.iae_x3,
                eci: ix.eci,
                aice_100ms: ix.aice_100ms,
                aice_1ms: ix.aice_1ms,
            },
            leso: Leso {
                n1_err_rms: (i.leso.sum_sq[0] / n).sqrt(),
                n2_err_rms: (i.leso.sum_sq[1] / n).sqrt(),
                n1_err_max: i.leso.max[0],
                n2_err_max: i.leso.max[1],
                samples: i.leso.n,
            },
            timing: i.timing.clone(),
            achieved_rate_hz: i.achieved_rate_hz,
            missed_cycles: missed,
            dropped,
            samples: links
                .iter()
                .map(|(k, c)| ((*k).to_owned(), c.received))
                .collect(),
            ticks: i.summary.steps + 1,
            stable: st.stable,
            fell_at_s: st.fell_at_s,
            max_abs_u: st.max_abs_u,
            peak_cart_error: st.peak_cart_error,
            guard_activations: i.summary.guard_activations,
            trips: i
                .trips
                .iter()
                .map(|(rule, tick, text)| TripLine {
                    rule: *rule,
                    tick: *tick,
                    text: text.clone(),
                })
                .collect(),
            interrupted: i.interrupted,
            crash: i.crash.clone(),
            exits: i.exits.clone(),
            rt,
            faults: i.scenario.faults,
        }
    }

    /// The Markdown summary (also what is printed).
    pub fn markdown(&self) -> String {
        let mut o = String::new();
        let m = &self.metrics;
        let _ = writeln!(
            o,
            "# Run report: {} ({}, case {}, {} clock, {} s)\n",
            self.scenario,
            self.controller,
            self.case.map_or_else(|| "-".to_owned(), |c| c.to_string()),
            self.clock,
            self.duration_s
        );
        let _ = writeln!(
            o,
            "| IAE x1 [rad] | IAE x3 [m] | ECI [N] | AICE@100ms [N] | AICE@1ms [N] |\n|---|---|---|---|---|\n| {:.4} | {:.4} | {:.4} | {:.4} | {:.5} |\n",
            m.iae_x1, m.iae_x3, m.eci, m.aice_100ms, m.aice_1ms
        );
        let _ = writeln!(
            o,
            "- stable: {}{}; max |u| {:.2} N; peak |e3| {:.3} m; guard activations {}",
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
        let _ = writeln!(
            o,
            "- ticks {}; achieved rate {:.1} Hz; missed cycles {}",
            self.ticks, self.achieved_rate_hz, self.missed_cycles
        );
        let drops: Vec<String> = self
            .dropped
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        let _ = writeln!(o, "- lost samples: {}", drops.join(", "));
        for t in &self.trips {
            let _ = writeln!(
                o,
                "- SAFETY TRIP: rule {} at tick {}: {}",
                t.rule, t.tick, t.text
            );
        }
        if self.interrupted {
            let _ = writeln!(
                o,
                "- interrupted: the run was stopped early; everything up to the stop is recorded"
            );
        }
        if let Some(c) = &self.crash {
            let _ = writeln!(o, "- CRASH: {c}");
        }
        let _ = writeln!(
            o,
            "\n| timing [us] | p50 | p90 | p99 | p99.9 | max | count |\n|---|---|---|---|---|---|---|"
        );
        for (k, q) in &self.timing {
            let _ = writeln!(
                o,
                "| {k} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} |",
                q.p50, q.p90, q.p99, q.p999, q.max, q.count
            );
        }
        for (name, rt) in &self.rt {
            if let Some(w) = rt
                .get("warnings")
                .and_then(|w| w.as_array())
                .filter(|w| !w.is_empty())
            {
                let _ = writeln!(
                    o,
                    "\n- {name} real-time warnings: {}",
                    w.iter()
                        .filter_map(|x| x.as_str())
                        .collect::<Vec<_>>()
                        .join("; ")
                );
            }
        }
        o
    }

    /// Writes `report.json` and `report.md` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let j = dir.join("report.json");
        std::fs::write(&j, serde_json::to_string_pretty(self)?)
            .with_context(|| format!("writing {}", j.display()))?;
        let m = dir.join("report.md");
        std::fs::write(&m, self.markdown()).with_context(|| format!("writing {}", m.display()))?;
        Ok(())
    }

    /// `report.json` as a string.
    pub fn json(&self) -> Result<String> {
        Ok(serde_json::to_string_pretty(self)?)
    }
}
