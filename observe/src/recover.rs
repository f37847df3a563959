//! `monitor recover BROKEN.mcap FIXED.mcap`: a recording whose writer was killed (no footer,
//! a torn last chunk) or whose index is damaged, rebuilt into a finished, indexed file with every
//! complete chunk.
//!
//! The broken file is scanned from its start and rebuilt ([`record::rebuild`]): every
//! schema, channel, metadata record, attachment and every message of every complete,
//! CRC-checked chunk is written, as it was, to a new file, which is then finished with its
//! summary and indexes. A damaged chunk in the middle is skipped and
//! reported; the scan stops at the first record it cannot frame (the torn end).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::BadInput;
use record::{RebuildStats, rebuild};

/// Options of `monitor recover`.
#[derive(Debug, clap::Args)]
pub struct RecoverArgs {
    /// The damaged or unfinished recording.
    pub broken: PathBuf,
    /// The file to write (it must not exist).
    pub fixed: PathBuf,
    /// Print what was kept as JSON on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// What `monitor recover` did.
#[derive(Debug, Clone, Serialize)]
pub struct Recovery {
    /// The file read.
    pub broken: PathBuf,
    /// The file written.
    pub fixed: PathBuf,
    /// What was written.
    pub kept: RebuildStats,
    /// Bytes of the broken file that were complete records.
    pub clean_bytes: u64,
    /// Its length.
    pub file_bytes: u64,
    /// Complete chunks read.
    pub chunks: u64,
    /// Whether the broken file's data section ended properly (nothing was torn).
    pub was_finished: bool,
    /// Why the scan stopped early, if it did.
    pub stopped: Option<String>,
    /// Chunks and records skipped as damaged: byte offset and why.
    pub damaged: Vec<(u64, String)>,
}

impl Recovery {
    /// A human summary.
    pub fn summary(&self) -> String {
        let per_topic: Vec<String> = self
            .kept
            .messages
            .iter()
            .map(|(t, n)| format!("{t} {n}"))
            .collect();
        let n = |count: u64, one: &str, many: &str| {
            format!("{count} {}", if count == 1 { one } else { many })
        };
        let mut o = format!(
            "kept {} ({}) from {}, {} and {}: {} of {} bytes of {} were complete\nwrote {} ({} \
             bytes)\n",
            n(self.kept.total_messages(), "message", "messages"),
            per_topic.join(", "),
            n(self.chunks, "complete chunk", "complete chunks"),
            n(self.kept.metadata, "metadata record", "metadata records"),
            n(self.kept.attachments, "attachment", "attachments"),
            self.clean_bytes,
            self.file_bytes,
            self.broken.display(),
            self.fixed.display(),
            self.kept.bytes
        );
        match &self.stopped {
            Some(why) => {
                let _ = writeln!(
                    o,
                    "dropped the last {} bytes: {why}",
                    self.file_bytes - self.clean_bytes
                );
            }
            None if self.was_finished => o.push_str("the file's data section was complete\n"),
            None => {}
        }
        for (at, why) in &self.damaged {
            let _ = writeln!(o, "skipped a damaged record at byte {at}: {why}");
        }
        if self.kept.orphans > 0 {
            let _ = writeln!(
                o,
                "skipped {} messages on channels never declared before them",
                self.kept.orphans
            );
        }
        o
    }
}

/// Runs `monitor recover`.
pub fn run(a: &RecoverArgs) -> Result<Recovery> {
    if same_file(&a.broken, &a.fixed) {
        bail!(BadInput(format!(
            "{} is the file to recover: write the recovered file elsewhere",
            a.fixed.display()
        )));
    }
    if a.fixed.exists() {
        bail!(BadInput(format!(
            "{} exists: remove it or name another file",
            a.fixed.display()
        )));
    }
    let (kept, end) = rebuild(&a.broken, &a.fixed)?;
    Ok(Recovery {
        broken: a.broken.clone(),
        fixed: a.fixed.clone(),
        kept,
        clean_bytes: end.clean_bytes,
        file_bytes: end.file_bytes,
        chunks: end.chunks,
        was_finished: end.finished,
        stopped: end.stopped,
        damaged: end.damaged,
    })
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// `Recovery` as JSON.
pub fn json(r: &Recovery) -> Result<String> {
    serde_json::to_string_pretty(r).context("writing JSON")
}
