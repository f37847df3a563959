//! The `--stats-out` file of the plant.

use runtime::RtApplied;
use serde::Serialize;

use crate::cli::Clock;
use crate::ports::LinkCounters;

/// How the run ended, in the stats file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndKind {
    /// The scenario ran to its end.
    Finished,
    /// SIGINT/SIGTERM.
    Interrupted,
    /// A failure; see `error`.
    Error,
}

/// The plant's statistics:
/// `{"process":"plant","clock":..,"rt":RtApplied,"ticks":..,"missed_cycles":..,"overruns":..,
/// "links":{"command":{"received","lost","out_of_order"},"measurement":{"sent"},"truth":{"sent"}},
/// "wall_s":..,"end":"finished"|"interrupted"|"error"}` plus `"error":".."` after a failure.
#[derive(Debug, Clone, Serialize)]
pub struct Stats {
    /// Always `"plant"`.
    pub process: &'static str,
    /// The clock mode.
    pub clock: Clock,
    /// The real-time settings actually applied, with warnings.
    pub rt: RtApplied,
    /// Ticks finished.
    pub ticks: u64,
    /// Missed cycles (ticks without a fresh command, after the first command).
    pub missed_cycles: u64,
    /// Real time: ticks released more than a period late.
    pub overruns: u64,
    /// Per-link counters.
    pub links: LinkCounters,
    /// Wall time of the tick loop [s].
    pub wall_s: f64,
    /// How the run ended.
    pub end: EndKind,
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
            process: "plant",
            clock: Clock::Lockstep,
            rt: RtApplied::default(),
            ticks: 3,
            missed_cycles: 1,
            overruns: 0,
            links: LinkCounters::default(),
            wall_s: 0.5,
            end: EndKind::Finished,
            error: None,
        };
        let v: serde_json::Value = serde_json::to_value(&s).unwrap();
        assert_eq!(v["process"], "plant");
        assert_eq!(v["clock"], "lockstep");
        assert_eq!(v["rt"]["mlockall"], false);
        assert_eq!(v["ticks"], 3);
        assert_eq!(v["links"]["command"]["out_of_order"], 0);
        assert_eq!(v["links"]["measurement"]["sent"], 0);
        assert_eq!(v["links"]["truth"]["sent"], 0);
        assert_eq!(v["end"], "finished");
        assert!(v.get("error").is_none());
    }
}
