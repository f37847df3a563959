//! What every wire driver shares ([`UdpRig`](crate::UdpRig), [`SerialRig`](crate::SerialRig)):
//! how patient it is (its `?key=value` options), how it waits for an answer, and its read round
//! trips.

use std::time::Duration;

use common::rig::RoundTrip;
use hdrhistogram::Histogram;
use runtime::{Sleep, sleep_until};

/// How the driver waits: lockstep waits for each answer, real time at most a fraction of a
/// tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Wait for every answer (up to the driver's `patience`).
    Lockstep,
    /// Wait at most the driver's `reply_timeout`.
    Realtime,
}

/// Spin this long before sleeping while waiting for an answer [ns].
pub(crate) const SPIN_NS: u64 = 5_000;
/// Sleep this long between polls once the answer is late [ns]. A sleep, not a yield: on a
/// loaded two-core machine the rig (or its emulator) may need this very core to answer, and
/// `sched_yield` does not give it away.
pub(crate) const POLL_NS: u64 = 10_000;
/// Lockstep: re-send an unanswered request this often [ns].
pub(crate) const RETRANSMIT_NS: u64 = 50_000_000;

/// One wait step of a poll loop that started at `start_ns`: spin at first, then sleep a poll
/// (never past `deadline_ns`).
pub(crate) fn pause(start_ns: u64, now_ns: u64, deadline_ns: u64) {
    if now_ns - start_ns < SPIN_NS {
        std::hint::spin_loop();
    } else {
        sleep_until((now_ns + POLL_NS).min(deadline_ns), Sleep::Absolute);
    }
}

/// Missing readings in a row that mean the link is lost, by default: 50, 50 ms at 1 kHz. Below
/// the shortest measurement outage the paper's cases 1-2 ride through (a dropout burst of 74
/// samples, case 2's CHSMC; 88-265 for the others, `docs/watchdog-evidence.md` section 3), and
/// a stale force held for it moves the cart at most 57 mm (114 mm with braking, a worst-case
/// 30 N from rest, the same section's physics): the `watchdog`'s bench bound. It is 5 times the
/// plant's longest stall on the idle project VM (10 ms); 10, the first default, tripped
/// `link_lost` beside `stress-ng --cpu 2` within 2-10 s on both the UDP and the serial emulator
/// (`scripts/bench-serial.py`, BENCHMARKS.md "The serial line"), which a vCPU the hypervisor
/// holds for 10 ms is enough for.
pub const DEFAULT_LOST_AFTER: u32 = 50;

/// A driver's patience, its `?reply_us=N&lost_after=N&patience_ms=N` options.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Patience {
    /// Real time: the longest wait for a reading within a tick.
    pub reply_timeout: Duration,
    /// Missing readings in a row that mean the link is lost ([`DEFAULT_LOST_AFTER`]).
    pub lost_after: u32,
    /// Lockstep: the longest wait for one reading before it counts as missing (default 2 s).
    pub patience: Duration,
}

impl Patience {
    /// The defaults, with a real-time reply timeout of `reply_timeout`.
    pub const fn new(reply_timeout: Duration) -> Self {
        Self {
            reply_timeout,
            lost_after: DEFAULT_LOST_AFTER,
            patience: Duration::from_secs(2),
        }
    }

    /// Takes one `key=value` option if it is one of patience's (`Ok(false)`: not one of them).
    pub fn option(&mut self, k: &str, n: u64) -> Result<bool, String> {
        match k {
            "reply_us" => self.reply_timeout = Duration::from_micros(n),
            "lost_after" => {
                self.lost_after =
                    u32::try_from(n).map_err(|_| format!("option lost_after = {n}: too big"))?;
            }
            "patience_ms" => self.patience = Duration::from_millis(n),
            _ => return Ok(false),
        }
        Ok(true)
    }

    /// `reply_us=N&lost_after=N&patience_ms=N`.
    pub fn to_query(&self) -> String {
        format!(
            "reply_us={}&lost_after={}&patience_ms={}",
            self.reply_timeout.as_micros(),
            self.lost_after,
            self.patience.as_millis()
        )
    }
}

/// The `key=value` options of a query (`a=1&b=2`), each a whole number >= 1, in order.
pub fn query_options(query: &str) -> Result<Vec<(&str, u64)>, String> {
    query
        .split('&')
        .filter(|kv| !kv.is_empty())
        .map(|kv| {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| format!("option '{kv}' is not KEY=VALUE"))?;
            let n: u64 = v
                .parse()
                .map_err(|_| format!("option {k} = '{v}': not a whole number"))?;
            if n == 0 {
                return Err(format!("option {k} = 0: must be >= 1"));
            }
            Ok((k, n))
        })
        .collect()
}

/// The read round trips of a driver (request sent to reading received).
#[derive(Debug)]
pub(crate) struct RoundTrips(Option<Histogram<u64>>);

impl RoundTrips {
    pub(crate) fn new() -> Self {
        // 1 ns to 60 s at 3 significant digits; `None` only if hdrhistogram refused it.
        Self(Histogram::new_with_bounds(1, 60_000_000_000, 3).ok())
    }

    pub(crate) fn record(&mut self, ns: u64) {
        if let Some(h) = &mut self.0 {
            h.saturating_record(ns.max(1));
        }
    }

    pub(crate) fn summary(&self) -> Option<RoundTrip> {
        let h = self.0.as_ref()?;
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1_000.0;
        Some(RoundTrip {
            count: h.len(),
            p50_us: us(0.5),
            p90_us: us(0.9),
            p99_us: us(0.99),
            p999_us: us(0.999),
            max_us: h.max() as f64 / 1_000.0,
        })
    }
}
