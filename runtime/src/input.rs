//! Reading an input file (a scenario, a limits file, an objective, a campaign) with a bounded
//! size, for every tool alike: the size is checked before anything is read, and at most the
//! limit (plus one byte, to tell) is ever read. A huge file, a sparse one or a device that never
//! ends (`/dev/zero`) then costs no more memory than the limit, and is refused by its size.

use std::fmt;
use std::io::Read as _;
use std::path::{Path, PathBuf};

/// Largest limits, objective or campaign file accepted [bytes]: each is a few kB. (A scenario
/// has its own, `common::scenario::MAX_SCENARIO_BYTES`, of the same size.)
pub const MAX_INPUT_BYTES: usize = 1 << 20;

/// Why an input file could not be read: the file, what it is, and the problem.
#[derive(Debug)]
pub struct ReadError {
    /// What the file is, as the messages name it: `"scenario file"`, `"limits file"`, ...
    pub what: &'static str,
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub problem: ReadProblem,
}

/// What went wrong reading an input file.
#[derive(Debug)]
pub enum ReadProblem {
    /// The OS refused (missing, a directory, no permission, ...).
    Io(std::io::Error),
    /// A regular file larger than the limit, refused by its size before any byte was read.
    TooLarge {
        /// Its size [bytes].
        bytes: u64,
        /// The limit [bytes].
        limit: usize,
    },
    /// Something that is not a regular file of known size (a device, a pipe) gave more than
    /// the limit; reading stopped there.
    Endless {
        /// The limit [bytes].
        limit: usize,
    },
    /// The bytes are not UTF-8 text.
    NotText {
        /// Offset of the first byte that is not [bytes].
        at: usize,
    },
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (what, path) = (self.what, self.path.display());
        match &self.problem {
            ReadProblem::Io(e) => write!(f, "reading the {what} {path}: {e}"),
            ReadProblem::TooLarge { bytes, limit } => write!(
                f,
                "{what} {path}, is {bytes} bytes long; a {what} has at most {limit}"
            ),
            ReadProblem::Endless { limit } => write!(
                f,
                "{what} {path}, gives more than {limit} bytes (it is not a regular file: a \
                 device or a pipe?); a {what} has at most {limit}"
            ),
            ReadProblem::NotText { at } => {
                write!(f, "{what} {path}, is not UTF-8 text (byte {at})")
            }
        }
    }
}

impl std::error::Error for ReadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        // The OS error is shown in the message, not chained (it would print twice).
        None
    }
}

/// The text of the input file `path` (`what` names it in errors: `"scenario file"`), of at
/// most `limit` bytes. A regular file is refused by its size before anything is read; from
/// anything else at most `limit + 1` bytes are read.
pub fn read_text(path: &Path, what: &'static str, limit: usize) -> Result<String, ReadError> {
    let fail = |problem| ReadError {
        what,
        path: path.to_owned(),
        problem,
    };
    let file = std::fs::File::open(path).map_err(|e| fail(ReadProblem::Io(e)))?;
    let meta = file.metadata().map_err(|e| fail(ReadProblem::Io(e)))?;
    let limit64 = u64::try_from(limit).unwrap_or(u64::MAX);
    if meta.is_file() && meta.len() > limit64 {
        return Err(fail(ReadProblem::TooLarge {
            bytes: meta.len(),
            limit,
        }));
    }
    // A regular file's size is known: that much room, never more than the limit.
    let room = if meta.is_file() {
        usize::try_from(meta.len()).unwrap_or(limit).min(limit)
    } else {
        0
    };
    let mut bytes = Vec::with_capacity(room);
    file.take(limit64.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| fail(ReadProblem::Io(e)))?;
    if bytes.len() > limit {
        return Err(fail(if meta.is_file() {
            // It grew while it was read.
            ReadProblem::TooLarge {
                bytes: std::fs::metadata(path).map_or(limit64 + 1, |m| m.len()),
                limit,
            }
        } else {
            ReadProblem::Endless { limit }
        }));
    }
    String::from_utf8(bytes).map_err(|e| {
        fail(ReadProblem::NotText {
            at: e.utf8_error().valid_up_to(),
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hil-input-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_file_within_the_limit_is_read_whole() {
        let d = dir("ok");
        let p = d.join("a.toml");
        std::fs::write(&p, "seed = 7\n").unwrap();
        assert_eq!(read_text(&p, "scenario file", 9).unwrap(), "seed = 7\n");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_huge_sparse_file_is_refused_by_its_size_before_it_is_read() {
        let d = dir("sparse");
        let p = d.join("huge.toml");
        // 1 GiB, of which no block is written: reading it would take 1 GiB of memory.
        std::fs::File::create(&p).unwrap().set_len(1 << 30).unwrap();
        let e = read_text(&p, "scenario file", 1 << 20).unwrap_err();
        assert!(matches!(
            e.problem,
            ReadProblem::TooLarge {
                bytes: 1_073_741_824,
                limit: 1_048_576
            }
        ));
        assert_eq!(
            e.to_string(),
            format!(
                "scenario file {}, is 1073741824 bytes long; a scenario file has at most 1048576",
                p.display()
            )
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_device_without_end_is_read_only_up_to_the_limit() {
        let e = read_text(Path::new("/dev/zero"), "limits file", 4096).unwrap_err();
        assert!(matches!(e.problem, ReadProblem::Endless { limit: 4096 }));
        assert!(
            e.to_string()
                .starts_with("limits file /dev/zero, gives more than 4096 bytes"),
            "{e}"
        );
    }

    #[test]
    fn a_missing_file_a_directory_and_bytes_that_are_not_text_are_named() {
        let d = dir("bad");
        let missing = d.join("missing.toml");
        let e = read_text(&missing, "objective file", 100).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "reading the objective file {}: No such file or directory (os error 2)",
                missing.display()
            )
        );
        let e = read_text(&d, "objective file", 100).unwrap_err();
        assert!(e.to_string().contains("Is a directory"), "{e}");
        let p = d.join("bin.toml");
        std::fs::write(&p, b"ab\xffcd").unwrap();
        let e = read_text(&p, "campaign file", 100).unwrap_err();
        assert!(matches!(e.problem, ReadProblem::NotText { at: 2 }));
        assert!(e.to_string().ends_with("is not UTF-8 text (byte 2)"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
