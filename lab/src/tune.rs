//! `monitor tune`: searches a controller's gains (and the HRNTSMC's LESO
//! schedule) with CMA-ES against the four Table 4 indexes, in process, on
//! every core.
//!
//! The pure half (the box, the objective, one candidate's runs) is
//! `common::design`. Here: the CMA-ES loop (`cmaes`, which evaluates each
//! generation in parallel with rayon), the stop on budget, convergence or
//! Ctrl-C (the best so far is kept and written), and the outputs:
//! - `tuned.toml`: the tuned case as a scenario `monitor run --scenario` accepts,
//!   and `tuned-<name>.toml` for each robust scenario;
//! - `tune.json`: the problem, the paper's gains and the best candidate with
//!   their indexes, and the search history. It is a function of the options
//!   alone: the same options and seed give the same bytes (wall time is
//!   kept out of it, in `tune-timing.json`);
//! - `convergence.png`: every feasible score and the best so far against the
//!   evaluation count.

use crate::paper::published;
use anyhow::{Context, Result, bail};
use charts::{Convergence, plot_convergence};
use cmaes::{CMAESOptions, DVector};
use common::control::ControllerKind;
use common::design::{Candidate, Objective, Problem, ReferenceKind, RunOutcome, Space};
use common::scenario::Scenario;
use runtime::Shutdown;
use serde::Serialize;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Options of `monitor tune`.
#[derive(Debug, Clone, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct TuneArgs {
    /// The case to tune, and the start gains.
    #[command(flatten)]
    pub base: knobs::CaseArgs,
    /// An objective TOML: aggregate, tie_break, reference, weights, bounds
    /// (see docs/controller-design.md). Default: the worst ratio to the paper's gains.
    #[arg(long)]
    pub objective: Option<PathBuf>,
    /// Number of candidate evaluations (each runs every scenario once); 0 scores
    /// the start gains in every scenario without searching.
    #[arg(long, default_value_t = 1500)]
    pub budget: u64,
    /// Fault scenarios (TOML files, comma-separated or repeated) scored with
    /// the tuned case: the score is the worst over all of them.
    #[arg(long, value_delimiter = ',')]
    pub robust: Vec<PathBuf>,
    /// Run each robust scenario with this many seeds (its own seed, +1, ...).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub robust_seeds: u64,
    /// Output directory.
    #[arg(long, default_value = "out/tune")]
    pub out: PathBuf,
    /// Seed of the search (not of the scenarios' noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Shorten every scenario to this length (e.g. 20s); default the scenario's.
    #[arg(long, value_parser = humantime::parse_duration)]
    pub duration: Option<Duration>,
    /// Initial CMA-ES step, as a fraction of each dimension's range.
    #[arg(long, default_value_t = 0.15, value_parser = parse_sigma)]
    pub sigma: f64,
    /// CMA-ES population per generation (default 4 + 3 ln n).
    #[arg(long)]
    pub population: Option<usize>,
    /// Print tune.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// No progress lines on stderr.
    #[arg(long)]
    pub quiet: bool,
}

fn parse_sigma(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!("{v}: must be within (0, 1]"))
    }
}

/// One scenario of the problem, as tune.json names it.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioEntry {
    /// Its name.
    pub name: String,
    /// Where it came from: the tuned case, or a robust file.
    pub source: String,
    /// Its seed.
    pub seed: u64,
    /// Its duration [s].
    pub duration_s: f64,
    /// Whether any fault is injected.
    pub faults: bool,
    /// What the ratios are taken against: "paper_gains" or "published".
    pub reference_source: &'static str,
    /// The reference indexes, by name.
    pub reference: Indexes,
}

/// The four indexes by name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Indexes {
    /// IAE x1 [rad].
    pub iae_x1: f64,
    /// IAE x3 [m].
    pub iae_x3: f64,
    /// ECI [N].
    pub eci: f64,
    /// AICE with u every 100 ms [N].
    pub aice_100ms: f64,
}

impl From<[f64; 4]> for Indexes {
    fn from(v: [f64; 4]) -> Self {
        Self {
            iae_x1: v[0],
            iae_x3: v[1],
            eci: v[2],
            aice_100ms: v[3],
        }
    }
}

/// A candidate as tune.json shows it.
#[derive(Debug, Clone, Serialize)]
pub struct CandidateEntry {
    /// Evaluation number (0 is the start, the paper's gains).
    pub evaluation: usize,
    /// The score the optimiser minimised.
    pub score: f64,
    /// Feasible in every scenario.
    pub feasible: bool,
    /// Better than the reference on every index in every scenario.
    pub beats_reference: bool,
    /// The searched values by name.
    pub values: std::collections::BTreeMap<String, f64>,
    /// The full gain set.
    pub gains: common::control::Gains,
    /// One run per scenario, in the order of `scenarios`.
    pub runs: Vec<RunEntry>,
}

/// One scenario's run of a candidate.
#[derive(Debug, Clone, Serialize)]
pub struct RunEntry {
    /// The scenario.
    pub scenario: String,
    /// Its indexes.
    pub indexes: Indexes,
    /// Its ratios to the reference.
    pub ratios: Indexes,
    /// AICE with u every 1 ms [N].
    pub aice_1ms: f64,
    /// Largest |u| applied [N].
    pub max_abs_u: f64,
    /// Peak |e3| [m].
    pub peak_cart_error: f64,
    /// Eq-24 guard activations.
    pub guard_activations: u64,
    /// How long it stayed up [s].
    pub survived_s: f64,
    /// Why the run is infeasible, if it is.
    pub infeasible: Option<common::design::Infeasible>,
}

/// One generation of the search.
#[derive(Debug, Clone, Serialize)]
pub struct Generation {
    /// Generation number, from 1.
    pub generation: usize,
    /// Evaluations so far (the start not counted).
    pub evaluations: usize,
    /// CMA-ES step size (in box coordinates, each dimension's range being 1).
    pub sigma: f64,
    /// Best score so far, the start included.
    pub best_so_far: f64,
    /// Every score of this generation, ascending.
    pub scores: Vec<f64>,
}

/// Everything `tune.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct TuneResult {
    /// The controller.
    pub controller: ControllerKind,
    /// The paper case tuned, if it is one.
    pub case: Option<u8>,
    /// The search's options.
    pub options: OptionsEntry,
    /// The objective.
    pub objective: Objective,
    /// The box.
    pub space: Space,
    /// The scenarios scored, the tuned case first.
    pub scenarios: Vec<ScenarioEntry>,
    /// The published indexes of the case (Tables 3-5), if it is a paper case.
    pub published: Option<Indexes>,
    /// The start: the paper's gains (or the scenario's).
    pub start: CandidateEntry,
    /// The best candidate found (the start if nothing beat it).
    pub best: CandidateEntry,
    /// Whether the best beats the published indexes in the tuned case on all four.
    pub best_beats_published: Option<bool>,
    /// Why the search stopped: "budget", "interrupted" or CMA-ES's own reasons.
    pub stopped: String,
    /// Evaluations run (the start not counted).
    pub evaluations: usize,
    /// Feasible evaluations among them.
    pub feasible_evaluations: usize,
    /// The history, one entry per generation.
    pub history: Vec<Generation>,
}

/// The search's options, as recorded.
#[derive(Debug, Clone, Serialize)]
pub struct OptionsEntry {
    /// Evaluation budget.
    pub budget: u64,
    /// Search seed.
    pub seed: u64,
    /// Initial step.
    pub sigma: f64,
    /// Population per generation.
    pub population: usize,
    /// Seeds per robust scenario.
    pub robust_seeds: u64,
}

/// The wall-clock side of a search: kept out of `tune.json`, which must not vary.
#[derive(Debug, Clone, Serialize)]
pub struct TuneTiming {
    /// Wall time of the search [s].
    pub wall_s: f64,
    /// Evaluations per second.
    pub evaluations_per_s: f64,
    /// Simulated plant seconds per wall second, over every scenario run.
    pub simulated_s_per_s: f64,
    /// Threads the evaluations ran on.
    pub threads: usize,
}

/// What `tune` returns to the command line.
pub struct Outcome {
    /// The result (as written to tune.json).
    pub result: TuneResult,
    /// Wall-clock figures.
    pub timing: TuneTiming,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Stopped by Ctrl-C or SIGTERM.
    pub interrupted: bool,
}

/// The problem's scenarios: the tuned case, then each robust file times each seed.
fn scenarios(a: &TuneArgs) -> Result<Vec<(Scenario, String)>> {
    let mut base = a.base.load()?;
    let source = a.base.source();
    if let Some(d) = a.duration {
        base.duration_s = d.as_secs_f64();
    }
    base.validate().context("the scenario to tune")?;
    let kind = base.controller.kind();
    let mut out = vec![(base.clone(), source)];
    for path in &a.robust {
        let mut s = runtime::load_scenario(path)?;
        anyhow::ensure!(
            s.controller.kind() == kind,
            "{}: its controller is {}, but the tuned one is {kind}",
            path.display(),
            s.controller.kind()
        );
        if let Some(d) = a.duration {
            s.duration_s = d.as_secs_f64();
        }
        // The gains under test come from the tuned case (its start, then each candidate).
        s.controller = base.controller;
        let stem = path
            .file_stem()
            .map_or_else(|| "robust".into(), |s| s.to_string_lossy().into_owned());
        for k in 0..a.robust_seeds {
            let mut s = s.clone();
            s.seed = s.seed.wrapping_add(k);
            s.name = if a.robust_seeds > 1 {
                format!("{stem}-seed{}", s.seed)
            } else {
                stem.clone()
            };
            s.validate()
                .with_context(|| format!("robust scenario {}", path.display()))?;
            out.push((s, path.display().to_string()));
        }
    }
    Ok(out)
}

/// The reference of one scenario: the start gains' indexes, or the published
/// table where asked for or where the start falls.
fn reference(
    s: &Scenario,
    start: &RunOutcome,
    kind: ReferenceKind,
) -> Result<([f64; 4], &'static str)> {
    let table = s.case.map(|c| published(s.controller.kind(), c));
    match (kind, start.infeasible, table) {
        (ReferenceKind::PaperGains, None, _) => Ok((start.indexes, "paper_gains")),
        (_, _, Some(t)) => Ok((t, "published")),
        (ReferenceKind::Published, ..) => bail!(
            "scenario {}: reference = \"published\" needs a paper case (1-3)",
            s.name
        ),
        (ReferenceKind::PaperGains, Some(why), None) => bail!(
            "scenario {}: the start gains are infeasible there ({why:?}) and it is no paper case, \
             so there is no reference to score against",
            s.name
        ),
    }
}

fn entry(problem: &Problem, names: &[String], c: &Candidate, evaluation: usize) -> CandidateEntry {
    let runs = c
        .runs
        .iter()
        .zip(&c.evaluation.ratios)
        .zip(names)
        .map(|((r, ratios), name)| RunEntry {
            scenario: name.clone(),
            indexes: r.indexes.into(),
            ratios: (*ratios).into(),
            aice_1ms: r.aice_1ms,
            max_abs_u: r.max_abs_u,
            peak_cart_error: r.peak_cart_error,
            guard_activations: r.guard_activations,
            survived_s: r.survived_s,
            infeasible: r.infeasible,
        })
        .collect();
    CandidateEntry {
        evaluation,
        score: c.evaluation.score,
        feasible: c.evaluation.feasible,
        beats_reference: beats(c),
        values: problem
            .space
            .dims
            .iter()
            .zip(&c.values)
            .map(|(d, v)| (d.name.clone(), *v))
            .collect(),
        gains: c.gains,
        runs,
    }
}

/// Feasible and below the reference on every weighted index in every scenario.
fn beats(c: &Candidate) -> bool {
    c.evaluation.feasible
        && c.evaluation
            .ratios
            .iter()
            .all(|r| r.iter().all(|&v| v < 1.0))
}

fn key(z: &[f64]) -> Vec<u64> {
    z.iter().map(|v| v.to_bits()).collect()
}

/// The problem a search solves, with what tune.json says of its scenarios.
struct Setup {
    /// The scenarios, the tuned case first, each with where it came from.
    named: Vec<(Scenario, String)>,
    /// Their names.
    names: Vec<String>,
    /// Their entries in tune.json.
    entries: Vec<ScenarioEntry>,
    /// The problem: the scenarios, the box, the objective and the references.
    problem: Problem,
}

/// The objective: `a.objective`'s file, or the default.
fn objective(a: &TuneArgs) -> Result<Objective> {
    match &a.objective {
        Some(p) => {
            let text = runtime::read_text(p, "objective file", runtime::MAX_INPUT_BYTES)?;
            Objective::from_toml_str(&text).with_context(|| p.display().to_string())
        }
        None => Ok(Objective::default()),
    }
}

/// The problem of `a`, each scenario's reference taken from the start gains' runs (on every
/// core); creates the output directory first.
fn setup(a: &TuneArgs) -> Result<Setup> {
    let objective = objective(a)?;
    let named = scenarios(a)?;
    let base = named[0].0.controller;
    let bounds = objective.bounds.iter().map(|(k, v)| (k.as_str(), *v));
    let space = Space::with_bounds(base.kind(), bounds)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;

    // The start's runs give the references.
    let start_runs: Vec<RunOutcome> =
        crate::parallel::map(&named, 0, |(s, _)| common::design::run_candidate(s, &base))?;
    let mut references = Vec::new();
    let mut entries = Vec::new();
    for ((s, source), r) in named.iter().zip(&start_runs) {
        let (refs, from) = reference(s, r, objective.reference)?;
        references.push(refs);
        entries.push(ScenarioEntry {
            name: s.name.clone(),
            source: source.clone(),
            seed: s.seed,
            duration_s: s.duration_s,
            faults: s.faults.any(),
            reference_source: from,
            reference: refs.into(),
        });
    }
    let problem = Problem {
        scenarios: named.iter().map(|(s, _)| s.clone()).collect(),
        space,
        objective,
        base,
        references,
    };
    Ok(Setup {
        names: named.iter().map(|(s, _)| s.name.clone()).collect(),
        named,
        entries,
        problem,
    })
}

/// A search's course: what tune.json's counts and history, the convergence plot and
/// tune-timing.json are made of.
struct Search {
    /// Candidates per generation.
    population: usize,
    /// The best candidate so far, the start included.
    best: Candidate,
    /// The evaluation it was found at (0: the start).
    best_eval: usize,
    /// Evaluations run (the start not counted).
    seen: usize,
    /// Feasible evaluations among them.
    feasible: usize,
    /// Each evaluation's number and score, in order.
    evaluated: Vec<(usize, f64)>,
    /// One entry per generation.
    history: Vec<Generation>,
    /// Why the search stopped.
    stopped: String,
    /// Plant time simulated, every scenario run of every candidate [s].
    simulated_s: f64,
    /// Wall time of the search [s].
    wall_s: f64,
}

impl Search {
    /// Counts in one generation's candidates, in their fixed order, at CMA-ES step `sigma`.
    fn record(&mut self, generation: &[Candidate], sigma: f64) {
        for c in generation {
            self.seen += 1;
            self.simulated_s += c.runs.iter().map(|r| r.survived_s).sum::<f64>();
            self.feasible += usize::from(c.evaluation.feasible);
            self.evaluated.push((self.seen, c.evaluation.score));
            if c.evaluation.score < self.best.evaluation.score {
                self.best = c.clone();
                self.best_eval = self.seen;
            }
        }
        self.history.push(Generation {
            generation: self.history.len() + 1,
            evaluations: self.seen,
            sigma,
            best_so_far: self.best.evaluation.score,
            scores: generation.iter().map(|c| c.evaluation.score).collect(),
        });
    }

    /// The progress line on stderr.
    fn progress(&self) {
        eprintln!(
            "tune: generation {}, {} evaluations, best {:.4}{}",
            self.history.len(),
            self.seen,
            self.best.evaluation.score,
            if beats(&self.best) {
                " (beats the reference)"
            } else {
                ""
            }
        );
    }

    /// Its wall-clock figures.
    fn timing(&self) -> TuneTiming {
        TuneTiming {
            wall_s: self.wall_s,
            evaluations_per_s: self.seen as f64 / self.wall_s.max(1e-9),
            simulated_s_per_s: self.simulated_s / self.wall_s.max(1e-9),
            threads: std::thread::available_parallelism().map_or(1, usize::from),
        }
    }
}

/// The candidates evaluated since the last call, in a fixed order (score, then coordinates).
fn drain(cache: &Mutex<HashMap<Vec<u64>, Candidate>>) -> Vec<Candidate> {
    let mut generation: Vec<Candidate> = cache
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .drain()
        .map(|(_, c)| c)
        .collect();
    generation.sort_by(|x, y| {
        x.evaluation
            .score
            .total_cmp(&y.evaluation.score)
            .then_with(|| key(&x.z).cmp(&key(&y.z)))
    });
    generation
}

/// CMA-ES from `start`, a generation at a time on every core, until the budget is spent,
/// CMA-ES stops or `shutdown` is asked for.
fn search(
    a: &TuneArgs,
    problem: &Problem,
    start: Candidate,
    shutdown: &Shutdown,
) -> Result<Search> {
    let budget = usize::try_from(a.budget).unwrap_or(usize::MAX);
    let n = problem.space.len();
    let population = a
        .population
        .unwrap_or_else(|| 4 + (3.0 * (n as f64).ln()).floor() as usize);
    let cache: Mutex<HashMap<Vec<u64>, Candidate>> = Mutex::new(HashMap::new());
    let objective_fn = |x: &DVector<f64>| -> f64 {
        if shutdown.requested() {
            // Finish the generation at once; its candidates are not kept.
            return common::design::objective::INFEASIBLE * 10.0;
        }
        let c = problem.evaluate(x.as_slice());
        let score = c.evaluation.score;
        cache
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .insert(key(&c.z), c);
        score
    };
    let mut cma = CMAESOptions::new(start.z.clone(), a.sigma)
        .population_size(population)
        .seed(a.seed)
        .max_function_evals(usize::MAX)
        .build(objective_fn)
        .map_err(|e| anyhow::anyhow!("setting up CMA-ES: {e:?}"))?;

    let t0 = Instant::now();
    let mut s = Search {
        population,
        best: start,
        best_eval: 0,
        seen: 0,
        feasible: 0,
        evaluated: Vec::new(),
        history: Vec::new(),
        stopped: String::from("budget"),
        simulated_s: 0.0,
        wall_s: 0.0,
    };
    while s.seen < budget {
        let term = cma.next_parallel();
        if shutdown.requested() {
            "interrupted".clone_into(&mut s.stopped);
            break;
        }
        s.record(&drain(&cache), cma.sigma());
        if !a.quiet && (s.history.len() % 10 == 1 || s.seen >= budget) {
            s.progress();
        }
        if let Some(t) = term {
            s.stopped = format!("cma-es: {:?}", t.reasons);
            break;
        }
    }
    s.wall_s = t0.elapsed().as_secs_f64();
    Ok(s)
}

/// What tune.json holds, from the problem, its start and the search.
fn result(a: &TuneArgs, setup: &Setup, start: &Candidate, s: &Search) -> TuneResult {
    let problem = &setup.problem;
    let kind = problem.base.kind();
    let published_case = problem.scenarios[0]
        .case
        .map(|c| Indexes::from(published(kind, c)));
    let best_beats_published = published_case.map(|p| {
        let b = &s.best.runs[0];
        s.best.evaluation.feasible
            && b.indexes
                .iter()
                .zip([p.iae_x1, p.iae_x3, p.eci, p.aice_100ms])
                .all(|(ours, theirs)| *ours < theirs)
    });
    TuneResult {
        controller: kind,
        case: problem.scenarios[0].case,
        options: OptionsEntry {
            budget: a.budget,
            seed: a.seed,
            sigma: a.sigma,
            population: s.population,
            robust_seeds: a.robust_seeds,
        },
        objective: problem.objective.clone(),
        space: problem.space.clone(),
        scenarios: setup.entries.clone(),
        published: published_case,
        start: entry(problem, &setup.names, start, 0),
        best: entry(problem, &setup.names, &s.best, s.best_eval),
        best_beats_published,
        stopped: s.stopped.clone(),
        evaluations: s.seen,
        feasible_evaluations: s.feasible,
        history: s.history.clone(),
    }
}

/// Runs the search and writes its files into `a.out`: the problem, its start, the search,
/// the files.
pub fn tune(a: &TuneArgs, shutdown: &Shutdown) -> Result<Outcome> {
    let setup = setup(a)?;
    let problem = &setup.problem;
    let z0 = problem.start();
    let start = problem.evaluate_gains(z0.clone(), problem.space.values(&z0), problem.base);
    let search = search(a, problem, start.clone(), shutdown)?;
    let result = result(a, &setup, &start, &search);
    let timing = search.timing();
    let files = write_outputs(a, &setup, &search, &result, &timing)?;
    Ok(Outcome {
        result,
        timing,
        files,
        interrupted: search.stopped == "interrupted",
    })
}

/// Writes tuned.toml (and a tuned-<name>.toml per robust scenario), tune.json,
/// tune-timing.json and convergence.png into `a.out`.
fn write_outputs(
    a: &TuneArgs,
    setup: &Setup,
    search: &Search,
    result: &TuneResult,
    timing: &TuneTiming,
) -> Result<Vec<PathBuf>> {
    let best = &search.best;
    let mut files = Vec::new();
    let mut write = |name: &str, text: &str| -> Result<()> {
        let p = a.out.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
        files.push(p);
        Ok(())
    };
    for (i, (s, _)) in setup.named.iter().enumerate() {
        let mut tuned = s.clone();
        tuned.controller = best.gains;
        tuned.name = format!("{}-tuned", s.name);
        tuned
            .validate()
            .context("the tuned scenario fails validation")?;
        let r = &best.runs[i];
        let mut text = String::new();
        let _ = writeln!(
            text,
            "# Tuned by `monitor tune` ({} evaluations, seed {}, score {:.6}; {}).",
            result.evaluations,
            result.options.seed,
            best.evaluation.score,
            if beats(best) {
                "better than the reference on all four indexes in every scenario scored"
            } else {
                "NOT better than the reference on all four indexes"
            }
        );
        let _ = writeln!(
            text,
            "# In process here: IAE x1 {:e}, IAE x3 {:e}, ECI {:e}, AICE@100ms {:e}.\n# Run it: monitor run --clock lockstep --scenario <this file>\n",
            r.indexes[0], r.indexes[1], r.indexes[2], r.indexes[3]
        );
        text.push_str(&tuned.to_toml_string());
        let name = if i == 0 {
            "tuned.toml".to_owned()
        } else {
            format!("tuned-{}.toml", s.name)
        };
        write(&name, &text)?;
    }
    write(
        "tune.json",
        &format!("{}\n", serde_json::to_string_pretty(result)?),
    )?;
    write(
        "tune-timing.json",
        &format!("{}\n", serde_json::to_string_pretty(timing)?),
    )?;
    let png = a.out.join("convergence.png");
    plot(&png, &setup.problem, result, &search.evaluated)
        .with_context(|| format!("writing {}", png.display()))?;
    files.push(png);
    Ok(files)
}

/// Every feasible score, the best so far and the reference against the evaluation count.
fn plot(
    path: &Path,
    problem: &Problem,
    result: &TuneResult,
    evaluated: &[(usize, f64)],
) -> Result<()> {
    let title = format!(
        "monitor tune: {} {}, {} evaluations",
        problem.base.kind().name().to_uppercase(),
        result.case.map_or_else(
            || problem.scenarios[0].name.clone(),
            |c| format!("case {c}")
        ),
        result.evaluations
    );
    let chart = Convergence {
        title: &title,
        y_label: "score (worst index ratio to the reference)",
        scores: evaluated,
        start: result.start.score,
        infeasible: common::design::objective::INFEASIBLE,
        reference: (1.0, "1 = the reference on the worst index"),
    };
    plot_convergence(path, &chart)
}

/// The table printed without `--json`.
pub fn table(o: &Outcome) -> String {
    let r = &o.result;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{} {}: {} evaluations ({} feasible), stopped: {}; best at evaluation {}, score {:.4}\n",
        r.controller.name().to_uppercase(),
        r.case
            .map_or_else(|| "scenario".to_owned(), |c| format!("case {c}")),
        r.evaluations,
        r.feasible_evaluations,
        r.stopped,
        r.best.evaluation,
        r.best.score
    );
    let row = |t: &mut String, label: &str, v: &Indexes, extra: &str| {
        let _ = writeln!(
            t,
            "  {label:<22} {:>10.5} {:>10.5} {:>10.5} {:>12.5}  {extra}",
            v.iae_x1, v.iae_x3, v.eci, v.aice_100ms
        );
    };
    for (i, s) in r.scenarios.iter().enumerate() {
        let _ = writeln!(
            t,
            "{}{}:\n  {:<22} {:>10} {:>10} {:>10} {:>12}",
            common::text::printable(&s.name),
            if s.faults { " (faults)" } else { "" },
            "",
            "IAE x1",
            "IAE x3",
            "ECI",
            "AICE@100ms"
        );
        if let (0, Some(p)) = (i, &r.published) {
            row(&mut t, "published", p, "");
        }
        for (label, c) in [("start", &r.start), ("tuned", &r.best)] {
            let run = &c.runs[i];
            let status = match run.infeasible {
                None => format!("max|u| {:.2} N", run.max_abs_u),
                Some(why) => format!("INFEASIBLE: {why:?}"),
            };
            row(&mut t, label, &run.indexes, &status);
        }
        let _ = writeln!(
            t,
            "  {:<22} {:>10.3} {:>10.3} {:>10.3} {:>12.3}  (reference: {})",
            "tuned / reference",
            r.best.runs[i].ratios.iae_x1,
            r.best.runs[i].ratios.iae_x3,
            r.best.runs[i].ratios.eci,
            r.best.runs[i].ratios.aice_100ms,
            s.reference_source
        );
    }
    let _ = writeln!(
        t,
        "\nbetter than the reference on all four indexes in every scenario: {}",
        if r.best.beats_reference { "yes" } else { "no" }
    );
    if let Some(b) = r.best_beats_published {
        let _ = writeln!(
            t,
            "better than the published table on all four: {}",
            if b { "yes" } else { "no" }
        );
    }
    let _ = writeln!(t, "\ntuned values:");
    for (name, v) in &r.best.values {
        let _ = writeln!(t, "  {name:<16} {v:.6}");
    }
    let _ = writeln!(
        t,
        "\n{:.1} s wall, {:.1} evaluations/s on {} threads; wrote {}",
        o.timing.wall_s,
        o.timing.evaluations_per_s,
        o.timing.threads,
        o.files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    t
}
