//! The compact serial protocol, version [`VERSION`], that the PC driver, the rig emulator and
//! a rig's microcontroller firmware share: the packet codec ([`Packet`]), the framing
//! ([`Packet::encode_frame`], [`Deframer`]) and the session rules ([`RigSession`] on the rig,
//! [`PcSession`] on the PC).
//!
//! `#![no_std]`, no allocation, no `unsafe`, no panics on any input; it depends on `crc32fast`
//! and `cobs` (both without `std`) and on nothing of the workspace, so a firmware crate can
//! take it as it is. The UDP protocol (version 2, `rig::wire`) has the same shape with wider
//! fields; this one is what a UART carries at 1 kHz.
//!
//! # Packets
//!
//! Everything is little-endian:
//!
//! ```text
//! offset size field
//!  0      1   version (3)
//!  1      1   kind (see Kind)
//!  2      2   seq: u16, the sender's packet counter (+1 per packet, wrapping)
//!  4      4   tick: u32, the plant tick the packet is about
//!  8      2   session: u16, the session's token (drawn by the rig at Hello; 0 in a Hello and
//!             in a refusal to a PC outside the session)
//! 10      n   body (by kind, below)
//! 10+n    4   CRC-32/ISO-HDLC (the zlib/Ethernet CRC) of bytes 0..10+n
//! ```
//!
//! | kind | direction | body | bytes |
//! | --- | --- | --- | --- |
//! | 1 `Hello` | PC -> rig | `flags: u8` (bit 0 [`LOCKSTEP`]) | 15 |
//! | 2 `Sample` | PC -> rig | - | 14 |
//! | 3 `Force` | PC -> rig | `actuator: i16` (the actuator's own unit: a PWM duty or current setpoint count, as the rig's calibration defines) | 16 |
//! | 4 `SafeStop` | PC -> rig | - | 14 |
//! | 5 `Reading` | rig -> PC | [`ReadingBody`]: `ack: u16, rig_us: u32, valid: u8, faults: u8, counts: [i32; 4], actuator: i16, force_ack: u16, verdict: u8` (29 bytes) | 43 |
//! | 6 `Ack` | rig -> PC | [`AckBody`]: `ack: u16, verdict: u8, actuator: i16` (5 bytes) | 19 |
//! | 7 `Bye` | PC -> rig | - | 14 |
//! | 8 `Step` | PC -> rig | `actuator: i16`: a `Force` for the packet's tick and the `Sample` of the next tick in one, answered by the `Reading` of tick + 1 | 16 |
//!
//! A `Reading` also confirms the last `Force` (`force_ack`, `verdict`): a `Force` is answered
//! with an `Ack` in a lockstep session only, where the PC waits for every answer; a real-time PC
//! cannot have it within its tick at a UART's speed, and learns at the next tick's `Reading` what
//! the rig applied. (A refused request is always answered with an `Ack`.)
//! [`Verdict`]s: 0 `Applied`, 1 `Clamped`, 3 `OutOfWindow`, 4 `Busy`, 5 `SafeState` (2 was
//! `NonFinite` in version 2; an i16 is always finite, so 2 is reserved and malformed).
//!
//! [`Packet::decode`] checks, in order: shorter than a header and a CRC (`Truncated`), the
//! version (`WrongVersion`), the kind (`Malformed`), the kind's length (`Truncated`, or
//! `Malformed` if longer), the CRC (`BadChecksum`), then an unknown verdict or a `Reading`'s
//! undefined `valid` or `faults` bits (`Malformed`, naming which).
//!
//! # Frames
//!
//! Each packet travels as COBS(packet bytes) then one 0x00 ([`Packet::encode_frame`]), at most
//! [`MAX_FRAME`] (45) bytes. A [`Deframer`] takes the line byte by byte and resynchronises at
//! every 0x00: a corrupted frame costs that frame (and, if its delimiter was hit, the next),
//! never more, and the CRC keeps a corrupted one from being taken.
//!
//! Every frame is its packet plus 2 bytes (one COBS code byte, since no packet reaches 254
//! bytes, and the delimiter): `Hello` 17, `Sample` 16, `Force` 18, `SafeStop` and `Bye` 16,
//! `Reading` 45, `Ack` 21, `Step` 18. A read asked for at its tick's release is a `Sample` there
//! and a `Reading` back, 61 bytes one after the other: 662 us of a 1 ms tick at 921 600 baud
//! (92 160 bytes/s, 92.16 bytes a tick each way) on the line alone, before any host's latency.
//! So a real-time PC asks for tick k's reading with tick k-1's force, in one `Step`: the rig
//! samples when the `Step` arrives (before tick k's release, by the rest of tick k-1; `rig_us`
//! stamps it), and its `Reading` is on the line while tick k-1 ends. A real-time tick is then a
//! `Step` to the rig (18 bytes, 20 % of the line) and a `Reading` back (45 bytes, 49 %: a
//! margin of 47 bytes a tick); a lockstep tick is a `Sample` and a `Force` (34 bytes) and a
//! `Reading` and an `Ack` (66 bytes, 72 %).
//!
//! # Sessions
//!
//! [`RigSession`] holds the rig's rules (its docs have them all): the token, the sequence
//! check ([`SeqCheck`], serial-number arithmetic on the wrapping u16), the tick window, the
//! actuator clamp, the latched safe state, the silence watchdog, and what a `Hello` does on a
//! line with one peer. [`PcSession`] numbers the PC's requests and checks the rig's answers.
//!
//! # A rig's main loop
//!
//! The firmware's side in a few lines (the UART, the clock, the sensors and the actuator are
//! the firmware's own):
//!
//! ```no_run
//! use rigwire::{Action, Deframer, MAX_FRAME, Packet, RigRules, RigSession, VALID_ALL};
//! # fn uart_read() -> Option<u8> { None }
//! # fn uart_write(_: &[u8]) {}
//! # fn micros() -> u32 { 0 }
//! # fn sensors() -> [i32; 4] { [0; 4] }
//! # fn set_actuator(_: i16) {}
//! # fn set_safe_state(_: bool) {}
//! fn send(p: &Packet) {
//!     let mut frame = [0; MAX_FRAME];
//!     let n = p.encode_frame(&mut frame);
//!     uart_write(&frame[..n]);
//! }
//!
//! let rules = RigRules {
//!     max_ahead_ticks: 1000,
//!     idle_timeout_us: 1_000_000,
//!     actuator_min: -800,
//!     actuator_max: 800,
//! };
//! rules.check().expect("the rig's rules");
//! let mut rig = RigSession::new(rules, 0x2f6b_91c3 /* e.g. from ADC noise */);
//! let mut rx = Deframer::new();
//! loop {
//!     let now = micros();
//!     rig.poll(now); // the silence watchdog: the safe state when the PC went quiet
//!     if let Some(byte) = uart_read() {
//!         match rx.push(byte) {
//!             None => {}
//!             Some(Err(e)) => rig.on_frame_error(e),
//!             Some(Ok(p)) => match rig.on_packet(&p, now) {
//!                 Action::Opened { tick, .. } | Action::Sample { tick } => {
//!                     let counts = sensors();
//!                     send(&rig.reading(tick, micros(), VALID_ALL, 0, counts, rig.actuator()));
//!                 }
//!                 Action::Step { tick, actuator } => {
//!                     set_actuator(actuator); // the force first, then the next tick's sample
//!                     let counts = sensors();
//!                     send(&rig.reading(tick + 1, micros(), VALID_ALL, 0, counts, actuator));
//!                 }
//!                 Action::Force { .. } | Action::Reply => {
//!                     if let Some(answer) = rig.reply() {
//!                         send(&answer);
//!                     }
//!                 }
//!                 Action::SafeStop | Action::Bye | Action::None => {}
//!             },
//!         }
//!     }
//!     // The session is the one source of the actuator value and the safe state.
//!     set_actuator(rig.actuator());
//!     set_safe_state(rig.safe());
//! }
//! ```
#![no_std]

mod counters;
mod frame;
mod packet;
mod pc;
mod rig;
mod seq;

pub use counters::{Refusals, Rejections, RigCounters};
pub use frame::{Deframer, FrameError};
pub use packet::{
    AMPLIFIER, AckBody, Body, CRC, DecodeError, EMERGENCY_STOP, HEADER, Kind, LINK_LOST, LOCKSTEP,
    MAX_FRAME, MAX_PACKET, Packet, RIG_FAULTS, ReadingBody, SAFE_STATE, SENSOR, VALID_ALL, VERSION,
    Verdict,
};
pub use pc::{Answer, PcReject, PcSession};
pub use rig::{Action, RigRules, RigSession};
pub use seq::{SeqCheck, SeqError, is_newer};

#[cfg(test)]
mod tests {
    /// The crate's charter: it builds for a microcontroller, so its only dependencies are
    /// these two, each without its default (`std`) features. (`.ci/run` checks the resolved
    /// features too.)
    #[test]
    fn depends_on_crc32fast_and_cobs_only_without_std() {
        let manifest = include_str!("../Cargo.toml");
        let section = manifest
            .split("\n[")
            .find(|s| s.starts_with("dependencies]"))
            .expect("a [dependencies] section");
        let mut names = [""; 2];
        let mut n = 0;
        for line in section.lines().skip(1) {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let name = line.split('=').next().unwrap_or_default().trim();
            assert!(
                n < names.len() && ["crc32fast", "cobs"].contains(&name),
                "rigwire depends on {name}: only crc32fast and cobs may be (no_std, no alloc)"
            );
            assert!(
                line.contains("default-features = false"),
                "{name} must be taken without its default (std) features"
            );
            names[n] = name;
            n += 1;
        }
        assert_eq!(n, 2, "both crc32fast and cobs");
    }
}
