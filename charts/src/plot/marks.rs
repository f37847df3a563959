//! What `monitor plot` marks on every time plot: the safety supervisor's trips, the real-time
//! plant's stalls and the fall, read from the recording itself (its events and its truth), with
//! the plant time the recording spans.

use common::metrics::fallen;
use common::safety::TripRule;
use common::scenario::Scenario;
use link::RunEventKind;
use link::protocol::trip_of;

use record::Record;

/// One safety trip: the force is zero from its tick on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TripMark {
    /// Plant time of the tick that tripped [s].
    pub t_s: f64,
    /// The rule that tripped.
    pub rule: TripRule,
    /// The tick that tripped.
    pub tick: u64,
}

/// One stall of the real-time plant: the ticks it passed without sensing, `[from_s, to_s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StallMark {
    /// Plant time of the first stalled tick [s].
    pub from_s: f64,
    /// Plant time just after the last stalled tick [s] (`from_s` + ticks periods).
    pub to_s: f64,
}

/// How the fall was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FallSource {
    /// The safety supervisor's `fallen` trip: the recorded fall event.
    Trip,
    /// The first truth with |x1| beyond the scenario's `fall_angle_deg` (or a state that is no
    /// longer a number), as the report's `fell_at_s` finds it.
    Angle,
}

/// The fall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FallMark {
    /// When it fell [s of plant time].
    pub t_s: f64,
    /// How it was found.
    pub source: FallSource,
}

/// The marks of a run (or of a window of it, [`Marks::within`]), in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct Marks {
    /// Every safety trip.
    pub trips: Vec<TripMark>,
    /// Every stall of the plant.
    pub stalls: Vec<StallMark>,
    /// The first time |x1| passed the fall angle, if it did.
    pub fell_at_s: Option<f64>,
    /// The angle beyond which the pendulum counts as fallen [deg] (the scenario's).
    pub fall_angle_deg: f64,
    /// Plant time the recording spans [s]: that of its last tick (ticks 0 to 100 000 are a
    /// 100 s run at 1 kHz), or of its last record without truth; the scenario's duration if
    /// no record has a plant time (a `--record timing` file).
    pub end_s: f64,
}

impl Marks {
    /// The fall: the first `fallen` trip if the supervisor recorded one, else the first truth
    /// beyond the fall angle.
    pub fn fall(&self) -> Option<FallMark> {
        let by_trip = self.trips.iter().find(|t| t.rule == TripRule::Fallen);
        match (by_trip, self.fell_at_s) {
            (Some(t), _) => Some(FallMark {
                t_s: t.t_s,
                source: FallSource::Trip,
            }),
            (None, Some(t_s)) => Some(FallMark {
                t_s,
                source: FallSource::Angle,
            }),
            (None, None) => None,
        }
    }

    /// What ended the controlled part first, and when: the first trip or the fall.
    pub fn first_loss(&self) -> Option<Loss> {
        let trip = self.trips.first().map(|t| Loss::Trip(*t));
        let fall = self.fall().map(Loss::Fall);
        match (trip, fall) {
            (Some(a), Some(b)) => Some(if b.t_s() < a.t_s() { b } else { a }),
            (a, b) => a.or(b),
        }
    }

    /// The marks within `[from_s, to_s]` (a stall that overlaps it, cut to it).
    #[must_use]
    pub fn within(&self, from_s: f64, to_s: f64) -> Self {
        let inside = |t: f64| (from_s..=to_s).contains(&t);
        Self {
            trips: self
                .trips
                .iter()
                .filter(|t| inside(t.t_s))
                .copied()
                .collect(),
            stalls: self
                .stalls
                .iter()
                .filter(|s| s.to_s >= from_s && s.from_s <= to_s)
                .map(|s| StallMark {
                    from_s: s.from_s.max(from_s),
                    to_s: s.to_s.min(to_s),
                })
                .collect(),
            fell_at_s: self.fell_at_s.filter(|t| inside(*t)),
            ..self.clone()
        }
    }

    /// Plant time stalled in all [s].
    pub fn stalled_s(&self) -> f64 {
        self.stalls.iter().map(|s| s.to_s - s.from_s).sum()
    }
}

/// What ended the controlled part of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    /// A safety trip (the force zero from then on).
    Trip(TripMark),
    /// The fall.
    Fall(FallMark),
}

impl Loss {
    /// When [s of plant time].
    pub fn t_s(&self) -> f64 {
        match self {
            Self::Trip(t) => t.t_s,
            Self::Fall(f) => f.t_s,
        }
    }

    /// "the trip" or "the fall", as a title says it.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Trip(_) => "the trip",
            Self::Fall(_) => "the fall",
        }
    }

    /// What happened, for a printed line: "tripped (watchdog) at 4.246 s".
    pub fn describe(&self) -> String {
        match self {
            Self::Trip(t) => format!("tripped ({}) at {:.3} s", t.rule, t.t_s),
            Self::Fall(f) => format!("fell at {:.3} s", f.t_s),
        }
    }
}

/// The fold that finds the [`Marks`] in a recording's records, in any order.
#[derive(Debug, Clone)]
pub struct MarkLog {
    tick_ns: u64,
    fall_angle_rad: f64,
    marks: Marks,
    end_ns: u64,
    fell_at_ns: Option<u64>,
}

impl MarkLog {
    /// An empty fold for a run of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            tick_ns: scenario.tick_ns(),
            fall_angle_rad: scenario.fall_angle_deg.to_radians(),
            marks: Marks {
                trips: Vec::new(),
                stalls: Vec::new(),
                fell_at_s: None,
                fall_angle_deg: scenario.fall_angle_deg,
                end_s: scenario.duration_s,
            },
            end_ns: 0,
            fell_at_ns: None,
        }
    }

    /// Folds in one record.
    pub fn push(&mut self, r: &Record) {
        let s = |ns: u64| ns as f64 * 1e-9;
        match r {
            Record::Truth(t, _) => {
                self.end_ns = self.end_ns.max(t.t_ns);
                if fallen(t.x[0], t.x[2], self.fall_angle_rad)
                    && self.fell_at_ns.is_none_or(|f| t.t_ns < f)
                {
                    self.fell_at_ns = Some(t.t_ns);
                }
            }
            Record::Event(e, _) => {
                self.end_ns = self.end_ns.max(e.t_ns);
                if let Some((rule, tick, _)) = trip_of(e) {
                    self.marks.trips.push(TripMark {
                        t_s: s(e.t_ns),
                        rule,
                        tick,
                    });
                } else if e.event_kind() == Some(RunEventKind::Stall) {
                    let to_ns = e.t_ns.saturating_add(e.value.saturating_mul(self.tick_ns));
                    self.end_ns = self.end_ns.max(to_ns);
                    self.marks.stalls.push(StallMark {
                        from_s: s(e.t_ns),
                        to_s: s(to_ns),
                    });
                }
            }
            _ => self.end_ns = self.end_ns.max(r.t_ns()),
        }
    }

    /// The marks found, in time order.
    pub fn finish(mut self) -> Marks {
        let m = &mut self.marks;
        m.trips.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        m.stalls.sort_by(|a, b| a.from_s.total_cmp(&b.from_s));
        m.fell_at_s = self.fell_at_ns.map(|ns| ns as f64 * 1e-9);
        if self.end_ns > 0 {
            m.end_s = self.end_ns as f64 * 1e-9;
        }
        self.marks
    }
}

#[cfg(test)]
// Expected plant times here are exact by construction (k ms as k * 1e6 ns * 1e-9, or given).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use common::control::ControllerKind;
    use common::safety::Trip;
    use link::protocol::trip_event;
    use link::{PlantTruth, RunEvent};

    fn truth(tick: u64, x1: f64) -> Record {
        Record::Truth(
            PlantTruth {
                seq: tick,
                t_ns: tick * 1_000_000,
                x: [x1, 0.0, 0.0, 0.0],
                ..PlantTruth::default()
            },
            0,
        )
    }

    fn stall(first_tick: u64, ticks: u64) -> Record {
        let mut e = RunEvent::new(RunEventKind::Stall, "woke late");
        e.t_ns = first_tick * 1_000_000;
        e.value = ticks;
        Record::Event(e, 0)
    }

    fn trip(rule: TripRule, tick: u64) -> Record {
        let t = Trip {
            rule,
            tick,
            value: 0.0,
        };
        Record::Event(trip_event(&t, tick * 1_000_000), 0)
    }

    /// Case 2 at 1 kHz, fall angle 90 degrees.
    fn scenario() -> Scenario {
        Scenario::paper(2, ControllerKind::Hrntsmc).unwrap()
    }

    #[test]
    fn the_trips_stalls_and_fall_of_the_records_are_the_marks() {
        let mut log = MarkLog::new(&scenario());
        // Ticks 0..=5999; |x1| passes 90 deg (1.5708 rad) at tick 5000 and stays past it.
        for k in 0..6000 {
            log.push(&truth(k, if k < 5000 { 0.1 } else { 2.0 }));
        }
        // Out of order, as chunks of different topics may interleave.
        log.push(&stall(3000, 40));
        log.push(&stall(1200, 2));
        log.push(&trip(TripRule::Watchdog, 4246));
        log.push(&Record::Event(RunEvent::new(RunEventKind::Stop, "stop"), 0));
        let m = log.finish();
        assert_eq!(
            m.trips,
            vec![TripMark {
                t_s: 4.246,
                rule: TripRule::Watchdog,
                tick: 4246
            }]
        );
        // 2 ticks from 1.2 s, 40 from 3 s.
        assert_eq!(m.stalls.len(), 2);
        assert!(
            (m.stalls[0].from_s - 1.2).abs() < 1e-12 && (m.stalls[0].to_s - 1.202).abs() < 1e-12
        );
        assert!((m.stalls[1].to_s - 3.04).abs() < 1e-12);
        assert!((m.stalled_s() - 0.042).abs() < 1e-12);
        assert_eq!(m.fell_at_s, Some(5.0));
        assert_eq!(m.fall().map(|f| f.source), Some(FallSource::Angle));
        // The last tick is at 5.999 s; the 40 ticks stalled from 3 s end before it.
        assert!((m.end_s - 5.999).abs() < 1e-12);
        // The trip came first.
        let first = m.first_loss().unwrap();
        assert_eq!((first.name(), first.t_s()), ("the trip", 4.246));
        assert_eq!(first.describe(), "tripped (watchdog) at 4.246 s");
        // Through a window: the trip and the second stall, cut to it; no fall.
        let w = m.within(3.02, 4.5);
        assert_eq!(w.trips.len(), 1);
        assert_eq!(w.stalls.len(), 1);
        assert!((w.stalls[0].from_s - 3.02).abs() < 1e-12);
        assert_eq!(w.fell_at_s, None);
        assert_eq!(w.end_s, m.end_s);
    }

    #[test]
    fn a_fallen_trip_is_the_fall_and_a_run_without_either_loses_nothing() {
        let mut log = MarkLog::new(&scenario());
        for k in 0..100 {
            log.push(&truth(k, 0.01));
        }
        // No record with a plant time: the scenario's 100 s.
        assert_eq!(MarkLog::new(&scenario()).finish().end_s, 100.0);
        let quiet = log.clone().finish();
        assert_eq!(quiet.first_loss(), None);
        assert_eq!(quiet.end_s, 0.099);
        assert_eq!(quiet.fall(), None);
        // The supervisor's fallen angle (the safety limits') can be smaller than the scenario's:
        // its trip is the recorded fall, though |x1| never passed 90 degrees.
        log.push(&trip(TripRule::Fallen, 80));
        let m = log.finish();
        assert_eq!(m.fell_at_s, None);
        assert_eq!(
            m.fall(),
            Some(FallMark {
                t_s: 0.08,
                source: FallSource::Trip
            })
        );
        assert_eq!(m.first_loss().map(|l| l.name()), Some("the trip"));
    }
}
