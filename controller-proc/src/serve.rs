//! The controller loop: every measurement gets one `ForceCommand` and one `Telemetry`.
//!
//! Wait for measurements (`--wait event`: block on `measurement.ready` for up to 100 ms, then
//! drain; `--wait spin`: poll), stamp each on receipt and, in real time with a measurement
//! latency, hold it until its publish stamp plus the drawn latency (in order, as
//! `common::faults::DelayLine` would). Then answer it with `common::sim::ControllerLoop`, timed
//! for `exec_ns`, publish the command, notify `command.ready`, and publish the telemetry with
//! the same sequence number. In lockstep the latency is the plant's (whole ticks) and is not
//! applied here.

use anyhow::Result;
use common::faults::LatencyModel;
use common::scenario::Scenario;
use common::sim::{ControllerLoop, Measured};
use link::{ForceCommand, Measurement, RunEventKind, Telemetry};
use runtime::{Shutdown, Sleep, now_ns, sleep_until};
use serde::Serialize;
use std::time::Duration;

use crate::cli::{Clock, Wait};
use crate::ports::Ports;
use crate::stall::{Stall, StallOnce};
use common::faults::DelayLine;

/// Interval of the peer checks (events, plant alive, Ready re-sent) [ns].
const CHECK_NS: u64 = 100_000_000;
/// `--wait event`: block timeout before re-checking.
const EVENT_BLOCK: Duration = Duration::from_millis(100);
/// How long before a latency deadline the controller stops sleeping and spins.
const LATENCY_SLEEP: Sleep = Sleep::Hybrid { spin_ns: 20_000 };

/// How the loop behaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// The clock mode.
    pub clock: Clock,
    /// How to wait for measurements.
    pub wait: Wait,
    /// The injected stall, if any.
    pub stall: Option<Stall>,
}

/// Why the loop stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The plant published Stop.
    PlantStop,
    /// The plant's measurement publisher went away without a Stop.
    PlantGone,
    /// SIGINT/SIGTERM.
    Shutdown,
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
    latency: Option<LatencyModel>,
    queue: DelayLine<(Measurement, u64)>,
    flag: Option<Stall>,
    sleep: Option<StallOnce>,
    tick_ns: u64,
}

impl Server {
    fn new(s: &Scenario, opts: &Options) -> Self {
        let realtime = opts.clock == Clock::Realtime;
        Self {
            ctrl: ControllerLoop::new(s),
            latency: (realtime && !s.faults.measurement_latency.is_zero())
                .then(|| LatencyModel::measurement(&s.faults, s.seed)),
            queue: DelayLine::default(),
            flag: opts.stall.filter(|_| !realtime),
            sleep: opts.stall.filter(|_| realtime).map(StallOnce::new),
            tick_ns: s.tick_ns(),
        }
    }

    /// Takes every measurement pending on the link.
    fn receive(&mut self, ports: &mut Ports) -> Result<()> {
        while let Some(m) = ports.measurement.try_recv()? {
            let recv = now_ns();
            let due = self
                .latency
                .as_mut()
                .map_or(0, |l| m.stamp_ns + (l.draw_us() * 1e3).round() as u64);
            self.queue.push(due, (m, recv));
        }
        Ok(())
    }

    /// Answers one measurement received at `recv_ns`.
    fn answer(
        &mut self,
        ports: &mut Ports,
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
        let measured = Measured::from(m);
        let t0 = now_ns();
        let out = self.ctrl.answer(&measured);
        let exec_ns = now_ns().saturating_sub(t0);
        let seq = counts.answered;
        let mut c = ForceCommand::from_output(&out, seq, &measured);
        c.recv_stamp_ns = recv_ns;
        if self.flag.is_some_and(|s| s.flags(m.seq)) {
            c.flags |= ForceCommand::MISSED;
            counts.flagged_missed += 1;
        }
        c.send_stamp_ns = now_ns();
        ports.command.send(&c)?;
        ports.command_ready.notify()?;
        ports
            .telemetry
            .send(&Telemetry::from_output(&out, seq, m.seq, m.t_ns, exec_ns))?;
        counts.answered += 1;
        Ok(())
    }

    /// Answers everything received so far at once, latency or not (the plant has stopped).
    fn answer_rest(&mut self, ports: &mut Ports, counts: &mut Counts) -> Result<()> {
        self.receive(ports)?;
        while let Some((m, recv)) = self.queue.pop() {
            self.answer(ports, &m, recv, counts)?;
        }
        Ok(())
    }
}

/// Serves measurements until the plant stops or goes away, or a shutdown is requested.
/// Call after publishing Ready; re-sends Ready until the plant has started.
pub fn serve(
    ports: &mut Ports,
    s: &Scenario,
    opts: &Options,
    shutdown: &Shutdown,
    counts: &mut Counts,
) -> Result<StopReason> {
    let mut server = Server::new(s, opts);
    let mut next_check = now_ns() + CHECK_NS;
    let mut last_work = now_ns();
    loop {
        server.receive(ports)?;
        let now = now_ns();
        while let Some((m, recv)) = server.queue.pop_due(now) {
            server.answer(ports, &m, recv, counts)?;
            last_work = now;
        }
        if now >= next_check {
            next_check = now + CHECK_NS;
            if let Some(reason) = check_plant(ports, counts)? {
                server.answer_rest(ports, counts)?;
                return Ok(reason);
            }
        }
        if shutdown.requested() {
            return Ok(StopReason::Shutdown);
        }
        match (server.queue.next_due(), &ports.measurement_ready) {
            (Some(due), Some(_)) => {
                // Wake at least every half period to keep draining the link.
                sleep_until(due.min(now_ns() + server.tick_ns / 2), LATENCY_SLEEP);
            }
            (None, Some(listener)) => {
                listener.wait(EVENT_BLOCK)?;
            }
            // Spinning, but give the core away once the plant is late: with three busy
            // processes on two cores, a spinner that never yields is preempted for a
            // whole timeslice instead.
            (_, None) if now - last_work >= YIELD_AFTER_NS => std::thread::yield_now(),
            (_, None) => std::hint::spin_loop(),
        }
    }
}

/// How long a spinning wait spins before it starts yielding the core [ns].
const YIELD_AFTER_NS: u64 = 5_000;

/// The plant's news: `Some` when the loop should stop. Re-sends Ready while the plant has not
/// started (a subscriber that attached late gets it for sure).
fn check_plant(ports: &mut Ports, counts: &Counts) -> Result<Option<StopReason>> {
    ports.poll_events()?;
    if ports.plant.stopped.is_some() {
        return Ok(Some(StopReason::PlantStop));
    }
    if !ports.plant_alive()? {
        // A Stop sent just before the plant exited is still readable.
        ports.poll_events()?;
        return Ok(Some(if ports.plant.stopped.is_some() {
            StopReason::PlantStop
        } else {
            StopReason::PlantGone
        }));
    }
    if !ports.plant.started && counts.answered == 0 {
        ports.publish(RunEventKind::Ready, 0, 0, "controller ready")?;
    }
    Ok(None)
}
