//! A campaign's result files, written from its rows alone (in run order), so
//! that one run, a resumed run and merged shards give the same bytes:
//! - `sweep.csv` and `sweep.json`: one row per run;
//! - `points.csv`: one row per point and controller, seeds aggregated;
//! - `summary.txt` and `summary.json`: per controller, the latency it
//!   tolerates, the LESO error against noise, the noise that doubles AICE;
//! - `maps/*.png`: heat maps of each index over each pair of axes.

use super::journal::write;
use super::maps;
use anyhow::Result;
use charts::labels::sig;
use common::campaign::aggregate::{self, ControllerSummary, Doubling, Metric, NoiseResponse, Stat};
use common::campaign::{Axis, Campaign, Row, Spec};
use common::control::ControllerKind;
use serde::Serialize;
use serde::ser::SerializeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A number for a CSV cell: exact (shortest round-trip form); empty if not a number.
fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else {
        String::new()
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// The per-run columns after the axes.
const RESULT_COLUMNS: [&str; 19] = [
    "iae_x1",
    "iae_x3",
    "eci",
    "aice_100ms",
    "aice_1ms",
    "leso_n1_rms",
    "leso_n2_rms",
    "leso_n1_max",
    "leso_n2_max",
    "leso_samples",
    "max_abs_u",
    "peak_cart_error",
    "stable",
    "fell_at_s",
    "ticks",
    "guard_activations",
    "missed_cycles",
    "trip_rule",
    "trip_tick",
];

/// `sweep.csv`.
pub fn csv(c: &Campaign, rows: &[Row]) -> String {
    let mut t = String::from("run,point,controller,seed");
    for a in c.axes() {
        let _ = write!(t, ",{}", a.column());
    }
    for col in RESULT_COLUMNS {
        let _ = write!(t, ",{col}");
    }
    t.push('\n');
    for r in rows {
        let o = &r.outcome;
        let _ = write!(t, "{},{},{},{}", r.run, r.point, r.controller, r.seed);
        for v in &r.values {
            let _ = write!(t, ",{}", num(*v));
        }
        let l = o.leso;
        let cells = [
            num(o.iae_x1),
            num(o.iae_x3),
            num(o.eci),
            num(o.aice_100ms),
            num(o.aice_1ms),
            opt(l.map(|l| l.n1_rms)),
            opt(l.map(|l| l.n2_rms)),
            opt(l.map(|l| l.n1_max)),
            opt(l.map(|l| l.n2_max)),
            l.map(|l| l.samples.to_string()).unwrap_or_default(),
            num(o.max_abs_u),
            num(o.peak_cart_error),
            o.stable.to_string(),
            opt(o.fell_at_s),
            o.ticks.to_string(),
            o.guard_activations.to_string(),
            o.missed_cycles.to_string(),
            o.trip.map(|t| t.rule.name().to_owned()).unwrap_or_default(),
            o.trip.map(|t| t.tick.to_string()).unwrap_or_default(),
        ];
        for cell in cells {
            let _ = write!(t, ",{cell}");
        }
        t.push('\n');
    }
    t
}

/// The axis values of a row, by column name, in the campaign's order.
struct AxisValues<'a>(&'a [Axis], &'a [f64]);

impl Serialize for AxisValues<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (a, v) in self.0.iter().zip(self.1) {
            m.serialize_entry(&a.column(), v)?;
        }
        m.end()
    }
}

#[derive(Serialize)]
struct JsonRow<'a> {
    run: u64,
    point: u64,
    controller: ControllerKind,
    seed: u64,
    axes: AxisValues<'a>,
    #[serde(flatten)]
    outcome: &'a common::campaign::Outcome,
}

#[derive(Serialize)]
struct AxisEntry {
    name: &'static str,
    column: String,
    unit: &'static str,
    values: String,
}

#[derive(Serialize)]
struct SweepJson<'a> {
    axes: Vec<AxisEntry>,
    controllers: Vec<ControllerKind>,
    points: usize,
    seeds: u64,
    runs: u64,
    rows_written: usize,
    complete: bool,
    campaign: &'a Spec,
    rows: Vec<JsonRow<'a>>,
}

fn axis_entries(c: &Campaign) -> Vec<AxisEntry> {
    c.spec()
        .axes
        .iter()
        .map(|(a, v)| AxisEntry {
            name: a.name(),
            column: a.column(),
            unit: a.unit(),
            values: v.describe(*a),
        })
        .collect()
}

/// `sweep.json`.
pub fn json(c: &Campaign, rows: &[Row], complete: bool) -> Result<String> {
    let axes = c.axes();
    let j = SweepJson {
        axes: axis_entries(c),
        controllers: c.controllers(),
        points: c.points().len(),
        seeds: c.spec().seeds,
        runs: c.runs(),
        rows_written: rows.len(),
        complete,
        campaign: c.spec(),
        rows: rows
            .iter()
            .map(|r| JsonRow {
                run: r.run,
                point: r.point,
                controller: r.controller,
                seed: r.seed,
                axes: AxisValues(&axes, &r.values),
                outcome: &r.outcome,
            })
            .collect(),
    };
    Ok(format!("{}\n", serde_json::to_string_pretty(&j)?))
}

/// `points.csv`: per point and controller, the runs, how many stayed up,
/// the fall times, and each metric's mean, sd, min and max over the runs that stayed up.
pub fn points_csv(c: &Campaign, rows: &[Row]) -> String {
    let mut t = String::from("controller,point");
    for a in c.axes() {
        let _ = write!(t, ",{}", a.column());
    }
    t.push_str(",runs,stable,fell_at_s_mean,fell_at_s_sd");
    for m in Metric::ALL {
        for s in ["mean", "sd", "min", "max"] {
            let _ = write!(t, ",{}_{s}", m.name());
        }
    }
    t.push('\n');
    for (kind, p, g) in aggregate::per_point(c, rows) {
        let _ = write!(t, "{kind},{p}");
        for v in &c.points()[p as usize] {
            let _ = write!(t, ",{}", num(*v));
        }
        let f = g.fell_at_s;
        let _ = write!(
            t,
            ",{},{},{},{}",
            g.runs,
            g.stable,
            opt(f.map(|s| s.mean)),
            opt(f.map(|s| s.sd))
        );
        for m in Metric::ALL {
            let s = g.metrics.get(&m);
            for pick in [
                |s: &Stat| s.mean,
                |s: &Stat| s.sd,
                |s: &Stat| s.min,
                |s: &Stat| s.max,
            ] {
                let _ = write!(t, ",{}", opt(s.map(pick)));
            }
        }
        t.push('\n');
    }
    t
}

fn stat(s: Option<&Stat>) -> String {
    match s {
        None => "-".into(),
        Some(s) if s.min.to_bits() == s.max.to_bits() => sig(s.mean),
        Some(s) => format!(
            "{} ± {} [{} .. {}]",
            sig(s.mean),
            sig(s.sd),
            sig(s.min),
            sig(s.max)
        ),
    }
}

/// A Markdown table of an axis's levels: the level, the runs that stayed up, then `columns`.
fn level_table(
    t: &mut String,
    axis: Axis,
    levels: &[aggregate::Level],
    columns: &[&str],
    cells: impl Fn(&aggregate::Group) -> Vec<String>,
) {
    let _ = writeln!(t, "| {} | up | {} |", axis.name(), columns.join(" | "));
    let _ = writeln!(t, "|---|---{}|", "|---".repeat(columns.len()));
    for lv in levels {
        let g = &lv.group;
        let _ = writeln!(
            t,
            "| {} | {}/{} | {} |",
            lv.label,
            g.stable,
            g.runs,
            cells(g).join(" | ")
        );
    }
}

fn base_description(c: &Campaign) -> String {
    let b = &c.spec().bases[0];
    let what = b.case.map_or_else(
        || format!("scenario {}", b.name),
        |k| format!("paper case {k}"),
    );
    format!("{what}, {} s per run", b.duration_s)
}

/// `summary.txt`: what was run, then each controller's tolerance of latency and response to
/// noise.
pub fn summary_text(c: &Campaign, rows: &[Row], summaries: &[ControllerSummary]) -> String {
    let mut t = String::new();
    campaign_head(&mut t, c, rows);
    for s in summaries {
        let name = s.controller.name().to_uppercase();
        let _ = writeln!(
            t,
            "\n## {name}: {} of {} runs stayed up{}\n",
            s.all.stable,
            s.all.runs,
            s.all.fell_at_s.map_or_else(String::new, |f| format!(
                "; the others fell after {} s",
                stat(Some(&f))
            ))
        );
        latency_sections(&mut t, s);
        noise_sections(&mut t, s, &name);
    }
    t
}

/// The summary's head: the runs, the base, the axes, and how seeds and axes are aggregated.
fn campaign_head(t: &mut String, c: &Campaign, rows: &[Row]) {
    let spec = c.spec();
    let grid = spec.sampling.method == common::campaign::Method::Grid;
    let _ = writeln!(
        t,
        "# Sweep: {} runs = {} points x {} controllers x {} seeds ({} of them finished)\n",
        c.runs(),
        c.points().len(),
        spec.bases.len(),
        spec.seeds,
        rows.len()
    );
    let _ = writeln!(
        t,
        "Base: {}; {} sampling{}.",
        base_description(c),
        spec.sampling.method.name(),
        if grid {
            String::new()
        } else {
            format!(
                " ({} points, seed {})",
                spec.sampling.samples, spec.sampling.seed
            )
        }
    );
    let _ = writeln!(t, "Axes:");
    for (a, v) in &spec.axes {
        let _ = writeln!(t, "- {} [{}]: {}", a.name(), a.unit(), v.describe(*a));
    }
    if spec.axes.is_empty() {
        let _ = writeln!(t, "- none: every run is the base scenario, seeds apart");
    }
    let _ = writeln!(
        t,
        "\nSeeds are aggregated as mean ± sample standard deviation [min .. max]. The indexes\n\
         of a run that fell cover only the time up to the fall, so index statistics are over\n\
         the runs that stayed up. {}",
        if grid {
            "Along one axis, the other axes are held at their least-fault values."
        } else {
            "Along one axis, the runs are binned by it and the other axes are taken as they come."
        }
    );
}

/// Per latency axis: the largest value tolerated, and a table of its levels.
fn latency_sections(t: &mut String, s: &ControllerSummary) {
    if s.latency.is_empty() {
        let _ = writeln!(t, "Latency: no latency axis in this campaign.");
    }
    for lat in &s.latency {
        let axis = lat.profile.axis;
        let answer = match (lat.tolerated, lat.first_fall) {
            (Some(v), None) => format!(
                "every run stayed up, up to the largest value run ({})",
                axis.label(v)
            ),
            (Some(v), Some((f, up))) => format!(
                "tolerates up to {} with every run up; at {} {:.0}% stayed up",
                axis.label(v),
                axis.label(f),
                100.0 * up
            ),
            (None, Some((f, up))) => format!(
                "falls already at the smallest value run ({}: {:.0}% stayed up)",
                axis.label(f),
                100.0 * up
            ),
            (None, None) => "no runs".into(),
        };
        let _ = writeln!(t, "Largest {} tolerated: {answer}.\n", axis.name());
        level_table(
            t,
            axis,
            &lat.profile.levels,
            &["fell at [s]", "IAE x1 [rad]", "ECI [N]", "AICE@100ms [N]"],
            |g| {
                vec![
                    stat(g.fell_at_s.as_ref()),
                    stat(g.metrics.get(&Metric::IaeX1)),
                    stat(g.metrics.get(&Metric::Eci)),
                    stat(g.metrics.get(&Metric::Aice100ms)),
                ]
            },
        );
        t.push('\n');
    }
}

/// Per noise axis: a table of its levels, how the LESO's error grows with it, and where AICE
/// doubles; `name` is the controller's.
fn noise_sections(t: &mut String, s: &ControllerSummary, name: &str) {
    if s.noise.is_empty() {
        let _ = writeln!(t, "Noise: no noise axis in this campaign.");
    }
    for n in &s.noise {
        let axis = n.profile.axis;
        let _ = writeln!(t, "Against {} [{}]:\n", axis.name(), axis.unit());
        level_table(
            t,
            axis,
            &n.profile.levels,
            &[
                "LESO n1 RMS [rad/s^2]",
                "LESO n2 RMS [m/s^2]",
                "AICE@100ms [N]",
                "AICE@1ms [N]",
            ],
            |g| {
                [
                    Metric::LesoN1Rms,
                    Metric::LesoN2Rms,
                    Metric::Aice100ms,
                    Metric::Aice1ms,
                ]
                .map(|m| stat(g.metrics.get(&m)))
                .to_vec()
            },
        );
        leso_growth(t, s, n, name);
        for (label, d) in [
            ("AICE@100ms", n.aice_100ms_doubles),
            ("AICE@1ms", n.aice_1ms_doubles),
        ] {
            let _ = writeln!(t, "{}.", doubling(label, d, axis));
        }
        t.push('\n');
    }
}

/// How the LESO's RMS error grows along the noise axis of `n`, or why that is not said.
fn leso_growth(t: &mut String, s: &ControllerSummary, n: &NoiseResponse, name: &str) {
    let axis = n.profile.axis;
    match (n.leso_slope, n.leso_growth) {
        (Some([a, b]), Some([ga, gb])) => {
            let _ = writeln!(
                t,
                "\nLESO error against {}: the RMS error grows by {} (n1) and {} (n2) per {} of noise \
                 (least squares over the levels that stayed up), x{} and x{} from the least to the most noise.",
                axis.name(),
                sig(a),
                sig(b),
                axis.unit(),
                sig(ga),
                sig(gb)
            );
        }
        _ if s.controller == ControllerKind::Hrntsmc => {
            let _ = writeln!(t, "\nLESO error: fewer than two noise levels stayed up.");
        }
        _ => {
            let _ = writeln!(t, "\nLESO error: the {name} has no observer.");
        }
    }
}

/// Where `label` (an AICE) doubles along the noise `axis`, as `d` says.
fn doubling(label: &str, d: Doubling, axis: Axis) -> String {
    match d {
        Doubling::At { noise, baseline } => format!(
            "{label} doubles at {} ≈ {} {} (from {} N at the least noise; linear between levels)",
            axis.name(),
            sig(noise),
            axis.unit(),
            sig(baseline)
        ),
        Doubling::Never {
            max_ratio,
            baseline,
        } => format!(
            "{label} does not double within the levels run (at most x{} of {} N)",
            sig(max_ratio),
            sig(baseline)
        ),
        Doubling::FallsFirst { noise } => format!(
            "{label}: every run fell at {} = {} before it doubled",
            axis.name(),
            sig(noise)
        ),
        Doubling::NoBaseline => {
            format!("{label}: no run stayed up at the least noise")
        }
    }
}

/// Writes every result file into `out` and returns their paths.
pub fn write_all(
    out: &Path,
    c: &Campaign,
    rows: &[Row],
    complete: bool,
    with_maps: bool,
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut put = |name: &str, text: &str| -> Result<()> {
        let p = out.join(name);
        write(&p, text)?;
        files.push(p);
        Ok(())
    };
    put("sweep.csv", &csv(c, rows))?;
    put("sweep.json", &json(c, rows, complete)?)?;
    put("points.csv", &points_csv(c, rows))?;
    let summaries = aggregate::summarise(c, rows);
    put(
        "summary.json",
        &format!("{}\n", serde_json::to_string_pretty(&summaries)?),
    )?;
    put("summary.txt", &summary_text(c, rows, &summaries))?;
    if with_maps {
        files.extend(maps::write(&out.join("maps"), c, rows)?);
    }
    Ok(files)
}
