//! The end of a file: its footer, checked, the summary section it points at, checked against
//! the summary's CRC, and the `DataEnd` record before it, which holds the data section's CRC.

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::Path;

use mcap::records::op;

use super::error::{ReadError, io_error};
use super::head::{MAGIC, le64};

/// Footer record (opcode, length, 20-byte body) and the end magic [bytes].
const FOOTER_AND_MAGIC: u64 = 9 + 20 + 8;

/// The `DataEnd` record (opcode, length, CRC) [bytes].
const DATA_END_LEN: u64 = 9 + 4;

/// The largest summary accepted [bytes]: an hour at 1 kHz has about 300 KiB.
pub const MAX_SUMMARY_BYTES: u64 = 256 << 20;

/// The footer, checked.
pub(super) struct Footer {
    /// Its bytes (record and end magic).
    bytes: [u8; FOOTER_AND_MAGIC as usize],
    /// Where it starts.
    at: u64,
    pub(super) summary_start: u64,
    summary_crc: u32,
}

impl Footer {
    pub(super) fn read(file: &File, len: u64, path: &Path) -> Result<Self, ReadError> {
        let unfinished = |what: &str| ReadError::Unfinished {
            path: path.to_owned(),
            what: what.to_owned(),
        };
        let index = |what: String| ReadError::Index {
            path: path.to_owned(),
            what,
        };
        if len < 8 + FOOTER_AND_MAGIC {
            return Err(unfinished("too short for a footer"));
        }
        let at = len - FOOTER_AND_MAGIC;
        let mut bytes = [0; FOOTER_AND_MAGIC as usize];
        file.read_exact_at(&mut bytes, at)
            .map_err(io_error(path, "reading the footer"))?;
        if &bytes[29..] != MAGIC {
            return Err(unfinished("no MCAP magic at the end"));
        }
        if bytes[0] != op::FOOTER || le64(&bytes[1..]) != 20 {
            return Err(index(format!(
                "the footer record is malformed (opcode {:#04x}, length {}; a footer has \
                 opcode 0x02 and length 20)",
                bytes[0],
                le64(&bytes[1..])
            )));
        }
        let summary_start = le64(&bytes[9..]);
        let summary_offset_start = le64(&bytes[17..]);
        let summary_crc = u32::from_le_bytes([bytes[25], bytes[26], bytes[27], bytes[28]]);
        if summary_start == 0 {
            return Err(index("the file has no summary section".into()));
        }
        if summary_start < 8 + DATA_END_LEN || summary_start > at {
            return Err(index(format!(
                "the footer puts the summary at byte {summary_start}, outside the file's \
                 {at} bytes before its footer"
            )));
        }
        if summary_offset_start != 0 && !(summary_start..=at).contains(&summary_offset_start) {
            return Err(index(format!(
                "the footer puts the summary offsets at byte {summary_offset_start}, outside \
                 the summary"
            )));
        }
        if summary_crc == 0 {
            return Err(index(
                "the footer has no summary CRC (every pendulum-hil file has one), so nothing \
                 vouches for its index"
                    .into(),
            ));
        }
        Ok(Self {
            bytes,
            at,
            summary_start,
            summary_crc,
        })
    }

    /// The summary section's bytes, checked against the CRC in the footer.
    pub(super) fn summary(&self, file: &File, path: &Path) -> Result<Vec<u8>, ReadError> {
        let index = |what: String| ReadError::Index {
            path: path.to_owned(),
            what,
        };
        let len = self.at - self.summary_start;
        if len > MAX_SUMMARY_BYTES {
            return Err(index(format!(
                "a summary of {len} bytes, above the {MAX_SUMMARY_BYTES}-byte limit"
            )));
        }
        let mut summary = vec![0; len as usize];
        file.read_exact_at(&mut summary, self.summary_start)
            .map_err(io_error(path, "reading the summary"))?;
        // The CRC covers the summary and the footer up to its CRC field.
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&summary);
        hasher.update(&self.bytes[..25]);
        let calculated = hasher.finalize();
        if calculated != self.summary_crc {
            return Err(index(format!(
                "its CRC does not match (stored {:#010x}, computed {calculated:#010x})",
                self.summary_crc
            )));
        }
        Ok(summary)
    }

    /// The `DataEnd` record just before the summary: where it starts (the end of the data
    /// section's other records) and the data section's CRC it holds.
    pub(super) fn data_end(&self, file: &File, path: &Path) -> Result<(u64, u32), ReadError> {
        let index = |what: String| ReadError::Index {
            path: path.to_owned(),
            what,
        };
        let data_end = self.summary_start - DATA_END_LEN;
        let mut de = [0; DATA_END_LEN as usize];
        file.read_exact_at(&mut de, data_end)
            .map_err(io_error(path, "reading the end of the data section"))?;
        if de[0] != op::DATA_END || le64(&de[1..]) != 4 {
            return Err(index(format!(
                "no DataEnd record before the summary (opcode {:#04x}, length {})",
                de[0],
                le64(&de[1..])
            )));
        }
        Ok((
            data_end,
            u32::from_le_bytes([de[9], de[10], de[11], de[12]]),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{flipped, recording};
    use crate::{RunFile, read_counts};

    #[test]
    fn a_flipped_bit_in_the_footer_length_is_an_error_not_an_abort() {
        // Measured before this reader: bit 52 of the footer's length made mcap's linear reader
        // allocate 4.5 PB and abort the process.
        let (dir, path, _) = recording("reader-footer", 100);
        let len = std::fs::metadata(&path).unwrap().len();
        let bad = flipped(&path, len - FOOTER_AND_MAGIC + 1 + 6, 4, "footer.mcap");
        let err = RunFile::open(&bad).unwrap_err();
        assert!(matches!(err, ReadError::Index { .. }), "{err}");
        assert!(
            err.to_string().contains("footer record is malformed"),
            "{err}"
        );
        assert!(read_counts(&bad).is_err());
        // The footer's summary offset and CRC fields too.
        for at in [9, 17, 25] {
            let bad = flipped(&path, len - FOOTER_AND_MAGIC + at, 1, "footer2.mcap");
            assert!(RunFile::open(&bad).is_err(), "footer byte {at}");
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
