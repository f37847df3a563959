//! The campaign checked against the real processes: a sample of its runs
//! re-run by `monitor run --clock lockstep --scenario` (plant-proc,
//! controller-proc, the monitor recording every link), and every number of
//! the run's report compared bit for bit with its in-process row. A run that
//! fell in process stopped at the fall; its re-run is cut at the same tick.

use super::journal::write;
use anyhow::{Context, Result};
use common::campaign::{Campaign, Row};
use common::control::ControllerKind;
use runtime::{ChildGuard, Shutdown};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// One re-run and what it gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// The run re-run.
    pub run: u64,
    /// Its controller.
    pub controller: ControllerKind,
    /// Its seed.
    pub seed: u64,
    /// The directory of the re-run (`monitor run --out`), under the sweep's.
    pub dir: String,
    /// The number of values compared.
    pub compared: usize,
    /// Every value that differs: name, in process, in lockstep.
    pub mismatches: Vec<(String, Value, Value)>,
    /// Why the re-run gave no report, if it did not.
    pub error: Option<String>,
}

impl Check {
    /// Whether it matched in every value.
    pub fn matched(&self) -> bool {
        self.error.is_none() && self.mismatches.is_empty() && self.compared > 0
    }
}

/// The pairs compared: a name, the row's value, and where the report has it.
fn pairs(row: &Row) -> Vec<(&'static str, Value, &'static [&'static str])> {
    let o = &row.outcome;
    let f = |v: f64| serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number);
    let mut v: Vec<(&'static str, Value, &'static [&'static str])> = vec![
        ("iae_x1", f(o.iae_x1), &["metrics", "iae_x1"]),
        ("iae_x3", f(o.iae_x3), &["metrics", "iae_x3"]),
        ("eci", f(o.eci), &["metrics", "eci"]),
        ("aice_100ms", f(o.aice_100ms), &["metrics", "aice_100ms"]),
        ("aice_1ms", f(o.aice_1ms), &["metrics", "aice_1ms"]),
        ("max_abs_u", f(o.max_abs_u), &["max_abs_u"]),
        (
            "peak_cart_error",
            f(o.peak_cart_error),
            &["peak_cart_error"],
        ),
        ("stable", Value::Bool(o.stable), &["stable"]),
        (
            "fell_at_s",
            o.fell_at_s.map_or(Value::Null, f),
            &["fell_at_s"],
        ),
        ("ticks", Value::from(o.ticks), &["ticks"]),
        (
            "guard_activations",
            Value::from(o.guard_activations),
            &["guard_activations"],
        ),
        (
            "missed_cycles",
            Value::from(o.missed_cycles),
            &["missed_cycles"],
        ),
    ];
    // No trip is an empty list of trips in the report.
    v.extend([
        (
            "trip_rule",
            o.trip.map_or(Value::Null, |t| Value::from(t.rule.name())),
            &["trips", "0", "rule"][..],
        ),
        (
            "trip_tick",
            o.trip.map_or(Value::Null, |t| Value::from(t.tick)),
            &["trips", "0", "tick"],
        ),
    ]);
    if let Some(l) = o.leso {
        v.extend([
            ("leso_n1_rms", f(l.n1_rms), &["leso", "n1_err_rms"][..]),
            ("leso_n2_rms", f(l.n2_rms), &["leso", "n2_err_rms"]),
            ("leso_n1_max", f(l.n1_max), &["leso", "n1_err_max"]),
            ("leso_n2_max", f(l.n2_max), &["leso", "n2_err_max"]),
            ("leso_samples", Value::from(l.samples), &["leso", "samples"]),
        ]);
    }
    v
}

/// Whether two JSON values are the same, numbers bit for bit.
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_u64(), y.as_u64()) {
            (Some(p), Some(q)) => p == q,
            _ => match (x.as_f64(), y.as_f64()) {
                (Some(p), Some(q)) => p.to_bits() == q.to_bits(),
                _ => false,
            },
        },
        _ => a == b,
    }
}

/// Compares a row with a `report.json`.
pub fn compare(row: &Row, report: &Value) -> (usize, Vec<(String, Value, Value)>) {
    let mut mismatches = Vec::new();
    let pairs = pairs(row);
    for (name, ours, path) in &pairs {
        let theirs = path
            .iter()
            .try_fold(report, |v, k| match k.parse::<usize>() {
                Ok(i) => v.get(i),
                Err(_) => v.get(*k),
            })
            .cloned()
            .unwrap_or(Value::Null);
        if !same(ours, &theirs) {
            mismatches.push(((*name).to_owned(), ours.clone(), theirs));
        }
    }
    (pairs.len(), mismatches)
}

/// Options of the check.
pub struct CheckOptions<'a> {
    /// The sweep's directory.
    pub out: &'a Path,
    /// Where plant-proc and controller-proc are (default: next to this binary).
    pub bin_dir: Option<&'a PathBuf>,
    /// Stop early on Ctrl-C or SIGTERM.
    pub shutdown: &'a Shutdown,
}

/// Re-runs each row in lockstep and compares. Returns the checks done (fewer
/// when stopped).
pub fn run(c: &Campaign, rows: &[&Row], o: &CheckOptions<'_>) -> Result<Vec<Check>> {
    let monitor = std::env::current_exe().context("locating the monitor binary")?;
    let mut out = Vec::new();
    for row in rows {
        if o.shutdown.requested() {
            break;
        }
        let rel = format!("check/run-{}", row.run);
        let dir = o.out.join(&rel);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut s = c.scenario(row.run);
        if !row.outcome.stable {
            // The in-process run stopped at the tick of the fall: so does this one.
            s.duration_s = (row.outcome.ticks - 1) as f64 / s.rate_hz;
        }
        let scenario = dir.join("scenario-in.toml");
        write(&scenario, &s.to_toml_string())?;
        let mut cmd = Command::new(&monitor);
        cmd.arg("run")
            .arg("--clock")
            .arg("lockstep")
            .arg("--scenario")
            .arg(&scenario)
            .arg("--out")
            .arg(&dir)
            .arg("--no-progress")
            .arg("--json")
            // A campaign's runs may fall: that is a row's outcome, compared like the rest.
            .arg("--allow-fall")
            // ... and trip the supervisor: also an outcome, not a failure of the check.
            .arg("--allow-trip")
            .arg(
                common::safety::TripRule::ALL
                    .map(common::safety::TripRule::name)
                    .join(","),
            )
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(dir.join("stdout.json"))?)
            .stderr(std::fs::File::create(dir.join("stderr.txt"))?);
        if let Some(b) = o.bin_dir {
            cmd.arg("--bin-dir").arg(b);
        }
        let mut child =
            ChildGuard::spawn("monitor run", &mut cmd).context("starting monitor run")?;
        // Lockstep runs at tens of thousands of ticks a second; allow for a loaded machine.
        let limit = Duration::from_secs_f64(120.0 + s.duration_s * 10.0);
        let t0 = Instant::now();
        let status = loop {
            if let Some(st) = child.try_wait()? {
                break Some(st);
            }
            if o.shutdown.requested() || t0.elapsed() > limit {
                break child.stop(Duration::from_secs(5));
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut check = Check {
            run: row.run,
            controller: row.controller,
            seed: row.seed,
            dir: rel,
            compared: 0,
            mismatches: Vec::new(),
            error: None,
        };
        let report = std::fs::read_to_string(dir.join("report.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok());
        match (status, report) {
            (Some(st), Some(rep)) if st.success() => {
                (check.compared, check.mismatches) = compare(row, &rep);
            }
            (st, _) => {
                check.error = Some(format!(
                    "monitor run {} (see {}/stderr.txt)",
                    st.map_or_else(|| "was killed".to_owned(), |s| format!("exited with {s}")),
                    check.dir
                ));
            }
        }
        out.push(check);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::campaign::{LesoRow, Outcome};

    fn row() -> Row {
        Row {
            run: 7,
            point: 1,
            controller: ControllerKind::Hrntsmc,
            seed: 0,
            values: vec![1.0],
            outcome: Outcome {
                iae_x1: 0.1,
                iae_x3: 0.2,
                eci: 1.5,
                aice_100ms: 0.25,
                aice_1ms: 0.01,
                leso: Some(LesoRow {
                    n1_rms: 0.5,
                    n2_rms: 0.6,
                    n1_max: 1.0,
                    n2_max: 1.2,
                    samples: 1001,
                }),
                max_abs_u: 3.0,
                peak_cart_error: 0.7,
                stable: false,
                fell_at_s: Some(0.999),
                ticks: 1000,
                guard_activations: 0,
                missed_cycles: 2,
                trip: None,
            },
        }
    }

    fn report() -> Value {
        serde_json::json!({
            "metrics": {"iae_x1": 0.1, "iae_x3": 0.2, "eci": 1.5, "aice_100ms": 0.25, "aice_1ms": 0.01},
            "leso": {"n1_err_rms": 0.5, "n2_err_rms": 0.6, "n1_err_max": 1.0, "n2_err_max": 1.2, "samples": 1001},
            "max_abs_u": 3.0, "peak_cart_error": 0.7, "stable": false, "fell_at_s": 0.999,
            "ticks": 1000, "guard_activations": 0, "missed_cycles": 2, "trips": []
        })
    }

    #[test]
    fn a_report_with_the_same_numbers_matches_in_every_field() {
        let (n, m) = compare(&row(), &report());
        assert_eq!((n, m.len()), (19, 0), "{m:?}");
    }

    #[test]
    fn one_bit_off_or_a_missing_field_is_a_mismatch() {
        let mut rep = report();
        rep["metrics"]["eci"] = serde_json::json!(f64::from_bits(1.5f64.to_bits() + 1));
        rep["leso"].as_object_mut().unwrap().remove("samples");
        let (_, m) = compare(&row(), &rep);
        let names: Vec<&str> = m.iter().map(|x| x.0.as_str()).collect();
        assert_eq!(names, ["eci", "leso_samples"]);
        // A trip is the report's first (and only: it latches) trip, by rule and tick.
        let mut r = row();
        r.outcome.trip = Some(common::campaign::TripRow {
            rule: common::safety::TripRule::Watchdog,
            tick: 500,
        });
        let mut rep = report();
        rep["trips"] = serde_json::json!([{"rule": "watchdog", "tick": 500, "text": "no fresh command for 2 cycles"}]);
        assert!(compare(&r, &rep).1.is_empty());
        rep["trips"][0]["tick"] = serde_json::json!(501);
        let names: Vec<String> = compare(&r, &rep).1.into_iter().map(|x| x.0).collect();
        assert_eq!(names, ["trip_tick"]);
        // A trip in process that the report lacks, and the other way round.
        assert_eq!(compare(&r, &report()).1.len(), 2);
        assert_eq!(compare(&row(), &rep).1.len(), 2);
        // NaN in process is null in the row's JSON, and so in the report's.
        let mut r = row();
        r.outcome.iae_x1 = f64::NAN;
        let mut rep = report();
        rep["metrics"]["iae_x1"] = Value::Null;
        assert!(compare(&r, &rep).1.is_empty());
    }
}
