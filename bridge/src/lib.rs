//! `pendulum-bridge` (lib name `bridge`): a run's links across two hosts over zenoh
//! (`docs/multi-host.md`).
//!
//! | module | what |
//! |---|---|
//! | [`net`] | the zenoh session (peer mode, one endpoint, no scouting, the lease), the keys, a query |
//! | [`codec`] | what crosses for each service: `run.mcap`'s CDR, a tap's batch |
//! | [`mirror`] | a route (an iceoryx2 service <-> a zenoh key) and the pass over them all |
//! | [`routes`] | which services cross which way, for both ends, once |
//! | [`serve`] | `bridge serve`: the rig box |
//! | [`attach`] | `bridge attach`: the monitor's host, `monitor run --remote`'s only child |
//! | [`ping`] | the network's round trip, timed by the monitor's end |
//!
//! zenoh is named here and nowhere else in the workspace (layering rule
//! `zenoh-in-bridge-only`).

pub mod attach;
pub mod codec;
pub mod mirror;
pub mod net;
pub mod ping;
pub mod routes;
pub mod serve;

/// Bad input to a bridge (an option, a request file, a refused run): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);
