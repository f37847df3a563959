//! [`Consumer`]: what takes a run's records one by one, in the order they were received, with
//! their timing samples. The fold ([`RunAnalysis`]) and the timing log ([`TimingLog`]) are two;
//! `supervise` feeds them, and the recording, live, and a newcomer is one more implementation
//! (see `supervise::run::feed`). Offline code can feed the same consumers from a file, as
//! `monitor analyze` feeds the fold.
//!
//! The rules, for a consumer fed live: `push` never blocks the loop in real time and never
//! fails (a consumer that writes keeps its first error for [`Consumer::failure`] and
//! [`Consumer::finish`]); one that can fall behind holds a bounded queue and counts what it
//! could not keep ([`Consumer::dropped`]).

use crate::analysis::RunAnalysis;
use crate::timing::{Samples, TimingLog};
use anyhow::Result;
use record::Record;

/// What takes a run's records; see the module docs.
pub trait Consumer {
    /// Its name, for what is said of it (`timing.hlog`).
    fn name(&self) -> &str;

    /// Takes the next record, in the order received, with its timing samples
    /// ([`crate::timing::samples`] of it, taken once for every consumer).
    fn push(&mut self, r: &Record, samples: &Samples);

    /// Once per pass of the live loop, after that pass's records: `now_ns` is the
    /// `CLOCK_MONOTONIC` time then, `idle` whether the pass found nothing (a time to hand over
    /// what is held back in a batch). Offline, nothing calls it.
    fn pass(&mut self, now_ns: u64, idle: bool) {
        let _ = (now_ns, idle);
    }

    /// Its first error (naming its file), as soon as it happened: the run stops on it.
    fn failure(&self) -> Option<String> {
        None
    }

    /// The records it could not keep (a full queue) so far; 0 for one that cannot fall behind.
    fn dropped(&self) -> u64 {
        0
    }

    /// Every record is pushed: writes what is left; the first error of the run, if any.
    ///
    /// # Errors
    /// The first write error of the consumer, naming its file.
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}

/// The fold: in memory, of a size set by its histograms and the run's events.
impl Consumer for RunAnalysis {
    fn name(&self) -> &'static str {
        "analysis"
    }

    fn push(&mut self, r: &Record, samples: &Samples) {
        self.push_timed(r, samples);
    }
}

/// `timing.hlog`: in memory between intervals; one interval (a few kB through a buffered file)
/// written per second, on the pass that closes it.
impl Consumer for TimingLog {
    fn name(&self) -> &'static str {
        "timing.hlog"
    }

    fn push(&mut self, _r: &Record, samples: &Samples) {
        self.record_samples(samples);
    }

    fn pass(&mut self, now_ns: u64, _idle: bool) {
        self.tick(now_ns);
    }

    fn failure(&self) -> Option<String> {
        TimingLog::failure(self)
    }

    fn finish(&mut self) -> Result<()> {
        TimingLog::finish(self)
    }
}
