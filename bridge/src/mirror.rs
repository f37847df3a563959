//! The mirror: each route reads one service on one side and sends it on the other, the
//! samples unchanged (their sequence numbers too, so the monitor's gap count covers the
//! network as it covers shared memory).
//!
//! * [`Outgoing`]: an iceoryx2 subscriber of the service, whose samples go out on zenoh under
//!   the service's key. Its subscriber's gaps are the samples the bridge could not read in
//!   time (real time: the service overwrites; lockstep: it blocks the sender instead).
//! * [`Incoming`]: a zenoh subscriber of the key, whose samples are published into the
//!   service, with the options the process it stands in for would use. Its iceoryx2
//!   publisher is opened only when the far side is up ([`Mirror::attach`]): until then what
//!   arrives waits in the subscriber's queue.
//!
//! [`Mirror::pump`] takes the events first, then moves every data sample, then forwards the
//! events it took: an event (a Stop) never overtakes the samples sent before it.

use crate::codec::Wire;
use crate::net::PRIORITY;
use anyhow::{Context, Result, anyhow};
use link::protocol::remote::RouteCount;
use link::{Link, LinkOptions, Payload, Rx, Sequenced, Tx};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;

/// Messages a route's zenoh subscriber holds before the network waits for the bridge: 1024
/// lockstep batches (262 144 samples, 0.26 s of a lockstep run at its fastest) or 1 s of one
/// real-time link.
pub const NETWORK_QUEUE: usize = 1024;

/// One route of the mirror.
pub trait Route {
    /// Reads what has arrived, holding it; how many.
    fn take(&mut self) -> Result<usize>;
    /// Sends what it holds.
    fn give(&mut self) -> Result<()>;
    /// What it moved.
    fn count(&self) -> RouteCount;
    /// Its peers on this side: the service's publishers (outgoing) or subscribers (incoming,
    /// 0 before it is attached).
    fn peers(&self) -> usize;
    /// Opens the iceoryx2 publisher of an incoming route (see [`Incoming::attach`]); nothing
    /// for an outgoing one.
    fn attach(&mut self, _link: &Link, _block_timeout: std::time::Duration) -> Result<()> {
        Ok(())
    }
    /// Closes the iceoryx2 publisher of an incoming route: its subscribers see their publisher
    /// go (the plant's `controller_lost` rule, when the far side's controller is lost); nothing
    /// for an outgoing one.
    fn detach(&mut self) {}
    /// Whether it is an incoming route (its samples come from the network).
    fn incoming(&self) -> bool {
        false
    }
}

/// A service read from iceoryx2 and put on zenoh.
pub struct Outgoing<T: Payload + Sequenced + Wire> {
    rx: Rx<T>,
    publisher: Publisher<'static>,
    keep: fn(&T) -> bool,
    held: Vec<Vec<u8>>,
    forwarded: u64,
}

impl<T: Payload + Sequenced + Wire> Outgoing<T> {
    /// Subscribes to `service` with `options` and declares its zenoh publisher on `key`; only the
    /// samples `keep` says yes to go out (the events of this side's processes).
    pub fn open(
        link: &Link,
        session: &zenoh::Session,
        service: &str,
        key: &str,
        options: LinkOptions,
        congestion: zenoh::qos::CongestionControl,
        keep: fn(&T) -> bool,
    ) -> Result<Self> {
        let rx = link.subscriber(service, options)?;
        let publisher = session
            .declare_publisher(key.to_owned())
            .congestion_control(congestion)
            .priority(PRIORITY)
            .express(true)
            .wait()
            .map_err(|e| anyhow!("declaring the zenoh publisher {key}: {e}"))?;
        Ok(Self {
            rx,
            publisher,
            keep,
            held: Vec::new(),
            forwarded: 0,
        })
    }

    /// How many publishers the service has on this side.
    pub fn publisher_count(&self) -> usize {
        self.rx.publisher_count()
    }
}

impl<T: Payload + Sequenced + Wire> Route for Outgoing<T> {
    fn take(&mut self) -> Result<usize> {
        let mut n = 0;
        loop {
            let mut bytes = None;
            let got = self.rx.try_recv_with(|v| {
                if (self.keep)(v) {
                    let mut b = Vec::with_capacity(256);
                    v.encode(&mut b);
                    bytes = Some(b);
                }
            })?;
            if !got {
                return Ok(n);
            }
            if let Some(b) = bytes {
                self.held.push(b);
                n += 1;
            }
        }
    }

    fn give(&mut self) -> Result<()> {
        for b in self.held.drain(..) {
            self.publisher
                .put(b)
                .wait()
                .map_err(|e| anyhow!("putting {}: {e}", self.publisher.key_expr()))?;
            self.forwarded += 1;
        }
        Ok(())
    }

    fn peers(&self) -> usize {
        self.publisher_count()
    }

    fn count(&self) -> RouteCount {
        RouteCount {
            service: self.rx.service().to_owned(),
            way: "to-network".to_owned(),
            forwarded: self.forwarded,
            lost: self.rx.lost(),
            undecodable: 0,
        }
    }
}

/// A service taken from zenoh and published into iceoryx2.
pub struct Incoming<T: Payload + Sequenced + Wire> {
    service: String,
    options: LinkOptions,
    sub: Subscriber<FifoChannelHandler<Sample>>,
    tx: Option<Tx<T>>,
    held: Vec<T>,
    forwarded: u64,
    undecodable: u64,
    /// The sequence numbers that did not arrive (a data link's: one publisher's numbers).
    gaps: Option<common::metrics::SeqGaps>,
    /// The wake-up service notified after each sample given (the measurements', for a
    /// controller that waits on `measurement.ready`).
    wakes: Option<(String, Option<link::Notifier>)>,
}

impl<T: Payload + Sequenced + Wire> Incoming<T> {
    /// Subscribes to `key`; [`Incoming::attach`] opens the publisher of `service` with
    /// `options`.
    pub fn open(
        session: &zenoh::Session,
        service: &str,
        key: &str,
        options: LinkOptions,
    ) -> Result<Self> {
        let sub = session
            .declare_subscriber(key.to_owned())
            .with(zenoh::handlers::FifoChannel::new(NETWORK_QUEUE))
            .wait()
            .map_err(|e| anyhow!("declaring the zenoh subscriber {key}: {e}"))?;
        Ok(Self {
            service: service.to_owned(),
            options,
            sub,
            tx: None,
            held: Vec::new(),
            forwarded: 0,
            undecodable: 0,
            gaps: None,
            wakes: None,
        })
    }

    /// Notifies the event service `service` after each sample given, as the process it stands
    /// in for does (the plant notifies `measurement.ready` after each measurement).
    #[must_use]
    pub fn notifying(mut self, service: &str) -> Self {
        self.wakes = Some((service.to_owned(), None));
        self
    }

    /// Counts the sequence numbers that do not arrive (a data link, whose samples are one
    /// publisher's, numbered 0, 1, 2, …): what the network dropped.
    #[must_use]
    pub fn counting_gaps(mut self) -> Self {
        self.gaps = Some(common::metrics::SeqGaps::default());
        self
    }

    /// Opens the iceoryx2 publisher; a send waits at most `block_timeout` for a full
    /// subscriber (`Block` services).
    pub fn attach(&mut self, link: &Link, block_timeout: std::time::Duration) -> Result<()> {
        let mut tx = link
            .publisher(&self.service, self.options)
            .with_context(|| format!("publishing {}", self.service))?;
        tx.set_block_timeout(Some(block_timeout));
        self.tx = Some(tx);
        if let Some((service, notifier)) = &mut self.wakes {
            *notifier = Some(
                link.notifier(service)
                    .with_context(|| format!("notifying {service}"))?,
            );
        }
        Ok(())
    }

    /// How many subscribers the service has on this side (0 before [`Incoming::attach`]).
    pub fn subscriber_count(&self) -> usize {
        self.tx.as_ref().map_or(0, Tx::subscriber_count)
    }
}

impl<T: Payload + Sequenced + Wire> Route for Incoming<T> {
    fn take(&mut self) -> Result<usize> {
        if self.tx.is_none() {
            return Ok(0);
        }
        let mut n = 0;
        while let Some(s) = self
            .sub
            .try_recv()
            .map_err(|e| anyhow!("reading {}: {e}", self.sub.key_expr()))?
        {
            match T::decode(&s.payload().to_bytes()) {
                Ok(v) => {
                    if let Some(g) = &mut self.gaps {
                        g.push_declared(v.seq(), v.skipped_total());
                    }
                    self.held.push(v);
                    n += 1;
                }
                Err(_) => self.undecodable += 1,
            }
        }
        Ok(n)
    }

    fn give(&mut self) -> Result<()> {
        let Some(tx) = &mut self.tx else {
            return Ok(());
        };
        let notifier = self.wakes.as_ref().and_then(|(_, n)| n.as_ref());
        for v in self.held.drain(..) {
            tx.send(&v)?;
            self.forwarded += 1;
            if let Some(n) = notifier {
                n.notify()?;
            }
        }
        Ok(())
    }

    fn peers(&self) -> usize {
        self.subscriber_count()
    }

    fn attach(&mut self, link: &Link, block_timeout: std::time::Duration) -> Result<()> {
        Incoming::attach(self, link, block_timeout)
    }

    fn detach(&mut self) {
        self.tx = None;
        if let Some((_, n)) = &mut self.wakes {
            *n = None;
        }
    }

    fn incoming(&self) -> bool {
        true
    }

    fn count(&self) -> RouteCount {
        RouteCount {
            service: self.service.clone(),
            way: "from-network".to_owned(),
            forwarded: self.forwarded,
            lost: self.gaps.map_or(0, |g| g.lost),
            undecodable: self.undecodable,
        }
    }
}

/// Every route of one side: the events' routes and the data's.
pub struct Mirror {
    /// The pause after a pass that moved nothing (`crate::routes::idle`).
    pub idle: std::time::Duration,
    /// The parameter changes and the events, in the order they are given on: taken first, in
    /// the reverse order, given last.
    pub control: Vec<Box<dyn Route>>,
    /// The data links.
    pub data: Vec<Box<dyn Route>>,
}

impl Mirror {
    /// One pass: the control messages that have arrived are taken, then every data sample is
    /// moved, then the control messages go on; whether anything moved.
    ///
    /// What is taken later holds everything sent before what was taken earlier (each way keeps
    /// its order), so taking in the reverse of the order of giving keeps causes before their
    /// effects: the events are taken first and given last, after the data, and after the
    /// parameter changes, which the monitor sends before its Ready (a plant that sees the Ready
    /// finds the changes already in its queue, as from a local monitor).
    pub fn pump(&mut self) -> Result<bool> {
        let mut n = 0;
        for r in self.control.iter_mut().rev() {
            n += r.take()?;
        }
        for r in &mut self.data {
            n += r.take()?;
            r.give()?;
        }
        for r in &mut self.control {
            r.give()?;
        }
        Ok(n > 0)
    }

    /// What every route moved.
    pub fn counts(&self) -> Vec<RouteCount> {
        self.data
            .iter()
            .chain(&self.control)
            .map(|r| r.count())
            .collect()
    }
}
