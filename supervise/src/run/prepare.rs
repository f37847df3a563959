//! Before anything starts: the output directory.

use anyhow::{Context, Result, bail};
use observe::BadInput;
use record::split_files_and_tmp;
use std::path::Path;

/// Every file `monitor run` writes into its output directory.
pub const RUN_FILES: [&str; 12] = [
    "run.mcap",
    "timing.hlog",
    "report.json",
    "report.md",
    "scenario.toml",
    "plant.json",
    "controller.json",
    "plant.log",
    "controller.log",
    "rig.json",
    "rig.log",
    "rig.addr",
];

/// Looks at `dir`, touching nothing: refuses one holding another run's files (any of
/// [`RUN_FILES`], or a temporary file of one) unless `force`; the names of the files that
/// [`prepare_out_dir`] is to remove.
pub(super) fn other_runs_files(dir: &Path, force: bool) -> Result<Vec<String>> {
    if dir.exists() && !dir.is_dir() {
        bail!(BadInput(format!(
            "--out {}: is a file, not a directory",
            dir.display()
        )));
    }
    let mut found: Vec<String> = RUN_FILES
        .iter()
        .flat_map(|f| [(*f).to_owned(), format!("{f}.tmp")])
        .filter(|f| dir.join(f).exists())
        .collect();
    // The files of a split recording (`run-000.mcap`, …), and one's temporary file (a monitor
    // killed while opening it).
    found.extend(
        split_files_and_tmp(dir)
            .iter()
            .filter_map(|p| Some(p.file_name()?.to_string_lossy().into_owned())),
    );
    if !found.is_empty() && !force {
        bail!(BadInput(format!(
            "--out {} holds another run's files ({}): choose another --out, or pass --force \
             to remove them first",
            dir.display(),
            found.join(", ")
        )));
    }
    Ok(found)
}

/// Makes `dir` ready for a run, once the run may go ahead: removes `others` (another run's
/// files, found by [`other_runs_files`] with `--force`), so that none of them is left beside
/// the new ones, and creates `dir`. Other files are left alone.
pub(super) fn prepare_out_dir(dir: &Path, others: &[String]) -> Result<()> {
    for f in others {
        let p = dir.join(f);
        std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}
