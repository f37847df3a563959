//! The wire over loopback: every malformed, truncated, wrongly versioned, corrupted,
//! duplicated, out-of-order or unasked-for packet is counted and refused, never applied, on
//! both ends; and a lost link trips the supervisor.

// Forces and readings are copied bit for bit: exact comparison is the point.
#![allow(clippy::float_cmp)]

use common::control::ControllerKind;
use common::rig::{Reading, Rig, RigFaults};
use common::safety::TripRule;
use common::scenario::Scenario;
use common::sim::{Command, PlantLoop, Timebase};
use rig::emulator::Emulator;
use rig::wire::{Body, Packet, ReadingBody, TRUTH};
use rig::{Pacing, UdpConfig, UdpRig};
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

fn at_rest() -> Scenario {
    let mut s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
    s.initial_state = [0.0; 4];
    s
}

fn packet(seq: u32, tick: u64, body: Body) -> Vec<u8> {
    Packet { seq, tick, body }.to_bytes()
}

fn force_of(reply: Option<&[u8]>) -> f64 {
    match Packet::decode(reply.expect("an answer")).unwrap().body {
        Body::Reading(r) => r.reading.force,
        b => panic!("not a reading: {b:?}"),
    }
}

#[test]
fn the_emulator_counts_and_refuses_bad_packets_and_never_applies_them() {
    let pc: SocketAddr = "127.0.0.1:40000".parse().unwrap();
    let stranger: SocketAddr = "127.0.0.1:40001".parse().unwrap();
    let mut e = Emulator::bind(
        "127.0.0.1:0".parse().unwrap(),
        &at_rest(),
        Duration::from_secs(5),
    )
    .unwrap();
    assert_eq!(force_of(e.handle(&packet(0, 0, Body::Hello(0)), pc)), 0.0);

    let good = packet(2, 0, Body::Force(9.0));
    let mut corrupt = good.clone();
    corrupt[20] ^= 0x01;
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
    // The right packet from someone else is not the session's.
    assert!(e.handle(&good, stranger).is_none());
    assert_eq!(force_of(e.handle(&packet(3, 1, Body::Sample), pc)), 0.0);

    // Now a good force, then its duplicate and an older one, each with another value.
    assert!(e.handle(&packet(4, 1, Body::Force(1.0)), pc).is_none());
    assert!(e.handle(&packet(4, 1, Body::Force(9.0)), pc).is_none());
    assert!(e.handle(&packet(2, 1, Body::Force(9.0)), pc).is_none());
    assert_eq!(force_of(e.handle(&packet(5, 2, Body::Sample), pc)), 1.0);
    // An old sample is not answered either.
    assert!(e.handle(&packet(1, 2, Body::Sample), pc).is_none());

    let r = e.stats().rejected;
    assert_eq!(
        (r.bad_checksum, r.truncated, r.wrong_version, r.malformed),
        (1, 2, 1, 1),
        "{r:?}"
    );
    assert_eq!(
        (r.unexpected, r.duplicate, r.out_of_order),
        (1, 1, 2),
        "{r:?}"
    );
    assert_eq!((e.stats().forces, e.stats().samples), (1, 2));
}

#[test]
fn a_safe_stop_latches_zero_force_in_the_emulator_until_the_next_hello() {
    let pc: SocketAddr = "127.0.0.1:40002".parse().unwrap();
    let mut e = Emulator::bind(
        "127.0.0.1:0".parse().unwrap(),
        &at_rest(),
        Duration::from_secs(5),
    )
    .unwrap();
    e.handle(&packet(0, 0, Body::Hello(0)), pc);
    e.handle(&packet(1, 0, Body::Force(3.0)), pc);
    e.handle(&packet(2, 0, Body::SafeStop), pc);
    e.handle(&packet(3, 1, Body::Force(3.0)), pc);
    let reply = Packet::decode(e.handle(&packet(4, 2, Body::Sample), pc).unwrap()).unwrap();
    let Body::Reading(r) = reply.body else {
        panic!("{reply:?}")
    };
    assert_eq!((r.reading.force, r.faults), (0.0, RigFaults::SAFE_STATE));
    e.handle(&packet(0, 0, Body::Hello(0)), pc);
    e.handle(&packet(1, 0, Body::Force(3.0)), pc);
    assert_eq!(force_of(e.handle(&packet(2, 1, Body::Sample), pc)), 3.0);
}

#[test]
fn a_silent_real_time_session_ends_in_the_safe_state_but_a_lockstep_one_does_not() {
    let pc: SocketAddr = "127.0.0.1:40003".parse().unwrap();
    for (flags, stops) in [(0, true), (rig::wire::LOCKSTEP, false)] {
        let mut e = Emulator::bind(
            "127.0.0.1:0".parse().unwrap(),
            &at_rest(),
            Duration::from_millis(5),
        )
        .unwrap();
        e.handle(&packet(0, 0, Body::Hello(flags)), pc);
        e.handle(&packet(1, 0, Body::Force(3.0)), pc);
        std::thread::sleep(Duration::from_millis(20));
        e.check_idle();
        assert_eq!(e.stats().idle_stops, u64::from(stops), "flags {flags}");
        let f = force_of(e.handle(&packet(2, 1, Body::Sample), pc));
        assert_eq!(f, if stops { 0.0 } else { 3.0 }, "flags {flags}");
    }
}

/// A fake rig on loopback: answers `Hello`, then for the first `Sample` sends every kind of
/// bad answer before the right one.
#[test]
fn the_driver_counts_and_refuses_bad_answers_and_never_uses_them() {
    let fake = UdpSocket::bind("127.0.0.1:0").unwrap();
    fake.set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let addr = fake.local_addr().unwrap();
    let answer = |seq: u32, tick: u64, ack: u32, x1: f64| {
        packet(
            seq,
            tick,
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
        assert_eq!(sample.body, Body::Sample);
        let (s, t) = (sample.seq, sample.tick);
        let good = answer(5, t, s, 0.25);
        let mut corrupt = good.clone();
        corrupt[40] ^= 0x80;
        let mut version = good.clone();
        version[2] = 0;
        for bad in [
            b"garbage".to_vec(),
            corrupt,
            good[..good.len() - 4].to_vec(),
            version,
            answer(0, t, s, 9.0),     // the rig's seq again: a duplicate
            answer(1, t, s - 1, 9.0), // an answer to an older request
            answer(2, t + 1, s, 9.0), // another tick
            answer(3, t, s + 5, 9.0), // a request never sent
            packet(4, t, Body::Force(1.0)),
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
        (j.duplicate, j.out_of_order, j.unexpected),
        (1, 1, 3),
        "{j:?}"
    );
    assert_eq!(rig.truth().map(|t| t.x[0]), Some(0.25));
}

#[test]
fn a_lost_link_trips_the_supervisor() {
    let s = at_rest();
    let mut e = Emulator::bind("127.0.0.1:0".parse().unwrap(), &s, Duration::from_secs(5)).unwrap();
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
