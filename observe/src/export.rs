//! `monitor export RUN.mcap --csv DIR`: one CSV file per channel (`measurement.csv`,
//! `truth.csv`, `command.csv`, `telemetry.csv`, `events.csv`), for pandas or MATLAB.
//!
//! The header row names each column and its unit, `name [unit]` (`t_ns [ns]`, `x[0] [rad]`,
//! `u_applied [N]`; counts, flags and names have none). The first column is the monitor's
//! receive time, `log_time_ns [ns]`; the others are the payload's fields in wire order, arrays
//! expanded (`x[0]`..`x[3]`), named as Foxglove's message paths are, without the payloads'
//! padding fields (`pad`, always 0). The events name what the report names:
//! [`EVENT_COLUMNS`]. Floats are written in the shortest form that reads back to the same bits
//! (`0.1`, `1e-300`; `NaN`, `inf` and `-inf` as such); the events' text is quoted where it needs
//! to be.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use link::RunEvent;
use link::protocol::trip_of;

use crate::analysis::Window;
use crate::analysis::events::{kind_name, sender_name};
use crate::analyze::WindowArgs;
use record::{Column, Record, RunFile, Topic, Value};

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

/// The columns of `events.csv` after `log_time_ns [ns]`: the event's fields, with its kind and
/// sender by the names the report gives them (`trip`, `plant`; `kind 42`, `code 9` for ones
/// this build does not know) beside their numbers, and a trip's rule (`watchdog`; empty for
/// any other event).
pub const EVENT_COLUMNS: [&str; 10] = [
    "seq",
    "t_ns [ns]",
    "stamp_ns [ns]",
    "kind",
    "kind_code",
    "sender",
    "sender_code",
    "value",
    "trip_rule",
    "text",
];

/// Whether a payload column is padding (a `_pad` field, which the codec names `pad`): always
/// 0, and left out of every CSV.
fn is_padding(c: &Column) -> bool {
    c.name == "pad"
}

/// What goes into one topic's CSV.
struct Layout {
    /// The header cells.
    header: Vec<String>,
    /// For each value a record's `visit` gives, whether it is a column (not padding).
    keep: Vec<bool>,
}

impl Layout {
    fn of(topic: Topic) -> Self {
        let columns = topic.columns();
        let fields: Vec<String> = match topic {
            Topic::Events => EVENT_COLUMNS.iter().map(|c| (*c).to_owned()).collect(),
            _ => columns
                .iter()
                .filter(|c| !is_padding(c))
                .map(Column::header)
                .collect(),
        };
        Self {
            header: std::iter::once("log_time_ns [ns]".to_owned())
                .chain(fields)
                .collect(),
            keep: columns.iter().map(|c| !is_padding(c)).collect(),
        }
    }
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
        let layout = Layout::of(topic);
        csv.write_record(&layout.header)
            .with_context(|| format!("writing {}", path.display()))?;
        writers.push((csv, layout, Written { path, rows: 0 }));
    }
    let (from, to) = w.bounds_ns();
    let mut error: Option<anyhow::Error> = None;
    let mut cell = Vec::with_capacity(32);
    file.for_each(|r| {
        if error.is_some() || r.t_ns() < from || r.t_ns() > to {
            return;
        }
        let (csv, layout, written) = &mut writers[r.topic().index()];
        if let Err(e) = write_row(csv, r, &layout.keep, &mut cell) {
            error =
                Some(anyhow::Error::new(e).context(format!("writing {}", written.path.display())));
        }
        written.rows += 1;
    })?;
    if let Some(e) = error {
        return Err(e);
    }
    let mut out = Vec::new();
    for (mut csv, _, written) in writers {
        csv.flush()
            .with_context(|| format!("writing {}", written.path.display()))?;
        out.push(written);
    }
    Ok(out)
}

/// Calls `f` with each cell of an event's row after its receive time, in [`EVENT_COLUMNS`]
/// order.
fn visit_event(e: &RunEvent, f: &mut dyn FnMut(Value<'_>)) {
    let kind = kind_name(e.kind);
    let sender = sender_name(e.code);
    let rule = trip_of(e).map(|(rule, ..)| rule.name());
    f(Value::U64(e.seq));
    f(Value::U64(e.t_ns));
    f(Value::U64(e.stamp_ns));
    f(Value::Str(&kind));
    f(Value::U64(u64::from(e.kind)));
    f(Value::Str(&sender));
    f(Value::U64(u64::from(e.code)));
    f(Value::U64(e.value));
    f(Value::Str(rule.unwrap_or("")));
    f(Value::Str(e.text_str()));
}

/// Writes one row: the receive time, then every column of the payload that `keep` keeps (an
/// event's as [`visit_event`] gives them).
fn write_row(
    csv: &mut csv::Writer<BufWriter<File>>,
    r: &Record,
    keep: &[bool],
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
            Value::I64(n) => write!(cell, "{n}"),
            Value::F64(x) => write!(cell, "{x:?}"),
            Value::Str(s) => cell.write_all(s.as_bytes()),
        };
        result = csv.write_field(&cell);
    };
    field(Value::U64(r.log_time_ns()));
    if let Record::Event(e, _) = r {
        visit_event(e, &mut field);
    } else {
        let mut i = 0;
        r.visit(&mut |v| {
            if keep.get(i).copied().unwrap_or(true) {
                field(v);
            }
            i += 1;
        });
    }
    result?;
    csv.write_record(None::<&[u8]>)
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::protocol::Sender;
    use link::{ForceCommand, PlantTruth, RunEventKind, Telemetry};
    use record::{Recorder, RunMetadata, WhenFull};

    /// Exports a recording of one command, one telemetry sample, one truth with a rig's counts,
    /// a trip event of the plant and an event of a kind and sender this build does not know;
    /// returns each CSV's rows.
    fn exported(name: &str) -> Vec<(Topic, Vec<csv::StringRecord>)> {
        let dir =
            std::env::temp_dir().join(format!("monitor-export-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let meta = RunMetadata::from([("clock".to_owned(), "lockstep".to_owned())]);
        let mut rec = Recorder::create(&path, meta, "", WhenFull::Wait).unwrap();
        let command = ForceCommand {
            u: 1.5,
            _pad: 0,
            ..ForceCommand::default()
        };
        assert!(rec.push(Record::Command(command, 10)));
        assert!(rec.push(Record::Telemetry(
            Telemetry {
                exec_ns: 7,
                ..Telemetry::default()
            },
            11
        )));
        let mut trip = RunEvent::new(
            RunEventKind::Trip,
            "watchdog at tick 4099: no fresh command",
        );
        trip.code = Sender::Plant.code();
        trip.value = 4099;
        assert!(rec.push(Record::Event(trip, 12)));
        let truth = PlantTruth {
            seq: 3,
            flags: PlantTruth::RAW,
            raw_counts: [-2048, 512, 77, -9],
            raw_actuator: -1200,
            raw_rig_us: 4_000_000_123,
            raw_valid: 0b0111,
            ..PlantTruth::default()
        };
        assert!(rec.push(Record::Truth(truth, 14)));
        let mut unknown = RunEvent::new(RunEventKind::Fault, "from a later build");
        unknown.kind = 42;
        unknown.code = 9;
        assert!(rec.push(Record::Event(unknown, 13)));
        rec.finish().unwrap();
        let written = export(&RunFile::open(&path).unwrap(), &dir, Window::default()).unwrap();
        let out = Topic::ALL
            .iter()
            .zip(&written)
            .map(|(t, w)| {
                let rows = csv::ReaderBuilder::new()
                    .has_headers(false)
                    .from_path(&w.path)
                    .unwrap()
                    .records()
                    .map(Result::unwrap)
                    .collect();
                (*t, rows)
            })
            .collect();
        std::fs::remove_dir_all(&dir).unwrap();
        out
    }

    #[test]
    fn no_csv_has_a_padding_column_and_every_row_fills_its_header() {
        let files = exported("padding");
        for (topic, rows) in &files {
            let header = &rows[0];
            assert!(!header.iter().any(|c| c == "pad"), "{topic:?}: {header:?}");
            for r in &rows[1..] {
                assert_eq!(r.len(), header.len(), "{topic:?}: {r:?}");
            }
        }
        // The command's columns, its padding left out: 1 + 8 of its 9 fields.
        let (_, command) = &files[Topic::Command.index()];
        assert_eq!(
            command[0].iter().collect::<Vec<_>>(),
            [
                "log_time_ns [ns]",
                "seq",
                "answers_seq",
                "t_ns [ns]",
                "u [N]",
                "u_unsat [N]",
                "recv_stamp_ns [ns]",
                "send_stamp_ns [ns]",
                "flags"
            ]
        );
        assert_eq!(&command[1][4], "1.5");
        // The telemetry's last column is exec_ns, after guard_active: the pad between them
        // is gone, not its neighbour.
        let (_, telemetry) = &files[Topic::Telemetry.index()];
        let h: Vec<&str> = telemetry[0].iter().collect();
        assert_eq!(&h[h.len() - 2..], ["guard_active", "exec_ns [ns]"]);
        assert_eq!(&telemetry[1][h.len() - 1], "7");
    }

    #[test]
    fn events_name_their_kind_sender_and_trip_rule_beside_the_numbers() {
        let files = exported("events");
        let (_, events) = &files[Topic::Events.index()];
        let header: Vec<&str> = events[0].iter().collect();
        assert_eq!(header[0], "log_time_ns [ns]");
        assert_eq!(&header[1..], EVENT_COLUMNS);
        let row = |i: usize| -> Vec<&str> { events[i].iter().collect() };
        assert_eq!(
            row(1),
            [
                "12",
                "0",
                "0",
                "0",
                "trip",
                "6",
                "plant",
                "1",
                "4099",
                "watchdog",
                "watchdog at tick 4099: no fresh command"
            ]
        );
        // Unknown to this build: named as the report names them, by number.
        assert_eq!(&row(2)[4..10], ["kind 42", "42", "code 9", "9", "0", ""]);
    }

    #[test]
    fn a_truths_raw_counts_are_signed_columns_of_truth_csv() {
        let files = exported("raw");
        let (_, truth) = &files[Topic::Truth.index()];
        let header: Vec<&str> = truth[0].iter().collect();
        let row: Vec<&str> = truth[1].iter().collect();
        let at = |name: &str| {
            let i = header.iter().position(|h| *h == name);
            row[i.unwrap_or_else(|| panic!("no column {name} in {header:?}"))]
        };
        assert_eq!(at("flags"), "8");
        assert_eq!(at("raw_counts[0] [counts]"), "-2048");
        assert_eq!(at("raw_counts[1] [counts/s]"), "512");
        assert_eq!(at("raw_counts[2] [counts]"), "77");
        assert_eq!(at("raw_counts[3] [counts/s]"), "-9");
        assert_eq!(at("raw_actuator"), "-1200");
        assert_eq!(at("raw_rig_us [us]"), "4000000123");
        assert_eq!(at("raw_valid"), "7");
        // The counts close the row: the padding after them is left out.
        assert_eq!(header.last(), Some(&"raw_valid"));
    }
}
