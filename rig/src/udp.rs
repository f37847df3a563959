//! [`UdpRig`]: a [`Rig`] driver that talks to a rig's microcontroller (or to `rig-emulator`)
//! over UDP, with the protocol of [`crate::wire`].
//!
//! [`connect`](UdpRig::connect) opens a session with `Hello` and keeps the token the rig answers
//! with, which goes into every later packet; a rig busy with another PC's session refuses it
//! ([`ConnectError::Busy`]). Per tick: [`read`](Rig::read) sends a `Sample` and waits for the
//! `Reading` that answers it (in lockstep as long as it takes, re-sending the request now and
//! then; in real time at most [`UdpConfig::reply_timeout`]); [`write`](Rig::write) sends a
//! `Force` and waits for the rig's `Ack`, whose force is what [`applied`](Rig::applied) reports
//! (the rig clamps a force beyond its own limit and refuses one of no finite value; in real time
//! the read and the write of a tick share one `reply_timeout`, and a write whose answer did not
//! come in it is [`RigStats::unconfirmed`]); a [`safe_stop`](Rig::safe_stop) sends a `SafeStop`;
//! dropping the driver ends the session with `Bye`. Every datagram that is not the awaited
//! answer is counted in [`RigStats::rejected`] and dropped; every refusal the rig answers is
//! counted in [`RigStats::refused`]. A read that gets no answer in time is
//! [`RigStats::missing`]: it repeats the last values with every channel invalid. After
//! [`UdpConfig::lost_after`] missing readings in a row the driver reports
//! [`RigFaults::LINK_LOST`] for the rest of the session, which trips the supervisor; it goes on
//! reading (the record then shows what the rig says if it comes back), waiting at most
//! [`UdpConfig::reply_timeout`] in either pacing.

use std::io::ErrorKind;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::Duration;

use common::rig::{ModelTruth, Reading, Rig, RigFaults, RigStats, RoundTrip};
use runtime::{duration_ns, now_ns};

use crate::driver::{Pacing, Patience, RETRANSMIT_NS, RoundTrips, pause, query_options};

use crate::wire::{
    AckBody, Body, LOCKSTEP, MAX_LEN, Packet, ReadingBody, SeqCheck, TRUTH, Verdict,
};

/// Where a rig is and how patient its driver is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpConfig {
    /// The rig's address.
    pub addr: SocketAddr,
    /// Real time: the longest wait for a reading within a tick (default 500 us).
    pub reply_timeout: Duration,
    /// Missing readings in a row that mean the link is lost (`driver::DEFAULT_LOST_AFTER`, 50).
    pub lost_after: u32,
    /// Lockstep: the longest wait for one reading before it counts as missing (default 2 s).
    pub patience: Duration,
    /// The longest wait for the answer to the `Hello` that opens a session (default 2 s).
    pub connect_timeout: Duration,
}

impl UdpConfig {
    /// The defaults for a rig at `addr`.
    pub fn new(addr: SocketAddr) -> Self {
        Self {
            addr,
            reply_timeout: Duration::from_micros(500),
            lost_after: crate::driver::DEFAULT_LOST_AFTER,
            patience: Duration::from_secs(2),
            connect_timeout: Duration::from_secs(2),
        }
    }

    /// Parses `HOST:PORT[?reply_us=N&lost_after=N&patience_ms=N]` (the part after `udp://`).
    pub fn parse(s: &str) -> Result<Self, String> {
        let (host, query) = s.split_once('?').unwrap_or((s, ""));
        let addr = host
            .to_socket_addrs()
            .map_err(|e| format!("'{host}' is not a HOST:PORT address: {e}"))?
            .next()
            .ok_or_else(|| format!("'{host}' resolves to no address"))?;
        let mut c = Self::new(addr);
        let mut p = c.patience();
        for (k, n) in query_options(query)? {
            if !p.option(k, n)? {
                return Err(format!(
                    "unknown option '{k}' (known: reply_us, lost_after, patience_ms)"
                ));
            }
        }
        (c.reply_timeout, c.lost_after, c.patience) = (p.reply_timeout, p.lost_after, p.patience);
        Ok(c)
    }

    fn patience(&self) -> Patience {
        Patience {
            reply_timeout: self.reply_timeout,
            lost_after: self.lost_after,
            patience: self.patience,
        }
    }

    /// The canonical `HOST:PORT?...` form (what [`parse`](Self::parse) reads).
    pub fn to_query(&self) -> String {
        format!("{}?{}", self.addr, self.patience().to_query())
    }
}

/// Why a session could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    /// The socket could not be set up.
    #[error("opening a UDP socket to the rig at {addr}: {error}")]
    Socket {
        /// The rig's address.
        addr: SocketAddr,
        /// The OS error.
        error: std::io::Error,
    },
    /// No answer to `Hello`.
    #[error(
        "no rig answers at udp://{addr} within {timeout:?} (is rig-emulator or the rig running?)"
    )]
    NoAnswer {
        /// The rig's address.
        addr: SocketAddr,
        /// How long it was given.
        timeout: Duration,
    },
    /// The rig refused the `Hello`: another PC's session is live on it
    /// ([`Verdict::Busy`]), or (a rig's own rule) its tick is out of the rig's window.
    #[error("the rig at udp://{addr} refused a session: {}", refusal(*verdict))]
    Refused {
        /// The rig's address.
        addr: SocketAddr,
        /// Why.
        verdict: Verdict,
    },
}

fn refusal(v: Verdict) -> &'static str {
    match v {
        Verdict::Busy => {
            "another PC's session is live on it (it takes a new one once that PC says Bye, or, \
             in real time, has been silent for the rig's idle timeout)"
        }
        Verdict::OutOfWindow => "the Hello's tick is outside its window",
        _ => "it gave no reason this driver knows",
    }
}

/// An answer the driver was waiting for.
#[derive(Debug, Clone, Copy)]
enum Answer {
    /// A `Reading`, with the session token it carries.
    Reading(u32, ReadingBody),
    /// An `Ack`: the rig's verdict.
    Ack(AckBody),
}

/// What a wait is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Want {
    /// The `Reading` of a tick (or a refusal of the request).
    Reading(u64),
    /// The `Ack` of a `Force`.
    Ack,
}

/// The driver.
#[derive(Debug)]
pub struct UdpRig {
    socket: UdpSocket,
    cfg: UdpConfig,
    pacing: Pacing,
    seq: u32,
    /// The session's token (0 until the rig answered the `Hello`).
    session: u32,
    peer: SeqCheck,
    last: Reading,
    /// The force the rig reported applying from the last write on.
    applied: Option<f64>,
    /// Real time: the tick last read and the end of its waits (the read's send plus
    /// `reply_timeout`) [ns].
    tick_deadline: (u64, u64),
    truth: Option<ModelTruth>,
    rig_faults: RigFaults,
    misses: u32,
    lost: bool,
    stats: RigStats,
    round_trips: RoundTrips,
    out: Vec<u8>,
    buf: [u8; 256],
}

impl UdpRig {
    /// Opens a session with the rig at `cfg.addr`: sends `Hello` until it is answered.
    pub fn connect(cfg: UdpConfig, pacing: Pacing) -> Result<Self, ConnectError> {
        let socket_error = |error| ConnectError::Socket {
            addr: cfg.addr,
            error,
        };
        let local: SocketAddr = if cfg.addr.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            ([0u16; 8], 0).into()
        };
        let socket = UdpSocket::bind(local).map_err(socket_error)?;
        socket.connect(cfg.addr).map_err(socket_error)?;
        socket.set_nonblocking(true).map_err(socket_error)?;
        let mut rig = Self {
            socket,
            cfg,
            pacing,
            seq: 0,
            session: 0,
            peer: SeqCheck::default(),
            last: Reading::MISSING,
            applied: None,
            tick_deadline: (u64::MAX, 0),
            truth: None,
            rig_faults: RigFaults::NONE,
            misses: 0,
            lost: false,
            stats: RigStats::default(),
            round_trips: RoundTrips::new(),
            out: Vec::with_capacity(MAX_LEN),
            buf: [0; 256],
        };
        let flags = if pacing == Pacing::Lockstep {
            LOCKSTEP
        } else {
            0
        };
        let deadline = now_ns() + duration_ns(cfg.connect_timeout);
        rig.send(0, 0, Body::Hello(flags));
        let answer = rig.await_answer(0, deadline, Some((0, Body::Hello(flags))), Want::Reading(0));
        match answer {
            Some(Answer::Reading(session, r)) => {
                rig.session = session;
                rig.take(&r);
                rig.applied = Some(r.reading.force).filter(|f| f.is_finite());
                Ok(rig)
            }
            Some(Answer::Ack(a)) => Err(ConnectError::Refused {
                addr: cfg.addr,
                verdict: a.verdict,
            }),
            None => Err(ConnectError::NoAnswer {
                addr: cfg.addr,
                timeout: cfg.connect_timeout,
            }),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &UdpConfig {
        &self.cfg
    }

    /// The socket's local address.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// Sends a packet of the session.
    fn send(&mut self, seq: u32, tick: u64, body: Body) {
        Packet {
            seq,
            tick,
            session: self.session,
            body,
        }
        .encode(&mut self.out);
        // A refused or failed send shows up as a missing answer; nothing else to do here.
        let _ = self.socket.send(&self.out);
    }

    fn next_seq(&mut self) -> u32 {
        self.seq = self.seq.wrapping_add(1);
        self.seq
    }

    /// Checks one datagram against the awaited answer: to a request sent with a `seq` in
    /// `first..=self.seq` (the request and its re-sends), a `Reading` of the wanted tick or an
    /// `Ack`; counts it if refused.
    fn check(&mut self, n: usize, first: u32, want: Want) -> Option<Answer> {
        let last = self.seq;
        let rejected = &mut self.stats.rejected;
        let p = match Packet::decode(&self.buf[..n]) {
            Ok(p) => p,
            Err(e) => {
                e.count(rejected);
                return None;
            }
        };
        let answers = |ack: u32| (first..=last).contains(&ack);
        // A refusal to a PC outside any session (the rig is busy): only as the answer to the
        // `Hello` this driver is sending.
        if p.session == 0 {
            return match p.body {
                Body::Ack(a) if self.session == 0 && a.verdict.refused() && answers(a.ack) => {
                    Some(Answer::Ack(a))
                }
                _ => {
                    rejected.foreign += 1;
                    None
                }
            };
        }
        // Until the rig answered the `Hello`, any token is the new session's.
        if self.session != 0 && p.session != self.session {
            rejected.foreign += 1;
            return None;
        }
        let (ack, answer) = match (p.body, want) {
            (Body::Reading(r), _) => (r.ack, Answer::Reading(p.session, r)),
            (Body::Ack(a), _) if self.session != 0 => (a.ack, Answer::Ack(a)),
            _ => {
                rejected.unexpected += 1;
                return None;
            }
        };
        if !self.peer.accept(p.seq, rejected) {
            return None;
        }
        if ack < first {
            rejected.out_of_order += 1; // a late answer to an earlier request
            return None;
        }
        let fits = match (answer, want) {
            (Answer::Reading(..), Want::Reading(tick)) => p.tick == tick,
            // An `Ack` answers a `Force`, or refuses a `Sample` or a `Hello`.
            (Answer::Ack(_), _) => true,
            (Answer::Reading(..), Want::Ack) => false,
        };
        if ack > last || !fits {
            rejected.unexpected += 1;
            return None;
        }
        Some(answer)
    }

    /// Waits until `deadline_ns` for the answer to the request `seq`; with `resend`, re-sends
    /// the request now and then, each time as a new packet (a new `seq`: the rig refuses a
    /// repeated one as a duplicate), any of whose answers will do.
    fn await_answer(
        &mut self,
        seq: u32,
        deadline_ns: u64,
        resend: Option<(u64, Body)>,
        want: Want,
    ) -> Option<Answer> {
        let start = now_ns();
        let mut next_resend = start + RETRANSMIT_NS;
        loop {
            match self.socket.recv(&mut self.buf) {
                Ok(n) => {
                    if let Some(a) = self.check(n, seq, want) {
                        return Some(a);
                    }
                    continue;
                }
                // Nothing yet; or the ICMP "port unreachable" of a rig that is not there yet.
                Err(e) if e.kind() == ErrorKind::WouldBlock => {}
                Err(_) => {}
            }
            let now = now_ns();
            if now >= deadline_ns {
                return None;
            }
            if let Some((tick, body)) = resend
                && now >= next_resend
            {
                let seq = self.next_seq();
                self.send(seq, tick, body);
                self.stats.retransmits += 1;
                next_resend = now + RETRANSMIT_NS;
            }
            pause(start, now, deadline_ns);
        }
    }

    fn take(&mut self, r: &ReadingBody) {
        self.last = r.reading;
        self.rig_faults = r.faults;
        self.truth = (r.flags & TRUTH != 0).then_some(ModelTruth {
            x: r.reading.x,
            n1: r.n1,
            n2: r.n2,
        });
    }
}

impl Rig for UdpRig {
    fn read(&mut self, tick: u64) -> Reading {
        self.stats.reads += 1;
        let seq = self.next_seq();
        let sent = now_ns();
        self.send(seq, tick, Body::Sample);
        self.tick_deadline = (tick, sent + duration_ns(self.cfg.reply_timeout));
        // Once the link is lost (a latched fault), reads go on so that the record shows what
        // the rig says if it comes back, but never wait longer than in real time: a dead rig
        // must not hold a lockstep run up for `patience` a tick.
        let (wait, resend) = match self.pacing {
            Pacing::Lockstep if !self.lost => (self.cfg.patience, Some((tick, Body::Sample))),
            _ => (self.cfg.reply_timeout, None),
        };
        match self.await_answer(seq, sent + duration_ns(wait), resend, Want::Reading(tick)) {
            Some(Answer::Reading(_, r)) => {
                self.round_trips.record(now_ns().saturating_sub(sent));
                self.misses = 0;
                self.take(&r);
                return self.last;
            }
            // The rig refused the request (a tick outside its window): no reading.
            Some(Answer::Ack(a)) => a.verdict.count(&mut self.stats.refused),
            None => {}
        }
        self.stats.missing += 1;
        self.misses = self.misses.saturating_add(1);
        if self.misses >= self.cfg.lost_after {
            self.lost = true;
        }
        Reading {
            valid: 0,
            force: f64::NAN,
            ..self.last
        }
    }

    fn write(&mut self, tick: u64, u: f64) {
        self.stats.writes += 1;
        let seq = self.next_seq();
        self.send(seq, tick, Body::Force(u));
        // Lockstep waits for the rig's answer as for a reading, unless this tick's reading did
        // not come either; real time waits at most until the end of the tick's reply timeout
        // (a write outside a tick read, as at the end of a run, at most a reply timeout).
        let now = now_ns();
        let budget = match self.tick_deadline {
            (t, end) if t == tick => end,
            _ => now + duration_ns(self.cfg.reply_timeout),
        };
        let (deadline, resend) = match self.pacing {
            Pacing::Lockstep if !self.lost && self.misses == 0 => (
                now + duration_ns(self.cfg.patience),
                Some((tick, Body::Force(u))),
            ),
            Pacing::Lockstep => (now + duration_ns(self.cfg.reply_timeout), None),
            Pacing::Realtime => (budget.max(now), None),
        };
        self.applied = match self.await_answer(seq, deadline, resend, Want::Ack) {
            Some(Answer::Ack(a)) => {
                a.verdict.count(&mut self.stats.refused);
                Some(a.force).filter(|f| f.is_finite())
            }
            _ => None,
        };
        if self.applied.is_none() {
            self.stats.unconfirmed += 1;
        }
    }

    fn faults(&self) -> RigFaults {
        if self.lost {
            self.rig_faults.with(RigFaults::LINK_LOST)
        } else {
            self.rig_faults
        }
    }

    fn safe_stop(&mut self) {
        let seq = self.next_seq();
        self.send(seq, u64::MAX, Body::SafeStop);
    }

    fn truth(&self) -> Option<ModelTruth> {
        self.truth
    }

    fn applied(&self) -> Option<f64> {
        self.applied
    }

    fn stats(&self) -> RigStats {
        self.stats
    }

    fn round_trip(&self) -> Option<RoundTrip> {
        self.round_trips.summary()
    }
}

/// Ends the session: the rig goes to its safe state and takes a `Hello` from any PC at once,
/// instead of after its idle timeout.
impl Drop for UdpRig {
    fn drop(&mut self) {
        if self.session != 0 {
            let seq = self.next_seq();
            self.send(seq, u64::MAX, Body::Bye);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_and_options_parse_or_are_named() {
        let c = UdpConfig::parse("127.0.0.1:9000").unwrap();
        assert_eq!(c, UdpConfig::new("127.0.0.1:9000".parse().unwrap()));
        let c =
            UdpConfig::parse("127.0.0.1:9000?reply_us=300&lost_after=4&patience_ms=50").unwrap();
        assert_eq!(c.reply_timeout, Duration::from_micros(300));
        assert_eq!((c.lost_after, c.patience), (4, Duration::from_millis(50)));
        assert_eq!(UdpConfig::parse(&c.to_query()), Ok(c));
        let e = |s| UdpConfig::parse(s).unwrap_err();
        assert!(e("nohost").contains("HOST:PORT"), "{}", e("nohost"));
        assert!(e("127.0.0.1:1?x=1").contains("unknown option 'x'"));
        assert!(e("127.0.0.1:1?reply_us=abc").contains("not a whole number"));
        assert!(e("127.0.0.1:1?lost_after=0").contains(">= 1"));
    }
}
