//! The CDR codec and the `ros2msg` schemas of the payloads (see the module docs of
//! [`record`](super)).

use anyhow::{Context, Result, bail, ensure};
use link::{ForceCommand, Measurement, PlantTruth, RunEvent, Telemetry};

/// CDR encapsulation header: representation `CDR_LE` (`00 01`), options `00 00`.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A payload with a `ros2msg` schema and a CDR encoding (see the module docs).
pub trait CdrMessage: Sized {
    /// The `ros2msg` schema name, e.g. `pendulum_hil/msg/Measurement`.
    const SCHEMA_NAME: &'static str;

    /// The `ros2msg` schema text: one `type name` line per field, in wire order.
    fn schema_text() -> String;

    /// Appends the encapsulation header and the CDR encoding of `self` to `out`.
    fn encode_into(&self, out: &mut Vec<u8>);

    /// Decodes a complete CDR message (header included); every byte must be consumed.
    fn decode(bytes: &[u8]) -> Result<Self>;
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
}

/// A field type that CDR can carry: a primitive or a fixed array of primitives.
trait CdrField: Sized {
    /// The `ros2msg` type (`uint64`, `float64[4]`, …).
    fn ros_type() -> String;
    /// Appends `self`, aligned.
    fn write(&self, w: &mut CdrWriter<'_>);
    /// Reads a value, aligned.
    fn read(r: &mut CdrReader<'_>) -> Result<Self>;
}

macro_rules! cdr_prims {
    ($($t:ty => $ros:literal),* $(,)?) => {$(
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
        }

        impl CdrField for $t {
            fn ros_type() -> String {
                $ros.to_owned()
            }
            fn write(&self, w: &mut CdrWriter<'_>) {
                w.put(*self);
            }
            fn read(r: &mut CdrReader<'_>) -> Result<Self> {
                r.get()
            }
        }
    )*};
}

cdr_prims!(
    u8 => "uint8",
    u16 => "uint16",
    u32 => "uint32",
    u64 => "uint64",
    i8 => "int8",
    i16 => "int16",
    i32 => "int32",
    i64 => "int64",
    f32 => "float32",
    f64 => "float64",
);

impl<T: CdrPrim, const N: usize> CdrField for [T; N] {
    fn ros_type() -> String {
        format!("{}[{N}]", T::ROS_TYPE)
    }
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
}

/// Reads CDR from a complete message.
struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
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
        Ok(Self { body, pos: 0 })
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

/// Appends the schema line `type name`; a leading `_` is dropped (ROS 2 names start with a
/// letter).
fn schema_line(text: &mut String, ros_type: &str, field: &str) {
    text.push_str(ros_type);
    text.push(' ');
    text.push_str(field.trim_start_matches('_'));
    text.push('\n');
}

/// One field table per payload: the schema name and the fields in wire order. Types come from
/// the struct itself. To add a payload field, add its name here (the decoder's struct literal
/// fails to compile until you do).
macro_rules! cdr_messages {
    ($($ty:ident => $schema:literal { $($field:ident),+ $(,)? })+) => {$(
        impl CdrMessage for $ty {
            const SCHEMA_NAME: &'static str = $schema;

            fn schema_text() -> String {
                let mut text = String::new();
                $(schema_line(&mut text, &ros_type_of(|m: &$ty| &m.$field), stringify!($field));)+
                text
            }

            fn encode_into(&self, out: &mut Vec<u8>) {
                let mut w = CdrWriter::new(out);
                $(CdrField::write(&self.$field, &mut w);)+
            }

            fn decode(bytes: &[u8]) -> Result<Self> {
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
    Measurement => "pendulum_hil/msg/Measurement" {
        seq, t_ns, stamp_ns, x, valid, _pad,
    }
    PlantTruth => "pendulum_hil/msg/PlantTruth" {
        seq, t_ns, stamp_ns, x, sensed, valid, _pad, n1, n2, u_applied, u_age_ns, command_seq,
        missed_cycles, tick_lateness_ns, round_trip_ns,
    }
    ForceCommand => "pendulum_hil/msg/ForceCommand" {
        seq, answers_seq, t_ns, u, u_unsat, recv_stamp_ns, send_stamp_ns, flags, _pad,
    }
    Telemetry => "pendulum_hil/msg/Telemetry" {
        seq, answers_seq, t_ns, s1, s2, sigma1, sigma2, s_total, n1_hat, n2_hat, x_hat, ueq, usw,
        u, u_unsat, guard_active, _pad, exec_ns,
    }
    RunEvent => "pendulum_hil/msg/RunEvent" {
        seq, t_ns, stamp_ns, kind, code, value, text,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Topic;
    use crate::record::test_data::{command, event};

    #[test]
    fn schema_text_lists_fields_in_wire_order() {
        assert_eq!(
            Measurement::schema_text(),
            "uint64 seq\nuint64 t_ns\nuint64 stamp_ns\nfloat64[4] x\nuint32 valid\nuint32 pad\n"
        );
        assert!(RunEvent::schema_text().ends_with("uint64 value\nuint8[96] text\n"));
        for topic in Topic::ALL {
            assert!(topic.schema_name().starts_with("pendulum_hil/msg/"));
            assert!(!topic.schema_text().contains(" _"), "{}", topic.name());
        }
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
        assert_eq!(
            encode(&RunEvent::default()).len(),
            4 + size_of::<RunEvent>()
        );

        let m = Measurement {
            seq: 0x0102_0304_0506_0708,
            t_ns: 2,
            stamp_ns: 3,
            x: [1.5, -0.0, f64::from_bits(0x7ff8_0000_dead_beef), 4.0],
            valid: 0b1011,
            _pad: 0,
        };
        let b = encode(&m);
        assert_eq!(b[..4], [0, 1, 0, 0]);
        assert_eq!(b[4..12], 0x0102_0304_0506_0708_u64.to_le_bytes());
        assert_eq!(b[12..20], 2_u64.to_le_bytes());
        assert_eq!(b[28..36], 1.5_f64.to_le_bytes());
        assert_eq!(b[36..44], (-0.0_f64).to_bits().to_le_bytes());
        assert_eq!(b[44..52], 0x7ff8_0000_dead_beef_u64.to_le_bytes());
        assert_eq!(b[60..64], 0b1011_u32.to_le_bytes());
        let back: Measurement = decode(&b).unwrap();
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
