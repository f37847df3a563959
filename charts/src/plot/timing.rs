//! The timing figures of `monitor plot`, in HdrHistogram's convention (latency against
//! percentile on a log "number of nines" axis, here with a log latency axis too):
//!
//! * `timing`: how late each tick was released and the round trip with its segments, the
//!   timers of the report's "round trip, segment" table (`late_release` is the tick lateness),
//!   against the period, the deadline every one of them shares;
//! * `timing_other`: the controller's execution time, the age of the applied force and the
//!   monitor's receive lag, which are not parts of the round trip (the force's age is about a
//!   period by design, the monitor's lag is off the loop), against the same period.
//!
//! Two figures rather than eight curves on one: the round trip and its segments are read
//! against each other and against the period; the other three would cross them and fill the
//! legend.

use crate::style::{BLACK, BLUE, BROWN, CYAN, GREEN, GREY, ORANGE, PURPLE, RED, Rgb};

use crate::Percentiles;
use link::Clock;
use observe::timing::{Histograms, Timer, segment_not_measured};

/// One timing figure: its file name, what its title says, its curves and the period line.
#[derive(Debug)]
pub struct TimingFigure {
    /// File name without extension.
    pub name: &'static str,
    /// What the title says.
    pub what: &'static str,
    /// The curves, in legend order.
    pub curves: Vec<Percentiles>,
    /// The period [us], drawn as a line; `None` in lockstep, whose ticks are not paced.
    pub period_us: Option<f64>,
    /// What the figure does not show, and why (a timer without values, a clock without
    /// pacing); empty if nothing.
    pub notes: Vec<String>,
}

/// The timers of the round-trip figure, with their legend names and colours.
const ROUND_TRIP: [(Timer, &str, Rgb); 6] = [
    (Timer::TickLateness, "tick_lateness (late_release)", BLUE),
    (Timer::RoundTrip, "round_trip", BLACK),
    (Timer::Wake, "round_trip: wake", ORANGE),
    (Timer::Compute, "round_trip: compute", GREEN),
    (Timer::Delivery, "round_trip: delivery", RED),
    (Timer::Network, "round_trip: network", GREY),
];

/// The timers of the other figure.
const OTHER: [(Timer, &str, Rgb); 3] = [
    (Timer::ControllerExec, "controller_exec", PURPLE),
    (Timer::ForceAge, "force_age", BROWN),
    (Timer::MonitorLag, "monitor_lag", CYAN),
];

/// The two timing figures of a run under `clock` whose tick is `tick_ns`, from `h`.
pub fn timing_figures(h: &Histograms, clock: Clock, tick_ns: u64) -> [TimingFigure; 2] {
    let period_us = (clock == Clock::Realtime).then_some(tick_ns as f64 / 1_000.0);
    let figure = |name, what, timers: &[(Timer, &'static str, Rgb)]| {
        let mut f = TimingFigure {
            name,
            what,
            curves: Vec::new(),
            period_us,
            notes: Vec::new(),
        };
        let mut empty = Vec::new();
        let across = !h.histogram(Timer::Network).is_empty();
        for &(t, label, color) in timers {
            let hist = h.histogram(t);
            if hist.is_empty() && segment_not_measured(t, across) {
                continue;
            }
            if hist.is_empty() {
                empty.push(t.tag());
            } else if hist.max() == 0 {
                f.notes.push(format!(
                    "{}: all {} values 0, which a log axis cannot show",
                    t.tag(),
                    hist.len()
                ));
            } else {
                f.curves.push(curve(h, t, label, color));
            }
        }
        if !empty.is_empty() {
            f.notes
                .insert(0, format!("no values: {}", empty.join(", ")));
        }
        f
    };
    let mut round_trip = figure("timing", "tick lateness and round trip", &ROUND_TRIP);
    if clock == Clock::Lockstep {
        round_trip.notes = vec![
            "lockstep clock: ticks are not paced, so there is no tick lateness, no round-trip \
             segment and no period to meet; the round trip is the wall time of an unpaced \
             exchange"
                .to_owned(),
        ];
    }
    [
        round_trip,
        figure("timing_other", "controller, force age, monitor", &OTHER),
    ]
}

/// Points per halving of the distance to 100 % (HdrHistogram's percentile output takes 5).
const QUANTILE_STEPS: u32 = 5;

/// The percentile curve of `timer` [us]: `(1/(1-q), value)` from the minimum at q = 0 up to
/// the maximum, which `n` values resolve at q = 1 - 1/n.
fn curve(h: &Histograms, timer: Timer, label: &str, color: Rgb) -> Percentiles {
    let hist = h.histogram(timer);
    let x_max = (hist.len() as f64).max(10.0);
    let mut points: Vec<(f64, f64)> = hist
        .iter_quantiles(QUANTILE_STEPS)
        .map(|v| {
            let q = v.quantile_iterated_to();
            let x = (1.0 / (1.0 - q).max(1e-12)).min(x_max);
            (x, v.value_iterated_to() as f64 / 1_000.0)
        })
        .collect();
    points.insert(0, (1.0, hist.min() as f64 / 1_000.0));
    Percentiles {
        label: format!("{label} (n = {})", hist.len()),
        points,
        color,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Histograms of 1000 ticks of a real-time run: lateness 5-15 us, round trip 60-160 us of
    /// segments 30 + 20 + 10 us (+ k / 100), a controller step of 20 us, force age 1 ms.
    fn histograms(segments: bool) -> Histograms {
        let mut h = Histograms::new().unwrap();
        for k in 0..1000_u64 {
            h.record(Timer::TickLateness, 5_000 + 10 * k);
            h.record(Timer::RoundTrip, 60_000 + 100 * k);
            if segments {
                h.record(Timer::Wake, 30_000 + 50 * k);
                h.record(Timer::Compute, 20_000 + 30 * k);
                h.record(Timer::Delivery, 10_000 + 20 * k);
            }
            h.record(Timer::ControllerExec, 20_000);
            h.record(Timer::ForceAge, 1_000_000);
        }
        h
    }

    fn tags(f: &TimingFigure) -> Vec<&str> {
        f.curves
            .iter()
            .map(|c| c.label.split(" (").next().unwrap())
            .collect()
    }

    #[test]
    fn a_real_time_run_has_the_round_trip_and_its_segments_against_the_period() {
        // 1 kHz: a 1 ms tick, the period line at 1000 us.
        let [rt, other] = timing_figures(&histograms(true), Clock::Realtime, 1_000_000);
        assert_eq!((rt.name, other.name), ("timing", "timing_other"));
        assert_eq!(
            tags(&rt),
            [
                "tick_lateness",
                "round_trip",
                "round_trip: wake",
                "round_trip: compute",
                "round_trip: delivery"
            ]
        );
        assert_eq!(rt.period_us, Some(1000.0));
        assert!(rt.notes.is_empty(), "{:?}", rt.notes);
        assert_eq!(rt.curves[1].label, "round_trip (n = 1000)");
        // From the minimum at x = 1 (q = 0) to the maximum at x = n (q = 1 - 1/1000).
        let rtt = &rt.curves[1].points;
        assert_eq!(rtt[0], (1.0, 60.0));
        let last = rtt.last().unwrap();
        assert!((last.0 - 1000.0).abs() < 1e-9, "{last:?}");
        // 60 + 0.1 * 999 = 159.9 us, within the histogram's 3 digits.
        assert!((last.1 - 159.9).abs() < 0.2, "{last:?}");
        // The others: the monitor lag had no values.
        assert_eq!(tags(&other), ["controller_exec", "force_age"]);
        assert_eq!(other.notes, ["no values: monitor_lag"]);
        // 500 Hz: the period is 2 ms.
        let [rt, _] = timing_figures(&histograms(true), Clock::Realtime, 2_000_000);
        assert_eq!(rt.period_us, Some(2000.0));
    }

    #[test]
    fn a_lockstep_run_says_it_has_no_pacing_and_zeros_are_named() {
        let mut h = histograms(false);
        // In lockstep the force's age is plant time: 0 at every tick.
        h.record(Timer::MonitorLag, 50_000);
        let mut zeros = Histograms::new().unwrap();
        zeros.record(Timer::ForceAge, 0);
        zeros.record(Timer::ForceAge, 0);
        let [rt, _] = timing_figures(&h, Clock::Lockstep, 1_000_000);
        assert_eq!(rt.period_us, None);
        assert_eq!(rt.notes.len(), 1);
        assert!(rt.notes[0].starts_with("lockstep clock: ticks are not paced"));
        let [_, other] = timing_figures(&zeros, Clock::Lockstep, 1_000_000);
        assert!(other.curves.is_empty());
        assert_eq!(
            other.notes,
            [
                "no values: controller_exec, monitor_lag",
                "force_age: all 2 values 0, which a log axis cannot show"
            ]
        );
    }
}
