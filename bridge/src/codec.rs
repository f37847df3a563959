//! What crosses the network for each service: the CDR encoding of `run.mcap`'s schemas
//! (`record::codec`), so a sample on the wire is the same bytes as the message recorded, and
//! a lockstep tap's batch as its number and its samples.
//!
//! A batch: `seq` (u64 LE), then for each sample its length (u32 LE) and its CDR bytes. The
//! samples keep their own sequence numbers, so the monitor's gap count reads them as it
//! reads a local tap.

use anyhow::{Context, Result, bail, ensure};
use link::{
    Batch, CommandBatch, ForceCommand, Measurement, MeasurementBatch, ParamChange, PlantTruth,
    RunEvent, TAP_BATCH, Telemetry, TelemetryBatch, TruthBatch,
};
use record::CdrMessage;

/// A payload that crosses the network.
pub trait Wire: Sized {
    /// Appends the encoding of `self` to `out`.
    fn encode(&self, out: &mut Vec<u8>);
    /// Decodes a whole message; every byte must be used.
    fn decode(bytes: &[u8]) -> Result<Self>;
}

macro_rules! cdr_wire {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            fn encode(&self, out: &mut Vec<u8>) {
                self.encode_into(out);
            }
            fn decode(bytes: &[u8]) -> Result<Self> {
                record::decode::<$t>(bytes)
            }
        }
    )*};
}

cdr_wire!(
    Measurement,
    PlantTruth,
    ForceCommand,
    Telemetry,
    RunEvent,
    ParamChange
);

macro_rules! batch_wire {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            fn encode(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.seq.to_le_bytes());
                for item in self.items() {
                    let at = out.len();
                    out.extend_from_slice(&[0; 4]);
                    item.encode_into(out);
                    let len = u32::try_from(out.len() - at - 4).unwrap_or(u32::MAX);
                    out[at..at + 4].copy_from_slice(&len.to_le_bytes());
                }
            }
            fn decode(bytes: &[u8]) -> Result<Self> {
                let (seq, mut rest) = split::<8>(bytes).context("a batch without its number")?;
                let mut batch = <$t>::empty(u64::from_le_bytes(seq));
                while !rest.is_empty() {
                    let (len, after) = split::<4>(rest).context("a batch's sample without its length")?;
                    let len = u32::from_le_bytes(len) as usize;
                    ensure!(after.len() >= len, "a batch's sample of {len} bytes cut short at {}", after.len());
                    let item = CdrMessage::decode(&after[..len])?;
                    if !batch.push(item) {
                        bail!("a batch of more than {TAP_BATCH} samples");
                    }
                    rest = &after[len..];
                }
                Ok(batch)
            }
        }
    )*};
}

batch_wire!(MeasurementBatch, TruthBatch, CommandBatch, TelemetryBatch);

/// The first `N` bytes of `bytes` and the rest; `None` if it is shorter.
fn split<const N: usize>(bytes: &[u8]) -> Option<([u8; N], &[u8])> {
    let head = bytes.get(..N)?;
    Some((head.try_into().ok()?, &bytes[N..]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::RunEventKind;

    fn round_trip<T: Wire + PartialEq + std::fmt::Debug>(v: &T) {
        let mut bytes = Vec::new();
        v.encode(&mut bytes);
        assert_eq!(&T::decode(&bytes).unwrap(), v);
        // Cut anywhere: an error, never a panic.
        for cut in 0..bytes.len() {
            let _ = T::decode(&bytes[..cut]);
        }
    }

    #[test]
    fn every_payload_crosses_bit_for_bit() {
        let m = Measurement {
            seq: 7,
            t_ns: 7_000_000,
            x: [0.1, -0.0, f64::NAN, 1e-300],
            valid: 0b1011,
            ..Measurement::default()
        };
        let mut bytes = Vec::new();
        m.encode(&mut bytes);
        let back = <Measurement as Wire>::decode(&bytes).unwrap();
        assert_eq!(back.x.map(f64::to_bits), m.x.map(f64::to_bits));
        let mut e = RunEvent::new(RunEventKind::Trip, "watchdog: 100 ms without a command");
        e.seq = 3;
        e.code = 1;
        round_trip(&e);
        round_trip(&ParamChange::new(2, 500, "k1", 2.5).unwrap());
        round_trip(&ForceCommand {
            seq: 9,
            u: -3.25,
            ..ForceCommand::default()
        });
    }

    #[test]
    fn a_batch_keeps_its_number_and_every_sample() {
        let mut b = TruthBatch::empty(41);
        for i in 0..TAP_BATCH as u64 {
            assert!(b.push(PlantTruth {
                seq: 1000 + i,
                ..PlantTruth::default()
            }));
        }
        let mut bytes = Vec::new();
        b.encode(&mut bytes);
        assert!(TruthBatch::decode(&bytes).unwrap() == b, "a full batch");
        let mut small = TruthBatch::empty(3);
        for i in 0..3 {
            small.push(PlantTruth {
                seq: i,
                ..PlantTruth::default()
            });
        }
        round_trip(&small);
        round_trip(&CommandBatch::empty(0));
        let extra = bytes[8..8 + 4 + 100].to_vec();
        bytes.extend_from_slice(&extra);
        assert!(TruthBatch::decode(&bytes).is_err(), "a 257th sample");
    }
}
