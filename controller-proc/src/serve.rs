//! The controller loop: every measurement gets one `ForceCommand` and one `Telemetry`.
//!
//! Wait for measurements as `--wait` says (`link::protocol::pause`: block on
//! `measurement.ready`, spin, or spin then block), take each as it arrives, stamp it and
//! answer it at once with `common::sim::ControllerLoop`, timed for `exec_ns`: publish the
//! command, notify `command.ready`, and publish the telemetry with the same sequence number
//! (in lockstep the telemetry first, into its tap: see `Server::answer`).
//! The injected latencies are the plant's, in both clocks (`common::sim::PlantLoop`); the
//! controller adds none.
//!
//! In lockstep the monitor's copies of the telemetry go through the port's tap, in batches
//! (`link::protocol::Tap`), flushed at each peer check and by the session before the controller
//! stops; the plant taps the commands as it receives them (`link::protocol::Taken`).

use anyhow::Result;
use common::params::{ChangeRecord, Owner, owner};
use common::scenario::Scenario;
use common::sim::{ControllerLoop, Measured};
use link::protocol::{ControllerPorts, StopReason, drain_params, param_event, pause};
use link::{Clock, ForceCommand, Measurement, RunEventKind, Sender, Telemetry, Wait};
use runtime::{Shutdown, Sleep, now_ns, sleep_until};

use crate::anticipate::{Anticipator, Plan};
use crate::stall::{Stall, StallOnce};

/// Interval of the peer checks (events, plant alive, Ready re-sent) [ns].
const CHECK_NS: u64 = 100_000_000;
/// How long the plant may send nothing before every idle pass of the loop also reads the
/// events [ns], so that its Stop ends the loop at once instead of at the next peer check (up
/// to [`CHECK_NS`] later). A lockstep tick takes a few microseconds: a working plant is never
/// this quiet for long, and reading an empty events queue is cheap. (A controller that blocks
/// on `measurement.ready` reads them after each wake-up instead: the plant wakes it after its
/// Stop.)
const QUIET_NS: u64 = 500_000;

/// How the loop behaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// The clock mode.
    pub clock: Clock,
    /// How to wait for measurements.
    pub wait: Wait,
    /// The injected stall, if any.
    pub stall: Option<Stall>,
    /// Real time with `Wait::Event`: wake on the clock just before each measurement is due
    /// (`crate::anticipate`) instead of on its notification.
    pub anticipate: bool,
}

/// Counted as the loop goes, complete even when it fails.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Measurements answered (commands sent).
    pub answered: u64,
    /// Lockstep: answers flagged `MISSED` by the stall.
    pub flagged_missed: u64,
}

/// The controller's state between measurements.
struct Server {
    ctrl: ControllerLoop,
    flag: Option<Stall>,
    sleep: Option<StallOnce>,
    tick_ns: u64,
    /// The clock is lockstep.
    lockstep: bool,
    /// Real time, waiting on events, measurements on the plant's grid: when the next one comes.
    anticipate: Option<Anticipator>,
    /// Gain changes applied or refused, to report as events.
    changed: Vec<ChangeRecord>,
}

impl Server {
    fn new(s: &Scenario, opts: &Options) -> Self {
        let realtime = opts.clock == Clock::Realtime;
        Self {
            ctrl: ControllerLoop::new(s),
            flag: opts.stall.filter(|_| !realtime),
            sleep: opts.stall.filter(|_| realtime).map(StallOnce::new),
            tick_ns: s.tick_ns(),
            lockstep: !realtime,
            // A jittered measurement link arrives off the grid: nothing to foresee.
            anticipate: (realtime
                && opts.wait == Wait::Event
                && opts.anticipate
                && s.faults.measurement_latency.jitter_us == 0.0)
                .then(|| Anticipator::new(s.tick_ns())),
            changed: Vec::new(),
        }
    }

    /// Takes the gain changes the monitor sent (`link::protocol::param`): each waits for its
    /// tick in the `ControllerLoop`, or is refused at once when its tick has passed. The plant's
    /// names (the safety limits) are left to the plant.
    fn take_params(&mut self, ports: &mut ControllerPorts) -> Result<()> {
        let Self { ctrl, changed, .. } = self;
        drain_params(&mut ports.params, |c| {
            if owner(ctrl.gains(), &c.name) != Some(Owner::Plant)
                && let Some(refused) = ctrl.schedule(c)
            {
                changed.push(refused);
            }
        })?;
        self.report_changes(ports)
    }

    /// Publishes each change applied or refused as a `ParamChange` event.
    fn report_changes(&mut self, ports: &mut ControllerPorts) -> Result<()> {
        for r in self.changed.drain(..) {
            ports.events.send(param_event(&r, self.tick_ns))?;
        }
        Ok(())
    }

    /// Answers every measurement pending on the link; whether there was any.
    fn answer_pending(&mut self, ports: &mut ControllerPorts, counts: &mut Counts) -> Result<bool> {
        let mut any = false;
        while let Some(m) = ports.measurement.try_recv()? {
            let recv = now_ns();
            if !any && (!self.lockstep || counts.answered == 0) {
                // Real time: every change sent before this measurement was published is taken
                // before it is answered. Lockstep: all of `monitor run --set` (sent before the
                // run) before the first answer, later ones at the peer checks (a receive at
                // every tick, here and in the plant, cost a lockstep step 10 %, measured).
                self.take_params(ports)?;
            }
            self.answer(ports, &m, recv, counts)?;
            any = true;
        }
        Ok(any)
    }

    /// Answers one measurement received at `recv_ns`.
    fn answer(
        &mut self,
        ports: &mut ControllerPorts,
        m: &Measurement,
        recv_ns: u64,
        counts: &mut Counts,
    ) -> Result<()> {
        if let Some(stall) = &mut self.sleep {
            let ns = stall.sleep_ns(m.seq, self.tick_ns);
            if ns > 0 {
                sleep_until(now_ns() + ns, Sleep::Absolute);
            }
        }
        if let Some(a) = &mut self.anticipate {
            a.saw(m.t_ns, m.stamp_ns);
        }
        let measured = Measured::from(m);
        let t0 = now_ns();
        let changed = &mut self.changed;
        let out = self.ctrl.answer_logged(&measured, |r| changed.push(r));
        let exec_ns = now_ns().saturating_sub(t0);
        let seq = counts.answered;
        let mut c = ForceCommand::from_output(&out, seq, &measured);
        c.recv_stamp_ns = recv_ns;
        if self.flag.is_some_and(|s| s.withholds(m.seq)) {
            c.flags |= ForceCommand::MISSED;
            counts.flagged_missed += 1;
        }
        let telemetry = Telemetry::from_output(&out, seq, m.seq, m.t_ns, exec_ns);
        // Lockstep: the telemetry goes into its tap before its command can reach the plant, so
        // each command the plant received (which the plant taps) has its telemetry made; a
        // killed controller's last batch of it is then counted exactly by the monitor, from the
        // plant's count of commands. In real time it follows the command, off the round trip.
        if self.lockstep {
            ports.telemetry.send(&telemetry)?;
        }
        c.send_stamp_ns = now_ns();
        ports.command.send(&c)?;
        ports.command_ready.notify()?;
        if !self.lockstep {
            ports.telemetry.send(&telemetry)?;
        }
        counts.answered += 1;
        // After the answer, off its round trip.
        self.report_changes(ports)
    }
}

/// Serves measurements until the plant stops or goes away, or a shutdown is requested.
/// Call after publishing Ready; re-sends Ready until the plant has started.
pub fn serve(
    ports: &mut ControllerPorts,
    s: &Scenario,
    opts: &Options,
    shutdown: &Shutdown,
    counts: &mut Counts,
) -> Result<StopReason> {
    let mut server = Server::new(s, opts);
    let mut next_check = now_ns() + CHECK_NS;
    let mut last_work = now_ns();
    // Whether the last pause was ended by a wake-up.
    let mut woken = false;
    loop {
        let now = now_ns();
        if server.answer_pending(ports, counts)? {
            last_work = now;
        }
        // The plant's Stop is looked for as soon as it may have come: after a wake-up (the plant
        // wakes an event-waiting controller after its Stop, maybe together with its last
        // measurement), or once the plant has been quiet for QUIET_NS.
        let quiet = woken || now.saturating_sub(last_work) >= QUIET_NS;
        if quiet && now < next_check && plant_stopped(ports)? {
            // The full check now: it ends the loop.
            next_check = now;
        }
        if now >= next_check {
            next_check = now + CHECK_NS;
            // The monitor sees a slow run's progress at least this often.
            ports.flush_taps()?;
            server.take_params(ports)?;
            if let Some(reason) = check_plant(ports, counts)? {
                server.answer_pending(ports, counts)?;
                return Ok(reason);
            }
        }
        if shutdown.requested() {
            return Ok(StopReason::Shutdown);
        }
        woken = match server.anticipate.map(|a| a.plan(now_ns())) {
            Some(Plan::SleepUntil(t)) => {
                sleep_until(t, Sleep::Absolute);
                false
            }
            Some(Plan::LookUntil(_)) => {
                std::hint::spin_loop();
                false
            }
            Some(Plan::Block) | None => pause(
                opts.wait,
                opts.clock,
                ports.measurement_ready.as_ref(),
                now.saturating_sub(last_work),
            )?,
        };
    }
}

/// Whether the plant's Stop has arrived (reads the pending events; no node is listed).
fn plant_stopped(ports: &mut ControllerPorts) -> Result<bool> {
    ports.events.poll()?;
    Ok(ports.events.news().stopped(Sender::Plant).is_some())
}

/// The plant's news: `Some` when the loop should stop. Re-sends Ready while the plant has not
/// started (a subscriber that attached late gets it for sure).
fn check_plant(ports: &mut ControllerPorts, counts: &Counts) -> Result<Option<StopReason>> {
    ports.events.poll()?;
    if ports.events.news().stopped(Sender::Plant).is_some() {
        return Ok(Some(StopReason::PlantStop));
    }
    if !ports.plant_alive()? {
        // A Stop sent just before the plant exited is still readable.
        ports.events.poll()?;
        return Ok(Some(
            if ports.events.news().stopped(Sender::Plant).is_some() {
                StopReason::PlantStop
            } else {
                StopReason::PlantGone
            },
        ));
    }
    if !ports.events.news().started() && counts.answered == 0 {
        ports
            .events
            .publish(RunEventKind::Ready, 0, 0, "controller ready")?;
    }
    Ok(None)
}
