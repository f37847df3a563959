//! Timing histograms of a run, written to `timing.hlog`.
//!
//! The file is an HdrHistogram interval log (the format of the Java `HistogramLogWriter`, read by
//! `HistogramLogProcessor`, HdrHistogram's plotters and [`read_log`]): a header with `StartTime`
//! and `BaseTime` (both the run's wall-clock start), then, about once a second, one interval line
//! per [`Timer`], tagged with [`Timer::tag`], holding the V2 + DEFLATE encoded histogram of the
//! values recorded in that interval. Interval start timestamps are seconds since the first
//! [`TimingLog::tick`] (so, relative to `BaseTime`), written with millisecond resolution.
//!
//! Values are nanoseconds, tracked from 1 ns to 60 s with 3 significant digits. Larger values
//! are clamped to 60 s and counted ([`Quantiles::clamped`]).
//!
//! What each timer measures is defined once, from the records ([`samples`]): the live monitor
//! feeds the same samples to this log and to the run's analysis (whose cumulative
//! [`Histograms`] give the report's [`Quantiles`], in microseconds), and `monitor analyze`
//! recomputes them from the file.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use anyhow::{Context, Result, anyhow};
use base64::Engine as _;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::interval_log::{
    IntervalLogIterator, IntervalLogWriterBuilder, LogEntry, Tag,
};
use hdrhistogram::serialization::{Deserializer, V2DeflateSerializer};
use link::NO_COMMAND;
use serde::{Deserialize, Serialize};

use link::Clock;
use record::Record;

/// Lowest discernible value (ns).
pub const LOWEST_NS: u64 = 1;

/// Highest trackable value (ns, = 60 s); larger values are clamped to it and counted.
pub const HIGHEST_NS: u64 = 60_000_000_000;

/// Significant decimal digits kept by every histogram.
pub const SIGNIFICANT_DIGITS: u8 = 3;

/// Length of one logged interval (ns).
pub const INTERVAL_NS: u64 = 1_000_000_000;

/// One measured duration of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Timer {
    /// How late each plant tick started (`tick_lateness`).
    TickLateness,
    /// Controller execution time per step (`controller_exec`).
    ControllerExec,
    /// Measurement publish → command received at the plant (`round_trip`).
    RoundTrip,
    /// Age of the force applied at a tick (`force_age`).
    ForceAge,
    /// Sample publish → received by the monitor (`monitor_lag`).
    MonitorLag,
    /// Round trip, segment: measurement published → the controller took it (`wake`).
    Wake,
    /// Round trip, segment: the controller took it → the command published (`compute`).
    Compute,
    /// Round trip, segment: the command published → the plant took it (`delivery`).
    Delivery,
    /// Round trip, segment, with the controller on another host: the way there and back
    /// (`network`; `wake` and `delivery` are not measured then).
    Network,
}

impl Timer {
    /// Every timer, in log order.
    pub const ALL: [Self; 9] = [
        Self::TickLateness,
        Self::ControllerExec,
        Self::RoundTrip,
        Self::ForceAge,
        Self::MonitorLag,
        Self::Wake,
        Self::Compute,
        Self::Delivery,
        Self::Network,
    ];

    /// The interval-log tag (and [`Histograms::quantiles`] key).
    pub const fn tag(self) -> &'static str {
        match self {
            Self::TickLateness => "tick_lateness",
            Self::ControllerExec => "controller_exec",
            Self::RoundTrip => "round_trip",
            Self::ForceAge => "force_age",
            Self::MonitorLag => "monitor_lag",
            Self::Wake => "wake",
            Self::Compute => "compute",
            Self::Delivery => "delivery",
            Self::Network => "network",
        }
    }

    /// The timer with this tag, if any.
    pub fn from_tag(tag: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.tag() == tag)
    }

    /// Position in [`Timer::ALL`].
    const fn index(self) -> usize {
        self as usize
    }
}

/// Summary of one histogram, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Median (µs).
    pub p50: f64,
    /// 90th percentile (µs).
    pub p90: f64,
    /// 99th percentile (µs).
    pub p99: f64,
    /// 99.9th percentile (µs).
    pub p999: f64,
    /// Largest value (µs; at most 60 s when values were clamped).
    pub max: f64,
    /// Number of values.
    pub count: u64,
    /// How many of them were above 60 s and recorded as 60 s.
    pub clamped: u64,
}

impl Quantiles {
    /// The quantiles of `h` (values in ns); all 0 for an empty histogram.
    pub fn of(h: &Histogram<u64>, clamped: u64) -> Self {
        let us = |ns: u64| ns as f64 / 1_000.0;
        Self {
            p50: us(h.value_at_quantile(0.5)),
            p90: us(h.value_at_quantile(0.9)),
            p99: us(h.value_at_quantile(0.99)),
            p999: us(h.value_at_quantile(0.999)),
            max: us(h.max()),
            count: h.len(),
            clamped,
        }
    }
}

/// A histogram with this module's bounds.
fn new_histogram() -> Result<Histogram<u64>> {
    Histogram::new_with_bounds(LOWEST_NS, HIGHEST_NS, SIGNIFICANT_DIGITS)
        .context("creating a histogram")
}

/// One histogram per [`Timer`], values above [`HIGHEST_NS`] clamped and counted.
#[derive(Debug, Clone)]
pub struct Histograms {
    timers: Vec<(Histogram<u64>, u64)>,
}

impl Histograms {
    /// Empty histograms.
    pub fn new() -> Result<Self> {
        Ok(Self {
            timers: Timer::ALL
                .iter()
                .map(|_| Ok((new_histogram()?, 0)))
                .collect::<Result<_>>()?,
        })
    }

    /// Records `ns` nanoseconds for `timer`; values above 60 s are recorded as 60 s and counted.
    pub fn record(&mut self, timer: Timer, ns: u64) {
        let (h, clamped) = &mut self.timers[timer.index()];
        if ns > HIGHEST_NS {
            *clamped += 1;
        }
        h.saturating_record(ns.min(HIGHEST_NS));
    }

    /// The histogram of `timer`.
    pub fn histogram(&self, timer: Timer) -> &Histogram<u64> {
        &self.timers[timer.index()].0
    }

    /// Values of `timer` clamped to 60 s so far.
    pub fn clamped(&self, timer: Timer) -> u64 {
        self.timers[timer.index()].1
    }

    /// The quantiles of every timer, keyed by tag.
    pub fn quantiles(&self) -> BTreeMap<&'static str, Quantiles> {
        Timer::ALL
            .iter()
            .zip(&self.timers)
            .map(|(t, (h, clamped))| (t.tag(), Quantiles::of(h, *clamped)))
            .collect()
    }

    /// Empties every histogram (the clamp counts too).
    pub fn reset(&mut self) {
        for (h, clamped) in &mut self.timers {
            h.reset();
            *clamped = 0;
        }
    }
}

/// The timing values one record carries: up to seven `(timer, ns)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Samples {
    values: [(Timer, u64); 7],
    len: usize,
}

impl Samples {
    const NONE: Self = Self {
        values: [(Timer::MonitorLag, 0); 7],
        len: 0,
    };

    fn push(&mut self, timer: Timer, ns: u64) {
        self.values[self.len] = (timer, ns);
        self.len += 1;
    }

    /// The same values without those of the timers that [`crosses_hosts`].
    #[must_use]
    pub fn on_one_host(&self) -> Self {
        let mut s = Self::NONE;
        for (timer, ns) in self.iter().filter(|(t, _)| !crosses_hosts(*t)) {
            s.push(timer, ns);
        }
        s
    }

    /// The values, in the order pushed.
    pub fn iter(&self) -> impl Iterator<Item = (Timer, u64)> + '_ {
        self.values[..self.len].iter().copied()
    }
}

/// Whether `timer` compares a stamp of the plant's or the controller's host with the
/// monitor's receive time: meaningless when they are two hosts, whose monotonic clocks have
/// unrelated origins (`monitor run --remote`; `RunAnalysis::across_hosts`). Only
/// `monitor_lag` does; every other timer is one process's or the plant's own join of stamps
/// taken on its host (see [`samples`]).
pub fn crosses_hosts(timer: Timer) -> bool {
    timer == Timer::MonitorLag
}

/// Whether `timer` is a round-trip segment that a run of its layout does not measure:
/// `network` on one host, `wake` and `delivery` with the controller on another host
/// (`across_hosts`: the run has `network` values), where `network` stands for them
/// (`common::round_trip::Segments::across_hosts`). The report's tables and the plot leave such
/// a segment out when it has no values.
pub fn segment_not_measured(timer: Timer, across_hosts: bool) -> bool {
    match timer {
        Timer::Network => !across_hosts,
        Timer::Wake | Timer::Delivery => across_hosts,
        _ => false,
    }
}

/// What each timer measures, from one record (its `log_time` is the monitor's receive time):
/// * `monitor_lag`: receive time minus the sender's stamp, for measurements, truth and
///   commands;
/// * `tick_lateness` (real time only: lockstep ticks are not paced; a stalled tick's too, so
///   that it compares with a bare loop's), `force_age` (once a command has been applied, not on
///   a stalled tick) and `round_trip` (on ticks with a fresh command): as the plant stamped them
///   in its truth;
/// * `wake`, `compute`, `delivery` (real time only, on ticks with a fresh command): the
///   segments of that same command's round trip, as the plant joined them in its truth
///   (`common::round_trip::Segments`: the plant has every stamp when it takes the command);
///   with the controller on another host (the truth's `network_ns` is set), `compute` and
///   `network` instead (`Segments::across_hosts`: `wake` and `delivery` would compare two
///   hosts' clocks);
/// * `controller_exec`: as the controller stamped it in its telemetry.
pub fn samples(r: &Record, clock: Clock) -> Samples {
    let mut s = Samples::NONE;
    match r {
        Record::Measurement(m, now) => s.push(Timer::MonitorLag, now.saturating_sub(m.stamp_ns)),
        Record::Truth(t, now) => {
            s.push(Timer::MonitorLag, now.saturating_sub(t.stamp_ns));
            if clock == Clock::Realtime {
                s.push(Timer::TickLateness, t.tick_lateness_ns);
            }
            // A tick of a plant stall is late like any (its lateness is how far past its
            // release the plant woke, as a bare loop's would be), but it took no command and
            // applied none fresh: no other timer's sample.
            if t.stalled() {
                return s;
            }
            if t.command_seq != NO_COMMAND {
                s.push(Timer::ForceAge, t.u_age_ns);
            }
            if t.round_trip_ns > 0 {
                s.push(Timer::RoundTrip, t.round_trip_ns);
                if clock == Clock::Realtime && t.network_ns > 0 {
                    s.push(Timer::Compute, t.compute_ns);
                    s.push(Timer::Network, t.network_ns);
                } else if clock == Clock::Realtime {
                    s.push(Timer::Wake, t.wake_ns);
                    s.push(Timer::Compute, t.compute_ns);
                    s.push(Timer::Delivery, t.delivery_ns);
                }
            }
        }
        Record::Command(c, now) => s.push(Timer::MonitorLag, now.saturating_sub(c.send_stamp_ns)),
        Record::Telemetry(tel, _) => s.push(Timer::ControllerExec, tel.exec_ns),
        Record::Event(..) => {}
    }
    s
}

/// Writes `timing.hlog`; see the module docs.
///
/// Call [`tick`](Self::tick) regularly (e.g. on every monitor loop) with the current
/// `CLOCK_MONOTONIC` time, starting right when the run starts: the first tick opens the first
/// interval (values recorded before it belong to that interval). `tick` never fails, so the
/// monitor loop is not stopped by the log: the first write error stops further writes and is
/// returned by [`finish`](Self::finish). Call `finish` at the end; dropping the log without it
/// also writes the last interval (errors are then printed to stderr).
pub struct TimingLog {
    out: BufWriter<File>,
    serializer: V2DeflateSerializer,
    path: PathBuf,
    /// Values of the current interval.
    interval: Histograms,
    /// Values above 60 s since the log started, per timer.
    clamped: [u64; Timer::ALL.len()],
    /// Monotonic time of the first tick (interval timestamps are relative to it).
    origin_ns: Option<u64>,
    /// Monotonic start of the current interval.
    interval_start_ns: u64,
    /// Latest monotonic time seen by `tick`.
    last_ns: u64,
    /// Values recorded since the current interval started.
    pending: u64,
    /// The first write error (no interval is written after it).
    error: Option<anyhow::Error>,
    finished: bool,
}

impl TimingLog {
    /// Creates `path` (normally `<run dir>/timing.hlog`) and writes the header; `start` is the
    /// run's wall-clock start, written as the log's `StartTime` and `BaseTime`.
    pub fn create(path: &Path, start: SystemTime) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut log = Self {
            out: BufWriter::new(file),
            serializer: V2DeflateSerializer::new(),
            path: path.to_owned(),
            interval: Histograms::new()?,
            clamped: [0; Timer::ALL.len()],
            origin_ns: None,
            interval_start_ns: 0,
            last_ns: 0,
            pending: 0,
            error: None,
            finished: false,
        };
        log.write_header(start)
            .with_context(|| format!("writing {}", log.path.display()))?;
        Ok(log)
    }

    fn write_header(&mut self, start: SystemTime) -> Result<()> {
        let tags: Vec<&str> = Timer::ALL.iter().map(|t| t.tag()).collect();
        IntervalLogWriterBuilder::new()
            .add_comment("[Histogram log format version 1.3]")
            .add_comment(&format!(
                "pendulum-hil monitor timing: values in nanoseconds, one interval per second \
                 per tag; tags: {}",
                tags.join(" ")
            ))
            .with_start_time(start)
            .with_base_time(start)
            .begin_log_with(&mut self.out, &mut self.serializer)?;
        // The column legend of the Java writer (readers skip it).
        self.out.write_all(
            b"\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\
              \"Interval_Compressed_Histogram\"\n",
        )?;
        self.out.flush()?;
        Ok(())
    }

    /// Records `ns` nanoseconds for `timer`; values above 60 s are recorded as 60 s and counted.
    pub fn record(&mut self, timer: Timer, ns: u64) {
        if ns > HIGHEST_NS {
            self.clamped[timer.index()] += 1;
        }
        self.interval.record(timer, ns);
        self.pending += 1;
    }

    /// Records the timing [`samples`] of `r`.
    pub fn record_samples(&mut self, samples: &Samples) {
        for (timer, ns) in samples.iter() {
            self.record(timer, ns);
        }
    }

    /// Advances the log to `now_mono_ns` (`CLOCK_MONOTONIC` ns). The first call opens the first
    /// interval; afterwards, once at least a second has passed since the current interval
    /// started, writes it (one line per timer) and starts the next one at `now_mono_ns`.
    /// Returns whether an interval was written. Times that go backwards are ignored. A write
    /// error is kept for [`finish`](Self::finish).
    pub fn tick(&mut self, now_mono_ns: u64) -> bool {
        if self.origin_ns.is_none() {
            self.origin_ns = Some(now_mono_ns);
            self.interval_start_ns = now_mono_ns;
            self.last_ns = now_mono_ns;
            return false;
        }
        self.last_ns = self.last_ns.max(now_mono_ns);
        if self.last_ns - self.interval_start_ns < INTERVAL_NS || self.error.is_some() {
            return false;
        }
        match self.write_interval() {
            Ok(()) => true,
            Err(e) => {
                self.error = Some(e);
                false
            }
        }
    }

    /// Writes the current interval `[interval_start, last]` of every timer and starts the next.
    fn write_interval(&mut self) -> Result<()> {
        let origin = self.origin_ns.unwrap_or(self.interval_start_ns);
        let start = Duration::from_nanos(self.interval_start_ns - origin);
        let length = Duration::from_nanos(self.last_ns - self.interval_start_ns);
        // A builder without headers writes nothing: it only wraps the open file again.
        let mut writer =
            IntervalLogWriterBuilder::new().begin_log_with(&mut self.out, &mut self.serializer)?;
        for timer in Timer::ALL {
            let tag = Tag::new(timer.tag()).ok_or_else(|| anyhow!("bad tag {}", timer.tag()))?;
            writer
                .write_histogram(self.interval.histogram(timer), start, length, Some(tag))
                .with_context(|| format!("writing interval of {}", timer.tag()))?;
        }
        self.interval.reset();
        self.out.flush()?;
        self.interval_start_ns = self.last_ns;
        self.pending = 0;
        Ok(())
    }

    /// The first write error (naming the file), as soon as it happened: no interval is
    /// written after it.
    pub fn failure(&self) -> Option<String> {
        self.error
            .as_ref()
            .map(|e| format!("writing {}: {e:#}", self.path.display()))
    }

    /// Values of `timer` clamped to 60 s so far.
    pub fn clamped(&self, timer: Timer) -> u64 {
        self.clamped[timer.index()]
    }

    /// Writes the last, partial interval (up to the latest tick) and flushes; returns the first
    /// write error of the run, if any. Later calls do nothing.
    pub fn finish(&mut self) -> Result<()> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        let result = match self.error.take() {
            Some(e) => Err(e),
            None => self.finish_file(),
        };
        result.with_context(|| format!("writing {}", self.path.display()))
    }

    fn finish_file(&mut self) -> Result<()> {
        if self.pending > 0 || self.last_ns > self.interval_start_ns {
            self.write_interval()?;
        }
        self.out.flush()?;
        self.out.get_ref().sync_all()?;
        Ok(())
    }
}

impl Drop for TimingLog {
    /// Fallback when [`finish`](TimingLog::finish) was not called.
    fn drop(&mut self) {
        if !self.finished
            && let Err(e) = self.finish()
        {
            eprintln!("monitor: {e:#}");
        }
    }
}

/// One interval histogram read back from a log.
#[derive(Debug, Clone)]
pub struct LoggedInterval {
    /// The interval's tag, if it has one.
    pub tag: Option<String>,
    /// Start of the interval relative to the log's `BaseTime` (ms resolution).
    pub start: Duration,
    /// Length of the interval (ms resolution).
    pub length: Duration,
    /// The values (ns).
    pub histogram: Histogram<u64>,
}

/// Reads every interval of an interval log, in file order. A last line without its newline
/// (its writer was stopped in the middle of it: a full disk, a kill) is not an interval and is
/// left out; every complete line before it is read.
pub fn read_log(path: &Path) -> Result<Vec<LoggedInterval>> {
    let mut text = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let complete = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    text.truncate(complete);
    let mut deserializer = Deserializer::new();
    let mut out = Vec::new();
    for entry in IntervalLogIterator::new(&text) {
        let entry = entry.map_err(|e| anyhow!("parsing {}: {e:?}", path.display()))?;
        let LogEntry::Interval(interval) = entry else {
            continue;
        };
        let tag = interval.tag().map(|t| t.as_str().to_owned());
        let what = || {
            format!(
                "{}: interval {} at {:?}",
                path.display(),
                tag.as_deref().unwrap_or("(untagged)"),
                interval.start_timestamp()
            )
        };
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(interval.encoded_histogram())
            .with_context(what)?;
        let histogram = deserializer
            .deserialize(&mut bytes.as_slice())
            .with_context(what)?;
        out.push(LoggedInterval {
            tag,
            start: interval.start_timestamp(),
            length: interval.duration(),
            histogram,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const T0: u64 = 10_000 * MS;

    fn scratch_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("pendulum-hil-timing-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn simulated_run_logs_one_interval_per_second_per_tag() {
        let dir = scratch_dir("run");
        let path = dir.join("timing.hlog");
        let start = SystemTime::UNIX_EPOCH + Duration::from_millis(1_700_000_000_123);
        let mut log = TimingLog::create(&path, start).unwrap();

        // 3.5 simulated seconds at 1 kHz: the tick at 1 s, 2 s and 3 s each writes an interval,
        // finish writes the last half second.
        let mut written = 0;
        for k in 0..3_500 {
            if log.tick(T0 + k * MS) {
                written += 1;
            }
            log.record(Timer::TickLateness, (k % 1_000 + 1) * 1_000);
            if k % 2 == 0 {
                log.record(Timer::ControllerExec, 25_000 + k);
            }
            log.record(Timer::RoundTrip, 1_500_000);
            // ForceAge: nothing recorded; its intervals are still written (empty).
            if k == 1_234 {
                log.record(Timer::MonitorLag, 100_000_000_000); // 100 s: clamped
            } else {
                log.record(Timer::MonitorLag, 40_000);
            }
        }
        assert_eq!(written, 3);
        assert_eq!(log.clamped(Timer::MonitorLag), 1);
        log.finish().unwrap();
        log.finish().unwrap(); // a second call does nothing

        let intervals = read_log(&path).unwrap();
        assert_eq!(intervals.len(), 4 * Timer::ALL.len());
        let mut per_tag: BTreeMap<String, (usize, u64)> = BTreeMap::new();
        for i in &intervals {
            let e = per_tag.entry(i.tag.clone().expect("tagged")).or_default();
            e.0 += 1;
            e.1 += i.histogram.len();
            assert_eq!(i.histogram.sigfig(), SIGNIFICANT_DIGITS);
            assert_eq!(i.histogram.high(), HIGHEST_NS);
        }
        let expect = [
            ("controller_exec", 1_750),
            ("force_age", 0),
            ("monitor_lag", 3_500),
            ("round_trip", 3_500),
            ("tick_lateness", 3_500),
        ];
        for (tag, count) in expect {
            assert_eq!(per_tag[tag], (4, count), "{tag}");
        }

        // Interval timestamps are relative to the first tick; lengths as ticked.
        let tick_lateness: Vec<&LoggedInterval> = intervals
            .iter()
            .filter(|i| i.tag.as_deref() == Some("tick_lateness"))
            .collect();
        let starts: Vec<u128> = tick_lateness.iter().map(|i| i.start.as_millis()).collect();
        let lengths: Vec<u128> = tick_lateness.iter().map(|i| i.length.as_millis()).collect();
        assert_eq!(starts, [0, 1_000, 2_000, 3_000]);
        assert_eq!(lengths, [1_000, 1_000, 1_000, 499]);
        let counts: Vec<u64> = tick_lateness.iter().map(|i| i.histogram.len()).collect();
        assert_eq!(counts, [1_000, 1_000, 1_000, 500]);

        // The clamped value is in the log as 60 s.
        let lag_max = intervals
            .iter()
            .filter(|i| i.tag.as_deref() == Some("monitor_lag"))
            .map(|i| i.histogram.max())
            .max();
        assert!(close(lag_max.unwrap() as f64, 60e9, 1e-3));

        // Header: StartTime and BaseTime are the run's start (ms resolution).
        let text = std::fs::read(&path).unwrap();
        let heads: Vec<LogEntry> = IntervalLogIterator::new(&text)
            .map(Result::unwrap)
            .filter(|e| !matches!(e, LogEntry::Interval(_)))
            .collect();
        let since_epoch = Duration::from_millis(1_700_000_000_123);
        assert_eq!(
            heads,
            [
                LogEntry::StartTime(since_epoch),
                LogEntry::BaseTime(since_epoch)
            ]
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn quantiles_of_a_uniform_distribution() {
        let dir = scratch_dir("uniform");
        let path = dir.join("timing.hlog");
        let mut log = TimingLog::create(&path, SystemTime::now()).unwrap();
        let mut h = Histograms::new().unwrap();
        for us in 1..=1_000 {
            log.record(Timer::ControllerExec, us * 1_000);
            h.record(Timer::ControllerExec, us * 1_000);
        }
        h.record(Timer::MonitorLag, HIGHEST_NS + 1);
        let q = h.quantiles()["controller_exec"];
        // HdrHistogram with 3 significant digits: within 0.1 % (plus one value's step).
        assert_eq!(q.count, 1_000);
        assert!(close(q.p50, 500.0, 2e-3), "{q:?}");
        assert!(close(q.p90, 900.0, 2e-3), "{q:?}");
        assert!(close(q.p99, 990.0, 2e-3), "{q:?}");
        assert!(close(q.p999, 999.0, 2e-3), "{q:?}");
        assert!(close(q.max, 1_000.0, 2e-3), "{q:?}");
        assert_eq!(q.clamped, 0);
        let empty = h.quantiles()["round_trip"];
        assert_eq!(
            (empty.count, empty.p50, empty.max, empty.clamped),
            (0, 0.0, 0.0, 0)
        );
        assert_eq!(h.quantiles()["monitor_lag"].clamped, 1);
        assert_eq!(h.quantiles().keys().count(), Timer::ALL.len());
        // Never ticked: finish still writes the values, as one interval at 0.
        log.finish().unwrap();
        drop(log);
        let intervals = read_log(&path).unwrap();
        assert_eq!(intervals.len(), Timer::ALL.len());
        assert!(intervals.iter().all(|i| i.start == Duration::ZERO));
        let json = serde_json::to_string(&q).unwrap();
        assert!(json.contains("\"p999\""), "{json}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_log_cut_in_the_middle_of_a_line_reads_its_complete_intervals() {
        let dir = scratch_dir("cut");
        let path = dir.join("timing.hlog");
        let mut log = TimingLog::create(&path, SystemTime::now()).unwrap();
        assert!(!log.tick(T0));
        for second in 1..=3 {
            log.record(Timer::RoundTrip, 1_000 * second);
            assert!(log.tick(T0 + second * 1_000 * MS));
        }
        log.finish().unwrap();
        drop(log);
        let whole = read_log(&path).unwrap();
        // A full disk cut the last line in the middle (the writer had no room for the rest).
        let bytes = std::fs::read(&path).unwrap();
        let last_line = bytes[..bytes.len() - 1]
            .iter()
            .rposition(|&b| b == b'\n')
            .unwrap();
        std::fs::write(&path, &bytes[..last_line + 20]).unwrap();
        let cut = read_log(&path).unwrap();
        assert_eq!(cut.len(), whole.len() - 1);
        for (a, b) in cut.iter().zip(&whole) {
            assert_eq!(
                (&a.tag, a.start, a.histogram.len()),
                (&b.tag, b.start, b.histogram.len())
            );
        }
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn gaps_and_drop_without_finish() {
        let dir = scratch_dir("gaps");
        let path = dir.join("timing.hlog");
        {
            let mut log = TimingLog::create(&path, SystemTime::now()).unwrap();
            assert!(!log.tick(T0));
            log.record(Timer::ForceAge, 0); // 0 ns is a valid value
            // Five seconds without a tick become one long interval.
            assert!(log.tick(T0 + 5_000 * MS));
            // Going backwards neither writes nor breaks anything.
            assert!(!log.tick(T0));
            log.record(Timer::ForceAge, 2_000);
            assert!(!log.tick(T0 + 5_500 * MS));
            // Dropped without finish: the last interval is still written.
        }
        let intervals = read_log(&path).unwrap();
        let force_age: Vec<&LoggedInterval> = intervals
            .iter()
            .filter(|i| i.tag.as_deref() == Some("force_age"))
            .collect();
        assert_eq!(force_age.len(), 2);
        assert_eq!(force_age[0].length, Duration::from_secs(5));
        assert_eq!(force_age[0].histogram.len(), 1);
        assert_eq!(force_age[1].start, Duration::from_secs(5));
        assert_eq!(force_age[1].length, Duration::from_millis(500));
        assert_eq!(force_age[1].histogram.len(), 1);
        assert_eq!(Timer::from_tag("round_trip"), Some(Timer::RoundTrip));
        // Errors name the file (/dev/full takes the open but refuses the header).
        let err = TimingLog::create(Path::new("/dev/full"), SystemTime::now()).err();
        assert!(format!("{:#}", err.unwrap()).contains("writing /dev/full"));
        assert_eq!(Timer::from_tag("nope"), None);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
