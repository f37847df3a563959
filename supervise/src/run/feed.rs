//! Where the run's records come from and where they go.

use anyhow::Result;
use link::Clock;
use link::protocol::MonitorPorts;
use observe::analysis::RunAnalysis;
use observe::timing::TimingLog;
use record::{Record, RecordMode, Recorder};
use runtime::now_ns;

/// The newest truth received.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Last {
    pub(super) tick: u64,
    pub(super) t_ns: u64,
    pub(super) missed: u64,
}

/// Takes every sample that has arrived on the four data links into `sink`, each stamped with
/// the time the monitor began reading its link in this pass (so every sample of a lockstep
/// batch has the same receive time); whether there was any.
pub(super) fn drain(ports: &mut MonitorPorts, sink: &mut Sink, last: &mut Last) -> Result<bool> {
    let mut any = false;
    let mut now = now_ns();
    any |= ports
        .measurement
        .drain(|m| sink.take(Record::Measurement(*m, now)))?;
    now = now_ns();
    any |= ports.truth.drain(|t| {
        *last = Last {
            tick: t.seq,
            t_ns: t.t_ns,
            missed: t.missed_cycles,
        };
        sink.take(Record::Truth(*t, now));
    })?;
    now = now_ns();
    any |= ports
        .command
        .drain(|c| sink.take(Record::Command(*c, now)))?;
    now = now_ns();
    any |= ports
        .telemetry
        .drain(|t| sink.take(Record::Telemetry(*t, now)))?;
    Ok(any)
}

/// Where every received sample goes, in order: the analysis, the timing log, the recorder
/// (which writes what the recording mode keeps; the analysis and the timing log see all).
pub(super) struct Sink {
    pub(super) analysis: RunAnalysis,
    pub(super) timing: TimingLog,
    pub(super) recorder: Recorder,
    pub(super) clock: Clock,
    pub(super) mode: RecordMode,
}

impl Sink {
    /// The first write error of the recording or the timing log, naming the file.
    pub(super) fn failure(&self) -> Option<String> {
        self.recorder
            .failure()
            .map(str::to_owned)
            .or_else(|| self.timing.failure())
    }

    pub(super) fn take(&mut self, r: Record) {
        let samples = observe::timing::samples(&r, self.clock);
        self.timing.record_samples(&samples);
        self.analysis.push_timed(&r, &samples);
        if self.mode.keeps(&r) {
            self.recorder.push(r);
        }
    }
}
