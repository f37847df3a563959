//! The paper's Figures 4-14 as PNG files, drawn as `charts`' time series from the
//! decimated traces of `monitor paper`.
//!
//! Figures 4-6, 7-9 and 12-14 overlay the three controllers' angle error e1,
//! cart error e3 and force u in cases 1, 2 and 3; case 3 also overlays the runs
//! under other readings (`PaperRun::variant`), dashed. Figures 10-11 set the
//! LESO's estimates of n1 and n2 against the truth in the case-2 HRNTSMC run.
//! A run that fell is marked "(fell)" and the y range follows the runs that
//! stayed up, so a diverged curve leaves the frame instead of flattening the
//! others. A figure none of whose runs is given is skipped.
//!
//! The charts they are drawn as (`charts::chart`: a time series with marks and a legend, in
//! `charts::style`, set in the embedded DejaVu Sans) are also what `monitor plot` draws a
//! recorded run with. Here: which runs, signals, labels and colours make each figure.

use crate::paper::{PaperRun, Trace};
use anyhow::{Context, Result};
use charts::style::{BLACK, BLUE, CYAN, GREEN, ORANGE, PURPLE, RED};
use charts::{Rgb, SIZE, Series, TimeFigure, TimeMarks, plot};
use common::control::ControllerKind;
use std::path::{Path, PathBuf};

/// Colours of the variant runs, in turn.
const VARIANT_COLORS: [Rgb; 3] = [ORANGE, PURPLE, CYAN];

/// Which signal a figure of Figures 4-9, 12-14 shows: file-name slug, what the
/// title says, y label and how to pick it from a trace.
type Signal = (
    &'static str,
    &'static str,
    &'static str,
    fn(&Trace) -> &[f64],
);

/// The three signals of each case, in the paper's order.
const SIGNALS: [Signal; 3] = [
    ("angle_error", "angle error e1", "e1 [rad]", |tr| {
        tr.e1.as_slice()
    }),
    ("cart_error", "cart error e3", "e3 [m]", |tr| {
        tr.e3.as_slice()
    }),
    ("force", "control force u", "u [N]", |tr| tr.u.as_slice()),
];

/// Writes Figures 4-14 into `dir` (which must exist) and returns the paths written.
pub fn write_paper_figures(dir: &Path, runs: &[PaperRun]) -> Result<Vec<PathBuf>> {
    write_figures(dir, runs, SIZE)
}

/// `write_paper_figures` at `size` [px] (the tests draw small ones: it is faster).
fn write_figures(dir: &Path, runs: &[PaperRun], size: (u32, u32)) -> Result<Vec<PathBuf>> {
    let mut figures: Vec<(String, String, &str, Vec<Series>)> = Vec::new();
    for (case, first) in [(1_u8, 4_usize), (2, 7), (3, 12)] {
        for (k, &(slug, what, y_label, pick)) in SIGNALS.iter().enumerate() {
            let n = first + k;
            figures.push((
                format!("fig{n:02}_case{case}_{slug}.png"),
                format!("Figure {n} — case {case}: {what}"),
                y_label,
                case_series(runs, case, pick),
            ));
        }
    }
    let hrntsmc = runs
        .iter()
        .find(|r| r.case == 2 && r.controller == ControllerKind::Hrntsmc && r.variant.is_none());
    if let Some(tr) = hrntsmc.map(|r| &r.trace) {
        let estimates = [
            (10, "n1", "n1 [rad/s²]", &tr.n1, &tr.n1_hat),
            (11, "n2", "n2 [m/s²]", &tr.n2, &tr.n2_hat),
        ];
        for (n, name, y_label, truth, estimate) in estimates {
            let curves = [
                (format!("{name} (true)"), truth, BLACK, false),
                (
                    format!("{name}_hat (HRNTSMC LESO)"),
                    estimate,
                    controller_color(ControllerKind::Hrntsmc),
                    true,
                ),
            ];
            figures.push((
                format!("fig{n}_case2_{name}_estimate.png"),
                format!("Figure {n} — case 2: LESO estimate of the lumped disturbance {name}"),
                y_label,
                curves
                    .into_iter()
                    .map(|(label, y, color, dashed)| Series {
                        label,
                        t: &tr.t,
                        y,
                        color,
                        dashed,
                        bounds: true,
                    })
                    .collect(),
            ));
        }
    }
    figures.sort_by(|a, b| a.0.cmp(&b.0));
    let mut written = Vec::new();
    for (file, title, y_label, series) in figures.into_iter().filter(|f| !f.3.is_empty()) {
        let path = dir.join(&file);
        let figure = TimeFigure {
            title: &title,
            subtitle: None,
            y_label,
            series: &series,
            marks: &TimeMarks::default(),
            t_range: None,
        };
        plot(&path, size, &figure).with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// The curves of one signal in one case: the three controllers, then (in case 3)
/// every variant run, dashed.
fn case_series(runs: &[PaperRun], case: u8, pick: fn(&Trace) -> &[f64]) -> Vec<Series<'_>> {
    let defaults = ControllerKind::ALL.iter().filter_map(|&k| {
        let run = runs
            .iter()
            .find(|r| r.case == case && r.controller == k && r.variant.is_none());
        run.map(|r| (r, controller_color(k)))
    });
    let variants = runs
        .iter()
        .filter(|r| case == 3 && r.case == case && r.variant.is_some());
    let variants = variants
        .zip(VARIANT_COLORS.iter().cycle())
        .map(|(r, &c)| (r, c));
    defaults
        .chain(variants)
        .map(|(r, color)| {
            let name = r.controller.name().to_uppercase();
            let label = r.variant.map_or(name.clone(), |v| format!("{name}, {v}"));
            let fell = if r.summary.stats.stable {
                ""
            } else {
                " (fell)"
            };
            Series {
                label: label + fell,
                t: &r.trace.t,
                y: pick(&r.trace),
                color,
                dashed: r.variant.is_some(),
                bounds: r.summary.stats.stable,
            }
        })
        .collect()
}

/// The line colour of a controller.
fn controller_color(k: ControllerKind) -> Rgb {
    match k {
        ControllerKind::Chsmc => RED,
        ControllerKind::Hntsmc => BLUE,
        ControllerKind::Hrntsmc => GREEN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::PaperRun;
    use common::scenario::Scenario;

    /// A trace of `n` points over 2 s with e1, e3, u, n1, n2 from `f` and estimates near them.
    fn trace(n: usize, f: impl Fn(f64) -> f64) -> Trace {
        let t: Vec<f64> = (0..n).map(|i| 2.0 * i as f64 / (n - 1) as f64).collect();
        let y: Vec<f64> = t.iter().map(|&t| f(t)).collect();
        let hat: Vec<f64> = y.iter().map(|v| 0.9 * v).collect();
        Trace {
            e1: y.iter().map(|v| 0.1 * v).collect(),
            e3: y.clone(),
            u: y.iter().map(|v| 10.0 * v).collect(),
            n1: y.clone(),
            n2: y,
            n1_hat: hat.clone(),
            n2_hat: hat,
            t,
        }
    }

    /// The eleven files, in order.
    const FILES: [&str; 11] = [
        "fig04_case1_angle_error.png",
        "fig05_case1_cart_error.png",
        "fig06_case1_force.png",
        "fig07_case2_angle_error.png",
        "fig08_case2_cart_error.png",
        "fig09_case2_force.png",
        "fig10_case2_n1_estimate.png",
        "fig11_case2_n2_estimate.png",
        "fig12_case3_angle_error.png",
        "fig13_case3_cart_error.png",
        "fig14_case3_force.png",
    ];

    #[test]
    fn writes_all_eleven_figures_as_png() {
        let mut s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        s.duration_s = 2.0;
        let summary = common::sim::simulate(&s, |_| {});
        let run = |controller, case, variant, stable, f: &dyn Fn(f64) -> f64| {
            let mut summary = summary;
            summary.stats.stable = stable;
            let trace = trace(200, f);
            PaperRun {
                controller,
                case,
                variant,
                summary,
                trace,
            }
        };
        let mut runs = Vec::new();
        for case in 1..=3_u8 {
            for (i, k) in ControllerKind::ALL.into_iter().enumerate() {
                let decay = move |t: f64| (-(t + i as f64)).exp() * (5.0 * t).cos();
                // The case-3 HRNTSMC falls and diverges: it must not set the y range.
                runs.push(if case == 3 && k == ControllerKind::Hrntsmc {
                    run(k, case, None, false, &|t| (8.0 * t).exp())
                } else {
                    run(k, case, None, true, &decay)
                });
            }
        }
        runs.push(run(
            ControllerKind::Hrntsmc,
            3,
            Some("LESO from x(0)"),
            true,
            &|t| (-t).exp(),
        ));

        let dir = std::env::temp_dir().join(format!("pendulum-figures-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Small figures: drawing 1000x600 ones takes ~0.5 s each in a debug build.
        let files = write_figures(&dir, &runs, (400, 240)).unwrap();
        let expected: Vec<PathBuf> = FILES.iter().map(|f| dir.join(f)).collect();
        assert_eq!(files, expected);
        for f in &files {
            let png = std::fs::read(f).unwrap();
            assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", f.display());
            // IHDR: width and height, big-endian, at bytes 16-23.
            assert_eq!(png[16..24], [0, 0, 1, 144, 0, 0, 0, 240], "{}", f.display());
        }
        // A missing directory is an error naming the file, not a panic.
        let err = write_figures(&dir.join("missing"), &runs, (400, 240)).unwrap_err();
        assert!(
            format!("{err:#}").contains("missing/fig04_case1_angle_error.png: "),
            "{err:#}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_run_skips_its_figures() {
        let dir = std::env::temp_dir();
        assert!(write_paper_figures(&dir, &[]).unwrap().is_empty());
    }
}
