//! Which services cross, which way, with which options: the routes of each side, defined
//! once for both ends of a remote run.
//!
//! With the controller on the rig box ([`ControllerOn::RigBox`]):
//!
//! | service | real time | lockstep | way |
//! |---|---|---|---|
//! | `P/measurement`, `P/truth`, `P/command`, `P/telemetry` | the link itself | its tap (`P/<link>.tap`) | rig box -> monitor |
//! | `P/events` | the plant's and the controller's | the same | rig box -> monitor |
//! | `P/events` | the monitor's | the same | monitor -> rig box |
//! | `P/params` | every change | the same | monitor -> rig box |
//!
//! With the controller on the workstation ([`ControllerOn::Workstation`], real time only), the
//! loop itself crosses:
//!
//! | service | way |
//! |---|---|
//! | `P/measurement` (and a `P/measurement.ready` wake-up after each), `P/truth` | rig box -> workstation |
//! | `P/command` | workstation -> rig box |
//! | `P/telemetry` | stays on the workstation |
//! | `P/events`: the plant's | rig box -> workstation |
//! | `P/events`: the controller's and the monitor's | workstation -> rig box |
//! | `P/params`: every change (the plant's limits; the controller reads its own here) | workstation -> rig box |
//!
//! Each side's iceoryx2 ports take the options of the process they stand in for: on the rig
//! box, the monitor's subscribers (opened before the children, so their deeper buffers make
//! the services, as a local monitor's do), the controller's command publisher, and the
//! monitor's events and params publishers; on the workstation, the plant's publishers (the
//! children's, with the controller on the rig box) and a monitor-deep subscriber of the
//! commands.

use crate::codec::Wire;
use crate::mirror::{Incoming, Mirror, Outgoing, Route};
use crate::net::{self, Keys};
use anyhow::{Result, bail};
use link::protocol::remote::ControllerOn;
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

fn from_plant(e: &RunEvent) -> bool {
    Sender::from_code(e.code) == Some(Sender::Plant)
}

fn from_controller_or_monitor(e: &RunEvent) -> bool {
    matches!(
        Sender::from_code(e.code),
        Some(Sender::Controller | Sender::Monitor)
    )
}

fn every<T>(_: &T) -> bool {
    true
}

/// The pause of a side's mirror after a pass that moved nothing: how long a sample may wait
/// on each side before it is moved on.
///
/// With the controller on the workstation the loop's answer waits at four such hops (the
/// measurement out of each side, the command out of each), so the pause is the loop's:
/// 20 s real-time runs across loopback on this 2-vCPU VM, one per pause, all upright
/// (`docs/multi-host.md`, "Choosing the pause"):
///
/// | pause [us] | network segment p50 / p99 [us] | missed cycles |
/// |---|---|---|
/// | 200 | 1 219 / 3 998 | 5 124 (25.6 %) |
/// | 50 | 711 / 2 730 | 2 187 (10.9 %) |
/// | 20 | 738 / 4 858 | 3 652 (18.3 %) |
///
/// Below 50 us the bridges' wake-ups take the CPUs the loop needs. Otherwise the loop stays on
/// one host and only the monitor waits: 200 us, 5 000 wake-ups a second.
pub fn idle(clock: Clock, controller_on: ControllerOn) -> std::time::Duration {
    std::time::Duration::from_micros(match (clock, controller_on) {
        (Clock::Realtime, ControllerOn::Workstation) => 50,
        _ => 200,
    })
}

/// Which way one data link crosses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Way {
    /// From the rig box to the workstation.
    Out,
    /// From the workstation to the rig box (the commands of a controller on the workstation).
    Back,
}

/// One data link: on the side it leaves, an [`Outgoing`] route; on the side it reaches, an
/// [`Incoming`] one, which publishes as the sender would (`clock.peer_options()`, or the taps').
fn data<T: Payload + Sequenced + Wire>(
    side: Side,
    way: Way,
    link: &Link,
    session: &zenoh::Session,
    keys: &Keys,
    service: &str,
    clock: Clock,
    tapped: bool,
) -> Result<Box<dyn Route>> {
    let key = keys.service(service);
    let leaves = matches!(
        (side, way),
        (Side::Rig, Way::Out) | (Side::Monitor, Way::Back)
    );
    Ok(if leaves {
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
    } else {
        let options = if tapped {
            TAP_OPTIONS
        } else {
            clock.peer_options()
        };
        Box::new(Incoming::<T>::open(session, service, &key, options)?.counting_gaps())
    })
}

/// Every route of `side` for the run of `names` on `clock`, with the controller
/// `controller_on` one host or the other.
pub fn mirror(
    side: Side,
    clock: Clock,
    controller_on: ControllerOn,
    link: &Link,
    session: &zenoh::Session,
    names: &ServiceNames,
) -> Result<Mirror> {
    let keys = Keys::new(names.prefix())?;
    let mut m = Mirror {
        idle: idle(clock, controller_on),
        control: Vec::new(),
        data: Vec::new(),
    };
    let (s, k) = (session, &keys);
    m.data = match (clock, controller_on) {
        (Clock::Realtime, ControllerOn::RigBox) => vec![
            data::<Measurement>(
                side,
                Way::Out,
                link,
                s,
                k,
                names.measurement(),
                clock,
                false,
            )?,
            data::<PlantTruth>(side, Way::Out, link, s, k, names.truth(), clock, false)?,
            data::<ForceCommand>(side, Way::Out, link, s, k, names.command(), clock, false)?,
            data::<Telemetry>(side, Way::Out, link, s, k, names.telemetry(), clock, false)?,
        ],
        (Clock::Realtime, ControllerOn::Workstation) => {
            let measurement = keys.service(names.measurement());
            let measurement: Box<dyn Route> = match side {
                // The plant notifies after each measurement; so does its stand-in here, for a
                // controller that waits on the wake-up.
                Side::Monitor => Box::new(
                    Incoming::<Measurement>::open(
                        session,
                        names.measurement(),
                        &measurement,
                        clock.peer_options(),
                    )?
                    .counting_gaps()
                    .notifying(names.measurement_ready()),
                ),
                Side::Rig => data::<Measurement>(
                    side,
                    Way::Out,
                    link,
                    s,
                    k,
                    names.measurement(),
                    clock,
                    false,
                )?,
            };
            vec![
                measurement,
                data::<PlantTruth>(side, Way::Out, link, s, k, names.truth(), clock, false)?,
                data::<ForceCommand>(side, Way::Back, link, s, k, names.command(), clock, false)?,
            ]
        }
        (Clock::Lockstep, ControllerOn::RigBox) => vec![
            data::<MeasurementBatch>(
                side,
                Way::Out,
                link,
                s,
                k,
                names.measurement_tap(),
                clock,
                true,
            )?,
            data::<TruthBatch>(side, Way::Out, link, s, k, names.truth_tap(), clock, true)?,
            data::<CommandBatch>(side, Way::Out, link, s, k, names.command_tap(), clock, true)?,
            data::<TelemetryBatch>(
                side,
                Way::Out,
                link,
                s,
                k,
                names.telemetry_tap(),
                clock,
                true,
            )?,
        ],
        (Clock::Lockstep, ControllerOn::Workstation) => bail!(
            "lockstep with the controller on the workstation: every tick would wait a network \
             round trip; run lockstep with the controller on the rig box"
        ),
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
    let keep: fn(&RunEvent) -> bool = match (side, controller_on) {
        (Side::Rig, ControllerOn::RigBox) => from_children,
        (Side::Monitor, ControllerOn::RigBox) => from_monitor,
        (Side::Rig, ControllerOn::Workstation) => from_plant,
        (Side::Monitor, ControllerOn::Workstation) => from_controller_or_monitor,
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
