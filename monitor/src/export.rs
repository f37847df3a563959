//! `monitor export RUN.mcap --csv DIR`: one CSV file per channel (`measurement.csv`,
//! `truth.csv`, `command.csv`, `telemetry.csv`, `events.csv`), for pandas or MATLAB.
//!
//! The header row names each column and its unit, `name [unit]` (`t_ns [ns]`, `x[0] [rad]`,
//! `u_applied [N]`; counts and flags have none). The first column is the monitor's receive
//! time, `log_time_ns [ns]`; the others are the payload's fields in wire order, arrays expanded
//! (`x[0]`..`x[3]`), named as Foxglove's message paths are. Floats are written in the shortest
//! form that reads back to the same bits (`0.1`, `1e-300`; `NaN`, `inf` and `-inf` as such); the
//! events' text is quoted where it needs to be.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::analysis::Window;
use crate::analyze::WindowArgs;
use crate::record::{Record, RunFile, Topic, Value};

/// Options of `monitor export`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The recording (`run.mcap`).
    pub file: PathBuf,
    /// The directory to write the CSV files into (created if needed).
    #[arg(long, value_name = "DIR")]
    pub csv: PathBuf,
    /// The window of plant time.
    #[command(flatten)]
    pub window: WindowArgs,
}

/// One file written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    /// Its path.
    pub path: PathBuf,
    /// Data rows (the header not counted).
    pub rows: u64,
}

/// Writes the CSV files; returns them in topic order.
pub fn run(a: &ExportArgs) -> Result<Vec<Written>> {
    let w = a.window.window()?;
    let file = RunFile::open(&a.file)?;
    export(&file, &a.csv, w)
}

/// Writes one CSV per topic of `file` into `dir`, for the records in window `w`.
pub fn export(file: &RunFile, dir: &Path, w: Window) -> Result<Vec<Written>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut writers = Vec::new();
    for topic in Topic::ALL {
        let path = dir.join(format!("{}.csv", topic.stem()));
        let out = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut csv = csv::Writer::from_writer(BufWriter::with_capacity(1 << 18, out));
        let columns = topic.columns();
        let header = std::iter::once("log_time_ns [ns]".to_owned())
            .chain(columns.iter().map(crate::record::Column::header));
        csv.write_record(header)
            .with_context(|| format!("writing {}", path.display()))?;
        writers.push((csv, Written { path, rows: 0 }));
    }
    let (from, to) = w.bounds_ns();
    let mut error: Option<anyhow::Error> = None;
    let mut cell = Vec::with_capacity(32);
    file.for_each(|r| {
        if error.is_some() || r.t_ns() < from || r.t_ns() > to {
            return;
        }
        let (csv, written) = &mut writers[r.topic().index()];
        if let Err(e) = write_row(csv, r, &mut cell) {
            error =
                Some(anyhow::Error::new(e).context(format!("writing {}", written.path.display())));
        }
        written.rows += 1;
    })?;
    if let Some(e) = error {
        return Err(e);
    }
    let mut out = Vec::new();
    for (mut csv, written) in writers {
        csv.flush()
            .with_context(|| format!("writing {}", written.path.display()))?;
        out.push(written);
    }
    Ok(out)
}

/// Writes one row: the receive time, then every column of the payload.
fn write_row(
    csv: &mut csv::Writer<BufWriter<File>>,
    r: &Record,
    cell: &mut Vec<u8>,
) -> csv::Result<()> {
    use std::io::Write as _;
    let mut result = Ok(());
    let mut field = |v: Value<'_>| {
        if result.is_err() {
            return;
        }
        cell.clear();
        // Writing to a Vec cannot fail.
        let _ = match v {
            Value::U64(n) => write!(cell, "{n}"),
            Value::F64(x) => write!(cell, "{x:?}"),
            Value::Str(s) => cell.write_all(s.as_bytes()),
        };
        result = csv.write_field(&cell);
    };
    field(Value::U64(r.log_time_ns()));
    r.visit(&mut field);
    result?;
    csv.write_record(None::<&[u8]>)
}
