//! Where a run's records come from ([`Source`]) and where they go ([`Consumers`]): the
//! [`Feed`] joins the two, and every phase that reads the links (the live loop, the stop, the
//! last pass) reads them through it.
//!
//! The consumers, each bounded where it can fall behind, none blocking the loop in real time:
//! * the fold (`observe::analysis::RunAnalysis`): in memory; the status line reads it live and
//!   the report is built from it, so it is held by type;
//! * the recording ([`Recording`], `run.mcap`): a queue of bounded length to its writer thread;
//!   in real time a full queue drops the batch and counts it (`recorder_queue` in the report),
//!   in lockstep it waits (a lockstep run loses nothing); held by type, since its drops and the
//!   provenance are written into it at the end;
//! * the others, in [`Consumers::others`], each made in its file `run/NAME.rs`: the timing log
//!   (`timing_log.rs`, `timing.hlog`: in memory, one interval of a few kB written per second
//!   through a buffered file).
//!
//! # Adding a consumer
//! Write one file, `supervise/src/run/NAME.rs`, as `timing_log.rs` is: a type that implements
//! [`observe::consumer::Consumer`], made by `pub(super) fn create(plan: &Plan) -> Result<…>`.
//! Where it can fall behind it holds a bounded queue, never waits on it in real time, and counts
//! what it drops in `dropped` (the report lists the count under its `name` when not 0, and a
//! lockstep run that lost anything fails). Then add one line to the list in
//! [`Consumers::new`], after the timing log's:
//!
//! ```text
//!             Box::new(super::NAME::create(plan)?),
//! ```
//!
//! and, as for every new file, its `mod NAME;` beside the other modules in `run/mod.rs`. It
//! then sees every record, live, in order; its `pass` is called after every pass of the loop,
//! its `failure` stops the run as a failed write does, and its `finish` is called once the
//! children have stopped, before the report.
//!
//! # Adding a source
//! A source other than the iceoryx2 taps (a network tap) implements [`Source`] and is polled
//! in [`Feed::read`] after the taps; its records reach every consumer the same way. The taps
//! stay the run's control: its events, and the peers' Stop.

use super::foxglove::LiveView;
use super::plan::Plan;
use anyhow::Result;
use link::Clock;
use link::protocol::MonitorPorts;
use observe::analysis::RunAnalysis;
use observe::consumer::Consumer;
use observe::timing::Samples;
use record::{PROVENANCE_METADATA_NAME, Record, RecordMode, RecordStats, Recorder, RunMetadata};
use runtime::now_ns;

/// Where a run's records come from.
pub trait Source {
    /// Hands every record that has arrived since the last poll to `take`, in the order read,
    /// each stamped with its receive time (the MCAP `log_time`); whether there was any.
    ///
    /// # Errors
    /// A link that can no longer be read.
    fn poll(&mut self, take: &mut dyn FnMut(Record)) -> Result<bool>;
}

/// The monitor's taps of the four data links and its events subscriber. Each sample is stamped
/// with the time the monitor began reading its link in this pass (so every sample of a lockstep
/// batch has the same receive time), each event with the time it was read.
impl Source for MonitorPorts {
    fn poll(&mut self, take: &mut dyn FnMut(Record)) -> Result<bool> {
        let mut any = false;
        let mut now = now_ns();
        any |= self
            .measurement
            .drain(|m| take(Record::Measurement(*m, now)))?;
        now = now_ns();
        any |= self.truth.drain(|t| take(Record::Truth(*t, now)))?;
        now = now_ns();
        any |= self.command.drain(|c| take(Record::Command(*c, now)))?;
        now = now_ns();
        any |= self.telemetry.drain(|t| take(Record::Telemetry(*t, now)))?;
        self.events.poll_with(|e| {
            take(Record::Event(*e, now_ns()));
            any = true;
        })?;
        Ok(any)
    }
}

/// `run.mcap`: the recorder, given what the recording mode keeps (the other consumers see
/// every record).
pub(super) struct Recording {
    recorder: Recorder,
    mode: RecordMode,
}

impl Recording {
    /// Writes the provenance after every record and closes the file (the end of a run).
    pub(super) fn close(mut self, provenance: RunMetadata) -> Result<RecordStats> {
        self.recorder.metadata(PROVENANCE_METADATA_NAME, provenance);
        self.recorder.finish()
    }
}

impl Consumer for Recording {
    fn name(&self) -> &'static str {
        "run.mcap"
    }

    fn push(&mut self, r: &Record, _samples: &Samples) {
        if self.mode.keeps(r) {
            self.recorder.push(*r);
        }
    }

    fn pass(&mut self, _now_ns: u64, idle: bool) {
        if idle {
            self.recorder.flush_batch();
        }
    }

    fn failure(&self) -> Option<String> {
        self.recorder.failure().map(str::to_owned)
    }

    fn dropped(&self) -> u64 {
        self.recorder.dropped()
    }

    /// Hands over the last batch: what the recorder dropped is final.
    fn finish(&mut self) -> Result<()> {
        self.recorder.flush_batch();
        Ok(())
    }
}

/// Every consumer of a run's records: each record goes to all, in the order received.
pub(super) struct Consumers {
    /// The fold: the status line and the report read it.
    pub(super) analysis: RunAnalysis,
    /// The recording: its drops and the provenance go into it last.
    pub(super) recording: Recording,
    /// The others: the timing log, and any added (see the module docs).
    pub(super) others: Vec<Box<dyn Consumer>>,
    /// The live view (`--live`): it reads the fold once a second (`super::foxglove`).
    pub(super) live: Option<LiveView>,
    clock: Clock,
    /// The children ran on another host (`--remote`): no timer compares the two clocks.
    across_hosts: bool,
}

impl Consumers {
    /// Creates every consumer of `plan`'s run, writing into its output directory; the
    /// recording begins with the run's metadata, `scenario_toml` and the plan's other
    /// attachments (the rig's calibration).
    pub(super) fn new(plan: &Plan, scenario_toml: &str, live: Option<LiveView>) -> Result<Self> {
        let recorder = Recorder::create_for_run(
            &plan.out.join("run.mcap"),
            plan.metadata(),
            scenario_toml,
            &plan.attachments(),
            plan.when_full,
            plan.split,
            plan.chunks,
        )?;
        let others: Vec<Box<dyn Consumer>> = vec![
            // Every consumer beyond the fold and the recording, a line each, in order.
            Box::new(super::timing_log::create(plan)?),
        ];
        Ok(Self {
            analysis: RunAnalysis::new(&plan.scenario, plan.clock)
                .across_hosts(plan.remote.is_some()),
            recording: Recording {
                recorder,
                mode: plan.record_mode,
            },
            others,
            live,
            clock: plan.clock,
            across_hosts: plan.remote.is_some(),
        })
    }

    /// Every consumer, the fold and the recording first.
    fn all(&mut self) -> impl Iterator<Item = &mut dyn Consumer> {
        [
            &mut self.analysis as &mut dyn Consumer,
            &mut self.recording as &mut dyn Consumer,
        ]
        .into_iter()
        .chain(
            self.others
                .iter_mut()
                .map(|c| &mut **c as &mut dyn Consumer),
        )
    }

    /// Hands `r` to every consumer, with its timing samples.
    pub(super) fn push(&mut self, r: &Record) {
        let mut samples = observe::timing::samples(r, self.clock);
        if self.across_hosts {
            samples = samples.on_one_host();
        }
        for c in self.all() {
            c.push(r, &samples);
        }
        if let Some(l) = &mut self.live {
            l.push(r, &samples);
        }
    }

    /// The end of a pass of the live loop at `now_ns`; `idle`: it found nothing.
    pub(super) fn pass(&mut self, now_ns: u64, idle: bool) {
        for c in self.all() {
            c.pass(now_ns, idle);
        }
        if let Some(l) = &mut self.live {
            l.pass(now_ns, &self.analysis);
        }
    }

    /// The first write error of any consumer, naming the file (the recording's first).
    pub(super) fn failure(&self) -> Option<String> {
        self.recording
            .failure()
            .or_else(|| self.others.iter().find_map(|c| c.failure()))
    }

    /// Every record is pushed: finishes the others (the timing log), then hands the
    /// recording its last batch. The first error of the others, if any: a write error does not
    /// stop the others from finishing.
    pub(super) fn finish(&mut self) -> Result<()> {
        let mut first = Ok(());
        for c in &mut self.others {
            let r = c.finish();
            if first.is_ok() {
                first = r;
            }
        }
        self.recording.finish()?;
        first
    }

    /// What the others dropped, by name, where they dropped anything.
    pub(super) fn others_dropped(&self) -> Vec<(String, u64)> {
        self.others
            .iter()
            .filter(|c| c.dropped() > 0)
            .map(|c| (c.name().to_owned(), c.dropped()))
            .collect()
    }
}

/// The newest truth received.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Last {
    pub(super) tick: u64,
    pub(super) t_ns: u64,
    pub(super) missed: u64,
}

/// A run's source and its consumers, joined.
pub(super) struct Feed {
    /// Every consumer.
    pub(super) consumers: Consumers,
    /// The source, and the run's control: its events, the peers' news.
    pub(super) ports: MonitorPorts,
    /// The newest truth received.
    pub(super) last: Last,
    /// The live parameter changes: current values, and `set` (`params.rs`).
    pub(super) params: super::params::ParamsPort,
}

impl Feed {
    /// After a pass: the live view's parameter changes, if it serves, go to the children.
    pub(super) fn steer(&mut self) {
        if let Some(live) = &mut self.consumers.live {
            live.steer(&mut self.params);
        }
    }

    /// Reads every record that has arrived into every consumer; whether there was any.
    pub(super) fn read(&mut self) -> Result<bool> {
        let Self {
            consumers,
            ports,
            last,
            params,
        } = self;
        ports.poll(&mut |r| {
            if let Record::Truth(t, _) = &r {
                *last = Last {
                    tick: t.seq,
                    t_ns: t.t_ns,
                    missed: t.missed_cycles,
                };
            }
            params.note(&r);
            consumers.push(&r);
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::anyhow;
    use common::control::ControllerKind;
    use common::scenario::Scenario;
    use link::PlantTruth;
    use record::WhenFull;

    /// A consumer beyond the built-in ones: counts what it sees, drops every other record, and
    /// fails to finish if told to.
    struct Counter {
        seen: u64,
        fail: bool,
    }

    impl Consumer for Counter {
        fn name(&self) -> &'static str {
            "counter"
        }

        fn push(&mut self, _r: &Record, _samples: &Samples) {
            self.seen += 1;
        }

        fn dropped(&self) -> u64 {
            self.seen / 2
        }

        fn finish(&mut self) -> Result<()> {
            if self.fail {
                Err(anyhow!("counter {} failed", self.seen))
            } else {
                Ok(())
            }
        }
    }

    #[test]
    fn every_consumer_sees_every_record_and_the_first_error_of_the_others_is_kept() {
        let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        let dir = std::env::temp_dir().join(format!("feed-consumers-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let recorder = Recorder::create(
            &dir.join("run.mcap"),
            RunMetadata::new(),
            &s.to_toml_string(),
            WhenFull::Wait,
        )
        .unwrap();
        let mut consumers = Consumers {
            analysis: RunAnalysis::new(&s, Clock::Lockstep),
            recording: Recording {
                recorder,
                mode: RecordMode::Full,
            },
            others: vec![
                Box::new(Counter {
                    seen: 0,
                    fail: false,
                }),
                Box::new(Counter {
                    seen: 0,
                    fail: true,
                }),
            ],
            live: None,
            clock: Clock::Lockstep,
            across_hosts: false,
        };
        for k in 0..10 {
            let t = PlantTruth {
                seq: k,
                ..PlantTruth::default()
            };
            consumers.push(&Record::Truth(t, k));
            consumers.pass(k, false);
        }
        assert_eq!(consumers.analysis.ticks_so_far(), 10);
        assert_eq!(
            consumers.others_dropped(),
            [("counter".to_owned(), 5), ("counter".to_owned(), 5)]
        );
        assert_eq!(consumers.failure(), None);
        let e = consumers.finish().unwrap_err();
        assert_eq!(e.to_string(), "counter 10 failed");
        let stats = consumers.recording.close(RunMetadata::new()).unwrap();
        assert_eq!(stats.messages["/truth"], 10);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
