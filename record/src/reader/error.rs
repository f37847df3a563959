//! [`ReadError`]: why a recording could not be read, each naming the file and what is wrong
//! with it.

use std::path::{Path, PathBuf};

/// Why a recording could not be read. Each names the file and what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read (the I/O error is its source).
    #[error("{path}: {what}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        what: &'static str,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A directory, a device, an empty or too short file.
    #[error("{path}: {what}")]
    NotARecording {
        /// The file.
        path: PathBuf,
        /// What it is instead.
        what: String,
    },
    /// No valid footer: unfinished (its writer was killed) or damaged at its end.
    #[error(
        "{path}: {what}: the file is unfinished (its writer was killed?) or damaged at its end; \
         `monitor recover {path} FIXED.mcap` rebuilds a finished file from its complete chunks"
    )]
    Unfinished {
        /// The file.
        path: PathBuf,
        /// What is missing.
        what: String,
    },
    /// The footer or summary (the index) is damaged.
    #[error(
        "{path}: the index (summary section) is damaged: {what}; `monitor recover {path} \
         FIXED.mcap` rebuilds it from the data"
    )]
    Index {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A chunk is damaged.
    #[error("{path}: chunk {index} (at byte {offset}): {what}")]
    Chunk {
        /// The file.
        path: PathBuf,
        /// Position of the chunk in the file (0 = first).
        index: usize,
        /// Its byte offset.
        offset: u64,
        /// What is wrong.
        what: String,
    },
    /// The data section's CRC does not match: bytes outside the chunks' own CRCs changed.
    #[error(
        "{path}: the data section's CRC does not match (stored {saved:#010x}, computed \
         {calculated:#010x}): some byte outside the chunks changed"
    )]
    DataCrc {
        /// The file.
        path: PathBuf,
        /// Stored in the `DataEnd` record.
        saved: u32,
        /// Computed over the data section.
        calculated: u32,
    },
    /// Not a pendulum-hil recording, or one with a channel missing or another layout.
    #[error("{path}: {what}")]
    Layout {
        /// The file.
        path: PathBuf,
        /// What does not match.
        what: String,
    },
    /// A record (metadata, attachment) is damaged.
    #[error("{path}: {what} at byte {offset}: {reason}")]
    Record {
        /// The file.
        path: PathBuf,
        /// Which record.
        what: String,
        /// Its byte offset.
        offset: u64,
        /// What is wrong.
        reason: String,
    },
}

/// An I/O error on `path` while doing `what`.
pub(super) fn io_error<'a>(
    path: &'a Path,
    what: &'static str,
) -> impl Fn(std::io::Error) -> ReadError + 'a {
    move |source| ReadError::Io {
        path: path.to_owned(),
        what,
        source,
    }
}
