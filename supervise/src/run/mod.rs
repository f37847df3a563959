//! `monitor run`: builds the scenario, starts `controller-proc` and
//! `plant-proc`, waits for every link, records everything until the plant
//! stops, and writes the report.

use crate::baseline::Baseline;
use crate::rig_choice::{RigChoice, start_emulator};
use crate::status::Status;
use anyhow::{Context, Result, bail};
use link::protocol::{ControllerStats, MonitorPorts, PlantStats, read_stats};
use link::{Clock, Link, RunEventKind, Sender, ServiceNames, Wait};
use observe::BadInput;
use observe::analysis::RunAnalysis;
use observe::provenance::{Resident, RunFacts};
use observe::report::Report;
use observe::timing::TimingLog;
use observe::verdict::Limits;
use record::{
    COMPRESSION_KEY, Chunks, PROVENANCE_METADATA_NAME, RECORD_MODE_KEY, Record, Recorder, WhenFull,
};
use runtime::{ChildGuard, Shutdown, now_ns};

mod args;
mod children;
mod feed;
mod finish;
mod plan;
mod prepare;
pub use args::*;
use children::{failed_children, failures, stop_reading};
use feed::{Last, Sink, drain};
use finish::losses;
use plan::bin_path;
pub use prepare::RUN_FILES;
use prepare::{other_runs_files, prepare_out_dir};
use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

/// How long the monitor sleeps when every queue is empty.
const IDLE_POLL: Duration = Duration::from_micros(200);
/// The same in lockstep, where the taps hold 4096 samples of each link (more than 10 ms of a
/// run at full speed): each wake-up of the monitor takes a core from the plant or the
/// controller, so it wakes less often and takes more at once.
const LOCKSTEP_IDLE_POLL: Duration = Duration::from_millis(1);
/// How often the monitor looks for its links while they come up: often, since the plant's
/// first tick waits for the monitor's Ready (a look costs a few microseconds).
const LINK_POLL: Duration = Duration::from_micros(100);
/// How long a child gets to exit by itself, and again after SIGTERM, at the end of a run.
const CHILD_EXIT_GRACE: Duration = Duration::from_secs(3);
/// How often the monitor checks whether a child has died, whether data arrives or not.
const CHILD_CHECK: Duration = Duration::from_millis(20);
/// How long the monitor keeps recording after a child crashed, waiting for the plant's Stop.
const CRASH_GRACE: Duration = Duration::from_secs(1);
/// How often the resident memory of the processes is read.
const RESIDENT_EVERY: Duration = Duration::from_secs(1);
/// How long the children get to stop after a Ctrl-C or SIGTERM.
const STOP_GRACE: Duration = Duration::from_secs(5);

/// What a run is judged against and measured beside, beyond its options (`monitor soak`).
#[derive(Debug, Clone, Default)]
pub struct Extras {
    /// The limits of the verdict.
    pub limits: Limits,
    /// The bare loop measured just before, in the same sitting.
    pub baseline: Option<Baseline>,
    /// The competing load that runs beside the loop, described.
    pub load: Option<String>,
}

/// What a run ended with.
pub struct Outcome {
    /// The report.
    pub report: Report,
    /// Limits that were exceeded (exit code 3).
    pub violations: Vec<String>,
}

/// Runs `monitor run`.
pub fn run(a: &RunArgs, shutdown: &Shutdown) -> Result<Outcome> {
    let extras = Extras {
        limits: a.limits(),
        ..Extras::default()
    };
    run_with(a, shutdown, &extras)
}

/// Runs as [`run`] does, judged against `extras.limits` and with its other facts in the report.
#[allow(clippy::too_many_lines)] // one linear sequence: start, wait, record, stop, report
pub fn run_with(a: &RunArgs, shutdown: &Shutdown, extras: &Extras) -> Result<Outcome> {
    // The start of the report's `startup_ms`.
    let started_ns = now_ns();
    let scenario = build_scenario(a)?;
    check_options(a)?;
    for off in scenario
        .safety
        .rules_off(scenario.steps(), scenario.tick_ns())
    {
        eprintln!("monitor: warning: SAFETY RULE OFF for the whole run: {off}");
    }
    let machine = runtime::Machine::probe();
    // Find both children before anything is written.
    let plant_bin = bin_path(a.bin_dir.as_deref(), "plant-proc")?;
    let controller_bin = bin_path(a.bin_dir.as_deref(), "controller-proc")?;
    let emulator_bin = (a.rig == RigChoice::Emulator)
        .then(|| bin_path(a.bin_dir.as_deref(), "rig-emulator"))
        .transpose()?;
    let prefix = a.prefix.clone().unwrap_or_else(link::fresh_run_id);
    let names = ServiceNames::new(&prefix).map_err(|e| BadInput(format!("--prefix: {e}")))?;
    // Read, not touched, until the prefix is this run's.
    let others = other_runs_files(&a.out, a.force)?;
    let link = Link::open("monitor")?;
    // A prefix held by a live run is refused before anything of this run exists: the other
    // run is not touched.
    link.claim(&names).map_err(|e| BadInput(e.to_string()))?;
    let mut ports =
        MonitorPorts::open(&link, &names, a.clock).context("opening the monitor's ports")?;
    // Two monitors started on one prefix at the same instant both got past the first check.
    link.claim(&names).map_err(|e| BadInput(e.to_string()))?;
    // Only now is anything written: a refused run leaves its --out as it found it.
    prepare_out_dir(&a.out, &others)?;
    let scenario_toml = scenario.to_toml_string();
    let scenario_path = a.out.join("scenario.toml");
    std::fs::write(&scenario_path, &scenario_toml)
        .with_context(|| format!("writing {}", scenario_path.display()))?;

    let wait = a.wait.unwrap_or(match a.clock {
        Clock::Realtime => Wait::Event,
        Clock::Lockstep => Wait::Spin,
    });
    let chunks = a
        .record
        .compression
        .unwrap_or(Chunks::default_for(a.clock == Clock::Lockstep));
    let meta = BTreeMap::from([
        ("scenario".to_owned(), scenario.name.clone()),
        (
            "case".to_owned(),
            scenario
                .case
                .map_or_else(|| "-".to_owned(), |c| c.to_string()),
        ),
        (
            "controller".to_owned(),
            scenario.controller.kind().name().to_owned(),
        ),
        ("seed".to_owned(), scenario.seed.to_string()),
        ("clock".to_owned(), a.clock.name().to_owned()),
        ("rig".to_owned(), a.rig.to_string()),
        ("controller_wait".to_owned(), wait.name().to_owned()),
        ("prefix".to_owned(), prefix.clone()),
        (
            "pendulum_hil_version".to_owned(),
            env!("CARGO_PKG_VERSION").to_owned(),
        ),
        (
            "payload_version".to_owned(),
            link::PAYLOAD_VERSION.to_string(),
        ),
        ("transport".to_owned(), link::TRANSPORT_VERSION.to_owned()),
        ("rate_hz".to_owned(), scenario.rate_hz.to_string()),
        ("duration_s".to_owned(), scenario.duration_s.to_string()),
        (RECORD_MODE_KEY.to_owned(), a.record.mode.name()),
        (COMPRESSION_KEY.to_owned(), chunks.name().to_owned()),
    ]);
    // Lockstep loses nothing: a writer that falls behind slows the loop down, through the
    // monitor's Block subscribers, down to the plant. Real time never waits for a disk.
    let when_full = match a.clock {
        Clock::Lockstep => WhenFull::Wait,
        Clock::Realtime => WhenFull::Drop,
    };
    let mcap_path = a.out.join("run.mcap");
    let recorder = Recorder::create_for_run(
        &mcap_path,
        meta,
        &scenario_toml,
        when_full,
        a.record.split,
        chunks,
    )?;
    let timing = TimingLog::create(&a.out.join("timing.hlog"), SystemTime::now())?;

    let rt = RtPlan::of(a);
    let spawn = |proc_name: &str, extra: &[String]| -> Result<ChildGuard> {
        let bin = if proc_name == "plant-proc" {
            &plant_bin
        } else {
            &controller_bin
        };
        let log_path = a
            .out
            .join(format!("{}.log", proc_name.trim_end_matches("-proc")));
        let log = std::fs::File::create(&log_path)
            .with_context(|| format!("creating {}", log_path.display()))?;
        let mut cmd = Command::new(bin);
        // Its own process group: a terminal's Ctrl-C reaches the monitor alone, which then
        // stops the plant (the master clock) first and the controller after it. Signalling
        // both at once races: a controller that stops first is "gone" to a running plant.
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        cmd.arg("--prefix")
            .arg(&prefix)
            .arg("--scenario")
            .arg(&scenario_path)
            .arg("--clock")
            .arg(a.clock.name())
            .arg("--stats-out")
            .arg(
                a.out
                    .join(format!("{}.json", proc_name.trim_end_matches("-proc"))),
            )
            .args(extra)
            // Its parent-death signal: a monitor killed outright takes its children with it.
            .arg("--parent-pid")
            .arg(std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log);
        cmd.args(rt.child_args(proc_name == "plant-proc"));
        ChildGuard::spawn(proc_name, &mut cmd)
            .with_context(|| format!("starting {}", bin.display()))
    };
    // The stall, like every fault, reaches the controller through the scenario file.
    let mut ctrl_extra = vec![
        "--wait".to_owned(),
        wait.name().to_owned(),
        "--anticipate".to_owned(),
        a.anticipate.to_string(),
    ];
    if let Some(c) = rt.controller_cpu {
        ctrl_extra.extend(["--cpu".to_owned(), c.to_string()]);
    }
    // The emulator first: the plant opens its session when it starts.
    let emulator = emulator_bin
        .map(|bin| {
            start_emulator(
                &bin,
                &scenario_path,
                &a.out,
                a.startup_timeout,
                &rt.child_args(true),
            )
        })
        .transpose()?;
    let rig = emulator
        .as_ref()
        .map_or(a.rig.to_string(), |e| e.spec.to_string());
    let mut plant_extra = vec![
        "--expect-monitor".to_owned(),
        "--rig".to_owned(),
        rig.clone(),
        "--startup-timeout".to_owned(),
        humantime::format_duration(a.startup_timeout).to_string(),
    ];
    if let Some(c) = rt.plant_cpu {
        plant_extra.extend(["--cpu".to_owned(), c.to_string()]);
    }
    if a.clock == Clock::Lockstep && wait == Wait::Spin {
        plant_extra.extend(["--wait".to_owned(), Wait::Spin.name().to_owned()]);
    }
    let mut children = vec![
        spawn("controller-proc", &ctrl_extra)?,
        spawn("plant-proc", &plant_extra)?,
    ];

    // Wait until every link is up, then say so.
    let t_up = Instant::now();
    while !ports.all_up() {
        if let Some(text) = failed_children(&mut children, &a.out)? {
            bail!("{text}");
        }
        if shutdown.requested() {
            bail!("interrupted before the links came up");
        }
        if t_up.elapsed() > a.startup_timeout {
            bail!(
                "the links did not come up within {} (see {}/plant.log and controller.log)",
                humantime::format_duration(a.startup_timeout),
                a.out.display()
            );
        }
        std::thread::sleep(LINK_POLL);
    }
    // Every sample goes, in the order received, to the analysis, the timing log and the recorder.
    let mut sink = Sink {
        analysis: RunAnalysis::new(&scenario, a.clock),
        timing,
        recorder,
        clock: a.clock,
        mode: a.record.mode,
    };
    // The monitor's own events (real stamps, its own sequence numbers) come back through its
    // events subscriber and are recorded like everyone's.
    ports
        .events
        .publish(RunEventKind::Ready, 0, 0, "monitor ready")?;

    let steps = scenario.steps();
    let mut status = Status::new(
        a.no_progress,
        a.status_every,
        steps,
        scenario.tick_ns(),
        &scenario.safety,
    );
    // Resident memory of every process, at the start and (refreshed while they run) the end.
    let pids: Vec<(String, u32)> = children
        .iter()
        .filter_map(|c| Some((c.name().trim_end_matches("-proc").to_owned(), c.id()?)))
        .chain([("monitor".to_owned(), std::process::id())])
        .collect();
    let mut resident: BTreeMap<String, Resident> = pids
        .iter()
        .filter_map(|(n, pid)| {
            let kb = runtime::machine::resident_kb(*pid)?;
            Some((
                n.clone(),
                Resident {
                    start_kb: kb,
                    end_kb: kb,
                },
            ))
        })
        .collect();
    let mut resident_read = Instant::now();
    let mut last = Last::default();
    let mut forwarded_stop: Option<Instant> = None;
    let mut write_error: Option<String> = None;
    let mut idle_since = Instant::now();
    let mut crash: Option<String> = None;
    let mut children_checked = Instant::now();
    // Whether every child had exited at an earlier pass than this one.
    let mut all_exited = false;

    loop {
        let exited = all_exited;
        let mut any = drain(&mut ports, &mut sink, &mut last)?;
        ports.events.poll_with(|e| {
            sink.take(Record::Event(*e, now_ns()));
            any = true;
        })?;
        let Last {
            tick: last_tick,
            t_ns: last_t_ns,
            missed: last_missed,
        } = last;
        let plant_stopped = ports.events.news().stopped(Sender::Plant);
        sink.timing.tick(now_ns());
        status.update(&sink.analysis, last_tick, last_missed);
        if plant_stopped.is_none() && resident_read.elapsed() >= RESIDENT_EVERY {
            resident_read = Instant::now();
            for (n, pid) in &pids {
                if let (Some(r), Some(kb)) =
                    (resident.get_mut(n), runtime::machine::resident_kb(*pid))
                {
                    r.end_kb = kb;
                }
            }
        }
        // The children are checked at a fixed interval, busy or not: a dead child is noticed
        // within CHILD_CHECK even while the other one still sends.
        if crash.is_none() && children_checked.elapsed() >= CHILD_CHECK {
            children_checked = Instant::now();
            if let Some(text) = failed_children(&mut children, &a.out)? {
                // Informational, to the recording: a failed send must not hide the crash.
                let _ = ports
                    .events
                    .publish(RunEventKind::Fault, 0, last_t_ns, &text);
                crash = Some(text);
            }
            all_exited = children
                .iter_mut()
                .all(|c| matches!(c.try_wait(), Ok(Some(_))));
        }
        if any {
            idle_since = Instant::now();
        } else {
            sink.recorder.flush_batch();
            if exited {
                // Every child has exited, and this pass, begun after that was seen, found
                // nothing: nothing more can come. Without the plant's Stop (its events never
                // reached this subscriber) the run is incomplete, which is a failure, not a
                // reason to wait for ever (or, after SIGTERM, for STOP_GRACE).
                if plant_stopped.is_none() && crash.is_none() {
                    let text = "plant-proc exited, but its Stop never reached the monitor (its \
                                events were lost)"
                        .to_owned();
                    let _ = ports
                        .events
                        .publish(RunEventKind::Fault, 0, last_t_ns, &text);
                    crash = Some(text);
                }
                break;
            }
            if let Some(ticks) = plant_stopped {
                // The plant has stopped: finish once its last tick is in and nothing more will
                // come. That is so once the controller has stopped too: each child sends its
                // Stop after its last sample, and this pass, which found nothing, read every
                // queue after the pass that read the Stop. Without the controller's Stop, once
                // the queues have stayed empty for 50 ms.
                let controller_stopped = ports.events.news().stopped(Sender::Controller).is_some();
                if (last_tick + 1 >= ticks || ticks == 0)
                    && (controller_stopped || idle_since.elapsed() > Duration::from_millis(50))
                    || idle_since.elapsed() > Duration::from_secs(2)
                {
                    break;
                }
            }
            if crash.is_some() {
                // Keep what is still queued, and the plant's last ticks: when its controller
                // dies it finishes the tick it is in with zero force, publishes it, then Stop.
                let idle = idle_since.elapsed();
                if idle > Duration::from_millis(20)
                    && (plant_stopped.is_some() || idle > CRASH_GRACE)
                {
                    break;
                }
            }
            std::thread::sleep(match a.clock {
                Clock::Realtime => IDLE_POLL,
                Clock::Lockstep => LOCKSTEP_IDLE_POLL,
            });
        }
        // The first write error stops the run: nothing more could be recorded.
        if write_error.is_none()
            && let Some(e) = sink.failure()
        {
            write_error = Some(e);
        }
        if shutdown.requested() || write_error.is_some() {
            match forwarded_stop {
                None => {
                    let why = write_error.as_ref().map_or_else(
                        || "stop requested (Ctrl-C or SIGTERM)".to_owned(),
                        |e| format!("recording failed ({e})"),
                    );
                    let _ = ports.events.publish(
                        RunEventKind::Stop,
                        0,
                        last_t_ns,
                        &format!("monitor: {why}; stopping the plant"),
                    );
                    // Stop the plant; it publishes Stop, on which the controller stops too.
                    for c in children.iter().filter(|c| c.name() == "plant-proc") {
                        c.terminate();
                    }
                    forwarded_stop = Some(Instant::now());
                }
                // A child that does not stop within the grace period is killed below;
                // what was recorded so far is kept.
                Some(t) if t.elapsed() > STOP_GRACE => break,
                Some(_) => {}
            }
        }
    }
    status.finish();
    // The plant first (it is the master clock), then the controller, which stops on the
    // plant's Stop; each gets SIGTERM and then SIGKILL if it does not stop by itself. Every
    // queue is read meanwhile, so a child still sending (a lockstep tap flushed into a full
    // queue) finishes and exits instead of being stopped with its samples unsent.
    let mut statuses = Vec::new();
    for c in children.iter_mut().rev() {
        let pause = match a.clock {
            Clock::Realtime => IDLE_POLL,
            Clock::Lockstep => LOCKSTEP_IDLE_POLL,
        };
        let status = stop_reading(c, CHILD_EXIT_GRACE, pause, || {
            let mut any = drain(&mut ports, &mut sink, &mut last)?;
            ports.events.poll_with(|e| {
                sink.take(Record::Event(*e, now_ns()));
                any = true;
            })?;
            Ok(any)
        })?;
        statuses.push((c.name().to_owned(), status));
    }
    statuses.reverse();
    // A child that failed just before the loop ended (it published its Stop, then exited 1)
    // is a crash all the same. (The emulator is the rig: its loss is the supervisor's
    // `link_lost` trip, not a crash of the run.)
    if crash.is_none() {
        crash = failures(&statuses, &a.out);
        if let Some(text) = &crash {
            let _ = ports
                .events
                .publish(RunEventKind::Fault, 0, last.t_ns, text);
        }
    }
    // The rig's emulator last, once the plant has left it safe; its counters once it exited.
    let mut rig_emulator_stats = None;
    if let Some(mut e) = emulator {
        e.child.terminate();
        let status = e.child.wait_or_kill(CHILD_EXIT_GRACE);
        statuses.push(("rig-emulator".to_owned(), status));
        rig_emulator_stats = read_stats(&a.out.join("rig.json"));
    }
    // Every child has exited: this pass reads the last of what they sent.
    drain(&mut ports, &mut sink, &mut last)?;
    ports
        .events
        .poll_with(|e| sink.take(Record::Event(*e, now_ns())))?;
    let Sink {
        analysis,
        mut timing,
        mut recorder,
        ..
    } = sink;
    // A write error does not end the run's bookkeeping: everything that can still be written
    // is, and the first error is reported below.
    let timing_finished = timing.finish();
    // Everything is pushed: what the recorder dropped is final.
    recorder.flush_batch();
    let facts = RunFacts {
        rt_requested: format!(
            "fifo={:?} controller_fifo={:?} mlockall={} plant_cpu={:?} controller_cpu={:?}",
            rt.plant_fifo, rt.controller_fifo, rt.mlockall, rt.plant_cpu, rt.controller_cpu
        ),
        interrupted: shutdown.requested() && write_error.is_none(),
        crash: write_error.clone().or_else(|| crash.clone()),
        exits: statuses
            .iter()
            .map(|(n, s)| {
                (
                    n.clone(),
                    s.map_or_else(|| "killed".to_owned(), |s| s.to_string()),
                )
            })
            .collect(),
        plant_stats: read_stats::<PlantStats>(&a.out.join("plant.json")),
        controller_stats: read_stats::<ControllerStats>(&a.out.join("controller.json")),
        rig_emulator_stats,
        recorder_dropped: recorder.dropped(),
        machine: Some(machine),
        monitor_in_force: Some(runtime::InForce::probe()),
        resident,
        baseline: extras.baseline.clone(),
        load: extras.load.clone(),
        limits: Some(extras.limits.clone()),
    };
    recorder.metadata(PROVENANCE_METADATA_NAME, facts.to_metadata());
    let recorded = recorder.finish();

    let mut report = Report::build(&scenario, a.clock, &analysis.analysis(), Some(&facts));
    let violations = report
        .verdict
        .as_ref()
        .map(observe::verdict::Verdict::broken)
        .unwrap_or_default();
    // As late as can be: only writing the report itself comes after.
    let ended_ns = now_ns();
    if let Some((first, last)) = analysis.truth_stamps() {
        // In ms, to the microsecond.
        let ms = |from: u64, to: u64| (to.saturating_sub(from) / 1_000) as f64 / 1e3;
        report.startup_ms = Some(ms(started_ns, first));
        report.shutdown_ms = Some(ms(last, ended_ns));
    }
    let reported = report.write(&a.out);
    if let Some(e) = write_error {
        bail!(
            "{e}; the run was stopped at tick {}, the plant in its safe state; the files \
             in {} are readable up to the error (`monitor recover` finishes an unfinished \
             run.mcap)",
            last.tick,
            a.out.display()
        );
    }
    timing_finished?;
    recorded?;
    reported?;
    if let Some(c) = crash {
        bail!("{c}; what was recorded is in {}", a.out.display());
    }
    if a.clock == Clock::Lockstep
        && let Some(lost) = losses(&report.dropped)
    {
        bail!(
            "a lockstep run must lose nothing, but lost {lost}; what was recorded is in {}",
            a.out.display()
        );
    }
    Ok(Outcome { report, violations })
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn the_plant_and_the_controller_share_the_highest_cpu_only_when_there_are_two() {
        assert_eq!(default_shared_cpu(&[0, 1]), Some(1));
        assert_eq!(default_shared_cpu(&[2, 5, 3]), Some(5));
        // One CPU: pinning changes nothing; none known: nothing to pin to.
        assert_eq!(default_shared_cpu(&[0]), None);
        assert_eq!(default_shared_cpu(&[]), None);
    }
}
