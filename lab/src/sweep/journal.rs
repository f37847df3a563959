//! A campaign's directory: `campaign.json` (what the campaign is),
//! `shard.json` (which slice of it this directory runs) and `rows.jsonl`,
//! the journal: one JSON row per finished run, appended as each finishes, so
//! that Ctrl-C, SIGTERM, a crash or a lost node keeps every finished row and
//! `--resume` carries on from there. A line cut short by a kill is dropped.

use super::args::InputError;
use anyhow::{Context, Result};
use common::campaign::{Campaign, Row, Shard, Spec};
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The file names.
pub const CAMPAIGN: &str = "campaign.json";
/// See [`CAMPAIGN`].
pub const SHARD: &str = "shard.json";
/// See [`CAMPAIGN`].
pub const ROWS: &str = "rows.jsonl";

/// The journal of one directory, open for appending.
pub struct Journal {
    file: File,
    path: PathBuf,
}

/// What a campaign directory holds.
pub struct Contents {
    /// The campaign as written.
    pub spec_text: String,
    /// Its slice.
    pub shard: Shard,
    /// The rows finished, by run.
    pub rows: BTreeMap<u64, Row>,
}

fn bad(m: String) -> anyhow::Error {
    InputError(m).into()
}

/// `campaign.json`'s text for a spec.
pub fn spec_text(spec: &Spec) -> Result<String> {
    Ok(format!("{}\n", serde_json::to_string_pretty(spec)?))
}

/// Reads a campaign directory: its campaign, shard and finished rows. A last
/// line cut short (a run killed while writing) is left out; anything else
/// unreadable is an error.
pub fn read(dir: &Path) -> Result<Contents> {
    let p = dir.join(CAMPAIGN);
    // A directory without its campaign is not a sweep's: bad input (exit 2), like any input file.
    let spec_text = std::fs::read_to_string(&p).map_err(|e| {
        bad(format!(
            "reading {} (is {} a sweep directory?): {e}",
            p.display(),
            dir.display()
        ))
    })?;
    let p = dir.join(SHARD);
    let shard: Shard = serde_json::from_str(
        &std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?,
    )
    .with_context(|| format!("parsing {}", p.display()))?;
    let p = dir.join(ROWS);
    let text = match std::fs::read_to_string(&p) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(e).with_context(|| format!("reading {}", p.display())),
    };
    let mut rows = BTreeMap::new();
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    for (i, line) in lines.iter().enumerate() {
        let complete = line.ends_with('\n');
        match serde_json::from_str::<Row>(line.trim_end()) {
            Ok(r) if complete => {
                let run = r.run;
                if rows.insert(run, r).is_some() {
                    return Err(bad(format!(
                        "{}: line {}: run {run} is there twice",
                        p.display(),
                        i + 1
                    )));
                }
            }
            // The last line, cut short by a kill: that run is simply not finished.
            _ if i + 1 == lines.len() && !complete => {}
            Ok(_) | Err(_) => {
                return Err(bad(format!(
                    "{}: line {} is not a row: the journal is damaged",
                    p.display(),
                    i + 1
                )));
            }
        }
    }
    Ok(Contents {
        spec_text,
        shard,
        rows,
    })
}

/// Checks that every row belongs to `c` and `shard` as the campaign numbers it.
pub fn check_rows(c: &Campaign, shard: Shard, rows: &BTreeMap<u64, Row>, dir: &Path) -> Result<()> {
    for r in rows.values() {
        let owned = r.run < c.runs() && shard.owns(r.run);
        let id = owned.then(|| c.id(r.run));
        let consistent = id.is_some_and(|id| {
            id.point == r.point
                && c.controllers()[id.controller] == r.controller
                && c.seed(r.run) == r.seed
        });
        if !consistent {
            return Err(bad(format!(
                "{}: run {} does not belong to shard {}/{} of this campaign",
                dir.join(ROWS).display(),
                r.run,
                shard.index,
                shard.count
            )));
        }
    }
    Ok(())
}

impl Journal {
    /// Opens `dir` for campaign `c`, slice `shard`: a new directory is set
    /// up; an existing one is continued with `resume` (it must hold the same
    /// campaign and slice) and refused without. Returns the rows already finished.
    pub fn open(
        dir: &Path,
        c: &Campaign,
        shard: Shard,
        resume: bool,
    ) -> Result<(Self, BTreeMap<u64, Row>)> {
        let text = spec_text(c.spec())?;
        let rows = if dir.join(CAMPAIGN).exists() {
            if !resume {
                return Err(bad(format!(
                    "{} already holds a campaign: pass --resume to continue it, or choose another --out",
                    dir.display()
                )));
            }
            let old = read(dir)?;
            if old.spec_text != text {
                return Err(bad(format!(
                    "{} holds another campaign (its {CAMPAIGN} differs from this one's): \
                     resume it with the options that started it, or choose another --out",
                    dir.display()
                )));
            }
            if old.shard != shard {
                return Err(bad(format!(
                    "{} holds shard {}/{}, not {}/{}",
                    dir.display(),
                    old.shard.index,
                    old.shard.count,
                    shard.index,
                    shard.count
                )));
            }
            check_rows(c, shard, &old.rows, dir)?;
            old.rows
        } else {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            write(&dir.join(CAMPAIGN), &text)?;
            write(
                &dir.join(SHARD),
                &format!("{}\n", serde_json::to_string(&shard)?),
            )?;
            BTreeMap::new()
        };
        let path = dir.join(ROWS);
        // Rewrite what was read, so that a line cut short is gone before appending.
        let mut clean = String::new();
        for r in rows.values() {
            clean.push_str(&serde_json::to_string(r)?);
            clean.push('\n');
        }
        write(&path, &clean)?;
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok((Self { file, path }, rows))
    }

    /// Appends one finished row (one write of one line).
    pub fn append(&mut self, r: &Row) -> Result<()> {
        let mut line = serde_json::to_string(r)?;
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .with_context(|| format!("appending to {}", self.path.display()))
    }

    /// Rewrites the journal in run order (once the slice is complete), so
    /// that it too is the same file however the campaign was run.
    pub fn finish(self, rows: &BTreeMap<u64, Row>) -> Result<()> {
        self.file
            .sync_all()
            .with_context(|| format!("syncing {}", self.path.display()))?;
        drop(self.file);
        let mut text = String::new();
        for r in rows.values() {
            text.push_str(&serde_json::to_string(r)?);
            text.push('\n');
        }
        write(&self.path, &text)
    }
}

/// Writes a file whole: to a temporary name first, then renamed over.
pub fn write(path: &Path, text: &str) -> Result<()> {
    write_bytes(path, text.as_bytes())
}

/// [`write`] for bytes.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = runtime::tmp_path(path);
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}
