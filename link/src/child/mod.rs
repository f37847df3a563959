//! The life cycle of a child process of a run (`plant-proc`, `controller-proc`), written once
//! ([`run`]): apply the real-time settings, open the node and the child's ports, run its
//! session, take the failures that are interruptions for the end they stand for, then publish
//! `Fault` (after a failure) and `Stop`, and write the `--stats-out` file, also after a failure.
//!
//! The options the two children share are [`ChildArgs`] (`args`), which the monitor builds to
//! start them.
//!
//! What is each child's own is its [`Child`]: the ports it opens with which flags, its session
//! and what it counts, which failures it takes for an interruption, its Stop event and its stats
//! file.

mod args;

pub use args::{ChildArgs, DEFAULT_TIMEOUT, Inputs, STARTUP_POLL};

use crate::protocol::{
    ControllerPorts, ControllerStats, EndKind, Events, PlantPorts, PlantStats, StopReason,
};
use crate::{Link, LinkError, RunEventKind, Sender};
use anyhow::{Context, Result};
use runtime::{RtApplied, RtArgs, Shutdown};
use serde::Serialize;
use std::path::Path;

/// What the life cycle needs of a child's ports (`link::protocol`'s, one type per child).
pub trait Ports {
    /// The child on the events service; its node has this name.
    const SENDER: Sender;
    /// The child's executable, which starts its messages.
    const PROCESS: &'static str;
    /// How the child's session ends when it does not fail, as its stats file says.
    type End: Copy;
    /// The `--stats-out` file the child leaves.
    type Stats: Serialize;
    /// The child's end of the events service.
    fn events(&mut self) -> &mut Events;
    /// Makes the data sends give up at once when `shutdown` is requested.
    fn abort_sends_on(&mut self, shutdown: &Shutdown);
}

/// [`Ports`] for the ports `$ports` of the child `$sender`, by their inherent functions.
macro_rules! ports {
    ($ports:ident, $sender:ident, $process:literal, $end:ident, $stats:ident) => {
        impl Ports for $ports {
            const SENDER: Sender = Sender::$sender;
            const PROCESS: &'static str = $process;
            type End = $end;
            type Stats = $stats;
            fn events(&mut self) -> &mut Events {
                &mut self.events
            }
            fn abort_sends_on(&mut self, shutdown: &Shutdown) {
                $ports::abort_sends_on(self, shutdown);
            }
        }
    };
}

ports!(PlantPorts, Plant, "plant-proc", EndKind, PlantStats);
ports!(
    ControllerPorts,
    Controller,
    "controller-proc",
    StopReason,
    ControllerStats
);

/// How the session of the child `C` ends when it does not fail.
pub type End<C> = <<C as Child>::Ports as Ports>::End;

/// A child's `Stop` event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stop {
    /// Its `value` (the plant: ticks finished; the controller: measurements answered).
    pub value: u64,
    /// Its time [ns].
    pub t_ns: u64,
    /// Its text.
    pub text: String,
}

/// How a child's session went.
pub struct Outcome<C: Child + ?Sized> {
    /// How it ended; `None` after a failure.
    pub end: Option<End<C>>,
    /// The failure with its causes (`{:#}`), if any.
    pub error: Option<String>,
}

/// A child's own part of its life cycle ([`run`]): it holds what it counts, complete also after
/// a failure, for its Stop event and its stats file.
pub trait Child {
    /// Its ports.
    type Ports: Ports;

    /// Its session: waits for its peers and runs its loop, counting as it goes.
    fn session(&mut self, ports: &mut Self::Ports, shutdown: &Shutdown) -> Result<End<Self>>;

    /// Opens its ports on `link`, with its flags.
    fn open(&self, link: &Link) -> Result<Self::Ports, LinkError>;

    /// The end that the session's failure `e` stands for if it is an interruption (a send given
    /// up on a stop request, [`protocol::interrupted`](crate::protocol::interrupted)), not a
    /// failure.
    fn interruption(&self, e: &anyhow::Error, shutdown: &Shutdown) -> Option<End<Self>>;

    /// Its Stop event (and the time of its Fault event, after a failure).
    fn stop(&self, outcome: &Outcome<Self>) -> Stop;

    /// Called once its Stop is published (best effort): wakes a peer that waits on it.
    fn stopped(&self, ports: &Self::Ports) {
        let _ = ports;
    }

    /// Its stats file.
    fn stats(
        &self,
        rt: RtApplied,
        ports: &Self::Ports,
        outcome: Outcome<Self>,
    ) -> <Self::Ports as Ports>::Stats;
}

/// Runs a child: applies the real-time settings `rt`, opens the node and the child's ports, runs
/// its session, then publishes `Fault` (after a failure) and `Stop` and writes the stats file to
/// `stats_out`, also after a failure. Returns the session's failure first, then the Stop's, then
/// the stats file's.
pub fn run<C: Child>(
    mut child: C,
    rt: &RtArgs,
    stats_out: Option<&Path>,
    shutdown: &Shutdown,
) -> Result<()> {
    let sender = <C::Ports as Ports>::SENDER;
    let rt = rt.request().apply();
    for w in &rt.warnings {
        eprintln!("{}: warning: {w}", <C::Ports as Ports>::PROCESS);
    }
    let link = Link::open(sender.name()).context("opening the iceoryx2 node")?;
    let mut ports = child
        .open(&link)
        .with_context(|| format!("opening the {}'s ports", sender.name()))?;
    ports.abort_sends_on(shutdown);
    let result = child
        .session(&mut ports, shutdown)
        .or_else(|e| child.interruption(&e, shutdown).ok_or(e));

    let outcome = Outcome::<C> {
        end: result.as_ref().ok().copied(),
        error: result.as_ref().err().map(|e| format!("{e:#}")),
    };
    let stop = child.stop(&outcome);
    if let Some(e) = &outcome.error {
        // Best effort: the failure itself is reported by the caller.
        let _ = ports.events().publish(RunEventKind::Fault, 0, stop.t_ns, e);
    }
    let stopped = ports
        .events()
        .publish(RunEventKind::Stop, stop.value, stop.t_ns, &stop.text)
        .context("publishing the stop event");
    child.stopped(&ports);
    let written = stats_out.map_or(Ok(()), |path| {
        runtime::write_json(path, &child.stats(rt, &ports, outcome))
            .with_context(|| format!("writing the statistics to {}", path.display()))
    });
    result?;
    stopped?;
    written
}
