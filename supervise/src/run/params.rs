//! Live parameter changes from the monitor's side: `monitor run --set NAME=VALUE@TIME`
//! ([`SetArg`], checked into the plan's changes by [`plan_changes`]), and the [`ParamsPort`]
//! that sends them, at the start of the run and live (a viewer's parameter server), and keeps
//! every tunable's value as the children reported it.
//!
//! A change is sent over the `{prefix}/params` service (`link::protocol::param`); the controller
//! applies its gains and the plant its safety limits before the tick named, and each reports the
//! change as applied or refused in a `ParamChange` event, which is in `run.mcap` like every
//! event. The changes of `--set` are sent after every link is up and before the monitor's Ready,
//! so before the plant's first tick: in lockstep they are applied exactly at their ticks, and a
//! run with them is bit-reproducible.
//!
//! # The tick of a live change
//! A live change must name a tick the loop has not reached when the change arrives, or it is
//! refused (and recorded as refused). [`ParamsPort::live_tick`] is the newest tick the monitor
//! has seen plus [`LIVE_MARGIN_TICKS`]: see there for the margin and its evidence.

use anyhow::{Context, Result, bail};
use common::control::Gains;
use common::params::{Owner, owner};
use common::safety::Safety;
use common::scenario::Scenario;
use link::protocol::remote::ControllerOn;
use link::protocol::{PARAM_DEPTH, PARAM_SUBSCRIBERS, ParamSender, Sender, param_of, sender_of};
use link::{Link, ServiceNames};
use observe::BadInput;
use record::Record;
use std::time::Duration;

/// How far ahead of the newest tick the monitor has seen a live change is set
/// ([`ParamsPort::live_tick`]): 200 ticks, 200 ms at 1 kHz.
///
/// The monitor's newest tick is late by its lag (a truth's publish to the monitor's read), and
/// the change must reach the controller before the plant gets to its tick. The evidence:
/// `monitor run --clock realtime --case 1 --duration 10s` on the project's 2-vCPU VM
/// (2026-12-24, the defaults: SCHED_FIFO plant and controller sharing one CPU), report.json's
/// `timing.monitor_lag` over 29 545 truths: p50 0.14 ms, p90 0.31 ms, p99 21 ms, p99.9 91 ms,
/// max 100.4 ms (the monitor runs at normal priority beside the SCHED_FIFO pair, and a vCPU
/// held by the host stops it for up to 100 ms: ARCHITECTURE.md, "one CPU"). The change itself
/// is one shared-memory send, which the controller reads before its next answer. 200 ms is
/// twice the worst lag seen, and a change made by hand still takes effect a fifth of a second
/// after it was asked for. In lockstep the monitor sees the ticks through taps of 256 samples,
/// flushed every 100 ms, the children take a change at their peer checks (every 100 ms; a receive
/// at every tick cost a lockstep step 10 %, measured), and the loop runs a few hundred ticks per
/// millisecond: a live change there is as likely refused as applied (recorded either way), and a
/// lockstep run that must be reproducible takes its changes in advance (`--set`).
pub const LIVE_MARGIN_TICKS: u64 = 200;

/// One `--set NAME=VALUE@TIME`: the parameter `name` becomes `value` at plant time `at`.
#[derive(Debug, Clone, PartialEq)]
pub struct SetArg {
    /// The parameter.
    pub name: String,
    /// Its new value, in its unit.
    pub value: f64,
    /// When, in plant time.
    pub at: Duration,
}

/// Parses `NAME=VALUE@TIME` (`k1=2.5@1s`, `force_limit=20@500ms`), naming what is wrong.
pub fn parse_set(s: &str) -> Result<SetArg, String> {
    let form = "write it as NAME=VALUE@TIME, e.g. k1=2.5@1s";
    let (name, rest) = s
        .split_once('=')
        .ok_or_else(|| format!("'{s}' has no '=': {form}"))?;
    let (value, at) = rest
        .rsplit_once('@')
        .ok_or_else(|| format!("'{s}' has no '@TIME': {form}"))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("'{s}' names no parameter: {form}"));
    }
    let value: f64 = value
        .trim()
        .parse()
        .map_err(|_| format!("'{s}': the value '{value}' of {name} is not a number"))?;
    let at = humantime::parse_duration(at.trim()).map_err(|e| {
        format!("'{s}': the time '{at}' of {name} is not a duration ({e}); write e.g. 1s, 250ms")
    })?;
    Ok(SetArg {
        name: name.to_owned(),
        value,
        at,
    })
}

/// The changes of `sets` as the children will take them: each with its tick (its time
/// rounded up to the next tick of the scenario) and a number, in the order given; each checked
/// against the gains and safety settings in force by then (the ones before it applied in tick
/// order), so that a change the children would refuse is refused here, naming the option and
/// the problem: an unknown name, a value breaking a rule, a loosened safety limit, a time after
/// the run's end.
pub fn plan_changes(s: &Scenario, sets: &[SetArg]) -> Result<Vec<common::params::ParamChange>> {
    if sets.len() > PARAM_DEPTH {
        bail!(BadInput(format!(
            "--set: {} changes given, at most {PARAM_DEPTH} are sent at the start of a run",
            sets.len()
        )));
    }
    let tick_ns = s.tick_ns();
    let mut changes = Vec::with_capacity(sets.len());
    for (seq, set) in sets.iter().enumerate() {
        let option = format!(
            "--set {}={}@{}",
            set.name,
            set.value,
            humantime::format_duration(set.at)
        );
        let tick = u64::try_from(set.at.as_nanos().div_ceil(u128::from(tick_ns.max(1))))
            .unwrap_or(u64::MAX);
        if tick > s.steps() {
            bail!(BadInput(format!(
                "{option}: tick {tick} is after the run's last tick {} ({} at {} Hz)",
                s.steps(),
                humantime::format_duration(Duration::from_nanos(s.steps() * tick_ns)),
                s.rate_hz
            )));
        }
        changes.push(common::params::ParamChange {
            seq: seq as u64,
            tick,
            name: set.name.clone(),
            value: set.value,
        });
    }
    // Checked in the order the children apply them: by tick, then as given.
    let mut order: Vec<&common::params::ParamChange> = changes.iter().collect();
    order.sort_by_key(|c| c.tick);
    let mut state = Tunables::of(s);
    for c in order {
        let set = &sets[c.seq as usize];
        state.apply(&c.name, c.value).map_err(|e| {
            BadInput(format!(
                "--set {}={}@{}: {e}",
                set.name,
                set.value,
                humantime::format_duration(set.at)
            ))
        })?;
    }
    Ok(changes)
}

/// The gains and the safety settings of a run, each parameter changed by name.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tunables {
    gains: Gains,
    safety: Safety,
}

impl Tunables {
    fn of(s: &Scenario) -> Self {
        Self {
            gains: s.controller,
            safety: s.safety,
        }
    }

    /// Sets `name` to `value` as its owner would: a gain validated with the whole set, a
    /// safety limit only tightened.
    fn apply(&mut self, name: &str, value: f64) -> Result<(), String> {
        match owner(&self.gains, name) {
            Some(Owner::Controller) => {
                self.gains = self
                    .gains
                    .with_param(name, value)
                    .map_err(|e| e.to_string())?;
            }
            Some(Owner::Plant) => {
                self.safety = self
                    .safety
                    .tightened(name, value)
                    .map_err(|e| e.to_string())?;
            }
            None => {
                return Err(format!(
                    "{name}: not a tunable parameter; the {}'s are {}, the safety \
                     supervisor's {}",
                    self.gains.kind(),
                    self.gains.param_names().join(", "),
                    common::safety::LIVE_LIMITS.join(", ")
                ));
            }
        }
        Ok(())
    }

    /// Every tunable and its value: the gains, then the safety limits (when the supervisor
    /// guards the run).
    fn values(&self) -> Vec<(String, f64)> {
        let safety = if self.safety.enabled {
            self.safety.params()
        } else {
            Vec::new()
        };
        self.gains
            .params()
            .into_iter()
            .chain(safety)
            .map(|(n, v)| (n.to_owned(), v))
            .collect()
    }
}

/// The monitor's end of the live parameter changes: opened in `prepare`, owned by the loop's
/// thread (it holds an iceoryx2 port, which is not `Send`), reached as `Feed::params`.
#[derive(Debug)]
pub struct ParamsPort {
    sender: ParamSender,
    tick_ns: u64,
    steps: u64,
    /// In force, as the children's events reported them.
    applied: Tunables,
    /// As they will be once every change sent is applied: what a new change is checked against.
    sent: Tunables,
    /// The newest tick of the truth the monitor has read.
    last_tick: Option<u64>,
    /// The subscribers the params service must have: the controller and the plant, or the
    /// one bridge that carries the changes to them on a rig box (`--remote`), or the controller
    /// and the bridge that carries them to the plant (`--controller-on workstation`).
    readers: usize,
}

impl ParamsPort {
    /// Opens the params service for `s`'s run on `names`, before the children start.
    /// `remote`: the plant is on a rig box, behind one bridge, and the controller where it says
    /// (`--controller-on`).
    pub(super) fn open(
        link: &Link,
        names: &ServiceNames,
        s: &Scenario,
        remote: Option<ControllerOn>,
    ) -> Result<Self> {
        let sender = ParamSender::open(link, names).context("opening the params service")?;
        Ok(Self {
            sender,
            tick_ns: s.tick_ns(),
            steps: s.steps(),
            applied: Tunables::of(s),
            sent: Tunables::of(s),
            last_tick: None,
            readers: match remote {
                Some(ControllerOn::RigBox) => 1,
                Some(ControllerOn::Workstation) | None => PARAM_SUBSCRIBERS,
            },
        })
    }

    /// Every tunable parameter and its value in force (as the children reported applying
    /// them): the controller's gains (the HRNTSMC's LESO schedule as `schedule.r_max` and
    /// `schedule.t_ramp`), then the safety limits `force_limit` [N], `track_limit` [m],
    /// `fallen_angle` [deg] and `watchdog` [ms] when the supervisor guards the run.
    pub fn current(&self) -> Vec<(String, f64)> {
        self.applied.values()
    }

    /// Sends "`name` becomes `value` before `tick`", once it is checked against the settings
    /// as they will be once every change sent so far is applied (a gain with the whole set, a
    /// safety limit only tightened) and the tick is still ahead of the newest one seen and within
    /// the run; the reason if not, naming the parameter. Whether the child applied it comes back
    /// as its `ParamChange` event (then in [`current`](Self::current)); a change that arrives
    /// after its tick is refused there, and recorded so.
    pub fn set(&mut self, name: &str, value: f64, tick: u64) -> Result<(), String> {
        if let Some(last) = self.last_tick
            && tick <= last
        {
            return Err(format!(
                "{name}: tick {tick} has passed (the plant is at tick {last}); pick one ahead, \
                 e.g. ParamsPort::live_tick"
            ));
        }
        if tick > self.steps {
            return Err(format!(
                "{name}: tick {tick} is after the run's last tick {}",
                self.steps
            ));
        }
        let mut next = self.sent;
        next.apply(name, value)?;
        if self.sender.subscribers() < self.readers {
            return Err(format!(
                "{name}: the controller or the plant no longer reads the params service"
            ));
        }
        self.sender
            .send(tick, name, value)
            .map_err(|e| format!("{name}: not sent: {e}"))?;
        self.sent = next;
        Ok(())
    }

    /// The newest tick of the truth the monitor has read, if any yet.
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }

    /// The tick a live change should name: the newest seen (0 before the first) plus
    /// [`LIVE_MARGIN_TICKS`] (see there), within the run. Before the monitor has read a truth
    /// the plant may have run for a while already: a viewer's change made then, named tick 0,
    /// reached a rig box's plant at its tick 11 and was refused as late.
    pub fn live_tick(&self) -> u64 {
        self.last_tick
            .unwrap_or(0)
            .saturating_add(LIVE_MARGIN_TICKS)
            .min(self.steps)
    }

    /// The plant's tick [ns].
    pub fn tick_ns(&self) -> u64 {
        self.tick_ns
    }

    /// Sends the planned changes (`--set`), at the start: after every link is up, before the
    /// monitor's Ready. Both children must be reading by then (they open the params service
    /// before their data ports).
    pub(super) fn send_planned(&mut self, changes: &[common::params::ParamChange]) -> Result<()> {
        if changes.is_empty() {
            return Ok(());
        }
        let subscribers = self.sender.subscribers();
        if subscribers < self.readers {
            bail!(
                "the params service has {subscribers} subscriber(s), not the controller and the \
                 plant: the --set changes cannot be sent"
            );
        }
        // What later changes are checked against: these applied in the order the children apply
        // them, by tick (`plan_changes` checked that order).
        let mut order: Vec<&common::params::ParamChange> = changes.iter().collect();
        order.sort_by_key(|c| c.tick);
        for c in order {
            self.sent
                .apply(&c.name, c.value)
                .map_err(|e| BadInput(format!("--set {}: {e}", c.name)))?;
        }
        for c in changes {
            self.sender
                .send(c.tick, &c.name, c.value)
                .with_context(|| format!("sending --set {}", c.name))?;
        }
        Ok(())
    }

    /// Notes a record the monitor read: the newest tick, and each change a child applied
    /// (refused ones leave the values in force; a refusal also takes the refused value back out
    /// of what later changes are checked against).
    pub(super) fn note(&mut self, r: &Record) {
        match r {
            Record::Truth(t, _) => {
                self.last_tick = Some(self.last_tick.map_or(t.seq, |l| l.max(t.seq)));
            }
            Record::Event(e, _) => {
                let Some(c) = param_of(e, self.tick_ns) else {
                    return;
                };
                if !matches!(sender_of(e), Some(Sender::Controller | Sender::Plant)) {
                    return;
                }
                if c.applied() {
                    // Applied by its owner, which checked it: it cannot fail here.
                    let _ = self.applied.apply(&c.name, c.new);
                } else if let Some(old) = self.applied_value(&c.name) {
                    let _ = self.sent.apply_exact(&c.name, old);
                }
            }
            _ => {}
        }
    }

    fn applied_value(&self, name: &str) -> Option<f64> {
        self.applied
            .gains
            .param(name)
            .or_else(|| self.applied.safety.param(name))
    }
}

impl Tunables {
    /// Sets `name` back to `value` whatever the rules of a live change (a refused change's
    /// value taken out again, which may loosen what was sent).
    fn apply_exact(&mut self, name: &str, value: f64) -> Result<(), String> {
        match owner(&self.gains, name) {
            Some(Owner::Plant) => {
                let mut off = self.safety;
                off.force_limit_n = f64::INFINITY;
                off.track_m = [f64::NEG_INFINITY, f64::INFINITY];
                off.fallen_angle_deg = f64::INFINITY;
                off.watchdog = Duration::MAX;
                // From the widest limits, a "tightening" to the value is the value.
                let set = off.tightened(name, value).map_err(|e| e.to_string())?;
                match name {
                    "force_limit" => self.safety.force_limit_n = set.force_limit_n,
                    "track_limit" => self.safety.track_m = set.track_m,
                    "fallen_angle" => self.safety.fallen_angle_deg = set.fallen_angle_deg,
                    _ => self.safety.watchdog = set.watchdog,
                }
                Ok(())
            }
            _ => self.apply(name, value),
        }
    }
}

#[cfg(test)]
// Values are copied in and out: exact comparison is the point.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use common::control::ControllerKind;

    #[test]
    fn a_set_option_parses_and_a_bad_one_says_what_is_wrong() {
        assert_eq!(
            parse_set("k1=2.5@1s").unwrap(),
            SetArg {
                name: "k1".to_owned(),
                value: 2.5,
                at: Duration::from_secs(1),
            }
        );
        assert_eq!(parse_set("schedule.r_max=-1e1@250ms").unwrap().value, -10.0);
        assert!(parse_set("k1").unwrap_err().contains("has no '='"));
        assert!(parse_set("k1=2.5").unwrap_err().contains("has no '@TIME'"));
        assert!(
            parse_set("k1=abc@1s")
                .unwrap_err()
                .contains("is not a number")
        );
        assert!(
            parse_set("k1=2@soon")
                .unwrap_err()
                .contains("is not a duration")
        );
        assert!(
            parse_set("=2@1s")
                .unwrap_err()
                .contains("names no parameter")
        );
    }

    #[test]
    fn planned_changes_get_their_tick_and_a_refused_one_names_the_option() {
        let s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
        let set = |t: &str| parse_set(t).unwrap();
        let c = plan_changes(&s, &[set("k1=2.5@1s"), set("force_limit=20@0.0015s")]).unwrap();
        // 1.5 ms rounds up to tick 2.
        assert_eq!((c[0].tick, c[1].tick), (1000, 2));
        let e = plan_changes(&s, &[set("force_limit=40@1s")]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--set force_limit=40@1s: force_limit = 40: loosens the safety limit (now 30); a \
             live change may only tighten it"
        );
        assert!(e.is::<BadInput>());
        // Checked in tick order: tightened to 10 at 1 s, then 20 at 2 s loosens it.
        let e =
            plan_changes(&s, &[set("force_limit=20@2s"), set("force_limit=10@1s")]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("--set force_limit=20@2s: force_limit = 20: loosens")
        );
        let e = plan_changes(&s, &[set("kappa9=1@1s")]).unwrap_err();
        assert!(
            e.to_string()
                .contains("kappa9: not a tunable parameter; the hrntsmc's are k1")
        );
        let e = plan_changes(&s, &[set("k1=1@1000s")]).unwrap_err();
        assert!(
            e.to_string().contains("is after the run's last tick"),
            "{e}"
        );
        let e = plan_changes(&s, &[set("r2=2@1s")]).unwrap_err();
        assert!(
            e.to_string().ends_with("r2 = 2: must satisfy 0 < r < 1"),
            "{e}"
        );
    }

    /// The live setter: checked against what was sent, delivered to both children, refused for
    /// a passed tick or a loosening; the values in force follow the children's events.
    #[test]
    fn a_live_set_is_checked_sent_and_followed_by_the_childrens_events() {
        let s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
        let link = Link::open("params-unit").unwrap();
        let names = ServiceNames::new(&link::fresh_run_id()).unwrap();
        let mut port = ParamsPort::open(&link, &names, &s, None).unwrap();
        let mut controller = link::protocol::param_subscriber(&link, &names).unwrap();
        assert_eq!(
            port.set("k1", 2.5, 10).unwrap_err(),
            "k1: the controller or the plant no longer reads the params service"
        );
        let mut plant = link::protocol::param_subscriber(&link, &names).unwrap();
        // Before the first truth: the margin from tick 0, not tick 0 itself.
        assert_eq!(port.live_tick(), LIVE_MARGIN_TICKS);
        port.note(&Record::Truth(
            link::PlantTruth {
                seq: 300,
                ..link::PlantTruth::default()
            },
            0,
        ));
        assert_eq!((port.last_tick(), port.live_tick()), (Some(300), 500));
        port.set("k1", 2.5, port.live_tick()).unwrap();
        for rx in [&mut controller, &mut plant] {
            let c = rx.try_recv().unwrap().unwrap();
            assert_eq!((c.tick, c.name_str(), c.value), (500, "k1", 2.5));
        }
        let e = port.set("k1", 3.0, 300).unwrap_err();
        assert!(e.starts_with("k1: tick 300 has passed"), "{e}");
        let e = port.set("force_limit", 31.0, 600).unwrap_err();
        assert!(e.contains("loosens the safety limit"), "{e}");
        let e = port.set("r2", 1.0, 600).unwrap_err();
        assert_eq!(e, "r2 = 1: must satisfy 0 < r < 1");
        // Sent, not yet applied: the values in force are the scenario's until the event.
        let current = |p: &ParamsPort, n: &str| {
            p.current()
                .into_iter()
                .find(|(k, _)| k == n)
                .map(|(_, v)| v)
        };
        assert_eq!(current(&port, "k1"), Some(2.0));
        assert_eq!(current(&port, "watchdog"), Some(100.0));
        let applied = common::params::ChangeRecord {
            tick: 500,
            name: "k1".to_owned(),
            old: 2.0,
            new: 2.5,
            outcome: common::params::Outcome::Applied,
        };
        let mut e = link::protocol::param_event(&applied, port.tick_ns());
        e.code = Sender::Controller.code();
        port.note(&Record::Event(e, 0));
        assert_eq!(current(&port, "k1"), Some(2.5));
        assert_eq!(port.current().len(), 21 + 4);
    }
}
