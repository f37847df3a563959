//! [`LinkError`]: every failure of the transport (and of the crate), each naming its service and
//! operation.

use std::time::Duration;

use crate::root::RootError;

/// Every failure of this crate. Messages name the service and the operation.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LinkError {
    /// The service prefix given to [`ServiceNames::new`](crate::ServiceNames::new) is unusable.
    #[error("invalid service prefix '{prefix}': {reason}")]
    InvalidPrefix {
        /// The rejected prefix.
        prefix: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A service name is not accepted by iceoryx2.
    #[error("invalid service name '{service}' for {op}: {reason}")]
    InvalidServiceName {
        /// The rejected name.
        service: String,
        /// `"publishing"`, `"subscribing"`, `"notifying"` or `"listening"`.
        op: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// [`LinkOptions`](crate::LinkOptions) are out of range.
    #[error("invalid link options for service '{service}': {reason}")]
    InvalidOptions {
        /// The service the options were for.
        service: String,
        /// What is wrong with them.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    #[error("creating iceoryx2 node '{name}': {reason}")]
    Node {
        /// The requested node name.
        name: String,
        /// The underlying failure.
        reason: String,
    },
    /// The service exists with another payload type, size or alignment.
    #[error(
        "opening service '{service}' for {op}: peer was built with a different payload layout or \
         version (this side: {expected}; service offers: {offered})"
    )]
    IncompatiblePayload {
        /// The service name.
        service: String,
        /// `"publishing"` or `"subscribing"`.
        op: &'static str,
        /// This side's payload: type name, size, alignment.
        expected: String,
        /// The existing service's payload, or `"unknown"`.
        offered: String,
    },
    /// The service exists with settings this side cannot accept (overflow mode, depth, limits).
    #[error(
        "opening service '{service}' for {op}: the existing service has incompatible settings \
         ({detail}); both sides must use the same LinkOptions"
    )]
    IncompatibleSettings {
        /// The service name.
        service: String,
        /// The operation.
        op: &'static str,
        /// Which setting differs, and the existing service's settings.
        detail: String,
    },
    /// iceoryx2's files cannot be used: a root directory or a segment that is not this user's
    /// alone, or a damaged node counter segment (see [`IpcRoot`](crate::IpcRoot)).
    #[error(transparent)]
    Root(#[from] RootError),
    /// Any other failure to open or create a service.
    #[error("opening service '{service}' for {op}: {reason}")]
    Open {
        /// The service name.
        service: String,
        /// The operation.
        op: &'static str,
        /// The underlying failure.
        reason: String,
    },
    /// The service was opened but no port could be created on it (e.g. too many subscribers).
    #[error("creating a port on service '{service}' for {op}: {reason}")]
    Port {
        /// The service name.
        service: String,
        /// The operation.
        op: &'static str,
        /// The underlying failure.
        reason: String,
    },
    /// Sending failed.
    #[error("sending on service '{service}': {reason}")]
    Send {
        /// The service name.
        service: String,
        /// The underlying failure.
        reason: String,
    },
    /// [`Overflow::Block`](crate::Overflow::Block): a subscriber's buffer stayed full for longer
    /// than the block timeout (see [`Tx::set_block_timeout`](crate::Tx::set_block_timeout)). The
    /// sample was not delivered to that subscriber.
    #[error(
        "sending on service '{service}': a subscriber's buffer stayed full for {timeout:?} \
         (Overflow::Block); is the peer stuck or dead?"
    )]
    SendTimeout {
        /// The service name.
        service: String,
        /// The configured block timeout.
        timeout: Duration,
    },
    /// [`Overflow::Block`](crate::Overflow::Block): a send waiting for a full subscriber was given
    /// up because a stop was requested (see [`Tx::abort_on`](crate::Tx::abort_on)).
    #[error(
        "sending on service '{service}': given up waiting for a full subscriber: a stop was requested"
    )]
    Interrupted {
        /// The service name.
        service: String,
    },
    /// Receiving failed.
    #[error("receiving on service '{service}': {reason}")]
    Receive {
        /// The service name.
        service: String,
        /// The underlying failure.
        reason: String,
    },
    /// Notifying failed.
    #[error("notifying on service '{service}': {reason}")]
    Notify {
        /// The service name.
        service: String,
        /// The underlying failure.
        reason: String,
    },
    /// Waiting for a wake-up failed.
    #[error("waiting on service '{service}': {reason}")]
    Wait {
        /// The service name.
        service: String,
        /// The underlying failure.
        reason: String,
    },
    /// A run's prefix, or one of its services, is held by live processes of another run.
    #[error(
        "prefix '{prefix}' is in use by a live run: {holders}; choose another --prefix (or \
         none: every run gets a fresh one), or stop that run first"
    )]
    PrefixInUse {
        /// The prefix.
        prefix: String,
        /// The live processes that hold it, each with its pid and command line.
        holders: String,
    },
    /// The peers of a service could not be listed.
    #[error("checking the peers of service '{service}': {reason}")]
    Peers {
        /// The service name.
        service: String,
        /// The underlying failure.
        reason: String,
    },
}
