//! The `--stats-out` file of the controller.

use runtime::RtApplied;
use serde::Serialize;

use crate::cli::Clock;
use crate::ports::LinkCounters;
use crate::serve::StopReason;

/// The controller's statistics:
/// `{"process":"controller","clock":..,"rt":RtApplied,"answered":..,"flagged_missed":..,
/// "links":{"measurement":{"received","lost","out_of_order"},"command":{"sent"},
/// "telemetry":{"sent"}},"stop":"plant_stop"|"plant_gone"|"shutdown"|null}` plus
/// `"error":".."` after a failure.
#[derive(Debug, Clone, Serialize)]
pub struct Stats {
    /// Always `"controller"`.
    pub process: &'static str,
    /// The clock mode.
    pub clock: Clock,
    /// The real-time settings actually applied, with warnings.
    pub rt: RtApplied,
    /// Measurements answered.
    pub answered: u64,
    /// Lockstep: answers flagged `MISSED` by an injected stall.
    pub flagged_missed: u64,
    /// Per-link counters.
    pub links: LinkCounters,
    /// Why the loop stopped; `null` after a failure.
    pub stop: Option<StopReason>,
    /// The failure, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shape_is_the_agreed_one() {
        let s = Stats {
            process: "controller",
            clock: Clock::Realtime,
            rt: RtApplied::default(),
            answered: 5,
            flagged_missed: 0,
            links: LinkCounters::default(),
            stop: Some(StopReason::PlantStop),
            error: None,
        };
        let v: serde_json::Value = serde_json::to_value(&s).unwrap();
        assert_eq!(v["process"], "controller");
        assert_eq!(v["clock"], "realtime");
        assert_eq!(v["answered"], 5);
        assert_eq!(v["links"]["measurement"]["lost"], 0);
        assert_eq!(v["links"]["command"]["sent"], 0);
        assert_eq!(v["links"]["telemetry"]["sent"], 0);
        assert_eq!(v["stop"], "plant_stop");
        assert!(v["rt"]["warnings"].is_array());
    }
}
