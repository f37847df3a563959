//! Fault injection: a controller that stalls for N ticks at a given measurement, as the
//! scenario's `faults.stall` ([`Stall`], defined in `common` with its semantics) or the
//! `--stall-at/--stall-ticks` flags say.
//!
//! * **Lockstep**: the answers to the stalled measurements carry `ForceCommand::MISSED`
//!   ([`Stall::withholds`]), exactly as `common::sim::simulate` withholds them.
//! * **Real time**: the controller sleeps N periods before answering the first measurement
//!   with `seq >= at_seq` ([`StallOnce`]).

pub use common::faults::Stall;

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
    /// `ticks * tick_ns` for the first `seq >= at_seq` (so a lost measurement `at` does not cancel
    /// the stall), 0 otherwise.
    pub fn sleep_ns(&mut self, seq: u64, tick_ns: u64) -> u64 {
        if self.done || seq < self.stall.at_seq {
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
    fn real_time_sleeps_once() {
        let mut s = StallOnce::new(Stall {
            at_seq: 10,
            ticks: 3,
        });
        assert_eq!(s.sleep_ns(9, 1_000_000), 0);
        // 11 arrives first (10 was lost): the stall still happens, once.
        assert_eq!(s.sleep_ns(11, 1_000_000), 3_000_000);
        assert_eq!(s.sleep_ns(12, 1_000_000), 0);
    }
}
