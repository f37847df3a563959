//! The far side of a serial line: the simulated cart-pole behind a pseudo-terminal, as a rig's
//! microcontroller on USB serial would run it (`rig-emulator --serial`).
//!
//! It opens a pty pair and serves the compact protocol of [`rigwire`] on the master side; a PC
//! driver ([`SerialRig`](crate::SerialRig)) opens the slave's path (`/dev/pts/N`) as it would
//! open `/dev/ttyACM0`. The session rules are [`rigwire::RigSession`]'s, the very code a
//! firmware runs; the emulator adds the model (`common::rig::SimRig`, integrated to each
//! request's tick as in process, so its time is the tick number) and the calibration, which
//! turns the model's state into the counts a rig's encoders would give (rounded: the
//! quantisation a real rig's counts imply) and the actuator's value into newtons.
//!
//! **The line.** A pty moves bytes at memory speed; a UART does not. Each direction is
//! modelled as a line of `baud` (8N1: 10 bits a byte): a byte is taken (or delivered) only
//! once the bytes before it and itself would have crossed, so a frame of n bytes costs
//! n x 10 / baud seconds and the two directions run at once, as on a full-duplex UART.
//!
//! **Faults on the byte stream** ([`LineFaults`], seeded, both directions): a flipped bit, a
//! dropped byte, a burst of noise (1-16 random bytes between two frames), and a pause (the line
//! carries nothing for a while, as a USB bridge's hiccup or a firmware that hangs, then
//! delivers what it held). Each is counted ([`LineStats`]); what the receiver made of them is
//! in its own counts (the session's rejections here, the driver's `rejected` on the PC).

use std::collections::VecDeque;
use std::io::{ErrorKind, Read as _, Write as _};
use std::time::{Duration, Instant};

use common::rig::{Rig, SimRig};
use common::scenario::Scenario;
use rand::{RngExt as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;
use rigwire::{Action, Deframer, MAX_FRAME, Packet, RigRules, RigSession};
use serde::{Deserialize, Serialize};
use serialport::{SerialPort as _, TTYPort};

use crate::calibration::Calibration;
use crate::emulator::{EmulatorStats, RulesError};
use crate::serial::{DEFAULT_BAUD, refused_of, rejected_of, wire_ns};

/// The longest the serve loop waits for a byte before it re-checks its stop flag and its
/// silence watchdog.
const MAX_WAIT: Duration = Duration::from_millis(20);

/// Faults injected on the byte stream, in both directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFaults {
    /// Probability that a byte has one bit flipped.
    pub flip_prob: f64,
    /// Probability that a byte is lost.
    pub drop_prob: f64,
    /// Probability that a burst of noise (1-16 random bytes) comes before a frame.
    pub noise_prob: f64,
    /// A pause of [`pause_for`](Self::pause_for) this often (none: `None`).
    pub pause_every: Option<Duration>,
    /// How long a pause lasts.
    pub pause_for: Duration,
    /// Seed of the faults' random stream.
    pub seed: u64,
}

impl Default for LineFaults {
    fn default() -> Self {
        Self {
            flip_prob: 0.0,
            drop_prob: 0.0,
            noise_prob: 0.0,
            pause_every: None,
            pause_for: Duration::from_millis(50),
            seed: 0,
        }
    }
}

impl LineFaults {
    /// Checks the faults, naming the `rig-emulator` option of the first that makes no sense.
    pub fn check(&self) -> Result<(), RulesError> {
        for (option, p) in [
            ("--flip-prob", self.flip_prob),
            ("--drop-prob", self.drop_prob),
            ("--noise-prob", self.noise_prob),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(RulesError {
                    option,
                    value: p.to_string(),
                    rule: "must be a probability, within 0..1",
                });
            }
        }
        if let Some(every) = self.pause_every
            && every <= self.pause_for
        {
            return Err(RulesError {
                option: "--pause-every",
                value: humantime::format_duration(every).to_string(),
                rule: "must be longer than --pause-for (the line must carry something)",
            });
        }
        Ok(())
    }

    /// Whether the line is in a pause at `t` since the start.
    fn paused(&self, t: Duration) -> bool {
        self.pause_every.is_some_and(|every| {
            let phase = t.as_nanos() % every.as_nanos().max(1);
            t >= every && phase < self.pause_for.as_nanos()
        })
    }
}

/// What the line did to the bytes, both directions together.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LineStats {
    /// Bytes the PC sent that the emulator took.
    pub bytes_in: u64,
    /// Bytes the emulator sent (noise included).
    pub bytes_out: u64,
    /// Bytes with a bit flipped.
    pub flipped: u64,
    /// Bytes lost on the line.
    pub dropped: u64,
    /// Bytes of noise put on the line.
    pub noise: u64,
    /// Pauses of the line.
    pub pauses: u64,
    /// Bytes the PC did not take in time (its side of the pty full): lost.
    pub overrun: u64,
}

/// What the serial emulator counted (its `--stats-out` file, `rig.json`): the session's counts
/// as the UDP emulator's, and the line's.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SerialEmulatorStats {
    /// The session's counts.
    #[serde(flatten)]
    pub session: EmulatorStats,
    /// Sessions that took over a live one (the PC restarted).
    pub takeovers: u64,
    /// The line's.
    pub line: LineStats,
}

/// One direction of the line: when each byte has crossed.
#[derive(Debug, Default)]
struct Line {
    /// The time the last queued byte has crossed [ns since the start].
    free_ns: u64,
    bytes: VecDeque<(u64, u8)>,
}

impl Line {
    /// Queues `b`, which the sender put on the line at `now_ns`.
    fn push(&mut self, now_ns: u64, byte_ns: u64, b: u8) {
        self.free_ns = self.free_ns.max(now_ns) + byte_ns;
        self.bytes.push_back((self.free_ns, b));
    }

    /// The next byte that has crossed by `now_ns`.
    fn pop_due(&mut self, now_ns: u64) -> Option<u8> {
        match self.bytes.front() {
            Some(&(t, b)) if t <= now_ns => {
                self.bytes.pop_front();
                Some(b)
            }
            _ => None,
        }
    }

    fn next_due(&self) -> Option<u64> {
        self.bytes.front().map(|&(t, _)| t)
    }
}

/// The serial rig emulator.
pub struct SerialEmulator {
    master: TTYPort,
    /// Held open, so that the line stays up while no PC has it (a pty's master reads EIO once
    /// every slave is closed).
    _slave: TTYPort,
    path: String,
    byte_ns: u64,
    scenario: Scenario,
    cal: Calibration,
    session: RigSession,
    model: SimRig,
    deframer: Deframer,
    inbound: Line,
    outbound: Line,
    faults: LineFaults,
    rng: ChaCha8Rng,
    line: LineStats,
    in_pause: bool,
    start: Instant,
    idle_timeout: Duration,
}

impl std::fmt::Debug for SerialEmulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialEmulator")
            .field("path", &self.path)
            .field("line", &self.line)
            .finish_non_exhaustive()
    }
}

/// Why a serial emulator could not start.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// A rule or fault makes no sense (bad input).
    #[error(transparent)]
    Rules(#[from] RulesError),
    /// The pty could not be opened.
    #[error("opening a pseudo-terminal: {0}")]
    Pty(#[from] serialport::Error),
}

impl SerialEmulator {
    /// Opens a pty pair for the model of a validated scenario and the rig's calibration, at
    /// `baud`, with the rig's silence watchdog `idle_timeout`, its window `max_ahead` and the
    /// line's `faults`.
    pub fn open(
        scenario: &Scenario,
        cal: Calibration,
        baud: u32,
        idle_timeout: Duration,
        max_ahead: Duration,
        faults: LineFaults,
    ) -> Result<Self, OpenError> {
        faults.check()?;
        let (lo, hi) = cal.actuator_range();
        let tick_ns = u128::from(scenario.tick_ns().max(1));
        let rules = RigRules {
            max_ahead_ticks: u32::try_from(max_ahead.as_nanos() / tick_ns).unwrap_or(u32::MAX),
            idle_timeout_us: u32::try_from(idle_timeout.as_micros()).unwrap_or(u32::MAX),
            actuator_min: lo,
            actuator_max: hi,
        };
        rules.check().map_err(|rule| RulesError {
            option: if rule.starts_with("idle") {
                "--idle-timeout"
            } else if rule.starts_with("max_ahead") {
                "--max-ahead"
            } else {
                "--calibration"
            },
            value: String::new(),
            rule,
        })?;
        if !(300..=12_000_000).contains(&baud) {
            return Err(RulesError {
                option: "--baud",
                value: baud.to_string(),
                rule: "must be within 300..12000000",
            }
            .into());
        }
        let (mut master, slave) = TTYPort::pair()?;
        master.set_timeout(MAX_WAIT)?;
        let path = slave.name().unwrap_or_default();
        let mut model = SimRig::new(scenario);
        model.safe_stop();
        Ok(Self {
            master,
            _slave: slave,
            path,
            byte_ns: wire_ns(baud, 1),
            scenario: scenario.clone(),
            cal,
            session: RigSession::new(rules, seed_from_clock()),
            model,
            deframer: Deframer::new(),
            inbound: Line::default(),
            outbound: Line::default(),
            faults,
            rng: ChaCha8Rng::seed_from_u64(faults.seed),
            line: LineStats::default(),
            in_pause: false,
            start: Instant::now(),
            idle_timeout,
        })
    }

    /// With the defaults: 921 600 baud, a 1 s silence watchdog and window, no faults.
    pub fn open_default(scenario: &Scenario, cal: Calibration) -> Result<Self, OpenError> {
        let one = Duration::from_secs(1);
        Self::open(scenario, cal, DEFAULT_BAUD, one, one, LineFaults::default())
    }

    /// The path a PC opens (`/dev/pts/N`).
    pub fn path(&self) -> &str {
        &self.path
    }

    /// What it counted so far.
    pub fn stats(&self) -> SerialEmulatorStats {
        let c = self.session.stats();
        SerialEmulatorStats {
            session: EmulatorStats {
                sessions: c.sessions,
                samples: c.samples,
                forces: c.forces,
                safe_stops: c.safe_stops,
                byes: c.byes,
                idle_stops: c.idle_stops,
                rejected: rejected_of(&c.rejected),
                refused: refused_of(&c.refused),
            },
            takeovers: c.takeovers,
            line: self.line,
        }
    }

    fn now_ns(&self) -> u64 {
        u64::try_from(self.start.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }

    /// The rig's own microsecond clock, wrapping.
    fn now_us(&self) -> u32 {
        (self.now_ns() / 1_000) as u32
    }

    /// Serves until `stop()` says so (checked at least every 20 ms).
    pub fn serve(&mut self, stop: impl Fn() -> bool) -> std::io::Result<()> {
        while !stop() {
            self.serve_once()?;
        }
        Ok(())
    }

    /// Shuts down as a microcontroller asked to stop would: serves until the session is in the
    /// safe state, waiting for the PC's `SafeStop` at most the idle timeout, then enters it by
    /// itself.
    pub fn shut_down(&mut self) -> std::io::Result<()> {
        let since = Instant::now();
        while self.session.live() && !self.session.safe() {
            if since.elapsed() > self.idle_timeout {
                self.session.safe_stop();
                self.model.safe_stop();
                break;
            }
            self.serve_once()?;
        }
        self.flush_all()
    }

    /// One turn of the loop: take the bytes the PC sent, handle those that have crossed, send
    /// the answers' bytes that have crossed, run the silence watchdog, then wait for the next
    /// of these (at most 20 ms).
    fn serve_once(&mut self) -> std::io::Result<()> {
        let now = self.now_ns();
        let paused = self.faults.paused(Duration::from_nanos(now));
        if paused && !self.in_pause {
            self.line.pauses += 1;
        }
        self.in_pause = paused;
        if !paused {
            while let Some(b) = self.inbound.pop_due(now) {
                if let Some(frame) = self.deframer.push(b) {
                    match frame {
                        Ok(p) => self.handle(&p),
                        Err(e) => self.session.on_frame_error(e),
                    }
                }
            }
            self.send_due(now)?;
        }
        if self.session.poll(self.now_us()) {
            self.model.safe_stop();
        }
        let wait = [self.inbound.next_due(), self.outbound.next_due()]
            .into_iter()
            .flatten()
            .min()
            .map_or(MAX_WAIT, |t| {
                Duration::from_nanos(t.saturating_sub(self.now_ns())).min(MAX_WAIT)
            });
        self.receive(wait.max(Duration::from_micros(1)))
    }

    /// Reads what the PC sent (waiting at most `wait`), each byte through the line's faults.
    fn receive(&mut self, wait: Duration) -> std::io::Result<()> {
        let mut buf = [0u8; 512];
        self.master.set_timeout(wait)?;
        let n = match self.master.read(&mut buf) {
            Ok(n) => n,
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => 0,
            Err(e) if e.kind() == ErrorKind::Interrupted => 0,
            Err(e) => return Err(e),
        };
        let now = self.now_ns();
        for &b in &buf[..n] {
            self.line.bytes_in += 1;
            if let Some(b) = self.corrupt(b) {
                self.inbound.push(now, self.byte_ns, b);
            }
        }
        Ok(())
    }

    /// The line's faults on one byte: lost (`None`), or with a bit flipped.
    fn corrupt(&mut self, b: u8) -> Option<u8> {
        let f = self.faults;
        if f.drop_prob > 0.0 && self.rng.random_bool(f.drop_prob) {
            self.line.dropped += 1;
            return None;
        }
        if f.flip_prob > 0.0 && self.rng.random_bool(f.flip_prob) {
            self.line.flipped += 1;
            return Some(b ^ (1 << self.rng.random_range(0..8)));
        }
        Some(b)
    }

    /// Acts on one packet from the PC.
    fn handle(&mut self, p: &Packet) {
        let action = self.session.on_packet(p, self.now_us());
        match action {
            Action::None => {}
            Action::Opened { tick, .. } => {
                self.model = SimRig::new(&self.scenario);
                if self.session.safe() {
                    self.model.safe_stop();
                }
                self.answer(tick);
            }
            Action::Sample { tick } => self.answer(tick),
            Action::Force { tick, actuator } => {
                self.model
                    .write(u64::from(tick), self.cal.to_newtons(actuator));
                self.reply();
            }
            Action::Step { tick, actuator } => {
                self.model
                    .write(u64::from(tick), self.cal.to_newtons(actuator));
                self.answer(tick.wrapping_add(1));
            }
            Action::SafeStop | Action::Bye => self.model.safe_stop(),
            Action::Reply => self.reply(),
        }
    }

    /// The `Reading` of `tick`: the model integrated up to it, in counts.
    fn answer(&mut self, tick: u32) {
        let r = self.model.read(u64::from(tick));
        let counts = self.cal.to_counts(r.x);
        let actuator = self.session.actuator();
        let p = self
            .session
            .reading(tick, self.now_us(), 0b1111, 0, counts, actuator);
        self.queue(&p);
    }

    fn reply(&mut self) {
        if let Some(p) = self.session.reply() {
            self.queue(&p);
        }
    }

    /// Puts a frame on the outbound line (after a burst of noise, sometimes), each byte through
    /// the line's faults.
    fn queue(&mut self, p: &Packet) {
        let now = self.now_ns();
        let f = self.faults;
        if f.noise_prob > 0.0 && self.rng.random_bool(f.noise_prob) {
            let n = self.rng.random_range(1..=16);
            for _ in 0..n {
                let b = self.rng.random();
                self.line.noise += 1;
                self.outbound.push(now, self.byte_ns, b);
            }
        }
        let mut frame = [0u8; MAX_FRAME];
        let n = p.encode_frame(&mut frame);
        for &b in &frame[..n] {
            if let Some(b) = self.corrupt(b) {
                self.outbound.push(now, self.byte_ns, b);
            }
        }
    }

    /// Writes the outbound bytes that have crossed by `now`.
    fn send_due(&mut self, now: u64) -> std::io::Result<()> {
        let mut buf = Vec::new();
        while let Some(b) = self.outbound.pop_due(now) {
            buf.push(b);
        }
        self.write(&buf)
    }

    fn flush_all(&mut self) -> std::io::Result<()> {
        let buf: Vec<u8> = self.outbound.bytes.drain(..).map(|(_, b)| b).collect();
        self.write(&buf)
    }

    fn write(&mut self, buf: &[u8]) -> std::io::Result<()> {
        if buf.is_empty() {
            return Ok(());
        }
        self.master.set_timeout(Duration::from_millis(1))?;
        let mut sent = 0;
        while sent < buf.len() {
            match self.master.write(&buf[sent..]) {
                Ok(0) => break,
                Ok(n) => sent += n,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                // The PC's side is full (it does not read): what is left is lost, as a UART's
                // bytes that no one takes.
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        self.line.bytes_out += sent as u64;
        self.line.overrun += (buf.len() - sent) as u64;
        Ok(())
    }
}

/// A seed that differs at every start (the token generator's).
fn seed_from_clock() -> u32 {
    use std::hash::{BuildHasher as _, Hasher as _};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos()),
    );
    let bits = h.finish();
    (bits as u32) ^ ((bits >> 32) as u32)
}
