//! The indexes of eqs 66-68 as streaming folds, per-run statistics, the LESO's estimation
//! errors joined against the true disturbances, and sequence-gap counts.
//!
//! The indexes are means over N samples, exactly as eqs 66-68 write them:
//! `IAE = (1/N) sum |e(k)|`, `ECI = (1/N) sum |u(k)|`,
//! `AICE = (1/N) sum_{k=1}^{N-1} |u(k+1) - u(k)|` (the sum has N-1 terms but
//! is divided by N, as printed). Which samples enter is set by the sampling
//! interval: every tick (1 ms) or every 100th tick (100 ms, Simulink's logging
//! rate, the only one that matches the published AICE).

use serde::Serialize;
use std::collections::VecDeque;

/// One streaming accumulator of IAE x1, IAE x3, ECI and AICE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Indexes {
    interval: u64,
    window_start: u64,
    n: u64,
    sum_e1: f64,
    sum_e3: f64,
    sum_u: f64,
    sum_du: f64,
    win_e1: f64,
    win_e3: f64,
    last_u: Option<f64>,
    /// The tick after the last one pushed, and the first multiple of the
    /// interval after the last one pushed: a tick that follows its
    /// predecessor is sampled exactly when it reaches that multiple, so the
    /// usual push needs no integer division.
    expected: u64,
    next_sample: u64,
}

/// The values of one accumulator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IndexValues {
    /// Sampling interval in ticks.
    pub interval_ticks: u64,
    /// Number of samples N.
    pub n: u64,
    /// IAE of x1 [rad].
    pub iae_x1: f64,
    /// IAE of x3 [m].
    pub iae_x3: f64,
    /// ECI [N].
    pub eci: f64,
    /// AICE [N].
    pub aice: f64,
    /// Sum of |e1| over the window `t >= window_start`, divided by the N of the whole run [rad].
    pub window_iae_x1: f64,
    /// The same for |e3| [m].
    pub window_iae_x3: f64,
}

impl Indexes {
    /// An accumulator that takes every `interval_ticks`-th tick (tick 0 included).
    /// `window_start_tick` opens the late window of the text's 50-100 s figures.
    ///
    /// # Panics
    /// If `interval_ticks` is zero (scenarios validate it first).
    pub fn new(interval_ticks: u64, window_start_tick: u64) -> Self {
        assert!(interval_ticks > 0, "sampling interval must be positive");
        Self {
            interval: interval_ticks,
            window_start: window_start_tick,
            n: 0,
            sum_e1: 0.0,
            sum_e3: 0.0,
            sum_u: 0.0,
            sum_du: 0.0,
            win_e1: 0.0,
            win_e3: 0.0,
            last_u: None,
            expected: 0,
            next_sample: 0,
        }
    }

    /// Folds in tick `tick` with errors `e1`, `e3` and applied force `u`.
    /// Only ticks that are multiples of the interval count, in any order.
    pub fn push(&mut self, tick: u64, e1: f64, e3: f64, u: f64) {
        let sampled = if tick == self.expected {
            tick == self.next_sample
        } else {
            tick.is_multiple_of(self.interval)
        };
        if sampled {
            self.next_sample = tick.saturating_add(self.interval);
        } else if tick != self.expected {
            self.next_sample = (tick / self.interval).saturating_add(1) * self.interval;
        }
        self.expected = tick.saturating_add(1);
        if !sampled {
            return;
        }
        self.n += 1;
        self.sum_e1 += e1.abs();
        self.sum_e3 += e3.abs();
        self.sum_u += u.abs();
        if let Some(prev) = self.last_u {
            self.sum_du += (u - prev).abs();
        }
        self.last_u = Some(u);
        if tick >= self.window_start {
            self.win_e1 += e1.abs();
            self.win_e3 += e3.abs();
        }
    }

    /// The current values (zero before any sample).
    pub fn values(&self) -> IndexValues {
        let n = self.n.max(1) as f64;
        IndexValues {
            interval_ticks: self.interval,
            n: self.n,
            iae_x1: self.sum_e1 / n,
            iae_x3: self.sum_e3 / n,
            eci: self.sum_u / n,
            aice: self.sum_du / n,
            window_iae_x1: self.win_e1 / n,
            window_iae_x3: self.win_e3 / n,
        }
    }
}

/// The paper's indexes at both sampling intervals, as the project always reports them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperIndexes {
    /// Every 1 ms sample.
    pub fine: Indexes,
    /// Every 100 ms.
    pub coarse: Indexes,
}

/// Summary of [`PaperIndexes`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperIndexValues {
    /// IAE x1 [rad] over the 1 ms samples.
    pub iae_x1: f64,
    /// IAE x3 [m] over the 1 ms samples.
    pub iae_x3: f64,
    /// ECI [N] over the 1 ms samples.
    pub eci: f64,
    /// AICE [N] with u sampled every 100 ms (the published tables' reading).
    pub aice_100ms: f64,
    /// AICE [N] with u sampled every 1 ms.
    pub aice_1ms: f64,
    /// All values of the 1 ms accumulator.
    pub at_1ms: IndexValues,
    /// All values of the 100 ms accumulator.
    pub at_100ms: IndexValues,
}

impl PaperIndexes {
    /// Accumulators for a plant ticking every `tick_ns`, with the late window
    /// opening at `window_start_s`.
    pub fn new(tick_ns: u64, window_start_s: f64) -> Self {
        let per_ms = (1_000_000 / tick_ns.max(1)).max(1);
        let window = (window_start_s * 1e9 / tick_ns.max(1) as f64).round() as u64;
        Self {
            fine: Indexes::new(per_ms, window),
            coarse: Indexes::new(per_ms * 100, window),
        }
    }

    /// Folds in one tick.
    pub fn push(&mut self, tick: u64, e1: f64, e3: f64, u: f64) {
        self.fine.push(tick, e1, e3, u);
        self.coarse.push(tick, e1, e3, u);
    }

    /// The current values.
    pub fn values(&self) -> PaperIndexValues {
        let f = self.fine.values();
        let c = self.coarse.values();
        PaperIndexValues {
            iae_x1: f.iae_x1,
            iae_x3: f.iae_x3,
            eci: f.eci,
            aice_100ms: c.aice,
            aice_1ms: f.aice,
            at_1ms: f,
            at_100ms: c,
        }
    }
}

/// Streaming statistics of one run beyond the indexes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunStats {
    /// |x1| beyond which the pendulum counts as fallen [rad].
    fall_angle: f64,
    fell_at: Option<f64>,
    max_abs_u: f64,
    peak_cart: f64,
    /// Last time |e3| exceeded 5 cm and 1 cm, and whether it exceeds now.
    last_out: [Option<f64>; 2],
    last_t: f64,
    dt: f64,
}

/// Summary of [`RunStats`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunStatValues {
    /// The pendulum stayed within the fall angle and the state stayed finite.
    pub stable: bool,
    /// When it fell [s], if it did.
    pub fell_at_s: Option<f64>,
    /// Largest |u| applied [N].
    pub max_abs_u: f64,
    /// Largest |e3| [m].
    pub peak_cart_error: f64,
    /// Time after which |e3| stays within 5 cm [s]; `None` if it never does.
    pub settle_5cm_s: Option<f64>,
    /// Time after which |e3| stays within 1 cm [s]; `None` if it never does.
    pub settle_1cm_s: Option<f64>,
}

impl RunStats {
    /// Thresholds for settling.
    pub const SETTLE_BANDS: [f64; 2] = [0.05, 0.01];

    /// Statistics for samples every `dt` [s], with the fall angle [rad] (pi/2 is usual).
    pub fn new(dt: f64, fall_angle: f64) -> Self {
        Self {
            fall_angle,
            fell_at: None,
            max_abs_u: 0.0,
            peak_cart: 0.0,
            last_out: [None; 2],
            last_t: 0.0,
            dt,
        }
    }

    /// Folds in one sample at time `t` [s].
    pub fn push(&mut self, t: f64, e1: f64, e3: f64, u: f64) {
        if self.fell_at.is_none() && fallen(e1, e3, self.fall_angle) {
            self.fell_at = Some(t);
        }
        self.max_abs_u = self.max_abs_u.max(u.abs());
        self.peak_cart = self.peak_cart.max(e3.abs());
        for (band, last) in Self::SETTLE_BANDS.iter().zip(self.last_out.iter_mut()) {
            if e3.is_nan() || e3.abs() > *band {
                *last = Some(t);
            }
        }
        self.last_t = t;
    }

    /// Whether the pendulum has fallen so far.
    pub fn fell(&self) -> bool {
        self.fell_at.is_some()
    }

    /// The current values. A band counts as reached when the last excursion
    /// ended before the final sample.
    pub fn values(&self) -> RunStatValues {
        let settle = |last: Option<f64>| match last {
            Some(t) if t >= self.last_t => None,
            Some(t) => Some(t + self.dt),
            None => Some(0.0),
        };
        RunStatValues {
            stable: self.fell_at.is_none(),
            fell_at_s: self.fell_at,
            max_abs_u: self.max_abs_u,
            peak_cart_error: self.peak_cart,
            settle_5cm_s: settle(self.last_out[0]),
            settle_1cm_s: settle(self.last_out[1]),
        }
    }
}

/// Whether the pendulum counts as fallen: |e1| beyond `fall_angle` [rad], or
/// a state that is no longer a number. The one definition the statistics,
/// the tuner and the campaigns stop on.
#[inline]
pub fn fallen(e1: f64, e3: f64, fall_angle: f64) -> bool {
    !(e1.abs() <= fall_angle && e3.is_finite())
}

/// Samples kept on each side of the LESO join while waiting for their partner.
const JOIN_WINDOW: usize = 8192;

/// The LESO's estimation errors `n_hat - n`, joined on the measurement sequence number: the
/// truth of tick k (`n1`, `n2`) against the estimate made when the controller answered
/// measurement k. Either side may arrive first; each waits up to 8192 samples for its partner.
/// Truth comes in tick order and estimates in answer order (the controller answers in order), so
/// once tick k is joined, no truth before it is kept. The monitor's analysis folds recorded truth
/// and telemetry (live and offline), the campaigns the in-process run's: one join for both.
#[derive(Debug, Clone, Default)]
pub struct LesoErrors {
    truth: VecDeque<(u64, f64, f64)>,
    pending: VecDeque<(u64, f64, f64)>,
    sum_sq: [f64; 2],
    max: [f64; 2],
    n: u64,
}

/// Summary of [`LesoErrors`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LesoErrorValues {
    /// RMS of n1_hat - n1 [rad/s^2].
    pub n1_err_rms: f64,
    /// RMS of n2_hat - n2 [m/s^2].
    pub n2_err_rms: f64,
    /// Largest |n1_hat - n1| [rad/s^2].
    pub n1_err_max: f64,
    /// Largest |n2_hat - n2| [m/s^2].
    pub n2_err_max: f64,
    /// Samples joined.
    pub samples: u64,
}

impl LesoErrors {
    /// The true disturbances at tick `seq`.
    pub fn truth(&mut self, seq: u64, n1: f64, n2: f64) {
        self.truth.push_back((seq, n1, n2));
        if self.truth.len() > JOIN_WINDOW {
            self.truth.pop_front();
        }
        self.join();
    }

    /// The estimates made when answering measurement `seq`.
    pub fn estimate(&mut self, seq: u64, n1_hat: f64, n2_hat: f64) {
        self.pending.push_back((seq, n1_hat, n2_hat));
        if self.pending.len() > JOIN_WINDOW {
            self.pending.pop_front();
        }
        self.join();
    }

    fn join(&mut self) {
        while let Some(&(seq, h1, h2)) = self.pending.front() {
            // The truth is in tick order: the first at or after `seq`.
            let i = self.truth.partition_point(|t| t.0 < seq);
            let Some(&(tseq, n1, n2)) = self.truth.get(i) else {
                break;
            };
            self.pending.pop_front();
            if tseq != seq {
                continue;
            }
            for (i, e) in [h1 - n1, h2 - n2].into_iter().enumerate() {
                self.sum_sq[i] += e * e;
                self.max[i] = self.max[i].max(e.abs());
            }
            self.n += 1;
            // The controller answers in order: truth up to this tick is done with.
            self.truth.drain(..=i);
        }
        // Truth older than every pending estimate can never be joined again.
        if let Some(&(seq, ..)) = self.pending.front() {
            while self.truth.front().is_some_and(|t| t.0 < seq) {
                self.truth.pop_front();
            }
        }
    }

    /// The errors so far (all 0 before any join).
    pub fn values(&self) -> LesoErrorValues {
        let n = self.n.max(1) as f64;
        LesoErrorValues {
            n1_err_rms: (self.sum_sq[0] / n).sqrt(),
            n2_err_rms: (self.sum_sq[1] / n).sqrt(),
            n1_err_max: self.max[0],
            n2_err_max: self.max[1],
            samples: self.n,
        }
    }
}

/// Sequence-gap accounting of one stream whose numbers should be 0, 1, 2, …: missing numbers
/// are lost (counting from 0, so a stream first seen at 5 has lost 5), numbers below the next
/// expected one are out of order (and leave the expectation alone). A sample may carry its
/// sender's running total of numbers left out on purpose (the plant's stalls,
/// `sim::Measured::skipped_total`): of a gap, as many as that total grew since the last sample
/// received are credited as `skipped`, not lost. A total rather than each stall's own count, so
/// that a stall whose declaring sample was lost (overwritten at a stopped reader) is still
/// credited, by the next sample that arrives.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SeqGaps {
    /// Samples seen.
    pub received: u64,
    /// Missing sequence numbers.
    pub lost: u64,
    /// Samples with a number below the next expected one.
    pub out_of_order: u64,
    /// Missing numbers the sender declared as left out on purpose (not lost).
    pub skipped: u64,
    #[serde(skip)]
    expected_next: Option<u64>,
    /// The sender's running total of skipped numbers at the last sample in order.
    #[serde(skip)]
    skipped_total: u64,
}

impl SeqGaps {
    /// Accounting that expects `seq` first: nothing before it counts as lost (a stream seen
    /// from the middle, such as a window of a recording).
    pub fn starting_at(seq: u64) -> Self {
        Self {
            expected_next: Some(seq),
            ..Self::default()
        }
    }

    /// Folds in one sample numbered `seq`.
    pub fn push(&mut self, seq: u64) {
        self.push_declared(seq, 0);
    }

    /// Folds in one sample numbered `seq` whose sender had left out `skipped_total` numbers on
    /// purpose up to it, in all: of the gap before it, up to the growth of that total since the
    /// last sample in order are credited, the rest lost.
    pub fn push_declared(&mut self, seq: u64, skipped_total: u64) {
        self.received += 1;
        let expected = self.expected_next.unwrap_or(0);
        if self.expected_next.is_some() && seq < expected {
            self.out_of_order += 1;
            return;
        }
        let gap = seq - expected;
        let credited = gap.min(skipped_total.saturating_sub(self.skipped_total));
        self.skipped = self.skipped.saturating_add(credited);
        self.lost = self.lost.saturating_add(gap - credited);
        self.expected_next = Some(seq.saturating_add(1));
        self.skipped_total = self.skipped_total.max(skipped_total);
    }

    /// The sequence number expected next; `None` before the first sample.
    pub fn expected_next(&self) -> Option<u64> {
        self.expected_next
    }
}

#[cfg(test)]
// Expected values here are exact by construction (0, +-1, clamps, powers of two).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn means_over_n_as_printed() {
        let mut ix = Indexes::new(1, 2);
        // e1 = 1, -2, 3; e3 = 0.5 each; u = 1, 3, 2
        ix.push(0, 1.0, 0.5, 1.0);
        ix.push(1, -2.0, 0.5, 3.0);
        ix.push(2, 3.0, 0.5, 2.0);
        let v = ix.values();
        assert_eq!(v.n, 3);
        assert!((v.iae_x1 - 2.0).abs() < 1e-15); // (1+2+3)/3
        assert!((v.eci - 2.0).abs() < 1e-15); // (1+3+2)/3
        assert!((v.aice - 1.0).abs() < 1e-15); // (|3-1| + |2-3|)/3
        assert!((v.window_iae_x1 - 1.0).abs() < 1e-15); // 3/3
    }

    #[test]
    fn fallen_beyond_the_angle_or_not_a_number() {
        let fall = std::f64::consts::FRAC_PI_2;
        assert!(!fallen(1.5, 0.3, fall));
        assert!(fallen(-1.6, 0.3, fall));
        assert!(fallen(f64::NAN, 0.0, fall));
        assert!(fallen(0.0, f64::INFINITY, fall));
    }

    #[test]
    fn ticks_with_gaps_and_out_of_order_are_sampled_by_their_number() {
        // Every 3rd tick: 0, 3, 6, 9, 12 are sampled whatever came before them.
        let mut ix = Indexes::new(3, 0);
        let mut taken = Vec::new();
        for t in [0, 1, 2, 3, 5, 6, 7, 9, 4, 12, 13, 15, 15, 16] {
            let before = ix.values().n;
            ix.push(t, 1.0, 0.0, 0.0);
            if ix.values().n > before {
                taken.push(t);
            }
        }
        assert_eq!(taken, [0, 3, 6, 9, 12, 15, 15]);
    }

    #[test]
    fn coarse_interval_takes_every_hundredth_tick() {
        let mut p = PaperIndexes::new(1_000_000, 50.0);
        for k in 0..=100_000u64 {
            p.push(k, 0.0, 0.0, if k % 2 == 0 { 1.0 } else { -1.0 });
        }
        let v = p.values();
        assert_eq!(v.at_1ms.n, 100_001);
        assert_eq!(v.at_100ms.n, 1001);
        // Every 100th tick is even: u is constant there.
        assert_eq!(v.aice_100ms, 0.0);
        // 100_000 jumps of 2 over 100_001 samples.
        assert!((v.aice_1ms - 200_000.0 / 100_001.0).abs() < 1e-12);
    }

    #[test]
    fn settling_and_fall() {
        let mut s = RunStats::new(0.001, std::f64::consts::FRAC_PI_2);
        s.push(0.0, 0.0, 0.2, 5.0);
        s.push(0.001, 0.0, 0.03, -7.0);
        s.push(0.002, 0.0, 0.001, 0.0);
        let v = s.values();
        assert!(v.stable);
        assert_eq!(v.max_abs_u, 7.0);
        assert_eq!(v.peak_cart_error, 0.2);
        assert_eq!(v.settle_5cm_s, Some(0.001));
        assert_eq!(v.settle_1cm_s, Some(0.002));
        s.push(0.003, 2.0, 0.0, 0.0);
        assert_eq!(s.values().fell_at_s, Some(0.003));
    }

    #[test]
    fn leso_errors_join_on_the_sequence_number_whichever_side_comes_first() {
        let mut j = LesoErrors::default();
        // Estimate 0 before its truth, truth 1 before its estimate; truth 2 is never estimated.
        j.estimate(0, 1.0, 0.0); // error 1 - 0.5 = 0.5, and 0 - 0 = 0
        j.truth(0, 0.5, 0.0);
        j.truth(1, 0.0, 2.0);
        j.truth(2, 0.0, 0.0);
        j.estimate(1, -1.0, 2.0); // error -1, and 0
        j.estimate(3, 0.0, 0.0); // no truth 3 yet
        let v = j.values();
        assert_eq!(v.samples, 2);
        // rms n1 = sqrt((0.25 + 1) / 2)
        assert!((v.n1_err_rms - (1.25_f64 / 2.0).sqrt()).abs() < 1e-15);
        assert_eq!((v.n1_err_max, v.n2_err_max, v.n2_err_rms), (1.0, 0.0, 0.0));
        j.truth(3, 0.0, 4.0);
        assert_eq!(j.values().samples, 3);
        assert_eq!(j.values().n2_err_max, 4.0);
    }

    #[test]
    fn sequence_gaps_count_lost_and_out_of_order() {
        let mut g = SeqGaps::default();
        for s in [2, 3, 5, 4, 9] {
            g.push(s);
        }
        // Lost: 0, 1 (before the first), 4 (jumped over, then late), 6, 7, 8.
        assert_eq!((g.received, g.lost, g.out_of_order), (5, 6, 1));
        // Seen from 2 on, 0 and 1 are not lost.
        let mut g = SeqGaps::starting_at(2);
        for s in [2, 3, 5, 4, 9] {
            g.push(s);
        }
        assert_eq!((g.received, g.lost, g.out_of_order), (5, 4, 1));
    }

    #[test]
    fn declared_skips_are_credited_and_real_drops_still_lost() {
        let mut g = SeqGaps::default();
        g.push(0);
        g.push(1);
        // A stall of 300 ticks (2..=301), declared by 302 (total 300): nothing lost.
        g.push_declared(302, 300);
        assert_eq!((g.lost, g.skipped), (0, 300));
        // 303 lost, then a stall of 5 (304..=308) declared by 309 (total 305): 1 lost, 5
        // credited.
        g.push_declared(309, 305);
        assert_eq!((g.lost, g.skipped), (1, 305));
        // A total that grew by more than the gap credits only the gap.
        g.push_declared(311, 312);
        assert_eq!((g.received, g.lost, g.skipped), (5, 1, 306));
    }

    #[test]
    fn a_stall_whose_declaring_sample_was_lost_is_still_credited_by_the_next_one() {
        let mut g = SeqGaps::default();
        g.push_declared(0, 0);
        g.push_declared(1, 0);
        // A stall of 2..=301, declared by 302 (total 300), which is lost with 303 and 304 (an
        // overwritten queue); 305 carries the same total: the gap 2..=304 is 300 skipped and
        // the 3 samples lost, not 303 lost.
        g.push_declared(305, 300);
        assert_eq!((g.received, g.lost, g.skipped), (3, 3, 300));
        // No new stall: a later gap is all lost.
        g.push_declared(310, 300);
        assert_eq!((g.lost, g.skipped), (7, 300));
        // A sample out of order changes neither the expectation nor the total.
        g.push_declared(306, 300);
        g.push_declared(313, 302);
        assert_eq!((g.out_of_order, g.lost, g.skipped), (1, 7, 302));
    }
}
