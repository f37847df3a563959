//! [`SerialRig`]: a [`Rig`] driver for a rig's microcontroller on a serial line (USB CDC, an
//! FTDI cable, or `rig-emulator --serial`'s pseudo-terminal), speaking the compact protocol of
//! [`rigwire`] (version 3: COBS frames, encoder counts, the actuator's own unit).
//!
//! [`connect`](SerialRig::connect) opens the port for this process alone (`TIOCEXCL` and an
//! exclusive `flock`: a second PC process on the same port is refused), drops whatever the line
//! held, and opens a session with `Hello`, keeping the token the rig answers with. Per tick:
//! [`read`](Rig::read) sends a `Sample` and waits for its `Reading` (in lockstep as long as it
//! takes, re-sending now and then; in real time at most the reply timeout), whose counts the
//! [`Calibration`] turns into the SI state of the contract; [`write`](Rig::write) turns the force
//! into the actuator's unit (within its saturation and the rig's own limit, a cut counted as
//! `clamped`; a force of no finite value is refused here, never sent, and the force in effect
//! held) and sends it as a `Force`; lockstep waits for its `Ack`. In real time a read asked for
//! at its tick's release would spend 662 us of the 1 ms tick on the line at 921 600 baud (a
//! `Sample` there, a `Reading` back), so the write sends a `Step` instead: the force, and the
//! request for the next tick's reading, which the rig samples when the `Step` arrives (before
//! that tick's release, by the rest of this tick; its `rig_us` stamps when) and sends back while
//! this tick ends. The next read then only waits for what is already on its way (at most the
//! reply timeout); its `Reading` also confirms the force (`force_ack` and its verdict, counted
//! then), so a real-time write is `unconfirmed` in its own tick (the recording shows the force
//! written, flagged). The first read of a session, and one after a write that did not go, ask
//! with a `Sample`. A frame that does not
//! decode (a flipped bit, a lost byte, noise) is counted in `rejected` (`framing`, or the
//! packet's own reason) and never applied; the framing resynchronises at the next delimiter.
//! `lost_after` missing readings in a row are [`RigFaults::LINK_LOST`]. Dropping the driver ends
//! the session with `Bye`.
//!
//! The wire carries the tick as a `u32`: a session is limited to 2^32 ticks (49.7 days at
//! 1 kHz); a read beyond it is refused by the driver (counted `out_of_window`, no reading).

use std::io::{Read as _, Write as _};
use std::time::Duration;

use common::rig::{RawReading, Reading, Refused, Rejected, Rig, RigFaults, RigStats, RoundTrip};
use rigwire::{
    Answer, Body, Deframer, FrameError, LOCKSTEP, MAX_FRAME, Packet, PcSession, ReadingBody,
    Refusals, Rejections, Verdict,
};
use runtime::{duration_ns, now_ns};
use serialport::{SerialPort as _, TTYPort};

use crate::calibration::Calibration;
use crate::driver::{Pacing, Patience, RETRANSMIT_NS, RoundTrips, query_options};

/// The line's default speed [baud]: the fastest rate every common USB-serial bridge (FTDI,
/// CP210x, CH340) and a microcontroller's UART at 72-180 MHz hit within 2 %.
pub const DEFAULT_BAUD: u32 = 921_600;
/// Bits on the line per byte: 8N1 (a start bit, 8 data bits, a stop bit).
pub const BITS_PER_BYTE: u64 = 10;
/// The frames of a read, on the line [bytes]: a `Sample` (16) and its `Reading` (45).
pub const READ_FRAMES_BYTES: u64 = 16 + 45;
/// The real-time reply timeout beyond the read's bytes on the line: the rig's work, the USB
/// bridge's latency and both hosts' wake-ups [us]. 250 us: at 921 600 baud the read's bytes
/// take 661 us, and the emulator on this 2-vCPU VM answered at p50 815 us and p99 1.8 ms with
/// both cores busy (`monitor run --rig serial-emulator`, BENCHMARKS.md "The serial line"); 911
/// us leaves the plant 89 us of a 1 kHz tick to publish the measurement and write the force.
/// A faster line (`?baud=2000000`) shrinks it with the bytes' time.
const REPLY_SLACK_US: u64 = 250;

/// Where a serial rig is, how fast its line is and how patient its driver is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialConfig {
    /// The port (`/dev/ttyACM0`, `/dev/ttyUSB0`, a pty's `/dev/pts/N`).
    pub path: String,
    /// The line's speed [baud].
    pub baud: u32,
    /// The waits (the real-time reply timeout defaults to the read's bytes on the line at this
    /// baud rate plus 250 us: 911 us at 921 600 baud).
    pub patience: Patience,
    /// The longest wait for the answer to the `Hello` that opens a session (2 s).
    pub connect_timeout: Duration,
}

impl SerialConfig {
    /// The defaults for the port at `path` at `baud`.
    pub fn new(path: &str, baud: u32) -> Self {
        Self {
            path: path.to_owned(),
            baud,
            patience: Patience::new(Duration::from_micros(default_reply_us(baud))),
            connect_timeout: Duration::from_secs(2),
        }
    }

    /// Parses `PATH[?baud=N&reply_us=N&lost_after=N&patience_ms=N]` (the part after
    /// `serial:`).
    pub fn parse(s: &str) -> Result<Self, String> {
        let (path, query) = s.split_once('?').unwrap_or((s, ""));
        if path.is_empty() {
            return Err("no port given: serial:PATH, e.g. serial:/dev/ttyACM0".to_owned());
        }
        let options = query_options(query)?;
        let baud = match options.iter().find(|(k, _)| *k == "baud") {
            Some((_, n)) => u32::try_from(*n)
                .ok()
                .filter(|b| (300..=12_000_000).contains(b))
                .ok_or_else(|| format!("option baud = {n}: must be within 300..12000000"))?,
            None => DEFAULT_BAUD,
        };
        let mut c = Self::new(path, baud);
        for (k, n) in options {
            if k != "baud" && !c.patience.option(k, n)? {
                return Err(format!(
                    "unknown option '{k}' (known: baud, reply_us, lost_after, patience_ms)"
                ));
            }
        }
        Ok(c)
    }

    /// The canonical `PATH?...` form (what [`parse`](Self::parse) reads).
    pub fn to_query(&self) -> String {
        format!(
            "{}?baud={}&{}",
            self.path,
            self.baud,
            self.patience.to_query()
        )
    }

    /// How long `bytes` take on the line [ns].
    pub fn wire_ns(&self, bytes: u64) -> u64 {
        wire_ns(self.baud, bytes)
    }
}

/// How long `bytes` take on a line of `baud` [ns].
pub fn wire_ns(baud: u32, bytes: u64) -> u64 {
    bytes * BITS_PER_BYTE * 1_000_000_000 / u64::from(baud.max(1))
}

fn default_reply_us(baud: u32) -> u64 {
    wire_ns(baud, READ_FRAMES_BYTES) / 1_000 + REPLY_SLACK_US
}

/// Why a session could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    /// The port could not be opened.
    #[error("opening the serial port {path}: {error}")]
    Open {
        /// The port.
        path: String,
        /// The driver's error.
        error: serialport::Error,
    },
    /// Another process has the port open.
    #[error(
        "the serial port {path} is open in another process (a serial rig takes one PC at a time)"
    )]
    Busy {
        /// The port.
        path: String,
    },
    /// No answer to `Hello`.
    #[error(
        "no rig answers on serial:{path} within {timeout:?} (is rig-emulator --serial or the rig running, at {baud} baud?)"
    )]
    NoAnswer {
        /// The port.
        path: String,
        /// Its speed.
        baud: u32,
        /// How long it was given.
        timeout: Duration,
    },
    /// The rig refused the `Hello`.
    #[error("the rig on serial:{path} refused a session: {verdict:?}")]
    Refused {
        /// The port.
        path: String,
        /// Why.
        verdict: Verdict,
    },
}

/// How an unanswered request is asked again (lockstep).
#[derive(Debug, Clone, Copy)]
enum Resend {
    /// Not at all (real time: the tick goes on without it).
    No,
    /// As the same packet (a `Hello`).
    Same(Packet),
    /// As a new request (a new `seq`: the rig drops a repeated one as a duplicate), any of whose
    /// answers will do.
    New(u32, Body),
}

/// What a wait is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Want {
    /// The `Reading` of a tick (or a refusal of the request).
    Reading(u32),
    /// The `Ack` of a `Force`.
    Ack,
}

/// The driver.
#[derive(Debug)]
pub struct SerialRig {
    port: TTYPort,
    cfg: SerialConfig,
    cal: Calibration,
    pacing: Pacing,
    /// The session's numbering and its checks of the rig's answers.
    pc: PcSession,
    deframer: Deframer,
    /// Bytes read from the port and not yet framed, from `rx_at` on.
    rx: [u8; 512],
    rx_len: usize,
    rx_at: usize,
    last: Reading,
    raw: Option<RawReading>,
    /// The force the rig reported applying from the last write on [N].
    applied: Option<f64>,
    /// The `seq` of the last `Force` whose answer has not come yet.
    pending_force: Option<u16>,
    /// The tick last read.
    last_tick: u64,
    /// Real time: the tick whose reading the last `Step` asked for, that request's `seq` and
    /// when it was sent [ns].
    asked: Option<(u64, u16, u64)>,
    rig_faults: RigFaults,
    misses: u32,
    lost: bool,
    /// Reads, writes, missing readings, re-sends, unconfirmed writes, and what the driver
    /// refused itself (a force of no finite value, a force it cut to the calibration, a tick
    /// beyond the wire's); the wire's own counts are the two below.
    stats: RigStats,
    /// What came from the line and was refused, by reason (rigwire's counters, as the rig's).
    rejected: Rejections,
    /// What the rig said it refused or clamped.
    refused: Refusals,
    round_trips: RoundTrips,
}

impl SerialRig {
    /// Opens the port and a session with the rig on it; `cal` says what its counts mean.
    pub fn connect(
        cfg: SerialConfig,
        cal: Calibration,
        pacing: Pacing,
    ) -> Result<Self, ConnectError> {
        let port = serialport::new(&cfg.path, cfg.baud)
            .timeout(Duration::ZERO)
            .open_native()
            .map_err(|error| match error.kind() {
                serialport::ErrorKind::NoDevice => ConnectError::Busy {
                    path: cfg.path.clone(),
                },
                _ => ConnectError::Open {
                    path: cfg.path.clone(),
                    error,
                },
            })?;
        // What the line held for the PC from before this session (a stale answer, a half
        // frame). Only the input: the output may still hold the last PC's `Bye`, which the rig
        // must get (without it the rig sees this session's `Hello` as a takeover of a live one,
        // and keeps its safe state).
        let _ = port.clear(serialport::ClearBuffer::Input);
        let mut rig = Self {
            port,
            cfg,
            cal,
            pacing,
            pc: PcSession::new(),
            deframer: Deframer::new(),
            rx: [0; 512],
            rx_len: 0,
            rx_at: 0,
            last: Reading::MISSING,
            raw: None,
            applied: None,
            pending_force: None,
            last_tick: 0,
            asked: None,
            rig_faults: RigFaults::NONE,
            misses: 0,
            lost: false,
            stats: RigStats::default(),
            rejected: Rejections::default(),
            refused: Refusals::default(),
            round_trips: RoundTrips::new(),
        };
        let flags = if pacing == Pacing::Lockstep {
            LOCKSTEP
        } else {
            0
        };
        let deadline = now_ns() + duration_ns(rig.cfg.connect_timeout);
        // An unanswered `Hello` is re-sent as the same packet: the rig takes a `Hello` of
        // another `seq` for a new PC.
        let hello = rig.pc.request(0, Body::Hello(flags));
        rig.send(&hello);
        let answer = rig.await_answer(hello.seq, deadline, Resend::Same(hello), Want::Reading(0));
        match answer {
            Some(Answer::Reading(r)) => {
                rig.take(&r);
                rig.applied = Some(rig.last.force);
                Ok(rig)
            }
            Some(Answer::Ack(a)) => Err(ConnectError::Refused {
                path: rig.cfg.path.clone(),
                verdict: a.verdict,
            }),
            None => Err(ConnectError::NoAnswer {
                path: rig.cfg.path.clone(),
                baud: rig.cfg.baud,
                timeout: rig.cfg.connect_timeout,
            }),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SerialConfig {
        &self.cfg
    }

    /// The calibration.
    pub fn calibration(&self) -> &Calibration {
        &self.cal
    }

    /// The next request of the session, sent: its `seq`.
    fn request(&mut self, tick: u32, body: Body) -> u16 {
        let p = self.pc.request(tick, body);
        self.send(&p);
        p.seq
    }

    /// Sends a packet as one frame.
    fn send(&mut self, p: &Packet) {
        let mut frame = [0u8; MAX_FRAME];
        let n = p.encode_frame(&mut frame);
        // A failed write shows up as a missing answer; nothing else to do here.
        let _ = self.port.write_all(&frame[..n]);
    }

    /// The next byte the line has, without waiting.
    fn next_byte(&mut self) -> Option<u8> {
        if self.rx_at == self.rx_len {
            self.rx_at = 0;
            // Nothing yet (the port's timeout is zero), or an error a later read repeats.
            self.rx_len = self.port.read(&mut self.rx).unwrap_or_default();
        }
        let b = self.rx[..self.rx_len].get(self.rx_at).copied();
        self.rx_at += usize::from(b.is_some());
        b
    }

    /// Checks one frame against the awaited answer: to a request sent with a `seq` from
    /// `first` on (the request and its re-sends; `rigwire::PcSession::check`), a `Reading` of
    /// the wanted tick or an `Ack`; counts it if refused. The `Ack` of the last `Force`, come
    /// after its tick (a real-time write does not wait for it beyond the tick), is taken while
    /// waiting for a reading: its verdict is counted, and it is not a rejection.
    fn check(
        &mut self,
        frame: Result<Packet, FrameError>,
        first: u16,
        want: Want,
    ) -> Option<Answer> {
        let p = match frame {
            Ok(p) => p,
            Err(e) => {
                self.rejected.count_frame_error(e);
                return None;
            }
        };
        let late_force = self.pending_force.filter(|_| want != Want::Ack);
        let answer = match self.pc.check(&p, late_force.unwrap_or(first)) {
            Ok(a) => a,
            Err(e) => {
                self.rejected.count_pc_reject(e);
                return None;
            }
        };
        if let Answer::Ack(a) = answer
            && late_force.is_some_and(|f| f == a.ack)
        {
            self.pending_force = None;
            self.refused.count(a.verdict);
            return None;
        }
        // Since `first` was moved back to the pending force, a reading must still answer a
        // request from the original `first` on.
        let last = self.pc.seq();
        let fits = match (answer, want) {
            (Answer::Reading(r), Want::Reading(tick)) => {
                p.tick == tick && r.ack.wrapping_sub(first) <= last.wrapping_sub(first)
            }
            // An `Ack` answers a `Force`, or refuses a `Sample` or a `Hello`.
            (Answer::Ack(_), _) => true,
            (Answer::Reading(_), Want::Ack) => false,
        };
        if !fits {
            self.rejected.unexpected += 1;
            return None;
        }
        Some(answer)
    }

    /// Waits until `deadline_ns` for the answer to the request `seq`; with `resend`, re-sends
    /// the request now and then as a new packet (a new `seq`), any of whose answers will do.
    fn await_answer(
        &mut self,
        seq: u16,
        deadline_ns: u64,
        resend: Resend,
        want: Want,
    ) -> Option<Answer> {
        let mut next_resend = now_ns() + RETRANSMIT_NS;
        loop {
            while let Some(b) = self.next_byte() {
                if let Some(frame) = self.deframer.push(b)
                    && let Some(a) = self.check(frame, seq, want)
                {
                    return Some(a);
                }
            }
            let now = now_ns();
            if now >= deadline_ns {
                return None;
            }
            if now >= next_resend {
                match resend {
                    Resend::No => {}
                    Resend::Same(p) => self.send(&p),
                    Resend::New(tick, body) => {
                        self.request(tick, body);
                    }
                }
                self.stats.retransmits += u64::from(!matches!(resend, Resend::No));
                next_resend = now + RETRANSMIT_NS;
            }
            // Sleep in the kernel until the line has a byte or the wait is over: the answer is
            // taken the moment it arrives, and the wait costs no CPU.
            let until = deadline_ns.min(if matches!(resend, Resend::No) {
                u64::MAX
            } else {
                next_resend
            });
            self.fill(Duration::from_nanos(until.saturating_sub(now)));
        }
    }

    /// Reads what the line has into the receive buffer (which must be empty), waiting at most
    /// `wait` for the first byte.
    fn fill(&mut self, wait: Duration) {
        if self.rx_at < self.rx_len || self.port.set_timeout(wait).is_err() {
            return;
        }
        self.rx_at = 0;
        self.rx_len = self.port.read(&mut self.rx).unwrap_or_default();
        let _ = self.port.set_timeout(Duration::ZERO);
    }

    fn take(&mut self, r: &ReadingBody) {
        let valid = u32::from(r.valid) & 0b1111;
        self.last = Reading {
            x: self.cal.to_state(r.counts),
            valid,
            force: self.cal.to_newtons(r.actuator),
        };
        // The link is the PC's to judge: a rig never reports it.
        self.rig_faults = RigFaults(u32::from(r.faults) & !RigFaults::LINK_LOST.0);
        self.raw = Some(RawReading {
            counts: r.counts,
            valid: r.valid & 0b1111,
            actuator: i32::from(r.actuator),
            rig_us: r.rig_us,
        });
        // The reading confirms the last `Force` the rig took, if its `Ack` was lost.
        if self.pending_force.is_some() && self.pending_force == Some(r.force_ack) {
            self.pending_force = None;
            self.refused.count(r.verdict);
        }
    }

    fn missing(&mut self) -> Reading {
        self.stats.missing += 1;
        self.misses = self.misses.saturating_add(1);
        if self.misses >= self.cfg.patience.lost_after {
            self.lost = true;
        }
        Reading {
            valid: 0,
            force: f64::NAN,
            ..self.last
        }
    }
}

/// What a serial line's receiver rejected, as the harness counts it (the driver's and the
/// emulator's alike).
pub(crate) fn rejected_of(r: &Rejections) -> Rejected {
    Rejected {
        malformed: r.malformed,
        truncated: r.truncated,
        wrong_version: r.wrong_version,
        bad_checksum: r.bad_checksum,
        duplicate: r.duplicate,
        out_of_order: r.out_of_order,
        unexpected: r.unexpected,
        foreign: r.foreign,
        framing: r.framing,
    }
}

/// What a serial rig refused (or clamped), as the harness counts it: an i16 has no value of no
/// finite force, so `non_finite` is 0.
pub(crate) fn refused_of(r: &Refusals) -> Refused {
    Refused {
        busy: r.busy,
        out_of_window: r.out_of_window,
        non_finite: 0,
        clamped: r.clamped,
    }
}

impl Rig for SerialRig {
    fn read(&mut self, tick: u64) -> Reading {
        self.stats.reads += 1;
        let Ok(wire_tick) = u32::try_from(tick) else {
            // Beyond what the wire's tick holds: the rig never sees it.
            self.stats.refused.out_of_window += 1;
            return self.missing();
        };
        // A real-time tick's reading was asked for with the last tick's force (a `Step`);
        // otherwise (the first tick, lockstep, after a write that did not go) by a `Sample` now.
        let (seq, sent) = match self.asked.take() {
            Some((t, seq, sent)) if t == tick && self.pacing == Pacing::Realtime => (seq, sent),
            _ => (self.request(wire_tick, Body::Sample), now_ns()),
        };
        self.last_tick = tick;
        let (wait, resend) = match self.pacing {
            Pacing::Lockstep if !self.lost => (
                self.cfg.patience.patience,
                Resend::New(wire_tick, Body::Sample),
            ),
            _ => (self.cfg.patience.reply_timeout, Resend::No),
        };
        // Real time waits the reply timeout from now, the tick's release, at most.
        let start = if self.pacing == Pacing::Realtime {
            now_ns()
        } else {
            sent
        };
        match self.await_answer(
            seq,
            start + duration_ns(wait),
            resend,
            Want::Reading(wire_tick),
        ) {
            Some(Answer::Reading(r)) => {
                self.round_trips.record(now_ns().saturating_sub(sent));
                self.misses = 0;
                self.take(&r);
                return self.last;
            }
            Some(Answer::Ack(a)) => self.refused.count(a.verdict),
            None => {}
        }
        self.missing()
    }

    fn write(&mut self, tick: u64, u: f64) {
        self.stats.writes += 1;
        if !u.is_finite() {
            // The actuator's unit has no value for it: refused here, never sent; the force in
            // effect is held.
            self.stats.refused.non_finite += 1;
            return;
        }
        let actuator = self.cal.to_actuator(u);
        if (self.cal.to_newtons(actuator) - u).abs() > 0.5 / self.cal.actuator.per_newton.abs() {
            self.stats.refused.clamped += 1;
        }
        let wire_tick = u32::try_from(tick).unwrap_or(u32::MAX);
        let body = match self.pacing {
            // The force, and the next tick's sample (see the module docs).
            Pacing::Realtime => Body::Step(actuator),
            Pacing::Lockstep => Body::Force(actuator),
        };
        let seq = self.request(wire_tick, body);
        self.pending_force = Some(seq);
        if self.pacing == Pacing::Realtime {
            self.asked = Some((tick + 1, seq, now_ns()));
        }
        let now = now_ns();
        let (deadline, resend) = match self.pacing {
            Pacing::Lockstep if !self.lost && self.misses == 0 => (
                now + duration_ns(self.cfg.patience.patience),
                Resend::New(wire_tick, Body::Force(actuator)),
            ),
            Pacing::Lockstep => (
                now + duration_ns(self.cfg.patience.reply_timeout),
                Resend::No,
            ),
            // A real-time session's `Force` is confirmed by the next `Reading`, not an `Ack`:
            // only what already came is looked at.
            Pacing::Realtime => (now, Resend::No),
        };
        self.applied = match self.await_answer(seq, deadline, resend, Want::Ack) {
            Some(Answer::Ack(a)) => {
                self.pending_force = None;
                self.refused.count(a.verdict);
                // The actuator value in effect from this write on, as the rig said.
                if let Some(raw) = &mut self.raw {
                    raw.actuator = i32::from(a.actuator);
                }
                Some(self.cal.to_newtons(a.actuator))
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
        let tick = u32::try_from(self.last_tick).unwrap_or(u32::MAX);
        self.request(tick, Body::SafeStop);
        // The reading a `Step` asked for was sampled before the stop: the next read asks anew,
        // so that it shows the safe state.
        self.asked = None;
    }

    fn applied(&self) -> Option<f64> {
        self.applied
    }

    fn raw(&self) -> Option<RawReading> {
        self.raw
    }

    fn stats(&self) -> RigStats {
        let (own, rig) = (self.stats.refused, refused_of(&self.refused));
        RigStats {
            rejected: rejected_of(&self.rejected),
            refused: Refused {
                busy: own.busy + rig.busy,
                out_of_window: own.out_of_window + rig.out_of_window,
                non_finite: own.non_finite + rig.non_finite,
                clamped: own.clamped + rig.clamped,
            },
            ..self.stats
        }
    }

    fn round_trip(&self) -> Option<RoundTrip> {
        self.round_trips.summary()
    }
}

/// Ends the session: the rig goes to its safe state and takes a `Hello` at once.
impl Drop for SerialRig {
    fn drop(&mut self) {
        if self.pc.token() != 0 {
            self.request(0, Body::Bye);
        }
    }
}

// The verdict of a reading that names no force yet is `Applied`: nothing to count.
const _: () = assert!(matches!(Verdict::Applied as u8, 0));

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ports_and_options_parse_or_are_named() {
        let c = SerialConfig::parse("/dev/ttyACM0").unwrap();
        assert_eq!(c, SerialConfig::new("/dev/ttyACM0", DEFAULT_BAUD));
        // 61 bytes at 921 600 baud are 661 us on the line, and 250 us of slack.
        assert_eq!(c.patience.reply_timeout, Duration::from_micros(911));
        let c = SerialConfig::parse("/dev/pts/3?baud=2000000&reply_us=400&lost_after=3").unwrap();
        assert_eq!((c.baud, c.patience.lost_after), (2_000_000, 3));
        assert_eq!(c.patience.reply_timeout, Duration::from_micros(400));
        assert_eq!(SerialConfig::parse(&c.to_query()), Ok(c));
        let e = |s| SerialConfig::parse(s).unwrap_err();
        assert!(e("").contains("no port"), "{}", e(""));
        assert!(e("/dev/x?baud=10").contains("baud = 10"));
        assert!(e("/dev/x?speed=1").contains("unknown option 'speed'"));
        assert!(e("/dev/x?baud=fast").contains("not a whole number"));
    }

    #[test]
    fn a_lines_bytes_take_their_time() {
        // 1 byte at 921 600 baud: 10 bits, 10.85 us.
        assert_eq!(wire_ns(921_600, 1), 10_850);
        assert_eq!(wire_ns(115_200, 92), 7_986_111);
    }
}
