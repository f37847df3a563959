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

/// What every route of one side is opened with.
struct Opener<'a> {
    side: Side,
    clock: Clock,
    link: &'a Link,
    session: &'a zenoh::Session,
    keys: Keys,
}

impl Opener<'_> {
    /// One data link crossing `way`: on the side it leaves, an [`Outgoing`] route; on the side
    /// it reaches, an [`Incoming`] one.
    fn data<T: Payload + Sequenced + Wire>(
        &self,
        way: Way,
        service: &str,
        tapped: bool,
    ) -> Result<Box<dyn Route>> {
        let leaves = matches!(
            (self.side, way),
            (Side::Rig, Way::Out) | (Side::Monitor, Way::Back)
        );
        Ok(if leaves {
            let options = if tapped {
                TAP_OPTIONS
            } else {
                self.clock.monitor_options()
            };
            Box::new(Outgoing::<T>::open(
                self.link,
                self.session,
                service,
                &self.keys.service(service),
                options,
                net::congestion(self.clock, true),
                every,
            )?)
        } else {
            Box::new(self.incoming::<T>(service, tapped)?)
        })
    }

    /// The side a data link reaches: it publishes as the sender would (`clock.peer_options()`,
    /// or the taps'), and counts the sequence numbers that did not arrive.
    fn incoming<T: Payload + Sequenced + Wire>(
        &self,
        service: &str,
        tapped: bool,
    ) -> Result<Incoming<T>> {
        let options = if tapped {
            TAP_OPTIONS
        } else {
            self.clock.peer_options()
        };
        Ok(
            Incoming::<T>::open(self.session, service, &self.keys.service(service), options)?
                .counting_gaps(),
        )
    }

    /// The data links' routes, with the controller `controller_on` one host or the other.
    fn data_routes(
        &self,
        controller_on: ControllerOn,
        names: &ServiceNames,
    ) -> Result<Vec<Box<dyn Route>>> {
        Ok(match (self.clock, controller_on) {
            (Clock::Realtime, ControllerOn::RigBox) => vec![
                self.data::<Measurement>(Way::Out, names.measurement(), false)?,
                self.data::<PlantTruth>(Way::Out, names.truth(), false)?,
                self.data::<ForceCommand>(Way::Out, names.command(), false)?,
                self.data::<Telemetry>(Way::Out, names.telemetry(), false)?,
            ],
            (Clock::Realtime, ControllerOn::Workstation) => {
                let measurement: Box<dyn Route> = match self.side {
                    // The plant notifies after each measurement; so does its stand-in here,
                    // for a controller that waits on the wake-up.
                    Side::Monitor => Box::new(
                        self.incoming::<Measurement>(names.measurement(), false)?
                            .notifying(names.measurement_ready()),
                    ),
                    Side::Rig => self.data::<Measurement>(Way::Out, names.measurement(), false)?,
                };
                vec![
                    measurement,
                    self.data::<PlantTruth>(Way::Out, names.truth(), false)?,
                    self.data::<ForceCommand>(Way::Back, names.command(), false)?,
                ]
            }
            (Clock::Lockstep, ControllerOn::RigBox) => vec![
                self.data::<MeasurementBatch>(Way::Out, names.measurement_tap(), true)?,
                self.data::<TruthBatch>(Way::Out, names.truth_tap(), true)?,
                self.data::<CommandBatch>(Way::Out, names.command_tap(), true)?,
                self.data::<TelemetryBatch>(Way::Out, names.telemetry_tap(), true)?,
            ],
            (Clock::Lockstep, ControllerOn::Workstation) => bail!(
                "lockstep with the controller on the workstation: every tick would wait a \
                 network round trip; run lockstep with the controller on the rig box"
            ),
        })
    }

    /// The parameter changes' and the events' routes, in the order of giving
    /// (`Mirror::control`): the changes before the events.
    fn control_routes(
        &self,
        controller_on: ControllerOn,
        names: &ServiceNames,
    ) -> Result<Vec<Box<dyn Route>>> {
        let params = self.keys.service(names.params());
        let changes: Box<dyn Route> = match self.side {
            Side::Rig => Box::new(Incoming::<ParamChange>::open(
                self.session,
                names.params(),
                &params,
                PARAM_OPTIONS,
            )?),
            Side::Monitor => Box::new(Outgoing::<ParamChange>::open(
                self.link,
                self.session,
                names.params(),
                &params,
                PARAM_OPTIONS,
                net::CONGESTION,
                every,
            )?),
        };
        let events = names.events();
        let keep: fn(&RunEvent) -> bool = match (self.side, controller_on) {
            (Side::Rig, ControllerOn::RigBox) => from_children,
            (Side::Monitor, ControllerOn::RigBox) => from_monitor,
            (Side::Rig, ControllerOn::Workstation) => from_plant,
            (Side::Monitor, ControllerOn::Workstation) => from_controller_or_monitor,
        };
        Ok(vec![
            changes,
            Box::new(Outgoing::<RunEvent>::open(
                self.link,
                self.session,
                events,
                &self.keys.events_from(self.side.name()),
                EVENT_OPTIONS,
                net::CONGESTION,
                keep,
            )?),
            Box::new(Incoming::<RunEvent>::open(
                self.session,
                events,
                &self.keys.events_from(self.side.far().name()),
                EVENT_OPTIONS,
            )?),
        ])
    }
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
    let at = Opener {
        side,
        clock,
        link,
        session,
        keys: Keys::new(names.prefix())?,
    };
    Ok(Mirror {
        idle: idle(clock, controller_on),
        data: at.data_routes(controller_on, names)?,
        control: at.control_routes(controller_on, names)?,
    })
}
