//! The network's round trip, timed by the monitor's end: a query to the rig box's bridge every
//! [`PING_EVERY`], answered there on zenoh's own thread, both ends on this host's clock.

use hdrhistogram::Histogram;
use link::protocol::remote::RoundTrips;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How often the round trip is timed: 10 a second, a few hundred bytes a second each way.
pub const PING_EVERY: Duration = Duration::from_millis(100);
/// An answer later than this is counted unanswered.
const PING_TIMEOUT: Duration = Duration::from_secs(1);

/// The timer.
pub struct Pinger {
    key: String,
    last: Option<Instant>,
    times: Arc<Mutex<(Histogram<u64>, u64)>>,
    asked: u64,
}

impl Pinger {
    /// Times the round trip to the queryable `key`.
    ///
    /// # Panics
    /// Never: the histogram's bounds are constants hdrhistogram accepts.
    pub fn new(key: String) -> Self {
        Self {
            key,
            last: None,
            times: Arc::new(Mutex::new((
                Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("constant bounds"),
                0,
            ))),
            asked: 0,
        }
    }

    /// Asks again if [`PING_EVERY`] has passed; never waits for the answer.
    pub fn tick(&mut self, session: &zenoh::Session) {
        if self.last.is_some_and(|t| t.elapsed() < PING_EVERY) {
            return;
        }
        let sent = Instant::now();
        self.last = Some(sent);
        let times = self.times.clone();
        let asked = session
            .get(&self.key)
            .consolidation(zenoh::query::ConsolidationMode::None)
            // As the data go: at once, at their priority.
            .express(true)
            .priority(crate::net::PRIORITY)
            .timeout(PING_TIMEOUT)
            .callback(move |reply| {
                if reply.result().is_ok()
                    && let Ok(mut t) = times.lock()
                {
                    let ns = u64::try_from(sent.elapsed().as_nanos()).unwrap_or(u64::MAX);
                    let _ = t.0.record(ns.max(1));
                    t.1 += 1;
                }
            })
            .wait();
        if asked.is_ok() {
            self.asked += 1;
        }
    }

    /// The round trips so far.
    pub fn round_trips(&self) -> RoundTrips {
        let Ok(t) = self.times.lock() else {
            return RoundTrips::default();
        };
        let (h, answered) = (&t.0, t.1);
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
        RoundTrips {
            count: answered,
            p50: us(0.5),
            p99: us(0.99),
            p999: us(0.999),
            max: h.max() as f64 / 1e3,
            // The last one may still be on its way.
            unanswered: self.asked.saturating_sub(answered).saturating_sub(1),
        }
    }
}
