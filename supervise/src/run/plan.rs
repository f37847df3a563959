//! What a run is to do, decided from its options before anything is touched.

use anyhow::{Context, Result, bail};
use observe::BadInput;
use std::path::{Path, PathBuf};

pub(super) fn bin_path(dir: Option<&Path>, name: &str) -> Result<PathBuf> {
    let dir = match dir {
        Some(d) => d.to_path_buf(),
        None => std::env::current_exe()
            .context("locating the monitor binary")?
            .parent()
            .map(Path::to_path_buf)
            .context("the monitor binary has no directory")?,
    };
    let p = dir.join(name);
    if !p.exists() {
        // Nothing is started: bad input (exit 2), as a missing scenario file is.
        bail!(BadInput(format!(
            "{} not found: build every binary first (`cargo build --release --workspace`), or \
             pass --bin-dir",
            p.display()
        )));
    }
    Ok(p)
}
