//! How a loop waits for its peer: [`pause`], one spin, yield, nap or block as its [`Wait`] and
//! [`Clock`] say, and the times it goes by.

use std::time::Duration;

use runtime::SPIN_BOUND_NS;

use super::mode::{Clock, Wait};
use crate::transport::{LinkError, Listener};

/// [`Wait::Spin`]: how long a spinner spins before it starts yielding the core [ns]. With three
/// busy processes on two cores, a spinner that never yields is preempted for a whole timeslice.
pub const YIELD_AFTER_NS: u64 = 5_000;
/// [`Wait::Hybrid`]: how long to spin before blocking [ns].
pub const HYBRID_SPIN_NS: u64 = 50_000;
/// [`Wait::Hybrid`]: the block timeout before re-checking.
pub const HYBRID_BLOCK: Duration = Duration::from_millis(1);
/// [`Wait::Event`]: the block timeout before re-checking.
pub const EVENT_BLOCK: Duration = Duration::from_millis(100);

/// One pause of a loop that waits for its peer, `idle_ns` after it last had work: spin, yield
/// or block on `listener` as `wait` says. Without a listener, `Event` and `Hybrid` spin. A
/// spinner naps once its peer is [`SPIN_BOUND_NS`] late, in lockstep ([`runtime::NAP`] at a
/// time) and on a real-time thread ([`runtime::RT_NAP`], long enough to leave the core):
/// - in lockstep, a peer that late has lost its core (to the monitor, its MCAP writer, or
///   another program); a yielding spinner keeps its own core busy with nothing, while a
///   sleeping one leaves it idle, so the kernel moves the peer onto it at once;
/// - at real-time priority, a yield leaves the core to no normal process
///   ([`runtime::realtime_thread`]): a real-time spinner that only yields starves the monitor,
///   and every other program, for as long as its peer is silent.
///
/// `true` when it blocked on `listener` and a wake-up, not the timeout, ended the block.
pub fn pause(
    wait: Wait,
    clock: Clock,
    listener: Option<&Listener>,
    idle_ns: u64,
) -> Result<bool, LinkError> {
    match (wait, listener) {
        (Wait::Event, Some(l)) => l.wait(EVENT_BLOCK),
        (Wait::Hybrid, Some(l)) if idle_ns >= HYBRID_SPIN_NS => l.wait(HYBRID_BLOCK),
        // The policy is read only past the bound, where a system call follows anyway.
        _ if idle_ns >= SPIN_BOUND_NS => {
            let realtime = runtime::realtime_thread();
            if realtime {
                std::thread::sleep(runtime::RT_NAP);
            } else if clock == Clock::Lockstep {
                std::thread::sleep(runtime::NAP);
            } else {
                std::thread::yield_now();
            }
            Ok(false)
        }
        _ if idle_ns >= YIELD_AFTER_NS => {
            std::thread::yield_now();
            Ok(false)
        }
        _ => {
            std::hint::spin_loop();
            Ok(false)
        }
    }
}
