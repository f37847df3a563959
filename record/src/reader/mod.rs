//! Reading a finished recording back: [`RunFile`], a reader that no damaged file can crash or
//! fool. One idea per file:
//!
//! | file | what |
//! |---|---|
//! | `run_file` | [`RunFile`]: a file opened, every part of it checked, and what its index says |
//! | `head` | the file opened and checked to be MCAP ([`MAGIC`]); its header's writer |
//! | `footer` | the footer, the summary checked against its CRC, the `DataEnd` record |
//! | `index` | the summary's records, and every place in them bounded (chunks, metadata) |
//! | `channels` | [`ChannelInfo`]: the channels checked against this build's topics and schemas |
//! | `parallel` | [`RunFile::for_each_with`]: the chunks decoded on worker threads, in file order |
//! | `check` | [`Counts`]; the data section's CRC and the counts checked after a read |
//! | `metadata` | metadata records and attachments, read through the index |
//! | `error` | [`ReadError`] |
//!
//! Opening a file reads its footer and summary (the index), and checks them:
//! * the magic at both ends, and a footer of the one valid shape;
//! * the summary's CRC (pendulum-hil files always carry one; a file without it is refused, since
//!   nothing could then vouch for its index), then every record of the summary;
//! * the chunk index: chunks inside the data section, in order, not overlapping, each below
//!   [`MAX_CHUNK_BYTES`](crate::MAX_CHUNK_BYTES);
//! * the five channels of a pendulum-hil recording, each with the schema this build writes (or
//!   the earlier `RunEvent` layout, see [`codec`](super::codec)); a file of another program is
//!   an error that lists what it has.
//!
//! Reading its records ([`RunFile::for_each`]) then decodes the chunks on every core, in
//! parallel, and hands the records to the caller in file order. Each chunk's CRC is checked
//! (an error names the chunk), every length is bounded before anything is allocated
//! ([`parse`](super::parse)), and the CRC of the whole data section (stored in its `DataEnd`
//! record) is computed from the pieces the workers read, so a flipped bit anywhere in the file,
//! inside a chunk or between chunks, is an error. The counts it returns are those of the
//! messages actually decoded, and they must agree with the summary's statistics.
//!
//! A file cut short (no footer: the writer was killed) is refused with a pointer to
//! `monitor recover`, which scans it linearly ([`scan`](super::scan)).

mod channels;
mod check;
mod error;
mod footer;
mod head;
mod index;
mod metadata;
mod parallel;
mod run_file;

pub use channels::ChannelInfo;
pub use check::Counts;
pub use error::ReadError;
pub use footer::MAX_SUMMARY_BYTES;
pub use head::MAGIC;
pub(crate) use head::open_mcap;
pub use metadata::{read_attachment, read_metadata, read_metadata_named, read_scenario};
pub use parallel::{read_counts, read_records};
pub use run_file::RunFile;
