//! The rig's side of a session on one serial line: [`RigSession`], what the firmware and the
//! emulator run. The rules are those of the UDP emulator (`rig::emulator`, and "What the rig
//! enforces itself" in docs/rig-contract.md), for a line that has one peer and no addresses.

use crate::counters::{RigCounters, bump};
use crate::frame::FrameError;
use crate::packet::{
    AckBody, Body, LOCKSTEP, Packet, RIG_FAULTS, ReadingBody, SAFE_STATE, VALID_ALL, Verdict,
};
use crate::seq::SeqCheck;

/// The rig's own rules, which no PC can override. Check them once with
/// [`check`](Self::check); a [`RigSession`] never panics whatever they are, but rules that
/// fail the check make no sense.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RigRules {
    /// How far ahead of the rig's tick a `Sample` or `Force` may be \[ticks\], and how far from
    /// 0 a `Hello`'s tick; typically 1 s of ticks (1000 at 1 kHz). 1 ..= 2^31 - 1.
    pub max_ahead_ticks: u32,
    /// A real-time session with no accepted packet for longer than this ends in the safe state
    /// (the silence watchdog) \[us\]; typically 1_000_000. 1 ..= 2^31 - 1 (half the wrap of the
    /// microsecond clock, so that elapsed times compare wrap-safe).
    pub idle_timeout_us: u32,
    /// The lowest actuator value the rig applies (a `Force` below is clamped to it).
    pub actuator_min: i16,
    /// The highest actuator value the rig applies (a `Force` above is clamped to it).
    pub actuator_max: i16,
}

/// Half the range of a wrapping u32: the longest span that compares wrap-safe.
const HALF: u32 = i32::MAX as u32;

impl Default for RigRules {
    /// 1000 ticks ahead, a 1 s silence watchdog, and the whole symmetric i16 range (a rig sets
    /// its own actuator range).
    fn default() -> Self {
        Self {
            max_ahead_ticks: 1000,
            idle_timeout_us: 1_000_000,
            actuator_min: -i16::MAX,
            actuator_max: i16::MAX,
        }
    }
}

impl RigRules {
    /// Whether the rules make sense; the first that does not, named by its field.
    pub const fn check(&self) -> Result<(), &'static str> {
        if self.actuator_min >= self.actuator_max {
            return Err("actuator_min must be below actuator_max");
        }
        if self.idle_timeout_us == 0 || self.idle_timeout_us > HALF {
            return Err("idle_timeout_us must be in 1..=2^31-1 us");
        }
        if self.max_ahead_ticks == 0 || self.max_ahead_ticks > HALF {
            return Err("max_ahead_ticks must be in 1..=2^31-1 ticks");
        }
        Ok(())
    }

    /// `a` clamped to the actuator range (never panics, even with `min > max`).
    fn clamp(&self, a: i16) -> i16 {
        a.max(self.actuator_min).min(self.actuator_max)
    }
}

/// What the firmware does after [`RigSession::on_packet`]. After every action it also sets its
/// hardware's safe state (amplifier off, brake on) to [`RigSession::safe`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Nothing to do (a rejected packet: counted in [`RigSession::stats`]).
    None,
    /// A new session from `tick` on: the firmware resets its model (an emulator) and zeroes
    /// the actuator, then answers with [`RigSession::reading`]. The safe state is cleared,
    /// unless the session took over a live one that was in it ([`RigSession::safe`] says).
    Opened {
        /// The tick of the `Hello`.
        tick: u32,
        /// The PC drives a model tick by tick: no silence watchdog in this session.
        lockstep: bool,
    },
    /// The firmware samples its sensors (an emulator: integrates its model up to `tick`),
    /// then answers with [`RigSession::reading`].
    Sample {
        /// The tick to sample.
        tick: u32,
    },
    /// The firmware applies `actuator` from `tick` on; it is already clamped to the rules, and
    /// 0 in the safe state. In a lockstep session the `Ack` is ready in [`RigSession::reply`];
    /// a real-time session's next `Reading` confirms the force instead (`force_ack`).
    Force {
        /// The tick it applies from.
        tick: u32,
        /// The actuator value to apply.
        actuator: i16,
    },
    /// A `Step`: the firmware applies `actuator` from `tick` on (clamped, 0 in the safe state,
    /// as for `Force`), then samples its sensors and answers with [`RigSession::reading`] of
    /// `tick + 1`. No `Ack`: the `Reading` confirms the force.
    Step {
        /// The tick the force applies from; the reading is of the next one.
        tick: u32,
        /// The actuator value to apply.
        actuator: i16,
    },
    /// Zero the actuator and enter the safe state (latched for the rest of the session).
    SafeStop,
    /// Zero the actuator and enter the safe state: the session ended.
    Bye,
    /// A refusal or `Ack` is ready in [`RigSession::reply`]: send it.
    Reply,
}

/// The fixed, nonzero xorshift state used when a seed (or a mix) gives 0.
const RNG_FALLBACK: u32 = 0x9e37_79b9;

/// The rig's side of a session on one serial line.
///
/// **Sessions.** A `Hello` opens a session: the rig draws a token (never 0, never the previous
/// session's) that the PC puts in every later packet, and answers with a `Reading` carrying it.
/// A packet without the token is `foreign`: counted, never applied, never answered. The
/// session ends with its PC's `Bye`, or (real time only) when its PC has been silent for
/// [`RigRules::idle_timeout_us`]: the silence watchdog ([`poll`](Self::poll), also run before
/// every packet, so a packet after a long silence does not revive the session) puts the rig in
/// its safe state. An idle session's own packets are still answered (in the safe state), so its
/// PC learns why its forces are 0.
///
/// **A `Hello` while the session is live** (not ended, not idle). A serial line has one peer,
/// so there is no other address to refuse (no `Busy`); a `Hello` is one of:
/// - *the session's own `Hello` again*: the same `seq`, tick and flags as the `Hello` that
///   opened it, with nothing accepted since (its answer was lost; a PC re-sends an unanswered
///   `Hello` as the same packet): answered within the same session (a `Reading`), resetting
///   nothing;
/// - *any other `Hello`*: the PC restarted (the old driver process died, a new one opened the
///   port). It opens a new session (a new token, the actuator 0), a *takeover*. Whether its
///   `seq` is newer or older than the old session's does not matter: nothing on a serial line
///   arrives out of order, so a `Hello` that is not the last packet again is a new PC whose
///   counter started elsewhere. But a takeover **keeps a latched safe state**: only a session
///   that ended (`Bye`) or went idle hands a cleared one to the next. A new PC that finds the
///   rig safe (`SAFE_STATE` in its first `Reading`) trips its supervisor; its `Bye` then ends
///   the session, and its next run's `Hello` starts clean. So a restarted PC never silently
///   undoes a safe stop its predecessor asked for.
///
/// A `Hello` whose tick is beyond [`RigRules::max_ahead_ticks`] is refused (`Ack`
/// `OutOfWindow`, with no token) and changes nothing. The rig starts in the safe state, before
/// any session.
///
/// **Requests.** A `Sample` or `Force` for a tick behind the rig's last one or more than
/// `max_ahead_ticks` ahead of it is refused (`Ack` `OutOfWindow`, the actuator held); a `Force`
/// beyond the actuator range is applied clamped (`Clamped`); in the safe state a `Force` is
/// answered `SafeState` with actuator 0. A `seq` not newer than the last accepted one is a
/// duplicate or out of order. Ticks and the microsecond clock wrap; both compare wrap-safe.
///
/// **Time.** `now_us` is the rig's own microsecond clock, wrapping. [`poll`](Self::poll) must
/// run at least every 2^31 us minus the idle timeout (35 minutes): an elapsed time beyond
/// 2^31 us reads as the clock stepping back, not as silence.
#[derive(Debug, Clone)]
pub struct RigSession {
    rules: RigRules,
    rng: u32,
    /// The session's token; 0: no session (none yet, or ended by `Bye`).
    token: u16,
    /// The last token drawn (a new session never gets it again).
    last_token: u16,
    lockstep: bool,
    /// The PC's `seq`s.
    peer: SeqCheck,
    /// The `Hello` that opened the session: its `seq`, tick and flags.
    hello: (u16, u32, u8),
    /// The rig's own next `seq` (from 0 in each session).
    seq: u16,
    /// The rig's tick: the last tick taken.
    tick: u32,
    /// When the last packet was accepted \[us\].
    heard_us: u32,
    /// The session went silent (the watchdog fired).
    idle: bool,
    safe: bool,
    /// The actuator value in effect.
    actuator: i16,
    /// The `seq` of the request the next `Reading` answers.
    answering: u16,
    force_ack: u16,
    force_verdict: Verdict,
    reply: Option<Packet>,
    stats: RigCounters,
}

impl RigSession {
    /// A rig with `rules` and no session, in its safe state. `seed` seeds the token generator
    /// (a xorshift, mixed with the clock at every `Hello`): take it from something that differs
    /// at every power-up (an ADC's noise, a hash of uninitialised RAM), so that a stale PC does
    /// not guess the next token. The token is not authentication: the line must be the rig's
    /// own.
    pub fn new(rules: RigRules, seed: u32) -> Self {
        Self {
            rules,
            rng: if seed == 0 { RNG_FALLBACK } else { seed },
            token: 0,
            last_token: 0,
            lockstep: false,
            peer: SeqCheck::new(),
            hello: (0, 0, 0),
            seq: 0,
            tick: 0,
            heard_us: 0,
            idle: false,
            safe: true,
            actuator: 0,
            answering: 0,
            force_ack: 0,
            force_verdict: Verdict::Applied,
            reply: None,
            stats: RigCounters::default(),
        }
    }

    /// Handles one packet received at `now_us`: the watchdog first, then the rules above. Its
    /// work is bounded and it never panics, whatever the packet says.
    pub fn on_packet(&mut self, p: &Packet, now_us: u32) -> Action {
        self.reply = None;
        self.poll(now_us);
        if let Body::Hello(flags) = p.body {
            return self.hello(p, flags, now_us);
        }
        let rejected = &mut self.stats.rejected;
        if self.token == 0 || p.session != self.token {
            bump(&mut rejected.foreign);
            return Action::None;
        }
        if matches!(p.body, Body::Reading(_) | Body::Ack(_)) {
            bump(&mut rejected.unexpected);
            return Action::None;
        }
        if let Err(e) = self.peer.accept(p.seq) {
            rejected.count_seq_error(e);
            return Action::None;
        }
        self.heard_us = now_us;
        let in_window = p.tick.wrapping_sub(self.tick) <= self.rules.max_ahead_ticks;
        match p.body {
            Body::Sample | Body::Force(_) | Body::Step(_) if !in_window => {
                self.stats.refused.count(Verdict::OutOfWindow);
                self.ack(p, Verdict::OutOfWindow);
                Action::Reply
            }
            Body::Sample => {
                bump(&mut self.stats.samples);
                self.tick = p.tick;
                self.answering = p.seq;
                Action::Sample { tick: p.tick }
            }
            Body::Force(asked) => {
                let verdict = self.take_force(p, asked);
                // A lockstep PC waits for the `Ack`; a real-time one cannot have it within its
                // tick at a UART's speed, and the next `Reading` confirms the force
                // (`force_ack`, `verdict`): no `Ack`, which keeps the rig's side of the line at
                // one frame a tick.
                if self.lockstep {
                    self.ack(p, verdict);
                }
                Action::Force {
                    tick: p.tick,
                    actuator: self.actuator,
                }
            }
            Body::Step(asked) => {
                self.take_force(p, asked);
                bump(&mut self.stats.samples);
                self.tick = p.tick.wrapping_add(1);
                self.answering = p.seq;
                Action::Step {
                    tick: p.tick,
                    actuator: self.actuator,
                }
            }
            Body::SafeStop => {
                bump(&mut self.stats.safe_stops);
                self.safe_stop();
                Action::SafeStop
            }
            Body::Bye => {
                bump(&mut self.stats.byes);
                self.safe_stop();
                self.token = 0;
                Action::Bye
            }
            // Taken above: a `Hello` by `hello`, the rig's own kinds as unexpected.
            Body::Hello(_) | Body::Reading(_) | Body::Ack(_) => Action::None,
        }
    }

    /// Takes the actuator value `asked` of a `Force` or `Step` for `p`'s tick: clamped to the
    /// rules, 0 in the safe state; its verdict, which the next `Reading` carries.
    fn take_force(&mut self, p: &Packet, asked: i16) -> Verdict {
        bump(&mut self.stats.forces);
        self.tick = p.tick;
        let clamped = self.rules.clamp(asked);
        let verdict = if self.safe {
            Verdict::SafeState
        } else if clamped == asked {
            Verdict::Applied
        } else {
            Verdict::Clamped
        };
        self.stats.refused.count(verdict);
        self.actuator = if self.safe { 0 } else { clamped };
        self.force_ack = p.seq;
        self.force_verdict = verdict;
        verdict
    }

    /// A `Hello` (see the type's docs).
    fn hello(&mut self, p: &Packet, flags: u8, now_us: u32) -> Action {
        let live = self.live();
        if live && self.hello == (p.seq, p.tick, flags) && self.peer.last() == Some(p.seq) {
            bump(&mut self.stats.hello_repeats);
            self.heard_us = now_us;
            self.answering = p.seq;
            return Action::Sample { tick: self.tick };
        }
        if p.tick > self.rules.max_ahead_ticks {
            self.stats.refused.count(Verdict::OutOfWindow);
            self.reply = Some(Packet {
                seq: 0,
                tick: p.tick,
                session: 0,
                body: Body::Ack(AckBody {
                    ack: p.seq,
                    verdict: Verdict::OutOfWindow,
                    actuator: 0,
                }),
            });
            return Action::Reply;
        }
        bump(&mut self.stats.sessions);
        if live {
            bump(&mut self.stats.takeovers);
        }
        // A takeover keeps a latched safe state; a session after a `Bye` or a silence (or the
        // first one) starts clear.
        self.safe = live && self.safe;
        self.token = self.next_token(now_us);
        self.lockstep = flags & LOCKSTEP != 0;
        self.peer.restart(p.seq);
        self.hello = (p.seq, p.tick, flags);
        self.seq = 0;
        self.tick = p.tick;
        self.heard_us = now_us;
        self.idle = false;
        self.actuator = 0;
        self.answering = p.seq;
        self.force_ack = 0;
        self.force_verdict = Verdict::Applied;
        Action::Opened {
            tick: p.tick,
            lockstep: self.lockstep,
        }
    }

    /// A token for a new session: never 0, never the last one drawn.
    fn next_token(&mut self, now_us: u32) -> u16 {
        self.rng ^= now_us;
        if self.rng == 0 {
            self.rng = RNG_FALLBACK;
        }
        for _ in 0..16 {
            // xorshift32 (Marsaglia 2003): never 0 from a nonzero state.
            let mut x = self.rng;
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            self.rng = x;
            let t = (x ^ (x >> 16)) as u16;
            if t != 0 && t != self.last_token {
                self.last_token = t;
                return t;
            }
        }
        // Sixteen draws in a row of 0 or the last token: step from the last one instead.
        let t = match self.last_token.wrapping_add(1) {
            0 => 1,
            t => t,
        };
        self.last_token = t;
        t
    }

    /// The session's `Ack` of request `p` with `verdict` and the actuator in effect.
    fn ack(&mut self, p: &Packet, verdict: Verdict) {
        let seq = self.next_seq();
        self.reply = Some(Packet {
            seq,
            tick: p.tick,
            session: self.token,
            body: Body::Ack(AckBody {
                ack: p.seq,
                verdict,
                actuator: self.actuator,
            }),
        });
    }

    fn next_seq(&mut self) -> u16 {
        let s = self.seq;
        self.seq = s.wrapping_add(1);
        s
    }

    /// Counts a frame from the line that is not a packet.
    pub fn on_frame_error(&mut self, e: FrameError) {
        self.stats.rejected.count_frame_error(e);
    }

    /// The silence watchdog: `true` when a real-time session has just gone idle (no packet
    /// accepted for longer than the idle timeout); the firmware then zeroes the actuator and
    /// enters its safe state. Call it often (every loop), and at least every 2^31 us; a
    /// lockstep session never goes idle.
    pub fn poll(&mut self, now_us: u32) -> bool {
        // Signed: a `now_us` a little before the last packet's (a stamp taken earlier) is no
        // silence.
        let silent = now_us.wrapping_sub(self.heard_us).cast_signed();
        let timeout = self.rules.idle_timeout_us.min(HALF).cast_signed();
        if self.token != 0 && !self.lockstep && !self.idle && silent > timeout {
            self.idle = true;
            bump(&mut self.stats.idle_stops);
            self.safe_stop();
            return true;
        }
        false
    }

    /// The rig's own stop (an emergency stop, an amplifier fault, a shutdown): the actuator 0
    /// and the safe state, latched like a `SafeStop` (until a session after this one ended).
    /// Call it again while its cause lasts (a pressed emergency stop), since a new session
    /// clears the latch; report the cause in the `Reading`'s faults too.
    pub fn safe_stop(&mut self) {
        self.safe = true;
        self.actuator = 0;
    }

    /// The `Reading` answering the last `Hello` or `Sample`, with the session's token, the
    /// rig's next `seq`, and the last `Force`'s `seq` and verdict. `valid` bits above 3 and
    /// fault bits the rig may not send are dropped, and `SAFE_STATE` is added in the safe
    /// state, so the `Reading` always decodes. `actuator` is the value in effect at the sample
    /// (as the firmware measures it; [`actuator`](Self::actuator) is what the session set).
    pub fn reading(
        &mut self,
        tick: u32,
        rig_us: u32,
        valid: u8,
        faults: u8,
        counts: [i32; 4],
        actuator: i16,
    ) -> Packet {
        let safe = if self.safe { SAFE_STATE } else { 0 };
        Packet {
            seq: self.next_seq(),
            tick,
            session: self.token,
            body: Body::Reading(ReadingBody {
                ack: self.answering,
                rig_us,
                valid: valid & VALID_ALL,
                faults: (faults & RIG_FAULTS) | safe,
                counts,
                actuator,
                force_ack: self.force_ack,
                verdict: self.force_verdict,
            }),
        }
    }

    /// The `Ack` or refusal prepared by the last [`on_packet`](Self::on_packet) (after
    /// [`Action::Force`] and [`Action::Reply`]), to send.
    pub fn reply(&self) -> Option<Packet> {
        self.reply
    }

    /// What it counted so far.
    pub fn stats(&self) -> &RigCounters {
        &self.stats
    }

    /// Whether the rig is in its safe state (actuator 0, latched): before any session, after a
    /// `SafeStop`, a `Bye`, the watchdog or [`safe_stop`](Self::safe_stop), until a `Hello`
    /// opens a session after one that ended.
    pub fn safe(&self) -> bool {
        self.safe
    }

    /// Whether a session is live: opened, not ended by `Bye`, not gone idle.
    pub fn live(&self) -> bool {
        self.token != 0 && !self.idle
    }

    /// The rig's tick: the last one a `Hello`, `Sample` or `Force` was taken for.
    pub fn tick(&self) -> u32 {
        self.tick
    }

    /// The session's token (0: no session).
    pub fn token(&self) -> u16 {
        self.token
    }

    /// The actuator value in effect, as the session set it.
    pub fn actuator(&self) -> i16 {
        self.actuator
    }

    /// The rules.
    pub fn rules(&self) -> &RigRules {
        &self.rules
    }
}
