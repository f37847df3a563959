//! The wire over loopback: every malformed, truncated, wrongly versioned, corrupted,
//! duplicated, out-of-order, foreign or unasked-for packet is counted and refused, never
//! applied, on both ends; the rig's own rules hold whatever a peer sends (one session at a
//! time, forces checked, a bounded tick window, bounded work per packet); and a lost link trips
//! the supervisor.

// Forces and readings are copied bit for bit: exact comparison is the point.
#![allow(clippy::float_cmp)]

use common::control::ControllerKind;
use common::rig::{Reading, Rig, RigFaults};
use common::safety::TripRule;
use common::scenario::Scenario;
use common::sim::{Command, PlantLoop, Timebase};
use rig::emulator::{Emulator, Rules};
use rig::wire::{AckBody, Body, Packet, ReadingBody, TRUTH, Verdict};
use rig::{Pacing, UdpConfig, UdpRig};
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

fn at_rest() -> Scenario {
    let mut s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
    s.initial_state = [0.0; 4];
    s
}

fn rules(idle_timeout: Duration) -> Rules {
    Rules {
        idle_timeout,
        ..Rules::default()
    }
}

fn emulator(rules: Rules) -> Emulator {
    Emulator::bind("127.0.0.1:0".parse().unwrap(), &at_rest(), rules).unwrap()
}

fn packet(seq: u32, tick: u64, session: u32, body: Body) -> Vec<u8> {
    Packet {
        seq,
        tick,
        session,
        body,
    }
    .to_bytes()
}

fn decode(reply: Option<&[u8]>) -> Packet {
    Packet::decode(reply.expect("an answer")).unwrap()
}

fn reading_of(reply: Option<&[u8]>) -> ReadingBody {
    match decode(reply).body {
        Body::Reading(r) => r,
        b => panic!("not a reading: {b:?}"),
    }
}

fn force_of(reply: Option<&[u8]>) -> f64 {
    reading_of(reply).reading.force
}

fn ack_of(reply: Option<&[u8]>) -> AckBody {
    match decode(reply).body {
        Body::Ack(a) => a,
        b => panic!("not an ack: {b:?}"),
    }
}

/// Opens a session from `pc` (`flags`: `Hello` flags) and returns its token.
fn hello(e: &mut Emulator, pc: SocketAddr, flags: u32) -> u32 {
    let p = decode(e.handle(&packet(0, 0, 0, Body::Hello(flags)), pc));
    assert!(matches!(p.body, Body::Reading(_)), "{p:?}");
    assert_ne!(p.session, 0);
    p.session
}

fn finite(r: &ReadingBody) -> bool {
    r.reading.x.iter().all(|v| v.is_finite())
}

#[test]
fn the_emulator_counts_and_refuses_bad_packets_and_never_applies_them() {
    let pc: SocketAddr = "127.0.0.1:40000".parse().unwrap();
    let stranger: SocketAddr = "127.0.0.1:40001".parse().unwrap();
    let mut e = emulator(rules(Duration::from_secs(5)));
    let token = hello(&mut e, pc, 0);

    let good = packet(2, 0, token, Body::Force(9.0));
    let mut corrupt = good.clone();
    corrupt[24] ^= 0x01;
    let mut version = good.clone();
    version[2] = 7;
    let mut kind = good.clone();
    kind[3] = 42;
    for bad in [
        &corrupt[..],
        &good[..good.len() - 1],
        &good[..7],
        &version[..],
        &kind[..],
    ] {
        assert!(e.handle(bad, pc).is_none());
    }
    // The right packet from someone else, or from the right address without the token, is
    // not the session's.
    assert!(e.handle(&good, stranger).is_none());
    assert!(
        e.handle(&packet(2, 0, token ^ 1, Body::Force(9.0)), pc)
            .is_none()
    );
    assert_eq!(
        force_of(e.handle(&packet(3, 1, token, Body::Sample), pc)),
        0.0
    );

    // Now a good force, then its duplicate and an older one, each with another value.
    let a = ack_of(e.handle(&packet(4, 1, token, Body::Force(1.0)), pc));
    assert_eq!((a.ack, a.verdict, a.force), (4, Verdict::Applied, 1.0));
    assert!(
        e.handle(&packet(4, 1, token, Body::Force(9.0)), pc)
            .is_none()
    );
    assert!(
        e.handle(&packet(2, 1, token, Body::Force(9.0)), pc)
            .is_none()
    );
    assert_eq!(
        force_of(e.handle(&packet(5, 2, token, Body::Sample), pc)),
        1.0
    );
    // An old sample is not answered either.
    assert!(e.handle(&packet(1, 2, token, Body::Sample), pc).is_none());

    let r = e.stats().rejected;
    assert_eq!(
        (r.bad_checksum, r.truncated, r.wrong_version, r.malformed),
        (1, 2, 1, 1),
        "{r:?}"
    );
    assert_eq!(
        (r.foreign, r.unexpected, r.duplicate, r.out_of_order),
        (2, 0, 1, 2),
        "{r:?}"
    );
    assert_eq!((e.stats().forces, e.stats().samples), (1, 2));
}

/// The takeover: a `Hello` from another socket while a session is live took the
/// session over and cleared its latched safe stop, and that socket's forces were applied.
#[test]
fn a_second_pc_cannot_take_over_a_live_session_and_the_first_keeps_its_safe_stop() {
    let pc: SocketAddr = "127.0.0.1:40010".parse().unwrap();
    let other: SocketAddr = "127.0.0.1:40011".parse().unwrap();
    let mut e = emulator(rules(Duration::from_secs(60)));
    let token = hello(&mut e, pc, 0);
    ack_of(e.handle(&packet(1, 0, token, Body::Force(3.0)), pc));
    assert!(e.handle(&packet(2, 0, token, Body::SafeStop), pc).is_none());

    // The other PC's Hello is refused, to it alone: no token, no force.
    let refusal = decode(e.handle(&packet(0, 0, 0, Body::Hello(0)), other));
    assert_eq!(
        refusal.session, 0,
        "the live session's token is not given away"
    );
    let Body::Ack(a) = refusal.body else {
        panic!("{refusal:?}")
    };
    assert_eq!((a.ack, a.verdict), (0, Verdict::Busy));
    assert!(a.force.is_nan());
    // Its forces, with no token, a guessed one or even the session's, are not applied.
    for (seq, session) in [(1, 0), (2, 12345), (3, token)] {
        assert!(
            e.handle(&packet(seq, 0, session, Body::Force(20.0)), other)
                .is_none()
        );
    }
    // The first session goes on, its safe stop latched.
    let r = reading_of(e.handle(&packet(3, 1, token, Body::Sample), pc));
    assert_eq!((r.reading.force, r.faults), (0.0, RigFaults::SAFE_STATE));
    // Its own PC's Hello again (a lost answer) resets nothing either.
    let again = decode(e.handle(&packet(4, 1, 0, Body::Hello(0)), pc));
    let Body::Reading(r) = again.body else {
        panic!("{again:?}")
    };
    assert_eq!((again.session, r.faults), (token, RigFaults::SAFE_STATE));
    let st = e.stats();
    assert_eq!(
        (st.sessions, st.refused.busy, st.rejected.foreign),
        (1, 1, 3)
    );
}

#[test]
fn a_real_time_session_silent_for_the_idle_timeout_is_replaced_by_another_pcs_but_a_lockstep_one_is_not()
 {
    let pc: SocketAddr = "127.0.0.1:40012".parse().unwrap();
    let other: SocketAddr = "127.0.0.1:40013".parse().unwrap();
    for (flags, replaced) in [(0, true), (rig::wire::LOCKSTEP, false)] {
        let mut e = emulator(rules(Duration::from_millis(5)));
        let token = hello(&mut e, pc, flags);
        std::thread::sleep(Duration::from_millis(50));
        e.check_idle();
        let p = decode(e.handle(&packet(0, 0, 0, Body::Hello(0)), other));
        assert_eq!(
            matches!(p.body, Body::Reading(_)),
            replaced,
            "flags {flags}: {p:?}"
        );
        assert_eq!(e.stats().sessions, 1 + u64::from(replaced));
        // The first PC's packets are then another session's.
        let answered = e.handle(&packet(1, 0, token, Body::Sample), pc).is_some();
        assert_eq!(answered, !replaced, "flags {flags}");
    }
}

#[test]
fn a_safe_stop_latches_zero_force_in_the_emulator_until_the_session_ends() {
    let pc: SocketAddr = "127.0.0.1:40002".parse().unwrap();
    let mut e = emulator(rules(Duration::from_secs(5)));
    let token = hello(&mut e, pc, 0);
    e.handle(&packet(1, 0, token, Body::Force(3.0)), pc);
    e.handle(&packet(2, 0, token, Body::SafeStop), pc);
    let a = ack_of(e.handle(&packet(3, 1, token, Body::Force(3.0)), pc));
    assert_eq!((a.verdict, a.force), (Verdict::SafeState, 0.0));
    let r = reading_of(e.handle(&packet(4, 2, token, Body::Sample), pc));
    assert_eq!((r.reading.force, r.faults), (0.0, RigFaults::SAFE_STATE));
    // The session's end (Bye), then a new session: the safe state is cleared.
    assert!(e.handle(&packet(5, 2, token, Body::Bye), pc).is_none());
    let next = hello(&mut e, pc, 0);
    assert_ne!(next, token);
    e.handle(&packet(1, 0, next, Body::Force(3.0)), pc);
    assert_eq!(
        force_of(e.handle(&packet(2, 1, next, Body::Sample), pc)),
        3.0
    );
    assert_eq!((e.stats().sessions, e.stats().byes), (2, 1));
}

#[test]
fn a_silent_real_time_session_ends_in_the_safe_state_but_a_lockstep_one_does_not() {
    let pc: SocketAddr = "127.0.0.1:40003".parse().unwrap();
    for (flags, stops) in [(0, true), (rig::wire::LOCKSTEP, false)] {
        let mut e = emulator(rules(Duration::from_millis(5)));
        let token = hello(&mut e, pc, flags);
        e.handle(&packet(1, 0, token, Body::Force(3.0)), pc);
        std::thread::sleep(Duration::from_millis(20));
        e.check_idle();
        assert_eq!(e.stats().idle_stops, u64::from(stops), "flags {flags}");
        let f = force_of(e.handle(&packet(2, 1, token, Body::Sample), pc));
        assert_eq!(f, if stops { 0.0 } else { 3.0 }, "flags {flags}");
    }
}

/// The forces: 25 N, 1e308, NaN and inf were applied and the model's state became NaN.
#[test]
fn forces_of_no_finite_value_or_beyond_the_limit_and_ticks_out_of_the_window_are_refused_and_counted()
 {
    let pc: SocketAddr = "127.0.0.1:40004".parse().unwrap();
    let mut e = emulator(Rules {
        idle_timeout: Duration::from_secs(5),
        force_limit_n: 20.0,
        max_ahead: Duration::from_millis(100),
    });
    let token = hello(&mut e, pc, 0);
    let mut seq = 0;
    let mut force = |e: &mut Emulator, tick: u64, u: f64| {
        seq += 1;
        let a = ack_of(e.handle(&packet(seq, tick, token, Body::Force(u)), pc));
        assert_eq!(a.ack, seq);
        (a.verdict, a.force)
    };
    assert_eq!(force(&mut e, 0, 5.0), (Verdict::Applied, 5.0));
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(force(&mut e, 0, bad), (Verdict::NonFinite, 5.0), "{bad}");
    }
    assert_eq!(force(&mut e, 0, 25.0), (Verdict::Clamped, 20.0));
    assert_eq!(force(&mut e, 0, -1e308), (Verdict::Clamped, -20.0));
    assert_eq!(force(&mut e, 0, 1e308), (Verdict::Clamped, 20.0));
    // 100 ms at 1 kHz: tick 100 is the furthest ahead; a tick behind is refused too.
    assert_eq!(force(&mut e, 101, 1.0), (Verdict::OutOfWindow, 20.0));
    assert_eq!(force(&mut e, 100, 1.0), (Verdict::Applied, 1.0));
    assert_eq!(force(&mut e, 99, 2.0), (Verdict::OutOfWindow, 1.0));
    let sample = |e: &mut Emulator, seq: u32, tick: u64| {
        decode(e.handle(&packet(seq, tick, token, Body::Sample), pc))
    };
    let p = sample(&mut e, 100, 1 << 40);
    assert!(
        matches!(p.body, Body::Ack(a) if a.verdict == Verdict::OutOfWindow && a.ack == 100),
        "{p:?}"
    );
    let p = sample(&mut e, 101, 200);
    let Body::Reading(r) = p.body else {
        panic!("{p:?}")
    };
    assert_eq!((p.tick, r.reading.force), (200, 1.0));
    assert!(finite(&r), "{r:?}");
    let st = e.stats();
    assert_eq!(
        (
            st.refused.non_finite,
            st.refused.clamped,
            st.refused.out_of_window
        ),
        (3, 3, 3),
        "{st:?}"
    );
    assert_eq!((st.forces, st.samples), (5, 1), "{st:?}");
}

/// The stall: a `Sample` for tick 2^40 made the emulator integrate up to it, answering
/// nothing (not even a new `Hello`) and running no silence watchdog until it was killed.
#[test]
fn a_sample_for_tick_2_pow_40_is_refused_and_the_emulator_still_answers_its_session_and_a_new_hello()
 {
    let served = Served::start(rules(Duration::from_secs(1)));
    let pc = Client::new(served.addr);
    let token = pc.hello();
    let far = pc.ask(1, 1 << 40, token, Body::Sample);
    assert!(
        matches!(far.body, Body::Ack(a) if a.verdict == Verdict::OutOfWindow && a.ack == 1),
        "{far:?}"
    );
    // The live session is answered.
    let p = pc.ask(2, 1, token, Body::Sample);
    assert!(
        matches!(p.body, Body::Reading(r) if r.faults == RigFaults::NONE),
        "{p:?}"
    );
    // The silence watchdog runs: silent for longer than the idle timeout, the session ends in
    // the safe state (the next packet finds it so).
    std::thread::sleep(Duration::from_millis(2500));
    let p = pc.ask(3, 2, token, Body::Sample);
    assert!(
        matches!(p.body, Body::Reading(r) if r.faults == RigFaults::SAFE_STATE),
        "{p:?}"
    );
    // After its Bye, a new PC's Hello opens a new session.
    pc.send(4, 2, token, Body::Bye);
    let next = Client::new(served.addr);
    assert_ne!(next.hello(), token);
    let stats = served.stop();
    assert_eq!(
        (
            stats.sessions,
            stats.refused.out_of_window,
            stats.idle_stops,
            stats.byes
        ),
        (2, 1, 1, 1),
        "{stats:?}"
    );
}

/// The driver counts what the rig answers about its commands, and reports the force the rig
/// applies, not the one it wrote.
#[test]
fn the_driver_reports_the_force_the_rig_applies_and_counts_its_refusals() {
    let served = Served::start(Rules {
        force_limit_n: 5.0,
        ..rules(Duration::from_secs(5))
    });
    let mut rig = UdpRig::connect(UdpConfig::new(served.addr), Pacing::Lockstep).unwrap();
    assert_eq!(rig.applied(), Some(0.0));
    rig.read(0);
    rig.write(0, 10.0);
    assert_eq!(rig.applied(), Some(5.0));
    rig.write(0, f64::NAN);
    assert_eq!(rig.applied(), Some(5.0), "the force in effect is held");
    assert_eq!(rig.read(1).force, 5.0);
    let far = rig.read(1 << 40);
    assert_eq!(far.valid, 0);
    let st = rig.stats();
    assert_eq!(
        (
            st.refused.clamped,
            st.refused.non_finite,
            st.refused.out_of_window
        ),
        (1, 1, 1),
        "{st:?}"
    );
    assert_eq!((st.missing, st.unconfirmed), (1, 0), "{st:?}");
    // A second driver is refused while this one's session is live, and said why.
    let err = UdpRig::connect(UdpConfig::new(served.addr), Pacing::Lockstep).unwrap_err();
    assert!(
        err.to_string().contains("another PC's session is live"),
        "{err}"
    );
    // Its Bye ends the session: a new PC is taken at once.
    drop(rig);
    Client::new(served.addr).hello();
    let stats = served.stop();
    assert_eq!(
        (stats.refused.busy, stats.byes, stats.sessions),
        (1, 1, 2),
        "{stats:?}"
    );
}

/// The recorded force is the one the rig applied: a rig whose limit (1 N) is below the
/// commands (2 N) clamps them, and the loop's records say 1 N, as the rig's next reading does.
#[test]
fn the_loop_records_the_force_the_rig_reports_not_the_one_commanded() {
    let served = Served::start(Rules {
        force_limit_n: 1.0,
        ..rules(Duration::from_secs(5))
    });
    let s = at_rest();
    let rig = UdpRig::connect(UdpConfig::new(served.addr), Pacing::Lockstep).unwrap();
    let mut plant = PlantLoop::with_rig(&s, rig, Timebase::Ticks);
    let mut records = Vec::new();
    for _ in 0..50 {
        let m = plant.sense();
        if !records.is_empty() {
            assert_eq!(plant.last_reading().force, 1.0);
        }
        plant.submit(Command {
            answers: m.seq,
            u: 2.0,
            missed: false,
        });
        while plant.deliver().is_some() {}
        records.push(plant.finish_tick());
    }
    assert!(plant.trip().is_none());
    assert!(
        records
            .iter()
            .all(|r| r.u_applied == 1.0 && !r.u_unreported),
        "{:?}",
        records.iter().map(|r| r.u_applied).collect::<Vec<_>>()
    );
    assert_eq!(plant.rig().stats().refused.clamped, 50);
    drop(plant);
    served.stop();
}

/// A fake rig on loopback: answers `Hello`, then for the first `Sample` sends every kind of
/// bad answer before the right one.
#[test]
fn the_driver_counts_and_refuses_bad_answers_and_never_uses_them() {
    const TOKEN: u32 = 0x5e55;
    let fake = UdpSocket::bind("127.0.0.1:0").unwrap();
    fake.set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let addr = fake.local_addr().unwrap();
    let answer = |seq: u32, tick: u64, ack: u32, x1: f64| {
        packet(
            seq,
            tick,
            TOKEN,
            Body::Reading(ReadingBody {
                ack,
                reading: Reading {
                    x: [x1, 0.0, 0.0, 0.0],
                    valid: 0b1111,
                    force: 0.0,
                },
                faults: RigFaults::NONE,
                flags: TRUTH,
                n1: 0.0,
                n2: 0.0,
            }),
        )
    };
    let rig_side = std::thread::spawn(move || {
        let mut buf = [0u8; 128];
        let (n, pc) = fake.recv_from(&mut buf).unwrap();
        let hello = Packet::decode(&buf[..n]).unwrap();
        fake.send_to(&answer(0, 0, hello.seq, 0.0), pc).unwrap();
        let (n, _) = fake.recv_from(&mut buf).unwrap();
        let sample = Packet::decode(&buf[..n]).unwrap();
        assert_eq!((sample.body, sample.session), (Body::Sample, TOKEN));
        let (s, t) = (sample.seq, sample.tick);
        let good = answer(6, t, s, 0.25);
        let mut corrupt = good.clone();
        corrupt[40] ^= 0x80;
        let mut version = good.clone();
        version[2] = 1;
        let mut foreign = answer(5, t, s, 9.0);
        foreign[16] ^= 0xff; // another session's token
        let n = foreign.len() - 4;
        let mut h = crc32fast::Hasher::new();
        h.update(&foreign[..n]);
        let c = h.finalize();
        foreign[n..].copy_from_slice(&c.to_le_bytes());
        for bad in [
            b"garbage".to_vec(),
            corrupt,
            good[..good.len() - 4].to_vec(),
            version,
            foreign,
            answer(0, t, s, 9.0),     // the rig's seq again: a duplicate
            answer(1, t, s - 1, 9.0), // an answer to an older request
            answer(2, t + 1, s, 9.0), // another tick
            answer(3, t, s + 5, 9.0), // a request never sent
            packet(4, t, TOKEN, Body::Force(1.0)),
        ] {
            fake.send_to(&bad, pc).unwrap();
        }
        fake.send_to(&good, pc).unwrap();
    });
    let mut rig = UdpRig::connect(UdpConfig::new(addr), Pacing::Lockstep).unwrap();
    let r = rig.read(0);
    rig_side.join().unwrap();
    assert_eq!((r.x[0], r.valid), (0.25, 0b1111));
    let st = rig.stats();
    let j = st.rejected;
    assert_eq!((st.reads, st.missing), (1, 0));
    assert_eq!(
        (j.malformed, j.bad_checksum, j.truncated, j.wrong_version),
        (1, 1, 1, 1),
        "{j:?}"
    );
    assert_eq!(
        (j.foreign, j.duplicate, j.out_of_order, j.unexpected),
        (1, 1, 1, 3),
        "{j:?}"
    );
    assert_eq!(rig.truth().map(|t| t.x[0]), Some(0.25));
}

#[test]
fn a_lost_link_trips_the_supervisor() {
    let s = at_rest();
    let mut e = emulator(rules(Duration::from_secs(5)));
    let addr = e.local_addr().unwrap();
    // The emulator's serve loop checks its stop flag once per packet (or 50 ms): it stops
    // after the Hello and a few packets, and the rig goes silent.
    let emu = std::thread::spawn(move || {
        let calls = std::cell::Cell::new(0);
        e.serve(|| {
            calls.set(calls.get() + 1);
            calls.get() > 6
        })
        .unwrap();
    });
    let mut cfg = UdpConfig::new(addr);
    cfg.reply_timeout = Duration::from_millis(5);
    cfg.lost_after = 3;
    let rig = UdpRig::connect(cfg, Pacing::Realtime).unwrap();
    let mut plant = PlantLoop::with_rig(&s, rig, Timebase::Ticks);
    let mut tripped_at = None;
    for k in 0..40 {
        let m = plant.sense();
        plant.submit(Command {
            answers: m.seq,
            u: 0.5,
            missed: false,
        });
        let _ = plant.deliver();
        let rec = plant.finish_tick();
        if let Some(t) = plant.trip() {
            tripped_at.get_or_insert((t, k));
            assert_eq!(rec.u_applied, 0.0);
        }
    }
    plant.shut_down();
    emu.join().unwrap();
    let (trip, _) = tripped_at.expect("the lost link trips");
    assert_eq!(trip.rule, TripRule::LinkLost);
    let st = plant.rig().stats();
    assert!(st.missing >= 3, "{st:?}");
    assert!(plant.rig().faults().contains(RigFaults::LINK_LOST));
}

/// An emulator served on a thread until stopped.
struct Served {
    addr: SocketAddr,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<rig::emulator::EmulatorStats>>,
}

impl Served {
    fn start(rules: Rules) -> Self {
        use std::sync::atomic::{AtomicBool, Ordering};
        let mut e = emulator(rules);
        let addr = e.local_addr().unwrap();
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let flag = std::sync::Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            e.serve(|| flag.load(Ordering::Relaxed)).unwrap();
            e.stats()
        });
        Self {
            addr,
            stop,
            thread: Some(thread),
        }
    }

    fn stop(mut self) -> rig::emulator::EmulatorStats {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap()
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A PC speaking raw packets to an emulator; every wait has a generous hang guard.
struct Client(UdpSocket);

impl Client {
    fn new(rig: SocketAddr) -> Self {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.connect(rig).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        Self(s)
    }

    fn send(&self, seq: u32, tick: u64, session: u32, body: Body) {
        self.0.send(&packet(seq, tick, session, body)).unwrap();
    }

    /// Sends a request and returns the answer (the hang guard fails the test).
    fn ask(&self, seq: u32, tick: u64, session: u32, body: Body) -> Packet {
        self.send(seq, tick, session, body);
        let mut buf = [0u8; 256];
        let n = self
            .0
            .recv(&mut buf)
            .expect("an answer within the hang guard");
        Packet::decode(&buf[..n]).unwrap()
    }

    /// Opens a session; its token.
    fn hello(&self) -> u32 {
        let p = self.ask(0, 0, 0, Body::Hello(0));
        assert!(matches!(p.body, Body::Reading(_)), "{p:?}");
        p.session
    }
}
