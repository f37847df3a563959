//! Parsing MCAP records from bytes that no checksum has vouched for yet, and decoding chunks.
//!
//! `mcap::parse_record` reads a string by reserving its stated length first, so a damaged
//! length prefix (one flipped bit) can ask for gigabytes before the read fails. Records that are
//! parsed before any CRC covers them (a chunk's header, metadata, attachments, and the schemas
//! and channels of a file that are not inside a chunk) are parsed here instead: every length is
//! checked against the bytes that are actually there before anything is allocated. Records
//! inside a chunk whose CRC matched, and the summary once its CRC matched, are parsed by
//! `mcap::parse_record`.

use std::borrow::Cow;
use std::collections::BTreeMap;

use mcap::records::{MessageHeader, op};

use super::{Record, Topic};

/// The largest chunk accepted, compressed or not [bytes]. The monitor's chunks are under 1 MiB.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// The largest record other than a chunk accepted [bytes] (an attachment, a metadata record).
pub const MAX_RECORD_BYTES: u64 = 64 << 20;

/// Opcode and length prefix of every record [bytes].
pub const RECORD_PREFIX: u64 = 9;

/// A problem in the bytes of one record.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct BadRecord(pub String);

fn bad(what: impl Into<String>) -> BadRecord {
    BadRecord(what.into())
}

/// Reads little-endian fields from a slice, checking every length against what is left.
pub struct Bytes<'a> {
    buf: &'a [u8],
    pos: usize,
    what: &'static str,
}

impl<'a> Bytes<'a> {
    /// Starts at the beginning of `buf`, a record of kind `what` (for error messages).
    pub fn new(buf: &'a [u8], what: &'static str) -> Self {
        Self { buf, pos: 0, what }
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: u64) -> Result<&'a [u8], BadRecord> {
        let left = (self.buf.len() - self.pos) as u64;
        if n > left {
            return Err(bad(format!(
                "{}: a field of {n} bytes at byte {} of {}: past its end",
                self.what,
                self.pos,
                self.buf.len()
            )));
        }
        let start = self.pos;
        self.pos += n as usize;
        Ok(&self.buf[start..self.pos])
    }

    /// A little-endian `u16`.
    pub fn u16(&mut self) -> Result<u16, BadRecord> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    /// A little-endian `u32`.
    pub fn u32(&mut self) -> Result<u32, BadRecord> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// A little-endian `u64`.
    pub fn u64(&mut self) -> Result<u64, BadRecord> {
        let mut raw = [0; 8];
        raw.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(raw))
    }

    /// An MCAP string: a `u32` length and UTF-8 bytes.
    pub fn string(&mut self) -> Result<String, BadRecord> {
        let n = self.u32()?;
        let b = self.take(u64::from(n))?;
        String::from_utf8(b.to_vec())
            .map_err(|_| bad(format!("{}: a string is not UTF-8", self.what)))
    }

    /// An MCAP string map: a `u32` byte length and key/value strings.
    pub fn string_map(&mut self) -> Result<BTreeMap<String, String>, BadRecord> {
        let n = self.u32()?;
        let mut inner = Bytes::new(self.take(u64::from(n))?, self.what);
        let mut map = BTreeMap::new();
        while !inner.is_empty() {
            let k = inner.string()?;
            let v = inner.string()?;
            if map.insert(k, v).is_some() {
                return Err(bad(format!("{}: a key appears twice in a map", self.what)));
            }
        }
        Ok(map)
    }

    /// Whether every byte was read.
    pub fn is_empty(&self) -> bool {
        self.pos == self.buf.len()
    }
}

/// A chunk record: its header and its (compressed) records.
#[derive(Debug)]
pub struct Chunk<'a> {
    /// Size of the records once decompressed [bytes].
    pub uncompressed_size: u64,
    /// CRC-32 of the decompressed records; 0 when the writer did not compute it.
    pub uncompressed_crc: u32,
    /// `""` or `zstd` (the only compressions this build reads).
    pub compression: String,
    /// The compressed records.
    pub data: &'a [u8],
}

/// Parses the body of a chunk record (without its opcode and length).
pub fn chunk(body: &[u8]) -> Result<Chunk<'_>, BadRecord> {
    let mut b = Bytes::new(body, "chunk header");
    let _message_start_time = b.u64()?;
    let _message_end_time = b.u64()?;
    let uncompressed_size = b.u64()?;
    let uncompressed_crc = b.u32()?;
    let compression = b.string()?;
    let compressed_size = b.u64()?;
    let data = b.take(compressed_size)?;
    if !b.is_empty() {
        return Err(bad(format!(
            "chunk: {} bytes after its compressed records",
            body.len() as u64 - compressed_size
        )));
    }
    Ok(Chunk {
        uncompressed_size,
        uncompressed_crc,
        compression,
        data,
    })
}

/// A metadata record: a name and key/values.
pub fn metadata(body: &[u8]) -> Result<(String, BTreeMap<String, String>), BadRecord> {
    let mut b = Bytes::new(body, "metadata record");
    let name = b.string()?;
    let map = b.string_map()?;
    end(&b)?;
    Ok((name, map))
}

/// An attachment record, its CRC checked: `(name, media type, data)`.
pub fn attachment(body: &[u8]) -> Result<(String, String, &[u8]), BadRecord> {
    let mut b = Bytes::new(body, "attachment");
    let _log_time = b.u64()?;
    let _create_time = b.u64()?;
    let name = b.string()?;
    let media_type = b.string()?;
    let len = b.u64()?;
    let data = b.take(len)?;
    let covered = b.pos;
    let crc = b.u32()?;
    end(&b)?;
    if crc != 0 {
        let calculated = crc32fast::hash(&body[..covered]);
        if calculated != crc {
            return Err(bad(format!(
                "attachment {name}: CRC mismatch (stored {crc:#010x}, computed {calculated:#010x})"
            )));
        }
    }
    Ok((name, media_type, data))
}

/// A schema record: `(id, name, encoding, text)`.
pub fn schema(body: &[u8]) -> Result<(u16, String, String, &[u8]), BadRecord> {
    let mut b = Bytes::new(body, "schema record");
    let id = b.u16()?;
    let name = b.string()?;
    let encoding = b.string()?;
    let n = b.u32()?;
    let data = b.take(u64::from(n))?;
    end(&b)?;
    Ok((id, name, encoding, data))
}

/// A channel record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    /// Channel id.
    pub id: u16,
    /// Id of its schema (0: none).
    pub schema_id: u16,
    /// Topic name.
    pub topic: String,
    /// Message encoding (`cdr`).
    pub message_encoding: String,
    /// Key/values.
    pub metadata: BTreeMap<String, String>,
}

/// Parses a channel record.
pub fn channel(body: &[u8]) -> Result<Channel, BadRecord> {
    let mut b = Bytes::new(body, "channel record");
    let c = Channel {
        id: b.u16()?,
        schema_id: b.u16()?,
        topic: b.string()?,
        message_encoding: b.string()?,
        metadata: b.string_map()?,
    };
    end(&b)?;
    Ok(c)
}

fn end(b: &Bytes<'_>) -> Result<(), BadRecord> {
    if b.is_empty() {
        Ok(())
    } else {
        Err(bad(format!(
            "{}: {} bytes after its last field",
            b.what,
            b.buf.len() - b.pos
        )))
    }
}

/// How the messages of one channel decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decoder {
    /// A topic of this build, in its current layout.
    Current(Topic),
    /// `/events` in the layout of files written before the `string` text.
    LegacyEvents,
    /// A channel this build does not know (another program's): counted, not decoded.
    Skip,
}

impl Decoder {
    /// Decodes one message received at `log_time_ns`; `None` for [`Decoder::Skip`].
    pub fn decode(self, log_time_ns: u64, data: &[u8]) -> Option<anyhow::Result<Record>> {
        match self {
            Self::Current(topic) => Some(Record::decode(topic, log_time_ns, data)),
            Self::LegacyEvents => Some(Record::decode_legacy_event(log_time_ns, data)),
            Self::Skip => None,
        }
    }
}

/// Reusable buffers for decoding chunks (one set per worker thread): nothing is allocated per
/// chunk once they have grown.
#[derive(Default)]
pub struct Scratch {
    zstd: Option<zstd::bulk::Decompressor<'static>>,
    plain: Vec<u8>,
}

/// Decompresses `chunk`, checks its CRC and decodes its messages with `decoders` (by channel
/// id) into `records` (cleared first). Schema and channel records inside the chunk are checked
/// to be well-formed and must agree with `decoders` (a channel there that is not in it is an
/// error). Returns the messages per channel id.
pub fn decode_chunk(
    chunk: &Chunk<'_>,
    decoders: &BTreeMap<u16, Decoder>,
    scratch: &mut Scratch,
    records: &mut Vec<Record>,
) -> Result<BTreeMap<u16, u64>, BadRecord> {
    records.clear();
    let plain = decompress_into(chunk, scratch)?;
    decode_records(plain, decoders, records)
}

/// The records of `chunk`, decompressed (at most [`MAX_CHUNK_BYTES`]) and checked against its
/// CRC.
pub fn decompress<'a>(chunk: &Chunk<'a>) -> Result<Cow<'a, [u8]>, BadRecord> {
    if chunk.compression.is_empty() {
        check_plain(chunk, chunk.data)?;
        return Ok(Cow::Borrowed(chunk.data));
    }
    let mut scratch = Scratch::default();
    decompress_into(chunk, &mut scratch)?;
    Ok(Cow::Owned(scratch.plain))
}

/// [`decompress`] into the scratch buffers.
fn decompress_into<'a>(chunk: &Chunk<'a>, scratch: &'a mut Scratch) -> Result<&'a [u8], BadRecord> {
    if chunk.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(bad(format!(
            "{} bytes uncompressed, above the {MAX_CHUNK_BYTES}-byte limit",
            chunk.uncompressed_size
        )));
    }
    let size = chunk.uncompressed_size as usize;
    match chunk.compression.as_str() {
        "" => {
            check_plain(chunk, chunk.data)?;
            Ok(chunk.data)
        }
        "zstd" => {
            let out = &mut scratch.plain;
            out.clear();
            out.reserve(size);
            let d = match &mut scratch.zstd {
                Some(d) => d,
                slot @ None => slot.insert(
                    zstd::bulk::Decompressor::new().map_err(|e| bad(format!("zstd: {e}")))?,
                ),
            };
            // The output is bounded by the buffer's capacity (at most the largest chunk seen,
            // itself at most MAX_CHUNK_BYTES): a chunk that inflates past its stated size is an
            // error, not an allocation.
            d.decompress_to_buffer(chunk.data, out)
                .map_err(|e| bad(format!("zstd: {e}")))?;
            check_plain(chunk, out)?;
            Ok(out.as_slice())
        }
        other => Err(bad(format!(
            "compression {other:?} is not supported (zstd or none)"
        ))),
    }
}

/// Checks the size and CRC of decompressed records.
fn check_plain(chunk: &Chunk<'_>, plain: &[u8]) -> Result<(), BadRecord> {
    let size = chunk.uncompressed_size;
    if plain.len() as u64 != size {
        return Err(bad(format!(
            "decompressed to {} bytes, but the header says {size}",
            plain.len()
        )));
    }
    if chunk.uncompressed_crc != 0 {
        let calculated = crc32fast::hash(plain);
        if calculated != chunk.uncompressed_crc {
            return Err(bad(format!(
                "CRC mismatch (stored {:#010x}, computed {calculated:#010x})",
                chunk.uncompressed_crc
            )));
        }
    }
    Ok(())
}

/// The header of a message record and its data.
pub fn message(body: &[u8]) -> Result<(MessageHeader, &[u8]), BadRecord> {
    let Some((head, data)) = body.split_first_chunk::<22>() else {
        return Err(bad(format!(
            "a message of {} bytes, shorter than its 22-byte header",
            body.len()
        )));
    };
    let le64 = |b: &[u8]| {
        let mut raw = [0; 8];
        raw.copy_from_slice(b);
        u64::from_le_bytes(raw)
    };
    Ok((
        MessageHeader {
            channel_id: u16::from_le_bytes([head[0], head[1]]),
            sequence: u32::from_le_bytes([head[2], head[3], head[4], head[5]]),
            log_time: le64(&head[6..14]),
            publish_time: le64(&head[14..22]),
        },
        data,
    ))
}

/// Decodes the records of a decompressed, CRC-checked chunk.
fn decode_records(
    mut plain: &[u8],
    decoders: &BTreeMap<u16, Decoder>,
    records: &mut Vec<Record>,
) -> Result<BTreeMap<u16, u64>, BadRecord> {
    // Our messages take 90-190 bytes each.
    records.reserve(plain.len() / 96);
    // Messages per channel: a chunk holds a handful of channels.
    let mut counts: Vec<(u16, u64)> = Vec::new();
    // A small cache: chunks hold a handful of channels, looked up once per message.
    let mut last: Option<(u16, Decoder)> = None;
    let mut at = 0_u64;
    while !plain.is_empty() {
        let (opcode, body, rest) = split_record(plain)
            .map_err(|e| bad(format!("record at byte {at} of the chunk: {e}")))?;
        at += RECORD_PREFIX + body.len() as u64;
        plain = rest;
        match opcode {
            op::MESSAGE => {
                let (head, data) = message(body)?;
                let (channel, sequence, log_time) = (head.channel_id, head.sequence, head.log_time);
                let decoder = match last {
                    Some((id, d)) if id == channel => d,
                    _ => {
                        let Some(&d) = decoders.get(&channel) else {
                            return Err(bad(format!(
                                "a message on channel {channel}, which the file never declares"
                            )));
                        };
                        last = Some((channel, d));
                        d
                    }
                };
                match counts.iter_mut().find(|c| c.0 == channel) {
                    Some(c) => c.1 += 1,
                    None => counts.push((channel, 1)),
                }
                if let Some(record) = decoder.decode(log_time, data) {
                    let record = record.map_err(|e| {
                        bad(format!(
                            "message seq {sequence} on channel {channel}: {e:#}"
                        ))
                    })?;
                    records.push(record);
                }
            }
            op::SCHEMA => {
                schema(body)?;
            }
            op::CHANNEL => {
                let c = channel(body)?;
                if !decoders.contains_key(&c.id) {
                    return Err(bad(format!(
                        "channel {} ({}) is not in the file's summary",
                        c.id, c.topic
                    )));
                }
            }
            other => {
                return Err(bad(format!(
                    "a record with opcode {other:#04x} inside a chunk"
                )));
            }
        }
    }
    Ok(counts.into_iter().collect())
}

/// Splits one record off the front of `buf`: `(opcode, body, rest)`, the length checked against
/// what is there.
pub fn split_record(buf: &[u8]) -> Result<(u8, &[u8], &[u8]), BadRecord> {
    let Some((prefix, rest)) = buf.split_first_chunk::<9>() else {
        return Err(bad(format!(
            "{} bytes, too few for an opcode and a length",
            buf.len()
        )));
    };
    let mut len = [0; 8];
    len.copy_from_slice(&prefix[1..]);
    let len = u64::from_le_bytes(len);
    if len > rest.len() as u64 {
        return Err(bad(format!(
            "opcode {:#04x} claims {len} bytes, {} are left",
            prefix[0],
            rest.len()
        )));
    }
    let (body, rest) = rest.split_at(len as usize);
    Ok((prefix[0], body, rest))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_are_checked_before_anything_is_allocated() {
        // A string that claims 4 GiB in a 12-byte record: an error, not an allocation.
        let mut body = u32::MAX.to_le_bytes().to_vec();
        body.extend_from_slice(b"12345678");
        let e = metadata(&body).unwrap_err();
        assert!(e.0.contains("past its end"), "{e}");
        // A map whose byte length runs past the record.
        let mut body = 1_u32.to_le_bytes().to_vec();
        body.push(b'x');
        body.extend_from_slice(&1000_u32.to_le_bytes());
        assert!(metadata(&body).is_err());
        // A record prefix claiming more than there is.
        let mut rec = vec![op::METADATA];
        rec.extend_from_slice(&(1_u64 << 52).to_le_bytes());
        rec.extend_from_slice(&[0; 16]);
        let e = split_record(&rec).unwrap_err();
        assert!(
            e.0.contains("claims 4503599627370496 bytes, 16 are left"),
            "{e}"
        );
        // A chunk whose compressed size runs past its record.
        let mut body = vec![0; 28];
        body.extend_from_slice(&0_u32.to_le_bytes());
        body.extend_from_slice(&u64::MAX.to_le_bytes());
        assert!(chunk(&body).is_err());
    }

    #[test]
    fn metadata_and_channels_parse() {
        let mut body = Vec::new();
        let s = |b: &mut Vec<u8>, t: &str| {
            b.extend_from_slice(&(t.len() as u32).to_le_bytes());
            b.extend_from_slice(t.as_bytes());
        };
        s(&mut body, "run");
        let mut map = Vec::new();
        s(&mut map, "seed");
        s(&mut map, "42");
        body.extend_from_slice(&(map.len() as u32).to_le_bytes());
        body.extend_from_slice(&map);
        let (name, kv) = metadata(&body).unwrap();
        assert_eq!((name.as_str(), kv["seed"].as_str()), ("run", "42"));
        body.push(0);
        assert!(metadata(&body).unwrap_err().0.contains("1 bytes after"));
    }
}
