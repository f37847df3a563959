//! The verdict of a run against its limits: each limit named, held or broken, with the measured
//! value beside it. `monitor run` judges its `--max-*` options and the fall; `monitor soak`
//! judges the soak's tail limits too. A broken limit makes either exit with code 3.
//!
//! The limits come from a TOML file (`--limits FILE`, every key optional, an unknown key is an
//! error naming it) with command-line options over it:
//!
//! ```toml
//! max_lateness_p999 = "300us"   # plant tick lateness, 99.9th percentile
//! max_round_trip_p99 = "250us"  # measurement published -> command at the plant, 99th percentile
//! max_missed = 0                # missed cycles
//! max_dropped = 0               # samples lost, on the worst link
//! max_overruns = 0              # plant ticks released more than one period late
//! max_stalls = 0                # plant stalls (a wake-up more than a period late)
//! max_trips = 0                 # safety supervisor trips, of the rules not allowed
//! allow_trips = ["watchdog"]    # rules whose trips are not judged (`allow_fall` allows "fallen")
//! allow_fall = false            # a fallen pendulum is a broken limit unless allowed
//! ```
//!
//! The judgement is a pure function of the [`Report`]: `monitor analyze` of a recorded run gives
//! the same verdict as the live one for the same limits.

use crate::report::Report;
use anyhow::Result;
use common::safety::TripRule;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Duration;

/// The limits a run is judged against; `None` is not judged. They are kept in the run's
/// provenance, so that `monitor analyze` judges the recording by the same limits.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Plant tick lateness, 99th percentile.
    #[serde(
        default,
        with = "opt_duration",
        skip_serializing_if = "Option::is_none"
    )]
    pub max_lateness_p99: Option<Duration>,
    /// Plant tick lateness, 99.9th percentile.
    #[serde(
        default,
        with = "opt_duration",
        skip_serializing_if = "Option::is_none"
    )]
    pub max_lateness_p999: Option<Duration>,
    /// Round trip (measurement published -> command at the plant), 99th percentile.
    #[serde(
        default,
        with = "opt_duration",
        skip_serializing_if = "Option::is_none"
    )]
    pub max_round_trip_p99: Option<Duration>,
    /// Round trip, 99.9th percentile.
    #[serde(
        default,
        with = "opt_duration",
        skip_serializing_if = "Option::is_none"
    )]
    pub max_round_trip_p999: Option<Duration>,
    /// Missed cycles.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_missed: Option<u64>,
    /// Samples lost on any one link (the worst is judged).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_dropped: Option<u64>,
    /// Plant ticks released more than one period late.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_overruns: Option<u64>,
    /// Plant stalls (wake-ups more than a period late, each re-synchronised).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_stalls: Option<u64>,
    /// Safety supervisor trips, of the rules not in [`allow_trips`](Self::allow_trips).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_trips: Option<u64>,
    /// Rules whose trips are not judged (`["watchdog"]`); a fallen pendulum allowed by
    /// `allow_fall` allows the `fallen` rule's trip too.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub allow_trips: Option<Vec<TripRule>>,
    /// Whether a fallen pendulum is allowed (not allowed unless `true`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub allow_fall: Option<bool>,
}

/// A duration limit as text (`"250us"`, humantime), in a limits file and in the provenance.
mod opt_duration {
    use serde::{Deserialize, Deserializer, Serializer};
    use std::time::Duration;

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Duration>, D::Error> {
        let s = String::deserialize(d)?;
        humantime::parse_duration(&s).map(Some).map_err(|e| {
            serde::de::Error::custom(format!(
                "{s:?} is not a duration ({e}); write e.g. \"250us\""
            ))
        })
    }

    // serde's `with` hands the field by reference.
    #[allow(clippy::ref_option)]
    pub fn serialize<S: Serializer>(d: &Option<Duration>, s: S) -> Result<S::Ok, S::Error> {
        match d {
            Some(d) => s.serialize_str(&humantime::format_duration(*d).to_string()),
            None => s.serialize_none(),
        }
    }
}

impl Limits {
    /// Reads a limits file; an error names the file, the key and the line.
    pub fn load(path: &Path) -> Result<Self> {
        let text = runtime::read_text(path, "limits file", runtime::MAX_INPUT_BYTES)?;
        toml::from_str(&text).map_err(|e| {
            anyhow::Error::new(crate::BadInput(format!(
                "limits file {}: {e}",
                path.display()
            )))
        })
    }

    /// `self` with every limit `over` sets replacing this one's.
    #[must_use]
    pub fn overridden_by(self, over: &Self) -> Self {
        Self {
            max_lateness_p99: over.max_lateness_p99.or(self.max_lateness_p99),
            max_lateness_p999: over.max_lateness_p999.or(self.max_lateness_p999),
            max_round_trip_p99: over.max_round_trip_p99.or(self.max_round_trip_p99),
            max_round_trip_p999: over.max_round_trip_p999.or(self.max_round_trip_p999),
            max_missed: over.max_missed.or(self.max_missed),
            max_dropped: over.max_dropped.or(self.max_dropped),
            max_overruns: over.max_overruns.or(self.max_overruns),
            max_stalls: over.max_stalls.or(self.max_stalls),
            max_trips: over.max_trips.or(self.max_trips),
            allow_trips: over.allow_trips.clone().or(self.allow_trips),
            allow_fall: over.allow_fall.or(self.allow_fall),
        }
    }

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
    /// The rules whose trips are not judged: `allow_trips`, and `fallen` if a fall is allowed.
    pub fn allowed_trips(&self) -> Vec<TripRule> {
        let mut rules = self.allow_trips.clone().unwrap_or_default();
        if self.allow_fall.unwrap_or(false) && !rules.contains(&TripRule::Fallen) {
            rules.push(TripRule::Fallen);
        }
        rules
    }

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

/// One limit, judged.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Check {
    /// What is limited (`"lateness p99.9"`, `"missed cycles"`, ...).
    pub limit: String,
    /// The bound (`"<= 300 us"`).
    pub bound: String,
    /// What was measured.
    pub measured: String,
    /// Whether the limit held.
    pub held: bool,
}

impl Check {
    fn count(name: &str, measured: u64, max: u64) -> Self {
        Self {
            limit: name.to_owned(),
            bound: format!("<= {max}"),
            measured: measured.to_string(),
            held: measured <= max,
        }
    }

    /// `held   lateness p99.9 <= 300 us: 165.2 us`.
    pub fn line(&self) -> String {
        format!(
            "{:<6} {} {}: {}",
            if self.held { "held" } else { "BROKEN" },
            self.limit,
            self.bound,
            self.measured
        )
    }
}

/// Every limit of a run, judged.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Verdict {
    /// The checks, in a fixed order.
    pub checks: Vec<Check>,
}

impl Verdict {
    /// Whether every limit held.
    pub fn held(&self) -> bool {
        self.checks.iter().all(|c| c.held)
    }

    /// The broken limits, one line each.
    pub fn broken(&self) -> Vec<String> {
        self.checks
            .iter()
            .filter(|c| !c.held)
            .map(|c| format!("{} {}: {}", c.limit, c.bound, c.measured))
            .collect()
    }

    /// The Markdown section.
    pub fn markdown(&self) -> String {
        let mut o = format!(
            "verdict: {}\n",
            if self.held() {
                "every limit held"
            } else {
                "LIMIT BROKEN"
            }
        );
        for c in &self.checks {
            let _ = writeln!(o, "  {}", c.line());
        }
        o
    }
}

/// The soak's default limits.
pub fn default_limits() -> Limits {
    Limits {
        max_lateness_p999: Some(Duration::from_micros(300)),
        max_round_trip_p99: Some(Duration::from_micros(250)),
        max_missed: Some(0),
        max_dropped: Some(0),
        max_overruns: Some(0),
        max_stalls: Some(0),
        max_trips: Some(0),
        allow_fall: Some(false),
        ..Limits::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(text: &str) -> Result<Limits, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn a_limits_file_reads_durations_and_counts_and_names_a_bad_key() {
        let l =
            limits("max_lateness_p999 = \"300us\"\nmax_missed = 0\nallow_fall = true\n").unwrap();
        assert_eq!(l.max_lateness_p999, Some(Duration::from_micros(300)));
        assert_eq!(l.max_missed, Some(0));
        assert_eq!(l.allow_fall, Some(true));
        let e = limits("max_mised = 0\n").unwrap_err();
        assert!(e.contains("max_mised") && e.contains("line 1"), "{e}");
        let e = limits("max_round_trip_p99 = \"fast\"\n").unwrap_err();
        assert!(
            e.contains("max_round_trip_p99") && e.contains("not a duration"),
            "{e}"
        );
        let e = limits("max_missed = -1\n").unwrap_err();
        assert!(e.contains("max_missed"), "{e}");
    }

    #[test]
    fn options_override_the_file() {
        let file = limits("max_missed = 5\nmax_dropped = 1\n").unwrap();
        let over = Limits {
            max_missed: Some(0),
            ..Limits::default()
        };
        let l = file.overridden_by(&over);
        assert_eq!((l.max_missed, l.max_dropped), (Some(0), Some(1)));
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

    #[test]
    fn limits_round_trip_through_json_for_the_provenance() {
        let l = Limits {
            max_round_trip_p99: Some(Duration::from_micros(250)),
            max_missed: Some(0),
            allow_fall: Some(false),
            ..Limits::default()
        };
        let j = serde_json::to_string(&l).unwrap();
        assert_eq!(
            j,
            r#"{"max_round_trip_p99":"250us","max_missed":0,"allow_fall":false}"#
        );
        assert_eq!(serde_json::from_str::<Limits>(&j).unwrap(), l);
    }
}
