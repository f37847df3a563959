//! The live parameter changes of a run: the `{prefix}/params` service ([`PARAM_OPTIONS`]), the
//! monitor's end of it ([`ParamSender`]), the children's ([`drain_params`]), and the event that
//! reports each change as applied or refused ([`param_event`], read back by [`param_of`]).
//!
//! The monitor publishes; the controller and the plant subscribe, each applying the names it
//! holds (`common::params::owner`) at their tick and ignoring the others. Every change a child
//! takes ends as one `ParamChange` event of that child, so the recording has each change where it
//! took effect, and a change that came too late is in it as refused.

use std::time::Duration;

use common::params::{ChangeRecord, Outcome};

use crate::msg::{PARAM_NAME_LEN, ParamChange, RunEvent, RunEventKind};
use crate::transport::{Link, LinkError, LinkOptions, Rx, ServiceNames, Tx};

/// Depth of the params service [changes]: what a child's subscriber holds before it reads. The
/// monitor sends at most this many changes before a run starts (`monitor run --set`), when the
/// children do not read yet.
pub const PARAM_DEPTH: usize = 64;

/// Options of the params service, for every process: [`PARAM_DEPTH`], `Block` (no change is
/// ever overwritten), no history (both subscribers are attached before the monitor's first
/// send: they open it before their data ports, which the monitor waits for).
pub const PARAM_OPTIONS: LinkOptions = LinkOptions::block(PARAM_DEPTH).without_history();

/// Longest the monitor waits for a child whose params buffer is full (a child that stopped
/// reading): the send then fails, and the change is not made.
pub const PARAM_SEND_TIMEOUT: Duration = Duration::from_millis(100);

/// The subscribers a change must reach: the controller and the plant.
pub const PARAM_SUBSCRIBERS: usize = 2;

/// The monitor's end of the params service.
#[derive(Debug)]
pub struct ParamSender {
    tx: Tx<ParamChange>,
    seq: u64,
}

impl ParamSender {
    /// Opens the params service as its publisher. Open it before starting the children.
    pub fn open(link: &Link, names: &ServiceNames) -> Result<Self, LinkError> {
        let mut tx = link.publisher(names.params(), PARAM_OPTIONS)?;
        tx.set_block_timeout(Some(PARAM_SEND_TIMEOUT));
        Ok(Self { tx, seq: 0 })
    }

    /// The subscribers registered (the children, once they opened their ports).
    pub fn subscribers(&self) -> usize {
        self.tx.subscriber_count()
    }

    /// Publishes "`name` becomes `value` before `tick`"; its sequence number. A name longer than
    /// [`PARAM_NAME_LEN`] bytes is refused.
    pub fn send(&mut self, tick: u64, name: &str, value: f64) -> Result<u64, LinkError> {
        let c = ParamChange::new(self.seq, tick, name, value).ok_or_else(|| LinkError::Send {
            service: self.tx.service().to_owned(),
            reason: format!(
                "parameter name '{}' is longer than {PARAM_NAME_LEN} bytes or holds a NUL",
                name.escape_debug()
            ),
        })?;
        self.tx.send(&c)?;
        self.seq += 1;
        Ok(c.seq)
    }
}

/// Opens a child's subscriber on the params service.
pub fn param_subscriber(link: &Link, names: &ServiceNames) -> Result<Rx<ParamChange>, LinkError> {
    link.subscriber(names.params(), PARAM_OPTIONS)
}

/// Hands every pending change to `f`, in order. Cheap when none is pending (once a tick).
pub fn drain_params(
    rx: &mut Rx<ParamChange>,
    mut f: impl FnMut(common::params::ParamChange),
) -> Result<(), LinkError> {
    while let Some(c) = rx.try_recv()? {
        f(common::params::ParamChange::from(&c));
    }
    Ok(())
}

impl From<&ParamChange> for common::params::ParamChange {
    fn from(c: &ParamChange) -> Self {
        Self {
            seq: c.seq,
            tick: c.tick,
            name: c.name_str().to_owned(),
            value: c.value,
        }
    }
}

/// The event that reports a change as it ended: kind [`RunEventKind::ParamChange`], `value` =
/// the new value's f64 bits, `t_ns` = the plant time of the tick it named (`tick * tick_ns`),
/// text `"applied k1 2.0 -> 2.5"` or `"refused force_limit 30.0 -> 40.0: <why>"` (the values
/// in Rust's round-trip `{:?}` form, so [`param_of`] reads the old one back exactly).
pub fn param_event(r: &ChangeRecord, tick_ns: u64) -> RunEvent {
    let head = format!(
        "{} {} {:?} -> {:?}",
        if r.applied() { "applied" } else { "refused" },
        r.name,
        r.old,
        r.new
    );
    let text = match &r.outcome {
        Outcome::Applied => head,
        Outcome::Refused(why) => format!("{head}: {why}"),
    };
    let mut e = RunEvent::new(RunEventKind::ParamChange, &text);
    e.value = r.new.to_bits();
    e.t_ns = r.tick.saturating_mul(tick_ns);
    e
}

/// The change an event reports, in a run whose tick is `tick_ns`; `None` if it is not a
/// parameter change. A refusal's reason is what the text kept of it (it may be cut).
pub fn param_of(e: &RunEvent, tick_ns: u64) -> Option<ChangeRecord> {
    if e.event_kind() != Some(RunEventKind::ParamChange) {
        return None;
    }
    let text = e.text_str();
    let (head, why) = text
        .split_once(": ")
        .map_or((text, None), |(h, w)| (h, Some(w)));
    let mut words = head.split_whitespace();
    let verb = words.next()?;
    let name = words.next()?.to_owned();
    let old = words.next()?.parse().ok()?;
    let outcome = match verb {
        "applied" => Outcome::Applied,
        "refused" => Outcome::Refused(why.unwrap_or_default().to_owned()),
        _ => return None,
    };
    Some(ChangeRecord {
        tick: e.t_ns / tick_ns.max(1),
        name,
        old,
        new: f64::from_bits(e.value),
        outcome,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_change_event_reads_back_exactly() {
        let r = ChangeRecord {
            tick: 1000,
            name: "k1".to_owned(),
            old: 2.0,
            new: 0.1 + 0.2,
            outcome: Outcome::Applied,
        };
        let e = param_event(&r, 1_000_000);
        assert_eq!(e.text_str(), "applied k1 2.0 -> 0.30000000000000004");
        assert_eq!(e.t_ns, 1_000_000_000);
        assert_eq!(param_of(&e, 1_000_000), Some(r));
        let refused = ChangeRecord {
            tick: 7,
            name: "force_limit".to_owned(),
            old: 30.0,
            new: 40.0,
            outcome: Outcome::Refused("force_limit = 40: loosens the safety limit".to_owned()),
        };
        let e = param_event(&refused, 1_000_000);
        assert_eq!(
            e.text_str(),
            "refused force_limit 30.0 -> 40.0: force_limit = 40: loosens the safety limit"
        );
        assert_eq!(param_of(&e, 1_000_000), Some(refused));
        assert_eq!(param_of(&RunEvent::new(RunEventKind::Stop, "x"), 1), None);
        // The longest head fits the text: a 32-byte name and two 24-character values.
        let long = ChangeRecord {
            tick: 1,
            name: "n".repeat(PARAM_NAME_LEN),
            old: -1.234_567_890_123_456_7e-300,
            new: -f64::MIN_POSITIVE,
            outcome: Outcome::Refused("a long reason that is cut".repeat(3)),
        };
        let back = param_of(&param_event(&long, 1), 1).unwrap();
        assert_eq!(
            (back.old.to_bits(), back.new.to_bits()),
            (long.old.to_bits(), long.new.to_bits())
        );
    }

    #[test]
    fn a_payload_name_is_bounded_and_reads_back() {
        let c = ParamChange::new(3, 9, "schedule.r_max", 12.5).unwrap();
        assert_eq!(c.name_str(), "schedule.r_max");
        let back = common::params::ParamChange::from(&c);
        assert_eq!(
            (back.seq, back.tick, back.name.as_str()),
            (3, 9, "schedule.r_max")
        );
        assert!(ParamChange::new(0, 0, &"x".repeat(PARAM_NAME_LEN + 1), 1.0).is_none());
        assert!(ParamChange::new(0, 0, "a\0b", 1.0).is_none());
    }
}
