//! Which services cross, which way, with which options: the routes of each side, defined
//! once for both ends of a remote run.
//!
//! | service | real time | lockstep | way |
//! |---|---|---|---|
//! | `P/measurement`, `P/truth`, `P/command`, `P/telemetry` | the link itself | its tap (`P/<link>.tap`) | rig box -> monitor |
//! | `P/events` | the plant's and the controller's | the same | rig box -> monitor |
//! | `P/events` | the monitor's | the same | monitor -> rig box |
//! | `P/params` | every change | the same | monitor -> rig box |
//!
//! Each side's iceoryx2 ports take the options of the process they stand in for: on the rig
//! box, the monitor's subscribers (opened before the children, so their deeper buffers make
//! the services, as a local monitor's do) and its events and params publishers; on the
//! workstation, the children's publishers.

use crate::codec::Wire;
use crate::mirror::{Incoming, Mirror, Outgoing, Route};
use crate::net::{self, Keys};
use anyhow::Result;
use link::protocol::{PARAM_OPTIONS, Sender, TAP_OPTIONS};
use link::{
    Clock, CommandBatch, EVENT_OPTIONS, ForceCommand, Link, Measurement, MeasurementBatch,
    ParamChange, Payload, PlantTruth, RunEvent, Sequenced, ServiceNames, Telemetry, TelemetryBatch,
    TruthBatch,
};

/// The two ends of a remote run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The rig box: the plant and the controller (`bridge serve`).
    Rig,
    /// The workstation: the monitor (`bridge attach`).
    Monitor,
}

impl Side {
    /// `rig`, `monitor`: its part of the keys.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rig => "rig",
            Self::Monitor => "monitor",
        }
    }

    /// The other end.
    #[must_use]
    pub fn far(self) -> Self {
        match self {
            Self::Rig => Self::Monitor,
            Self::Monitor => Self::Rig,
        }
    }
}

fn from_children(e: &RunEvent) -> bool {
    matches!(
        Sender::from_code(e.code),
        Some(Sender::Plant | Sender::Controller)
    )
}

fn from_monitor(e: &RunEvent) -> bool {
    Sender::from_code(e.code) == Some(Sender::Monitor)
}

fn every<T>(_: &T) -> bool {
    true
}

/// One data link, the rig box's way out and the workstation's way in.
fn data<T: Payload + Sequenced + Wire>(
    side: Side,
    link: &Link,
    session: &zenoh::Session,
    keys: &Keys,
    service: &str,
    clock: Clock,
    tapped: bool,
) -> Result<Box<dyn Route>> {
    let key = keys.service(service);
    Ok(match side {
        Side::Rig => {
            let options = if tapped {
                TAP_OPTIONS
            } else {
                clock.monitor_options()
            };
            Box::new(Outgoing::<T>::open(
                link,
                session,
                service,
                &key,
                options,
                net::congestion(clock, true),
                every,
            )?)
        }
        Side::Monitor => {
            let options = if tapped {
                TAP_OPTIONS
            } else {
                clock.peer_options()
            };
            Box::new(Incoming::<T>::open(session, service, &key, options)?.counting_gaps())
        }
    })
}

/// Every route of `side` for the run of `names` on `clock`.
pub fn mirror(
    side: Side,
    clock: Clock,
    link: &Link,
    session: &zenoh::Session,
    names: &ServiceNames,
) -> Result<Mirror> {
    let keys = Keys::new(names.prefix())?;
    let mut m = Mirror::default();
    let (s, k) = (session, &keys);
    m.data = match clock {
        Clock::Realtime => vec![
            data::<Measurement>(side, link, s, k, names.measurement(), clock, false)?,
            data::<PlantTruth>(side, link, s, k, names.truth(), clock, false)?,
            data::<ForceCommand>(side, link, s, k, names.command(), clock, false)?,
            data::<Telemetry>(side, link, s, k, names.telemetry(), clock, false)?,
        ],
        Clock::Lockstep => vec![
            data::<MeasurementBatch>(side, link, s, k, names.measurement_tap(), clock, true)?,
            data::<TruthBatch>(side, link, s, k, names.truth_tap(), clock, true)?,
            data::<CommandBatch>(side, link, s, k, names.command_tap(), clock, true)?,
            data::<TelemetryBatch>(side, link, s, k, names.telemetry_tap(), clock, true)?,
        ],
    };
    // The order of giving (`Mirror::control`): the changes before the events.
    let params = keys.service(names.params());
    m.control.push(match side {
        Side::Rig => Box::new(Incoming::<ParamChange>::open(
            session,
            names.params(),
            &params,
            PARAM_OPTIONS,
        )?),
        Side::Monitor => Box::new(Outgoing::<ParamChange>::open(
            link,
            session,
            names.params(),
            &params,
            PARAM_OPTIONS,
            net::CONGESTION,
            every,
        )?),
    });
    let events = names.events();
    let keep: fn(&RunEvent) -> bool = match side {
        Side::Rig => from_children,
        Side::Monitor => from_monitor,
    };
    m.control.push(Box::new(Outgoing::<RunEvent>::open(
        link,
        session,
        events,
        &keys.events_from(side.name()),
        EVENT_OPTIONS,
        net::CONGESTION,
        keep,
    )?));
    m.control.push(Box::new(Incoming::<RunEvent>::open(
        session,
        events,
        &keys.events_from(side.far().name()),
        EVENT_OPTIONS,
    )?));
    Ok(m)
}
