//! A linear scan of an MCAP file from its start, for files without a usable end: one cut short
//! when its writer was killed, or one whose index is damaged. It is the base of
//! `monitor recover`.
//!
//! The scan walks the data section record by record. Every length is checked against the bytes
//! the file really has and against [`MAX_CHUNK_BYTES`]/[`MAX_RECORD_BYTES`] before anything is
//! read into memory. A chunk whose CRC does not match (or that does not decompress) is skipped
//! and reported, and the scan goes on with the next record: its framing is intact. The scan ends
//! at the `DataEnd` record or the footer, or stops at the first record it cannot frame: a torn
//! last record (the writer died while writing it), a length past the end of the file.

use std::os::unix::fs::FileExt;
use std::path::Path;

use mcap::records::op;

use super::parse::{self, Channel, MAX_CHUNK_BYTES, MAX_RECORD_BYTES, RECORD_PREFIX};
use super::reader::{ReadError, open_mcap};

/// One thing the scan found, in file order.
#[derive(Debug)]
pub enum Item<'a> {
    /// A schema: `(id, name, encoding, text)`.
    Schema(u16, &'a str, &'a str, &'a [u8]),
    /// A channel.
    Channel(&'a Channel),
    /// A message: header fields and the payload.
    Message {
        /// Channel id.
        channel: u16,
        /// MCAP sequence.
        sequence: u32,
        /// `log_time` [ns].
        log_time: u64,
        /// `publish_time` [ns].
        publish_time: u64,
        /// The payload.
        data: &'a [u8],
    },
    /// A metadata record.
    Metadata(&'a str, &'a std::collections::BTreeMap<String, String>),
    /// An attachment: `(name, media type, data)`, its CRC checked.
    Attachment(&'a str, &'a str, &'a [u8]),
}

/// How a scan ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanEnd {
    /// Bytes of the file covered by complete, well-framed records (magic included).
    pub clean_bytes: u64,
    /// The file's length.
    pub file_bytes: u64,
    /// The data section ended properly (`DataEnd` or footer reached).
    pub finished: bool,
    /// Why the scan stopped before the end, if it did.
    pub stopped: Option<String>,
    /// Chunks that were skipped, with the byte offset and why.
    pub damaged: Vec<(u64, String)>,
    /// Records of unknown kind that were skipped, by byte offset.
    pub unknown: Vec<u64>,
    /// Complete chunks read.
    pub chunks: u64,
}

/// Scans `path` from its start and calls `f` with everything it finds (see the module docs).
/// Only a file that cannot be opened, or that is not MCAP at all, is an error; damage is
/// reported in the [`ScanEnd`].
pub fn scan(path: &Path, mut f: impl FnMut(Item<'_>)) -> Result<ScanEnd, ReadError> {
    let (file, len) = open_mcap(path)?;
    let io = |what| {
        move |source| ReadError::Io {
            path: path.to_owned(),
            what,
            source,
        }
    };
    let mut end = ScanEnd {
        clean_bytes: 8,
        file_bytes: len,
        finished: false,
        stopped: None,
        damaged: Vec::new(),
        unknown: Vec::new(),
        chunks: 0,
    };
    let mut at = 8_u64;
    let mut body = Vec::new();
    loop {
        if at == len {
            end.stopped = Some(format!("the file ends at byte {len}, without a footer"));
            break;
        }
        if len - at < RECORD_PREFIX {
            end.stopped = Some(format!(
                "a torn record at byte {at}: {} bytes, too few for its opcode and length",
                len - at
            ));
            break;
        }
        let mut prefix = [0; RECORD_PREFIX as usize];
        file.read_exact_at(&mut prefix, at)
            .map_err(io("reading a record"))?;
        let opcode = prefix[0];
        let mut n = [0; 8];
        n.copy_from_slice(&prefix[1..]);
        let n = u64::from_le_bytes(n);
        let left = len - at - RECORD_PREFIX;
        if n > left {
            end.stopped = Some(format!(
                "a torn record at byte {at}: opcode {opcode:#04x} claims {n} bytes, the file \
                 has {left} more"
            ));
            break;
        }
        let cap = if opcode == op::CHUNK {
            MAX_CHUNK_BYTES + MAX_RECORD_BYTES
        } else {
            MAX_RECORD_BYTES
        };
        if n > cap {
            end.stopped = Some(format!(
                "a record at byte {at} (opcode {opcode:#04x}) of {n} bytes, above the \
                 {cap}-byte limit"
            ));
            break;
        }
        body.clear();
        body.resize(n as usize, 0);
        file.read_exact_at(&mut body, at + RECORD_PREFIX)
            .map_err(io("reading a record"))?;
        let record_at = at;
        at += RECORD_PREFIX + n;
        if handle(opcode, &body, record_at, &mut end, &mut f) {
            end.finished = true;
            end.clean_bytes = at;
            break;
        }
        end.clean_bytes = at;
    }
    Ok(end)
}

/// Hands on one file-level record, noting damage in `end`; `true` at the end of the data.
fn handle(
    opcode: u8,
    body: &[u8],
    record_at: u64,
    end: &mut ScanEnd,
    f: &mut impl FnMut(Item<'_>),
) -> bool {
    match opcode {
        op::DATA_END | op::FOOTER => return true,
        op::CHUNK => match parse::chunk(body).and_then(|c| parse::decompress(&c)) {
            Ok(plain) => {
                if let Err(e) = inner(&plain, f) {
                    end.damaged.push((record_at, e.0));
                } else {
                    end.chunks += 1;
                }
            }
            Err(e) => end.damaged.push((record_at, e.0)),
        },
        op::METADATA => match parse::metadata(body) {
            Ok((name, map)) => f(Item::Metadata(&name, &map)),
            Err(e) => end.damaged.push((record_at, e.0)),
        },
        op::ATTACHMENT => match parse::attachment(body) {
            Ok((name, media, data)) => f(Item::Attachment(&name, &media, data)),
            Err(e) => end.damaged.push((record_at, e.0)),
        },
        op::SCHEMA | op::CHANNEL | op::MESSAGE => {
            if let Err(e) = one(opcode, body, f) {
                end.damaged.push((record_at, e.0));
            }
        }
        op::HEADER
        | op::MESSAGE_INDEX
        | op::CHUNK_INDEX
        | op::ATTACHMENT_INDEX
        | op::STATISTICS
        | op::METADATA_INDEX
        | op::SUMMARY_OFFSET => {}
        _ => end.unknown.push(record_at),
    }
    false
}

/// The records of a decompressed chunk. A chunk is all or nothing: its records are checked
/// before any is handed on.
fn inner(mut plain: &[u8], f: &mut impl FnMut(Item<'_>)) -> Result<(), parse::BadRecord> {
    let mut records = Vec::new();
    while !plain.is_empty() {
        let (opcode, body, rest) = parse::split_record(plain)?;
        plain = rest;
        match opcode {
            op::SCHEMA => {
                parse::schema(body)?;
            }
            op::CHANNEL => {
                parse::channel(body)?;
            }
            op::MESSAGE => {
                parse::message(body)?;
            }
            other => {
                return Err(parse::BadRecord(format!(
                    "a record with opcode {other:#04x} inside a chunk"
                )));
            }
        }
        records.push((opcode, body));
    }
    for (opcode, body) in records {
        one(opcode, body, f)?;
    }
    Ok(())
}

/// Hands on one schema, channel or message record.
fn one(opcode: u8, body: &[u8], f: &mut impl FnMut(Item<'_>)) -> Result<(), parse::BadRecord> {
    match opcode {
        op::SCHEMA => {
            let (id, name, encoding, data) = parse::schema(body)?;
            f(Item::Schema(id, &name, &encoding, data));
        }
        op::CHANNEL => f(Item::Channel(&parse::channel(body)?)),
        _ => {
            let (head, data) = parse::message(body)?;
            f(Item::Message {
                channel: head.channel_id,
                sequence: head.sequence,
                log_time: head.log_time,
                publish_time: head.publish_time,
                data,
            });
        }
    }
    Ok(())
}
