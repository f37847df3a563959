//! The verdict of a run against its limits: each limit named, held or broken, with the measured
//! value beside it. `monitor run` judges its `--max-*` options and the fall; `monitor soak`
//! judges the soak's tail limits too. A broken limit makes either exit with code 3.
//!
//! The judgement is a pure function of the [`Report`]: `monitor analyze` of a recorded run gives
//! the same verdict as the live one for the same limits.

use crate::limits::Check;
use crate::limits::{Limits, Verdict};
use crate::report::Report;
use std::fmt::Write as _;

impl Limits {
    /// Judges `report` against these limits.
    pub fn judge(&self, report: &Report) -> Verdict {
        let mut checks = Vec::new();
        let quantile = |tag: &str, q: fn(&crate::timing::Quantiles) -> f64| {
            report.timing.get(tag).filter(|v| v.count > 0).map(q)
        };
        let timed = [
            (
                "lateness p99",
                self.max_lateness_p99,
                quantile("tick_lateness", |q| q.p99),
            ),
            (
                "lateness p99.9",
                self.max_lateness_p999,
                quantile("tick_lateness", |q| q.p999),
            ),
            (
                "round trip p99",
                self.max_round_trip_p99,
                quantile("round_trip", |q| q.p99),
            ),
            (
                "round trip p99.9",
                self.max_round_trip_p999,
                quantile("round_trip", |q| q.p999),
            ),
        ];
        for (name, limit, measured_us) in timed {
            let Some(limit) = limit else { continue };
            let limit_us = limit.as_secs_f64() * 1e6;
            checks.push(match measured_us {
                Some(us) => Check {
                    limit: name.to_owned(),
                    bound: format!("<= {limit_us:.0} us"),
                    measured: format!("{us:.1} us"),
                    held: us <= limit_us,
                },
                // A tail limit with nothing measured cannot be said to hold.
                None => Check {
                    limit: name.to_owned(),
                    bound: format!("<= {limit_us:.0} us"),
                    measured: "nothing measured".to_owned(),
                    held: false,
                },
            });
        }
        if let Some(max) = self.max_missed {
            checks.push(Check::count("missed cycles", report.missed_cycles, max));
        }
        if let Some(max) = self.max_dropped {
            let (link, worst) = report
                .dropped
                .iter()
                .max_by_key(|(_, n)| **n)
                .map_or(("any link", 0), |(k, n)| (k.as_str(), *n));
            let mut c = Check::count("dropped samples", worst, max);
            if worst > 0 {
                let total: u64 = report.dropped.values().sum();
                c.measured = format!("{worst} on {link} ({total} in all)");
            }
            checks.push(c);
        }
        if let Some(max) = self.max_overruns {
            checks.push(match report.overruns {
                Some(n) => Check::count("overruns", n, max),
                None => Check {
                    limit: "overruns".to_owned(),
                    bound: format!("<= {max}"),
                    measured: "unknown (no plant counters)".to_owned(),
                    held: false,
                },
            });
        }
        if let Some(max) = self.max_stalls {
            let st = &report.stalls;
            let mut c = Check::count("stalls", st.count, max);
            if let Some(first) = st.first_tick {
                c.measured = format!(
                    "{} ({} ticks, the longest {:.1} ms, the first at tick {first})",
                    st.count, st.ticks, st.longest_ms
                );
            }
            checks.push(c);
        }
        if let Some(max) = self.max_trips {
            checks.push(self.trips_check(report, max));
        }
        if !self.allow_fall.unwrap_or(false) {
            checks.push(Check {
                limit: "pendulum upright".to_owned(),
                bound: "never falls (--allow-fall to allow)".to_owned(),
                measured: match (report.fell_at_s, report.indexes_cut_at_s) {
                    (Some(t), _) => format!("fell at {t:.3} s"),
                    (None, Some(cut)) => format!("upright until the trip at {cut:.3} s"),
                    (None, None) => "upright".to_owned(),
                },
                held: report.fell_at_s.is_none(),
            });
        }
        Verdict { checks }
    }
}

impl Limits {
    /// The trips of the rules not allowed, against `max`.
    fn trips_check(&self, report: &Report, max: u64) -> Check {
        let allowed = self.allowed_trips();
        let judged: Vec<_> = report
            .trips
            .iter()
            .filter(|t| !allowed.contains(&t.rule))
            .collect();
        let mut bound = format!("<= {max}");
        if allowed.is_empty() {
            bound.push_str(" (--allow-trip RULE to allow)");
        } else {
            let names: Vec<&str> = allowed.iter().map(|r| r.name()).collect();
            let _ = write!(bound, " (allowed: {})", names.join(", "));
        }
        let mut c = Check::count("safety trips", judged.len() as u64, max);
        c.bound = bound;
        if let Some(t) = report.trips.first() {
            c.measured = format!(
                "{} ({} at tick {}{})",
                judged.len(),
                t.rule,
                t.tick,
                if allowed.contains(&t.rule) {
                    ", allowed"
                } else {
                    ""
                }
            );
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::default_limits;
    use common::safety::TripRule;
    use std::time::Duration;

    fn limits(text: &str) -> Result<Limits, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    fn report() -> Report {
        let s =
            common::scenario::Scenario::paper(2, common::control::ControllerKind::Hrntsmc).unwrap();
        let a = crate::analysis::RunAnalysis::new(&s, link::Clock::Realtime).analysis();
        let mut r = Report::build(&s, link::Clock::Realtime, &a, None);
        let q = |p99: f64, p999: f64| crate::timing::Quantiles {
            p50: 1.0,
            p90: 2.0,
            p99,
            p999,
            max: 2000.0,
            count: 1000,
            clamped: 0,
        };
        r.timing.insert("tick_lateness", q(20.0, 150.0));
        r.timing.insert("round_trip", q(260.0, 900.0));
        r.missed_cycles = 3;
        r.overruns = Some(0);
        r.dropped = std::collections::BTreeMap::from([
            ("measurement@monitor".to_owned(), 0),
            ("truth@monitor".to_owned(), 2),
        ]);
        r
    }

    #[test]
    fn each_limit_is_judged_against_its_measured_value() {
        let mut r = report();
        let v = default_limits().judge(&r);
        let lines: Vec<String> = v.checks.iter().map(Check::line).collect();
        assert_eq!(
            lines,
            [
                "held   lateness p99.9 <= 300 us: 150.0 us",
                "BROKEN round trip p99 <= 250 us: 260.0 us",
                "BROKEN missed cycles <= 0: 3",
                "BROKEN dropped samples <= 0: 2 on truth@monitor (2 in all)",
                "held   overruns <= 0: 0",
                "held   stalls <= 0: 0",
                "held   safety trips <= 0 (--allow-trip RULE to allow): 0",
                "held   pendulum upright never falls (--allow-fall to allow): upright",
            ]
        );
        assert!(!v.held());
        assert_eq!(v.broken().len(), 3);
        // A fall breaks the default limits, unless allowed; no limits at all judge only the fall.
        r.fell_at_s = Some(1.5);
        assert!(!Limits::default().judge(&r).held());
        let allowed = Limits {
            allow_fall: Some(true),
            ..Limits::default()
        };
        assert!(allowed.judge(&r).checks.is_empty());
        // A tail limit with nothing measured does not hold.
        r.timing.clear();
        let v = Limits {
            max_round_trip_p99: Some(Duration::from_micros(250)),
            allow_fall: Some(true),
            ..Limits::default()
        }
        .judge(&r);
        assert_eq!(v.checks[0].measured, "nothing measured");
        assert!(!v.held());
    }

    #[test]
    fn a_trip_breaks_the_limit_unless_its_rule_is_allowed() {
        let mut r = report();
        r.trips.push(crate::report::TripLine {
            rule: TripRule::LinkLost,
            tick: 536,
            text: "link lost".to_owned(),
        });
        let judged = |l: &Limits, r: &Report| {
            let v = l.judge(r);
            v.checks
                .into_iter()
                .find(|c| c.limit == "safety trips")
                .unwrap()
        };
        let none = Limits {
            max_trips: Some(0),
            ..Limits::default()
        };
        assert_eq!(
            judged(&none, &r).line(),
            "BROKEN safety trips <= 0 (--allow-trip RULE to allow): 1 (link_lost at tick 536)"
        );
        let other = Limits {
            allow_trips: Some(vec![TripRule::Watchdog]),
            ..none.clone()
        };
        assert!(!judged(&other, &r).held, "another rule allowed");
        let this = Limits {
            allow_trips: Some(vec![TripRule::LinkLost]),
            ..none.clone()
        };
        assert_eq!(
            judged(&this, &r).line(),
            "held   safety trips <= 0 (allowed: link_lost): 0 (link_lost at tick 536, allowed)"
        );
        // A fall allowed allows the supervisor's fallen rule too.
        r.trips[0].rule = TripRule::Fallen;
        let fall = Limits {
            allow_fall: Some(true),
            ..none.clone()
        };
        assert!(judged(&fall, &r).held);
        assert!(!judged(&none, &r).held);
        // A limits file names the rules; an unknown one is an error naming it.
        let l = limits("allow_trips = [\"watchdog\", \"link_lost\"]\n").unwrap();
        assert_eq!(
            l.allow_trips,
            Some(vec![TripRule::Watchdog, TripRule::LinkLost])
        );
        let e = limits("allow_trips = [\"watchdgo\"]\n").unwrap_err();
        assert!(e.contains("watchdgo") && e.contains("allow_trips"), "{e}");
    }
}
