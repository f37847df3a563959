//! The metadata records and attachments of a file, read through its index: the run metadata
//! ([`RUN_METADATA_NAME`]), any other metadata record by name, and the scenario
//! ([`SCENARIO_ATTACHMENT`]).

use std::os::unix::fs::FileExt;
use std::path::Path;

use mcap::records::op;

use super::error::ReadError;
use super::run_file::RunFile;
use crate::parse::{self, MAX_RECORD_BYTES, RECORD_PREFIX};
use crate::{RUN_METADATA_NAME, RunMetadata, SCENARIO_ATTACHMENT};

impl RunFile {
    /// Reads the record at `offset` of at most `length` bytes (opcode and length included), as
    /// an index says, and checks its opcode.
    fn record_at(
        &self,
        offset: u64,
        length: u64,
        opcode: u8,
        what: &str,
    ) -> Result<Vec<u8>, ReadError> {
        let record_error = |reason: String| ReadError::Record {
            path: self.path.clone(),
            what: what.to_owned(),
            offset,
            reason,
        };
        if !(RECORD_PREFIX..=MAX_RECORD_BYTES).contains(&length) {
            return Err(record_error(format!(
                "the index gives it {length} bytes (at most {MAX_RECORD_BYTES})"
            )));
        }
        let mut bytes = vec![0; length as usize];
        self.file
            .read_exact_at(&mut bytes, offset)
            .map_err(|source| ReadError::Io {
                path: self.path.clone(),
                what: "reading a record",
                source,
            })?;
        let (op_found, body, rest) = parse::split_record(&bytes).map_err(|e| record_error(e.0))?;
        if op_found != opcode || !rest.is_empty() {
            return Err(record_error(format!(
                "the index points at a record with opcode {op_found:#04x}, not {opcode:#04x}"
            )));
        }
        Ok(body.to_vec())
    }

    /// The first metadata record called `name`, if any.
    pub fn metadata(&self, name: &str) -> Result<Option<RunMetadata>, ReadError> {
        if let Some(m) = self.metadata.iter().find(|m| m.name == name) {
            let what = format!("metadata record `{name}`");
            let body = self.record_at(m.offset, m.length, op::METADATA, &what)?;
            let (found, map) = parse::metadata(&body).map_err(|e| ReadError::Record {
                path: self.path.clone(),
                what: what.clone(),
                offset: m.offset,
                reason: e.0,
            })?;
            if found != name {
                return Err(ReadError::Record {
                    path: self.path.clone(),
                    what,
                    offset: m.offset,
                    reason: format!("it is called `{found}`"),
                });
            }
            return Ok(Some(map));
        }
        Ok(None)
    }

    /// The run metadata ([`RUN_METADATA_NAME`]).
    pub fn run_metadata(&self) -> Result<RunMetadata, ReadError> {
        self.metadata(RUN_METADATA_NAME)?
            .ok_or_else(|| ReadError::Layout {
                path: self.path.clone(),
                what: format!("has no `{RUN_METADATA_NAME}` metadata record"),
            })
    }

    /// The attachment called `name`, if any.
    pub fn attachment(&self, name: &str) -> Result<Option<Vec<u8>>, ReadError> {
        if let Some(a) = self.attachments.iter().find(|a| a.name == name) {
            let what = format!("attachment `{name}`");
            let body = self.record_at(a.offset, a.length, op::ATTACHMENT, &what)?;
            let (_, _, data) = parse::attachment(&body).map_err(|e| ReadError::Record {
                path: self.path.clone(),
                what,
                offset: a.offset,
                reason: e.0,
            })?;
            return Ok(Some(data.to_vec()));
        }
        Ok(None)
    }

    /// The attached scenario file ([`SCENARIO_ATTACHMENT`]).
    pub fn scenario_toml(&self) -> Result<String, ReadError> {
        let layout = |what: String| ReadError::Layout {
            path: self.path.clone(),
            what,
        };
        let data = self
            .attachment(SCENARIO_ATTACHMENT)?
            .ok_or_else(|| layout(format!("has no {SCENARIO_ATTACHMENT} attachment")))?;
        String::from_utf8(data)
            .map_err(|_| layout(format!("its {SCENARIO_ATTACHMENT} is not UTF-8")))
    }
}

/// The run metadata ([`RUN_METADATA_NAME`]).
pub fn read_metadata(path: &Path) -> Result<RunMetadata, ReadError> {
    RunFile::open(path)?.run_metadata()
}

/// The first metadata record called `name`.
pub fn read_metadata_named(path: &Path, name: &str) -> Result<RunMetadata, ReadError> {
    let f = RunFile::open(path)?;
    f.metadata(name)?.ok_or_else(|| ReadError::Layout {
        path: path.to_owned(),
        what: format!("has no `{name}` metadata record"),
    })
}

/// The attachment called `name` of the file at `path` (e.g.
/// [`RIG_CALIBRATION_ATTACHMENT`](crate::RIG_CALIBRATION_ATTACHMENT)), its bytes verbatim; `None`
/// if the file has none of that name.
pub fn read_attachment(path: &Path, name: &str) -> Result<Option<Vec<u8>>, ReadError> {
    RunFile::open(path)?.attachment(name)
}

/// The scenario file attached to the file ([`SCENARIO_ATTACHMENT`]).
pub fn read_scenario(path: &Path) -> Result<String, ReadError> {
    RunFile::open(path)?.scenario_toml()
}
