//! The session rules: RigSession (the rig's side, ported from rig::emulator for one serial
//! line) and PcSession (the PC's numbering and checks), alone and talking through frames.

use rigwire::{
    AckBody, Action, Answer, Body, Deframer, LOCKSTEP, MAX_FRAME, Packet, PcReject, PcSession,
    ReadingBody, RigRules, RigSession, SAFE_STATE, SENSOR, VALID_ALL, Verdict,
};

const RULES: RigRules = RigRules {
    max_ahead_ticks: 1000,
    idle_timeout_us: 1_000_000,
    actuator_min: -800,
    actuator_max: 800,
};

/// A PC and a rig on one line (packets passed as they are; `talk` goes through frames).
struct Bench {
    pc: PcSession,
    rig: RigSession,
    now: u32,
}

impl Bench {
    fn new(lockstep: bool) -> Self {
        Self::at(0, lockstep)
    }

    /// A session opened at `now` [us].
    fn at(now: u32, lockstep: bool) -> Self {
        let mut b = Self {
            pc: PcSession::new(),
            rig: RigSession::new(RULES, 42),
            now,
        };
        let flags = if lockstep { LOCKSTEP } else { 0 };
        let hello = b.pc.request(0, Body::Hello(flags));
        assert_eq!(
            b.rig.on_packet(&hello, now),
            Action::Opened { tick: 0, lockstep }
        );
        let r = b.reading(0);
        assert!(matches!(b.pc.check(&r, hello.seq), Ok(Answer::Reading(_))));
        assert_eq!(b.pc.token(), b.rig.token());
        b
    }

    fn reading(&mut self, tick: u32) -> Packet {
        let a = self.rig.actuator();
        self.rig
            .reading(tick, self.now, VALID_ALL, 0, [1, 2, 3, 4], a)
    }

    /// The PC's request for `tick`, handled by the rig `dt_us` later.
    fn send(&mut self, tick: u32, body: Body, dt_us: u32) -> (Packet, Action) {
        let p = self.pc.request(tick, body);
        self.now = self.now.wrapping_add(dt_us);
        let a = self.rig.on_packet(&p, self.now);
        (p, a)
    }

    fn ack(&self) -> AckBody {
        match self.rig.reply().map(|p| p.body) {
            Some(Body::Ack(a)) => a,
            other => panic!("no Ack ready: {other:?}"),
        }
    }
}

fn body(p: &Packet) -> ReadingBody {
    match p.body {
        Body::Reading(r) => r,
        other => panic!("not a Reading: {other:?}"),
    }
}

#[test]
fn a_session_opens_samples_and_forces_with_the_force_confirmed_in_the_next_reading() {
    let mut b = Bench::new(true);
    assert!(b.rig.live() && !b.rig.safe() && b.rig.token() != 0);
    let (s, a) = b.send(1, Body::Sample, 1000);
    assert_eq!(a, Action::Sample { tick: 1 });
    let r = b.reading(1);
    assert_eq!(b.pc.check(&r, s.seq), Ok(Answer::Reading(body(&r))));
    assert_eq!((body(&r).ack, body(&r).force_ack), (s.seq, 0));
    let (f, a) = b.send(1, Body::Force(-300), 10);
    assert_eq!(
        a,
        Action::Force {
            tick: 1,
            actuator: -300
        }
    );
    let ack = b.ack();
    assert_eq!(
        (ack.ack, ack.verdict, ack.actuator),
        (f.seq, Verdict::Applied, -300)
    );
    b.send(2, Body::Sample, 990);
    let r = body(&b.reading(2));
    assert_eq!(
        (r.force_ack, r.verdict, r.actuator, r.faults),
        (f.seq, Verdict::Applied, -300, 0)
    );
    assert_eq!((b.rig.stats().samples, b.rig.stats().forces), (2, 1));
}

#[test]
fn a_real_time_force_gets_no_ack_and_the_next_reading_confirms_it() {
    let mut b = Bench::new(false);
    let (f, a) = b.send(1, Body::Force(-300), 10);
    assert_eq!(
        a,
        Action::Force {
            tick: 1,
            actuator: -300
        }
    );
    assert_eq!(b.rig.reply(), None);
    let (s, _) = b.send(2, Body::Sample, 990);
    let r = b.reading(2);
    assert_eq!(b.pc.check(&r, f.seq), Ok(Answer::Reading(body(&r))));
    let r = body(&r);
    assert_eq!(
        (r.ack, r.force_ack, r.verdict, r.actuator),
        (s.seq, f.seq, Verdict::Applied, -300)
    );
    // A refused one is still answered.
    let (_, a) = b.send(5000, Body::Force(1), 1);
    assert_eq!(a, Action::Reply);
    assert_eq!(b.ack().verdict, Verdict::OutOfWindow);
}

#[test]
fn a_step_applies_its_force_and_samples_the_next_tick_in_one() {
    let mut b = Bench::new(false);
    let (st, a) = b.send(1, Body::Step(5000), 10);
    assert_eq!(
        a,
        Action::Step {
            tick: 1,
            actuator: 800
        }
    );
    assert_eq!(b.rig.reply(), None, "a Step's Reading is its answer");
    let r = b.reading(2);
    assert_eq!(b.pc.check(&r, st.seq), Ok(Answer::Reading(body(&r))));
    let r = body(&r);
    assert_eq!(
        (r.ack, r.force_ack, r.verdict, r.actuator),
        (st.seq, st.seq, Verdict::Clamped, 800)
    );
    assert_eq!(b.rig.tick(), 2);
    let s = b.rig.stats();
    assert_eq!((s.samples, s.forces, s.refused.clamped), (1, 1, 1));
    // The next tick's Step is in the window; one for a tick behind the rig's is refused.
    assert!(matches!(
        b.send(2, Body::Step(1), 1).1,
        Action::Step { tick: 2, .. }
    ));
    assert_eq!(b.send(1, Body::Step(1), 1).1, Action::Reply);
    assert_eq!(b.ack().verdict, Verdict::OutOfWindow);
}

#[test]
fn a_force_beyond_the_actuator_range_is_clamped_and_answered_so() {
    let mut b = Bench::new(true);
    let (_, a) = b.send(1, Body::Force(5000), 1);
    assert_eq!(
        a,
        Action::Force {
            tick: 1,
            actuator: 800
        }
    );
    assert_eq!((b.ack().verdict, b.ack().actuator), (Verdict::Clamped, 800));
    let (_, a) = b.send(2, Body::Force(i16::MIN), 1);
    assert_eq!(
        a,
        Action::Force {
            tick: 2,
            actuator: -800
        }
    );
    assert_eq!(b.rig.stats().refused.clamped, 2);
    b.send(3, Body::Sample, 1);
    assert_eq!(body(&b.reading(3)).verdict, Verdict::Clamped);
}

#[test]
fn a_tick_behind_or_beyond_the_window_is_refused_and_the_actuator_held() {
    let mut b = Bench::new(false);
    b.send(10, Body::Force(100), 1);
    for tick in [9, 10 + 1001, u32::MAX] {
        let (p, a) = b.send(tick, Body::Sample, 1);
        assert_eq!(a, Action::Reply, "tick {tick}");
        let ack = b.ack();
        assert_eq!(
            (ack.ack, ack.verdict, ack.actuator),
            (p.seq, Verdict::OutOfWindow, 100)
        );
        assert_eq!(
            b.pc.check(&b.rig.reply().unwrap(), p.seq),
            Ok(Answer::Ack(ack))
        );
        let (_, a) = b.send(tick, Body::Force(-5), 1);
        assert_eq!(a, Action::Reply);
    }
    assert_eq!(b.rig.actuator(), 100);
    assert_eq!(b.rig.stats().refused.out_of_window, 6);
    // The edge of the window is in it, and the same tick again.
    assert_eq!(
        b.send(1010, Body::Sample, 1).1,
        Action::Sample { tick: 1010 }
    );
    assert_eq!(
        b.send(1010, Body::Sample, 1).1,
        Action::Sample { tick: 1010 }
    );
    assert_eq!(b.rig.tick(), 1010);
}

#[test]
fn ticks_compare_wrap_safe() {
    let mut b = Bench::new(true);
    let mut t = 0u32;
    // A lockstep session walks its tick up to the wrap in window-sized steps (no watchdog).
    while t < u32::MAX - 1000 {
        t += 1000;
        assert_eq!(b.send(t, Body::Sample, 0).1, Action::Sample { tick: t });
    }
    let next = t.wrapping_add(1000);
    assert!(next < t);
    assert_eq!(
        b.send(next, Body::Sample, 0).1,
        Action::Sample { tick: next }
    );
}

#[test]
fn packets_without_the_token_or_of_the_rigs_own_kinds_are_never_applied() {
    let mut rig = RigSession::new(RULES, 1);
    let p = |seq, session, body| Packet {
        seq,
        tick: 0,
        session,
        body,
    };
    // No session yet: everything but a Hello is foreign.
    assert_eq!(rig.on_packet(&p(1, 0, Body::Force(5)), 0), Action::None);
    let mut b = Bench::new(false);
    let token = b.rig.token();
    let forged = token.wrapping_add(1);
    assert_eq!(
        b.rig.on_packet(&p(50, forged, Body::Force(5)), 1),
        Action::None
    );
    assert_eq!(b.rig.on_packet(&p(51, 0, Body::SafeStop), 1), Action::None);
    assert_eq!(b.rig.on_packet(&p(52, forged, Body::Bye), 1), Action::None);
    let reading = b.reading(0);
    let reading = Packet {
        seq: 53,
        session: token,
        ..reading
    };
    assert_eq!(b.rig.on_packet(&reading, 1), Action::None);
    let s = b.rig.stats();
    assert_eq!((s.rejected.foreign, s.rejected.unexpected), (3, 1));
    assert!(b.rig.live() && !b.rig.safe() && b.rig.actuator() == 0);
    assert_eq!((rig.stats().rejected.foreign, rig.stats().forces), (1, 0));
}

#[test]
fn duplicates_and_old_packets_are_counted_and_dropped() {
    let mut b = Bench::new(false);
    let (f, _) = b.send(1, Body::Force(7), 1);
    assert_eq!(b.rig.on_packet(&f, 2), Action::None);
    let old = Packet {
        seq: f.seq.wrapping_sub(5),
        ..f
    };
    assert_eq!(b.rig.on_packet(&old, 2), Action::None);
    let r = b.rig.stats().rejected;
    assert_eq!((r.duplicate, r.out_of_order, r.total()), (1, 1, 2));
}

#[test]
fn a_safe_stop_latches_forces_answer_safe_state_and_a_takeover_keeps_it() {
    let mut b = Bench::new(true);
    b.send(1, Body::Force(300), 1);
    assert_eq!(b.send(1, Body::SafeStop, 1).1, Action::SafeStop);
    assert!(b.rig.safe() && b.rig.live());
    let (_, a) = b.send(2, Body::Force(300), 1);
    assert_eq!(
        a,
        Action::Force {
            tick: 2,
            actuator: 0
        }
    );
    assert_eq!((b.ack().verdict, b.ack().actuator), (Verdict::SafeState, 0));
    b.send(3, Body::Sample, 1);
    let r = body(&b.reading(3));
    assert_eq!(
        (r.faults & SAFE_STATE, r.verdict),
        (SAFE_STATE, Verdict::SafeState)
    );
    // The PC process restarts while its session is live: a new session, still safe.
    let mut pc2 = PcSession::new();
    let hello = pc2.request(0, Body::Hello(0));
    let old = b.rig.token();
    assert_eq!(
        b.rig.on_packet(&hello, b.now + 1),
        Action::Opened {
            tick: 0,
            lockstep: false
        }
    );
    assert!(b.rig.safe() && b.rig.live() && b.rig.token() != old);
    assert_eq!(b.rig.stats().takeovers, 1);
    let r = b.rig.reading(0, 0, VALID_ALL, SENSOR, [0; 4], 0);
    assert_eq!(body(&r).faults, SENSOR | SAFE_STATE);
    assert!(pc2.check(&r, hello.seq).is_ok());
    // The old PC's packets are foreign now.
    assert_eq!(b.send(4, Body::Force(1), 1).1, Action::None);
    // The new PC's run ends with its Bye; only then does a Hello start clean.
    let bye = pc2.request(1, Body::Bye);
    assert_eq!(b.rig.on_packet(&bye, b.now + 2), Action::Bye);
    assert!(b.rig.safe() && !b.rig.live());
    let hello = pc2.request(0, Body::Hello(0));
    assert!(matches!(
        b.rig.on_packet(&hello, b.now + 3),
        Action::Opened { .. }
    ));
    assert!(!b.rig.safe());
}

#[test]
fn a_takeover_of_a_live_session_that_is_not_safe_zeroes_the_actuator() {
    let mut b = Bench::new(false);
    b.send(1, Body::Force(300), 1);
    let mut pc2 = PcSession::new();
    // Its seq (1) is older than the old session's last (2): still a new PC.
    let hello = pc2.request(0, Body::Hello(0));
    assert!(matches!(b.rig.on_packet(&hello, 5), Action::Opened { .. }));
    assert_eq!((b.rig.actuator(), b.rig.safe()), (0, false));
    let r = body(&b.rig.reading(0, 0, VALID_ALL, 0, [0; 4], 0));
    assert_eq!((r.ack, r.force_ack), (hello.seq, 0));
    // The first PC's driver restarted in the same process, its seq newer: a takeover too.
    let again = b.pc.request(0, Body::Hello(0));
    assert!(matches!(b.rig.on_packet(&again, 6), Action::Opened { .. }));
    assert_eq!((b.rig.stats().takeovers, b.rig.stats().sessions), (2, 3));
}

#[test]
fn bye_ends_the_session_and_the_next_hello_gets_a_new_token() {
    let mut b = Bench::new(false);
    let old = b.rig.token();
    b.send(1, Body::Force(300), 1);
    assert_eq!(b.send(1, Body::Bye, 1).1, Action::Bye);
    assert!(!b.rig.live() && b.rig.safe() && b.rig.actuator() == 0);
    assert_eq!(b.rig.token(), 0);
    assert_eq!(b.send(2, Body::Sample, 1).1, Action::None);
    assert_eq!(b.rig.stats().rejected.foreign, 1);
    let hello = b.pc.request(0, Body::Hello(0));
    assert!(matches!(b.rig.on_packet(&hello, 10), Action::Opened { .. }));
    assert!(b.rig.live() && !b.rig.safe());
    assert!(b.rig.token() != old && b.rig.token() != 0);
    let s = b.rig.stats();
    assert_eq!((s.sessions, s.byes, s.takeovers), (2, 1, 0));
}

#[test]
fn tokens_are_never_0_nor_the_previous_sessions() {
    for seed in [0, 1, 0xffff_ffff, 0x1234_5678] {
        let mut pc = PcSession::new();
        let mut rig = RigSession::new(RULES, seed);
        let mut last = 0;
        for i in 0..5000u32 {
            let hello = pc.request(0, Body::Hello(0));
            // The clock's mixing included: the same stamp every time.
            assert!(matches!(
                rig.on_packet(&hello, i % 3),
                Action::Opened { .. }
            ));
            assert!(
                rig.token() != 0 && rig.token() != last,
                "seed {seed}, session {i}"
            );
            last = rig.token();
            rig.on_packet(&pc.request(0, Body::Bye), i % 3);
        }
    }
}

#[test]
fn the_silence_watchdog_fires_once_across_the_clocks_wrap() {
    // Opened 0.1 s before the microsecond clock wraps.
    let start = u32::MAX - 99_999;
    let mut b = Bench::at(start, false);
    assert!(!b.rig.poll(start.wrapping_add(1_000_000))); // exactly the timeout: not yet
    let late = start.wrapping_add(1_000_001);
    assert!(late < start);
    assert!(b.rig.poll(late));
    assert!(!b.rig.poll(late + 1)); // once
    assert!(b.rig.safe() && !b.rig.live());
    assert_eq!(b.rig.stats().idle_stops, 1);
    // A stamp a little before the last packet's is no silence.
    let mut b = Bench::at(5, false);
    assert!(!b.rig.poll(2));
}

#[test]
fn a_packet_after_a_long_silence_does_not_revive_the_session() {
    let mut b = Bench::new(false);
    b.send(1, Body::Force(300), 1);
    // The next request comes 1.5 s later: the watchdog runs first.
    let (f, a) = b.send(2, Body::Force(300), 1_500_000);
    assert_eq!(
        a,
        Action::Force {
            tick: 2,
            actuator: 0
        }
    );
    assert_eq!(b.rig.reply(), None, "a real-time force has no Ack");
    assert!(b.rig.safe() && !b.rig.live());
    assert_eq!(b.rig.stats().idle_stops, 1);
    // Its PC is still answered (it learns why), with SAFE_STATE.
    b.send(3, Body::Sample, 1);
    let r = body(&b.reading(3));
    assert_eq!(
        (r.faults, r.force_ack, r.verdict),
        (SAFE_STATE, f.seq, Verdict::SafeState)
    );
    assert!(!b.rig.poll(b.now + 2_000_000));
}

#[test]
fn a_lockstep_session_has_no_silence_watchdog() {
    let mut b = Bench::new(true);
    assert!(!b.rig.poll(2_000_000_000));
    assert!(!b.rig.poll(4_000_000_000));
    assert_eq!(
        b.send(1, Body::Force(1), 1).1,
        Action::Force {
            tick: 1,
            actuator: 1
        }
    );
    assert!(b.rig.live() && !b.rig.safe());
}

#[test]
fn a_hello_repeated_because_its_answer_was_lost_resets_nothing() {
    let mut pc = PcSession::new();
    let mut rig = RigSession::new(RULES, 7);
    let hello = pc.request(0, Body::Hello(0));
    assert!(matches!(rig.on_packet(&hello, 0), Action::Opened { .. }));
    let token = rig.token();
    let lost = rig.reading(0, 0, VALID_ALL, 0, [0; 4], 0);
    // The rig's own emergency stop meanwhile: latched.
    rig.safe_stop();
    // The same packet again (the PC re-sends an unanswered Hello as it is).
    assert_eq!(rig.on_packet(&hello, 50_000), Action::Sample { tick: 0 });
    assert_eq!((rig.token(), rig.safe(), rig.live()), (token, true, true));
    let s = rig.stats();
    assert_eq!((s.sessions, s.hello_repeats, s.rejected.total()), (1, 1, 0));
    let r = rig.reading(0, 0, VALID_ALL, 0, [0; 4], 0);
    assert_eq!((body(&r).ack, r.session), (hello.seq, token));
    assert!(r.seq != lost.seq);
    assert!(matches!(pc.check(&r, hello.seq), Ok(Answer::Reading(_))));
    assert_eq!(pc.token(), token);
    // Once the session took a request, the same Hello is a new PC (a takeover).
    assert!(matches!(
        rig.on_packet(&pc.request(1, Body::Sample), 60_000),
        Action::Sample { .. }
    ));
    assert!(matches!(
        rig.on_packet(&hello, 70_000),
        Action::Opened { .. }
    ));
    assert_eq!(rig.stats().takeovers, 1);
}

#[test]
fn a_new_pc_after_the_old_one_went_silent_starts_clean() {
    let mut b = Bench::new(false);
    for t in 1..=100 {
        b.send(t, Body::Force(200), 1000);
    }
    b.send(101, Body::SafeStop, 1000);
    // The old PC died; 1.2 s later a new one opens the port, its counter from 1 again.
    let mut pc2 = PcSession::new();
    let hello = pc2.request(0, Body::Hello(0));
    let old = b.rig.token();
    assert_eq!(
        b.rig.on_packet(&hello, b.now + 1_200_000),
        Action::Opened {
            tick: 0,
            lockstep: false
        }
    );
    assert!(b.rig.live() && !b.rig.safe() && b.rig.token() != old);
    let s = b.rig.stats();
    assert_eq!((s.sessions, s.takeovers, s.idle_stops), (2, 0, 1));
}

#[test]
fn a_hello_beyond_the_window_is_refused_outside_the_session() {
    let mut b = Bench::new(false);
    let token = b.rig.token();
    let mut pc2 = PcSession::new();
    let hello = pc2.request(1001, Body::Hello(0));
    assert_eq!(b.rig.on_packet(&hello, 1), Action::Reply);
    let refusal = b.rig.reply().unwrap();
    assert_eq!((refusal.session, refusal.seq), (0, 0));
    assert_eq!(
        pc2.check(&refusal, hello.seq),
        Ok(Answer::Ack(AckBody {
            ack: hello.seq,
            verdict: Verdict::OutOfWindow,
            actuator: 0
        }))
    );
    assert_eq!((b.rig.token(), b.rig.stats().sessions), (token, 1));
    // The session's own PC does not take a token-less packet.
    assert_eq!(b.pc.check(&refusal, b.pc.seq()), Err(PcReject::Foreign));
}

#[test]
fn rules_without_sense_are_named() {
    assert_eq!(RULES.check(), Ok(()));
    assert_eq!(RigRules::default().check(), Ok(()));
    let bad = |r: RigRules| r.check().unwrap_err();
    assert!(
        bad(RigRules {
            actuator_min: 5,
            actuator_max: 5,
            ..RULES
        })
        .contains("actuator_min")
    );
    assert!(
        bad(RigRules {
            idle_timeout_us: 0,
            ..RULES
        })
        .contains("idle_timeout_us")
    );
    assert!(
        bad(RigRules {
            idle_timeout_us: 1 << 31,
            ..RULES
        })
        .contains("idle_timeout_us")
    );
    assert!(
        bad(RigRules {
            max_ahead_ticks: 0,
            ..RULES
        })
        .contains("max_ahead_ticks")
    );
    // Rules without sense never make the session panic.
    let mut rig = RigSession::new(
        RigRules {
            actuator_min: 9,
            actuator_max: -9,
            ..RULES
        },
        3,
    );
    let mut pc = PcSession::new();
    rig.on_packet(&pc.request(0, Body::Hello(0)), 0);
    let force = Packet {
        session: rig.token(),
        ..pc.request(0, Body::Force(100))
    };
    assert!(matches!(rig.on_packet(&force, 0), Action::Force { .. }));
}

#[test]
fn the_pc_numbers_its_requests_and_takes_only_answers_to_them() {
    let mut b = Bench::new(false);
    let (s1, _) = b.send(1, Body::Sample, 1);
    let late = b.reading(1);
    let (s2, _) = b.send(2, Body::Sample, 1);
    assert_eq!(s2.seq, s1.seq.wrapping_add(1));
    assert_eq!((s2.session, b.pc.seq()), (b.pc.token(), s2.seq));
    let r2 = b.reading(2);
    assert_eq!(b.pc.check(&r2, s2.seq), Ok(Answer::Reading(body(&r2))));
    // The late answer to s1 comes after: older seq than r2's.
    assert_eq!(b.pc.check(&late, s2.seq), Err(PcReject::OutOfOrder));
    assert_eq!(b.pc.check(&r2, s2.seq), Err(PcReject::Duplicate));
    // An answer to s1 arriving newer (the rig answered late): a late answer.
    let (_, _) = b.send(3, Body::Sample, 1);
    let mut r = b.reading(3);
    r.body = Body::Reading(ReadingBody {
        ack: s1.seq,
        ..body(&r)
    });
    assert_eq!(b.pc.check(&r, b.pc.seq()), Err(PcReject::OutOfOrder));
    // An answer to a request never sent.
    let mut r = b.reading(3);
    r.body = Body::Reading(ReadingBody {
        ack: b.pc.seq().wrapping_add(1),
        ..body(&r)
    });
    assert_eq!(b.pc.check(&r, b.pc.seq()), Err(PcReject::Unexpected));
    // Another session's token; a kind the PC does not take.
    let r = Packet {
        session: b.pc.token().wrapping_add(1),
        seq: 999,
        ..b.reading(3)
    };
    assert_eq!(b.pc.check(&r, b.pc.seq()), Err(PcReject::Foreign));
    let p = Packet {
        seq: 1000,
        ..b.pc.request(3, Body::Sample)
    };
    let first = b.pc.seq();
    assert_eq!(b.pc.check(&p, first), Err(PcReject::Unexpected));
}

#[test]
fn the_answer_window_wraps_with_the_seq() {
    let mut pc = PcSession::new();
    let mut rig = RigSession::new(RULES, 11);
    let hello = pc.request(0, Body::Hello(LOCKSTEP));
    rig.on_packet(&hello, 0);
    pc.check(&rig.reading(0, 0, 0, 0, [0; 4], 0), hello.seq)
        .unwrap();
    let mut first = 0;
    // Walk the PC's seq to 65534, then re-send one Sample three times: 65535, 0, 1.
    while pc.seq() != 65_534 {
        let p = pc.request(0, Body::Sample);
        assert_eq!(rig.on_packet(&p, 0), Action::Sample { tick: 0 });
        let r = rig.reading(0, 0, 0, 0, [0; 4], 0);
        assert!(pc.check(&r, p.seq).is_ok(), "seq {}", p.seq);
    }
    for i in 0..3 {
        let p = pc.request(0, Body::Sample);
        if i == 0 {
            first = p.seq;
        }
        if i == 1 {
            assert_eq!(rig.on_packet(&p, 0), Action::Sample { tick: 0 });
        }
    }
    assert_eq!((first, pc.seq()), (65_535, 1));
    let r = rig.reading(0, 0, 0, 0, [0; 4], 0);
    assert_eq!(body(&r).ack, 0);
    assert!(matches!(pc.check(&r, first), Ok(Answer::Reading(_))));
}

/// The whole path: the PC's requests and the rig's answers as frames on one line each way.
#[test]
fn a_pc_and_a_rig_talk_through_frames() {
    fn line(p: &Packet, rx: &mut Deframer) -> Packet {
        let mut f = [0; MAX_FRAME];
        let n = p.encode_frame(&mut f);
        let mut got = None;
        for &byte in &f[..n] {
            if let Some(r) = rx.push(byte) {
                got = Some(r.expect("an intact frame"));
            }
        }
        got.expect("a frame")
    }
    let (mut pc, mut rig) = (PcSession::new(), RigSession::new(RULES, 99));
    let (mut to_rig, mut to_pc) = (Deframer::new(), Deframer::new());
    let mut applied = Vec::new();
    for tick in 0..50u32 {
        let body = if tick == 0 {
            Body::Hello(LOCKSTEP)
        } else {
            Body::Sample
        };
        let req = pc.request(tick, body);
        let now = tick * 1000;
        let answer = match rig.on_packet(&line(&req, &mut to_rig), now) {
            Action::Opened { tick, .. } | Action::Sample { tick } => rig.reading(
                tick,
                now,
                VALID_ALL,
                0,
                [tick.cast_signed(); 4],
                rig.actuator(),
            ),
            other => panic!("{other:?}"),
        };
        let Ok(Answer::Reading(r)) = pc.check(&line(&answer, &mut to_pc), req.seq) else {
            panic!("no reading at tick {tick}");
        };
        assert_eq!(r.counts, [tick.cast_signed(); 4]);
        if tick > 1 {
            applied.push(r.actuator);
        }
        let req = pc.request(tick, Body::Force(tick as i16 * 20));
        assert!(matches!(
            rig.on_packet(&line(&req, &mut to_rig), now),
            Action::Force { .. }
        ));
        let ack = line(&rig.reply().unwrap(), &mut to_pc);
        assert!(matches!(pc.check(&ack, req.seq), Ok(Answer::Ack(_))));
    }
    // Each reading shows the previous tick's force, clamped to 800.
    let want: Vec<i16> = (1..49).map(|t: i16| (t * 20).min(800)).collect();
    assert_eq!(applied, want);
    let s = rig.stats();
    assert_eq!(
        (s.samples, s.forces, s.refused.clamped, s.rejected.total()),
        (49, 50, 9, 0)
    );
}

proptest::proptest! {
    /// Whatever a PC sends, whenever: the session never panics, the actuator stays in its
    /// range and is 0 in the safe state, and a live session has a token.
    #[test]
    fn any_packets_at_any_times_keep_the_rules(
        steps in proptest::collection::vec(
            (0u8..8, proptest::prelude::any::<u16>(), 0u32..3000, proptest::prelude::any::<i16>(),
             0u8..3, proptest::prelude::any::<u32>()),
            1..200,
        ),
    ) {
        let mut rig = RigSession::new(RULES, 5);
        let mut now = 0u32;
        for (kind, seq, tick, a, token, dt) in steps {
            let body = match kind {
                0 => Body::Hello(a as u8 & 1),
                1 => Body::Sample,
                2 | 3 => Body::Force(a),
                4 => Body::SafeStop,
                5 => Body::Bye,
                6 => Body::Ack(AckBody { ack: seq, verdict: Verdict::Applied, actuator: a }),
                _ => Body::Reading(ReadingBody {
                    ack: seq,
                    rig_us: dt,
                    valid: 0,
                    faults: 0,
                    counts: [0; 4],
                    actuator: a,
                    force_ack: 0,
                    verdict: Verdict::Applied,
                }),
            };
            // Mostly the right token, sometimes none or a wrong one.
            let session = match token {
                0 | 1 => rig.token(),
                _ => rig.token().wrapping_add(1),
            };
            now = now.wrapping_add(dt % 2_000_000);
            let p = Packet { seq, tick, session, body };
            let action = rig.on_packet(&p, now);
            rig.poll(now);
            let act = rig.actuator();
            proptest::prop_assert!((RULES.actuator_min..=RULES.actuator_max).contains(&act));
            proptest::prop_assert!(!rig.safe() || act == 0);
            proptest::prop_assert!(!rig.live() || rig.token() != 0);
            if let Action::Force { actuator, .. } = action {
                proptest::prop_assert_eq!(actuator, act);
            }
            let r = rig.reading(tick, now, 0xff, 0xff, [0; 4], act);
            let mut buf = [0; rigwire::MAX_PACKET];
            let n = r.encode(&mut buf);
            proptest::prop_assert_eq!(Packet::decode(&buf[..n]), Ok(r));
        }
    }
}
