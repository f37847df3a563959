//! The safety supervisor: the rules that take the force away from the controller and put the
//! rig into its safe state, for every rig, simulated or real.
//!
//! [`PlantLoop`](crate::sim::PlantLoop) consults the [`Supervisor`] at every tick, after the rig
//! was read and before the force is written. A rule that breaks **trips** it: the force written
//! from that tick on is zero, the rig gets its [`safe_stop`](crate::rig::Rig::safe_stop), and
//! the trip latches for the rest of the run (a reset is a new run). The first trip is the one
//! reported ([`Trip`]: the rule and the tick).
//!
//! | rule | trips when | value in [`Trip::value`] |
//! | --- | --- | --- |
//! | [`TripRule::Force`] | a command asks for `|u| > force_limit_n`, or for a non-finite force | the force [N] |
//! | [`TripRule::Track`] | the cart leaves `track_m` (x3, if its channel is valid) | x3 [m] |
//! | [`TripRule::Fallen`] | `|x1| > fallen_angle_deg` (if its channel is valid) | x1 [deg] |
//! | [`TripRule::Watchdog`] | `watchdog` of plant time without a fresh command, once the watchdog is armed | the time since the last fresh command [ms] |
//! | [`TripRule::ControllerLost`] | the process says the controller is gone (its publisher left, or its process died) | 0 |
//! | [`TripRule::LinkLost`] | the rig reports [`RigFaults::LINK_LOST`] | the fault bits |
//! | [`TripRule::RigFault`] | the rig reports any other fault | the fault bits |
//!
//! The watchdog is a time on the plant's own clock: the ticks the supervisor ran since the last
//! fresh command, times the tick. It is the same rule for both clocks (lockstep counts the same
//! ticks, so a run stays deterministic): with `watchdog` = W and a tick of T, a controller whose
//! last fresh command was applied at tick j leaves the force held up to tick j + ceil(W/T) - 1
//! and zero from j + ceil(W/T) on. The ticks of a stall of the real-time plant itself
//! ([`PlantLoop::stall`](crate::sim::PlantLoop::stall): its computer ran neither them nor the
//! supervisor) do not count: the controller's answers arrive during the stall, and the rig's own
//! silence watchdog is what guards a rig against a stalled host (`docs/rig-contract.md`). The default of [`DEFAULT_WATCHDOG`] and the evidence for it are in
//! `docs/rig-contract.md` ("Choosing the watchdog").
//!
//! The watchdog **arms** once the loop runs steadily: after [`STEADY_TICKS`] ticks in a row each
//! applied a fresh command, and at the latest one `watchdog` after the first command was
//! applied. Before that a missing command holds the last force (or zero, before the first), so
//! the start-up of the links, the first page faults and a controller's first slow answers never
//! trip it, and a controller that answers once and then never again still trips it one watchdog
//! after its answer. A dead controller does not wait for the watchdog: the plant watches its
//! process and trips [`TripRule::ControllerLost`] at the next tick.

use core::fmt;
use core::time::Duration;

use serde::{Deserialize, Serialize};

use crate::check::{Check, GainError, ParamError};
use crate::rig::{Reading, RigFaults};

/// The supervisor's settings: the `[safety]` table of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Safety {
    /// Whether the supervisor guards the run. `monitor paper` runs the paper's math unguarded
    /// (a fallen pendulum is one of its results); `plant-proc` refuses to drive a real rig
    /// unguarded.
    pub enabled: bool,
    /// The largest |u| a command may ask for [N], typically the controller's `u_max` (30 N in
    /// the paper) or the motor's rating.
    pub force_limit_n: f64,
    /// The cart track `[min, max]` [m]. The default of +-6 m covers every paper run that stays
    /// up (the HNTSMC of case 3 reaches 5.7 m); a bench rig has well under +-0.5 m.
    pub track_m: [f64; 2],
    /// |x1| beyond which the pendulum counts as fallen [deg], typically 30-90; it must exceed
    /// the initial angle (a rig that starts hanging sets it above 180, which turns the check
    /// off).
    pub fallen_angle_deg: f64,
    /// Longest stretch of plant time without a fresh command before the force is zeroed and
    /// the rig stopped, at least one tick (`watchdog = "100ms"` in a scenario file, any
    /// humantime duration). [`DEFAULT_WATCHDOG`] by default; a bench rig tightens it (see
    /// `docs/rig-contract.md`, "Choosing the watchdog").
    #[serde(with = "duration_text")]
    pub watchdog: Duration,
    /// How long the run goes on after a trip before it ends (`trip_tail = "1s"`): the tail
    /// records the safe stop and what the rig did right after it, then the experiment is over,
    /// since nothing after a trip is the controller's. [`DEFAULT_TRIP_TAIL`] by default.
    #[serde(with = "duration_text")]
    pub trip_tail: Duration,
    /// Run on to the scenario's end after a trip, with zero force (the free swing), instead of
    /// ending a [`trip_tail`](Self::trip_tail) after it (`--continue-after-trip`).
    pub continue_after_trip: bool,
}

/// The watchdog's default: 100 ms of plant time without a fresh command. The evidence, measured, is
/// in `docs/rig-contract.md` ("Choosing the watchdog") and `docs/watchdog-evidence.md`: every
/// paper controller that holds the pendulum without a fault (all but case 3's HRNTSMC, which falls
/// at 1 ms of command latency) rides through a command outage of at least 132 ms at its worst
/// moment; the project's 2-vCPU VM, under `stress-ng --cpu 2`, once woke the SCHED_FIFO controller
/// 64 ms late (the hypervisor held its vCPU), which a 50 ms watchdog turned into a trip and a fall;
/// and it is the default of an EtherCAT drive's sync-manager watchdog. A bench rig tightens it:
/// a worst-case 30 N held for 100 ms moves the cart 443 mm with its braking, 114 mm in 50 ms.
pub const DEFAULT_WATCHDOG: Duration = Duration::from_millis(100);

/// The tail a run records after a trip before it ends: 1 s of plant time. It holds the safe stop
/// and the whole fall that follows: on the paper's cart-pole, after a watchdog trip (the HRNTSMC,
/// commands withheld from 5 s on), the pendulum passes the supervisor's 90 deg 0.66 s (case 1)
/// and 0.97 s (case 2) after the trip (the unit test
/// `the_default_trip_tail_holds_the_fall_that_follows_a_watchdog_trip` in `sim.rs`). Longer
/// shows only an uncontrolled pendulum swinging (`continue_after_trip` keeps all of it);
/// shorter cuts the fall short.
pub const DEFAULT_TRIP_TAIL: Duration = Duration::from_secs(1);

/// The widest cart track [m] a scenario may give, on either side: the simulated cart-pole's own
/// track. Every paper run that stays up fits in it (the HNTSMC of case 3 reaches 5.7 m, the
/// furthest; `docs/rig-contract.md`), a bench rig has well under +-0.5 m, and a limit beyond the
/// track would let the cart leave it without a trip: the rule would be off.
pub const MAX_TRACK_M: f64 = 6.0;

/// Ticks in a row with a fresh command after which the watchdog arms: the controller has
/// answered every period for this long, so the links are up and the loop runs steadily.
pub const STEADY_TICKS: u32 = 10;

/// A [`Duration`] as humantime text in files (`"100ms"`, `"1s 500ms"`), read back by
/// [`humantime::parse_duration`].
mod duration_text {
    use core::time::Duration;
    use serde::{Deserialize, Deserializer, Serializer, de::Error as _};

    pub fn serialize<S: Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&humantime::format_duration(*d))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Duration, D::Error> {
        let text = String::deserialize(d)?;
        humantime::parse_duration(&text).map_err(|e| {
            D::Error::custom(format!(
                "'{}' is not a duration ({e}); write it with its unit, e.g. \"100ms\" or \"1s\"",
                crate::text::excerpt(&text, 40)
            ))
        })
    }
}

impl Default for Safety {
    fn default() -> Self {
        Self {
            enabled: true,
            force_limit_n: 30.0,
            track_m: [-6.0, 6.0],
            fallen_angle_deg: 90.0,
            watchdog: DEFAULT_WATCHDOG,
            trip_tail: DEFAULT_TRIP_TAIL,
            continue_after_trip: false,
        }
    }
}

impl Safety {
    /// No supervision (the paper's reproduction).
    pub const OFF: Self = Self {
        enabled: false,
        force_limit_n: f64::INFINITY,
        track_m: [f64::NEG_INFINITY, f64::INFINITY],
        fallen_angle_deg: 180.0,
        watchdog: Duration::MAX,
        trip_tail: DEFAULT_TRIP_TAIL,
        continue_after_trip: false,
    };

    /// Validates every field against the scenario's initial state `x0`, its tick `tick_ns`
    /// (a run that would trip at its first tick is refused) and the controller's saturation
    /// `u_max` (`readings.u_max`). A limit that would switch its rule off is refused: a force
    /// limit above `u_max` (every controller clamps its force to `u_max`, eq 24's `TotalLaw` in `control`,
    /// so only a non-finite force could trip it), a track beyond [`MAX_TRACK_M`].
    pub fn validate(&self, x0: &[f64; 4], tick_ns: u64, u_max: f64) -> Result<(), GainError> {
        if !self.enabled {
            return Ok(());
        }
        Check::positive("force_limit_n", self.force_limit_n)?;
        Check::rule(
            "force_limit_n",
            self.force_limit_n,
            self.force_limit_n <= u_max,
            "must be <= readings.u_max, the controller's saturation (30 N in the paper): the \
             controller never asks for more, so a higher limit could never trip",
        )?;
        let [lo, hi] = self.track_m;
        Check::finite("track_m[0]", lo)?;
        Check::finite("track_m[1]", hi)?;
        for (field, end) in [("track_m[0]", lo), ("track_m[1]", hi)] {
            Check::rule(
                field,
                end,
                end.abs() <= MAX_TRACK_M,
                "must be within +-6 m, the simulated track (a limit beyond the track could \
                 never trip)",
            )?;
        }
        Check::rule("track_m[1]", hi, hi > lo, "must be > track_m[0]")?;
        Check::rule(
            "track_m",
            x0[2],
            (lo..=hi).contains(&x0[2]),
            "must contain the initial cart position initial_state[2]",
        )?;
        Check::positive("fallen_angle_deg", self.fallen_angle_deg)?;
        Check::rule(
            "fallen_angle_deg",
            self.fallen_angle_deg,
            self.fallen_angle_deg <= 360.0,
            "must be <= 360",
        )?;
        Check::rule(
            "fallen_angle_deg",
            self.fallen_angle_deg,
            x0[0].abs().to_degrees() < self.fallen_angle_deg,
            "must exceed the initial angle |initial_state[0]|",
        )?;
        Check::rule(
            "watchdog",
            self.watchdog.as_secs_f64() * 1e3,
            self.watchdog.as_nanos() >= u128::from(tick_ns),
            "must be at least one tick (1/rate_hz), in ms here",
        )
    }

    /// The rules these settings leave off in a run of `steps` ticks of `tick_ns` (ticks
    /// `0..=steps`), each a sentence that starts with the rule: every rule when the supervisor
    /// is disabled, and a watchdog that is not shorter than the run (its first trip would come
    /// after the last tick; `--watchdog-cycles 1000000` puts it out of the way of an outage
    /// experiment). Reports say so loudly: a rule that is off must never pass for one that held.
    /// (The other limits are bounded by [`validate`](Self::validate) instead.)
    pub fn rules_off(&self, steps: u64, tick_ns: u64) -> Vec<String> {
        if !self.enabled {
            return vec![
                "every rule: the supervisor is disabled ([safety] enabled = false)".to_owned(),
            ];
        }
        let mut off = Vec::new();
        // The first command acts from tick 1; the watchdog trips `watchdog_ticks` misses after
        // the newest fresh one, at tick 1 + watchdog_ticks at the earliest.
        if self.watchdog_ticks(tick_ns) >= steps {
            off.push(format!(
                "watchdog: {} without a fresh command is not shorter than the run ({}), so it \
                 can never trip",
                humantime::format_duration(self.watchdog),
                humantime::format_duration(Duration::from_nanos(steps.saturating_mul(tick_ns)))
            ));
        }
        off
    }

    /// The ticks a run goes on after the tick of a trip, `None` when it runs to its end
    /// ([`continue_after_trip`](Self::continue_after_trip)): the trip tail in whole ticks of
    /// `tick_ns`, rounded up.
    pub fn trip_tail_ticks(&self, tick_ns: u64) -> Option<u64> {
        if self.continue_after_trip {
            return None;
        }
        let ticks = self
            .trip_tail
            .as_nanos()
            .div_ceil(u128::from(tick_ns.max(1)));
        Some(u64::try_from(ticks).unwrap_or(u64::MAX))
    }

    /// The watchdog in whole ticks of `tick_ns`, rounded up: the misses in a row that trip it.
    pub fn watchdog_ticks(&self, tick_ns: u64) -> u64 {
        let ticks = self
            .watchdog
            .as_nanos()
            .div_ceil(u128::from(tick_ns.max(1)));
        u64::try_from(ticks).unwrap_or(u64::MAX).max(1)
    }
}

/// The limits of [`Safety`] that may be changed while a run goes on, each only tightened
/// ([`Safety::tightened`]), by the name and in the unit of its knob (`common::knob`, which a
/// test holds them to): `force_limit` [N], `track_limit` [m] (the track becomes `[-M, M]`),
/// `fallen_angle` [deg] and `watchdog` [ms].
pub const LIVE_LIMITS: [&str; 4] = ["force_limit", "track_limit", "fallen_angle", "watchdog"];

impl Safety {
    /// The value of the live limit `name` ([`LIVE_LIMITS`]) in its unit; `None` for another
    /// name. `track_limit` is the narrower side of the track, `min(-track_m[0], track_m[1])`.
    pub fn param(&self, name: &str) -> Option<f64> {
        Some(match name {
            "force_limit" => self.force_limit_n,
            "track_limit" => (-self.track_m[0]).min(self.track_m[1]),
            "fallen_angle" => self.fallen_angle_deg,
            "watchdog" => self.watchdog.as_secs_f64() * 1e3,
            _ => return None,
        })
    }

    /// Every live limit and its value, in the order of [`LIVE_LIMITS`].
    pub fn params(&self) -> Vec<(&'static str, f64)> {
        LIVE_LIMITS
            .iter()
            .filter_map(|&n| Some((n, self.param(n)?)))
            .collect()
    }

    /// These settings with the live limit `name` set to `value` (in its unit, see
    /// [`LIVE_LIMITS`]), which must tighten it or leave it as it is: a lower force limit, a
    /// track `[-value, value]` inside the current one, a smaller fallen angle, a shorter
    /// watchdog. A loosening is refused ([`ParamError::Loosens`]), as is any limit of a
    /// disabled supervisor, a value that is not a positive finite number, and an unknown name.
    pub fn tightened(&self, name: &str, value: f64) -> Result<Self, ParamError> {
        let Some(old) = self.param(name) else {
            return Err(ParamError::Unknown {
                name: name.to_owned(),
                owner: "safety supervisor".to_owned(),
                known: LIVE_LIMITS.join(", "),
            });
        };
        if !self.enabled {
            return Err(ParamError::Disabled {
                name: name.to_owned(),
            });
        }
        Check::positive(name, value)?;
        let mut out = *self;
        let loosens = match name {
            "force_limit" => {
                out.force_limit_n = value;
                value > self.force_limit_n
            }
            "track_limit" => {
                out.track_m = [-value, value];
                -value < self.track_m[0] || value > self.track_m[1]
            }
            "fallen_angle" => {
                out.fallen_angle_deg = value;
                value > self.fallen_angle_deg
            }
            _ => {
                let ns = (value * 1e6).round();
                Check::rule(
                    name,
                    value,
                    ns < u64::MAX as f64,
                    "must fit the watchdog's nanoseconds",
                )?;
                out.watchdog = Duration::from_nanos(ns as u64);
                out.watchdog > self.watchdog
            }
        };
        if loosens {
            return Err(ParamError::Loosens {
                name: name.to_owned(),
                old,
                new: value,
            });
        }
        Ok(out)
    }
}

/// Which rule tripped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TripRule {
    /// A command beyond the force limit.
    Force,
    /// The cart left its track.
    Track,
    /// The pendulum fell.
    Fallen,
    /// No fresh command for too many cycles.
    Watchdog,
    /// The controller is gone.
    ControllerLost,
    /// The rig's link is lost.
    LinkLost,
    /// The rig reported a fault.
    RigFault,
}

impl TripRule {
    /// Every rule.
    pub const ALL: [Self; 7] = [
        Self::Force,
        Self::Track,
        Self::Fallen,
        Self::Watchdog,
        Self::ControllerLost,
        Self::LinkLost,
        Self::RigFault,
    ];

    /// The rule's name in events, reports and files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Force => "force",
            Self::Track => "track",
            Self::Fallen => "fallen",
            Self::Watchdog => "watchdog",
            Self::ControllerLost => "controller_lost",
            Self::LinkLost => "link_lost",
            Self::RigFault => "rig_fault",
        }
    }

    /// The rule of a name; `None` if unknown.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.name() == name)
    }
}

impl fmt::Display for TripRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A trip: the rule, the tick at which the force became zero, and the offending value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trip {
    /// The rule that broke.
    pub rule: TripRule,
    /// The tick from which the force is zero.
    pub tick: u64,
    /// The offending value (see the module table).
    pub value: f64,
}

impl Trip {
    /// One line for a person: what broke, with its value.
    pub fn describe(&self) -> String {
        let v = self.value;
        match self.rule {
            TripRule::Force => format!("command of {v} N beyond the force limit"),
            TripRule::Track => format!("cart at {v:.4} m, outside the track"),
            TripRule::Fallen => format!("pendulum at {v:.1} deg, fallen"),
            TripRule::Watchdog => format!("no fresh command for {v} ms"),
            TripRule::ControllerLost => "the controller is gone".to_owned(),
            TripRule::LinkLost => "the rig's link is lost".to_owned(),
            TripRule::RigFault => {
                format!("the rig reports {}", RigFaults(v as u32).names())
            }
        }
    }
}

/// The supervisor of one run. Pure: it sees readings, commands and faults, and decides the
/// force; the caller writes it to the rig.
#[derive(Debug, Clone, Copy)]
pub struct Supervisor {
    cfg: Safety,
    tick_ns: u64,
    watchdog_ticks: u64,
    trip: Option<Trip>,
    /// Whether a fresh command was applied yet.
    commanded: bool,
    /// Supervised ticks since the newest fresh command.
    misses: u64,
    /// Supervised ticks since the first fresh command.
    since_first: u64,
    /// Fresh commands at consecutive supervised ticks, up to [`STEADY_TICKS`].
    steady: u32,
    armed: bool,
}

impl Supervisor {
    /// A supervisor with validated settings, for a loop of tick `tick_ns`.
    pub fn new(cfg: Safety, tick_ns: u64) -> Self {
        Self {
            cfg,
            tick_ns,
            watchdog_ticks: cfg.watchdog_ticks(tick_ns),
            trip: None,
            commanded: false,
            misses: 0,
            since_first: 0,
            steady: 0,
            armed: false,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &Safety {
        &self.cfg
    }

    /// Takes new settings between two ticks (tightened ones, [`Safety::tightened`]), keeping
    /// its state: a latched trip, the watchdog's count of misses and whether it is armed. The
    /// next tick is checked against them.
    pub fn retune(&mut self, cfg: Safety) {
        self.cfg = cfg;
        self.watchdog_ticks = cfg.watchdog_ticks(self.tick_ns);
    }

    /// The latched trip, if any.
    pub fn trip(&self) -> Option<Trip> {
        self.trip
    }

    /// Whether the supervisor tripped.
    pub fn tripped(&self) -> bool {
        self.trip.is_some()
    }

    /// Whether the watchdog is armed (see the module docs).
    pub fn watchdog_armed(&self) -> bool {
        self.armed
    }

    fn trip_now(&mut self, rule: TripRule, tick: u64, value: f64) {
        if self.cfg.enabled && self.trip.is_none() {
            self.trip = Some(Trip { rule, tick, value });
        }
    }

    /// Checks the rig's reading of tick `tick` (the rig's own channels, before any injected
    /// fault): the track and the fallen pendulum.
    pub fn check_reading(&mut self, tick: u64, r: &Reading) {
        let [lo, hi] = self.cfg.track_m;
        if r.is_valid(2) && !(lo..=hi).contains(&r.x[2]) {
            self.trip_now(TripRule::Track, tick, r.x[2]);
        }
        if r.is_valid(0) && r.x[0].abs().to_degrees() > self.cfg.fallen_angle_deg {
            self.trip_now(TripRule::Fallen, tick, r.x[0].to_degrees());
        }
    }

    /// Checks the rig's own faults at tick `tick`. The rig's safe state after the supervisor's
    /// own safe stop is not a new fault.
    pub fn check_faults(&mut self, tick: u64, faults: RigFaults) {
        if faults.contains(RigFaults::LINK_LOST) {
            self.trip_now(TripRule::LinkLost, tick, f64::from(faults.0));
        } else if faults.any() && !(self.tripped() && faults == RigFaults::SAFE_STATE) {
            self.trip_now(TripRule::RigFault, tick, f64::from(faults.0));
        }
    }

    /// The controller is gone: trips at `tick` (the next tick the loop finishes).
    pub fn controller_lost(&mut self, tick: u64) {
        self.trip_now(TripRule::ControllerLost, tick, 0.0);
    }

    /// The force to write at tick `tick`: `u`, the newest command (held when `fresh` is false),
    /// unless a rule trips; then zero. Ticks come in order, one call each.
    pub fn force(&mut self, tick: u64, u: f64, fresh: bool) -> f64 {
        if self.commanded {
            self.since_first = self.since_first.saturating_add(1);
        }
        if fresh {
            if !u.is_finite() || u.abs() > self.cfg.force_limit_n {
                self.trip_now(TripRule::Force, tick, u);
            }
            let in_a_row = self.commanded && self.misses == 0;
            self.steady = if in_a_row {
                self.steady.saturating_add(1)
            } else {
                1
            };
            self.commanded = true;
            self.misses = 0;
        } else {
            self.steady = 0;
            if self.commanded {
                self.misses = self.misses.saturating_add(1);
            }
        }
        self.armed |= self.commanded
            && (self.steady >= STEADY_TICKS || self.since_first >= self.watchdog_ticks);
        if self.armed && self.misses >= self.watchdog_ticks {
            let ms = self.misses.saturating_mul(self.tick_ns) as f64 / 1e6;
            self.trip_now(TripRule::Watchdog, tick, ms);
        }
        if self.tripped() { 0.0 } else { u }
    }
}

#[cfg(test)]
// Forces are copied or zero: exact comparison is the point.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::faults::ALL_VALID;

    #[test]
    fn a_live_limit_is_only_tightened_and_a_loosening_is_refused_naming_it() {
        let s = Safety::default();
        // 30 N -> 20 N tightens.
        assert_eq!(
            s.tightened("force_limit", 20.0).unwrap().force_limit_n,
            20.0
        );
        let e = s.tightened("force_limit", 40.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "force_limit = 40: loosens the safety limit (now 30); a live change may only \
             tighten it"
        );
        // The same value is no loosening.
        assert_eq!(s.tightened("force_limit", 30.0).unwrap(), s);
        assert_eq!(
            s.tightened("track_limit", 0.5).unwrap().track_m,
            [-0.5, 0.5]
        );
        assert!(matches!(
            s.tightened("track_limit", 7.0),
            Err(ParamError::Loosens { .. })
        ));
        // An asymmetric track [-1, 5]: its narrower side is 1 m, so 2 m would widen it.
        let asym = Safety {
            track_m: [-1.0, 5.0],
            ..s
        };
        assert_eq!(asym.param("track_limit"), Some(1.0));
        assert!(asym.tightened("track_limit", 2.0).is_err());
        assert_eq!(
            s.tightened("fallen_angle", 45.0).unwrap().fallen_angle_deg,
            45.0
        );
        assert!(s.tightened("fallen_angle", 120.0).is_err());
        // 100 ms -> 20 ms.
        let w = s.tightened("watchdog", 20.0).unwrap();
        assert_eq!(w.watchdog, Duration::from_millis(20));
        assert_eq!(w.param("watchdog"), Some(20.0));
        let e = s.tightened("watchdog", 250.0).unwrap_err();
        assert!(e.to_string().starts_with("watchdog = 250: loosens"), "{e}");
        // Not positive, unknown, or a disabled supervisor.
        assert_eq!(
            s.tightened("force_limit", -1.0).unwrap_err().to_string(),
            "force_limit = -1: must be > 0"
        );
        assert!(s.tightened("force_limit", f64::NAN).is_err());
        let e = s.tightened("trip_tail", 1.0).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("trip_tail: not a tunable parameter of the safety supervisor"),
            "{e}"
        );
        assert!(matches!(
            Safety::OFF.tightened("force_limit", 10.0),
            Err(ParamError::Disabled { .. })
        ));
    }

    #[test]
    fn a_retuned_supervisor_keeps_its_state_and_checks_the_next_tick_by_the_new_limits() {
        let mut sup = Supervisor::new(Safety::default(), 1_000_000);
        for k in 0..20 {
            assert_eq!(sup.force(k, 25.0, true), 25.0);
        }
        assert!(sup.watchdog_armed());
        sup.retune(Safety::default().tightened("force_limit", 20.0).unwrap());
        assert!(sup.watchdog_armed(), "the watchdog stays armed");
        assert_eq!(sup.force(20, 25.0, true), 0.0);
        let trip = sup.trip().unwrap();
        assert_eq!(
            (trip.rule, trip.tick, trip.value),
            (TripRule::Force, 20, 25.0)
        );
    }

    fn reading(x1: f64, x3: f64) -> Reading {
        Reading {
            x: [x1, 0.0, x3, 0.0],
            valid: ALL_VALID,
            force: 0.0,
        }
    }

    /// A 1 kHz supervisor with a watchdog of `ms`.
    fn at_1khz(ms: u64) -> Supervisor {
        Supervisor::new(
            Safety {
                watchdog: Duration::from_millis(ms),
                ..Safety::default()
            },
            1_000_000,
        )
    }

    /// Arms `s` with fresh commands of `u` at ticks `0..STEADY_TICKS`.
    fn arm(s: &mut Supervisor, u: f64) -> u64 {
        for k in 0..u64::from(STEADY_TICKS) {
            assert_eq!(s.force(k, u, true), u);
        }
        assert!(s.watchdog_armed());
        u64::from(STEADY_TICKS)
    }

    #[test]
    fn a_2ms_watchdog_zeroes_the_force_at_the_second_missed_cycle_and_latches() {
        let mut s = at_1khz(2);
        // Before the first command the watchdog waits.
        assert_eq!(s.force(0, 0.0, false), 0.0);
        assert_eq!(s.force(1, 0.0, false), 0.0);
        let mut s = at_1khz(2);
        let k = arm(&mut s, 1.5);
        assert_eq!(s.force(k, 1.5, false), 1.5); // held once: 1 ms since the last fresh one
        assert_eq!(s.force(k + 1, 1.5, false), 0.0); // 2 ms: zero
        assert_eq!(
            s.trip(),
            Some(Trip {
                rule: TripRule::Watchdog,
                tick: k + 1,
                value: 2.0
            })
        );
        // Latched: a fresh command does not bring the force back.
        assert_eq!(s.force(k + 2, 1.0, true), 0.0);
    }

    #[test]
    fn the_watchdog_is_a_time_rounded_up_to_whole_ticks() {
        // 100 ms at 1 kHz: held for 99 ticks after the last fresh command, zero at the 100th.
        let mut s = at_1khz(100);
        let k = arm(&mut s, -3.1);
        let last = k - 1;
        for t in k..last + 100 {
            assert_eq!(s.force(t, -3.1, false), -3.1, "tick {t}");
        }
        assert_eq!(s.force(last + 100, -3.1, false), 0.0);
        assert_eq!(
            s.trip().map(|t| (t.tick, t.value)),
            Some((last + 100, 100.0))
        );
        // 2.5 ms at 1 kHz is 3 ticks; 1.5 ms at 500 Hz is 1 tick.
        let w = |us: u64, tick_ns: u64| {
            Safety {
                watchdog: Duration::from_micros(us),
                ..Safety::default()
            }
            .watchdog_ticks(tick_ns)
        };
        assert_eq!((w(2_500, 1_000_000), w(1_500, 2_000_000)), (3, 1));
        assert_eq!(Safety::OFF.watchdog_ticks(1_000_000), u64::MAX);
    }

    #[test]
    fn a_fresh_command_resets_the_watchdog() {
        let mut s = at_1khz(2);
        let k = arm(&mut s, 1.0);
        for t in k..k + 100 {
            // Every other cycle missed: never two in a row.
            assert_eq!(s.force(t, 1.0, t % 2 == 0), 1.0);
        }
        assert!(!s.tripped());
    }

    #[test]
    fn start_up_never_trips_before_the_loop_runs_steadily() {
        // A controller that answers every other tick from its start never runs ten in a row:
        // the watchdog arms one watchdog (2 ms) after its first answer, and still never trips.
        let mut s = at_1khz(2);
        for t in 0..1_000 {
            assert_eq!(s.force(t, 1.0, t % 2 == 1), 1.0);
        }
        assert!(s.watchdog_armed() && !s.tripped());
        // A first answer at 0, a gap of 39 ticks within a 50 ms
        // watchdog: not armed, the force held; nine fresh ticks in a row: still not armed; the
        // tenth arms it.
        let mut s = at_1khz(50);
        assert_eq!(s.force(0, 2.0, true), 2.0);
        for t in 1..40 {
            assert_eq!(s.force(t, 2.0, false), 2.0);
        }
        for t in 40..49 {
            assert_eq!(s.force(t, 2.0, true), 2.0);
        }
        assert!(!s.watchdog_armed());
        assert_eq!(s.force(49, 2.0, true), 2.0);
        assert!(s.watchdog_armed() && !s.tripped());
    }

    #[test]
    fn a_controller_that_answers_once_trips_one_watchdog_after_its_answer() {
        let mut s = at_1khz(20);
        assert_eq!(s.force(5, 1.0, true), 1.0);
        for t in 6..25 {
            assert_eq!(s.force(t, 1.0, false), 1.0);
        }
        assert_eq!(s.force(25, 1.0, false), 0.0);
        assert_eq!(
            s.trip().map(|t| (t.rule, t.tick, t.value)),
            Some((TripRule::Watchdog, 25, 20.0))
        );
    }

    #[test]
    fn force_limit_trips_on_excess_and_on_nan() {
        let mut s = Supervisor::new(Safety::default(), 1_000_000);
        assert_eq!(s.force(0, 30.0, true), 30.0); // at the limit: fine
        assert_eq!(s.force(1, -30.000_001, true), 0.0);
        assert_eq!(
            s.trip().map(|t| (t.rule, t.tick)),
            Some((TripRule::Force, 1))
        );
        let mut s = Supervisor::new(Safety::default(), 1_000_000);
        assert_eq!(s.force(0, f64::NAN, true), 0.0);
        assert_eq!(s.trip().map(|t| t.rule), Some(TripRule::Force));
    }

    #[test]
    fn track_and_fallen_limits_trip_on_valid_channels_only() {
        let cfg = Safety {
            track_m: [-0.4, 0.5],
            fallen_angle_deg: 30.0,
            ..Safety::default()
        };
        let mut s = Supervisor::new(cfg, 1_000_000);
        s.check_reading(0, &reading(0.5, 0.45)); // 28.6 deg, inside the track
        assert!(!s.tripped());
        let mut invalid = reading(0.0, -0.41);
        invalid.valid = ALL_VALID & !(1 << 2);
        s.check_reading(1, &invalid);
        assert!(!s.tripped(), "an invalid cart channel is not a trip");
        s.check_reading(2, &reading(0.0, -0.41));
        assert_eq!(
            s.trip().map(|t| (t.rule, t.tick)),
            Some((TripRule::Track, 2))
        );
        let mut s = Supervisor::new(cfg, 1_000_000);
        s.check_reading(7, &reading(-0.6, 0.0)); // -34.4 deg
        let t = s.trip().unwrap();
        assert_eq!((t.rule, t.tick), (TripRule::Fallen, 7));
        assert!((t.value + 34.377).abs() < 1e-3);
    }

    #[test]
    fn faults_and_a_lost_controller_trip() {
        let mut s = Supervisor::new(Safety::default(), 1_000_000);
        s.check_faults(3, RigFaults::NONE);
        assert!(!s.tripped());
        s.check_faults(4, RigFaults::LINK_LOST.with(RigFaults::SENSOR));
        assert_eq!(s.trip().map(|t| t.rule), Some(TripRule::LinkLost));
        let mut s = Supervisor::new(Safety::default(), 1_000_000);
        s.check_faults(5, RigFaults::EMERGENCY_STOP);
        assert_eq!(s.trip().map(|t| t.rule), Some(TripRule::RigFault));
        let mut s = Supervisor::new(Safety::default(), 1_000_000);
        s.controller_lost(9);
        assert_eq!(s.force(9, 2.0, false), 0.0);
        assert_eq!(
            s.trip().map(|t| (t.rule, t.tick)),
            Some((TripRule::ControllerLost, 9))
        );
    }

    #[test]
    fn off_never_trips() {
        let mut s = Supervisor::new(Safety::OFF, 1_000_000);
        s.check_reading(0, &reading(3.0, 100.0));
        s.check_faults(0, RigFaults::LINK_LOST);
        s.controller_lost(0);
        for k in 0..10 {
            assert_eq!(s.force(k, 99.0, false), 99.0);
        }
        assert!(!s.tripped());
    }

    #[test]
    fn a_rule_the_settings_leave_off_is_named() {
        // 100 s at 1 kHz.
        let steps = 100_000;
        assert!(Safety::default().rules_off(steps, 1_000_000).is_empty());
        let long = Safety {
            // --watchdog-cycles 4294967295 at 1 kHz: 49.7 days.
            watchdog: Duration::from_millis(u64::from(u32::MAX)),
            ..Safety::default()
        };
        assert_eq!(
            long.rules_off(steps, 1_000_000),
            [
                "watchdog: 1month 19days 6h 29m 11s 295ms without a fresh command is not shorter than the \
              run (1m 40s), so it can never trip"
            ]
        );
        // One tick shorter than the run: it can trip at the last tick.
        let just = Safety {
            watchdog: Duration::from_millis(99_999),
            ..Safety::default()
        };
        assert!(just.rules_off(steps, 1_000_000).is_empty());
        assert_eq!(Safety::OFF.rules_off(steps, 1_000_000).len(), 1);
        assert!(Safety::OFF.rules_off(steps, 1_000_000)[0].starts_with("every rule"));
    }

    #[test]
    fn validation_names_the_field() {
        let x0 = [0.2, 0.0, 0.0, 0.0];
        let ok = Safety::default();
        ok.validate(&x0, 1_000_000, 30.0).unwrap();
        let bad = |s: Safety| s.validate(&x0, 1_000_000, 30.0).unwrap_err().field;
        assert_eq!(
            bad(Safety {
                track_m: [0.5, -0.5],
                ..ok
            }),
            "track_m[1]"
        );
        assert_eq!(
            bad(Safety {
                track_m: [0.1, 0.5],
                ..ok
            }),
            "track_m"
        );
        assert_eq!(
            bad(Safety {
                watchdog: Duration::from_micros(999),
                ..ok
            }),
            "watchdog"
        );
        assert_eq!(
            bad(Safety {
                fallen_angle_deg: 10.0,
                ..ok
            }),
            "fallen_angle_deg"
        );
        assert_eq!(
            bad(Safety {
                force_limit_n: -1.0,
                ..ok
            }),
            "force_limit_n"
        );
        Safety::OFF.validate(&x0, 1_000_000, 30.0).unwrap();
    }
}
