//! The live view of a run: a Foxglove WebSocket server (protocol v1) that a control engineer
//! opens in Foxglove while the loop runs.
//!
//! It owns the server ([`server`]: the socket, the viewers, their queues and what each missed)
//! and the channel table ([`channels`]: the five links with the schemas and the CDR bytes of
//! `run.mcap`, the events as `foxglove.Log`, the timing and the status as JSON). It knows
//! nothing of processes, links or the fold: `supervise` feeds it from the live loop and
//! `observe`'s replay from a file, and both answer its parameter requests. It may use `record`
//! (the topics and their encoding), the `foxglove` crate's protocol types and tokio; it never
//! blocks its caller in real time.

pub mod channels;
pub mod server;

pub use channels::{ChannelId, Level};
pub use foxglove::ws_protocol::parameter::Parameter;
pub use server::{
    ClientId, ClientStats, DEFAULT_ADDR, LiveStats, Options, Server, SetRequest, new_token,
};
