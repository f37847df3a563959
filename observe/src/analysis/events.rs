//! The run's events, as the report lists them: every event, of a kind this build knows (by
//! name) or not (by number), so that events added later (a safety supervisor's trips, say)
//! show up in reports without a change here.

use std::collections::BTreeMap;

use link::protocol::Sender;
use link::{RunEvent, RunEventKind};
use serde::Serialize;

/// Events listed one by one in a report; more are counted (`omitted`).
pub const MAX_LISTED: usize = 1000;

/// One event, as listed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventEntry {
    /// Plant time of the event [s].
    pub t_s: f64,
    /// The sender's `CLOCK_MONOTONIC` stamp [ns].
    pub stamp_ns: u64,
    /// The monitor's receive time [ns].
    pub log_time_ns: u64,
    /// `plant`, `controller`, `monitor`, or `code N` for a sender this build does not know.
    pub sender: String,
    /// The kind's name (`start`, `stop`, …), or `kind N` for one this build does not know.
    pub kind: String,
    /// The sender's sequence number.
    pub seq: u64,
    /// Event-specific value.
    pub value: u64,
    /// Its text.
    pub text: String,
}

/// The events of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EventSummary {
    /// Events seen.
    pub count: u64,
    /// Events per kind name.
    pub by_kind: BTreeMap<String, u64>,
    /// The first [`MAX_LISTED`] events, in order.
    pub list: Vec<EventEntry>,
    /// Events beyond [`MAX_LISTED`].
    pub omitted: u64,
}

/// The real-time plant's stalls (its `Stall` events, `link::protocol::stall_event`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StallSummary {
    /// Stalls.
    pub count: u64,
    /// Ticks stalled in all (each an overrun and a missed cycle, none sensed).
    pub ticks: u64,
    /// Plant time stalled in all [ms] (`ticks` periods).
    pub total_ms: f64,
    /// The longest stall [ms].
    pub longest_ms: f64,
    /// The first stalled tick of the first stall, if any.
    pub first_tick: Option<u64>,
}

/// The fold over the stall events of a run whose tick is `tick_ns`.
#[derive(Debug, Clone, Copy, Default)]
pub struct StallLog {
    tick_ns: u64,
    summary: StallSummary,
    longest_ticks: u64,
}

impl StallLog {
    /// An empty fold for a run whose tick is `tick_ns`.
    pub fn new(tick_ns: u64) -> Self {
        Self {
            tick_ns,
            ..Self::default()
        }
    }

    /// Folds in one event (only stalls count).
    pub fn push(&mut self, e: &RunEvent) {
        if e.event_kind() != Some(RunEventKind::Stall) {
            return;
        }
        let s = &mut self.summary;
        s.count += 1;
        s.ticks += e.value;
        self.longest_ticks = self.longest_ticks.max(e.value);
        s.first_tick.get_or_insert(e.t_ns / self.tick_ns.max(1));
        let ms = |ticks: u64| ticks as f64 * self.tick_ns as f64 * 1e-6;
        s.total_ms = ms(s.ticks);
        s.longest_ms = ms(self.longest_ticks);
    }

    /// The stalls so far.
    pub fn summary(&self) -> StallSummary {
        self.summary
    }
}

/// One live parameter change, as the process that held the parameter ended it (its
/// `ParamChange` event, `link::protocol::param_event`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParamChangeLine {
    /// The tick it named.
    pub tick: u64,
    /// That tick's plant time [s].
    pub t_s: f64,
    /// `controller` (a gain) or `plant` (a safety limit).
    pub by: String,
    /// The parameter.
    pub name: String,
    /// Its value before [in its unit].
    pub old: f64,
    /// The value asked for.
    pub new: f64,
    /// Whether it was applied.
    pub applied: bool,
    /// Why it was refused (as much as the event's text kept).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refused_because: Option<String>,
}

/// The parameter changes the events of a run whose tick is `tick_ns` report, in order.
#[derive(Debug, Clone, Default)]
pub struct ParamLog {
    tick_ns: u64,
    lines: Vec<ParamChangeLine>,
}

impl ParamLog {
    /// An empty fold for a run whose tick is `tick_ns`.
    pub fn new(tick_ns: u64) -> Self {
        Self {
            tick_ns,
            lines: Vec::new(),
        }
    }

    /// Folds in one event (only parameter changes count; at most [`MAX_LISTED`]).
    pub fn push(&mut self, e: &RunEvent) {
        let Some(c) = link::protocol::param_of(e, self.tick_ns) else {
            return;
        };
        if self.lines.len() >= MAX_LISTED {
            return;
        }
        let refused_because = match c.outcome {
            common::params::Outcome::Applied => None,
            common::params::Outcome::Refused(why) => Some(why),
        };
        self.lines.push(ParamChangeLine {
            tick: c.tick,
            t_s: e.t_ns as f64 * 1e-9,
            by: sender_name(e.code),
            applied: refused_because.is_none(),
            name: c.name,
            old: c.old,
            new: c.new,
            refused_because,
        });
    }

    /// The changes so far.
    pub fn lines(&self) -> &[ParamChangeLine] {
        &self.lines
    }
}

/// The name of a sender code.
pub fn sender_name(code: u32) -> String {
    Sender::from_code(code).map_or_else(|| format!("code {code}"), |s| s.name().to_owned())
}

/// The name of a kind value.
pub fn kind_name(kind: u32) -> String {
    RunEventKind::from_u32(kind).map_or_else(|| format!("kind {kind}"), |k| k.to_string())
}

/// The fold over events.
#[derive(Debug, Clone, Default)]
pub struct EventLog {
    summary: EventSummary,
}

impl EventLog {
    /// Folds in one event received at `log_time_ns`.
    pub fn push(&mut self, e: &RunEvent, log_time_ns: u64) {
        let kind = kind_name(e.kind);
        self.summary.count += 1;
        *self.summary.by_kind.entry(kind.clone()).or_insert(0) += 1;
        if self.summary.list.len() < MAX_LISTED {
            self.summary.list.push(EventEntry {
                t_s: e.t_ns as f64 * 1e-9,
                stamp_ns: e.stamp_ns,
                log_time_ns,
                sender: sender_name(e.code),
                kind,
                seq: e.seq,
                value: e.value,
                text: e.text_str().to_owned(),
            });
        } else {
            self.summary.omitted += 1;
        }
    }

    /// The events so far.
    pub fn summary(&self) -> EventSummary {
        self.summary.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_kinds_and_senders_are_listed_by_number() {
        let mut log = EventLog::default();
        let mut stop = RunEvent::new(RunEventKind::Stop, "plant stopped after 3 ticks");
        stop.code = Sender::Plant.code();
        stop.t_ns = 3_000_000;
        log.push(&stop, 10);
        // A kind this build does not know (a supervisor's trip, say), from a new sender.
        let mut trip = RunEvent::new(RunEventKind::Fault, "track limit: x3 = 0.41 m at tick 2");
        trip.kind = 42;
        trip.code = 9;
        trip.value = 2;
        log.push(&trip, 11);
        let s = log.summary();
        assert_eq!(s.count, 2);
        assert_eq!(s.by_kind["stop"], 1);
        assert_eq!(s.by_kind["kind 42"], 1);
        assert_eq!(s.list[0].sender, "plant");
        assert!((s.list[0].t_s - 0.003).abs() < 1e-15);
        assert_eq!(
            (s.list[1].kind.as_str(), s.list[1].sender.as_str()),
            ("kind 42", "code 9")
        );
        assert_eq!(s.list[1].text, "track limit: x3 = 0.41 m at tick 2");
        for _ in 0..MAX_LISTED {
            log.push(&stop, 12);
        }
        let s = log.summary();
        assert_eq!((s.list.len(), s.omitted), (MAX_LISTED, 2));
    }

    #[test]
    fn stalls_are_counted_with_their_total_longest_and_first_tick() {
        let mut log = StallLog::new(1_000_000);
        log.push(&RunEvent::new(RunEventKind::Stop, "not a stall"));
        assert_eq!(log.summary(), StallSummary::default());
        for (first_tick, ticks) in [(3902, 1302), (9000, 40)] {
            let mut e = RunEvent::new(RunEventKind::Stall, "woke late");
            e.t_ns = first_tick * 1_000_000;
            e.value = ticks;
            log.push(&e);
        }
        let s = log.summary();
        assert_eq!((s.count, s.ticks, s.first_tick), (2, 1342, Some(3902)));
        // 1342 ticks of 1 ms; the longest is 1302 of them.
        assert!((s.total_ms - 1342.0).abs() < 1e-9);
        assert!((s.longest_ms - 1302.0).abs() < 1e-9);
    }
}
