//! The real-time round trip taken apart, and each missed cycle attributed to one cause.
//!
//! The round trip of measurement q runs from the nominal release of tick q to the moment the
//! plant has the command that answers it. Its [`Segments`] partition that time exactly:
//!
//! | segment | from | to |
//! |---|---|---|
//! | `late_release` | nominal release of tick q | measurement q published (the plant released late, plus any injected measurement latency) |
//! | `wake` | measurement q published | the controller took it (`ForceCommand::recv_stamp_ns`; a busy controller counts here too) |
//! | `compute` | the controller took it | the command published (`send_stamp_ns`; a real-time stall's sleep counts here) |
//! | `delivery` | the command published | the plant took it (polled every `--poll-us`, so this includes the command sitting unread) |
//! | `network` | across two hosts only, in place of `wake` and `delivery`: see below | |
//!
//! A cycle is missed at tick k when no fresh command is due at its release
//! ([`crate::sim::PlantLoop::finish_tick_at`]). The command due by then is the answer to
//! measurement q = k − 1 (the answer to k − 1 cannot come before k − 1 is published, and had it
//! come in time the tick would have been fresh), so the deadline of the answer to q is the
//! release of tick q + 1, and the miss is attributed to that answer ([`MissLedger`]):
//! * `unanswered` if it never came: the plant took an answer to a later measurement first
//!   (commands arrive in order, so it never will: the measurement or the command was lost), the
//!   answer carried `ForceCommand::MISSED`, or the run ended without it;
//! * otherwise the segment that took the **largest share** of its round trip ([`Segments::cause`];
//!   ties go to the earlier segment).
//!
//! Why the largest share, not the segment in progress when the deadline passed: a command that
//! missed used more than the whole period, so its largest segment is at least a quarter of it,
//! far above the others' usual values; that segment's tail is what made the miss. The segment in
//! progress at the deadline is usually just the last one, `delivery`, even when the controller
//! woke 900 µs late and the command then waited its few µs for the plant's next poll.
//!
//! **Across two hosts** (`monitor run --remote ... --controller-on workstation`), the
//! controller's two stamps are on its own host's clock, which has an unrelated origin: only
//! their difference, `compute`, means anything beside the plant's stamps. The plant then joins
//! the segments with [`Segments::across_hosts`]: `late_release` and `compute` as above, and
//! `network` for the rest of the round trip (the measurement's way out and the command's way
//! back: both bridges, the network twice, the controller's wake and the plant's poll), `wake`
//! and `delivery` 0. Each segment is measured on the host that owns both of its ends.
//!
//! Pure: the stamps are data (`CLOCK_MONOTONIC` ns), read by `plant-proc`.

use std::collections::VecDeque;

/// The four segments of one command's round trip [ns]; see the module docs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Segments {
    /// Nominal release of the measurement's tick → the measurement published [ns].
    pub late_release_ns: u64,
    /// Measurement published → the controller took it [ns].
    pub wake_ns: u64,
    /// The controller took it → the command published [ns].
    pub compute_ns: u64,
    /// The command published → the plant took it [ns].
    pub delivery_ns: u64,
    /// Across two hosts ([`Segments::across_hosts`]): the round trip but the late release and
    /// the compute [ns]; 0 on one host.
    pub network_ns: u64,
}

/// The stamps of one command's round trip, all `CLOCK_MONOTONIC` [ns].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stamps {
    /// Nominal release of the answered measurement's tick.
    pub nominal_release_ns: u64,
    /// The answered measurement's publish stamp.
    pub published_ns: u64,
    /// The controller's receive stamp (`ForceCommand::recv_stamp_ns`; across two hosts, on
    /// the controller's clock).
    pub controller_recv_ns: u64,
    /// The controller's send stamp (`ForceCommand::send_stamp_ns`; the same clock as its
    /// receive stamp).
    pub controller_send_ns: u64,
    /// When the plant took the command.
    pub taken_ns: u64,
}

impl Segments {
    /// The segments between consecutive stamps; a stamp earlier than the one before it gives 0.
    pub fn from_stamps(s: &Stamps) -> Self {
        Self {
            late_release_ns: s.published_ns.saturating_sub(s.nominal_release_ns),
            wake_ns: s.controller_recv_ns.saturating_sub(s.published_ns),
            compute_ns: s.controller_send_ns.saturating_sub(s.controller_recv_ns),
            delivery_ns: s.taken_ns.saturating_sub(s.controller_send_ns),
            network_ns: 0,
        }
    }

    /// The segments when the controller runs on another host (see the module docs): its
    /// stamps are compared only with each other; `network` is what remains of the plant's own
    /// published → taken.
    pub fn across_hosts(s: &Stamps) -> Self {
        let compute_ns = s.controller_send_ns.saturating_sub(s.controller_recv_ns);
        Self {
            late_release_ns: s.published_ns.saturating_sub(s.nominal_release_ns),
            wake_ns: 0,
            compute_ns,
            delivery_ns: 0,
            network_ns: s
                .taken_ns
                .saturating_sub(s.published_ns)
                .saturating_sub(compute_ns),
        }
    }

    /// Their sum: the nominal release of the measurement's tick → the plant took the command.
    pub fn total_ns(&self) -> u64 {
        self.late_release_ns + self.wake_ns + self.compute_ns + self.delivery_ns + self.network_ns
    }

    /// The segment that took the largest share (ties: the earlier one).
    pub fn cause(&self) -> Cause {
        let mut best = (Cause::LateRelease, self.late_release_ns);
        for (cause, ns) in [
            (Cause::Wake, self.wake_ns),
            (Cause::Compute, self.compute_ns),
            (Cause::Delivery, self.delivery_ns),
            (Cause::Network, self.network_ns),
        ] {
            if ns > best.1 {
                best = (cause, ns);
            }
        }
        best.0
    }
}

/// What a missed cycle is attributed to; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Cause {
    /// The plant published the measurement late.
    LateRelease,
    /// The controller took the measurement late.
    Wake,
    /// The controller took long to answer.
    Compute,
    /// The command reached the plant late.
    Delivery,
    /// Across two hosts: the way to the controller's host and back took long.
    Network,
    /// The answer never came.
    Unanswered,
}

impl Cause {
    /// Every cause, in round-trip order (the order of [`MissCounts`]).
    pub const ALL: [Self; 6] = [
        Self::LateRelease,
        Self::Wake,
        Self::Compute,
        Self::Delivery,
        Self::Network,
        Self::Unanswered,
    ];

    /// Its name in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Self::LateRelease => "late_release",
            Self::Wake => "wake",
            Self::Compute => "compute",
            Self::Delivery => "delivery",
            Self::Network => "network",
            Self::Unanswered => "unanswered",
        }
    }

    /// Position in [`Cause::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// Missed cycles per [`Cause`], indexed by [`Cause::index`].
pub type MissCounts = [u64; Cause::ALL.len()];

/// How many recent answers are kept for misses registered after their answer was taken (an
/// answer taken in time but due later, behind an injected command latency).
const KEEP: usize = 256;

/// Attributes missed cycles as their answers arrive; see the module docs.
///
/// Feed it, in the plant's order: [`taken`](Self::taken) for every command as the plant takes
/// it, [`missed`](Self::missed) for every missed cycle, and [`finish`](Self::finish) at the end
/// of the run. [`counts`](Self::counts) are the misses attributed so far; a miss waits for its
/// answer (or for a later one) before it is counted.
#[derive(Debug, Clone, Default)]
pub struct MissLedger {
    /// Recent answers taken: the answered seq and its segments (`None`: flagged missed).
    recent: VecDeque<(u64, Option<Segments>)>,
    /// Answered seqs of misses waiting for their answer, ascending.
    pending: VecDeque<u64>,
    counts: MissCounts,
}

impl MissLedger {
    /// The plant took the answer to measurement `answers`: its segments, or `None` when the
    /// controller flagged it missed (`ForceCommand::MISSED`).
    pub fn taken(&mut self, answers: u64, segments: Option<Segments>) {
        while let Some(&q) = self.pending.front() {
            if q > answers {
                break;
            }
            self.pending.pop_front();
            let cause = match segments {
                Some(s) if q == answers => s.cause(),
                _ => Cause::Unanswered,
            };
            self.counts[cause.index()] += 1;
        }
        if self.recent.len() == KEEP {
            self.recent.pop_front();
        }
        self.recent.push_back((answers, segments));
    }

    /// A cycle was missed whose command was the answer to measurement `answers` (the miss at
    /// tick k waits for the answer to k − 1).
    pub fn missed(&mut self, answers: u64) {
        let newest = self.recent.back().map(|&(q, _)| q);
        if newest.is_none_or(|n| n < answers) {
            self.pending.push_back(answers);
            return;
        }
        let cause = self
            .recent
            .iter()
            .rev()
            .find(|&&(q, _)| q == answers)
            .and_then(|&(_, s)| s)
            .map_or(Cause::Unanswered, |s| s.cause());
        self.counts[cause.index()] += 1;
    }

    /// `n` cycles were missed at ticks the plant released more than a period late (a stall,
    /// `crate::sim::PlantLoop::stall`): the plant's own lateness, whatever their answers do.
    pub fn stalled(&mut self, n: u64) {
        self.counts[Cause::LateRelease.index()] += n;
    }

    /// The run is over: the misses still waiting never got their answer.
    pub fn finish(&mut self) {
        self.counts[Cause::Unanswered.index()] += self.pending.len() as u64;
        self.pending.clear();
    }

    /// Misses attributed so far, per cause.
    pub fn counts(&self) -> MissCounts {
        self.counts
    }

    /// Misses still waiting for their answer.
    pub fn pending(&self) -> u64 {
        self.pending.len() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const US: u64 = 1_000;

    /// A round trip released at 1 ms with the given segment lengths [us].
    fn trip(late: u64, wake: u64, compute: u64, delivery: u64) -> Segments {
        let r = 1_000 * US;
        Segments::from_stamps(&Stamps {
            nominal_release_ns: r,
            published_ns: r + late * US,
            controller_recv_ns: r + (late + wake) * US,
            controller_send_ns: r + (late + wake + compute) * US,
            taken_ns: r + (late + wake + compute + delivery) * US,
        })
    }

    fn count(l: &MissLedger, c: Cause) -> u64 {
        l.counts()[c.index()]
    }

    #[test]
    fn segments_partition_the_stamps() {
        let s = trip(7, 30, 20, 12);
        assert_eq!(
            (s.late_release_ns, s.wake_ns, s.compute_ns, s.delivery_ns),
            (7 * US, 30 * US, 20 * US, 12 * US)
        );
        // 7 + 30 + 20 + 12 = 69 us from the nominal release to the take.
        assert_eq!(s.total_ns(), 69 * US);
        // A stamp out of order gives 0, not a wrapped value.
        let odd = Segments::from_stamps(&Stamps {
            nominal_release_ns: 10,
            published_ns: 5,
            controller_recv_ns: 20,
            controller_send_ns: 30,
            taken_ns: 40,
        });
        assert_eq!((odd.late_release_ns, odd.wake_ns), (0, 15));
    }

    #[test]
    fn the_largest_segment_is_the_cause() {
        assert_eq!(trip(900, 30, 20, 100).cause(), Cause::LateRelease);
        assert_eq!(trip(7, 950, 20, 100).cause(), Cause::Wake);
        assert_eq!(trip(7, 30, 1_200, 10).cause(), Cause::Compute);
        assert_eq!(trip(7, 30, 20, 990).cause(), Cause::Delivery);
        // A tie goes to the earlier segment.
        assert_eq!(trip(0, 500, 500, 0).cause(), Cause::Wake);
    }

    #[test]
    fn each_cause_from_the_ledger_and_the_counts_sum() {
        let mut l = MissLedger::default();
        // Miss at tick 5 (answer to 4 overdue); the answer comes with a long wake.
        l.missed(4);
        assert_eq!(l.pending(), 1);
        l.taken(4, Some(trip(7, 1_100, 20, 10)));
        assert_eq!(count(&l, Cause::Wake), 1);
        // Answered, then a miss registered after the take (an injected command latency kept
        // it from being due): the answer is looked up.
        l.taken(5, Some(trip(1_050, 30, 20, 10)));
        l.missed(5);
        assert_eq!(count(&l, Cause::LateRelease), 1);
        // Compute and delivery.
        l.missed(6);
        l.taken(6, Some(trip(7, 30, 1_500, 10)));
        l.missed(7);
        l.taken(7, Some(trip(7, 30, 20, 1_000)));
        assert_eq!(count(&l, Cause::Compute), 1);
        assert_eq!(count(&l, Cause::Delivery), 1);
        // Answers to 8 and 9 never come (lost): the answer to 10 settles both.
        l.missed(8);
        l.missed(9);
        l.taken(10, Some(trip(7, 30, 20, 10)));
        assert_eq!(count(&l, Cause::Unanswered), 2);
        // A miss for 9 registered after the answer to 10 was taken: 9's never comes.
        l.missed(9);
        assert_eq!(count(&l, Cause::Unanswered), 3);
        // Flagged missed by the controller (a lockstep stall).
        l.missed(11);
        l.taken(11, None);
        assert_eq!(count(&l, Cause::Unanswered), 4);
        // The run ends with a miss waiting.
        l.missed(12);
        assert_eq!(l.counts().iter().sum::<u64>(), 8);
        l.finish();
        assert_eq!(count(&l, Cause::Unanswered), 5);
        assert_eq!(l.pending(), 0);
        // Nine misses, each counted once.
        assert_eq!(l.counts().iter().sum::<u64>(), 9);
        assert_eq!(l.counts(), [1, 1, 1, 1, 0, 5]);
    }

    #[test]
    fn a_stall_lands_on_compute_then_wake() {
        // The controller sleeps 5 ms before answering 10; 11..=14 wait behind it; the plant
        // misses ticks 11..=15 (answers to 10..=14) and takes all five at once.
        let mut l = MissLedger::default();
        for q in 10..15 {
            l.missed(q);
        }
        let release = |q: u64| q * 1_000 * US;
        let done = release(15) + 100 * US;
        for q in 10..15 {
            let recv = if q == 10 { release(10) + 20 * US } else { done };
            let send = if q == 10 { done } else { done + 15 * US };
            l.taken(
                q,
                Some(Segments::from_stamps(&Stamps {
                    nominal_release_ns: release(q),
                    published_ns: release(q) + 5 * US,
                    controller_recv_ns: recv,
                    controller_send_ns: send,
                    taken_ns: send + 10 * US,
                })),
            );
        }
        assert_eq!(l.counts(), [0, 4, 1, 0, 0, 0]);
    }

    #[test]
    fn across_hosts_only_the_controllers_own_difference_is_taken() {
        // The controller's clock is 5 s ahead of the plant's: its stamps mean nothing beside
        // the plant's, their difference (40 us of compute) does.
        let r = 1_000 * US;
        let ahead = 5_000_000 * US;
        let s = Stamps {
            nominal_release_ns: r,
            published_ns: r + 10 * US,
            controller_recv_ns: r + 400 * US + ahead,
            controller_send_ns: r + 440 * US + ahead,
            taken_ns: r + 900 * US,
        };
        let one_host = Segments::from_stamps(&s);
        assert_eq!(one_host.network_ns, 0);
        let across = Segments::across_hosts(&s);
        assert_eq!(
            (
                across.late_release_ns,
                across.wake_ns,
                across.compute_ns,
                across.delivery_ns,
                across.network_ns
            ),
            (10 * US, 0, 40 * US, 0, 850 * US)
        );
        // The segments still partition the plant's own round trip.
        assert_eq!(across.total_ns(), s.taken_ns - s.nominal_release_ns);
        assert_eq!(across.cause(), Cause::Network);
        // A command flagged with a send stamp before its receive stamp: compute 0, never wrapped.
        let odd = Segments::across_hosts(&Stamps {
            controller_send_ns: 1,
            controller_recv_ns: 2,
            ..s
        });
        assert_eq!(odd.compute_ns, 0);
        assert_eq!(odd.network_ns, 890 * US);
    }

    #[test]
    fn names_are_unique_and_in_order() {
        let names: Vec<&str> = Cause::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(
            names,
            [
                "late_release",
                "wake",
                "compute",
                "delivery",
                "network",
                "unanswered"
            ]
        );
        assert!(Cause::ALL.iter().enumerate().all(|(i, c)| c.index() == i));
    }
}
