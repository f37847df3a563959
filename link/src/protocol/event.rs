//! The events service: who sent an event ([`Sender`]), what the processes have announced
//! ([`PeerNews`]), and one process's end of the service ([`Events`]).

use std::time::Duration;

use runtime::now_ns;
use serde::{Deserialize, Serialize};

use super::counters::RxCounters;
use crate::convert::EVENT_OPTIONS;
use crate::msg::{RunEvent, RunEventKind};
use crate::transport::{Link, LinkError, Rx, ServiceNames, Tx};

/// Who sent a [`RunEvent`]; stored in [`RunEvent::code`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sender {
    /// `plant-proc`.
    Plant = 1,
    /// `controller-proc`.
    Controller = 2,
    /// `monitor`.
    Monitor = 3,
}

impl Sender {
    /// Every sender.
    pub const ALL: [Self; 3] = [Self::Plant, Self::Controller, Self::Monitor];

    /// The value in [`RunEvent::code`].
    pub const fn code(self) -> u32 {
        self as u32
    }

    /// Decodes [`RunEvent::code`]; `None` for an unknown sender.
    pub const fn from_code(code: u32) -> Option<Self> {
        match code {
            1 => Some(Self::Plant),
            2 => Some(Self::Controller),
            3 => Some(Self::Monitor),
            _ => None,
        }
    }

    /// The process name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Controller => "controller",
            Self::Monitor => "monitor",
        }
    }

    const fn index(self) -> usize {
        self as usize - 1
    }
}

/// The sender of `e`, if known.
pub fn sender_of(e: &RunEvent) -> Option<Sender> {
    Sender::from_code(e.code)
}

/// What the processes have announced on the events service so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PeerNews {
    ready: [bool; 3],
    started: bool,
    stopped: [Option<u64>; 3],
}

impl PeerNews {
    /// Folds in one event.
    pub fn note(&mut self, e: &RunEvent) {
        let Some(s) = sender_of(e) else { return };
        match e.event_kind() {
            Some(RunEventKind::Ready) => self.ready[s.index()] = true,
            Some(RunEventKind::Start) if s == Sender::Plant => self.started = true,
            Some(RunEventKind::Stop) => self.stopped[s.index()] = Some(e.value),
            _ => {}
        }
    }

    /// Whether `s` published `Ready`.
    pub fn ready(&self, s: Sender) -> bool {
        self.ready[s.index()]
    }

    /// Whether the plant published `Start`.
    pub fn started(&self) -> bool {
        self.started
    }

    /// The `value` of `s`'s `Stop` (the plant: ticks done; the controller: answers), if it
    /// stopped.
    pub fn stopped(&self, s: Sender) -> Option<u64> {
        self.stopped[s.index()]
    }
}

/// Longest a `Block` event send waits for a full subscriber.
pub const EVENT_SEND_TIMEOUT: Duration = Duration::from_secs(1);

/// One process's end of the events service: it publishes as `sender` and reads everyone's
/// events (its own included) into [`PeerNews`].
#[derive(Debug)]
pub struct Events {
    rx: Rx<RunEvent>,
    tx: Tx<RunEvent>,
    sender: Sender,
    seq: u64,
    news: PeerNews,
    never_wait: bool,
    unsent: u64,
}

impl Events {
    /// Opens the events service. The subscriber comes first, so that it exists before any peer
    /// sees this process's data ports and announces itself.
    pub fn open(link: &Link, names: &ServiceNames, sender: Sender) -> Result<Self, LinkError> {
        let rx = link.subscriber(names.events(), EVENT_OPTIONS)?;
        let mut tx: Tx<RunEvent> = link.publisher(names.events(), EVENT_OPTIONS)?;
        tx.set_block_timeout(Some(EVENT_SEND_TIMEOUT));
        Ok(Self {
            rx,
            tx,
            sender,
            seq: 0,
            news: PeerNews::default(),
            never_wait: false,
            unsent: 0,
        })
    }

    /// While `on`, a send never waits: a subscriber whose buffer is full (a stopped monitor)
    /// misses the event, and its gap count shows it (the event's seq is taken), counted in
    /// [`unsent`](Self::unsent) here. For the real-time loop, which waits for no reader; the
    /// events around it (start, ready, stop) still wait, for at most [`EVENT_SEND_TIMEOUT`].
    pub fn never_wait(&mut self, on: bool) {
        self.never_wait = on;
        self.tx.set_block_timeout(Some(if on {
            Duration::ZERO
        } else {
            EVENT_SEND_TIMEOUT
        }));
    }

    /// Events a full subscriber missed while [`never_wait`](Self::never_wait) was on.
    pub fn unsent(&self) -> u64 {
        self.unsent
    }

    /// Publishes `e` as this sender: sets its `seq`, `code` and `stamp_ns`.
    pub fn send(&mut self, mut e: RunEvent) -> Result<(), LinkError> {
        e.seq = self.seq;
        e.code = self.sender.code();
        e.stamp_ns = now_ns();
        self.seq += 1;
        match self.tx.send(&e) {
            Err(LinkError::SendTimeout { .. }) if self.never_wait => {
                self.unsent += 1;
                Ok(())
            }
            r => r,
        }
    }

    /// Publishes an event of `kind` at plant time `t_ns`.
    pub fn publish(
        &mut self,
        kind: RunEventKind,
        value: u64,
        t_ns: u64,
        text: &str,
    ) -> Result<(), LinkError> {
        let mut e = RunEvent::new(kind, text);
        e.value = value;
        e.t_ns = t_ns;
        self.send(e)
    }

    /// Reads every pending event into [`news`](Self::news). Also keeps this process's own
    /// subscriber from filling up (the events service blocks).
    pub fn poll(&mut self) -> Result<(), LinkError> {
        self.poll_with(|_| {})
    }

    /// Like [`poll`](Self::poll), handing each event to `f` too (the monitor records them).
    pub fn poll_with(&mut self, mut f: impl FnMut(&RunEvent)) -> Result<(), LinkError> {
        while let Some(e) = self.rx.try_recv()? {
            self.news.note(&e);
            f(&e);
        }
        Ok(())
    }

    /// What the processes have announced so far.
    pub fn news(&self) -> &PeerNews {
        &self.news
    }

    /// The subscriber (e.g. to attach to a new publisher with `publisher_count`).
    pub fn rx(&self) -> &Rx<RunEvent> {
        &self.rx
    }

    /// The counters of the subscriber.
    pub fn rx_counters(&self) -> RxCounters {
        RxCounters::of(&self.rx)
    }

    /// The run prefix these events belong to.
    pub fn prefix(&self) -> &str {
        self.rx.service().trim_end_matches("/events")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sender_codes_round_trip() {
        for s in Sender::ALL {
            assert_eq!(Sender::from_code(s.code()), Some(s));
        }
        assert_eq!(Sender::from_code(0), None);
    }

    #[test]
    fn news_follow_the_events() {
        let mut n = PeerNews::default();
        let ev = |kind, s: Sender, value| {
            let mut e = RunEvent::new(kind, "");
            e.code = s.code();
            e.value = value;
            e
        };
        n.note(&ev(RunEventKind::Ready, Sender::Controller, 0));
        n.note(&ev(RunEventKind::Start, Sender::Controller, 0));
        assert!(n.ready(Sender::Controller) && !n.ready(Sender::Monitor));
        assert!(!n.started(), "only the plant starts a run");
        n.note(&ev(RunEventKind::Start, Sender::Plant, 7));
        n.note(&ev(RunEventKind::Stop, Sender::Plant, 7));
        assert!(n.started());
        assert_eq!(n.stopped(Sender::Plant), Some(7));
        assert_eq!(n.stopped(Sender::Controller), None);
    }
}
