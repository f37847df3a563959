//! The zenoh side: a session in peer mode on one explicit endpoint ([`open`]), the keys of a
//! run's services ([`Keys`]), and the publishers' settings, each chosen once.
//!
//! No scouting: a rig box is reached at the endpoint given, and answers nobody else's
//! multicast. The link's lease ([`LEASE`]) is how long a silent peer is believed alive.

use crate::BadInput;
use anyhow::{Context, Result, anyhow};
use std::time::Duration;
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

/// How long a peer that sends nothing, not even its keep-alives (4 a lease), is believed alive:
/// the longest a lost network can go unnoticed by the bridge at either end.
///
/// zenoh's default is 10 s. 1 s is ten times the longest stall of a process seen on the
/// 2-vCPU VMs this runs on beside `stress-ng --cpu 2` (the plant woke 100 ms late,
/// BENCHMARKS.md, "The serial line"), so a busy host is not taken for a lost one, and a lost
/// monitor stops the rig box's run within a second. The rig's own safety never waits for it:
/// in split 1 the loop runs on the rig box, and a controller across the network is covered by
/// the plant's 100 ms command watchdog.
pub const LEASE: Duration = Duration::from_secs(1);

/// Which end of the network link this host takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Listens on the endpoint (the rig box).
    Listen,
    /// Connects to it (the workstation).
    Connect,
}

/// Opens a zenoh session in peer mode that listens on, or connects to, `endpoint` (zenoh's
/// locator syntax: `tcp/192.168.1.20:7447`, `tcp/[::1]:7447`, `unixsock-stream//run/hil.sock`).
pub fn open(role: Role, endpoint: &str) -> Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: &str| {
        c.insert_json5(key, value)
            .map_err(|e| anyhow!("zenoh setting {key} = {value}: {e}"))
    };
    let endpoints = serde_json::to_string(&[endpoint])?;
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    set(
        &mut c,
        "transport/link/tx/lease",
        &LEASE.as_millis().to_string(),
    )?;
    set(&mut c, "transport/link/tx/keep_alive", "4")?;
    match role {
        Role::Listen => {
            c.insert_json5("listen/endpoints", &endpoints)
                .map_err(|e| {
                    BadInput(format!("--listen {endpoint}: not a zenoh endpoint ({e})"))
                })?;
            // A port already taken is an error now, not a retry in the background.
            set(&mut c, "listen/exit_on_failure", "true")?;
        }
        Role::Connect => {
            set(&mut c, "listen/endpoints", "[]")?;
            c.insert_json5("connect/endpoints", &endpoints)
                .map_err(|e| {
                    BadInput(format!("--connect {endpoint}: not a zenoh endpoint ({e})"))
                })?;
        }
    }
    zenoh::open(c)
        .wait()
        .map_err(|e| anyhow!("opening a zenoh session on {endpoint}: {e}"))
}

/// What a publisher does when the network's queue is full: lockstep, and the events and the
/// parameter changes in either clock, wait (nothing may be lost); a real-time data link drops
/// the sample after zenoh's `wait_before_drop` (1 ms) instead, so the bridge keeps reading
/// its services, and the plant's own sends (its Stop, with a 1 s limit) never wait on a slow
/// network or a starved monitor. The receiving bridge counts the sequence numbers that did
/// not arrive (`lost` of its `from-network` routes), and the monitor counts them again as
/// gaps. Measured: a real-time run's plant beside `stress-ng --cpu 2` failed to publish its
/// Stop event (a full events subscriber for 1 s) while the rig box's bridge waited on a
/// blocked put.
pub fn congestion(clock: link::Clock, data: bool) -> CongestionControl {
    if data && clock == link::Clock::Realtime {
        CongestionControl::Drop
    } else {
        CongestionControl::Block
    }
}

/// The settings of the control messages (the events, the changes, the handed-back files).
pub const CONGESTION: CongestionControl = CongestionControl::Block;
/// See [`CONGESTION`].
pub const PRIORITY: Priority = Priority::RealTime;

/// The zenoh keys of one run: `hil/<prefix>/<service>` for each mirrored service, and the
/// run's control keys beside them.
#[derive(Debug, Clone)]
pub struct Keys {
    prefix: String,
}

/// The key on which a rig box takes run requests.
pub const SERVE_KEY: &str = "hil/serve/run";

impl Keys {
    /// The keys of the run of `prefix`; refused if it does not make a zenoh key (an empty
    /// part: `a//b`, a trailing `/`).
    pub fn new(prefix: &str) -> Result<Self> {
        let k = Self {
            prefix: prefix.to_owned(),
        };
        zenoh::key_expr::KeyExpr::try_from(k.service("x"))
            .map_err(|e| anyhow!("--prefix {prefix}: not usable as a zenoh key ({e})"))?;
        Ok(k)
    }

    /// The key of the service named `service` (`P/measurement`, or just its last part).
    pub fn service(&self, service: &str) -> String {
        let last = service
            .strip_prefix(&self.prefix)
            .map_or(service, |s| s.trim_start_matches('/'));
        format!("hil/{}/{last}", self.prefix)
    }

    /// The key of the events that come from `end` (`rig`, `monitor`): the events service is
    /// mirrored both ways, so each way has its own key.
    pub fn events_from(&self, end: &str) -> String {
        format!("hil/{}/events/from-{end}", self.prefix)
    }

    /// The liveliness token of one end (`rig`, `monitor`).
    pub fn alive(&self, end: &str) -> String {
        format!("hil/{}/@alive/{end}", self.prefix)
    }

    /// Where the monitor's end times the network's round trip (the rig box answers at once).
    pub fn ping(&self) -> String {
        format!("hil/{}/@ping", self.prefix)
    }

    /// Where the monitor's end asks the rig box to stop the run.
    pub fn stop(&self) -> String {
        format!("hil/{}/@stop", self.prefix)
    }

    /// Where the rig box hands back its children's files ([`link::protocol::remote::Finished`]).
    pub fn finished(&self) -> String {
        format!("hil/{}/@finished", self.prefix)
    }
}

/// A subscriber of the liveliness token of `end` (`rig`, `monitor`) of the run of `keys`, with
/// the token's history: a `Put` once the far end is there (also if it was before), a `Delete`
/// when it is gone (its session closed, or its lease ran out).
pub fn watch_alive(
    session: &zenoh::Session,
    keys: &Keys,
    end: &str,
) -> Result<zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>> {
    session
        .liveliness()
        .declare_subscriber(keys.alive(end))
        .history(true)
        .wait()
        .map_err(|e| anyhow!("watching the liveliness of the {end}'s end: {e}"))
}

/// Waits up to `timeout` for the reply to a query of `key` with `payload`: its bytes.
pub fn ask(
    session: &zenoh::Session,
    key: &str,
    payload: Vec<u8>,
    timeout: Duration,
) -> Result<Vec<u8>> {
    let replies = session
        .get(key)
        .payload(payload)
        // The first answer as it comes, not held for the query's end.
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(timeout)
        .wait()
        .map_err(|e| anyhow!("asking {key}: {e}"))?;
    let reply = replies
        .recv_timeout(timeout + Duration::from_millis(100))
        .map_err(|e| anyhow!("asking {key}: {e}"))?
        .with_context(|| format!("nobody answered on {key} within {timeout:?}"))?;
    match reply.result() {
        Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
        Err(e) => Err(anyhow!(
            "{key} answered with an error: {}",
            String::from_utf8_lossy(&e.payload().to_bytes())
        )),
    }
}
