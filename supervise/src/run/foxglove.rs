//! The live view (`--live`): the run served to Foxglove while it runs, by the `live` crate's
//! server. Every record goes out on its link's channel with the bytes `run.mcap` holds for it
//! (encoded only while a viewer is subscribed to that channel), every event also as a
//! `foxglove.Log` message, and once a second the timing (lateness, round trip and its segments
//! over the last second and the run so far, the missed cycles by cause) and the status line; at
//! the end the verdict. A viewer never slows the loop: see `live::server` for the queues and
//! what is counted where.
//!
//! It is held by type beside the fold, not among `Consumers::others`: its once-a-second messages
//! read the fold, and what its viewers missed is theirs, not the run's, so it is reported in
//! `report.json`'s `live` (per viewer), never as a lost sample.

use super::params::ParamsPort;
use super::plan::Plan;
use anyhow::Result;
use link::{Clock, RunEventKind};
use live::channels::{self, Level};
use live::{Parameter, Server};
use observe::BadInput;
use observe::analysis::RunAnalysis;
use observe::analysis::events::sender_name;
use observe::limits::Verdict;
use observe::report::{LiveViewers, Report, Viewer};
use observe::timing::{Histograms, Quantiles, Samples, Timer};
use record::Record;
use serde_json::json;

/// The timers of the once-a-second timing message: the tick's lateness, the round trip and its
/// segments (`network` with the controller on another host), the controller's execution time.
const TIMED: [Timer; 7] = [
    Timer::TickLateness,
    Timer::RoundTrip,
    Timer::Wake,
    Timer::Compute,
    Timer::Delivery,
    Timer::Network,
    Timer::ControllerExec,
];

/// How often the timing and the status go out [ns of `CLOCK_MONOTONIC`].
const EVERY_NS: u64 = 1_000_000_000;

/// The live view of a run; see the module docs.
pub(crate) struct LiveView {
    server: Server,
    clock: Clock,
    period_ns: u64,
    /// This second's timing.
    interval: Histograms,
    /// When the next timing and status are due.
    next_ns: u64,
    /// The newest truth: its tick, plant time and the plant's missed cycles.
    last: (u64, u64, u64),
    /// The parameters as the viewers were last told them.
    told: Vec<(String, f64)>,
}

impl LiveView {
    /// Starts serving `plan`'s run, if `--live` asked for it.
    pub(crate) fn start(plan: &Plan) -> Result<Option<Self>> {
        let Some(lp) = plan.live else {
            return Ok(None);
        };
        let mut opts = live::Options::new(lp.addr);
        opts.name = format!("pendulum-hil {}", plan.prefix());
        // Lockstep has no deadline: the loop waits for the server as it waits for the disk.
        opts.lossless = plan.clock == Clock::Lockstep;
        // Steering the controller takes the URL printed below; any other viewer only watches.
        opts.token = Some(live::new_token()?);
        // An address this host cannot listen on is the option's fault: exit 2, as bad input.
        let server = Server::start(&opts).map_err(|e| BadInput(format!("{e:#}")))?;
        // Said even with --no-progress: with `--live 127.0.0.1:0` it is the only way to know
        // the port.
        eprintln!(
            "monitor: live view at {} (in Foxglove: Open connection, Foxglove WebSocket; \
             layout docs/foxglove/pendulum-hil.json; this URL may set parameters, ws://{} \
             only watches)",
            server.url(),
            server.local_addr()
        );
        Ok(Some(Self {
            server,
            clock: plan.clock,
            period_ns: plan.scenario.tick_ns(),
            interval: Histograms::new()?,
            next_ns: runtime::now_ns() + EVERY_NS,
            last: (0, 0, 0),
            told: Vec::new(),
        }))
    }

    /// Holds the start until a viewer has subscribed, for up to `--live-wait`, if given.
    pub(crate) fn wait_for_viewer(&self, plan: &Plan) {
        let Some(wait) = plan.live.and_then(|l| l.wait) else {
            return;
        };
        if self.server.wait_for_viewer(wait) {
            if !plan.quiet {
                eprintln!("monitor: a viewer subscribed; starting");
            }
        } else {
            eprintln!(
                "monitor: warning: no viewer subscribed within {}; starting without one",
                humantime::format_duration(wait)
            );
        }
    }

    /// Takes the next record: onto its link's channel, an event onto the log too.
    pub(crate) fn push(&mut self, r: &Record, samples: &Samples) {
        for (t, ns) in samples.iter() {
            self.interval.record(t, ns);
        }
        if let Record::Truth(t, _) = r {
            self.last = (t.seq, t.t_ns, t.missed_cycles);
        }
        let ch = channels::topic_channel(r.topic());
        if self.server.watched(ch) {
            self.server
                .publish(ch, r.log_time_ns(), channels::encode_record(r));
        }
        if let Record::Event(e, log_time) = r
            && self.server.watched(channels::LOG)
        {
            let level = match e.event_kind() {
                Some(RunEventKind::Fault | RunEventKind::Trip) => Level::Error,
                Some(RunEventKind::MissedCycles | RunEventKind::Stall) => Level::Warning,
                _ => Level::Info,
            };
            let text = format!(
                "{} (tick {}, t = {:.3} s)",
                e.text_str(),
                e.t_ns / self.period_ns.max(1),
                e.t_ns as f64 * 1e-9
            );
            let bytes = channels::encode_log(*log_time, level, &sender_name(e.code), &text);
            self.server.publish(channels::LOG, *log_time, bytes);
        }
    }

    /// After a pass of the loop at `now_ns`: once a second, the timing and the status.
    pub(crate) fn pass(&mut self, now_ns: u64, a: &RunAnalysis) {
        if now_ns < self.next_ns {
            return;
        }
        self.next_ns = now_ns + EVERY_NS;
        if self.server.watched(channels::TIMING) {
            let msg = self.timing(a);
            self.server
                .publish(channels::TIMING, now_ns, msg.to_string().into_bytes());
        }
        if self.server.watched(channels::STATUS) {
            let snap = crate::status::Snapshot::of(a, self.period_ns, self.last.2);
            let msg = json!({
                "phase": "running",
                "tick": self.last.0,
                "t_s": self.last.1 as f64 * 1e-9,
                "line": snap.line(),
                "missed": snap.missed,
                "lost": snap.dropped,
            });
            self.server
                .publish(channels::STATUS, now_ns, msg.to_string().into_bytes());
        }
        self.interval.reset();
    }

    fn timing(&self, a: &RunAnalysis) -> serde_json::Value {
        let mut msg = self.timing_series(a);
        if self.clock == Clock::Realtime
            && let Some(by) = a.missed_by_cause_so_far(self.last.2)
        {
            msg["missed_by_cause"] = json!(by);
        }
        msg
    }

    fn timing_series(&self, a: &RunAnalysis) -> serde_json::Value {
        let series = |h: &Histograms| -> serde_json::Value {
            TIMED
                .iter()
                .map(|&t| {
                    let q = Quantiles::of(h.histogram(t), h.clamped(t));
                    (
                        t.tag().to_owned(),
                        json!({"p50": q.p50, "p99": q.p99, "p99_9": q.p999, "max": q.max,
                               "count": q.count}),
                    )
                })
                .collect::<serde_json::Map<_, _>>()
                .into()
        };
        json!({
            "t_s": self.last.1 as f64 * 1e-9,
            "tick": self.last.0,
            "interval": series(&self.interval),
            "run": series(a.histograms()),
            "missed": self.last.2,
        })
    }

    /// After a pass of the loop: the viewers' parameter changes sent to the children through
    /// `params` (each to apply at `params.live_tick()`, the newest tick seen plus a margin; a
    /// refusal goes back to its viewer as an error status), and every parameter whose value in
    /// force changed since the viewers were last told, to those subscribed to it.
    pub(crate) fn steer(&mut self, params: &mut ParamsPort) {
        for req in self.server.take_requests() {
            let tick = params.live_tick();
            match params.set(&req.name, req.value, tick) {
                Ok(()) => {
                    let at = tick as f64 * params.tick_ns() as f64 * 1e-9;
                    self.server.status(
                        Some(req.client),
                        Level::Info,
                        &format!(
                            "{} = {:?} sent: applies before tick {tick} (t = {at:.3} s), and is \
                             recorded in run.mcap",
                            req.name, req.value
                        ),
                    );
                }
                Err(e) => {
                    self.server
                        .status(Some(req.client), Level::Error, &format!("not set: {e}"));
                    // The viewer's panel goes back to the value in force.
                    let now: Vec<Parameter> = params
                        .current()
                        .into_iter()
                        .filter(|(n, _)| *n == req.name)
                        .map(|(n, v)| Parameter::float64(n, v))
                        .collect();
                    self.server.parameters(now, Some((req.client, req.id)));
                }
            }
        }
        let now = params.current();
        if now != self.told {
            let changed: Vec<Parameter> = now
                .iter()
                .filter(|p| !self.told.contains(p))
                .map(|(n, v)| Parameter::float64(n.clone(), *v))
                .collect();
            self.server.parameters(changed, None);
            self.told = now;
        }
    }

    /// The end of the run, reported in `report`: the verdict on the status channel and as a
    /// Foxglove status, then the server stops (the viewers get what is queued for them); what
    /// each viewer was sent and missed.
    pub(crate) fn end(mut self, report: &Report) -> LiveViewers {
        let broken = report
            .verdict
            .as_ref()
            .map(Verdict::broken)
            .unwrap_or_default();
        let held = broken.is_empty() && report.stable;
        let summary = format!(
            "run ended at tick {}: {}; missed cycles {}, lost {}{}",
            self.last.0,
            if report.stable { "upright" } else { "FELL" },
            report.missed_cycles,
            report.dropped.values().sum::<u64>(),
            if broken.is_empty() {
                String::new()
            } else {
                format!("; LIMITS EXCEEDED: {}", broken.join("; "))
            }
        );
        if self.server.watched(channels::STATUS) {
            let msg = json!({
                "phase": "ended",
                "tick": self.last.0,
                "t_s": self.last.1 as f64 * 1e-9,
                "line": summary,
                "verdict": {"held": held, "stable": report.stable, "broken": broken},
            });
            self.server.publish(
                channels::STATUS,
                runtime::now_ns(),
                msg.to_string().into_bytes(),
            );
        }
        let level = if held { Level::Info } else { Level::Error };
        self.server.status(None, level, &summary);
        let s = self.server.stop();
        LiveViewers {
            addr: s.addr,
            hub_dropped: s.hub_dropped,
            refused: s.refused,
            viewers: s
                .clients
                .into_iter()
                .map(|c| Viewer {
                    addr: c.addr,
                    sent: c.sent,
                    dropped: c.dropped,
                    set_requests: c.set_requests,
                    closed: c.closed,
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timing_channel_s_schema_names_the_series_and_causes_it_is_sent() {
        let tags: Vec<&str> = TIMED.iter().map(|t| t.tag()).collect();
        assert_eq!(tags, channels::TIMING_SERIES);
        let causes: Vec<&str> = common::round_trip::Cause::ALL
            .iter()
            .map(|c| c.name())
            .collect();
        assert_eq!(causes, channels::MISS_CAUSES);
    }
}
