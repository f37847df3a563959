//! `pendulum-bridge` (lib name `bridge`): the loop's links across two hosts.
pub mod attach;
pub mod codec;
pub mod mirror;
pub mod net;
pub mod ping;
pub mod routes;
pub mod serve;
