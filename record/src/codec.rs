//! The CDR codec and the `ros2msg` schemas of the recorded payloads.
//!
//! # Wire format
//!
//! ROS 2's: the 4-byte encapsulation header [`CDR_LE_HEADER`] (`00 01 00 00`, plain CDR, little
//! endian), then the fields in table order, each primitive aligned to its own size relative to
//! the first byte after the header, fixed arrays without a length prefix, and a `string` as a
//! `uint32` length (the bytes plus a terminating NUL), the UTF-8 bytes and the NUL. Every `f64`
//! is copied bit for bit (NaN payloads and signed zeros included).
//!
//! # Schemas
//!
//! One field table per payload (the `cdr_messages!` invocation below) drives the schema text,
//! the encoder, the decoder and the per-field [`Column`]s (names and units, for CSV export), so
//! schema and bytes cannot disagree. The decoder builds the payload with a struct literal, so a
//! field added to a payload but not to its table is a compile error. The schema text states
//! each field's unit in a comment (`uint64 t_ns  # [ns] plant time of the sample`). Field names
//! starting with `_` (the explicit `_pad` fields) lose the underscore (`pad`), because ROS 2
//! field names must start with a letter.
//!
//! [`RunEvent`] is written by hand: its `text` is a real `string` on the wire (the payload's
//! NUL-padded `[u8; 96]` is converted here, `link` is unchanged), and its schema carries named
//! constants for `kind` (`KIND_START=1`, …, one per [`RunEventKind`]) and `code` (the sender,
//! one per `link::protocol::Sender`: `CODE_PLANT=1`, `CODE_CONTROLLER=2`, `CODE_MONITOR=3`). Files written before this change
//! have `uint8[96] text`; [`decode_event_legacy`] reads them.
//!
//! # Why by hand, and not the `cdr-encoding` crate
//!
//! The maintained CDR crate, `cdr-encoding` (RustDDS's), is serde-based. The `link` payloads
//! have no serde derives (and serde derives no arrays longer than 32, such as the event text),
//! so it would need a serde mirror of each payload plus a copy per message, and a schema text
//! kept in step by hand. Measured A/B on this machine (`cargo bench -p monitor --bench codec`,
//! numbers in BENCHMARKS.md), the hand-written codec is faster at both encoding and decoding
//! every payload, so it stays; the bench keeps the comparison reproducible.

use std::fmt::Write as _;

use anyhow::{Context, Result, bail, ensure};
use link::protocol::Sender;
use link::{
    ForceCommand, Measurement, ParamChange, PlantTruth, RUN_EVENT_TEXT_LEN, RunEvent, RunEventKind,
    Telemetry,
};

/// CDR encapsulation header: representation `CDR_LE` (`00 01`), options `00 00`.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A payload with a `ros2msg` schema and a CDR encoding (see the module docs).
pub trait CdrMessage: Sized {
    /// The `ros2msg` schema name, e.g. `pendulum_hil/msg/Measurement`.
    const SCHEMA_NAME: &'static str;

    /// The `ros2msg` schema text: a comment, constants, then one `type name  # [unit] doc` line
    /// per field, in wire order.
    fn schema_text() -> String;

    /// The flat columns of the payload (arrays expanded), in wire order.
    fn columns() -> Vec<Column>;

    /// Calls `f` with each column's value, in [`columns`](Self::columns) order.
    fn visit(&self, f: &mut dyn FnMut(Value<'_>));

    /// Appends the encapsulation header and the CDR encoding of `self` to `out`.
    fn encode_into(&self, out: &mut Vec<u8>);

    /// Decodes a complete CDR message (header included); every byte must be consumed.
    fn decode(bytes: &[u8]) -> Result<Self>;
}

/// One flat column of a payload: a primitive field, or one element of an array field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    /// The Foxglove message path without the leading dot: `seq`, `x[2]`.
    pub name: String,
    /// The unit (`ns`, `rad`, `m/s`, `N`), empty when the value has none (counts, flags).
    pub unit: &'static str,
}

impl Column {
    /// `name [unit]`, or just `name` without a unit: a CSV header cell.
    pub fn header(&self) -> String {
        if self.unit.is_empty() {
            self.name.clone()
        } else {
            format!("{} [{}]", self.name, self.unit)
        }
    }
}

/// One column's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value<'a> {
    /// An unsigned integer.
    U64(u64),
    /// A signed integer (a rig's counts).
    I64(i64),
    /// A float.
    F64(f64),
    /// Text.
    Str(&'a str),
}

/// The CDR encoding of `msg` (header included).
pub fn encode<T: CdrMessage>(msg: &T) -> Vec<u8> {
    let mut out = Vec::new();
    msg.encode_into(&mut out);
    out
}

/// Decodes a CDR message of type `T` (header included), e.g. `decode::<Measurement>(bytes)`.
pub fn decode<T: CdrMessage>(bytes: &[u8]) -> Result<T> {
    T::decode(bytes).with_context(|| format!("decoding {} from CDR", T::SCHEMA_NAME))
}

/// A CDR primitive: little-endian, aligned to its own size.
trait CdrPrim: Copy + Default {
    /// The `ros2msg` type name.
    const ROS_TYPE: &'static str;
    /// Size (and alignment) in bytes.
    const SIZE: usize;
    /// Appends the little-endian bytes of `self`.
    fn put(self, out: &mut Vec<u8>);
    /// Reads from exactly [`Self::SIZE`] little-endian bytes.
    fn get(bytes: &[u8]) -> Self;
    /// The value for [`CdrMessage::visit`].
    fn value(self) -> Value<'static>;
}

/// A field type that CDR can carry: a primitive or a fixed array of primitives.
trait CdrField: Sized {
    /// The `ros2msg` type (`uint64`, `float64[4]`, …).
    fn ros_type() -> String;
    /// Number of flat columns (1, or the array length).
    const WIDTH: usize;
    /// Appends `self`, aligned.
    fn write(&self, w: &mut CdrWriter<'_>);
    /// Reads a value, aligned.
    fn read(r: &mut CdrReader<'_>) -> Result<Self>;
    /// Reads a value, aligned, without an error path: a short body marks the reader
    /// ([`CdrReader::short`]) and yields zeros (the fast path of the decoder).
    fn take(r: &mut CdrReader<'_>) -> Self;
    /// Calls `f` with each flat value.
    fn visit(&self, f: &mut dyn FnMut(Value<'_>));
}

macro_rules! cdr_prims {
    ($($t:ty => $ros:literal, $value:expr;)*) => {$(
        impl CdrPrim for $t {
            const ROS_TYPE: &'static str = $ros;
            const SIZE: usize = size_of::<$t>();
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get(bytes: &[u8]) -> Self {
                let mut raw = [0_u8; size_of::<$t>()];
                raw.copy_from_slice(bytes);
                <$t>::from_le_bytes(raw)
            }
            fn value(self) -> Value<'static> {
                $value(self)
            }
        }

        impl CdrField for $t {
            fn ros_type() -> String {
                $ros.to_owned()
            }
            const WIDTH: usize = 1;
            fn write(&self, w: &mut CdrWriter<'_>) {
                w.put(*self);
            }
            fn read(r: &mut CdrReader<'_>) -> Result<Self> {
                r.get()
            }
            #[inline]
            fn take(r: &mut CdrReader<'_>) -> Self {
                r.take()
            }
            fn visit(&self, f: &mut dyn FnMut(Value<'_>)) {
                f(self.value());
            }
        }
    )*};
}

cdr_prims! {
    u8 => "uint8", |v| Value::U64(u64::from(v));
    u32 => "uint32", |v| Value::U64(u64::from(v));
    i32 => "int32", |v| Value::I64(i64::from(v));
    u64 => "uint64", Value::U64;
    f64 => "float64", Value::F64;
}

impl<T: CdrPrim, const N: usize> CdrField for [T; N] {
    fn ros_type() -> String {
        format!("{}[{N}]", T::ROS_TYPE)
    }
    const WIDTH: usize = N;
    fn write(&self, w: &mut CdrWriter<'_>) {
        for &v in self {
            w.put(v);
        }
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self> {
        let mut values = [T::default(); N];
        for v in &mut values {
            *v = r.get()?;
        }
        Ok(values)
    }
    #[inline]
    fn take(r: &mut CdrReader<'_>) -> Self {
        let mut values = [T::default(); N];
        for v in &mut values {
            *v = r.take();
        }
        values
    }
    fn visit(&self, f: &mut dyn FnMut(Value<'_>)) {
        for &v in self {
            f(v.value());
        }
    }
}

/// Appends CDR to a buffer; alignment is relative to the first byte after the header.
struct CdrWriter<'a> {
    out: &'a mut Vec<u8>,
    origin: usize,
}

impl<'a> CdrWriter<'a> {
    /// Writes the encapsulation header and starts the body.
    fn new(out: &'a mut Vec<u8>) -> Self {
        out.extend_from_slice(&CDR_LE_HEADER);
        let origin = out.len();
        Self { out, origin }
    }

    fn put<T: CdrPrim>(&mut self, v: T) {
        while !(self.out.len() - self.origin).is_multiple_of(T::SIZE) {
            self.out.push(0);
        }
        v.put(self.out);
    }

    /// A CDR `string`: length with the NUL, the bytes, the NUL.
    fn put_str(&mut self, s: &str) {
        // Our strings are at most RUN_EVENT_TEXT_LEN bytes.
        self.put(s.len() as u32 + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }
}

/// Reads CDR from a complete message.
struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    /// A [`take`](Self::take) ran past the end of the body.
    short: bool,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header and starts at the body.
    fn new(bytes: &'a [u8]) -> Result<Self> {
        let Some((header, body)) = bytes.split_first_chunk::<4>() else {
            bail!("{} bytes, shorter than the 4-byte header", bytes.len());
        };
        ensure!(
            header[..2] == CDR_LE_HEADER[..2],
            "encapsulation {:02x} {:02x} is not little-endian plain CDR (00 01)",
            header[0],
            header[1]
        );
        Ok(Self {
            body,
            pos: 0,
            short: false,
        })
    }

    /// Like [`get`](Self::get), but a short body sets [`short`](Self::short) and yields 0.
    #[inline]
    fn take<T: CdrPrim>(&mut self) -> T {
        let start = self.pos.next_multiple_of(T::SIZE);
        let end = start + T::SIZE;
        self.pos = end;
        if let Some(bytes) = self.body.get(start..end) {
            T::get(bytes)
        } else {
            self.short = true;
            T::default()
        }
    }

    /// Whether every byte was consumed and none was missing.
    fn exact(&self) -> bool {
        !self.short && self.pos == self.body.len()
    }

    fn get<T: CdrPrim>(&mut self) -> Result<T> {
        let start = self.pos.next_multiple_of(T::SIZE);
        let end = start + T::SIZE;
        let Some(bytes) = self.body.get(start..end) else {
            bail!(
                "body ends at {} bytes, a {} needs bytes {start}..{end}",
                self.body.len(),
                T::ROS_TYPE
            );
        };
        self.pos = end;
        Ok(T::get(bytes))
    }

    /// A CDR `string` of at most `max` bytes (NUL excluded), which must be UTF-8.
    fn get_str(&mut self, max: usize) -> Result<&'a str> {
        let len = self.get::<u32>()? as usize;
        ensure!(len >= 1, "a string's length counts its NUL, but it is 0");
        ensure!(
            len - 1 <= max,
            "a string of {} bytes, longer than the payload's {max}",
            len - 1
        );
        let Some(bytes) = self.body.get(self.pos..self.pos + len) else {
            bail!(
                "body ends at {} bytes, a string needs bytes {}..{}",
                self.body.len(),
                self.pos,
                self.pos + len
            );
        };
        let (nul, text) = bytes.split_last().unwrap_or((&0, &[]));
        ensure!(*nul == 0, "a string does not end in NUL");
        self.pos += len;
        std::str::from_utf8(text).context("a string is not UTF-8")
    }

    /// Fails unless every byte was consumed.
    fn finish(self) -> Result<()> {
        ensure!(
            self.pos == self.body.len(),
            "{} trailing bytes after the last field (body of {} bytes; another payload layout?)",
            self.body.len() - self.pos,
            self.body.len()
        );
        Ok(())
    }
}

/// The `ros2msg` type of a field, inferred from an accessor (`|m: &Measurement| &m.x`).
fn ros_type_of<M, F: CdrField>(_field: fn(&M) -> &F) -> String {
    F::ros_type()
}

/// The column count of a field, inferred from an accessor.
fn width_of<M, F: CdrField>(_field: fn(&M) -> &F) -> usize {
    F::WIDTH
}

/// The schema field name: a leading `_` is dropped (ROS 2 names start with a letter).
fn ros_name(field: &str) -> &str {
    field.trim_start_matches('_')
}

/// Appends the schema line `type name  # [unit] doc`.
fn schema_line(text: &mut String, ros_type: &str, field: &str, units: &str, doc: &str) {
    text.push_str(ros_type);
    text.push(' ');
    text.push_str(ros_name(field));
    text.push_str("  #");
    if !units.is_empty() {
        text.push_str(" [");
        text.push_str(units);
        text.push(']');
    }
    text.push(' ');
    text.push_str(doc);
    text.push('\n');
}

/// Appends the columns of one field: `name` for a primitive, `name[i]` for each array element,
/// with the units of `units` (one, or one per element separated by `, `).
fn push_columns(out: &mut Vec<Column>, field: &str, width: usize, units: &'static str) {
    let name = ros_name(field);
    if width == 1 {
        out.push(Column {
            name: name.to_owned(),
            unit: units,
        });
        return;
    }
    let per: Vec<&'static str> = units.split(", ").collect();
    for i in 0..width {
        out.push(Column {
            name: format!("{name}[{i}]"),
            unit: if per.len() == width { per[i] } else { units },
        });
    }
}

/// One field table per payload: the schema name, a one-line description, and the fields in wire
/// order with their units and docs. Types come from the struct itself. To add a payload field,
/// add it here (the decoder's struct literal fails to compile until you do).
macro_rules! cdr_messages {
    ($($ty:ident => $schema:literal, $about:literal {
        $($field:ident: $units:literal $doc:literal),+ $(,)?
    })+) => {$(
        impl CdrMessage for $ty {
            const SCHEMA_NAME: &'static str = $schema;

            fn schema_text() -> String {
                let mut text = format!("# {}: {}\n", $schema, $about);
                $(schema_line(
                    &mut text,
                    &ros_type_of(|m: &$ty| &m.$field),
                    stringify!($field),
                    $units,
                    $doc,
                );)+
                text
            }

            fn columns() -> Vec<Column> {
                let mut out = Vec::new();
                $(push_columns(
                    &mut out,
                    stringify!($field),
                    width_of(|m: &$ty| &m.$field),
                    $units,
                );)+
                out
            }

            fn visit(&self, f: &mut dyn FnMut(Value<'_>)) {
                $(CdrField::visit(&self.$field, f);)+
            }

            fn encode_into(&self, out: &mut Vec<u8>) {
                let mut w = CdrWriter::new(out);
                $(CdrField::write(&self.$field, &mut w);)+
            }

            fn decode(bytes: &[u8]) -> Result<Self> {
                // The fast path reads without an error per field; a body of the wrong length is
                // decoded again on the checked path, which says which field it ends in.
                let mut r = CdrReader::new(bytes)?;
                let msg = $ty {
                    $($field: CdrField::take(&mut r),)+
                };
                if r.exact() {
                    return Ok(msg);
                }
                let mut r = CdrReader::new(bytes)?;
                let msg = $ty {
                    $($field: CdrField::read(&mut r)
                        .context(concat!("field `", stringify!($field), "`"))?,)+
                };
                r.finish()?;
                Ok(msg)
            }
        }
    )+};
}

cdr_messages! {
    Measurement => "pendulum_hil/msg/Measurement", "a sensor sample, plant -> controller" {
        seq: "" "sequence number (= the tick it was sensed at)",
        t_ns: "ns" "plant time of the sample",
        stamp_ns: "ns" "plant's CLOCK_MONOTONIC at publish",
        x: "rad, rad/s, m, m/s" "sensed state: angle x1, angular rate x2, cart position x3, cart velocity x4",
        valid: "" "bit i set: x[i] is valid",
        skipped: "" "seqs left out on purpose just before this one (a plant stall); was pad before v4",
        skipped_total: "" "the plant's running total of seqs left out on purpose up to this one (all its stalls so far, skipped included); new in v5",
    }
    PlantTruth => "pendulum_hil/msg/PlantTruth", "the plant's ground truth for one tick, plant -> monitor" {
        seq: "" "tick (= the measurement sensed at it)",
        t_ns: "ns" "plant time",
        stamp_ns: "ns" "plant's CLOCK_MONOTONIC at publish",
        x: "rad, rad/s, m, m/s" "true state x1..x4",
        sensed: "rad, rad/s, m, m/s" "the perturbed values published (before latency)",
        valid: "" "bit i set: sensed[i] was valid",
        flags: "" "bit 0 (STALLED): a tick of a plant stall, not sensed; bit 1 (FORCE_UNREPORTED): the rig did not report the force it applied, u_applied is the force written; bit 2 (TRIPPED): the safety supervisor had tripped by this tick, the force is zero, the indexes leave it out; bit 3 (RAW): the rig reported counts, raw_* hold them (v7); was pad before v4",
        n1: "rad/s^2" "true matched disturbance (acts on x2)",
        n2: "m/s^2" "true unmatched disturbance (acts on x4)",
        u_applied: "N" "force applied from this tick to the next, as the rig reported it",
        u_age_ns: "ns" "age of the applied force",
        command_seq: "" "seq of the applied command; 2^64-1 before the first",
        missed_cycles: "" "running total of missed cycles",
        tick_lateness_ns: "ns" "how late this tick started",
        round_trip_ns: "ns" "measurement publish -> its command received at the plant; 0 when no fresh command",
        wake_ns: "ns" "that command's measurement publish -> the controller took it; 0 when no fresh command",
        compute_ns: "ns" "that command's controller took the measurement -> command published; 0 when no fresh command",
        delivery_ns: "ns" "that command's publish -> the plant took it; 0 when no fresh command",
        network_ns: "ns" "with the controller on another host: that command's round trip but the late release and the compute (both ways across the network), wake_ns and delivery_ns then 0; 0 on one host; new in v8",
        missed_by_cause: "" "missed cycles attributed so far: late release, wake, compute, delivery, network (v8), unanswered; 0 in lockstep",
        raw_counts: "counts, counts/s, counts, counts/s" "with flag RAW: the rig's integers behind x: angle, angle rate, position, position rate (its calibration, rig.toml, gives their units); 0 without; new in v7",
        raw_actuator: "" "with flag RAW: the rig's actuator value in effect from this tick's write on (PWM duty or current setpoint count, as rig.toml defines); new in v7",
        raw_rig_us: "us" "with flag RAW: the rig's own microsecond clock at the sample (wrapping u32); new in v7",
        raw_valid: "" "with flag RAW: bit i set: raw_counts[i] was valid; new in v7",
        _pad: "" "always 0",
    }
    ForceCommand => "pendulum_hil/msg/ForceCommand", "a force command, controller -> plant" {
        seq: "" "sequence number of this command",
        answers_seq: "" "seq of the measurement it answers",
        t_ns: "ns" "plant time of that measurement",
        u: "N" "saturated force",
        u_unsat: "N" "force before saturation",
        recv_stamp_ns: "ns" "controller's CLOCK_MONOTONIC when the measurement arrived",
        send_stamp_ns: "ns" "controller's CLOCK_MONOTONIC at publish",
        flags: "" "bit 0 (MISSED): withheld by an injected stall",
        _pad: "" "always 0",
    }
    Telemetry => "pendulum_hil/msg/Telemetry", "controller internals for one step, controller -> monitor" {
        seq: "" "sequence number (= that of the command of this step)",
        answers_seq: "" "seq of the measurement this step answered",
        t_ns: "ns" "plant time of that measurement",
        s1: "" "sliding variable s1",
        s2: "" "sliding variable s2",
        sigma1: "" "auxiliary sliding variable sigma1",
        sigma2: "" "auxiliary sliding variable sigma2",
        s_total: "" "combined sliding surface S",
        n1_hat: "rad/s^2" "estimated matched disturbance",
        n2_hat: "m/s^2" "estimated unmatched disturbance",
        x_hat: "rad, rad/s, m, m/s" "estimated state x1..x4",
        ueq: "N" "equivalent control part",
        usw: "N" "switching control part",
        u: "N" "saturated force",
        u_unsat: "N" "force before saturation",
        guard_active: "" "non-zero while the eq-24 singularity guard acts",
        _pad: "" "always 0",
        exec_ns: "ns" "controller execution time of this step",
    }
    ParamChange => "pendulum_hil/msg/ParamChange", "a live parameter change, monitor -> controller and plant" {
        seq: "" "sequence number of this change (per publisher)",
        tick: "" "the tick before which it takes effect",
        value: "" "the new value, in the parameter's unit",
        name: "" "the parameter's name, UTF-8, NUL padded",
    }
}

/// The event kinds this build names, in wire order: `(value, constant name)`.
fn event_kinds() -> Vec<(u32, String)> {
    // Every kind `link` knows, whatever values it adds later.
    (0..=u8::MAX.into())
        .filter_map(RunEventKind::from_u32)
        .map(|k| {
            let name = format!("KIND_{}", k.to_string().to_uppercase().replace('-', "_"));
            (k.as_u32(), name)
        })
        .collect()
}

/// The senders this build names: `(code, constant name)`.
fn event_senders() -> Vec<(u32, String)> {
    Sender::ALL
        .iter()
        .map(|s| (s.code(), format!("CODE_{}", s.name().to_uppercase())))
        .collect()
}

/// The fields of [`RunEvent`] before its `text`, which [`RunEvent`]'s impl writes by hand.
const EVENT_FIELDS: [(&str, &str, &str, &str); 6] = [
    ("uint64", "seq", "", "sequence number, per sender"),
    ("uint64", "t_ns", "ns", "plant time at the event"),
    (
        "uint64",
        "stamp_ns",
        "ns",
        "sender's CLOCK_MONOTONIC at publish",
    ),
    ("uint32", "kind", "", "what happened: one of KIND_*"),
    ("uint32", "code", "", "who sent it: one of CODE_*"),
    (
        "uint64",
        "value",
        "",
        "event-specific value (e.g. ticks done, at a stop)",
    ),
];

impl CdrMessage for RunEvent {
    const SCHEMA_NAME: &'static str = "pendulum_hil/msg/RunEvent";

    fn schema_text() -> String {
        let mut text = format!(
            "# {}: a run-level event (start, stop, fault, ...), any process -> monitor\n",
            Self::SCHEMA_NAME
        );
        for (value, name) in event_kinds() {
            let _ = writeln!(text, "uint32 {name}={value}");
        }
        for (value, name) in event_senders() {
            let _ = writeln!(text, "uint32 {name}={value}");
        }
        for (ros_type, name, unit, doc) in EVENT_FIELDS {
            schema_line(&mut text, ros_type, name, unit, doc);
        }
        schema_line(&mut text, "string", "text", "", "UTF-8 text");
        text
    }

    fn columns() -> Vec<Column> {
        EVENT_FIELDS
            .iter()
            .map(|(_, name, unit, _)| Column {
                name: (*name).to_owned(),
                unit,
            })
            .chain([Column {
                name: "text".to_owned(),
                unit: "",
            }])
            .collect()
    }

    fn visit(&self, f: &mut dyn FnMut(Value<'_>)) {
        f(Value::U64(self.seq));
        f(Value::U64(self.t_ns));
        f(Value::U64(self.stamp_ns));
        f(Value::U64(u64::from(self.kind)));
        f(Value::U64(u64::from(self.code)));
        f(Value::U64(self.value));
        f(Value::Str(self.text_str()));
    }

    fn encode_into(&self, out: &mut Vec<u8>) {
        let mut w = CdrWriter::new(out);
        w.put(self.seq);
        w.put(self.t_ns);
        w.put(self.stamp_ns);
        w.put(self.kind);
        w.put(self.code);
        w.put(self.value);
        w.put_str(self.text_str());
    }

    fn decode(bytes: &[u8]) -> Result<Self> {
        let mut r = CdrReader::new(bytes)?;
        let mut e = event_head(&mut r)?;
        let text = r.get_str(RUN_EVENT_TEXT_LEN).context("field `text`")?;
        ensure!(!text.contains('\0'), "field `text`: a NUL inside the text");
        e.set_text(text);
        r.finish()?;
        Ok(e)
    }
}

/// Reads the fields of an event before its text.
fn event_head(r: &mut CdrReader<'_>) -> Result<RunEvent> {
    Ok(RunEvent {
        seq: r.get().context("field `seq`")?,
        t_ns: r.get().context("field `t_ns`")?,
        stamp_ns: r.get().context("field `stamp_ns`")?,
        kind: r.get().context("field `kind`")?,
        code: r.get().context("field `code`")?,
        value: r.get().context("field `value`")?,
        ..RunEvent::default()
    })
}

/// The field lines of the [`RunEvent`] schema that files written before the `string` text have
/// (`uint8[96] text`, no constants), as [`schema_fields`] lists them.
pub fn legacy_event_fields() -> Vec<String> {
    EVENT_FIELDS
        .iter()
        .map(|(t, n, ..)| format!("{t} {n}"))
        .chain([format!("uint8[{RUN_EVENT_TEXT_LEN}] text")])
        .collect()
}

/// Decodes an event in the layout of files written before the `string` text: the text is 96
/// NUL-padded bytes.
pub fn decode_event_legacy(bytes: &[u8]) -> Result<RunEvent> {
    let mut r = CdrReader::new(bytes)?;
    let mut e = event_head(&mut r)?;
    e.text = <[u8; RUN_EVENT_TEXT_LEN]>::read(&mut r).context("field `text`")?;
    r.finish()?;
    Ok(e)
}

/// The field lines of a `ros2msg` schema (`type name`), without comments, constants and blank
/// lines, with single spaces: two schemas with the same field lines have the same layout.
pub fn schema_fields(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .map(|l| l.split_whitespace().collect::<Vec<_>>().join(" "))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Topic;
    use crate::test_data::{command, event, legacy_event_bytes, records, truth};

    #[test]
    fn schema_text_lists_fields_in_wire_order_with_units() {
        assert_eq!(
            schema_fields(&Measurement::schema_text()),
            [
                "uint64 seq",
                "uint64 t_ns",
                "uint64 stamp_ns",
                "float64[4] x",
                "uint32 valid",
                "uint32 skipped",
                "uint64 skipped_total"
            ]
        );
        let text = Measurement::schema_text();
        assert!(text.starts_with("# pendulum_hil/msg/Measurement: a sensor sample"));
        assert!(
            text.contains("uint64 t_ns  # [ns] plant time of the sample\n"),
            "{text}"
        );
        assert!(text.contains("float64[4] x  # [rad, rad/s, m, m/s] sensed state"));
        for topic in Topic::ALL {
            assert!(topic.schema_name().starts_with("pendulum_hil/msg/"));
            assert!(!topic.schema_text().contains(" _"), "{}", topic.name());
            // One column per flat value, and a unit where the value has one.
            let mut n = 0;
            for r in records(1, 3).iter().filter(|r| r.topic() == topic) {
                r.visit(&mut |_| n += 1);
            }
            assert_eq!(n, topic.columns().len(), "{}", topic.name());
        }
    }

    #[test]
    fn events_have_a_string_and_named_constants() {
        let text = RunEvent::schema_text();
        for line in [
            "uint32 KIND_START=1\n",
            "uint32 KIND_STOP=2\n",
            "uint32 KIND_FAULT=3\n",
            "uint32 KIND_MISSED_CYCLES=4\n",
            "uint32 KIND_READY=5\n",
            "uint32 KIND_TRIP=6\n",
            "uint32 KIND_STALL=7\n",
            "uint32 KIND_PARAM_CHANGE=8\n",
            "uint32 CODE_PLANT=1\n",
            "uint32 CODE_CONTROLLER=2\n",
            "uint32 CODE_MONITOR=3\n",
            "string text  # UTF-8 text\n",
        ] {
            assert!(text.contains(line), "{line:?} missing in\n{text}");
        }
        assert_eq!(
            schema_fields(&text),
            [
                "uint64 seq",
                "uint64 t_ns",
                "uint64 stamp_ns",
                "uint32 kind",
                "uint32 code",
                "uint64 value",
                "string text"
            ]
        );
        // On the wire: the fixed part, then length (with the NUL), bytes, NUL.
        let e = event(7);
        let b = encode(&e);
        let text = e.text_str().as_bytes();
        assert_eq!(b.len(), 4 + 40 + 4 + text.len() + 1);
        assert_eq!(b[44..48], (text.len() as u32 + 1).to_le_bytes());
        assert_eq!(&b[48..48 + text.len()], text);
        assert_eq!(b[b.len() - 1], 0);
        let back: RunEvent = decode(&b).unwrap();
        assert_eq!(back, e);
        assert_eq!(back.text_str(), "event 7: überlauf");
        // A live parameter change: the new value's bits in `value`, old -> new in the text.
        let change = link::protocol::param_event(
            &common::params::ChangeRecord {
                tick: 1000,
                name: "k1".to_owned(),
                old: 2.0,
                new: 2.5,
                outcome: common::params::Outcome::Applied,
            },
            1_000_000,
        );
        let back: RunEvent = decode(&encode(&change)).unwrap();
        assert_eq!(back, change);
        assert_eq!(
            link::protocol::param_of(&back, 1_000_000).map(|c| c.new.to_bits()),
            Some(2.5f64.to_bits())
        );
        // An empty text is a string of one NUL.
        let empty = RunEvent::default();
        assert_eq!(encode(&empty).len(), 4 + 40 + 4 + 1);
        assert_eq!(decode::<RunEvent>(&encode(&empty)).unwrap(), empty);
    }

    #[test]
    fn legacy_events_still_decode() {
        // The layout of files written before the string text: 96 NUL-padded bytes.
        let e = event(3);
        let b = legacy_event_bytes(&e);
        assert_eq!(decode_event_legacy(&b).unwrap(), e);
        assert!(decode::<RunEvent>(&b).is_err());
        assert_eq!(legacy_event_fields().last().unwrap(), "uint8[96] text");
    }

    #[test]
    fn bad_strings_are_refused() {
        let good = encode(&event(1));
        let err = |b: &[u8]| format!("{:#}", decode::<RunEvent>(b).unwrap_err());
        let mut no_nul = good.clone();
        *no_nul.last_mut().unwrap() = b'x';
        assert!(
            err(&no_nul).contains("does not end in NUL"),
            "{}",
            err(&no_nul)
        );
        let mut long = good.clone();
        long[44..48].copy_from_slice(&200_u32.to_le_bytes());
        assert!(err(&long).contains("longer than the payload's 96"));
        let mut zero = good.clone();
        zero[44..48].copy_from_slice(&0_u32.to_le_bytes());
        assert!(err(&zero).contains("counts its NUL"));
        let mut past = good.clone();
        past[44..48].copy_from_slice(&90_u32.to_le_bytes());
        assert!(err(&past).contains("body ends at"));
        let mut latin1 = good;
        latin1[48] = 0xff;
        assert!(err(&latin1).contains("not UTF-8"));
    }

    #[test]
    fn encoding_layout() {
        // The payloads are padding-free #[repr(C)] and the tables list fields in struct order,
        // so the CDR body is exactly as long as the struct.
        assert_eq!(
            encode(&Measurement::default()).len(),
            4 + size_of::<Measurement>()
        );
        assert_eq!(
            encode(&PlantTruth::default()).len(),
            4 + size_of::<PlantTruth>()
        );
        assert_eq!(
            encode(&ForceCommand::default()).len(),
            4 + size_of::<ForceCommand>()
        );
        assert_eq!(
            encode(&Telemetry::default()).len(),
            4 + size_of::<Telemetry>()
        );

        let m = Measurement {
            seq: 0x0102_0304_0506_0708,
            t_ns: 2,
            stamp_ns: 3,
            x: [1.5, -0.0, f64::from_bits(0x7ff8_0000_dead_beef), 4.0],
            valid: 0b1011,
            skipped: 0,
            skipped_total: 0x1122_3344_5566_7788,
        };
        let b = encode(&m);
        assert_eq!(b[..4], [0, 1, 0, 0]);
        assert_eq!(b[4..12], 0x0102_0304_0506_0708_u64.to_le_bytes());
        assert_eq!(b[12..20], 2_u64.to_le_bytes());
        assert_eq!(b[28..36], 1.5_f64.to_le_bytes());
        assert_eq!(b[36..44], (-0.0_f64).to_bits().to_le_bytes());
        assert_eq!(b[44..52], 0x7ff8_0000_dead_beef_u64.to_le_bytes());
        assert_eq!(b[60..64], 0b1011_u32.to_le_bytes());
        assert_eq!(b[68..76], 0x1122_3344_5566_7788_u64.to_le_bytes());
        let back: Measurement = decode(&b).unwrap();
        assert_eq!(back.skipped_total, m.skipped_total);
        assert_eq!(back.x[2].to_bits(), 0x7ff8_0000_dead_beef);
        assert_eq!(back.x[1].to_bits(), (-0.0_f64).to_bits());

        // Alignment is relative to the body: a u32 then a u64 gets 4 bytes of padding.
        let mut out = Vec::new();
        let mut w = CdrWriter::new(&mut out);
        w.put(7_u32);
        w.put(9_u64);
        assert_eq!(out.len(), 4 + 16);
        assert_eq!(out[8..12], [0; 4]);
        let mut r = CdrReader::new(&out).unwrap();
        assert_eq!(r.get::<u32>().unwrap(), 7);
        assert_eq!(r.get::<u64>().unwrap(), 9);
        r.finish().unwrap();
    }

    #[test]
    fn columns_name_fields_and_units() {
        let cols = Measurement::columns();
        let headers: Vec<String> = cols.iter().map(Column::header).collect();
        assert_eq!(
            headers,
            [
                "seq",
                "t_ns [ns]",
                "stamp_ns [ns]",
                "x[0] [rad]",
                "x[1] [rad/s]",
                "x[2] [m]",
                "x[3] [m/s]",
                "valid",
                "skipped",
                "skipped_total"
            ]
        );
        let mut values = Vec::new();
        let m = Measurement {
            seq: 4,
            x: [1.0, 2.0, 3.0, 4.0],
            ..Measurement::default()
        };
        m.visit(&mut |v| values.push(format!("{v:?}")));
        assert_eq!(values[0], "U64(4)");
        assert_eq!(values[5], "F64(3.0)");
        assert!(
            PlantTruth::columns()
                .iter()
                .any(|c| c.header() == "u_applied [N]")
        );
        assert_eq!(RunEvent::columns().last().unwrap().name, "text");
    }

    #[test]
    fn a_truth_with_raw_counts_round_trips_with_signed_columns() {
        // test_data's odd ticks carry counts: tick 1's are [-4097, 17, i32::MIN + 1, i32::MAX - 1].
        let t = truth(1);
        assert!(t.has_raw() && !truth(2).has_raw());
        let b = encode(&t);
        let back: PlantTruth = decode(&b).unwrap();
        // Bit for bit (its `sensed` holds a NaN, so not by `==` on the struct).
        assert_eq!(encode(&back), b);
        assert_eq!(
            (back.flags, back.raw_counts, back.raw_actuator),
            (t.flags, t.raw_counts, t.raw_actuator)
        );
        assert_eq!(
            (back.raw_rig_us, back.raw_valid),
            (t.raw_rig_us, t.raw_valid)
        );
        // The counts are signed on the wire: `int32[4]` in the schema, the last 20 bytes of the
        // body before the padding (4 + 16 + 4 + 4 + 4 = 32 bytes from the end, header excluded).
        let fields = schema_fields(&PlantTruth::schema_text());
        assert_eq!(
            &fields[fields.len() - 5..],
            [
                "int32[4] raw_counts",
                "int32 raw_actuator",
                "uint32 raw_rig_us",
                "uint32 raw_valid",
                "uint32 pad"
            ]
        );
        let at = b.len() - 32;
        assert_eq!(b[at..at + 4], (-4097_i32).to_le_bytes());
        assert_eq!(b[at + 8..at + 12], (i32::MIN + 1).to_le_bytes());
        assert_eq!(b[at + 16..at + 20], (-301_i32).to_le_bytes());
        // One column per value, with the counts' units, and the values as signed integers.
        let headers: Vec<String> = PlantTruth::columns().iter().map(Column::header).collect();
        assert_eq!(
            &headers[headers.len() - 8..],
            [
                "raw_counts[0] [counts]",
                "raw_counts[1] [counts/s]",
                "raw_counts[2] [counts]",
                "raw_counts[3] [counts/s]",
                "raw_actuator",
                "raw_rig_us [us]",
                "raw_valid",
                "pad"
            ]
        );
        let mut values = Vec::new();
        t.visit(&mut |v| values.push(format!("{v:?}")));
        assert_eq!(values.len(), headers.len());
        assert_eq!(
            &values[values.len() - 8..],
            [
                "I64(-4097)".to_owned(),
                "I64(17)".to_owned(),
                format!("I64({})", i64::from(i32::MIN) + 1),
                format!("I64({})", i64::from(i32::MAX) - 1),
                "I64(-301)".to_owned(),
                // (2^32 - 1 - 1000) + 1000 = 2^32 - 1.
                format!("U64({})", u32::MAX),
                "U64(11)".to_owned(),
                "U64(0)".to_owned(),
            ]
        );
    }

    #[test]
    fn decoder_rejects_bad_input() {
        let good = encode(&command(3));
        assert_eq!(encode(&decode::<ForceCommand>(&good).unwrap()), good);
        let err = |bytes: &[u8]| format!("{:#}", decode::<ForceCommand>(bytes).unwrap_err());
        assert!(err(&good[..2]).contains("shorter than the 4-byte header"));
        assert!(err(&good[..good.len() - 1]).contains("body ends at"));
        let mut big_endian = good.clone();
        big_endian[1] = 0;
        assert!(err(&big_endian).contains("not little-endian"));
        let mut longer = good.clone();
        longer.extend_from_slice(&[0; 8]);
        assert!(err(&longer).contains("8 trailing bytes"));
        // Another payload's bytes do not pass as this one.
        assert!(decode::<Measurement>(&encode(&event(1))).is_err());
    }
}
