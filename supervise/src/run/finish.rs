//! The last phase of a run, once its children have stopped: the facts, the recording and the
//! timing log finished, the report written, and the verdict; then how the run failed, if it
//! did.

use super::feed::Feed;
use super::plan::Plan;
use super::prepare::Prepared;
use super::{Extras, Outcome};
use anyhow::{Result, bail};
use link::Clock;
use link::protocol::remote::BRIDGE_STATS_FILE;
use link::protocol::{ControllerStats, PlantStats, read_stats};
use observe::analysis::RunAnalysis;
use observe::consumer::Consumer;
use observe::provenance::{Resident, RunFacts};
use observe::report::Report;
use runtime::{Machine, Shutdown, now_ns};
use std::collections::BTreeMap;
use std::process::ExitStatus;

/// What a run ended with, beyond its records: gathered by the live loop and the stop.
#[derive(Debug, Default)]
pub(super) struct Ending {
    /// Why a child crashed, or the run failed without its plant's Stop.
    pub(super) crash: Option<String>,
    /// The first write error, which stopped the run.
    pub(super) write_error: Option<String>,
    /// The resident memory of every process, at the start and the end.
    pub(super) resident: BTreeMap<String, Resident>,
    /// How each child ended (`None`: killed).
    pub(super) exits: Vec<(String, Option<ExitStatus>)>,
    /// The rig emulator's own counters, with `--rig emulator`.
    pub(super) rig_emulator_stats: Option<rig::emulator::EmulatorStats>,
}

/// Finishes every consumer, writes the facts into the recording and the report into the output
/// directory, and judges the run; `started_ns` is the start of the report's `startup_ms`,
/// `shutdown` says whether the run was interrupted. Fails as the run failed: a write error
/// first (the run was stopped on it), then the consumers' and the report's own errors, a crash,
/// and a lockstep run that lost anything.
pub(super) fn report(
    plan: &Plan,
    run: Prepared,
    ending: Ending,
    started_ns: u64,
    shutdown: &Shutdown,
    extras: &Extras,
) -> Result<Outcome> {
    let Prepared { machine, feed, .. } = run;
    let Feed {
        mut consumers,
        last,
        ..
    } = feed;
    // A write error does not end the run's bookkeeping: everything that can still be written
    // is, and the first error is reported below. Everything is pushed: what the recorder
    // dropped is final.
    let others_finished = consumers.finish();
    let dropped = consumers.recording.dropped();
    let facts = facts(
        plan,
        &ending,
        machine,
        shutdown.requested(),
        dropped,
        extras,
    );
    let others_dropped = consumers.others_dropped();
    let analysis = consumers.analysis;
    let recorded = consumers.recording.close(facts.to_metadata());

    let mut report = build_report(plan, &analysis, &facts, started_ns);
    report.dropped.extend(others_dropped);
    if let Some(live) = consumers.live.take() {
        report.live = Some(live.end(&report));
    }
    let violations = report
        .verdict
        .as_ref()
        .map(observe::limits::Verdict::broken)
        .unwrap_or_default();
    let reported = report.write(&plan.out);
    if let Some(e) = ending.write_error {
        bail!(
            "{e}; the run was stopped at tick {}, the plant in its safe state; the files \
             in {} are readable up to the error (`monitor recover` finishes an unfinished \
             run.mcap)",
            last.tick,
            plan.out.display()
        );
    }
    others_finished?;
    recorded?;
    reported?;
    if let Some(c) = ending.crash {
        bail!("{c}; what was recorded is in {}", plan.out.display());
    }
    if plan.clock == Clock::Lockstep
        && let Some(lost) = losses(&report.dropped)
    {
        bail!(
            "a lockstep run must lose nothing, but lost {lost}; what was recorded is in {}",
            plan.out.display()
        );
    }
    Ok(Outcome { report, violations })
}

/// The report of the run folded into `analysis`, with `facts`, and its start-up (from
/// `started_ns`) and shutdown (to now, as late as can be: only writing the report itself comes
/// after).
fn build_report(plan: &Plan, analysis: &RunAnalysis, facts: &RunFacts, started_ns: u64) -> Report {
    let mut report = Report::build(
        &plan.scenario,
        plan.clock,
        &analysis.analysis(),
        Some(facts),
    );
    report.rig_calibration = plan.calibration.as_ref().map(|(_, text)| {
        observe::report::RigCalibration::of(super::plan::RIG_CALIBRATION_FILE, text.as_bytes())
    });
    let ended_ns = now_ns();
    if let Some((first, last)) = analysis.truth_stamps() {
        // In ms, to the microsecond.
        let ms = |from: u64, to: u64| (to.saturating_sub(from) / 1_000) as f64 / 1e3;
        report.startup_ms = Some(ms(started_ns, first));
        report.shutdown_ms = Some(ms(last, ended_ns));
    }
    report
}

/// The facts of the run, as its provenance records them: `interrupted` whether a stop was
/// requested, `recorder_dropped` what the recording's queue dropped.
fn facts(
    plan: &Plan,
    ending: &Ending,
    machine: Machine,
    interrupted: bool,
    recorder_dropped: u64,
    extras: &Extras,
) -> RunFacts {
    let rt = &plan.rt;
    RunFacts {
        rt_requested: format!(
            "fifo={:?} controller_fifo={:?} mlockall={} plant_cpu={:?} controller_cpu={:?}",
            rt.plant_fifo, rt.controller_fifo, rt.mlockall, rt.plant_cpu, rt.controller_cpu
        ),
        interrupted: interrupted && ending.write_error.is_none(),
        crash: ending.write_error.clone().or_else(|| ending.crash.clone()),
        exits: ending
            .exits
            .iter()
            .map(|(n, s)| {
                (
                    n.clone(),
                    s.map_or_else(|| "killed".to_owned(), |s| s.to_string()),
                )
            })
            .collect(),
        plant_stats: read_stats::<PlantStats>(&plan.out.join("plant.json")),
        controller_stats: read_stats::<ControllerStats>(&plan.out.join("controller.json")),
        rig_emulator_stats: ending.rig_emulator_stats,
        bridge: plan
            .remote
            .as_ref()
            .and_then(|_| read_stats(&plan.out.join(BRIDGE_STATS_FILE))),
        recorder_dropped,
        machine: Some(machine),
        monitor_in_force: Some(runtime::InForce::probe()),
        resident: ending.resident.clone(),
        baseline: extras.baseline.clone(),
        load: extras.load.clone(),
        limits: Some(extras.limits.clone()),
    }
}

/// The links that lost anything, with their counts (`"3 on truth@monitor, 256 on
/// recorder_queue"`), or `None` if nothing was lost.
fn losses(dropped: &BTreeMap<String, u64>) -> Option<String> {
    let lost: Vec<String> = dropped
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(link, n)| format!("{n} on {link}"))
        .collect();
    (!lost.is_empty()).then(|| lost.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn losses_name_every_link_that_lost_anything() {
        let mut dropped = BTreeMap::from([
            ("truth@monitor".to_owned(), 0),
            ("recorder_queue".to_owned(), 0),
        ]);
        assert_eq!(losses(&dropped), None);
        dropped.insert("recorder_queue".to_owned(), 4605);
        dropped.insert("command@plant".to_owned(), 2);
        assert_eq!(
            losses(&dropped).as_deref(),
            Some("2 on command@plant, 4605 on recorder_queue")
        );
    }
}
