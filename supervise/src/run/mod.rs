//! `monitor run`: builds the scenario, starts `controller-proc` and `plant-proc`, waits for
//! every link, records everything until the plant stops, and writes the report.
//!
//! A run is a sequence of phases ([`run_plan`]), each in its file:
//!
//! | phase | file | what |
//! |---|---|---|
//! | [`Plan::new`] | `plan.rs` | the options checked and decided: scenario, paths, clock, real-time plan, programs; touches nothing |
//! | `prepare` | `prepare.rs` | the prefix claimed, the output directory made ready, `scenario.toml` written, every consumer created |
//! | `Children::spawn` | `children.rs` | the emulator (with `--rig emulator`), the controller and the plant started |
//! | `Children::connect` | `children.rs` | every link up, the `--set` changes sent (`params.rs`), then the monitor's Ready |
//! | `observe` | `live.rs` | the live loop: every record into every consumer, the status line, the children watched |
//! | `Children::stop` | `children.rs` | the shutdown order: the plant, the controller, the emulator, reading meanwhile |
//! | `report` | `finish.rs` | the facts, the recording and the timing log finished, the report, the verdict |
//!
//! The records come from a `Source` (the iceoryx2 taps) and go to every consumer
//! (`observe::consumer::Consumer`: the fold, the recording, the timing log); `feed.rs` joins
//! them and says how to add a consumer or a source. `args.rs` holds the options.

use crate::baseline::Baseline;
use anyhow::Result;
use observe::limits::Limits;
use observe::report::Report;
use runtime::{Shutdown, now_ns};

mod args;
mod children;
mod feed;
mod finish;
mod foxglove;
mod live;
mod params;
mod plan;
mod prepare;
mod timing_log;

pub use args::*;
pub use feed::Source;
pub use params::{LIVE_MARGIN_TICKS, ParamsPort, SetArg, parse_set, plan_changes};
pub use plan::{Bins, LivePlan, Plan};
pub use prepare::RUN_FILES;

/// What a run is judged against and measured beside, beyond its options (`monitor soak`).
#[derive(Debug, Clone, Default)]
pub struct Extras {
    /// The limits of the verdict.
    pub limits: Limits,
    /// The bare loop measured just before, in the same sitting.
    pub baseline: Option<Baseline>,
    /// The competing load that runs beside the loop, described.
    pub load: Option<String>,
}

/// What a run ended with.
pub struct Outcome {
    /// The report.
    pub report: Report,
    /// Limits that were exceeded (exit code 3).
    pub violations: Vec<String>,
}

/// Runs `monitor run`.
pub fn run(a: &RunArgs, shutdown: &Shutdown) -> Result<Outcome> {
    let extras = Extras {
        limits: a.limits(),
        ..Extras::default()
    };
    run_with(a, shutdown, &extras)
}

/// Runs as [`run`] does, judged against `extras.limits` and with its other facts in the report.
pub fn run_with(a: &RunArgs, shutdown: &Shutdown, extras: &Extras) -> Result<Outcome> {
    // The start of the report's `startup_ms`.
    let started_ns = now_ns();
    let plan = Plan::new(a)?;
    run_plan(&plan, started_ns, shutdown, extras)
}

/// Runs `plan`, every phase after the plan in turn (see the module docs); `started_ns`
/// (`CLOCK_MONOTONIC`) is the start of the report's `startup_ms`.
pub fn run_plan(
    plan: &Plan,
    started_ns: u64,
    shutdown: &Shutdown,
    extras: &Extras,
) -> Result<Outcome> {
    let mut run = prepare::prepare(plan)?;
    // Declared after `run`, dropped before it: on an early failure the children are stopped
    // before the files are finished and the ports closed.
    let mut children = children::Children::spawn(
        plan,
        &run.scenario_path,
        run.rig_calibration_path.as_deref(),
    )?;
    children.connect(plan, &mut run.feed.ports, &mut run.feed.params, shutdown)?;
    let mut ending = live::observe(plan, &mut run.feed, &mut children, shutdown)?;
    children.stop(plan, &mut run.feed, &mut ending)?;
    finish::report(plan, run, ending, started_ns, shutdown, extras)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plant_and_the_controller_share_the_highest_cpu_only_when_there_are_two() {
        assert_eq!(default_shared_cpu(&[0, 1]), Some(1));
        assert_eq!(default_shared_cpu(&[2, 5, 3]), Some(5));
        // One CPU: pinning changes nothing; none known: nothing to pin to.
        assert_eq!(default_shared_cpu(&[0]), None);
        assert_eq!(default_shared_cpu(&[]), None);
    }
}
