//! The protocol of a run: everything `plant-proc`, `controller-proc` and `monitor` must agree
//! on, defined once.
//!
//! | what | type | on the command line |
//! | --- | --- | --- |
//! | who drives the time | [`Clock`] | `--clock realtime\|lockstep` |
//! | how a loop waits for its peer | [`Wait`] | `--wait spin\|event\|hybrid` |
//! | the data links' buffering and overflow rule, per clock | [`Clock::peer_options`], [`Clock::monitor_options`] | (follows `--clock`) |
//! | who sent a [`RunEvent`] | [`Sender`] (in [`RunEvent::code`]) | |
//! | the ports of each process | [`PlantPorts`], [`ControllerPorts`], [`MonitorPorts`] | `--prefix` |
//! | what each process counts and leaves behind | [`PlantStats`], [`ControllerStats`] | `--stats-out FILE` |
//! | a safety trip | [`trip_event`] / [`trip_of`] | |
//! | a live parameter change | [`ParamSender`], [`drain_params`] / [`param_event`], [`param_of`] | `monitor run --set` |
//!
//! The overflow rule: in lockstep every data link is [`Overflow::Block`], so nothing is ever
//! lost and a slow reader slows the run down; in real time it is [`Overflow::Overwrite`], so the
//! plant (the master clock) never waits, and an overwritten sample shows up as a sequence gap
//! ([`Rx::lost`]). The events service is `Block` for both clocks ([`EVENT_OPTIONS`]), but the
//! real-time plant's loop sends on it without waiting ([`Events::never_wait`]).
//!
//! The stats files are written by the children with serde and read back by the monitor into
//! the same types, so no field is looked up by a string key.
//!
//! [`Overflow::Block`]: crate::Overflow::Block
//! [`Overflow::Overwrite`]: crate::Overflow::Overwrite
//! [`RunEvent`]: crate::RunEvent
//! [`RunEvent::code`]: crate::RunEvent::code
//! [`EVENT_OPTIONS`]: crate::EVENT_OPTIONS
//! [`Rx::lost`]: crate::Rx::lost

mod counters;
mod endpoint;
mod event;
mod mode;
mod param;
mod ports;
pub mod remote;
mod stats;
mod tap;
mod trip;
mod wait;

pub use counters::{ControllerLinks, MonitorLinks, PlantLinks, RxCounters, TxCounters};
pub use endpoint::{Inbox, Out, Peer, Taken};
pub use event::{EVENT_SEND_TIMEOUT, Events, PeerNews, Sender, sender_of};
pub use mode::{Clock, Wait};
pub use param::{
    PARAM_DEPTH, PARAM_OPTIONS, PARAM_SEND_TIMEOUT, PARAM_SUBSCRIBERS, ParamSender, drain_params,
    param_event, param_of, param_subscriber,
};
pub use ports::{ControllerPorts, MonitorPorts, PlantPorts};
pub use stats::{ControllerStats, EndKind, PlantStats, StopReason, interrupted, read_stats};
pub use tap::{TAP_DEPTH, TAP_OPTIONS, Tap};
pub use trip::{stall_event, trip_detail, trip_event, trip_of};
pub use wait::{EVENT_BLOCK, HYBRID_BLOCK, HYBRID_SPIN_NS, YIELD_AFTER_NS, pause};
