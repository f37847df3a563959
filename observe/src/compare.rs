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

use crate::BadInput;
use crate::analysis::Window;
use crate::analyze::{RecordedRun, WindowArgs};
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

/// What a compared number is, which says how it is printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// A measured value: 4 significant digits.
    Value,
    /// A count: an integer.
    Count,
    /// Yes (1) or no (0).
    Flag,
}

/// One compared number.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// What it is, with its unit (`IAE x1 [rad]`).
    pub metric: String,
    /// What kind of number it is.
    pub kind: Kind,
    /// Its value in each run, in file order; `None` (n/a) where a run does not have it: a
    /// timer or a rate its clock has none of (lockstep is not paced: no lateness, no wake,
    /// compute or delivery segments, no achieved rate), a wire round trip of the simulated rig,
    /// a count a file without provenance lacks, the indexes of a decimated file.
    pub values: Vec<Option<f64>>,
    /// Each run minus the first; `None` where either is n/a.
    pub delta: Vec<Option<f64>>,
    /// Each run's difference from the first, relative to the first [%]: 0 where they are
    /// equal, `None` where either is n/a, where the first is 0 and the other is not, and for
    /// a flag.
    pub delta_pct: Vec<Option<f64>>,
}

/// The rig of a run, as `compare` names it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RunRig {
    /// The rig as chosen (`monitor run --rig`): `sim`, `emulator`, `udp://HOST:PORT`, or
    /// `unknown` for a file that names none. Runs whose rigs differ here differ in their rig.
    pub rig: String,
    /// The address the plant drove it at, for a rig over the wire (`udp://127.0.0.1:40123`,
    /// without the driver's options).
    pub over: Option<String>,
}

impl RunRig {
    /// The rig of a run from its run metadata's `rig` (what `--rig` chose) and the plant's own
    /// (`RigReport::rig`, the spec it opened), either of which a file may lack.
    fn of(chosen: Option<&str>, plant: Option<&str>) -> Self {
        let bare = |s: &str| s.split('?').next().unwrap_or(s).to_owned();
        let over = plant.filter(|p| *p != "sim").map(bare);
        let rig = match chosen.or(plant) {
            Some("emulator") => "emulator".to_owned(),
            Some(r) => bare(r),
            None => "unknown".to_owned(),
        };
        Self { rig, over }
    }

    /// `sim in plant-proc`, `emulator over udp://127.0.0.1:40123`, `udp://10.0.0.2:9100`.
    fn describe(&self) -> String {
        match (self.rig.as_str(), &self.over) {
            ("sim", _) => "sim in plant-proc".to_owned(),
            ("emulator", Some(a)) => format!("emulator over {a}"),
            ("emulator", None) => "emulator over udp".to_owned(),
            (r, _) => r.to_owned(),
        }
    }
}

/// The comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The files, in order.
    pub files: Vec<PathBuf>,
    /// Their reports.
    pub reports: Vec<Report>,
    /// The rig of each run.
    pub rigs: Vec<RunRig>,
    /// How the runs ran, where they differ: `("clock", ...)`, `("rig", ...)`, with the value in
    /// each run.
    pub run_differences: Vec<(String, Vec<String>)>,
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
    let mut rigs = Vec::new();
    for f in &a.files {
        let run = RecordedRun::open(f)?;
        let report = run.report(w)?.0;
        rigs.push(RunRig::of(
            run.meta.get("rig").map(String::as_str),
            report.rig.as_ref().map(|r| r.rig.as_str()),
        ));
        reports.push(report);
        scenarios.push(flatten(
            &toml::Value::try_from(&run.scenario).unwrap_or(toml::Value::Boolean(false)),
        ));
    }
    Ok(Comparison::new(a.files.clone(), reports, rigs, &scenarios))
}

impl Comparison {
    /// The comparison of the `reports` of `files`, whose runs had `rigs` and `scenarios`
    /// ([`flatten`]ed).
    fn new(
        files: Vec<PathBuf>,
        reports: Vec<Report>,
        rigs: Vec<RunRig>,
        scenarios: &[BTreeMap<String, String>],
    ) -> Self {
        let how: Vec<BTreeMap<String, String>> = reports
            .iter()
            .zip(&rigs)
            .map(|(r, rig)| {
                BTreeMap::from([
                    ("clock".to_owned(), r.clock.to_owned()),
                    ("rig".to_owned(), rig.rig.clone()),
                ])
            })
            .collect();
        Self {
            files,
            run_differences: differences(&how),
            scenario_differences: differences(scenarios),
            rows: rows(&reports),
            rigs,
            reports,
        }
    }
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

/// One number of a report, for [`rows`].
struct Metric {
    name: String,
    kind: Kind,
    value: Option<f64>,
    /// Shown only where a run has it, not 0 (the rig's losses and wire).
    only_if_any: bool,
}

impl Metric {
    fn new(name: impl Into<String>, kind: Kind, value: Option<f64>) -> Self {
        Self {
            name: name.into(),
            kind,
            value,
            only_if_any: false,
        }
    }

    /// A value; NaN (a decimated file's indexes, null in its report.json) is n/a.
    fn value(name: impl Into<String>, v: f64) -> Self {
        Self::new(name, Kind::Value, (!v.is_nan()).then_some(v))
    }

    fn count(name: impl Into<String>, n: u64) -> Self {
        Self::new(name, Kind::Count, Some(n as f64))
    }

    /// The same, shown only where a run has it.
    fn where_any(self) -> Self {
        Self {
            only_if_any: true,
            ..self
        }
    }
}

/// The numbers compared of one report.
fn metrics(r: &Report) -> Vec<Metric> {
    let (m, leso) = (&r.metrics, &r.leso);
    let lockstep = r.clock == link::Clock::Lockstep.name();
    let mut out = vec![
        Metric::value("IAE x1 [rad]", m.iae_x1),
        Metric::value("IAE x3 [m]", m.iae_x3),
        Metric::value("ECI applied [N]", m.eci),
        Metric::value("AICE@100ms applied [N]", m.aice_100ms),
        Metric::value("AICE@1ms applied [N]", m.aice_1ms),
        Metric::new("stable", Kind::Flag, Some(f64::from(u8::from(r.stable)))),
        Metric::value("max |u| applied [N]", r.max_abs_u),
        Metric::value("peak |e3| [m]", r.peak_cart_error),
        Metric::count("guard activations", r.guard_activations),
        Metric::value("LESO n1 error rms [rad/s^2]", leso.n1_err_rms),
        Metric::value("LESO n1 error max [rad/s^2]", leso.n1_err_max),
        Metric::value("LESO n2 error rms [m/s^2]", leso.n2_err_rms),
        Metric::value("LESO n2 error max [m/s^2]", leso.n2_err_max),
        Metric::count("ticks", r.ticks),
        // The indexes and statistics above end there (common::sim::Scorer).
        Metric::new(
            "indexes stop at the safety trip [s]",
            Kind::Value,
            r.indexes_cut_at_s,
        )
        .where_any(),
        // Ticks released on time per second: lockstep releases none on a clock.
        Metric::new(
            "achieved rate [Hz]",
            Kind::Value,
            (!lockstep).then_some(r.achieved_rate_hz),
        ),
        Metric::count("missed cycles", r.missed_cycles),
    ];
    let rig = r.rig.as_ref();
    let rig_count = |name: &str, n: fn(&common::rig::RigStats) -> u64| {
        Metric::new(name, Kind::Count, rig.map(|g| n(&g.counts) as f64)).where_any()
    };
    out.extend([
        rig_count(
            "rig readings missing (late or lost, recorded invalid)",
            |c| c.missing,
        ),
        rig_count("rig requests sent again", |c| c.retransmits),
        rig_count("rig packets refused", |c| c.rejected.total()),
    ]);
    let wire = rig.and_then(|g| g.round_trip_us);
    for (name, q) in [
        ("p50", wire.map(|w| w.p50_us)),
        ("p99.9", wire.map(|w| w.p999_us)),
    ] {
        out.push(Metric::new(format!("wire round trip {name} [us]"), Kind::Value, q).where_any());
    }
    for (tag, q) in &r.timing {
        // A timer without a sample has no quantiles: one the run's clock does not time.
        let timed = q.count > 0;
        for (name, v) in [
            ("p50", q.p50),
            ("p99", q.p99),
            ("p99.9", q.p999),
            ("max", q.max),
        ] {
            out.push(Metric::new(
                format!("{tag} {name} [us]"),
                Kind::Value,
                timed.then_some(v),
            ));
        }
    }
    for (link, n) in &r.dropped {
        out.push(Metric::count(format!("lost on {link}"), *n));
    }
    out
}

/// The rows: every metric any run has, in the order the first run lists them; one shown only
/// where a run has it is left out where none has.
fn rows(reports: &[Report]) -> Vec<Row> {
    let per_run: Vec<BTreeMap<String, Option<f64>>> = reports
        .iter()
        .map(|r| metrics(r).into_iter().map(|m| (m.name, m.value)).collect())
        .collect();
    let mut order: Vec<Metric> = Vec::new();
    for r in reports {
        for m in metrics(r) {
            if !order.iter().any(|o| o.name == m.name) {
                order.push(m);
            }
        }
    }
    order
        .into_iter()
        .filter_map(|m| {
            let values: Vec<Option<f64>> = per_run
                .iter()
                .map(|r| r.get(&m.name).copied().flatten())
                .collect();
            if m.only_if_any && values.iter().all(|v| v.is_none_or(|v| v == 0.0)) {
                return None;
            }
            let first = values[0];
            let delta = values.iter().map(|v| Some((*v)? - first?)).collect();
            let delta_pct = values
                .iter()
                .map(|v| {
                    let (v, f) = ((*v)?, first?);
                    let d = v - f;
                    match m.kind {
                        Kind::Flag => None,
                        _ if d == 0.0 => Some(0.0),
                        _ => (f != 0.0).then(|| 100.0 * d / f.abs()),
                    }
                })
                .collect();
            Some(Row {
                metric: m.name,
                kind: m.kind,
                values,
                delta,
                delta_pct,
            })
        })
        .collect()
}

/// A value for the table: 4 significant digits, an integer from 10^4 on (`100923`, not
/// `1.009e5`), scientific below 10^-3.
fn num(v: f64) -> String {
    let a = v.abs();
    if a < f64::MIN_POSITIVE {
        "0".to_owned()
    } else if a >= 1e4 || !a.is_finite() {
        format!("{v:.0}")
    } else if a < 1e-3 {
        format!("{v:.3e}")
    } else {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.decimals$}")
    }
}

/// A cell of a row of `kind`: `n/a` where it does not exist.
fn cell(kind: Kind, v: Option<f64>) -> String {
    match (kind, v) {
        (_, None) => "n/a".to_owned(),
        (Kind::Value, Some(v)) => num(v),
        (Kind::Count, Some(v)) => format!("{v:.0}"),
        (Kind::Flag, Some(v)) => if v == 0.0 { "no" } else { "yes" }.to_owned(),
    }
}

/// A difference from the first run of a row of `kind`: signed, `n/a` where it does not exist.
fn delta_cell(kind: Kind, d: Option<f64>) -> String {
    match (kind, d) {
        (_, None) => "n/a".to_owned(),
        (Kind::Flag, Some(d)) => if d == 0.0 { "same" } else { "differs" }.to_owned(),
        (_, Some(0.0)) => "0".to_owned(),
        (_, Some(d)) => {
            let sign = if d > 0.0 { "+" } else { "" };
            format!("{sign}{}", cell(kind, Some(d)))
        }
    }
}

/// `- clock: realtime | lockstep` lines of a list of differences.
fn markdown_differences(o: &mut String, title: &str, differences: &[(String, Vec<String>)]) {
    let _ = writeln!(o, "\n{title}:");
    for (k, values) in differences {
        let _ = writeln!(o, "- {}: {}", printable(k), printable(&values.join(" | ")));
    }
}

impl Comparison {
    /// The Markdown table.
    pub fn markdown(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(o, "# Comparison of {} runs\n", self.files.len());
        for (i, ((f, r), rig)) in self
            .files
            .iter()
            .zip(&self.reports)
            .zip(&self.rigs)
            .enumerate()
        {
            let _ = writeln!(
                o,
                "- run {}: {} ({}, {}, case {}, {} clock, seed {}), rig {}{}",
                i + 1,
                printable(&f.display().to_string()),
                printable(&r.scenario),
                r.controller,
                r.case.map_or_else(|| "-".to_owned(), |c| c.to_string()),
                r.clock,
                r.seed,
                printable(&rig.describe()),
                r.trips.first().map_or_else(String::new, |t| format!(
                    "; SAFETY TRIP: {}",
                    printable(&t.text)
                ))
            );
        }
        if !self.run_differences.is_empty() {
            markdown_differences(&mut o, "The runs differ in", &self.run_differences);
        }
        if self.scenario_differences.is_empty() {
            let _ = writeln!(o, "\nThe runs have the same scenario.");
        } else {
            markdown_differences(&mut o, "Scenario differences", &self.scenario_differences);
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
            let _ = write!(o, "| {} |", row.metric.replace('|', "\\|"));
            for v in &row.values {
                let _ = write!(o, " {} |", cell(row.kind, *v));
            }
            for (d, p) in row.delta.iter().zip(&row.delta_pct).skip(1) {
                let pct = p.map_or_else(|| "n/a".to_owned(), |p| format!("{p:+.1}"));
                let _ = write!(o, " {} | {pct} |", delta_cell(row.kind, *d));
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
    }

    /// The report of an empty run of case 2 under `clock`.
    fn report(clock: link::Clock) -> Report {
        let s =
            common::scenario::Scenario::paper(2, common::control::ControllerKind::Hrntsmc).unwrap();
        let a = crate::analysis::RunAnalysis::new(&s, clock).analysis();
        Report::build(&s, clock, &a, None)
    }

    fn quantiles(p50: f64, p999: f64, count: u64) -> crate::timing::Quantiles {
        crate::timing::Quantiles {
            p50,
            p90: p50,
            p99: p50,
            p999,
            max: p999,
            count,
            clamped: 0,
        }
    }

    fn comparison(reports: Vec<Report>, rigs: Vec<RunRig>) -> Comparison {
        let files = (1..=reports.len())
            .map(|i| PathBuf::from(format!("{i}.mcap")))
            .collect();
        let scenarios = vec![BTreeMap::new(); reports.len()];
        Comparison::new(files, reports, rigs, &scenarios)
    }

    #[test]
    fn counts_print_as_integers_and_what_a_clock_lacks_as_na() {
        let mut rt = report(link::Clock::Realtime);
        rt.ticks = 100_001;
        rt.missed_cycles = 20;
        rt.achieved_rate_hz = 999.5;
        rt.timing
            .insert("tick_lateness", quantiles(19.0, 156.7, 100_001));
        rt.timing
            .insert("monitor_lag", quantiles(210.3, 100_923.4, 300_003));
        let mut ls = report(link::Clock::Lockstep);
        ls.ticks = 100_001;
        ls.achieved_rate_hz = 44_385.3;
        // Lockstep is not paced: its plant times no lateness.
        ls.timing.insert("tick_lateness", quantiles(0.0, 0.0, 0));
        ls.timing
            .insert("monitor_lag", quantiles(63_865.0, 155_451.0, 300_003));
        let sim = || RunRig::of(Some("sim"), Some("sim"));
        let md = comparison(vec![rt, ls], vec![sim(), sim()]).markdown();
        for want in [
            "| ticks | 100001 | 100001 | 0 | +0.0 |",
            "| missed cycles | 20 | 0 | -20 | -100.0 |",
            "| stable | yes | yes | same | n/a |",
            "| achieved rate [Hz] | 999.5 | n/a | n/a | n/a |",
            "| tick_lateness p50 [us] | 19.00 | n/a | n/a | n/a |",
            // Large values as integers, not 1.009e5; (155451 - 100923.4) / 100923.4 = +54.0 %.
            "| monitor_lag p99.9 [us] | 100923 | 155451 | +54528 | +54.0 |",
            "| max \\|u\\| applied [N] | 0 | 0 | 0 | +0.0 |",
        ] {
            assert!(md.lines().any(|l| l == want), "no line {want} in\n{md}");
        }
        assert!(
            md.contains("The runs differ in:\n- clock: realtime | lockstep\n"),
            "{md}"
        );
        // No wire, no rig losses: no rig rows.
        assert!(!md.contains("wire round trip"), "{md}");
        assert!(!md.contains("rig readings missing"), "{md}");
    }

    #[test]
    fn the_rig_is_named_and_its_wire_and_losses_compared() {
        let sim = report(link::Clock::Realtime);
        let mut emu = report(link::Clock::Realtime);
        emu.rig = Some(crate::report::RigReport {
            rig: "udp://127.0.0.1:49172?reply_us=500&lost_after=10".to_owned(),
            counts: common::rig::RigStats {
                missing: 186,
                ..common::rig::RigStats::default()
            },
            round_trip_us: Some(common::rig::RoundTrip {
                count: 20_000,
                p50_us: 56.0,
                p999_us: 492.0,
                ..common::rig::RoundTrip::default()
            }),
            safe_stopped: true,
            rig_side: None,
        });
        let rigs = vec![
            RunRig::of(Some("sim"), None),
            RunRig::of(Some("emulator"), emu.rig.as_ref().map(|r| r.rig.as_str())),
        ];
        let c = comparison(vec![sim, emu], rigs);
        assert_eq!(
            c.run_differences,
            [(
                "rig".to_owned(),
                vec!["sim".to_owned(), "emulator".to_owned()]
            )]
        );
        let md = c.markdown();
        assert!(md.contains("seed 0), rig sim in plant-proc\n"), "{md}");
        assert!(
            md.contains("seed 0), rig emulator over udp://127.0.0.1:49172\n"),
            "{md}"
        );
        assert!(
            md.contains("The runs differ in:\n- rig: sim | emulator\n"),
            "{md}"
        );
        // The first run has no provenance (no counts): n/a, never a 0 or -100 %.
        for want in [
            "| rig readings missing (late or lost, recorded invalid) | n/a | 186 | n/a | n/a |",
            "| wire round trip p50 [us] | n/a | 56.00 | n/a | n/a |",
            "| wire round trip p99.9 [us] | n/a | 492.0 | n/a | n/a |",
        ] {
            assert!(md.lines().any(|l| l == want), "no line {want} in\n{md}");
        }
    }

    #[test]
    fn a_tripped_run_says_so_and_where_its_indexes_stop() {
        let whole = report(link::Clock::Lockstep);
        let mut tripped = report(link::Clock::Lockstep);
        tripped.trips.push(crate::report::TripLine {
            rule: common::safety::TripRule::Watchdog,
            tick: 4099,
            text: "watchdog at tick 4099: no fresh command for 100 ms".to_owned(),
        });
        tripped.indexes_cut_at_s = Some(4.099);
        let sim = || RunRig::of(Some("sim"), Some("sim"));
        let md = comparison(vec![whole, tripped], vec![sim(), sim()]).markdown();
        assert!(
            md.contains(
                "rig sim in plant-proc; SAFETY TRIP: watchdog at tick 4099: no fresh command for \
                 100 ms\n"
            ),
            "{md}"
        );
        assert!(
            md.lines()
                .any(|l| l == "| indexes stop at the safety trip [s] | n/a | 4.099 | n/a | n/a |"),
            "{md}"
        );
        // Without a trip in any run, no such row.
        let md = comparison(
            vec![report(link::Clock::Lockstep), report(link::Clock::Lockstep)],
            vec![sim(), sim()],
        )
        .markdown();
        assert!(!md.contains("indexes stop at"), "{md}");
    }

    #[test]
    fn a_rig_is_named_by_its_choice_and_else_by_what_the_plant_opened() {
        let name = |c, p| RunRig::of(c, p).describe();
        assert_eq!(name(Some("sim"), Some("sim")), "sim in plant-proc");
        assert_eq!(
            name(Some("emulator"), Some("udp://127.0.0.1:4000?reply_us=500")),
            "emulator over udp://127.0.0.1:4000"
        );
        assert_eq!(
            name(Some("udp://10.0.0.2:9100?patience_ms=2000"), None),
            "udp://10.0.0.2:9100"
        );
        // A file that names no choice: what the plant opened; nothing at all: unknown.
        assert_eq!(
            name(None, Some("udp://10.0.0.2:9100")),
            "udp://10.0.0.2:9100"
        );
        assert_eq!(name(None, None), "unknown");
        // Two emulator runs differ in their ports, not in their rig.
        assert_eq!(
            RunRig::of(Some("emulator"), Some("udp://127.0.0.1:1")).rig,
            RunRig::of(Some("emulator"), Some("udp://127.0.0.1:2")).rig
        );
    }

    #[test]
    fn values_keep_four_significant_digits() {
        assert_eq!(num(0.153_412), "0.1534");
        assert_eq!(num(1234.5), "1234");
        assert_eq!(num(100_923.4), "100923");
        assert_eq!(num(2.0e-5), "2.000e-5");
        assert_eq!(num(0.0), "0");
        assert_eq!(cell(Kind::Count, Some(1.0e5)), "100000");
        assert_eq!(cell(Kind::Value, None), "n/a");
        assert_eq!(delta_cell(Kind::Value, Some(0.055_3)), "+0.05530");
        assert_eq!(delta_cell(Kind::Count, Some(-244.0)), "-244");
        assert_eq!(delta_cell(Kind::Flag, Some(-1.0)), "differs");
    }
}
