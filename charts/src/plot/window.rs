//! The window of plant time `monitor plot` draws: the one asked for (`--from/--to`), the whole
//! run (`--whole`), or by default the whole run unless it tripped or fell, and then its
//! controlled part and [`TAIL_S`] after it.

use observe::analysis::Window;

use super::marks::{Loss, Marks};

/// How long after the first trip or fall the default window goes on [s].
///
/// A fixed second rather than a share of the controlled part: it shows what the trip did (the
/// force at zero, the pendulum starting to fall) the same way whether the run tripped at 0.3 s
/// or at 90 s (20 % of 90 s would be 18 s of free swing, spinning the angle to tens of radians
/// and flattening the controlled part again), and it is about the tail a tripped run records
/// after its trip before it stops.
pub const TAIL_S: f64 = 1.0;

/// Why the window is what it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Why {
    /// The whole run: asked for with `--whole`, or nothing cut it.
    Whole,
    /// `--from/--to`.
    Asked,
    /// Cut [`TAIL_S`] after the first trip or fall.
    Cut(Loss),
}

/// The window drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotWindow {
    /// Start [s of plant time].
    pub from_s: f64,
    /// End [s of plant time].
    pub to_s: f64,
    /// The plant time the recording spans [s].
    pub run_s: f64,
    /// Why.
    pub why: Why,
}

impl PlotWindow {
    /// The window for a run with `marks`: `asked` if it names a bound, the whole run if `whole`
    /// or if the run neither tripped nor fell (or did so less than [`TAIL_S`] before its end),
    /// else from 0 to [`TAIL_S`] after the first trip or fall.
    pub fn choose(marks: &Marks, asked: Window, whole: bool) -> Self {
        let run_s = marks.end_s;
        let all = Self {
            from_s: 0.0,
            to_s: run_s,
            run_s,
            why: Why::Whole,
        };
        if !asked.is_all() {
            let from_s = asked.from_s.unwrap_or(0.0);
            return Self {
                from_s,
                to_s: asked.to_s.unwrap_or(run_s.max(from_s)),
                why: Why::Asked,
                ..all
            };
        }
        match marks.first_loss() {
            Some(loss) if !whole && loss.t_s() + TAIL_S < run_s => Self {
                to_s: loss.t_s() + TAIL_S,
                why: Why::Cut(loss),
                ..all
            },
            _ => all,
        }
    }

    /// The same window for the run's analysis (the timing figures').
    pub fn analysis_window(&self) -> Window {
        match self.why {
            Why::Whole => Window::default(),
            Why::Asked | Why::Cut(_) => Window {
                from_s: Some(self.from_s),
                to_s: Some(self.to_s),
            },
        }
    }

    /// What a title says of the window: `0-5.25 s of 100 s: until 1 s after the trip`; `None`
    /// for the whole run.
    pub fn title(&self) -> Option<String> {
        let span = format!(
            "{}-{} s of {} s",
            seconds(self.from_s),
            seconds(self.to_s),
            seconds(self.run_s)
        );
        match self.why {
            Why::Whole => None,
            Why::Asked => Some(span),
            Why::Cut(loss) => Some(format!(
                "{span}: until {} s after {}",
                seconds(TAIL_S),
                loss.name()
            )),
        }
    }

    /// The line `monitor plot` prints when it cut the window, saying how to see the whole run.
    pub fn note(&self) -> Option<String> {
        let Why::Cut(loss) = self.why else {
            return None;
        };
        Some(format!(
            "the run {}: plotted {}-{} s of {} s, until {} s after {}; --whole plots the whole run",
            loss.describe(),
            seconds(self.from_s),
            seconds(self.to_s),
            seconds(self.run_s),
            seconds(TAIL_S),
            loss.name()
        ))
    }
}

/// Seconds with at most three decimals and no trailing zeros: `5.25`, `100`, `0.004`.
pub fn seconds(s: f64) -> String {
    let t = format!("{s:.3}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t == "-0" {
        "0".to_owned()
    } else {
        t.to_owned()
    }
}

#[cfg(test)]
// Expected plant times here are exact by construction (k ms as k * 1e6 ns * 1e-9, or given).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::plot::marks::{FallMark, FallSource, TripMark};
    use common::safety::TripRule;

    /// A 100 s run with `trips` and a fall.
    fn marks(trip_at: Option<f64>, fell_at_s: Option<f64>) -> Marks {
        Marks {
            trips: trip_at
                .map(|t_s| TripMark {
                    t_s,
                    rule: TripRule::Watchdog,
                    tick: (t_s * 1e3) as u64,
                })
                .into_iter()
                .collect(),
            stalls: Vec::new(),
            fell_at_s,
            fall_angle_deg: 90.0,
            end_s: 100.0,
        }
    }

    #[test]
    fn a_tripped_run_is_cut_a_second_after_its_trip() {
        // Tripped at 4.25 s, fell (in the free swing) at 5.1 s.
        let m = marks(Some(4.25), Some(5.1));
        let w = PlotWindow::choose(&m, Window::default(), false);
        assert_eq!((w.from_s, w.to_s, w.run_s), (0.0, 5.25, 100.0));
        assert!(matches!(w.why, Why::Cut(Loss::Trip(_))));
        assert_eq!(
            w.title().as_deref(),
            Some("0-5.25 s of 100 s: until 1 s after the trip")
        );
        assert_eq!(
            w.note().as_deref(),
            Some(
                "the run tripped (watchdog) at 4.250 s: plotted 0-5.25 s of 100 s, until 1 s \
                 after the trip; --whole plots the whole run"
            )
        );
        assert_eq!(
            w.analysis_window(),
            Window {
                from_s: Some(0.0),
                to_s: Some(5.25)
            }
        );
        // --whole: all of it, and nothing to say.
        let whole = PlotWindow::choose(&m, Window::default(), true);
        assert_eq!((whole.to_s, whole.why), (100.0, Why::Whole));
        assert_eq!((whole.title(), whole.note()), (None, None));
        assert!(whole.analysis_window().is_all());
    }

    #[test]
    fn a_run_that_fell_untripped_is_cut_after_the_fall() {
        let w = PlotWindow::choose(&marks(None, Some(2.5)), Window::default(), false);
        assert_eq!(w.to_s, 3.5);
        assert_eq!(
            w.why,
            Why::Cut(Loss::Fall(FallMark {
                t_s: 2.5,
                source: FallSource::Angle
            }))
        );
        assert_eq!(
            w.title().as_deref(),
            Some("0-3.5 s of 100 s: until 1 s after the fall")
        );
    }

    #[test]
    fn an_asked_window_is_honoured_and_named() {
        let m = marks(Some(4.25), None);
        let asked = |from_s, to_s| Window { from_s, to_s };
        let w = PlotWindow::choose(&m, asked(Some(2.0), Some(60.0)), false);
        assert_eq!((w.from_s, w.to_s, w.why), (2.0, 60.0, Why::Asked));
        assert_eq!(w.title().as_deref(), Some("2-60 s of 100 s"));
        assert_eq!(w.note(), None);
        // One bound: the other is the run's.
        let w = PlotWindow::choose(&m, asked(Some(10.0), None), false);
        assert_eq!((w.from_s, w.to_s), (10.0, 100.0));
        let w = PlotWindow::choose(&m, asked(None, Some(0.5)), false);
        assert_eq!(w.title().as_deref(), Some("0-0.5 s of 100 s"));
        assert_eq!(
            w.analysis_window(),
            Window {
                from_s: Some(0.0),
                to_s: Some(0.5)
            }
        );
    }

    #[test]
    fn a_run_that_neither_tripped_nor_fell_or_ended_within_the_tail_is_whole() {
        let w = PlotWindow::choose(&marks(None, None), Window::default(), false);
        assert_eq!((w.to_s, w.why, w.title()), (100.0, Why::Whole, None));
        // Tripped 0.5 s before its end (a run that stops after its trip): nothing to cut.
        let w = PlotWindow::choose(&marks(Some(99.5), None), Window::default(), false);
        assert_eq!((w.to_s, w.why), (100.0, Why::Whole));
    }

    #[test]
    fn seconds_are_short() {
        assert_eq!(seconds(5.25), "5.25");
        assert_eq!(seconds(100.0), "100");
        assert_eq!(seconds(0.0004), "0");
        assert_eq!(seconds(4.2461), "4.246");
    }
}
