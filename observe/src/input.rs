//! The error of input that breaks a rule: an option or a file's content. The `monitor` binary
//! maps it to exit code 2, as it does every other crate's input error.

/// Input that the offline commands refuse (exit code 2): an option or a file's content.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);
