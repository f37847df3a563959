//! The names of a run's services, derived from its prefix ([`ServiceNames`]), and a fresh
//! prefix for each run ([`fresh_run_id`]).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use super::error::LinkError;
use super::middleware::MAX_PREFIX_LEN;

/// The names of all services of one run, derived from a prefix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
    measurement: String,
    truth: String,
    command: String,
    telemetry: String,
    events: String,
    params: String,
    measurement_ready: String,
    command_ready: String,
    taps: [String; 4],
}

impl ServiceNames {
    /// Validates `prefix` (non-empty, at most [`MAX_PREFIX_LEN`] bytes, only ASCII letters,
    /// digits and `-_/.`) and derives the service names from it.
    pub fn new(prefix: &str) -> Result<Self, LinkError> {
        let invalid = |reason: String| LinkError::InvalidPrefix {
            prefix: prefix.to_owned(),
            reason,
        };
        if prefix.is_empty() {
            return Err(invalid("it is empty".to_owned()));
        }
        if prefix.len() > MAX_PREFIX_LEN {
            return Err(invalid(format!(
                "it is {} bytes long, at most {MAX_PREFIX_LEN} are allowed",
                prefix.len()
            )));
        }
        if let Some(c) = prefix
            .chars()
            .find(|&c| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '/' | '.')))
        {
            return Err(invalid(format!(
                "character {c:?} is not allowed (use ASCII letters, digits and -_/.)"
            )));
        }
        Ok(Self {
            prefix: prefix.to_owned(),
            measurement: format!("{prefix}/measurement"),
            truth: format!("{prefix}/truth"),
            command: format!("{prefix}/command"),
            telemetry: format!("{prefix}/telemetry"),
            events: format!("{prefix}/events"),
            params: format!("{prefix}/params"),
            measurement_ready: format!("{prefix}/measurement.ready"),
            command_ready: format!("{prefix}/command.ready"),
            taps: ["measurement", "truth", "command", "telemetry"]
                .map(|link| format!("{prefix}/{link}.tap")),
        })
    }

    /// The prefix these names were built from.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }
    /// `{prefix}/measurement`: [`Measurement`](crate::Measurement), plant → controller.
    pub fn measurement(&self) -> &str {
        &self.measurement
    }
    /// `{prefix}/truth`: [`PlantTruth`](crate::PlantTruth), plant → monitor.
    pub fn truth(&self) -> &str {
        &self.truth
    }
    /// `{prefix}/command`: [`ForceCommand`](crate::ForceCommand), controller → plant.
    pub fn command(&self) -> &str {
        &self.command
    }
    /// `{prefix}/telemetry`: [`Telemetry`](crate::Telemetry), controller → monitor.
    pub fn telemetry(&self) -> &str {
        &self.telemetry
    }
    /// `{prefix}/events`: [`RunEvent`](crate::RunEvent), anyone → monitor.
    pub fn events(&self) -> &str {
        &self.events
    }
    /// `{prefix}/params`: [`ParamChange`](crate::msg::ParamChange), monitor → controller and
    /// plant: live parameter changes.
    pub fn params(&self) -> &str {
        &self.params
    }
    /// `{prefix}/measurement.ready`: event service, "a measurement was published".
    pub fn measurement_ready(&self) -> &str {
        &self.measurement_ready
    }
    /// `{prefix}/command.ready`: event service, "a command was published".
    pub fn command_ready(&self) -> &str {
        &self.command_ready
    }

    /// `{prefix}/measurement.tap`: batches of measurements, plant → monitor (lockstep).
    pub fn measurement_tap(&self) -> &str {
        &self.taps[0]
    }
    /// `{prefix}/truth.tap`: batches of truth, plant → monitor (lockstep).
    pub fn truth_tap(&self) -> &str {
        &self.taps[1]
    }
    /// `{prefix}/command.tap`: batches of commands, controller → monitor (lockstep).
    pub fn command_tap(&self) -> &str {
        &self.taps[2]
    }
    /// `{prefix}/telemetry.tap`: batches of telemetry, controller → monitor (lockstep).
    pub fn telemetry_tap(&self) -> &str {
        &self.taps[3]
    }

    /// Every service of the run, with whether it is publish/subscribe (or an event service).
    pub(super) fn all(&self) -> [(&str, bool); 12] {
        [
            (&self.measurement, true),
            (&self.truth, true),
            (&self.command, true),
            (&self.telemetry, true),
            (&self.events, true),
            (&self.params, true),
            (&self.measurement_ready, false),
            (&self.command_ready, false),
            (&self.taps[0], true),
            (&self.taps[1], true),
            (&self.taps[2], true),
            (&self.taps[3], true),
        ]
    }
}

/// A run id that is unique on this machine, e.g. `hil-4242-18a3f0c2b7d4e000`
/// (`hil-<pid>-<nanoseconds since the Unix epoch, hex>`); a valid [`ServiceNames`] prefix.
///
/// Successive calls in one process always return different ids.
pub fn fresh_run_id() -> String {
    static LAST: AtomicU64 = AtomicU64::new(0);
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    let mut prev = LAST.load(Ordering::Relaxed);
    let stamp = loop {
        let next = now.max(prev.saturating_add(1));
        match LAST.compare_exchange_weak(prev, next, Ordering::Relaxed, Ordering::Relaxed) {
            Ok(_) => break next,
            Err(actual) => prev = actual,
        }
    };
    format!("hil-{}-{stamp:x}", std::process::id())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_names_follow_the_prefix() {
        let n = ServiceNames::new("run-1/a.b_c").unwrap();
        assert_eq!(n.prefix(), "run-1/a.b_c");
        assert_eq!(n.measurement(), "run-1/a.b_c/measurement");
        assert_eq!(n.truth(), "run-1/a.b_c/truth");
        assert_eq!(n.command(), "run-1/a.b_c/command");
        assert_eq!(n.telemetry(), "run-1/a.b_c/telemetry");
        assert_eq!(n.events(), "run-1/a.b_c/events");
        assert_eq!(n.params(), "run-1/a.b_c/params");
        assert_eq!(n.measurement_ready(), "run-1/a.b_c/measurement.ready");
        assert_eq!(n.command_ready(), "run-1/a.b_c/command.ready");
        assert_eq!(n.truth_tap(), "run-1/a.b_c/truth.tap");
        assert_eq!(n.telemetry_tap(), "run-1/a.b_c/telemetry.tap");
    }

    #[test]
    fn bad_prefixes_are_rejected_with_a_reason() {
        let msg = |p: &str| ServiceNames::new(p).unwrap_err().to_string();
        assert!(msg("").contains("empty"), "{}", msg(""));
        assert!(msg("a b").contains("' '"), "{}", msg("a b"));
        assert!(msg("iox2://x").contains("':'"), "{}", msg("iox2://x"));
        assert!(msg(&"x".repeat(201)).contains("201 bytes"));
        assert!(ServiceNames::new(&"x".repeat(200)).is_ok());
    }

    #[test]
    fn fresh_run_ids_are_unique_valid_prefixes() {
        let a = fresh_run_id();
        let b = fresh_run_id();
        assert_ne!(a, b);
        assert!(a.starts_with(&format!("hil-{}-", std::process::id())));
        ServiceNames::new(&a).unwrap();
    }
}
