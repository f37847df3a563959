//! Live parameter changes, pure: a change names a parameter, a value and the tick before which
//! it takes effect ([`ParamChange`]); a [`ChangeQueue`] holds the changes of one side (the
//! controller's gains, or the plant's safety limits) until their tick, and refuses one whose tick
//! has passed; every change ends as a [`ChangeRecord`], applied or refused, with the value before
//! and after.
//!
//! The tick is the measurement's sequence number on the controller's side (a change for tick k
//! takes effect before the controller answers the first measurement sensed at k or later) and the
//! plant's tick on the plant's side (before the plant senses tick k). Both sides act on ticks, not
//! on the time a change arrives: given its changes in advance, a lockstep run is deterministic,
//! and a replay that applies the recorded changes at their ticks reproduces it.
//!
//! Who owns a name: [`owner`]. The gains' names are the controller's
//! ([`Gains::param_names`](crate::control::Gains::param_names)), the live safety limits the
//! plant's ([`LIVE_LIMITS`]).

use crate::control::Gains;
use crate::safety::LIVE_LIMITS;

/// One change asked for: the parameter `name` becomes `value` before tick `tick`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamChange {
    /// The sender's number of the change (0, 1, 2, ...).
    pub seq: u64,
    /// The tick before which it takes effect.
    pub tick: u64,
    /// The parameter (`k1`, `schedule.r_max`, `force_limit`, ...).
    pub name: String,
    /// Its new value, in the parameter's unit.
    pub value: f64,
}

/// What became of a change.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// In force from its tick on.
    Applied,
    /// Not applied, for the reason given (its tick had passed; the new value breaks a rule or
    /// would loosen a safety limit).
    Refused(String),
}

/// A change as it ended: applied or refused, with the values before and after.
#[derive(Debug, Clone, PartialEq)]
pub struct ChangeRecord {
    /// The tick it named.
    pub tick: u64,
    /// The parameter.
    pub name: String,
    /// Its value before the change (and after it, when refused).
    pub old: f64,
    /// The value asked for.
    pub new: f64,
    /// Applied or refused.
    pub outcome: Outcome,
}

impl ChangeRecord {
    /// What became of `c`, whose parameter was `old` before it.
    pub fn of(c: ParamChange, old: f64, outcome: Outcome) -> Self {
        Self {
            tick: c.tick,
            name: c.name,
            old,
            new: c.value,
            outcome,
        }
    }

    /// Whether it was applied.
    pub fn applied(&self) -> bool {
        self.outcome == Outcome::Applied
    }
}

/// The side of the loop that holds a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    /// The controller: its gains and the LESO's schedule.
    Controller,
    /// The plant: the safety supervisor's live limits.
    Plant,
}

/// Who holds the parameter `name` in a run with `gains`; `None` if no one.
pub fn owner(gains: &Gains, name: &str) -> Option<Owner> {
    if gains.param_names().contains(&name) {
        Some(Owner::Controller)
    } else if LIVE_LIMITS.contains(&name) {
        Some(Owner::Plant)
    } else {
        None
    }
}

/// The changes of one side waiting for their tick, in tick order (changes for the same tick in
/// the order they came).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChangeQueue {
    pending: Vec<ParamChange>,
    /// The newest tick acted on.
    passed: Option<u64>,
}

impl ChangeQueue {
    /// Takes `c` to apply at its tick, or gives it back when its tick has passed (the tick was
    /// acted on already: it must be refused).
    pub fn push(&mut self, c: ParamChange) -> Result<(), ParamChange> {
        if self.passed.is_some_and(|p| c.tick <= p) {
            return Err(c);
        }
        let at = self.pending.partition_point(|p| p.tick <= c.tick);
        self.pending.insert(at, c);
        Ok(())
    }

    /// The loop is about to act on `tick`: the changes due by then, in order (none, and no
    /// allocation, on almost every tick). `tick` counts as passed from now on.
    pub fn due(&mut self, tick: u64) -> Vec<ParamChange> {
        self.passed = Some(self.passed.map_or(tick, |p| p.max(tick)));
        let n = self.pending.partition_point(|p| p.tick <= tick);
        if n == 0 {
            return Vec::new();
        }
        self.pending.drain(..n).collect()
    }

    /// The newest tick acted on.
    pub fn passed(&self) -> Option<u64> {
        self.passed
    }

    /// Changes waiting.
    pub fn len(&self) -> usize {
        self.pending.len()
    }

    /// Whether none is waiting.
    pub fn is_empty(&self) -> bool {
        self.pending.is_empty()
    }
}

/// The reason a change that came after its tick is refused.
pub fn late(c: &ParamChange, passed: Option<u64>) -> String {
    match passed {
        Some(p) => format!("tick {} had passed (at {p})", c.tick),
        None => format!("tick {} had passed", c.tick),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn change(seq: u64, tick: u64) -> ParamChange {
        ParamChange {
            seq,
            tick,
            name: "k1".to_owned(),
            value: seq as f64,
        }
    }

    #[test]
    fn changes_come_due_at_their_tick_in_order_and_a_late_one_is_given_back() {
        let mut q = ChangeQueue::default();
        for (seq, tick) in [(0, 5), (1, 3), (2, 5), (3, 9)] {
            q.push(change(seq, tick)).unwrap();
        }
        assert!(q.due(2).is_empty());
        assert_eq!(q.due(3), [change(1, 3)]);
        assert!(q.due(4).is_empty());
        // Tick 5 and 6 skipped (a measurement lost): due at the first tick acted on after.
        assert_eq!(q.due(7), [change(0, 5), change(2, 5)]);
        assert_eq!(q.push(change(4, 7)), Err(change(4, 7)));
        assert_eq!(late(&change(4, 7), q.passed()), "tick 7 had passed (at 7)");
        q.push(change(5, 8)).unwrap();
        assert_eq!(q.len(), 2);
        assert_eq!(q.due(100), [change(5, 8), change(3, 9)]);
        assert!(q.is_empty());
    }

    #[test]
    fn each_name_has_one_owner() {
        let g = Gains::Hrntsmc(crate::control::HrntsmcGains::TABLE1);
        assert_eq!(owner(&g, "k1"), Some(Owner::Controller));
        assert_eq!(owner(&g, "schedule.t_ramp"), Some(Owner::Controller));
        assert_eq!(owner(&g, "force_limit"), Some(Owner::Plant));
        assert_eq!(owner(&g, "kappa3"), None);
        for n in LIVE_LIMITS {
            assert!(!g.param_names().contains(&n));
        }
    }
}
