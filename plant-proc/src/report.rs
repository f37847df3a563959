//! Counting the run as it goes, and reporting missed cycles and overruns at human rates:
//! at most one stderr line and one `MissedCycles` event a second, never one per cycle. A
//! safety trip is reported the tick it happens: one stderr line and one `Trip` event. A live
//! change of a safety limit is taken before its tick ([`take_params`]) and reported as one
//! `ParamChange` event, applied or refused ([`report_changes`]).

use anyhow::{Context, Result};
use common::rig::{Rig, RigStats, RoundTrip};
use common::safety::Trip;
use common::sim::PlantLoop;
use link::protocol::{Events, drain_params, param_event, trip_event};
use link::{ParamChange, RunEventKind, Rx};

/// Shortest interval between two reports [ns].
pub const REPORT_INTERVAL_NS: u64 = 1_000_000_000;

/// The run so far. The loops update it in place, so it is complete even when they fail.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Progress {
    /// Ticks finished (truth published).
    pub ticks: u64,
    /// Missed cycles so far (the rig's count).
    pub missed_cycles: u64,
    /// Real time: ticks released more than a period late.
    pub overruns: u64,
    /// `CLOCK_MONOTONIC` when the loop started [ns].
    pub started_ns: u64,
    /// `CLOCK_MONOTONIC` when the last tick finished [ns].
    pub finished_ns: u64,
    /// The supervisor's trip, once announced.
    pub trip: Option<Trip>,
    /// What the rig counted, at the end.
    pub rig_stats: RigStats,
    /// A wire driver's read round trips, at the end.
    pub rig_round_trip: Option<RoundTrip>,
    /// Whether the rig was left with its safe stop, at the end.
    pub safe_stopped: bool,
}

impl Progress {
    /// Wall time of the loop [s].
    pub fn wall_s(&self) -> f64 {
        self.finished_ns.saturating_sub(self.started_ns) as f64 * 1e-9
    }
}

/// What happened since the previous report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MissReport {
    /// New missed cycles.
    pub missed: u64,
    /// New overruns.
    pub overruns: u64,
    /// Missed cycles in all.
    pub missed_total: u64,
    /// Overruns in all.
    pub overruns_total: u64,
    /// Worst tick lateness since the previous report [ns].
    pub worst_lateness_ns: u64,
}

/// Turns running totals into at most one [`MissReport`] per [`REPORT_INTERVAL_NS`].
#[derive(Debug, Clone, Copy, Default)]
pub struct Throttle {
    last_ns: Option<u64>,
    missed: u64,
    overruns: u64,
    worst_lateness_ns: u64,
}

impl Throttle {
    /// Folds in one tick: the totals so far and this tick's lateness. Reports when something
    /// new happened and the previous report is at least an interval old (the first at once).
    pub fn observe(
        &mut self,
        now_ns: u64,
        missed_total: u64,
        overruns_total: u64,
        lateness_ns: u64,
    ) -> Option<MissReport> {
        self.worst_lateness_ns = self.worst_lateness_ns.max(lateness_ns);
        let news = missed_total > self.missed || overruns_total > self.overruns;
        let quiet = self
            .last_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= REPORT_INTERVAL_NS);
        (news && quiet).then(|| {
            self.last_ns = Some(now_ns);
            self.take(missed_total, overruns_total)
        })
    }

    /// What is not yet reported, at the end of the run.
    pub fn flush(&mut self, missed_total: u64, overruns_total: u64) -> Option<MissReport> {
        (missed_total > self.missed || overruns_total > self.overruns)
            .then(|| self.take(missed_total, overruns_total))
    }

    fn take(&mut self, missed_total: u64, overruns_total: u64) -> MissReport {
        let r = MissReport {
            missed: missed_total - self.missed,
            overruns: overruns_total - self.overruns,
            missed_total,
            overruns_total,
            worst_lateness_ns: self.worst_lateness_ns,
        };
        self.missed = missed_total;
        self.overruns = overruns_total;
        self.worst_lateness_ns = 0;
        r
    }
}

/// Prints `r` on stderr and publishes it as a `MissedCycles` event (`value` = new missed cycles).
pub fn announce(events: &mut Events, r: &MissReport, t_ns: u64) -> Result<()> {
    let text = format!(
        "{} missed cycles, {} overruns (totals {}, {})",
        r.missed, r.overruns, r.missed_total, r.overruns_total
    );
    eprintln!(
        "plant-proc: t = {:.3} s: {text}; worst lateness {} us",
        t_ns as f64 * 1e-9,
        r.worst_lateness_ns / 1_000
    );
    events
        .publish(RunEventKind::MissedCycles, r.missed, t_ns, &text)
        .context("publishing the missed-cycles event")
}

/// Announces the supervisor's trip once, the tick it happens: a stderr line and a `Trip`
/// event naming the rule and the tick.
pub fn watch_trip<R: Rig>(
    plant: &PlantLoop<R>,
    events: &mut Events,
    progress: &mut Progress,
    tick_ns: u64,
) -> Result<()> {
    if progress.trip.is_some() {
        return Ok(());
    }
    let Some(trip) = plant.trip() else {
        return Ok(());
    };
    progress.trip = Some(trip);
    let e = trip_event(&trip, trip.tick * tick_ns);
    eprintln!("plant-proc: safety trip: {}", e.text_str());
    events.send(e).context("publishing the trip event")
}

/// Takes the changes of the safety limits the monitor sent (`link::protocol::param`): each
/// waits for its tick in the `PlantLoop`, or is refused when its tick was sensed already. The
/// controller's names (the gains) are left to the controller. Once a tick, before it is sensed.
pub fn take_params<R: Rig>(plant: &mut PlantLoop<R>, params: &mut Rx<ParamChange>) -> Result<()> {
    drain_params(params, |c| {
        if common::safety::LIVE_LIMITS.contains(&c.name.as_str()) {
            plant.schedule(c);
        }
    })
    .context("reading the parameter changes")
}

/// Publishes each change of a safety limit applied or refused since the last call as a
/// `ParamChange` event (with a stderr line).
pub fn report_changes<R: Rig>(
    plant: &mut PlantLoop<R>,
    events: &mut Events,
    tick_ns: u64,
) -> Result<()> {
    for r in plant.take_changes() {
        let e = param_event(&r, tick_ns);
        eprintln!("plant-proc: {}", e.text_str());
        events.send(e).context("publishing a parameter change")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = REPORT_INTERVAL_NS;

    #[test]
    fn reports_at_most_once_a_second_and_loses_nothing() {
        let mut t = Throttle::default();
        assert_eq!(t.observe(0, 0, 0, 10), None);
        // The first news is reported at once.
        let r = t.observe(5, 1, 0, 20).unwrap();
        assert_eq!((r.missed, r.missed_total, r.worst_lateness_ns), (1, 1, 20));
        // More within the second: held back.
        for i in 0..100 {
            assert_eq!(t.observe(10 + i, 2 + i, 1, 0), None);
        }
        // A second later: everything since, in one report.
        let r = t.observe(5 + S, 101, 1, 0).unwrap();
        assert_eq!((r.missed, r.overruns, r.missed_total), (100, 1, 101));
        // Nothing new: no report, however long it has been.
        assert_eq!(t.observe(10 * S, 101, 1, 0), None);
        // The rest comes out at the end.
        assert_eq!(t.observe(10 * S + 1, 102, 1, 0).map(|r| r.missed), Some(1));
        assert_eq!(t.observe(10 * S + 2, 105, 1, 0), None);
        assert_eq!(t.flush(105, 1).map(|r| r.missed), Some(3));
        assert_eq!(t.flush(105, 1), None);
    }

    #[test]
    fn wall_time_of_the_loop() {
        let p = Progress {
            started_ns: 1_000_000_000,
            finished_ns: 3_500_000_000,
            ..Progress::default()
        };
        assert!((p.wall_s() - 2.5).abs() < 1e-12);
    }
}
