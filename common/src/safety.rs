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
//! | [`TripRule::Watchdog`] | `watchdog_cycles` cycles in a row without a fresh command, once a first command was applied | the cycles |
//! | [`TripRule::ControllerLost`] | the process says the controller is gone (its publisher left, or its process died) | 0 |
//! | [`TripRule::LinkLost`] | the rig reports [`RigFaults::LINK_LOST`] | the fault bits |
//! | [`TripRule::RigFault`] | the rig reports any other fault | the fault bits |
//!
//! The watchdog counts cycles, not time, so it is the same rule for both clocks: with the
//! default of 2, a controller that stops answering after the command applied at tick j leaves
//! the force held at j+1 and zero from j+2 on.

use core::fmt;

use serde::{Deserialize, Serialize};

use crate::control::{Check, GainError};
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
    /// Cycles in a row without a fresh command that trip the watchdog, >= 1.
    pub watchdog_cycles: u32,
}

impl Default for Safety {
    fn default() -> Self {
        Self {
            enabled: true,
            force_limit_n: 30.0,
            track_m: [-6.0, 6.0],
            fallen_angle_deg: 90.0,
            watchdog_cycles: 2,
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
        watchdog_cycles: u32::MAX,
    };

    /// Validates every field against the scenario's initial state `x0` (a run that would trip
    /// at its first tick is refused).
    pub fn validate(&self, x0: &[f64; 4]) -> Result<(), GainError> {
        if !self.enabled {
            return Ok(());
        }
        Check::positive("force_limit_n", self.force_limit_n)?;
        let [lo, hi] = self.track_m;
        Check::finite("track_m[0]", lo)?;
        Check::finite("track_m[1]", hi)?;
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
            "watchdog_cycles",
            f64::from(self.watchdog_cycles),
            self.watchdog_cycles >= 1,
            "must be >= 1 cycle",
        )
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
            TripRule::Watchdog => format!("no fresh command for {v} cycles"),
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
    trip: Option<Trip>,
    misses: u32,
}

impl Supervisor {
    /// A supervisor with validated settings.
    pub fn new(cfg: Safety) -> Self {
        Self {
            cfg,
            trip: None,
            misses: 0,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &Safety {
        &self.cfg
    }

    /// The latched trip, if any.
    pub fn trip(&self) -> Option<Trip> {
        self.trip
    }

    /// Whether the supervisor tripped.
    pub fn tripped(&self) -> bool {
        self.trip.is_some()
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
    /// unless a rule trips; then zero. `armed` says whether a first command was applied (before
    /// it the watchdog waits: the controller's first answer may be latencies away).
    pub fn force(&mut self, tick: u64, u: f64, fresh: bool, armed: bool) -> f64 {
        if fresh {
            self.misses = 0;
            if !u.is_finite() || u.abs() > self.cfg.force_limit_n {
                self.trip_now(TripRule::Force, tick, u);
            }
        } else if armed {
            self.misses = self.misses.saturating_add(1);
            if self.misses >= self.cfg.watchdog_cycles {
                self.trip_now(TripRule::Watchdog, tick, f64::from(self.misses));
            }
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

    fn reading(x1: f64, x3: f64) -> Reading {
        Reading {
            x: [x1, 0.0, x3, 0.0],
            valid: ALL_VALID,
            force: 0.0,
        }
    }

    #[test]
    fn watchdog_zeroes_the_force_at_the_second_missed_cycle_and_latches() {
        let mut s = Supervisor::new(Safety::default());
        // Before the first command the watchdog waits.
        assert_eq!(s.force(0, 0.0, false, false), 0.0);
        assert_eq!(s.force(1, 0.0, false, false), 0.0);
        assert_eq!(s.force(2, 1.5, true, true), 1.5);
        assert_eq!(s.force(3, 1.5, false, true), 1.5); // held once
        assert_eq!(s.force(4, 1.5, false, true), 0.0); // second miss: zero
        assert_eq!(
            s.trip(),
            Some(Trip {
                rule: TripRule::Watchdog,
                tick: 4,
                value: 2.0
            })
        );
        // Latched: a fresh command does not bring the force back.
        assert_eq!(s.force(5, 1.0, true, true), 0.0);
    }

    #[test]
    fn a_fresh_command_resets_the_watchdog_count() {
        let mut s = Supervisor::new(Safety::default());
        for k in 0..100 {
            // Every other cycle missed: never two in a row.
            assert_eq!(s.force(k, 1.0, k % 2 == 0, true), 1.0);
        }
        assert!(!s.tripped());
    }

    #[test]
    fn force_limit_trips_on_excess_and_on_nan() {
        let mut s = Supervisor::new(Safety::default());
        assert_eq!(s.force(0, 30.0, true, true), 30.0); // at the limit: fine
        assert_eq!(s.force(1, -30.000_001, true, true), 0.0);
        assert_eq!(
            s.trip().map(|t| (t.rule, t.tick)),
            Some((TripRule::Force, 1))
        );
        let mut s = Supervisor::new(Safety::default());
        assert_eq!(s.force(0, f64::NAN, true, true), 0.0);
        assert_eq!(s.trip().map(|t| t.rule), Some(TripRule::Force));
    }

    #[test]
    fn track_and_fallen_limits_trip_on_valid_channels_only() {
        let cfg = Safety {
            track_m: [-0.4, 0.5],
            fallen_angle_deg: 30.0,
            ..Safety::default()
        };
        let mut s = Supervisor::new(cfg);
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
        let mut s = Supervisor::new(cfg);
        s.check_reading(7, &reading(-0.6, 0.0)); // -34.4 deg
        let t = s.trip().unwrap();
        assert_eq!((t.rule, t.tick), (TripRule::Fallen, 7));
        assert!((t.value + 34.377).abs() < 1e-3);
    }

    #[test]
    fn faults_and_a_lost_controller_trip() {
        let mut s = Supervisor::new(Safety::default());
        s.check_faults(3, RigFaults::NONE);
        assert!(!s.tripped());
        s.check_faults(4, RigFaults::LINK_LOST.with(RigFaults::SENSOR));
        assert_eq!(s.trip().map(|t| t.rule), Some(TripRule::LinkLost));
        let mut s = Supervisor::new(Safety::default());
        s.check_faults(5, RigFaults::EMERGENCY_STOP);
        assert_eq!(s.trip().map(|t| t.rule), Some(TripRule::RigFault));
        let mut s = Supervisor::new(Safety::default());
        s.controller_lost(9);
        assert_eq!(s.force(9, 2.0, false, true), 0.0);
        assert_eq!(
            s.trip().map(|t| (t.rule, t.tick)),
            Some((TripRule::ControllerLost, 9))
        );
    }

    #[test]
    fn off_never_trips() {
        let mut s = Supervisor::new(Safety::OFF);
        s.check_reading(0, &reading(3.0, 100.0));
        s.check_faults(0, RigFaults::LINK_LOST);
        s.controller_lost(0);
        for k in 0..10 {
            assert_eq!(s.force(k, 99.0, false, true), 99.0);
        }
        assert!(!s.tripped());
    }

    #[test]
    fn validation_names_the_field() {
        let x0 = [0.2, 0.0, 0.0, 0.0];
        let ok = Safety::default();
        ok.validate(&x0).unwrap();
        let bad = |s: Safety| s.validate(&x0).unwrap_err().field;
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
                watchdog_cycles: 0,
                ..ok
            }),
            "watchdog_cycles"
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
        Safety::OFF.validate(&x0).unwrap();
    }
}
