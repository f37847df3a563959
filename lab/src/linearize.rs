//! `monitor linearize`: the closed loop linearised about the upright
//! (`common::linear`), printed as tables or JSON, and drawn as a pole-zero
//! plot (`pole_zero.png`).

use anyhow::{Context, Result};
use charts::style::{BLUE, GREY, RED};
use charts::{PoleZeroMap, Roots, plot_pole_zero};
use common::linear::{Analysis, LinearSystem, Observed, analyse, observe};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Options of `monitor linearize`.
#[derive(Debug, Clone, clap::Args)]
pub struct LinearizeArgs {
    /// The loop to linearise.
    #[command(flatten)]
    pub base: knobs::CaseArgs,
    /// Print the analysis as JSON on stdout instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Output directory for linearize.json and pole_zero.png.
    #[arg(long, default_value = "out/linearize")]
    pub out: PathBuf,
}

/// The analysis with what it was made from.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Linearized {
    /// The scenario's name.
    pub scenario: String,
    /// The analysis.
    #[serde(flatten)]
    pub analysis: Analysis,
    /// What the nonlinear loop does over the second half of the scenario, simulated in process.
    pub observed: Observed,
}

/// Runs the analysis and writes `linearize.json` and `pole_zero.png` into `a.out`.
pub fn linearize(a: &LinearizeArgs) -> Result<(Linearized, Vec<PathBuf>)> {
    let s = a.base.load()?;
    if !s.model_error.is_zero() {
        let e = s.model_error;
        let (field, value) = [
            ("m_p_pct", e.m_p_pct),
            ("m_t_pct", e.m_t_pct),
            ("l_pct", e.l_pct),
        ]
        .into_iter()
        .find(|(_, v)| *v != 0.0)
        .unwrap_or(("m_p_pct", e.m_p_pct));
        return Err(common::control::GainError {
            field: format!("model_error.{field}"),
            rule: "linearize analyses a controller whose model is the plant itself: remove model_error",
            value,
        }
        .into());
    }
    let l = Linearized {
        scenario: s.name.clone(),
        analysis: analyse(s.plant, s.plant_disturbance(), &s.controller),
        observed: observe(&s),
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let json = a.out.join("linearize.json");
    std::fs::write(&json, format!("{}\n", serde_json::to_string_pretty(&l)?))
        .with_context(|| format!("writing {}", json.display()))?;
    let png = a.out.join("pole_zero.png");
    plot(&png, &l).with_context(|| format!("writing {}", png.display()))?;
    Ok((l, vec![json, png]))
}

fn modes_table(t: &mut String, sys: &LinearSystem, mark: &[usize]) {
    let _ = writeln!(t, "\n{} (states {}):", sys.name, sys.states.join(", "));
    let _ = writeln!(
        t,
        "  {:>3} {:>24} {:>10} {:>10} {:>8}  {:<15} largest shares",
        "#", "eigenvalue [1/s]", "omega_n", "omega_d", "zeta", "class"
    );
    for (i, m) in sys.modes.iter().enumerate() {
        let mut top: Vec<(usize, f64)> = m.shares.iter().copied().enumerate().collect();
        top.sort_by(|x, y| y.1.total_cmp(&x.1));
        let top: Vec<String> = top
            .iter()
            .take(2)
            .map(|(k, v)| format!("{} {:.0}%", sys.states[*k], 100.0 * v))
            .collect();
        let _ = writeln!(
            t,
            "  {i:>3} {:>24} {:>10.4} {:>10.4} {:>8.4}  {:<15} {}{}",
            format!("{:+.4} {:+.4}j", m.re, m.im),
            m.omega_n,
            m.omega_d,
            m.zeta,
            m.class,
            top.join(", "),
            if mark.contains(&i) {
                "   <- only the non-Lipschitz terms can damp this"
            } else {
                ""
            }
        );
    }
}

/// The tables printed without `--json`.
pub fn table(l: &Linearized, files: &[PathBuf]) -> String {
    let an = &l.analysis;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{} linearised about the upright ({}).",
        an.controller.name().to_uppercase(),
        l.scenario
    );
    modes_table(&mut t, &an.plant, &[]);
    modes_table(&mut t, &an.equivalent, &[]);
    modes_table(&mut t, &an.lipschitz, &an.modes_to_damp);
    let _ = writeln!(t, "\nTerms left out (not Lipschitz at the upright):");
    for term in &an.non_lipschitz_terms {
        let _ = writeln!(t, "  - {term}");
    }
    for c in &an.channels {
        let z: Vec<String> = c
            .zeros
            .iter()
            .map(|z| format!("{:+.4} {:+.4}j", z[0], z[1]))
            .collect();
        let _ = writeln!(
            t,
            "zeros of {} {} -> {}: {}",
            c.system,
            c.input,
            c.output,
            if z.is_empty() {
                "none".to_owned()
            } else {
                z.join(", ")
            }
        );
    }
    let o = &l.observed;
    let _ = writeln!(
        t,
        "\nobserved in the nonlinear loop ({}), second half of the run: {} upward crossings of e3, \
         {:.4} rad/s; max |e3| {:.3e} m, max |e1| {:.3e} rad",
        if o.stable { "stayed up" } else { "FELL" },
        o.e3_crossings,
        o.e3_frequency_rad_s,
        o.e3_amplitude_m,
        o.e1_amplitude_rad
    );
    let _ = writeln!(
        t,
        "\nwrote {}",
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    t
}

/// Poles of the three systems and the zeros of each channel in the s-plane.
fn plot(path: &Path, l: &Linearized) -> Result<()> {
    let an = &l.analysis;
    let poles = [
        (&an.plant, GREY),
        (&an.equivalent, RED),
        (&an.lipschitz, BLUE),
    ]
    .map(|(sys, color)| Roots {
        label: sys.name.to_owned(),
        color,
        at: sys.modes.iter().map(|m| (m.re, m.im)).collect(),
    });
    let zeros: Vec<Roots> = an
        .channels
        .iter()
        .zip([GREY, BLUE])
        .map(|(ch, color)| Roots {
            label: format!("{} {} -> {}", ch.system, ch.input, ch.output),
            color,
            at: ch.zeros.iter().map(|z| (z[0], z[1])).collect(),
        })
        .collect();
    let title = format!(
        "Pole-zero map: {} ({})",
        an.controller.name().to_uppercase(),
        l.scenario
    );
    let map = PoleZeroMap {
        title: &title,
        poles: &poles,
        zeros: &zeros,
    };
    plot_pole_zero(path, &map)
}
