//! The middleware under the links, as every file of the transport names it: iceoryx2's `ipc`
//! service flavour, its version, the limits every service is created with, and what may travel
//! over a link ([`Payload`]).

use core::fmt;

use iceoryx2::prelude::{ZeroCopySend, ipc};

/// The iceoryx2 service flavour of every port: inter-process, single-threaded.
pub(super) type Svc = ipc::Service;

/// The middleware under the links, recorded in each run's provenance.
pub const TRANSPORT_VERSION: &str = "iceoryx2 0.10";

/// Most publishers one publish/subscribe service accepts: the events service has three
/// (plant, controller, monitor), plus one spare so a restarted peer can attach before the
/// dead one is cleaned up.
pub const MAX_PUBLISHERS: usize = 4;
/// Most subscribers one publish/subscribe service accepts (the consumer, the monitor, a tap
/// such as a recorder, and a spare).
pub const MAX_SUBSCRIBERS: usize = 4;
/// Most notifiers one event service accepts.
pub const MAX_NOTIFIERS: usize = 2;
/// Most listeners one event service accepts.
pub const MAX_LISTENERS: usize = 4;
/// Most nodes (processes, roughly) that may have one service open at once.
pub const MAX_NODES: usize = 8;
/// Largest accepted [`LinkOptions::depth`](crate::LinkOptions::depth).
pub const MAX_DEPTH: usize = 4096;
/// Longest accepted service prefix (iceoryx2 service names are limited to 255 bytes).
pub const MAX_PREFIX_LEN: usize = 200;

/// Everything that can travel over a link: a `#[repr(C)]` `Copy` type deriving iceoryx2's
/// `ZeroCopySend`. Implemented automatically; the payloads in [`msg`](crate::msg) all qualify.
pub trait Payload: ZeroCopySend + Copy + fmt::Debug + Send + 'static {}

impl<T: ZeroCopySend + Copy + fmt::Debug + Send + 'static> Payload for T {}
