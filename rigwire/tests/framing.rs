//! The framing on the line: the Deframer never panics, never takes a corrupted frame, and
//! resynchronises within one frame.

use proptest::collection::vec;
use proptest::prelude::*;
use rigwire::{
    AckBody, Body, DecodeError, Deframer, FrameError, MAX_FRAME, Packet, ReadingBody, Verdict,
};

fn frame(p: &Packet) -> Vec<u8> {
    let mut f = [0; MAX_FRAME];
    let n = p.encode_frame(&mut f);
    f[..n].to_vec()
}

/// Every packet the Deframer yields from `bytes` (errors dropped), and the errors.
fn deframe(bytes: &[u8]) -> (Vec<Packet>, Vec<FrameError>) {
    let mut d = Deframer::new();
    let (mut ok, mut err) = (Vec::new(), Vec::new());
    for &b in bytes {
        match d.push(b) {
            Some(Ok(p)) => ok.push(p),
            Some(Err(e)) => err.push(e),
            None => {}
        }
        assert!(d.pending() < MAX_FRAME);
    }
    (ok, err)
}

fn verdict() -> impl Strategy<Value = Verdict> {
    prop_oneof![
        Just(Verdict::Applied),
        Just(Verdict::Clamped),
        Just(Verdict::OutOfWindow),
        Just(Verdict::Busy),
        Just(Verdict::SafeState),
    ]
}

fn body() -> impl Strategy<Value = Body> {
    let reading = (
        any::<u16>(),
        any::<u32>(),
        0u8..16,
        (0u8..16).prop_map(|f| f << 1),
        any::<[i32; 4]>(),
        any::<i16>(),
        any::<u16>(),
        verdict(),
    )
        .prop_map(
            |(ack, rig_us, valid, faults, counts, actuator, force_ack, verdict)| {
                Body::Reading(ReadingBody {
                    ack,
                    rig_us,
                    valid,
                    faults,
                    counts,
                    actuator,
                    force_ack,
                    verdict,
                })
            },
        );
    let ack = (any::<u16>(), verdict(), any::<i16>()).prop_map(|(ack, verdict, actuator)| {
        Body::Ack(AckBody {
            ack,
            verdict,
            actuator,
        })
    });
    prop_oneof![
        any::<u8>().prop_map(Body::Hello),
        Just(Body::Sample),
        any::<i16>().prop_map(Body::Force),
        any::<i16>().prop_map(Body::Step),
        Just(Body::SafeStop),
        reading,
        ack,
        Just(Body::Bye),
    ]
}

/// Packets that differ from each other (their `seq` is their index).
fn packets() -> impl Strategy<Value = Vec<Packet>> {
    vec((any::<u32>(), any::<u16>(), body()), 3..12).prop_map(|v| {
        v.into_iter()
            .enumerate()
            .map(|(i, (tick, session, body))| Packet {
                seq: i as u16,
                tick,
                session,
                body,
            })
            .collect()
    })
}

#[derive(Debug, Clone, Copy)]
enum Damage {
    /// Flip bit `bit` of the frame's byte `at` (its delimiter included).
    Flip { at: usize, bit: u8 },
    /// Drop the frame's byte `at`.
    Drop { at: usize },
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Damage::Flip { at, bit }),
        any::<usize>().prop_map(|at| Damage::Drop { at }),
    ]
}

#[test]
fn frames_of_every_kind_pass_and_empty_frames_are_skipped() {
    let ps: Vec<Packet> = [
        Body::Hello(1),
        Body::Sample,
        Body::Force(-3),
        Body::Step(3),
        Body::SafeStop,
        Body::Ack(AckBody {
            ack: 0,
            verdict: Verdict::Applied,
            actuator: 0,
        }),
        Body::Bye,
    ]
    .into_iter()
    .enumerate()
    .map(|(i, body)| Packet {
        seq: i as u16,
        tick: 0,
        session: 0,
        body,
    })
    .collect();
    let mut line = vec![0, 0];
    for p in &ps {
        line.extend(frame(p));
        line.push(0); // an empty frame between each: ignored
    }
    assert_eq!(deframe(&line), (ps, vec![]));
}

#[test]
fn an_oversized_frame_is_one_error_and_the_next_frame_passes() {
    let p = Packet {
        seq: 1,
        tick: 2,
        session: 3,
        body: Body::Sample,
    };
    let mut line = vec![0x55; 500];
    line.push(0);
    line.extend(frame(&p));
    assert_eq!(
        deframe(&line),
        (vec![p], vec![FrameError::Framing("oversized")])
    );
    // The longest frame is not oversized.
    let mut d = Deframer::new();
    let f = frame(&Packet {
        seq: 1,
        tick: u32::MAX,
        session: 0xffff,
        body: Body::Reading(ReadingBody {
            ack: 0xffff,
            rig_us: u32::MAX,
            valid: 15,
            faults: 0b1_1110,
            counts: [-1; 4],
            actuator: -1,
            force_ack: 0xffff,
            verdict: Verdict::SafeState,
        }),
    });
    assert_eq!(f.len(), MAX_FRAME);
    for &b in &f[..f.len() - 1] {
        assert_eq!(d.push(b), None);
    }
    assert_eq!(d.pending(), MAX_FRAME - 1);
    assert!(matches!(d.push(0), Some(Ok(_))));
}

#[test]
fn bad_frames_are_named_and_reset_drops_a_partial_one() {
    // A code byte that promises 4 more bytes, then the delimiter after 1: not COBS.
    assert_eq!(
        deframe(&[5, 1, 0]).1,
        vec![FrameError::Framing("invalid COBS")]
    );
    // Good COBS of bytes that are not a packet: the packet's error.
    assert_eq!(
        deframe(&[3, 2, 7, 0]).1,
        vec![FrameError::Packet(DecodeError::Truncated {
            len: 2,
            need: 14
        })]
    );
    let p = Packet {
        seq: 9,
        tick: 9,
        session: 9,
        body: Body::Force(9),
    };
    let f = frame(&p);
    let mut d = Deframer::new();
    for &b in &f[..5] {
        d.push(b);
    }
    assert_eq!(d.pending(), 5);
    d.reset(); // a pause on the line: the partial frame is dropped
    assert_eq!(d.pending(), 0);
    let got: Vec<_> = f.iter().filter_map(|&b| d.push(b)).collect();
    assert_eq!(got, vec![Ok(p)]);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_bytes_never_panic(bytes in vec(any::<u8>(), 0..3000)) {
        deframe(&bytes);
    }

    /// Random bytes with zeros among them more often (short frames, empty frames).
    #[test]
    fn random_short_frames_never_panic(bytes in vec(prop_oneof![Just(0u8), any::<u8>()], 0..500)) {
        deframe(&bytes);
    }

    /// One frame damaged: every packet taken is one that was sent, and every other frame
    /// passes, except the next one when the damage hit the delimiter (the two frames run
    /// into one): the line resynchronises within one frame.
    #[test]
    fn a_damaged_frame_is_never_taken_and_the_next_intact_one_is(
        ps in packets(),
        which in any::<usize>(),
        damage in damage(),
    ) {
        let which = which % ps.len();
        let mut line = Vec::new();
        let mut hit_delimiter = false;
        for (i, p) in ps.iter().enumerate() {
            let mut f = frame(p);
            if i == which {
                match damage {
                    Damage::Flip { at, bit } => {
                        let at = at % f.len();
                        hit_delimiter = at == f.len() - 1;
                        f[at] ^= 1 << bit;
                    }
                    Damage::Drop { at } => {
                        let at = at % f.len();
                        hit_delimiter = at == f.len() - 1;
                        f.remove(at);
                    }
                }
            }
            line.extend(f);
        }
        let (got, _) = deframe(&line);
        let lost = if hit_delimiter { which..which + 2 } else { which..which + 1 };
        let want: Vec<Packet> = ps
            .iter()
            .enumerate()
            .filter(|(i, _)| !lost.contains(i))
            .map(|(_, p)| *p)
            .collect();
        prop_assert_eq!(got, want);
    }

    /// Many random corruptions (flips, drops, inserted bytes) anywhere: every packet taken is
    /// one that was sent, unchanged.
    #[test]
    fn a_corrupted_stream_yields_only_packets_that_were_sent(
        ps in packets(),
        hits in vec((any::<usize>(), any::<u8>(), 0u8..3), 1..20),
    ) {
        let mut line: Vec<u8> = ps.iter().flat_map(frame).collect();
        for (at, byte, how) in hits {
            let at = at % line.len();
            match how {
                0 => line[at] ^= byte.max(1),
                1 => { line.remove(at); }
                _ => line.insert(at, byte),
            }
            if line.is_empty() {
                break;
            }
        }
        let (got, _) = deframe(&line);
        for p in &got {
            prop_assert!(ps.contains(p), "{:?} was never sent", p);
        }
    }
}
