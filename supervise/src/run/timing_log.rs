//! `timing.hlog`, a consumer of the run's records (`observe::timing::TimingLog`): the timing
//! histograms in memory, one interval of a few kB written per second through a buffered file,
//! on the pass that closes it. The shape of a consumer's file (see `feed.rs`, "Adding a
//! consumer"): a `create` of the plan.

use super::plan::Plan;
use anyhow::Result;
use observe::timing::TimingLog;
use std::time::SystemTime;

/// The timing log of `plan`'s run, its clock started now.
pub(super) fn create(plan: &Plan) -> Result<TimingLog> {
    TimingLog::create(&plan.out.join("timing.hlog"), SystemTime::now())
}
