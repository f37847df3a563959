//! The limits a run is judged against ([`Limits`]), and the shape of the verdict ([`Verdict`]:
//! each limit named, held or broken, with the measured value beside it). The judgement of a
//! report is `crate::verdict`.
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
    pub(crate) fn count(name: &str, measured: u64, max: u64) -> Self {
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
