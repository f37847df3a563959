//! Conversions between `common`'s loop types and the payloads, and the link depths every
//! process agrees on, so that no binary fills a payload field by hand.
//!
//! | from | to | what the caller adds |
//! | --- | --- | --- |
//! | [`Measured`] | [`Measurement`] ([`Measurement::from_measured`]) | the publish stamp |
//! | [`Measurement`] | [`Measured`] (`From`) | nothing (the stamp is dropped) |
//! | [`ForceCommand`] | [`Command`] (`From`) | nothing (`missed` = [`ForceCommand::MISSED`]) |
//! | [`Output`] | [`ForceCommand`] ([`ForceCommand::from_output`]) | stamps and flags |
//! | [`Output`] | [`Telemetry`] ([`Telemetry::from_output`]) | sequence numbers, execution time |
//! | [`TickRecord`] | [`PlantTruth`] ([`PlantTruth::from_record`]) | the wall-clock [`TruthTiming`] |
//! | [`PlantTruth`] | [`TickRecord`] (`From`) | nothing |
//!
//! Every `f64` is copied bit for bit, which is what keeps a lockstep run across processes
//! bit-identical to `common::sim::simulate`.
//!
//! # Depths
//!
//! iceoryx2 lets a port open an existing service when it asks for *at most* the depth (buffer
//! and history) the service was created with. The monitor opens every data service first, with
//! [`MONITOR_DEPTH`]; the plant and the controller open them afterwards with [`PEER_DEPTH`],
//! which is accepted. Without a monitor the first of plant and controller creates each service
//! with [`PEER_DEPTH`], and a monitor that attaches later with [`MONITOR_DEPTH`] is refused
//! ([`LinkError::IncompatibleSettings`](crate::LinkError::IncompatibleSettings)): the monitor
//! must open first, as the start-up handshake says. The events service uses [`EVENT_DEPTH`]
//! everywhere. The options per clock are in [`crate::protocol::Clock`].

use common::control::Output;
use common::rig::RawReading;
use common::sim::{Command, Measured, TickRecord};

use crate::msg::{ForceCommand, Measurement, NO_COMMAND, PlantTruth, Telemetry};
use crate::transport::LinkOptions;

/// Subscriber depth of the plant and the controller on the data links [samples].
pub const PEER_DEPTH: usize = 64;
/// Subscriber depth of the monitor on the data links [samples]: 4 s at 1 kHz.
pub const MONITOR_DEPTH: usize = 4096;
/// Depth of the events service, for every process [samples].
pub const EVENT_DEPTH: usize = 64;
/// Options of the events service, for every process: [`EVENT_DEPTH`], `Block`.
pub const EVENT_OPTIONS: LinkOptions = LinkOptions::block(EVENT_DEPTH);

impl Measurement {
    /// The payload of `m`, published at `stamp_ns` (the sender's `CLOCK_MONOTONIC`).
    pub fn from_measured(m: &Measured, stamp_ns: u64) -> Self {
        Self {
            seq: m.seq,
            t_ns: m.t_ns,
            stamp_ns,
            x: m.x,
            valid: m.valid,
            skipped: Measurement::skipped_of(m.skipped),
            skipped_total: m.skipped_total,
        }
    }
}

impl From<&Measurement> for Measured {
    fn from(m: &Measurement) -> Self {
        Self {
            seq: m.seq,
            t_ns: m.t_ns,
            x: m.x,
            valid: m.valid,
            skipped: u64::from(m.skipped),
            skipped_total: m.skipped_total,
        }
    }
}

impl From<&ForceCommand> for Command {
    fn from(c: &ForceCommand) -> Self {
        Self {
            answers: c.answers_seq,
            u: c.u,
            missed: c.flags & ForceCommand::MISSED != 0,
        }
    }
}

impl ForceCommand {
    /// Command number `seq` carrying `out`'s force, answering `m`. The stamps and flags are 0;
    /// the caller sets `recv_stamp_ns`, `send_stamp_ns` and `flags`.
    pub fn from_output(out: &Output, seq: u64, m: &Measured) -> Self {
        Self {
            seq,
            answers_seq: m.seq,
            t_ns: m.t_ns,
            u: out.u,
            u_unsat: out.u_unsat,
            recv_stamp_ns: 0,
            send_stamp_ns: 0,
            flags: 0,
            _pad: 0,
        }
    }
}

impl Telemetry {
    /// Telemetry number `seq` (that of the command of the same step) for the measurement
    /// `answers_seq` sensed at plant time `t_ns`; `exec_ns` is the controller's execution time.
    pub fn from_output(out: &Output, seq: u64, answers_seq: u64, t_ns: u64, exec_ns: u64) -> Self {
        let tel = &out.telemetry;
        Self {
            seq,
            answers_seq,
            t_ns,
            s1: tel.s1,
            s2: tel.s2,
            sigma1: tel.sigma1,
            sigma2: tel.sigma2,
            s_total: tel.s_total,
            n1_hat: tel.n1_hat,
            n2_hat: tel.n2_hat,
            x_hat: tel.x_hat,
            ueq: tel.ueq,
            usw: tel.usw,
            u: out.u,
            u_unsat: out.u_unsat,
            guard_active: u32::from(tel.guard_active),
            _pad: 0,
            exec_ns,
        }
    }
}

/// The wall-clock part of a [`PlantTruth`], which a [`TickRecord`] (plant time only) lacks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TruthTiming {
    /// Sender's `CLOCK_MONOTONIC` at publish [ns].
    pub stamp_ns: u64,
    /// Age of the applied force [ns].
    pub u_age_ns: u64,
    /// How late the tick was released [ns]; 0 in lockstep.
    pub tick_lateness_ns: u64,
    /// Measurement -> command round trip of the fresh command of this tick [ns]; 0 if none.
    pub round_trip_ns: u64,
    /// That command's segments (`late_release_ns` unused: the truth has the tick's lateness);
    /// all 0 if none.
    pub segments: common::round_trip::Segments,
    /// Missed cycles attributed so far, per cause; 0 in lockstep.
    pub missed_by_cause: common::round_trip::MissCounts,
}

impl PlantTruth {
    /// The truth of tick `r`, with its wall-clock timing.
    pub fn from_record(r: &TickRecord, timing: TruthTiming) -> Self {
        let raw = r.raw.unwrap_or_default();
        Self {
            seq: r.tick,
            t_ns: r.t_ns,
            stamp_ns: timing.stamp_ns,
            x: r.x,
            sensed: r.sensed.x,
            valid: r.sensed.valid,
            flags: (if r.stalled { PlantTruth::STALLED } else { 0 })
                | (if r.u_unreported {
                    PlantTruth::FORCE_UNREPORTED
                } else {
                    0
                })
                | (if r.tripped { PlantTruth::TRIPPED } else { 0 })
                | (if r.raw.is_some() { PlantTruth::RAW } else { 0 }),
            n1: r.n1,
            n2: r.n2,
            u_applied: r.u_applied,
            u_age_ns: timing.u_age_ns,
            command_seq: r.command_seq.unwrap_or(NO_COMMAND),
            missed_cycles: r.missed_cycles,
            tick_lateness_ns: timing.tick_lateness_ns,
            round_trip_ns: timing.round_trip_ns,
            wake_ns: timing.segments.wake_ns,
            compute_ns: timing.segments.compute_ns,
            delivery_ns: timing.segments.delivery_ns,
            network_ns: timing.segments.network_ns,
            missed_by_cause: timing.missed_by_cause,
            raw_counts: raw.counts,
            raw_actuator: raw.actuator,
            raw_rig_us: raw.rig_us,
            raw_valid: u32::from(raw.valid),
            _pad: 0,
        }
    }
}

/// Back from the wire, e.g. to score recorded truth with `common::sim::Scorer`. `age_ticks` is
/// 0 (the payload carries the age in nanoseconds only).
impl From<&PlantTruth> for TickRecord {
    fn from(t: &PlantTruth) -> Self {
        Self {
            tick: t.seq,
            t_ns: t.t_ns,
            x: t.x,
            n1: t.n1,
            n2: t.n2,
            sensed: Measured {
                seq: t.seq,
                t_ns: t.t_ns,
                x: t.sensed,
                valid: t.valid,
                skipped: 0,
                skipped_total: 0,
            },
            u_applied: t.u_applied,
            u_unreported: t.force_unreported(),
            command_seq: (t.command_seq != NO_COMMAND).then_some(t.command_seq),
            age_ticks: 0,
            missed_cycles: t.missed_cycles,
            stalled: t.stalled(),
            tripped: t.tripped(),
            raw: t.has_raw().then_some(RawReading {
                counts: t.raw_counts,
                // Only bits 0-3 are ever set (one per count).
                valid: (t.raw_valid & 0xff) as u8,
                actuator: t.raw_actuator,
                rig_us: t.raw_rig_us,
            }),
        }
    }
}

#[cfg(test)]
// Values are copied, never computed: exact comparison is the point.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::{Link, LinkError, Rx, ServiceNames, fresh_run_id};
    use common::control::Telemetry as CtrlTelemetry;
    use std::time::{Duration, Instant};

    fn measured() -> Measured {
        Measured {
            seq: 7,
            t_ns: 7_000_000,
            x: [0.1, -0.2, 0.3, f64::MIN_POSITIVE],
            valid: 0b1011,
            skipped: 3,
            skipped_total: 12,
        }
    }

    #[test]
    fn measurement_round_trips_bit_for_bit() {
        let m = measured();
        let wire = Measurement::from_measured(&m, 42);
        assert_eq!(wire.stamp_ns, 42);
        assert_eq!(Measured::from(&wire), m);
    }

    #[test]
    fn command_honours_the_missed_flag() {
        let mut c = ForceCommand {
            seq: 3,
            answers_seq: 9,
            u: -1.5,
            ..ForceCommand::default()
        };
        let plain = Command::from(&c);
        assert_eq!((plain.answers, plain.u, plain.missed), (9, -1.5, false));
        c.flags = ForceCommand::MISSED;
        assert!(Command::from(&c).missed);
    }

    #[test]
    fn output_becomes_command_and_telemetry() {
        let out = Output {
            u: 30.0,
            u_unsat: 31.25,
            telemetry: CtrlTelemetry {
                s1: 1.0,
                s2: 2.0,
                sigma1: 3.0,
                sigma2: 4.0,
                s_total: 5.0,
                n1_hat: 6.0,
                n2_hat: 7.0,
                x_hat: [8.0, 9.0, 10.0, 11.0],
                ueq: 12.0,
                usw: 13.0,
                guard_active: true,
            },
        };
        let c = ForceCommand::from_output(&out, 2, &measured());
        assert_eq!((c.seq, c.answers_seq, c.t_ns), (2, 7, 7_000_000));
        assert_eq!((c.u, c.u_unsat, c.flags), (30.0, 31.25, 0));
        let t = Telemetry::from_output(&out, 2, 7, 7_000_000, 900);
        assert_eq!(
            (t.seq, t.answers_seq, t.t_ns, t.exec_ns),
            (2, 7, 7_000_000, 900)
        );
        assert_eq!(
            [t.s1, t.s2, t.sigma1, t.sigma2, t.s_total],
            [1.0, 2.0, 3.0, 4.0, 5.0]
        );
        assert_eq!((t.n1_hat, t.n2_hat, t.ueq, t.usw), (6.0, 7.0, 12.0, 13.0));
        assert_eq!(t.x_hat, [8.0, 9.0, 10.0, 11.0]);
        assert_eq!((t.u, t.u_unsat, t.guard_active), (30.0, 31.25, 1));
    }

    #[test]
    fn truth_carries_the_record_and_the_timing() {
        let r = TickRecord {
            tick: 7,
            t_ns: 7_000_000,
            x: [1.0, 2.0, 3.0, 4.0],
            n1: 0.5,
            n2: -0.5,
            // The truth does not carry the skipped count (the measurement does).
            sensed: Measured {
                skipped: 0,
                skipped_total: 0,
                ..measured()
            },
            u_applied: 2.5,
            u_unreported: false,
            command_seq: Some(6),
            age_ticks: 1,
            missed_cycles: 3,
            stalled: false,
            tripped: false,
            raw: None,
        };
        let timing = TruthTiming {
            stamp_ns: 11,
            u_age_ns: 12,
            tick_lateness_ns: 13,
            round_trip_ns: 14,
            segments: common::round_trip::Segments {
                late_release_ns: 99,
                wake_ns: 15,
                compute_ns: 16,
                delivery_ns: 17,
                network_ns: 18,
            },
            missed_by_cause: [0, 1, 0, 0, 3, 2],
        };
        let t = PlantTruth::from_record(&r, timing);
        assert_eq!(
            (t.wake_ns, t.compute_ns, t.delivery_ns, t.network_ns),
            (15, 16, 17, 18)
        );
        assert_eq!(t.missed_by_cause, [0, 1, 0, 0, 3, 2]);
        assert_eq!((t.seq, t.t_ns, t.stamp_ns), (7, 7_000_000, 11));
        assert_eq!((t.x, t.sensed, t.valid), (r.x, r.sensed.x, 0b1011));
        assert_eq!((t.n1, t.n2, t.u_applied), (0.5, -0.5, 2.5));
        assert_eq!((t.command_seq, t.missed_cycles), (6, 3));
        assert_eq!(
            (t.u_age_ns, t.tick_lateness_ns, t.round_trip_ns),
            (12, 13, 14)
        );
        let none = PlantTruth::from_record(
            &TickRecord {
                command_seq: None,
                ..r
            },
            timing,
        );
        assert_eq!(none.command_seq, NO_COMMAND);

        let back = TickRecord::from(&t);
        assert_eq!(back, TickRecord { age_ticks: 0, ..r });
        assert_eq!(TickRecord::from(&none).command_seq, None);
        let stalled = PlantTruth::from_record(&TickRecord { stalled: true, ..r }, timing);
        assert_eq!((t.flags, stalled.flags), (0, PlantTruth::STALLED));
        assert!(TickRecord::from(&stalled).stalled);
        let tripped = PlantTruth::from_record(&TickRecord { tripped: true, ..r }, timing);
        assert_eq!(tripped.flags, PlantTruth::TRIPPED);
        assert!(TickRecord::from(&tripped).tripped && !TickRecord::from(&t).tripped);
        let unreported = PlantTruth::from_record(
            &TickRecord {
                u_unreported: true,
                ..r
            },
            timing,
        );
        assert_eq!(unreported.flags, PlantTruth::FORCE_UNREPORTED);
        assert!(TickRecord::from(&unreported).u_unreported);
        assert_eq!((t.raw_counts, t.raw_actuator, t.raw_valid), ([0; 4], 0, 0));
        let raw = RawReading {
            counts: [-123_456, 7, i32::MAX, i32::MIN],
            valid: 0b1101,
            actuator: -512,
            rig_us: u32::MAX,
        };
        let counted = PlantTruth::from_record(
            &TickRecord {
                raw: Some(raw),
                ..r
            },
            timing,
        );
        assert_eq!(counted.flags, PlantTruth::RAW);
        assert_eq!(counted.raw_counts, raw.counts);
        assert_eq!(
            (counted.raw_actuator, counted.raw_rig_us, counted.raw_valid),
            (-512, u32::MAX, 0b1101)
        );
        assert_eq!(TickRecord::from(&counted).raw, Some(raw));
    }

    fn recv_patiently(rx: &mut Rx<Measurement>) -> Option<Measurement> {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            if let Some(m) = rx.try_recv().unwrap() {
                return Some(m);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }

    #[test]
    fn peers_open_with_their_depth_after_the_monitor_but_not_before() {
        use crate::LinkOptions;
        let link = Link::open("convert-depths").unwrap();
        for overflow in [crate::Overflow::Block, crate::Overflow::Overwrite] {
            let names = ServiceNames::new(&format!("{}-depths", fresh_run_id())).unwrap();
            let monitor = LinkOptions {
                depth: MONITOR_DEPTH,
                overflow,
                history: true,
            };
            let peer = LinkOptions {
                depth: PEER_DEPTH,
                overflow,
                history: true,
            };
            let mut mon = link
                .subscriber::<Measurement>(names.measurement(), monitor)
                .unwrap();
            let mut sub = link
                .subscriber::<Measurement>(names.measurement(), peer)
                .unwrap();
            let mut tx = link
                .publisher::<Measurement>(names.measurement(), peer)
                .unwrap();
            tx.send(&Measurement::from_measured(&measured(), 1))
                .unwrap();
            assert_eq!(recv_patiently(&mut sub).map(|m| m.seq), Some(7));
            assert_eq!(recv_patiently(&mut mon).map(|m| m.seq), Some(7));

            // The other order: a peer creates the service, a deeper monitor is refused.
            let late = link.subscriber::<Measurement>(names.truth(), peer).unwrap();
            let err = link
                .subscriber::<Measurement>(names.truth(), monitor)
                .unwrap_err();
            assert!(
                matches!(err, LinkError::IncompatibleSettings { .. }),
                "{err}"
            );
            drop(late);
        }
    }
}
