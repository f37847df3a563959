//! The far side of the wire: the simulated cart-pole behind a UDP socket, as a rig's
//! microcontroller would run it.
//!
//! It answers the protocol of [`crate::wire`] for one PC at a time. A `Hello` opens a session
//! (the model is reset to the scenario's initial state and the safe state cleared) and binds it
//! to the sender's address: packets from any other address are refused (`unexpected`) until
//! the next `Hello`. Within a session, `Sample` is answered with a `Reading` of the requested
//! tick (the model first integrates up to it, holding the force, exactly as
//! `common::rig::SimRig` does in process: model time is the tick number, so the emulator
//! neither drifts nor depends on the wire's timing), `Force` sets the force from its tick on,
//! `SafeStop` zeroes it and latches the safe state (reported in every later `Reading` as
//! `RigFaults::SAFE_STATE`). A PC packet whose `seq` is not newer than the last accepted one is
//! a duplicate or out of order: counted, never applied.
//!
//! A real-time session with no packet for `idle_timeout` ends with the safe state, as a
//! microcontroller's own watchdog would stop the motor when its PC goes silent. A lockstep
//! session (`Hello` with `wire::LOCKSTEP`) has no such watchdog: there the PC drives the model
//! time, and a plant held up by a slow recorder is silent without being gone.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use common::rig::{Rejected, Rig, RigFaults, SimRig};
use common::scenario::Scenario;
use serde::Serialize;

use crate::wire::{Body, LOCKSTEP, MAX_LEN, Packet, ReadingBody, SeqCheck, TRUTH};

/// How long a blocking receive waits before the serve loop re-checks its stop flag.
const RECV_TIMEOUT: Duration = Duration::from_millis(50);

/// What the emulator counted: counts, never times.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct EmulatorStats {
    /// Sessions opened (`Hello`s accepted).
    pub sessions: u64,
    /// `Sample`s answered.
    pub samples: u64,
    /// `Force`s applied (or ignored in the safe state).
    pub forces: u64,
    /// `SafeStop`s accepted.
    pub safe_stops: u64,
    /// Sessions ended by silence.
    pub idle_stops: u64,
    /// Packets refused, by reason.
    pub rejected: Rejected,
}

struct Session {
    peer: SocketAddr,
    rig: SimRig,
    check: SeqCheck,
    seq: u32,
    last_packet: Instant,
    lockstep: bool,
}

/// The rig emulator.
pub struct Emulator {
    socket: UdpSocket,
    scenario: Scenario,
    idle_timeout: Duration,
    session: Option<Session>,
    stats: EmulatorStats,
    out: Vec<u8>,
}

impl std::fmt::Debug for Emulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Emulator")
            .field("addr", &self.socket.local_addr().ok())
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl Emulator {
    /// Binds to `listen` (port 0 picks a free one) with the model of a validated scenario.
    pub fn bind(
        listen: SocketAddr,
        scenario: &Scenario,
        idle_timeout: Duration,
    ) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(listen)?;
        socket.set_read_timeout(Some(RECV_TIMEOUT))?;
        Ok(Self {
            socket,
            scenario: scenario.clone(),
            idle_timeout,
            session: None,
            stats: EmulatorStats::default(),
            out: Vec::with_capacity(MAX_LEN),
        })
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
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
    /// is in the safe state, waiting for the PC's `SafeStop` at most `idle_timeout`, then
    /// enters the safe state by itself (counted in `idle_stops`). A plant stopped together with
    /// its emulator (their monitor died) thus still lands its `SafeStop`.
    pub fn shut_down(&mut self) -> std::io::Result<()> {
        let mut buf = [0u8; 512];
        let since = Instant::now();
        while self.session.as_ref().is_some_and(|s| !s.rig.stopped()) {
            if since.elapsed() > self.idle_timeout {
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

    /// Receives and answers one datagram (or times out after 50 ms), then checks for idleness.
    fn serve_one(&mut self, buf: &mut [u8]) -> std::io::Result<()> {
        match self.socket.recv_from(buf) {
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
        self.check_idle();
        Ok(())
    }

    /// Ends a real-time session that has been silent for longer than `idle_timeout` with the
    /// safe state (the serve loop calls it after every packet and every 50 ms).
    pub fn check_idle(&mut self) {
        if let Some(s) = &mut self.session
            && !s.lockstep
            && s.last_packet.elapsed() > self.idle_timeout
            && !s.rig.stopped()
        {
            s.rig.safe_stop();
            self.stats.idle_stops += 1;
        }
    }

    /// Handles one datagram from `from`; the answer to send back, if any.
    pub fn handle(&mut self, bytes: &[u8], from: SocketAddr) -> Option<&[u8]> {
        let rejected = &mut self.stats.rejected;
        let p = match Packet::decode(bytes) {
            Ok(p) => p,
            Err(e) => {
                e.count(rejected);
                return None;
            }
        };
        if let Body::Hello(flags) = p.body {
            self.stats.sessions += 1;
            let mut check = SeqCheck::default();
            check.restart(p.seq);
            self.session = Some(Session {
                peer: from,
                rig: SimRig::new(&self.scenario),
                check,
                seq: 0,
                last_packet: Instant::now(),
                lockstep: flags & LOCKSTEP != 0,
            });
            return self.answer(p.seq, p.tick);
        }
        let Some(s) = self.session.as_mut().filter(|s| s.peer == from) else {
            rejected.unexpected += 1;
            return None;
        };
        if !s.check.accept(p.seq, rejected) {
            return None;
        }
        s.last_packet = Instant::now();
        match p.body {
            Body::Sample => {
                self.stats.samples += 1;
                self.answer(p.seq, p.tick)
            }
            Body::Force(u) => {
                self.stats.forces += 1;
                s.rig.write(p.tick, u);
                None
            }
            Body::SafeStop => {
                self.stats.safe_stops += 1;
                s.rig.safe_stop();
                None
            }
            Body::Hello(_) | Body::Reading(_) => {
                rejected.unexpected += 1;
                None
            }
        }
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
