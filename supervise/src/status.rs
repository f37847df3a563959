//! The live status of a run: elapsed time, the achieved rate, the tails of lateness and round
//! trip so far, missed cycles and lost samples.
//!
//! On a terminal it is a progress bar whose message is refreshed about once a second. Off a
//! terminal (a CI job, `nohup`) it is a plain line on stderr every `--status-every` (10 s by
//! default), so a log shows
//! a long run as it goes. Warnings of missed cycles are limited to one per [`WARN_EVERY`], each
//! saying how many were missed since the last one. The numbers come from the live fold (the
//! same histograms the report is built from), read when a status is due, never per sample.
//!
//! A safety trip is said at once, the pass of the loop that reads its event: `TRIPPED watchdog
//! at 4.246 s: force zero, rig stopped (...); the indexes stop here; the run ends at tick 5246,
//! 1s after the trip`, and every later status starts with `TRIPPED watchdog at 4.246 s`.

use common::safety::Safety;
use observe::analysis::RunAnalysis;
use observe::timing::{Quantiles, Timer};
use std::fmt::Write as _;
use std::io::IsTerminal as _;
use std::time::{Duration, Instant};

/// How often a terminal status is refreshed.
pub const REFRESH_EVERY: Duration = Duration::from_secs(1);

/// The shortest interval between two warnings of missed cycles.
pub const WARN_EVERY: Duration = Duration::from_secs(10);

/// Where the status goes.
enum Out {
    Bar(indicatif::ProgressBar),
    Lines,
    Off,
}

/// The live status; see the module docs.
pub struct Status {
    out: Out,
    every: Duration,
    started: Instant,
    last: Instant,
    period_ns: u64,
    steps: u64,
    warned: Option<Instant>,
    missed_at_warning: u64,
    /// Ticks the run goes on after a trip (`None`: to its end).
    trip_tail: Option<u64>,
    /// `TRIPPED watchdog at 4.246 s`, once a trip was seen.
    tripped: Option<String>,
}

/// One status, as printed.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Ticks so far.
    pub ticks: u64,
    /// Ticks released on time per second of wall time [Hz].
    pub rate_hz: f64,
    /// Plant tick lateness so far [us].
    pub lateness: Quantiles,
    /// Round trip so far [us].
    pub round_trip: Quantiles,
    /// Missed cycles so far.
    pub missed: u64,
    /// Samples lost so far at the monitor.
    pub dropped: u64,
}

impl Snapshot {
    /// The status of the live fold `a`, whose plant ticks every `period_ns`.
    pub fn of(a: &RunAnalysis, period_ns: u64, missed: u64) -> Self {
        let h = a.histograms();
        let late = h.histogram(Timer::TickLateness);
        let span_s = a.truth_span_s();
        // Lockstep ticks are not paced: every one of them counts.
        let on_time = if late.is_empty() {
            a.ticks_so_far()
        } else {
            late.count_between(0, period_ns)
        };
        Self {
            ticks: a.ticks_so_far(),
            rate_hz: if span_s > 0.0 {
                on_time as f64 / span_s
            } else {
                0.0
            },
            lateness: Quantiles::of(late, h.clamped(Timer::TickLateness)),
            round_trip: Quantiles::of(h.histogram(Timer::RoundTrip), h.clamped(Timer::RoundTrip)),
            missed,
            dropped: a.lost_so_far(),
        }
    }

    /// `1000.0 Hz | lateness p99/p99.9 23/165 us | round trip 553/1154 us | missed 7 |
    /// dropped 0` (the round trip's p99 and p99.9 too).
    pub fn line(&self) -> String {
        let mut s = format!("{:.1} Hz", self.rate_hz);
        if self.lateness.count > 0 {
            let _ = write!(
                s,
                " | lateness p99/p99.9 {:.0}/{:.0} us",
                self.lateness.p99, self.lateness.p999
            );
        }
        if self.round_trip.count > 0 {
            let _ = write!(
                s,
                " | round trip {:.0}/{:.0} us",
                self.round_trip.p99, self.round_trip.p999
            );
        }
        let _ = write!(s, " | missed {} | dropped {}", self.missed, self.dropped);
        s
    }
}

impl Status {
    /// A status for a run of `steps` ticks of `period_ns` under `safety`, a line every
    /// `line_every` off a terminal; `quiet` prints nothing.
    pub fn new(
        quiet: bool,
        line_every: Duration,
        steps: u64,
        period_ns: u64,
        safety: &Safety,
    ) -> Self {
        let out = if quiet {
            Out::Off
        } else if std::io::stderr().is_terminal() {
            let p = indicatif::ProgressBar::new(steps + 1);
            p.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:12}] {percent:>3}% | {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            Out::Bar(p)
        } else {
            Out::Lines
        };
        let every = match out {
            Out::Lines => line_every,
            _ => REFRESH_EVERY,
        };
        let now = Instant::now();
        Self {
            out,
            every,
            started: now,
            last: now,
            period_ns,
            steps,
            warned: None,
            missed_at_warning: 0,
            trip_tail: safety.trip_tail_ticks(period_ns),
            tripped: None,
        }
    }

    /// Says at once, the first time the fold holds a trip, that the supervisor tripped, what
    /// that did and how the run goes on; every later status line starts with it.
    fn trip(&mut self, a: &RunAnalysis) {
        if self.tripped.is_some() {
            return;
        }
        let Some((rule, tick, text)) = a.first_trip() else {
            return;
        };
        let t_s = *tick as f64 * self.period_ns as f64 * 1e-9;
        let head = format!("TRIPPED {rule} at {t_s:.3} s");
        let then = match self.trip_tail {
            Some(tail) => {
                let last = self.steps.min(tick.saturating_add(tail));
                if let Out::Bar(p) = &self.out {
                    p.set_length(last + 1);
                }
                self.steps = last;
                format!(
                    "the run ends at tick {last}, {} after the trip (--trip-tail; \
                     --continue-after-trip runs on)",
                    humantime::format_duration(Duration::from_nanos(
                        (last - tick).saturating_mul(self.period_ns)
                    ))
                )
            }
            None => "the run goes on to its end with zero force (--continue-after-trip)".to_owned(),
        };
        let text = format!(
            "monitor: {head}: force zero, rig stopped ({}); the indexes stop here; {then}",
            common::text::printable(link::protocol::trip_detail(text))
        );
        match &self.out {
            Out::Bar(p) => p.println(text),
            Out::Lines | Out::Off => eprintln!("{text}"),
        }
        self.tripped = Some(head);
    }

    /// Called on every pass of the monitor's loop: moves the bar, and when a status is due,
    /// reads the fold and shows it.
    pub fn update(&mut self, a: &RunAnalysis, tick: u64, missed: u64) {
        if let Out::Bar(p) = &self.out {
            p.set_position(tick);
        }
        // A trip is said even without a status (--no-progress): it changes what the run is.
        self.trip(a);
        if matches!(self.out, Out::Off) || self.last.elapsed() < self.every {
            return;
        }
        self.last = Instant::now();
        let snap = Snapshot::of(a, self.period_ns, missed);
        self.warn(&snap, tick);
        let line = match &self.tripped {
            Some(head) => format!("{head} | {}", snap.line()),
            None => snap.line(),
        };
        match &self.out {
            Out::Bar(p) => p.set_message(line),
            Out::Lines => eprintln!(
                "monitor: {} tick {}/{} | {line}",
                humantime::format_duration(Duration::from_secs(self.started.elapsed().as_secs())),
                tick,
                self.steps,
            ),
            Out::Off => {}
        }
    }

    /// Warns of cycles missed since the last warning, at most once per [`WARN_EVERY`].
    fn warn(&mut self, snap: &Snapshot, tick: u64) {
        let new = snap.missed.saturating_sub(self.missed_at_warning);
        if new == 0 || self.warned.is_some_and(|w| w.elapsed() < WARN_EVERY) {
            return;
        }
        self.warned = Some(Instant::now());
        self.missed_at_warning = snap.missed;
        let text = format!(
            "monitor: warning: {new} missed cycle(s) since the last warning ({} in all, at tick \
             {tick}); lateness p99.9 so far {:.0} us",
            snap.missed, snap.lateness.p999
        );
        match &self.out {
            Out::Bar(p) => p.println(text),
            _ => eprintln!("{text}"),
        }
    }

    /// Clears the bar.
    pub fn finish(self) {
        if let Out::Bar(p) = self.out {
            p.finish_and_clear();
        }
    }
}
