//! Waking up before the measurement instead of after it (real time).
//!
//! A controller that blocks on `measurement.ready` is woken by the plant's notification, which
//! on a virtual machine means waking a halted vCPU: the project's 2-vCPU VM gave that wake-up a
//! p99 of 391 us and a p99.9 of 917 us, and it was the cause of three quarters of the loop's
//! missed cycles (the `wake` segment, `common::round_trip`). The plant publishes measurement k at
//! its release, `start + k * tick`, so its arrival can be foreseen: the controller sleeps on the
//! clock until [`LEAD_NS`] before it, then looks for it without blocking for at most
//! [`LEAD_NS`] + [`GRACE_NS`], and only then blocks on the notification as before. The timer's own
//! lateness is hidden by the lead, and the spin is bounded: at most 150 us of each 1 ms period,
//! so a controller at SCHED_FIFO never keeps a core from the rest of the machine for longer.
//!
//! The plant's release grid is learnt from the measurements themselves: the smallest
//! `stamp_ns - t_ns` seen is the publish time of tick 0 (plus the plant's shortest publish delay).
//! A measurement link with jitter arrives off the grid, so then the controller does not anticipate.

/// How long before the foreseen arrival the controller wakes [ns].
pub const LEAD_NS: u64 = 50_000;
/// How long after the foreseen arrival it keeps looking before it blocks [ns].
pub const GRACE_NS: u64 = 100_000;

/// The foreseen arrival of the next measurement.
#[derive(Debug, Clone, Copy, Default)]
pub struct Anticipator {
    /// `min(stamp_ns - t_ns)` over the measurements seen: the publish time of plant time 0 [ns].
    origin: Option<u64>,
    /// The newest plant time seen [ns].
    newest: u64,
    /// The plant's tick [ns].
    tick: u64,
}

impl Anticipator {
    /// An anticipator for a plant of tick `tick_ns`.
    pub fn new(tick_ns: u64) -> Self {
        Self {
            tick: tick_ns,
            ..Self::default()
        }
    }

    /// Learns from a measurement of plant time `t_ns` published at `stamp_ns`.
    pub fn saw(&mut self, t_ns: u64, stamp_ns: u64) {
        let origin = stamp_ns.saturating_sub(t_ns);
        self.origin = Some(self.origin.map_or(origin, |o| o.min(origin)));
        self.newest = self.newest.max(t_ns);
    }

    /// When the next measurement should be published, once one was seen.
    pub fn next_ns(&self) -> Option<u64> {
        self.origin
            .map(|o| o.saturating_add(self.newest).saturating_add(self.tick))
    }

    /// What to do at `now_ns`: sleep until a time, look (spin) until a time, or block.
    pub fn plan(&self, now_ns: u64) -> Plan {
        let Some(next) = self.next_ns() else {
            return Plan::Block;
        };
        let wake = next.saturating_sub(LEAD_NS);
        let give_up = next.saturating_add(GRACE_NS);
        if now_ns < wake {
            Plan::SleepUntil(wake)
        } else if now_ns < give_up {
            Plan::LookUntil(give_up)
        } else {
            Plan::Block
        }
    }
}

/// What [`Anticipator::plan`] says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plan {
    /// Sleep on the clock until then.
    SleepUntil(u64),
    /// Look for the measurement without blocking until then.
    LookUntil(u64),
    /// Block on the plant's notification.
    Block,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_next_arrival_is_on_the_plants_grid_from_the_earliest_publish() {
        let mut a = Anticipator::new(1_000_000);
        assert_eq!(a.plan(0), Plan::Block, "nothing seen yet");
        // Tick 0 published 30 us after the release at 5 ms; tick 1 late by 400 us.
        a.saw(0, 5_030_000);
        a.saw(1_000_000, 6_430_000);
        // The grid is the earliest: tick 2 due at 7.03 ms.
        assert_eq!(a.next_ns(), Some(7_030_000));
        assert_eq!(a.plan(6_500_000), Plan::SleepUntil(6_980_000));
        assert_eq!(a.plan(6_980_000), Plan::LookUntil(7_130_000));
        assert_eq!(a.plan(7_130_000), Plan::Block);
        // An older measurement (a delayed one) does not move the next arrival back.
        a.saw(500_000, 9_000_000);
        assert_eq!(a.next_ns(), Some(7_030_000));
    }
}
