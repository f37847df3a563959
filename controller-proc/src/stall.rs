//! Fault injection: a controller that stalls for N ticks at a given measurement.
//!
//! * **Lockstep**: the answers to measurements `at..at+N` carry `ForceCommand::MISSED`. The
//!   controller still updates on each of them (its state advances exactly as without the
//!   stall), only its force is withheld: the plant holds the last force and counts exactly N
//!   missed cycles. This keeps the run deterministic and equal to an in-process run whose plant
//!   drops those N commands. (A missed cycle is counted only after the plant has applied a first
//!   command, so `at` must be past the first answer to count all N.)
//! * **Real time**: the controller sleeps N periods before answering the first measurement
//!   with `seq >= at`, as a real stalled controller would; what the plant misses then depends on
//!   timing.

/// An injected stall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stall {
    /// The measurement sequence number it starts at.
    pub at: u64,
    /// Its length [ticks], >= 1.
    pub ticks: u64,
}

impl Stall {
    /// Lockstep: whether the answer to measurement `seq` is flagged missed.
    pub fn flags(&self, seq: u64) -> bool {
        (self.at..self.at.saturating_add(self.ticks)).contains(&seq)
    }
}

/// Real time: the one sleep of a stall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StallOnce {
    stall: Stall,
    done: bool,
}

impl StallOnce {
    /// Arms `stall`.
    pub fn new(stall: Stall) -> Self {
        Self { stall, done: false }
    }

    /// How long to sleep before answering measurement `seq` [ns] with a tick of `tick_ns`:
    /// `ticks * tick_ns` for the first `seq >= at` (so a lost measurement `at` does not cancel
    /// the stall), 0 otherwise.
    pub fn sleep_ns(&mut self, seq: u64, tick_ns: u64) -> u64 {
        if self.done || seq < self.stall.at {
            return 0;
        }
        self.done = true;
        self.stall.ticks.saturating_mul(tick_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lockstep_flags_exactly_n_answers() {
        let s = Stall { at: 10, ticks: 3 };
        let flagged: Vec<u64> = (0..20).filter(|&q| s.flags(q)).collect();
        assert_eq!(flagged, [10, 11, 12]);
    }

    #[test]
    fn real_time_sleeps_once() {
        let mut s = StallOnce::new(Stall { at: 10, ticks: 3 });
        assert_eq!(s.sleep_ns(9, 1_000_000), 0);
        // 11 arrives first (10 was lost): the stall still happens, once.
        assert_eq!(s.sleep_ns(11, 1_000_000), 3_000_000);
        assert_eq!(s.sleep_ns(12, 1_000_000), 0);
    }
}
