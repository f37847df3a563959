//! A run on another host: what the monitor asks of a rig box's `bridge serve`
//! ([`RunRequest`]), what the rig box answers ([`Accepted`]), and what it hands back when its
//! children have stopped ([`Finished`]). Defined here, beside the other things the processes
//! agree on, so that the monitor (which writes the request) does not link the network stack
//! that carries it (`bridge`, zenoh).
//!
//! The request carries the children's command lines as the monitor's own builder made them
//! (`supervise::run::children`), so a remote run starts the same children with the same
//! options as a local one; the rig box parses them with the children's own parsers and
//! replaces what is its own to decide: the rig, its calibration, the paths, the parent, the
//! CPUs (see `bridge::serve`).

use serde::{Deserialize, Serialize};

use super::mode::Clock;

/// The name of [`BridgeStats`] in the monitor's output directory.
pub const BRIDGE_STATS_FILE: &str = "bridge.json";

/// The version of these messages; a rig box of another version refuses the request.
/// Version 2 added [`RunRequest::controller_on`] (a version-1 rig box would have started a
/// second controller).
pub const REMOTE_VERSION: u32 = 2;

/// Where the controller of a remote run runs (`monitor run --controller-on`); the plant and
/// its rig are always the rig box's.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerOn {
    /// On the rig box, beside the plant: the loop stays on one host, the monitor alone is
    /// across the network.
    #[default]
    RigBox,
    /// On the workstation, beside the monitor (real time only): each measurement and its
    /// command cross the network, and the round trip has a `network` segment.
    Workstation,
}

impl ControllerOn {
    /// Its name on the command line and in the recording.
    pub const fn name(self) -> &'static str {
        match self {
            Self::RigBox => "rig-box",
            Self::Workstation => "workstation",
        }
    }
}

impl std::fmt::Display for ControllerOn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What the monitor asks of a rig box: one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRequest {
    /// [`REMOTE_VERSION`] of the monitor.
    pub version: u32,
    /// The run's prefix (the same on both hosts: the services' names cross unchanged).
    pub prefix: String,
    /// The clock.
    pub clock: Clock,
    /// The scenario as the monitor wrote it (`scenario.toml`).
    pub scenario_toml: String,
    /// Where the controller runs: with [`ControllerOn::Workstation`] the rig box starts the
    /// plant alone (the monitor's host starts the controller).
    pub controller_on: ControllerOn,
    /// `controller-proc`'s command line, without the program name (checked by the rig box
    /// either way, run there only with [`ControllerOn::RigBox`]).
    pub controller_args: Vec<String>,
    /// `plant-proc`'s command line, without the program name.
    pub plant_args: Vec<String>,
    /// The host name of the monitor, for the rig box's log.
    pub monitor_host: String,
}

/// The rig box's answer to a request it took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Accepted {
    /// [`REMOTE_VERSION`] of the rig box.
    pub version: u32,
    /// The rig box's host name.
    pub host: String,
    /// The rig the rig box drives (its own `--rig`).
    pub rig: String,
    /// Where the rig box keeps the run's files.
    pub dir: String,
}

/// An answer to a request: taken, or refused with the reason.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Answer {
    /// The run is starting.
    Accepted(Accepted),
    /// Not started, and why (a run already under way, a version, an option the children
    /// refused).
    Refused(String),
}

/// What the rig box hands back once both children have exited.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Finished {
    /// `plant.json` (the plant's stats file), verbatim, if the plant wrote one.
    pub plant_stats: Option<String>,
    /// `controller.json`, verbatim, if the controller wrote one.
    pub controller_stats: Option<String>,
    /// `plant.log`, its last 64 KiB.
    pub plant_log: String,
    /// `controller.log`, its last 64 KiB.
    pub controller_log: String,
    /// How each child ended, as `runtime::describe_exit` says it (`exited with code 0`).
    pub exits: Vec<(String, String)>,
    /// Whether each child succeeded, in the order of `exits`.
    pub succeeded: Vec<bool>,
    /// Why the rig box stopped the run itself, if it did (the monitor's link was lost).
    pub stopped_because: Option<String>,
    /// What the rig box's bridge moved, route by route.
    pub bridge: Vec<RouteCount>,
}

/// What one route of a bridge moved, for its stats and the run's report.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RouteCount {
    /// The service (`P/measurement`).
    pub service: String,
    /// `to-network` (read from iceoryx2, put on zenoh) or `from-network`.
    pub way: String,
    /// Samples forwarded.
    pub forwarded: u64,
    /// Samples that were overwritten before the bridge read them (a gap in their sequence
    /// numbers at the bridge's own subscriber: real time only; lockstep waits instead).
    pub lost: u64,
    /// Messages from the network that did not decode (counted, never forwarded).
    pub undecodable: u64,
}

/// The network's round trip as the monitor's end measured it: a small query to the rig box's
/// bridge and its answer, both ends on the monitor's host's clock [us].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RoundTrips {
    /// Answers timed.
    pub count: u64,
    /// Median [us].
    pub p50: f64,
    /// 99th percentile [us].
    pub p99: f64,
    /// 99.9th percentile [us].
    pub p999: f64,
    /// Longest [us].
    pub max: f64,
    /// Asked and not answered within a second.
    pub unanswered: u64,
}

/// What a remote run's bridges did, as the monitor's end writes it (`bridge.json` in the
/// monitor's output directory) and the report reads it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BridgeStats {
    /// The rig box's endpoint.
    pub endpoint: String,
    /// The rig box, as it answered the request (`None`: it never did).
    pub rig_box: Option<Accepted>,
    /// The monitor's host.
    pub monitor_host: String,
    /// Where the controller ran (absent in the stats of a version-1 bridge: on the rig box).
    #[serde(default)]
    pub controller_on: ControllerOn,
    /// The rig box's bridge's routes (empty if it never handed them back: a lost link).
    pub rig: Vec<RouteCount>,
    /// The monitor's bridge's routes.
    pub monitor: Vec<RouteCount>,
    /// The network's round trip.
    pub network: RoundTrips,
    /// Why the rig box stopped the run itself, if it did.
    pub stopped_because: Option<String>,
    /// How the rig box's children ended.
    pub exits: Vec<(String, String)>,
    /// Why the monitor's bridge failed, if it did (the lost link).
    pub failure: Option<String>,
}
