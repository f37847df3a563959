//! Who is on the other side: the live processes that hold a run's services ([`Holder`]), the
//! liveness of a port's peers ([`PeerStatus`]) and what cleaning up dead nodes did
//! ([`CleanupReport`]).

use core::fmt;

use iceoryx2::node::NodeState;
use iceoryx2::prelude::CallbackProgression;

use super::error::LinkError;
use super::middleware::Svc;

/// A live process that has a service of a run open: its node name, pid and command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    /// The iceoryx2 node name (`monitor`, `plant`, `controller`, ...).
    pub node: String,
    /// Its process id.
    pub pid: i32,
}

impl fmt::Display for Holder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (pid {}", self.node, self.pid)?;
        // Its command line says which run it is (`--out DIR`), where this machine tells it.
        if let Ok(cmd) = std::fs::read(format!("/proc/{}/cmdline", self.pid)) {
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            let cmd = cmd.trim();
            let cut: String = cmd.chars().take(300).collect();
            let more = if cut.len() < cmd.len() { "..." } else { "" };
            write!(f, ": {cut}{more}")?;
        }
        f.write_str(")")
    }
}

/// The live nodes among `states` other than `own`, added to `out` once each.
pub(super) fn alive_holders<S: iceoryx2::service::Service>(
    states: &[NodeState<S>],
    own: &iceoryx2::identifiers::UniqueNodeId,
    out: &mut Vec<(iceoryx2::identifiers::UniqueNodeId, Holder)>,
) {
    use iceoryx2::node::NodeView as _;
    for state in states {
        let NodeState::Alive(view) = state else {
            continue;
        };
        let id = *view.id();
        if id == *own || out.iter().any(|(i, _)| *i == id) {
            continue;
        }
        let holder = view.details().as_ref().map_or_else(
            || Holder {
                node: "an unknown node".to_owned(),
                pid: 0,
            },
            |d| Holder {
                node: d.name().to_string(),
                pid: d.process_id().value(),
            },
        );
        out.push((id, holder));
    }
}

/// Liveness of the ports on the other side of a link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PeerStatus {
    /// Ports registered with the service (includes crashed ones not yet cleaned up).
    pub registered: usize,
    /// Registered ports whose process is alive.
    pub alive: usize,
    /// Registered ports whose process died (their resources are reclaimed by
    /// [`Link::cleanup_dead_nodes`](crate::Link::cleanup_dead_nodes)).
    pub dead: usize,
}

/// Result of [`Link::cleanup_dead_nodes`](crate::Link::cleanup_dead_nodes).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes whose stale resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be cleaned up (e.g. missing permissions).
    pub failed: u64,
}

/// Liveness of the ports with the given node ids, using the service's node list.
pub(super) fn peer_status<F: iceoryx2::service::port_factory::PortFactory<Service = Svc>>(
    factory: &F,
    service: &str,
    port_nodes: &[iceoryx2::identifiers::UniqueNodeId],
) -> Result<PeerStatus, LinkError> {
    let mut alive_nodes = Vec::new();
    let mut dead_nodes = Vec::new();
    factory
        .nodes(|state| {
            match &state {
                NodeState::Alive(_) => alive_nodes.push(*state.node_id()),
                NodeState::Dead(_) => dead_nodes.push(*state.node_id()),
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
            }
            CallbackProgression::Continue
        })
        .map_err(|e| LinkError::Peers {
            service: service.to_owned(),
            reason: e.to_string(),
        })?;
    let mut status = PeerStatus {
        registered: port_nodes.len(),
        ..PeerStatus::default()
    };
    for id in port_nodes {
        if alive_nodes.contains(id) {
            status.alive += 1;
        } else if dead_nodes.contains(id) {
            status.dead += 1;
        }
    }
    Ok(status)
}
