//! The head of a file: opened and checked to be an MCAP file (a regular, non-empty file that
//! starts with [`MAGIC`]), and the writer its header record names.

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::Path;

use mcap::records::op;

use super::error::{ReadError, io_error};
use crate::parse::{self, MAX_RECORD_BYTES, RECORD_PREFIX};

/// The MCAP magic, at both ends of a file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// The little-endian `u64` of the first 8 bytes of `b`.
pub(super) fn le64(b: &[u8]) -> u64 {
    let mut raw = [0; 8];
    raw.copy_from_slice(&b[..8]);
    u64::from_le_bytes(raw)
}

/// The `library` string of the header record just after the magic (bounded by `data_end`);
/// `None` if there is none or it does not parse (a damaged header: the data section's CRC, if
/// the file has one, tells when its records are read).
pub(super) fn header_library(file: &File, data_end: u64) -> Option<String> {
    let mut prefix = [0; RECORD_PREFIX as usize];
    file.read_exact_at(&mut prefix, 8).ok()?;
    let len = le64(&prefix[1..]);
    if prefix[0] != op::HEADER || len > MAX_RECORD_BYTES || 8 + RECORD_PREFIX + len > data_end {
        return None;
    }
    let mut body = vec![0; usize::try_from(len).ok()?];
    file.read_exact_at(&mut body, 8 + RECORD_PREFIX).ok()?;
    let mut b = parse::Bytes::new(&body, "header");
    let _profile = b.string().ok()?;
    let library = b.string().ok()?;
    b.is_empty().then_some(library)
}

/// Opens `path` and checks that it is a regular, non-empty file starting with the MCAP magic;
/// returns it and its length.
pub(crate) fn open_mcap(path: &Path) -> Result<(File, u64), ReadError> {
    let not = |what: String| ReadError::NotARecording {
        path: path.to_owned(),
        what,
    };
    let file = File::open(path).map_err(io_error(path, "opening"))?;
    let meta = file
        .metadata()
        .map_err(io_error(path, "reading its size"))?;
    if meta.is_dir() {
        return Err(not("is a directory, not an MCAP file".into()));
    }
    if !meta.is_file() {
        return Err(not("is not a regular file".into()));
    }
    let len = meta.len();
    if len == 0 {
        return Err(not("is empty".into()));
    }
    if len < 8 {
        return Err(not(format!("has {len} bytes, fewer than an MCAP magic")));
    }
    let mut magic = [0; 8];
    file.read_exact_at(&mut magic, 0)
        .map_err(io_error(path, "reading the magic"))?;
    if &magic != MAGIC {
        return Err(not(format!(
            "is not an MCAP file (it starts with {magic:02x?}, not the MCAP magic)"
        )));
    }
    Ok((file, len))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RunFile;
    use crate::test_data::recording;

    #[test]
    fn damaged_and_foreign_files_are_clear_errors() {
        let (dir, path, _) = recording("reader-bad", 200);
        let bytes = std::fs::read(&path).unwrap();
        let write = |name: &str, b: &[u8]| {
            let p = dir.join(name);
            std::fs::write(&p, b).unwrap();
            p
        };
        let msg = |p: &Path| RunFile::open(p).unwrap_err().to_string();
        assert!(msg(&dir).contains("is a directory"));
        assert!(msg(&write("empty.mcap", b"")).contains("is empty"));
        assert!(msg(&write("short.mcap", b"\x89MC")).contains("fewer than an MCAP magic"));
        let random: Vec<u8> = (0..5000_u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        assert!(msg(&write("random.mcap", &random)).contains("is not an MCAP file"));
        let mut magic = bytes.clone();
        magic[0] ^= 1;
        assert!(msg(&write("magic.mcap", &magic)).contains("is not an MCAP file"));
        // Cut short: no footer.
        let half = write("half.mcap", &bytes[..bytes.len() / 2]);
        let e = msg(&half);
        assert!(
            e.contains("unfinished") && e.contains("monitor recover"),
            "{e}"
        );
        assert!(msg(&dir.join("missing.mcap")).contains("opening"));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
