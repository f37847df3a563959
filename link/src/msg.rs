//! The payloads that cross process boundaries.
//!
//! Every payload is a `#[repr(C)]` plain-old-data struct (only `u32`, `i32`, `u64`, `f64` and arrays
//! of them, laid out without implicit padding) so it can live in iceoryx2 shared memory and be copied
//! bit for bit. All times are `u64` nanoseconds: `t_ns` is *plant* time (simulation time of the
//! sample), `*_stamp_ns` are the sender's or receiver's `CLOCK_MONOTONIC` readings.
//!
//! Each payload carries an iceoryx2 type name that embeds [`PAYLOAD_VERSION`]
//! (e.g. `"pendulum_hil::Measurement::v8"`). iceoryx2 compares type name, size and alignment
//! whenever a port opens an existing service, so a peer built with another layout or version is
//! refused with [`LinkError::IncompatiblePayload`](crate::LinkError::IncompatiblePayload) instead
//! of silently reading garbage.
//!
//! **When you change any payload layout, bump [`PAYLOAD_VERSION`] and every `type_name` below**
//! (a unit test checks that they agree).

use core::fmt;

/// Version of the payload layouts in this module; embedded in every payload's iceoryx2 type name.
pub const PAYLOAD_VERSION: u32 = 8;

/// [`PlantTruth::command_seq`] value meaning "no command has been applied yet".
pub const NO_COMMAND: u64 = u64::MAX;

/// Capacity in bytes of [`ParamChange::name`].
pub const PARAM_NAME_LEN: usize = 32;

/// Capacity in bytes of [`RunEvent::text`].
pub const RUN_EVENT_TEXT_LEN: usize = 96;

/// A payload with a per-publisher sequence number, used by [`Rx`](crate::Rx) to count gaps.
pub trait Sequenced {
    /// The sequence number of this sample (0, 1, 2, … per publisher).
    fn seq(&self) -> u64;
    /// How many numbers the sender had left out on purpose up to this one, in all (the plant's
    /// stalls so far): a gap count credits the growth of this total between two samples it
    /// received, not lost (`common::metrics::SeqGaps::push_declared`). 0 unless the payload
    /// carries it.
    fn skipped_total(&self) -> u64 {
        0
    }
}

// Why `#[allow(unsafe_code)]` on each payload: `#[derive(ZeroCopySend)]` expands to
// `unsafe impl ZeroCopySend for ..` (current rustc does not attribute derive output to this
// crate's `unsafe_code` lint, but the workspace denies unsafe code and we do not want to rely on
// that). The impl is sound: every payload is `#[repr(C)]`, self-contained (no pointers, references
// or handles) and made only of plain numbers, which is exactly the `ZeroCopySend` contract.
use iceoryx2::prelude::ZeroCopySend;

/// A sensor sample, plant → controller.
#[allow(unsafe_code)] // derive(ZeroCopySend) emits an unsafe impl; see above.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("pendulum_hil::Measurement::v8")]
pub struct Measurement {
    /// Sequence number of this measurement.
    pub seq: u64,
    /// Plant time of the sample (ns).
    pub t_ns: u64,
    /// Sender's `CLOCK_MONOTONIC` at publish (ns).
    pub stamp_ns: u64,
    /// Sensed state: angle (rad), angular velocity (rad/s), cart position (m),
    /// cart velocity (m/s).
    pub x: [f64; 4],
    /// Bit `i` set = channel `x[i]` is valid.
    pub valid: u32,
    /// Sequence numbers the plant left out on purpose just before this one (the ticks of a
    /// stall, never sensed). Added in payload version 4 (it was padding).
    pub skipped: u32,
    /// The plant's running total of sequence numbers left out on purpose, up to this one (all
    /// its stalls so far, `skipped` included). A gap count credits its growth between two
    /// measurements it received instead of counting it lost, so a stall stays skipped when the
    /// measurement declaring it was overwritten on the way. Added in payload version 5.
    pub skipped_total: u64,
}

impl Measurement {
    /// How many stalled ticks fit in [`skipped`](Self::skipped): 49 days at 1 kHz.
    pub fn skipped_of(ticks: u64) -> u32 {
        u32::try_from(ticks).unwrap_or(u32::MAX)
    }
}

/// The plant's ground truth for one tick, plant → monitor.
#[allow(unsafe_code)] // derive(ZeroCopySend) emits an unsafe impl; see above.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pendulum_hil::PlantTruth::v8")]
pub struct PlantTruth {
    /// Sequence number (same as the measurement published on this tick).
    pub seq: u64,
    /// Plant time (ns).
    pub t_ns: u64,
    /// Sender's `CLOCK_MONOTONIC` at publish (ns).
    pub stamp_ns: u64,
    /// True state x1..x4.
    pub x: [f64; 4],
    /// The perturbed values that were published (before latency).
    pub sensed: [f64; 4],
    /// Bit `i` set = channel `sensed[i]` was valid.
    pub valid: u32,
    /// Bit flags: [`PlantTruth::STALLED`], [`PlantTruth::FORCE_UNREPORTED`],
    /// [`PlantTruth::TRIPPED`], [`PlantTruth::RAW`]. Added in payload version 4 (it was
    /// padding).
    pub flags: u32,
    /// True matched disturbance.
    pub n1: f64,
    /// True unmatched disturbance.
    pub n2: f64,
    /// Force applied from this tick to the next (N), as the rig reported applying it (a rig
    /// clamps a command beyond its own limit, holds its force on one it refuses, applies zero in
    /// its safe state); with [`PlantTruth::FORCE_UNREPORTED`], the force written to the rig,
    /// which did not say what it applied.
    pub u_applied: f64,
    /// Age of the applied force (ns): now minus the command's send stamp, or the plant-time
    /// difference in lockstep.
    pub u_age_ns: u64,
    /// `seq` of the applied command, [`NO_COMMAND`] if none yet.
    pub command_seq: u64,
    /// Running total of missed cycles.
    pub missed_cycles: u64,
    /// How late this tick started (ns).
    pub tick_lateness_ns: u64,
    /// Measurement -> force round trip of the command applied at this tick (ns): the plant's
    /// receive time minus the answered measurement's publish stamp; 0 when no fresh command.
    pub round_trip_ns: u64,
    /// The round trip's segments of the same command (`common::round_trip::Segments`), 0 when
    /// `round_trip_ns` is: measurement published → the controller took it (ns). Added in
    /// payload version 4, as the three after it.
    pub wake_ns: u64,
    /// The controller took it → the command published (ns).
    pub compute_ns: u64,
    /// The command published → the plant took it (ns).
    pub delivery_ns: u64,
    /// With the controller on another host: the round trip but `late_release` and
    /// `compute_ns`, both ways across the network (`common::round_trip::Segments::across_hosts`;
    /// `wake_ns` and `delivery_ns` are then 0); 0 on one host. Added in payload version 8.
    pub network_ns: u64,
    /// Running totals of the missed cycles attributed so far, per cause, in the order of
    /// `common::round_trip::Cause::ALL` (late release, wake, compute, delivery, network,
    /// unanswered; network added in payload version 8); a miss is counted once its answer came
    /// (or a later one): their sum trails `missed_cycles` by the misses still waiting. Real
    /// time only: all 0 in lockstep.
    pub missed_by_cause: common::round_trip::MissCounts,
    /// With [`PlantTruth::RAW`], the rig's own integers behind `x` (`common::rig::RawReading`):
    /// angle counts, angle rate [counts/s], position counts, position rate [counts/s]; all 0
    /// without. Added in payload version 7, as the four after it.
    pub raw_counts: [i32; 4],
    /// The rig's actuator value in effect from this tick's write on (a PWM duty or current
    /// setpoint count, in the unit of the rig's calibration, `rig.toml`); 0 without `RAW`.
    pub raw_actuator: i32,
    /// The rig's own microsecond clock at the sample (wrapping); 0 without `RAW`.
    pub raw_rig_us: u32,
    /// Bit `i` set = `raw_counts[i]` was valid; 0 without `RAW`.
    pub raw_valid: u32,
    /// Explicit padding, always 0.
    // `_pad` is the agreed field name; it is public so other crates can use struct literals.
    #[allow(clippy::pub_underscore_fields)]
    pub _pad: u32,
}

impl Default for PlantTruth {
    /// All zeros except `command_seq`, which is [`NO_COMMAND`].
    fn default() -> Self {
        Self {
            seq: 0,
            t_ns: 0,
            stamp_ns: 0,
            x: [0.0; 4],
            sensed: [0.0; 4],
            valid: 0,
            flags: 0,
            n1: 0.0,
            n2: 0.0,
            u_applied: 0.0,
            u_age_ns: 0,
            command_seq: NO_COMMAND,
            missed_cycles: 0,
            tick_lateness_ns: 0,
            round_trip_ns: 0,
            wake_ns: 0,
            compute_ns: 0,
            delivery_ns: 0,
            network_ns: 0,
            missed_by_cause: [0; common::round_trip::Cause::ALL.len()],
            raw_counts: [0; 4],
            raw_actuator: 0,
            raw_rig_us: 0,
            raw_valid: 0,
            _pad: 0,
        }
    }
}

impl PlantTruth {
    /// A tick of a stall: the plant woke more than a period late for it, so it was not sensed
    /// and took no command; the rig moved on with the held force (`common::sim::PlantLoop::stall`).
    pub const STALLED: u32 = 1;
    /// The rig did not report the force it applied at this tick in time (a wire rig's answer
    /// that did not come): `u_applied` is the force the plant wrote to it. A flag bit, not a
    /// layout change.
    pub const FORCE_UNREPORTED: u32 = 2;

    /// The safety supervisor had tripped by this tick (its tick or a later one): the force is
    /// zero and the rig in its safe stop; the analysis leaves the tick out of the indexes. A
    /// flag bit, not a layout change (a recording from before it has the trip only as an event).
    pub const TRIPPED: u32 = 4;

    /// The rig reported counts at this tick (`common::rig::Rig::raw`, a rig on a serial line):
    /// `raw_counts`, `raw_actuator`, `raw_rig_us` and `raw_valid` hold them. Payload version 7.
    pub const RAW: u32 = 8;

    /// Whether the supervisor had tripped by this tick.
    pub fn tripped(&self) -> bool {
        self.flags & Self::TRIPPED != 0
    }

    /// Whether the rig's counts are in the `raw_*` fields.
    pub fn has_raw(&self) -> bool {
        self.flags & Self::RAW != 0
    }

    /// Whether this tick was one of a stall.
    pub fn stalled(&self) -> bool {
        self.flags & Self::STALLED != 0
    }

    /// Whether `u_applied` is the force written, not one the rig reported.
    pub fn force_unreported(&self) -> bool {
        self.flags & Self::FORCE_UNREPORTED != 0
    }
}

/// A force command, controller → plant.
#[allow(unsafe_code)] // derive(ZeroCopySend) emits an unsafe impl; see above.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("pendulum_hil::ForceCommand::v8")]
pub struct ForceCommand {
    /// Sequence number of this command.
    pub seq: u64,
    /// `seq` of the measurement this command answers.
    pub answers_seq: u64,
    /// Plant time of that measurement (ns).
    pub t_ns: u64,
    /// Saturated force (N).
    pub u: f64,
    /// Force before saturation (N).
    pub u_unsat: f64,
    /// Controller's `CLOCK_MONOTONIC` when the measurement was received (ns).
    pub recv_stamp_ns: u64,
    /// Controller's `CLOCK_MONOTONIC` when this command was published (ns).
    pub send_stamp_ns: u64,
    /// Bit flags: [`ForceCommand::MISSED`].
    pub flags: u32,
    /// Explicit padding, always 0.
    // `_pad` is the agreed field name; it is public so other crates can use struct literals.
    #[allow(clippy::pub_underscore_fields)]
    pub _pad: u32,
}

impl ForceCommand {
    /// The controller missed this cycle (an injected stall in lockstep): the plant holds the
    /// last force and counts a missed cycle.
    pub const MISSED: u32 = 1;
}

/// Controller internals for one step, controller → monitor.
#[allow(unsafe_code)] // derive(ZeroCopySend) emits an unsafe impl; see above.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("pendulum_hil::Telemetry::v8")]
pub struct Telemetry {
    /// Sequence number (same as the command of this step).
    pub seq: u64,
    /// `seq` of the measurement this step answered.
    pub answers_seq: u64,
    /// Plant time of that measurement (ns).
    pub t_ns: u64,
    /// Sliding variable s1.
    pub s1: f64,
    /// Sliding variable s2.
    pub s2: f64,
    /// Auxiliary sliding variable sigma1.
    pub sigma1: f64,
    /// Auxiliary sliding variable sigma2.
    pub sigma2: f64,
    /// Combined sliding surface.
    pub s_total: f64,
    /// Estimated matched disturbance.
    pub n1_hat: f64,
    /// Estimated unmatched disturbance.
    pub n2_hat: f64,
    /// Estimated state x1..x4.
    pub x_hat: [f64; 4],
    /// Equivalent control part.
    pub ueq: f64,
    /// Switching control part.
    pub usw: f64,
    /// Saturated force (N).
    pub u: f64,
    /// Force before saturation (N).
    pub u_unsat: f64,
    /// Non-zero while a safety guard overrides the controller.
    pub guard_active: u32,
    /// Explicit padding, always 0.
    // `_pad` is the agreed field name; it is public so other crates can use struct literals.
    #[allow(clippy::pub_underscore_fields)]
    pub _pad: u32,
    /// Controller execution time of this step (ns).
    pub exec_ns: u64,
}

/// A run-level event (start, stop, fault, …), any process → monitor.
///
/// Build one with [`RunEvent::new`] and read the text with
/// [`RunEvent::text_str`].
#[allow(unsafe_code)] // derive(ZeroCopySend) emits an unsafe impl; see above.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pendulum_hil::RunEvent::v8")]
pub struct RunEvent {
    /// Sequence number of this event.
    pub seq: u64,
    /// Plant time at the event (ns).
    pub t_ns: u64,
    /// Sender's `CLOCK_MONOTONIC` at publish (ns).
    pub stamp_ns: u64,
    /// One of the [`RunEventKind`] values (as `u32`).
    pub kind: u32,
    /// Event-specific code (e.g. a fault code).
    pub code: u32,
    /// Event-specific value (e.g. a count of missed cycles).
    pub value: u64,
    /// UTF-8 text, NUL padded.
    pub text: [u8; RUN_EVENT_TEXT_LEN],
}

/// A live parameter change, monitor → controller and plant (`common::params`): the parameter
/// `name` becomes `value` before tick `tick`. Each applies the names it holds (the controller its
/// gains, the plant its safety limits) and reports each as a `ParamChange` event, applied or
/// refused (`protocol::param_event`). Added in payload version 6.
#[allow(unsafe_code)] // derive(ZeroCopySend) emits an unsafe impl; see above.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pendulum_hil::ParamChange::v8")]
pub struct ParamChange {
    /// Sequence number of this change (per publisher).
    pub seq: u64,
    /// The tick before which it takes effect: the measurement sequence number for the
    /// controller, the plant's tick for the plant.
    pub tick: u64,
    /// The new value, in the parameter's unit.
    pub value: f64,
    /// The parameter's name, UTF-8, NUL padded (`k1`, `schedule.r_max`, `force_limit`, ...).
    pub name: [u8; PARAM_NAME_LEN],
}

impl ParamChange {
    /// A change of `name` (at most [`PARAM_NAME_LEN`] bytes; `None` if longer or holding a
    /// NUL) to `value` before `tick`, numbered `seq`.
    pub fn new(seq: u64, tick: u64, name: &str, value: f64) -> Option<Self> {
        if name.len() > PARAM_NAME_LEN || name.contains('\0') {
            return None;
        }
        let mut bytes = [0; PARAM_NAME_LEN];
        bytes[..name.len()].copy_from_slice(name.as_bytes());
        Some(Self {
            seq,
            tick,
            value,
            name: bytes,
        })
    }

    /// The name up to the first NUL (the longest valid UTF-8 prefix of what a peer sent).
    pub fn name_str(&self) -> &str {
        let len = self
            .name
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(PARAM_NAME_LEN);
        let bytes = &self.name[..len];
        match core::str::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }
}

impl fmt::Debug for ParamChange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ParamChange")
            .field("seq", &self.seq)
            .field("tick", &self.tick)
            .field("name", &self.name_str())
            .field("value", &self.value)
            .finish()
    }
}

// Layout is part of the wire contract: these fail to compile if a field change alters it.
const _: () = {
    assert!(size_of::<Measurement>() == 72);
    assert!(size_of::<PlantTruth>() == 272);
    assert!(size_of::<ForceCommand>() == 64);
    assert!(size_of::<Telemetry>() == 160);
    assert!(size_of::<RunEvent>() == 136);
    assert!(size_of::<ParamChange>() == 56);
    assert!(align_of::<ParamChange>() == 8);
    assert!(align_of::<Measurement>() == 8);
    assert!(align_of::<PlantTruth>() == 8);
    assert!(align_of::<ForceCommand>() == 8);
    assert!(align_of::<Telemetry>() == 8);
    assert!(align_of::<RunEvent>() == 8);
};

/// What a [`RunEvent`] reports; stored in [`RunEvent::kind`] as its `u32` value.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RunEventKind {
    /// The run started.
    Start = 1,
    /// The run stopped normally.
    Stop = 2,
    /// A fault occurred (see `code`, `text`).
    Fault = 3,
    /// Cycles were missed (`value` = how many).
    MissedCycles = 4,
    /// A process is up and connected.
    Ready = 5,
    /// The safety supervisor tripped (`value` = the tick; the text starts with the rule's
    /// name, see `protocol::trip_event`). Added in payload version 3.
    Trip = 6,
    /// The real-time plant stalled: it woke more than a period late and passed the missed
    /// ticks as a stall (`value` = the stalled ticks, `t_ns` = the first one's plant time; the
    /// text says the length and what the plant did). Added in payload version 4.
    Stall = 7,
    /// A live parameter change was applied or refused (`value` = the new value's f64 bits,
    /// `t_ns` = the plant time of the tick it named; the text says applied or refused, the
    /// name and old -> new, see `protocol::param_event`). Added in payload version 6.
    ParamChange = 8,
}

impl RunEventKind {
    /// The wire value of this kind.
    pub const fn as_u32(self) -> u32 {
        self as u32
    }

    /// Decodes a wire value; `None` for unknown values.
    pub const fn from_u32(value: u32) -> Option<Self> {
        match value {
            1 => Some(Self::Start),
            2 => Some(Self::Stop),
            3 => Some(Self::Fault),
            4 => Some(Self::MissedCycles),
            5 => Some(Self::Ready),
            6 => Some(Self::Trip),
            7 => Some(Self::Stall),
            8 => Some(Self::ParamChange),
            _ => None,
        }
    }
}

impl fmt::Display for RunEventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            Self::Start => "start",
            Self::Stop => "stop",
            Self::Fault => "fault",
            Self::MissedCycles => "missed-cycles",
            Self::Ready => "ready",
            Self::Trip => "trip",
            Self::Stall => "stall",
            Self::ParamChange => "param-change",
        };
        f.write_str(name)
    }
}

impl RunEvent {
    /// A new event of `kind` with `text` (all other fields 0).
    ///
    /// `text` is cut at the first NUL and truncated to at most [`RUN_EVENT_TEXT_LEN`] bytes at a
    /// UTF-8 character boundary, so [`text_str`](Self::text_str) always returns valid UTF-8.
    pub fn new(kind: RunEventKind, text: &str) -> Self {
        let mut event = Self {
            kind: kind.as_u32(),
            ..Self::default()
        };
        event.set_text(text);
        event
    }

    /// Replaces the text (same truncation rules as [`new`](Self::new)).
    pub fn set_text(&mut self, text: &str) {
        let text = text.split('\0').next().unwrap_or("");
        let mut end = text.len().min(RUN_EVENT_TEXT_LEN);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        self.text = [0; RUN_EVENT_TEXT_LEN];
        self.text[..end].copy_from_slice(&text.as_bytes()[..end]);
    }

    /// The text up to the first NUL. If a peer sent bytes that are not UTF-8, the longest valid
    /// prefix is returned.
    pub fn text_str(&self) -> &str {
        let len = self
            .text
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(RUN_EVENT_TEXT_LEN);
        let bytes = &self.text[..len];
        match core::str::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }

    /// The decoded [`kind`](Self::kind); `None` if the peer sent an unknown value.
    pub fn event_kind(&self) -> Option<RunEventKind> {
        RunEventKind::from_u32(self.kind)
    }
}

impl Default for RunEvent {
    fn default() -> Self {
        Self {
            seq: 0,
            t_ns: 0,
            stamp_ns: 0,
            kind: 0,
            code: 0,
            value: 0,
            text: [0; RUN_EVENT_TEXT_LEN],
        }
    }
}

impl fmt::Debug for RunEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RunEvent")
            .field("seq", &self.seq)
            .field("t_ns", &self.t_ns)
            .field("stamp_ns", &self.stamp_ns)
            .field("kind", &self.event_kind().ok_or(self.kind))
            .field("code", &self.code)
            .field("value", &self.value)
            .field("text", &self.text_str())
            .finish()
    }
}

macro_rules! impl_sequenced {
    ($($t:ty),*) => {
        $(impl Sequenced for $t {
            fn seq(&self) -> u64 {
                self.seq
            }
        })*
    };
}

impl_sequenced!(PlantTruth, ForceCommand, Telemetry, RunEvent, ParamChange);

/// Samples per batch on a lockstep tap ([`TruthBatch`] and the others).
pub const TAP_BATCH: usize = 256;

/// A batch of up to [`TAP_BATCH`] samples of one link, in the order sent: how a lockstep run
/// hands the monitor its samples (one send per batch, not per sample; see
/// [`protocol::Tap`](crate::protocol::Tap)). `seq` numbers the batches of one publisher;
/// `items[..len]` keep their own sequence numbers, which the monitor's gap count reads as on
/// the per-sample link.
pub trait Batch: Sequenced + Copy {
    /// The sample type.
    type Item: Copy;
    /// An empty batch numbered `seq`.
    fn empty(seq: u64) -> Self;
    /// Empties the batch and numbers it `seq` (the unused samples keep their old bytes).
    fn clear(&mut self, seq: u64);
    /// The samples in it.
    fn items(&self) -> &[Self::Item];
    /// Appends `item`; `false` (and nothing appended) when the batch is full.
    fn push(&mut self, item: Self::Item) -> bool;
}

macro_rules! batch {
    ($(#[$doc:meta] $name:ident, $item:ty, $type_name:literal;)*) => {
        $(
            #[$doc]
            #[allow(unsafe_code)] // derive(ZeroCopySend) emits an unsafe impl; see above.
            #[repr(C)]
            #[derive(Clone, Copy, PartialEq, ZeroCopySend)]
            #[type_name($type_name)]
            pub struct $name {
                /// The batch's number (0, 1, 2, … per publisher).
                pub seq: u64,
                /// Samples used in `items`.
                pub len: u64,
                /// The samples; those from `len` on are unused.
                pub items: [$item; TAP_BATCH],
            }

            impl Batch for $name {
                type Item = $item;
                // Made once per tap (57 kB at most, on a loop thread's 8 MB stack), then
                // reused through `clear`.
                #[allow(clippy::large_stack_arrays)]
                fn empty(seq: u64) -> Self {
                    Self { seq, len: 0, items: [<$item>::default(); TAP_BATCH] }
                }
                fn clear(&mut self, seq: u64) {
                    self.seq = seq;
                    self.len = 0;
                }
                fn items(&self) -> &[$item] {
                    &self.items[..(self.len as usize).min(TAP_BATCH)]
                }
                fn push(&mut self, item: $item) -> bool {
                    let Some(slot) = self.items.get_mut(self.len as usize) else {
                        return false;
                    };
                    *slot = item;
                    self.len += 1;
                    true
                }
            }

            impl Sequenced for $name {
                fn seq(&self) -> u64 {
                    self.seq
                }
            }

            impl fmt::Debug for $name {
                fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    f.debug_struct(stringify!($name))
                        .field("seq", &self.seq)
                        .field("len", &self.len)
                        .field("first", &self.items().first())
                        .finish_non_exhaustive()
                }
            }
        )*
    };
}

batch! {
    /// A batch of [`Measurement`]s, plant → monitor (lockstep).
    MeasurementBatch, Measurement, "pendulum_hil::MeasurementBatch::v8";
    /// A batch of [`PlantTruth`], plant → monitor (lockstep).
    TruthBatch, PlantTruth, "pendulum_hil::TruthBatch::v8";
    /// A batch of [`ForceCommand`]s, controller → monitor (lockstep).
    CommandBatch, ForceCommand, "pendulum_hil::CommandBatch::v8";
    /// A batch of [`Telemetry`], controller → monitor (lockstep).
    TelemetryBatch, Telemetry, "pendulum_hil::TelemetryBatch::v8";
}

impl Sequenced for Measurement {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn skipped_total(&self) -> u64 {
        self.skipped_total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};

    fn type_name_of<T: iceoryx2::prelude::ZeroCopySend>() -> String {
        TypeDetail::new::<T>(TypeVariant::FixedSize)
            .type_name()
            .to_string()
    }

    #[test]
    fn type_names_embed_the_payload_version() {
        let suffix = format!("::v{PAYLOAD_VERSION}");
        for (name, short) in [
            (type_name_of::<Measurement>(), "Measurement"),
            (type_name_of::<PlantTruth>(), "PlantTruth"),
            (type_name_of::<ForceCommand>(), "ForceCommand"),
            (type_name_of::<Telemetry>(), "Telemetry"),
            (type_name_of::<RunEvent>(), "RunEvent"),
            (type_name_of::<ParamChange>(), "ParamChange"),
            (type_name_of::<MeasurementBatch>(), "MeasurementBatch"),
            (type_name_of::<TruthBatch>(), "TruthBatch"),
            (type_name_of::<CommandBatch>(), "CommandBatch"),
            (type_name_of::<TelemetryBatch>(), "TelemetryBatch"),
        ] {
            assert_eq!(name, format!("pendulum_hil::{short}{suffix}"));
        }
    }

    #[test]
    fn run_event_text_round_trips_and_truncates_at_char_boundary() {
        let e = RunEvent::new(RunEventKind::Fault, "sensor x3 stuck");
        assert_eq!(e.text_str(), "sensor x3 stuck");
        assert_eq!(e.event_kind(), Some(RunEventKind::Fault));

        // 95 ASCII bytes + a 2-byte char: the char does not fit and is dropped whole.
        let long = format!("{}é", "a".repeat(95));
        let e = RunEvent::new(RunEventKind::Stop, &long);
        assert_eq!(e.text_str(), "a".repeat(95));

        let exact = "b".repeat(RUN_EVENT_TEXT_LEN);
        assert_eq!(RunEvent::new(RunEventKind::Stop, &exact).text_str(), exact);

        assert_eq!(
            RunEvent::new(RunEventKind::Ready, "ab\0cd").text_str(),
            "ab"
        );

        let mut bad = RunEvent::default();
        bad.text[..3].copy_from_slice(&[b'o', b'k', 0xff]);
        assert_eq!(bad.text_str(), "ok");
    }

    #[test]
    fn run_event_kind_round_trips() {
        for k in [
            RunEventKind::Start,
            RunEventKind::Stop,
            RunEventKind::Fault,
            RunEventKind::MissedCycles,
            RunEventKind::Ready,
            RunEventKind::Trip,
            RunEventKind::Stall,
            RunEventKind::ParamChange,
        ] {
            assert_eq!(RunEventKind::from_u32(k.as_u32()), Some(k));
        }
        assert_eq!(RunEventKind::from_u32(0), None);
        assert_eq!(RunEventKind::from_u32(9), None);
    }

    #[test]
    fn a_batch_takes_tap_batch_samples_in_order_and_refuses_more() {
        let mut b = TruthBatch::empty(7);
        for k in 0..TAP_BATCH as u64 {
            assert!(b.push(PlantTruth {
                seq: k,
                ..PlantTruth::default()
            }));
        }
        assert!(!b.push(PlantTruth::default()));
        assert_eq!(b.items().len(), TAP_BATCH);
        assert!(b.items().iter().enumerate().all(|(k, t)| t.seq == k as u64));
        assert_eq!((b.seq(), TruthBatch::empty(3).items().len()), (7, 0));
    }

    #[test]
    fn plant_truth_default_has_no_command() {
        assert_eq!(PlantTruth::default().command_seq, NO_COMMAND);
    }
}
