//! `monitor compare A.mcap B.mcap [...]`: several recorded runs side by side.
//!
//! Each file is analysed as `monitor analyze` does. The table has one row per number (the
//! indexes, the run statistics, the LESO errors, the timing quantiles, the losses per link and
//! the missed cycles) and one column per run, then the difference of each run from the first,
//! absolute and relative. Above it, the scenario fields in which the runs differ, so that a
//! difference in the numbers can be read against a difference in what ran.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use common::text::printable;
use serde::Serialize;

use crate::analysis::Window;
use crate::analyze::{BadInput, RecordedRun, WindowArgs};
use crate::report::Report;

/// Options of `monitor compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Two or more recordings; the first is the reference.
    #[arg(required = true, num_args = 2..)]
    pub files: Vec<PathBuf>,
    /// Print the comparison as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// The window of plant time.
    #[command(flatten)]
    pub window: WindowArgs,
}

/// One compared number.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// What it is, with its unit (`IAE x1 [rad]`).
    pub metric: String,
    /// Its value in each run, in file order (`None` where a run does not have it).
    pub values: Vec<Option<f64>>,
    /// Each run minus the first.
    pub delta: Vec<Option<f64>>,
    /// Each run's difference from the first, relative to the first [%]; `None` when the first
    /// is 0.
    pub delta_pct: Vec<Option<f64>>,
}

/// The comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The files, in order.
    pub files: Vec<PathBuf>,
    /// Their reports.
    pub reports: Vec<Report>,
    /// Scenario fields that differ: `(field, value in each run)`.
    pub scenario_differences: Vec<(String, Vec<String>)>,
    /// One row per number.
    pub rows: Vec<Row>,
}

/// Runs `monitor compare`.
pub fn run(a: &CompareArgs) -> Result<Comparison> {
    if a.files.len() < 2 {
        return Err(BadInput("compare needs two or more recordings".to_owned()).into());
    }
    let w: Window = a.window.window()?;
    let mut reports = Vec::new();
    let mut scenarios = Vec::new();
    for f in &a.files {
        let run = RecordedRun::open(f)?;
        reports.push(run.report(w)?.0);
        scenarios.push(flatten(
            &toml::Value::try_from(&run.scenario).unwrap_or(toml::Value::Boolean(false)),
        ));
    }
    Ok(Comparison {
        files: a.files.clone(),
        scenario_differences: differences(&scenarios),
        rows: rows(&reports),
        reports,
    })
}

/// A TOML value as `dotted.key = value` pairs.
fn flatten(v: &toml::Value) -> BTreeMap<String, String> {
    fn go(prefix: &str, v: &toml::Value, out: &mut BTreeMap<String, String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    go(&key, v, out);
                }
            }
            other => {
                out.insert(prefix.to_owned(), other.to_string());
            }
        }
    }
    let mut out = BTreeMap::new();
    go("", v, &mut out);
    out
}

/// The keys whose values are not the same in every run. Runs of different controllers differ in
/// `controller.kind`; their gains (which differ in kind, not value) are then not listed.
fn differences(runs: &[BTreeMap<String, String>]) -> Vec<(String, Vec<String>)> {
    let mut keys: Vec<&String> = runs.iter().flat_map(BTreeMap::keys).collect();
    keys.sort();
    keys.dedup();
    let kind = |r: &BTreeMap<String, String>| r.get("controller.kind").cloned();
    let kinds_differ = runs.iter().any(|r| kind(r) != kind(&runs[0]));
    keys.into_iter()
        .filter(|k| !kinds_differ || !k.starts_with("controller.") || *k == "controller.kind")
        .filter_map(|k| {
            let values: Vec<String> = runs
                .iter()
                .map(|r| r.get(k).cloned().unwrap_or_else(|| "-".to_owned()))
                .collect();
            values
                .iter()
                .any(|v| *v != values[0])
                .then(|| (k.clone(), values))
        })
        .collect()
}

/// The numbers compared, as (metric, value of a report).
fn metrics(r: &Report) -> Vec<(String, Option<f64>)> {
    let m = &r.metrics;
    let mut out = vec![
        ("IAE x1 [rad]".to_owned(), Some(m.iae_x1)),
        ("IAE x3 [m]".to_owned(), Some(m.iae_x3)),
        ("ECI [N]".to_owned(), Some(m.eci)),
        ("AICE@100ms [N]".to_owned(), Some(m.aice_100ms)),
        ("AICE@1ms [N]".to_owned(), Some(m.aice_1ms)),
        (
            "stable (1 = yes)".to_owned(),
            Some(f64::from(u8::from(r.stable))),
        ),
        ("max |u| [N]".to_owned(), Some(r.max_abs_u)),
        ("peak |e3| [m]".to_owned(), Some(r.peak_cart_error)),
        (
            "guard activations".to_owned(),
            Some(r.guard_activations as f64),
        ),
        (
            "LESO n1 error rms [rad/s^2]".to_owned(),
            Some(r.leso.n1_err_rms),
        ),
        (
            "LESO n1 error max [rad/s^2]".to_owned(),
            Some(r.leso.n1_err_max),
        ),
        (
            "LESO n2 error rms [m/s^2]".to_owned(),
            Some(r.leso.n2_err_rms),
        ),
        (
            "LESO n2 error max [m/s^2]".to_owned(),
            Some(r.leso.n2_err_max),
        ),
        ("ticks".to_owned(), Some(r.ticks as f64)),
        ("achieved rate [Hz]".to_owned(), Some(r.achieved_rate_hz)),
        ("missed cycles".to_owned(), Some(r.missed_cycles as f64)),
    ];
    for (tag, q) in &r.timing {
        for (name, v) in [
            ("p50", q.p50),
            ("p99", q.p99),
            ("p99.9", q.p999),
            ("max", q.max),
        ] {
            out.push((format!("{tag} {name} [us]"), Some(v)));
        }
    }
    for (link, n) in &r.dropped {
        out.push((format!("lost on {link}"), Some(*n as f64)));
    }
    out
}

/// The rows: every metric any run has, in the order the first run lists them.
fn rows(reports: &[Report]) -> Vec<Row> {
    let per_run: Vec<BTreeMap<String, Option<f64>>> = reports
        .iter()
        .map(|r| metrics(r).into_iter().collect())
        .collect();
    let mut order: Vec<String> = Vec::new();
    for r in reports {
        for (k, _) in metrics(r) {
            if !order.contains(&k) {
                order.push(k);
            }
        }
    }
    order
        .into_iter()
        .map(|metric| {
            let values: Vec<Option<f64>> = per_run
                .iter()
                .map(|r| r.get(&metric).copied().flatten())
                .collect();
            let first = values[0];
            let delta = values.iter().map(|v| Some(v.as_ref()? - first?)).collect();
            let delta_pct = values
                .iter()
                .map(|v| {
                    let (v, f) = ((*v)?, first?);
                    (f != 0.0).then(|| 100.0 * (v - f) / f.abs())
                })
                .collect();
            Row {
                metric,
                values,
                delta,
                delta_pct,
            }
        })
        .collect()
}

/// A number for the table: 4 significant digits.
fn num(v: Option<f64>) -> String {
    match v {
        None => "-".to_owned(),
        Some(v) if v.abs() < f64::MIN_POSITIVE => "0".to_owned(),
        Some(v) if v.abs() >= 1e5 || v.abs() < 1e-3 => format!("{v:.3e}"),
        Some(v) => {
            let decimals = (3 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
            format!("{v:.decimals$}")
        }
    }
}

impl Comparison {
    /// The Markdown table.
    pub fn markdown(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(o, "# Comparison of {} runs\n", self.files.len());
        for (i, (f, r)) in self.files.iter().zip(&self.reports).enumerate() {
            let _ = writeln!(
                o,
                "- run {}: {} ({}, {}, case {}, {} clock, seed {})",
                i + 1,
                printable(&f.display().to_string()),
                printable(&r.scenario),
                r.controller,
                r.case.map_or_else(|| "-".to_owned(), |c| c.to_string()),
                r.clock,
                r.seed
            );
        }
        if self.scenario_differences.is_empty() {
            let _ = writeln!(o, "\nThe runs have the same scenario.");
        } else {
            let _ = writeln!(o, "\nScenario differences:");
            for (k, values) in &self.scenario_differences {
                let _ = writeln!(o, "- {}: {}", printable(k), printable(&values.join(" | ")));
            }
        }
        let n = self.files.len();
        let _ = write!(o, "\n| metric |");
        for i in 1..=n {
            let _ = write!(o, " run {i} |");
        }
        for i in 2..=n {
            let _ = write!(o, " run {i} - run 1 | % |");
        }
        let _ = write!(o, "\n|---|");
        for _ in 0..n + 2 * (n - 1) {
            let _ = write!(o, "---|");
        }
        o.push('\n');
        for row in &self.rows {
            let _ = write!(o, "| {} |", row.metric);
            for v in &row.values {
                let _ = write!(o, " {} |", num(*v));
            }
            for (d, p) in row.delta.iter().zip(&row.delta_pct).skip(1) {
                let pct = p.map_or_else(|| "-".to_owned(), |p| format!("{p:+.1}"));
                let _ = write!(o, " {} | {pct} |", num(*d));
            }
            o.push('\n');
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_differences_name_the_fields() {
        let a = flatten(&toml::from_str("seed = 1\n[faults.noise]\nstd = [0.0, 0.0]\n").unwrap());
        let b = flatten(&toml::from_str("seed = 1\n[faults.noise]\nstd = [0.001, 0.0]\n").unwrap());
        let d = differences(&[a, b]);
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].0, "faults.noise.std");
        // Another controller: its kind, not each gain.
        let a = flatten(&toml::from_str("[controller]\nkind = \"hrntsmc\"\nk1 = 2.0\n").unwrap());
        let b = flatten(&toml::from_str("[controller]\nkind = \"chsmc\"\nc1 = 2.0\n").unwrap());
        let d = differences(&[a, b]);
        assert_eq!(
            d.iter().map(|x| x.0.as_str()).collect::<Vec<_>>(),
            ["controller.kind"]
        );
        assert_eq!(num(Some(0.153_412)), "0.1534");
        assert_eq!(num(Some(1234.5)), "1234");
        assert_eq!(num(Some(2.0e-5)), "2.000e-5");
        assert_eq!(num(None), "-");
    }
}
