//! [`Link`], one process's iceoryx2 node: opening it in this user's root, and the run-wide
//! queries on it (who holds a run's services, claiming a prefix).

use core::fmt;

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeCreationFailure};
use iceoryx2::prelude::{
    MessagingPattern, NodeName, SemanticString, ServiceName, SignalHandlingMode,
};
use iceoryx2::service::Service as _;

use super::error::LinkError;
use super::liveness::{CleanupReport, Holder, alive_holders};
use super::middleware::Svc;
use super::names::ServiceNames;
use crate::root::IpcRoot;

/// One process's connection to iceoryx2 (an `ipc` node). Creates the ports.
pub struct Link {
    pub(super) node: Node<Svc>,
    name: String,
}

impl fmt::Debug for Link {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Link")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl Link {
    /// Creates an iceoryx2 `ipc` node called `name` (e.g. `"plant"`) in this user's root
    /// ([`IpcRoot::from_env`]) and removes the stale shared-memory resources of nodes whose
    /// process died (crashed earlier runs).
    pub fn open(name: &str) -> Result<Self, LinkError> {
        Self::open_in(name, &IpcRoot::from_env()?)
    }

    /// [`open`](Self::open) in the root `root`: creates it if missing and refuses it unless it
    /// is this user's alone ([`IpcRoot::prepare`]), refuses a node counter segment of another
    /// user's, and names a damaged one with how to clear it.
    pub fn open_in(name: &str, root: &IpcRoot) -> Result<Self, LinkError> {
        let node_error = |reason: String| LinkError::Node {
            name: name.to_owned(),
            reason,
        };
        let node_name =
            NodeName::new(name).map_err(|e| node_error(format!("invalid name: {e}")))?;
        root.prepare()?;
        root.check_segments()?;
        let config = iceoryx2_config(root).map_err(node_error)?;
        let node = NodeBuilder::new()
            .config(&config)
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| match e {
                NodeCreationFailure::UnableToGenerateUniqueNodeId => root
                    .damaged_segment(&e.to_string())
                    .map_or_else(|| node_error(e.to_string()), LinkError::from),
                e => node_error(e.to_string()),
            })?;
        root.narrow_segments()?;
        let link = Self {
            node,
            name: name.to_owned(),
        };
        link.cleanup_dead_nodes();
        Ok(link)
    }

    /// The node name given to [`open`](Self::open).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Removes the resources of every node on this machine whose process died. Called by
    /// [`open`](Self::open); call it again e.g. after [`PeerStatus::dead`] became non-zero.
    ///
    /// [`PeerStatus::dead`]: crate::PeerStatus::dead
    pub fn cleanup_dead_nodes(&self) -> CleanupReport {
        let state = self.node.try_cleanup_dead_nodes();
        CleanupReport {
            cleaned: state.cleanups,
            failed: state.failed_cleanups,
        }
    }

    /// The live processes other than this one that have any service of the run open, without
    /// opening or changing any of them (a run that holds them is left untouched).
    pub fn holders(&self, names: &ServiceNames) -> Result<Vec<Holder>, LinkError> {
        let mut out = Vec::new();
        for (service, pubsub) in names.all() {
            let name = Self::service_name(service, "checking")?;
            let pattern = if pubsub {
                MessagingPattern::PublishSubscribe
            } else {
                MessagingPattern::Event
            };
            let details =
                Svc::details(&name, self.node.config(), pattern).map_err(|e| LinkError::Peers {
                    service: service.to_owned(),
                    reason: format!("{e:?}"),
                })?;
            if let Some(nodes) = details.and_then(|d| d.dynamic_details) {
                alive_holders(&nodes.nodes, self.node.id(), &mut out);
            }
        }
        Ok(out.into_iter().map(|(_, h)| h).collect())
    }

    /// Fails with [`LinkError::PrefixInUse`] if any live process other than this one has a
    /// service of the run open.
    pub fn claim(&self, names: &ServiceNames) -> Result<(), LinkError> {
        self.claim_among(names, |_| true)
    }

    /// Fails with [`LinkError::PrefixInUse`] if a live process other than this one with this
    /// node's name (another `plant`, another `controller`) has a service of the run open:
    /// another run on the same prefix. A dead one does not count. Call it before opening any
    /// port, so that a refused process never joins the other run.
    pub fn claim_role(&self, names: &ServiceNames) -> Result<(), LinkError> {
        self.claim_among(names, |h| h.node == self.name)
    }

    fn claim_among(
        &self,
        names: &ServiceNames,
        counts: impl Fn(&Holder) -> bool,
    ) -> Result<(), LinkError> {
        let holders: Vec<String> = self
            .holders(names)?
            .iter()
            .filter(|h| counts(h))
            .map(ToString::to_string)
            .collect();
        if holders.is_empty() {
            return Ok(());
        }
        Err(LinkError::PrefixInUse {
            prefix: names.prefix().to_owned(),
            holders: holders.join(", "),
        })
    }

    pub(super) fn service_name(service: &str, op: &'static str) -> Result<ServiceName, LinkError> {
        ServiceName::new(service).map_err(|e| LinkError::InvalidServiceName {
            service: service.to_owned(),
            op,
            reason: e.to_string(),
        })
    }
}

/// iceoryx2's configuration for `root`: its defaults, with the root directory and the segments'
/// name prefix of [`IpcRoot`].
fn iceoryx2_config(root: &IpcRoot) -> Result<Config, String> {
    let mut config = Config::default();
    let dir = format!("{}/", root.dir().display());
    let dir = SemanticString::new(dir.as_bytes())
        .map_err(|e| format!("iceoryx2 refuses {dir} as its root: {e}"))?;
    config.global.set_root_path(&dir);
    config.global.prefix = SemanticString::new(root.shm_prefix().as_bytes())
        .map_err(|e| format!("iceoryx2 refuses {} as a prefix: {e}", root.shm_prefix()))?;
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_is_send() {
        fn assert_send<T: Send>() {}
        assert_send::<Link>();
    }
}
