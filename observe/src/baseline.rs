//! The machine's own timer floor, as a run's report and provenance carry it: what
//! `monitor baseline` measured (`supervise::baseline` measures it).

use crate::timing::Quantiles;
use runtime::RtApplied;
use serde::{Deserialize, Serialize};

/// The result of a baseline run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// Ticks released.
    pub ticks: u64,
    /// Rate [Hz].
    pub rate_hz: f64,
    /// Wake-up interval between ticks [us] (0: straight to each deadline).
    pub poll_us: u64,
    /// Release lateness [us].
    pub lateness: Quantiles,
    /// Ticks released more than a period late.
    pub overruns: u64,
    /// The real-time settings actually applied.
    pub rt: RtApplied,
}
