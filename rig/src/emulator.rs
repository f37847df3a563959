//! The far side of the wire: the simulated cart-pole behind a UDP socket, as a rig's
//! microcontroller would run it.
//!
//! It answers the protocol of [`crate::wire`] for one PC at a time, and enforces the rig's own
//! rules ([`Rules`]) whatever the PC sends:
//!
//! * **A session belongs to the PC that opened it.** A `Hello` opens a session (the model is
//!   reset to the scenario's initial state, the safe state cleared) bound to the sender's
//!   address and to a token the emulator draws for it, which the PC puts in every later packet.
//!   A packet from another address or without the token is `foreign`: counted, never applied,
//!   never answered. A `Hello` from another address while the session is live is refused
//!   (`Ack` [`Verdict::Busy`], counted in [`Refused::busy`]): the session and its latched
//!   safe state go on untouched. The session ends with its PC's `Bye`, or (in real time) once
//!   it has been silent for [`Rules::idle_timeout`]; only then does a `Hello` from another PC
//!   open a new one.
//!   A `Hello` again from the session's own address (its PC re-sending a `Hello` whose answer
//!   was lost) is answered within the same session, resetting nothing.
//! * **Commands are checked here, not trusted.** A `Force` of no finite value is refused (the
//!   force in effect held); one beyond [`Rules::force_limit_n`] is applied clamped to it; a
//!   `Sample` or `Force` for a tick behind the model's, or more than [`Rules::max_ahead`] ahead
//!   of it, is refused. Each is answered with an `Ack` naming the verdict and counted.
//! * **No packet makes the emulator do unbounded work.** The window bounds the ticks one packet
//!   can make the model integrate ([`Rules::max_ahead`] of them, 1000 RK4 steps by default), so
//!   the serve loop gets back to its silence watchdog after every packet.
//!
//! Within a session, `Sample` is answered with a `Reading` of the requested tick (the model
//! first integrates up to it, holding the force, exactly as `common::rig::SimRig` does in
//! process: model time is the tick number, so the emulator neither drifts nor depends on the
//! wire's timing), `Force` sets the force from its tick on and is answered with the force
//! applied, `SafeStop` zeroes it and latches the safe state for the rest of the session
//! (reported in every later `Reading` as `RigFaults::SAFE_STATE`). A PC packet whose `seq` is
//! not newer than the last accepted one is a duplicate or out of order: counted, never applied.
//!
//! A real-time session with no packet for `idle_timeout` ends with the safe state, as a
//! microcontroller's own watchdog would stop the motor when its PC goes silent. A lockstep
//! session (`Hello` with `wire::LOCKSTEP`) has no such watchdog: there the PC drives the model
//! time, and a plant held up by a slow recorder is silent without being gone; it ends with its
//! PC's `Bye` only (a lockstep PC killed outright leaves the emulator to be restarted).

use std::hash::{BuildHasher, Hasher};
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use common::rig::{Refused, Rejected, Rig, RigFaults, SimRig};
use common::scenario::Scenario;
use serde::{Deserialize, Serialize};

use crate::wire::{
    AckBody, Body, LOCKSTEP, MAX_LEN, Packet, ReadingBody, SeqCheck, TRUTH, Verdict,
};

/// How long a blocking receive waits before the serve loop re-checks its stop flag.
const RECV_TIMEOUT: Duration = Duration::from_millis(50);

/// The rig's own rules, which no PC can override.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rules {
    /// A real-time session with no packet for this long ends in the safe state (the rig's
    /// silence watchdog), and may then be replaced by another PC's `Hello`. Default 1 s.
    pub idle_timeout: Duration,
    /// The largest |u| the rig applies [N]: a force beyond it is applied clamped to it.
    /// Default 30 N, the paper's actuator saturation (`u_max` of every controller, and the
    /// supervisor's default `force_limit_n`), so that no command of a paper scenario is ever
    /// clamped; a bench rig sets its motor's rating.
    pub force_limit_n: f64,
    /// How far ahead of the model's tick a request may be (at the scenario's rate). Default 1 s:
    /// a real-time PC sends a request every tick, so one that jumps further ahead was silent for
    /// longer than the silence watchdog allows and its session is already in the safe state; a
    /// lockstep PC never skips a tick. It bounds one packet's work to that many RK4 steps.
    pub max_ahead: Duration,
}

impl Default for Rules {
    fn default() -> Self {
        Self {
            idle_timeout: Duration::from_secs(1),
            force_limit_n: 30.0,
            max_ahead: Duration::from_secs(1),
        }
    }
}

/// A rule that makes no sense, named by its `rig-emulator` option.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{option} = {value}: {rule}")]
pub struct RulesError {
    /// The option, as spelled on the command line.
    pub option: &'static str,
    /// The value given.
    pub value: String,
    /// What it must be.
    pub rule: &'static str,
}

impl Rules {
    /// Checks the rules for a scenario ticking every `tick_ns`.
    ///
    /// # Errors
    /// The first rule that makes no sense, by its option.
    pub fn check(&self, tick_ns: u64) -> Result<(), RulesError> {
        if !(self.force_limit_n.is_finite() && self.force_limit_n > 0.0) {
            return Err(RulesError {
                option: "--force-limit-n",
                value: self.force_limit_n.to_string(),
                rule: "must be a finite force above 0 N",
            });
        }
        if self.idle_timeout.is_zero() {
            return Err(RulesError {
                option: "--idle-timeout",
                value: "0s".to_owned(),
                rule: "must be longer than 0",
            });
        }
        if self.max_ahead.as_nanos() < u128::from(tick_ns) {
            return Err(RulesError {
                option: "--max-ahead",
                value: humantime::format_duration(self.max_ahead).to_string(),
                rule: "must be at least one tick of the scenario",
            });
        }
        Ok(())
    }

    /// [`max_ahead`](Self::max_ahead) in ticks of `tick_ns`.
    fn max_ahead_ticks(&self, tick_ns: u64) -> u64 {
        u64::try_from(self.max_ahead.as_nanos() / u128::from(tick_ns.max(1))).unwrap_or(u64::MAX)
    }
}

/// Why an emulator could not start.
#[derive(Debug, thiserror::Error)]
pub enum BindError {
    /// A rule makes no sense (bad input).
    #[error(transparent)]
    Rules(#[from] RulesError),
    /// The socket could not be bound.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// What the emulator counted: counts, never times (its `--stats-out` file, `rig.json`, which
/// `monitor run --rig emulator` keeps in the run's provenance).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct EmulatorStats {
    /// Sessions opened (`Hello`s accepted).
    pub sessions: u64,
    /// `Sample`s answered.
    pub samples: u64,
    /// `Force`s applied (clamped or not; ignored in the safe state).
    pub forces: u64,
    /// `SafeStop`s accepted.
    pub safe_stops: u64,
    /// Sessions ended by their PC's `Bye`.
    pub byes: u64,
    /// Sessions ended by silence.
    pub idle_stops: u64,
    /// Packets refused before their meaning was looked at, by reason.
    pub rejected: Rejected,
    /// Requests refused (or clamped) by the rig's own rules, by reason.
    pub refused: Refused,
}

struct Session {
    peer: SocketAddr,
    token: u32,
    rig: SimRig,
    check: SeqCheck,
    seq: u32,
    last_packet: Instant,
    lockstep: bool,
}

impl Session {
    /// Whether the session is still its PC's: a lockstep one until its `Bye`, a real-time one
    /// while its PC is heard from within `idle`.
    fn live(&self, now: Instant, idle: Duration) -> bool {
        self.lockstep || now.saturating_duration_since(self.last_packet) <= idle
    }
}

/// The rig emulator.
pub struct Emulator {
    socket: UdpSocket,
    scenario: Scenario,
    rules: Rules,
    max_ahead_ticks: u64,
    session: Option<Session>,
    last_token: u32,
    stats: EmulatorStats,
    out: Vec<u8>,
}

impl std::fmt::Debug for Emulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Emulator")
            .field("addr", &self.socket.local_addr().ok())
            .field("rules", &self.rules)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl Emulator {
    /// Binds to `listen` (port 0 picks a free one) with the model of a validated scenario and
    /// the rig's own `rules`.
    ///
    /// # Errors
    /// A rule that makes no sense ([`Rules::check`]), or the socket's error.
    pub fn bind(listen: SocketAddr, scenario: &Scenario, rules: Rules) -> Result<Self, BindError> {
        rules.check(scenario.tick_ns())?;
        let socket = UdpSocket::bind(listen)?;
        socket.set_read_timeout(Some(RECV_TIMEOUT))?;
        Ok(Self {
            socket,
            scenario: scenario.clone(),
            rules,
            max_ahead_ticks: rules.max_ahead_ticks(scenario.tick_ns()),
            session: None,
            last_token: 0,
            stats: EmulatorStats::default(),
            out: Vec::with_capacity(MAX_LEN),
        })
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Its rules.
    pub fn rules(&self) -> Rules {
        self.rules
    }

    /// What it counted so far.
    pub fn stats(&self) -> EmulatorStats {
        self.stats
    }

    /// Serves until `stop()` says so (checked at least every 50 ms).
    pub fn serve(&mut self, stop: impl Fn() -> bool) -> std::io::Result<()> {
        let mut buf = [0u8; 512];
        while !stop() {
            self.serve_one(&mut buf)?;
        }
        Ok(())
    }

    /// Shuts down as a microcontroller asked to stop would: keeps serving until its session
    /// is in the safe state (or ended), waiting for the PC's `SafeStop` at most `idle_timeout`,
    /// then enters the safe state by itself (counted in `idle_stops`). A plant stopped together
    /// with its emulator (their monitor died) thus still lands its `SafeStop`.
    pub fn shut_down(&mut self) -> std::io::Result<()> {
        let mut buf = [0u8; 512];
        let since = Instant::now();
        while self.session.as_ref().is_some_and(|s| !s.rig.stopped()) {
            if since.elapsed() > self.rules.idle_timeout {
                if let Some(s) = &mut self.session {
                    s.rig.safe_stop();
                    self.stats.idle_stops += 1;
                }
                break;
            }
            self.serve_one(&mut buf)?;
        }
        Ok(())
    }

    /// Receives one datagram (or times out after 50 ms), checks for idleness, then answers it:
    /// a packet that comes after the session went silent for too long does not revive it.
    fn serve_one(&mut self, buf: &mut [u8]) -> std::io::Result<()> {
        let received = self.socket.recv_from(buf);
        self.check_idle();
        match received {
            Ok((n, from)) => {
                if self.handle(&buf[..n], from).is_some() {
                    // A lost answer is the PC's to count; nothing to do here.
                    let _ = self.socket.send_to(&self.out, from);
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            // The ICMP "port unreachable" of a PC that went away: keep serving.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => {}
            Err(e) => return Err(e),
        }
        Ok(())
    }

    /// Ends a real-time session that has been silent for longer than `idle_timeout` with the
    /// safe state (the serve loop calls it before every packet it handles, and every 50 ms).
    pub fn check_idle(&mut self) {
        if let Some(s) = &mut self.session
            && !s.lockstep
            && !s.live(Instant::now(), self.rules.idle_timeout)
            && !s.rig.stopped()
        {
            s.rig.safe_stop();
            self.stats.idle_stops += 1;
        }
    }

    /// Handles one datagram from `from`; the answer to send back, if any. Its work is bounded
    /// whatever the datagram says (see the module docs).
    pub fn handle(&mut self, bytes: &[u8], from: SocketAddr) -> Option<&[u8]> {
        let p = match Packet::decode(bytes) {
            Ok(p) => p,
            Err(e) => {
                e.count(&mut self.stats.rejected);
                return None;
            }
        };
        let now = Instant::now();
        if let Body::Hello(flags) = p.body {
            return self.hello(&p, flags, from, now);
        }
        let rejected = &mut self.stats.rejected;
        let Some(s) = self
            .session
            .as_mut()
            .filter(|s| s.peer == from && s.token == p.session)
        else {
            rejected.foreign += 1;
            return None;
        };
        if !s.check.accept(p.seq, rejected) {
            return None;
        }
        s.last_packet = now;
        let in_window = p.tick >= s.rig.tick() && p.tick - s.rig.tick() <= self.max_ahead_ticks;
        match p.body {
            Body::Sample | Body::Force(_) if !in_window => {
                self.refuse(p.seq, p.tick, Verdict::OutOfWindow)
            }
            Body::Sample => {
                self.stats.samples += 1;
                self.answer(p.seq, p.tick)
            }
            Body::Force(u) if !u.is_finite() => self.refuse(p.seq, p.tick, Verdict::NonFinite),
            Body::Force(u) => {
                self.stats.forces += 1;
                let limit = self.rules.force_limit_n;
                let within = u.abs() <= limit;
                s.rig.write(p.tick, u.clamp(-limit, limit));
                let verdict = if s.rig.stopped() {
                    Verdict::SafeState
                } else if within {
                    Verdict::Applied
                } else {
                    Verdict::Clamped
                };
                self.refuse(p.seq, p.tick, verdict)
            }
            Body::SafeStop => {
                self.stats.safe_stops += 1;
                s.rig.safe_stop();
                None
            }
            Body::Bye => {
                self.stats.byes += 1;
                s.rig.safe_stop();
                self.session = None;
                None
            }
            Body::Hello(_) | Body::Reading(_) | Body::Ack(_) => {
                rejected.unexpected += 1;
                None
            }
        }
    }

    /// A `Hello` from `from`: opens a session, is answered within the live one of the same
    /// address, or is refused.
    fn hello(&mut self, p: &Packet, flags: u32, from: SocketAddr, now: Instant) -> Option<&[u8]> {
        let idle = self.rules.idle_timeout;
        if let Some(s) = &mut self.session {
            let live = s.live(now, idle);
            if s.peer == from && (live || s.check.newer(p.seq)) {
                // Its own PC again (its answer was lost): the same session, nothing reset, the
                // safe state kept. (A stale `seq` once the session went silent is a new PC on
                // the same port, the old one killed: it gets a new session, below.)
                if !s.check.accept(p.seq, &mut self.stats.rejected) {
                    return None;
                }
                s.last_packet = now;
                let tick = s.rig.tick();
                return if p.tick >= tick && p.tick - tick <= self.max_ahead_ticks {
                    self.answer(p.seq, p.tick)
                } else {
                    self.refuse(p.seq, p.tick, Verdict::OutOfWindow)
                };
            }
            if s.peer != from && live {
                // Another PC while this one's session is live: refused, to it alone.
                Verdict::Busy.count(&mut self.stats.refused);
                return self.outside(p, Verdict::Busy);
            }
        }
        if p.tick > self.max_ahead_ticks {
            Verdict::OutOfWindow.count(&mut self.stats.refused);
            return self.outside(p, Verdict::OutOfWindow);
        }
        self.stats.sessions += 1;
        let token = self.next_token();
        let mut check = SeqCheck::default();
        check.restart(p.seq);
        self.session = Some(Session {
            peer: from,
            token,
            rig: SimRig::new(&self.scenario),
            check,
            seq: 0,
            last_packet: now,
            lockstep: flags & LOCKSTEP != 0,
        });
        self.answer(p.seq, p.tick)
    }

    /// A token for a new session: unpredictable to another local process (the standard
    /// library's randomly keyed hasher), never 0, never the last session's.
    fn next_token(&mut self) -> u32 {
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let mut n = 0u64;
        loop {
            let mut h = std::collections::hash_map::RandomState::new().build_hasher();
            h.write_u64(self.stats.sessions);
            h.write_u64(n);
            h.write_u128(wall);
            let bits = h.finish();
            let t = (bits as u32) ^ ((bits >> 32) as u32);
            if t != 0 && t != self.last_token {
                self.last_token = t;
                return t;
            }
            n += 1;
        }
    }

    /// The session's `Ack` of request `ack` at `tick` with `verdict` (counted if a refusal),
    /// carrying the force in effect.
    fn refuse(&mut self, ack: u32, tick: u64, verdict: Verdict) -> Option<&[u8]> {
        verdict.count(&mut self.stats.refused);
        let s = self.session.as_mut()?;
        let p = Packet {
            seq: s.seq,
            tick,
            session: s.token,
            body: Body::Ack(AckBody {
                ack,
                verdict,
                force: s.rig.applied().unwrap_or(f64::NAN),
            }),
        };
        s.seq = s.seq.wrapping_add(1);
        p.encode(&mut self.out);
        Some(&self.out)
    }

    /// The refusal of `p` to a PC outside the session: no token, no force, no sequence of its
    /// own (it is in no session).
    // `Option` like every answer `handle` passes on.
    #[allow(clippy::unnecessary_wraps)]
    fn outside(&mut self, p: &Packet, verdict: Verdict) -> Option<&[u8]> {
        Packet {
            seq: 0,
            tick: p.tick,
            session: 0,
            body: Body::Ack(AckBody {
                ack: p.seq,
                verdict,
                force: f64::NAN,
            }),
        }
        .encode(&mut self.out);
        Some(&self.out)
    }

    /// The `Reading` of `tick`, answering request `ack`.
    fn answer(&mut self, ack: u32, tick: u64) -> Option<&[u8]> {
        let s = self.session.as_mut()?;
        let reading = s.rig.read(tick);
        let truth = s.rig.truth()?;
        let faults = if s.rig.stopped() {
            RigFaults::SAFE_STATE
        } else {
            RigFaults::NONE
        };
        let p = Packet {
            seq: s.seq,
            tick: s.rig.tick(),
            session: s.token,
            body: Body::Reading(ReadingBody {
                ack,
                reading,
                faults,
                flags: TRUTH,
                n1: truth.n1,
                n2: truth.n2,
            }),
        };
        s.seq = s.seq.wrapping_add(1);
        p.encode(&mut self.out);
        Some(&self.out)
    }
}
