//! The live phase of a run ([`observe`]): every record into every consumer, a status line,
//! the children watched, until the plant has stopped and its last tick is in, a child crashed,
//! or a stop was requested or forced by a failed write.

use super::children::{Children, failed_children};
use super::feed::{Feed, Last};
use super::finish::Ending;
use super::plan::Plan;
use crate::status::Status;
use anyhow::Result;
use link::{RunEventKind, Sender};
use observe::provenance::Resident;
use runtime::{Shutdown, now_ns};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// How often the monitor checks whether a child has died, whether data arrives or not.
const CHILD_CHECK: Duration = Duration::from_millis(20);
/// How long the monitor keeps recording after a child crashed, waiting for the plant's Stop.
const CRASH_GRACE: Duration = Duration::from_secs(1);
/// How often the resident memory of the processes is read.
const RESIDENT_EVERY: Duration = Duration::from_secs(1);
/// How long the children get to stop after a Ctrl-C or SIGTERM.
const STOP_GRACE: Duration = Duration::from_secs(5);

/// Runs the live loop of `plan`'s run on `feed`, watching `children`; what it ended with.
pub(super) fn observe(
    plan: &Plan,
    feed: &mut Feed,
    children: &mut Children,
    shutdown: &Shutdown,
) -> Result<Ending> {
    let mut live = Live::start(plan, children);
    while !live.pass(feed, children, shutdown)? {}
    live.status.finish();
    Ok(Ending {
        crash: live.crash,
        write_error: live.write_error,
        resident: live.resident,
        ..Ending::default()
    })
}

/// The state of the live loop.
struct Live<'a> {
    plan: &'a Plan,
    status: Status,
    /// Every process (`plant`, `controller`, `monitor`) and its pid.
    pids: Vec<(String, u32)>,
    /// Resident memory of every process, at the start and (refreshed while they run) the end.
    resident: BTreeMap<String, Resident>,
    resident_read: Instant,
    /// When the plant was told to stop, on a stop request or a failed write.
    forwarded_stop: Option<Instant>,
    /// The first write error of a consumer.
    write_error: Option<String>,
    /// Since when the passes have found nothing.
    idle_since: Instant,
    crash: Option<String>,
    children_checked: Instant,
    /// Whether every child had exited at an earlier pass than this one.
    all_exited: bool,
}

impl<'a> Live<'a> {
    fn start(plan: &'a Plan, children: &Children) -> Self {
        let scenario = &plan.scenario;
        let status = Status::new(
            plan.quiet,
            plan.status_every,
            scenario.steps(),
            scenario.tick_ns(),
            &scenario.safety,
        );
        let pids: Vec<(String, u32)> = children
            .procs
            .iter()
            .filter_map(|c| Some((c.name().trim_end_matches("-proc").to_owned(), c.id()?)))
            .chain([("monitor".to_owned(), std::process::id())])
            .collect();
        let resident = pids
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
        Self {
            plan,
            status,
            pids,
            resident,
            resident_read: Instant::now(),
            forwarded_stop: None,
            write_error: None,
            idle_since: Instant::now(),
            crash: None,
            children_checked: Instant::now(),
            all_exited: false,
        }
    }

    /// One pass of the loop: reads what has arrived, then looks at the children and the stop
    /// request; whether the loop is over.
    fn pass(
        &mut self,
        feed: &mut Feed,
        children: &mut Children,
        shutdown: &Shutdown,
    ) -> Result<bool> {
        let exited = self.all_exited;
        let any = feed.read()?;
        let last = feed.last;
        let plant_stopped = feed.ports.events.news().stopped(Sender::Plant);
        feed.consumers.pass(now_ns(), !any);
        feed.steer();
        self.status
            .update(&feed.consumers.analysis, last.tick, last.missed);
        if plant_stopped.is_none() && self.resident_read.elapsed() >= RESIDENT_EVERY {
            self.read_resident();
        }
        // The children are checked at a fixed interval, busy or not: a dead child is noticed
        // within CHILD_CHECK even while the other one still sends.
        if self.crash.is_none() && self.children_checked.elapsed() >= CHILD_CHECK {
            self.children_checked = Instant::now();
            if let Some(text) = failed_children(&mut children.procs, &self.plan.out)? {
                self.fault(feed, last, text);
            }
            self.all_exited = children
                .procs
                .iter_mut()
                .all(|c| matches!(c.try_wait(), Ok(Some(_))));
        }
        if any {
            self.idle_since = Instant::now();
        } else if self.idle_pass(feed, exited, plant_stopped, last) {
            return Ok(true);
        }
        // The first write error stops the run: nothing more could be recorded.
        if self.write_error.is_none()
            && let Some(e) = feed.consumers.failure()
        {
            self.write_error = Some(e);
        }
        if shutdown.requested() || self.write_error.is_some() {
            return Ok(self.forward_stop(feed, children, last));
        }
        Ok(false)
    }

    /// Refreshes the resident memory of every process.
    fn read_resident(&mut self) {
        self.resident_read = Instant::now();
        for (n, pid) in &self.pids {
            if let (Some(r), Some(kb)) = (
                self.resident.get_mut(n),
                runtime::machine::resident_kb(*pid),
            ) {
                r.end_kb = kb;
            }
        }
    }

    /// Notes the crash `text`, and says it to the recording (informational: a failed send must
    /// not hide the crash).
    fn fault(&mut self, feed: &mut Feed, last: Last, text: String) {
        let _ = feed
            .ports
            .events
            .publish(RunEventKind::Fault, 0, last.t_ns, &text);
        self.crash = Some(text);
    }

    /// After a pass that found nothing: whether the loop is over (else it sleeps a while).
    /// `exited`: every child had exited before this pass; `plant_stopped`: the plant's ticks,
    /// once its Stop arrived.
    fn idle_pass(
        &mut self,
        feed: &mut Feed,
        exited: bool,
        plant_stopped: Option<u64>,
        last: Last,
    ) -> bool {
        if exited {
            // Every child has exited, and this pass, begun after that was seen, found nothing:
            // nothing more can come. Without the plant's Stop (its events never reached this
            // subscriber) the run is incomplete, which is a failure, not a reason to wait for
            // ever (or, after SIGTERM, for STOP_GRACE).
            if plant_stopped.is_none() && self.crash.is_none() {
                let text = "plant-proc exited, but its Stop never reached the monitor (its \
                            events were lost)";
                self.fault(feed, last, text.to_owned());
            }
            return true;
        }
        let idle = self.idle_since.elapsed();
        if let Some(ticks) = plant_stopped {
            // The plant has stopped: finish once its last tick is in and nothing more will
            // come. That is so once the controller has stopped too: each child sends its Stop
            // after its last sample, and this pass, which found nothing, read every queue after
            // the pass that read the Stop. Without the controller's Stop, once the queues have
            // stayed empty for 50 ms.
            let controller_stopped = feed
                .ports
                .events
                .news()
                .stopped(Sender::Controller)
                .is_some();
            if (last.tick + 1 >= ticks || ticks == 0)
                && (controller_stopped || idle > Duration::from_millis(50))
                || idle > Duration::from_secs(2)
            {
                return true;
            }
        }
        // After a crash, keep what is still queued, and the plant's last ticks: when its
        // controller dies it finishes the tick it is in with zero force, publishes it, then
        // Stop.
        if self.crash.is_some()
            && idle > Duration::from_millis(20)
            && (plant_stopped.is_some() || idle > CRASH_GRACE)
        {
            return true;
        }
        std::thread::sleep(self.plan.idle_poll());
        false
    }

    /// On a stop request or a failed write: tells the plant to stop, once; whether the loop is
    /// over (the children had their grace period; one that did not stop is killed by the stop
    /// phase, and what was recorded so far is kept).
    fn forward_stop(&mut self, feed: &mut Feed, children: &Children, last: Last) -> bool {
        match self.forwarded_stop {
            None => {
                let why = self.write_error.as_ref().map_or_else(
                    || "stop requested (Ctrl-C or SIGTERM)".to_owned(),
                    |e| format!("recording failed ({e})"),
                );
                let _ = feed.ports.events.publish(
                    RunEventKind::Stop,
                    0,
                    last.t_ns,
                    &format!("monitor: {why}; stopping the plant"),
                );
                // Stop the plant; it publishes Stop, on which the controller stops too.
                children.stop_plant();
                self.forwarded_stop = Some(Instant::now());
                false
            }
            Some(t) => t.elapsed() > STOP_GRACE,
        }
    }
}
