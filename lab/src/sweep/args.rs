//! The options of `monitor sweep`, and the campaign file they may start from.
//! Flags override the file, field by field; an axis given as a flag replaces
//! the file's values of that axis.

use anyhow::{Context, Result};
use common::campaign::{Axis, Campaign, Method, Sampling, Shard, Spec, Values};
use common::control::ControllerKind;
use common::faults::JitterKind;
use common::safety::Safety;
use common::scenario::Scenario;
use knobs::AxisArgs;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Options of `monitor sweep`.
#[derive(Debug, Clone, clap::Args)]
#[command(allow_negative_numbers = true)]
#[allow(clippy::struct_excessive_bools)] // independent command-line switches
pub struct SweepArgs {
    /// A campaign file (TOML): base, controllers, seeds, sampling and axes
    /// (see docs/stress.md). The flags below override it.
    #[arg(long)]
    pub campaign: Option<PathBuf>,
    /// Paper case 1, 2 or 3 of the base scenario [default: 2].
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3), conflicts_with = "scenario")]
    pub case: Option<u8>,
    /// A base scenario file instead of a paper case.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Controller: chsmc, hntsmc, hrntsmc, a comma-separated list, or all [default: hrntsmc].
    #[arg(long)]
    pub controller: Option<String>,
    /// Seeds per point (the base seed, +1, ...) [default: 1].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub seeds: Option<u64>,
    /// Length of every run (e.g. 100s) [default: the scenario's].
    #[arg(long, value_parser = humantime::parse_duration)]
    pub duration: Option<Duration>,
    /// How points are chosen [default: grid].
    #[arg(long, value_parser = parse_method)]
    pub sampling: Option<Method>,
    /// Number of points for random and lhs sampling.
    #[arg(long)]
    pub samples: Option<u64>,
    /// Seed of the random and lhs draws, and of the lockstep check's sample [default: 1].
    #[arg(long)]
    pub sample_seed: Option<u64>,
    /// Jitter distribution of the jitter axes: uniform or exponential [default: uniform].
    #[arg(long, value_parser = knobs::parse_jitter)]
    pub jitter: Option<JitterKind>,

    /// The axes, one option each from the knobs' table (`common::knob`): a range A..B:S, a
    /// continuous range A..B, a list a,b,c, or one value.
    #[command(flatten)]
    pub axes: AxisArgs,

    /// Output directory.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Run one deterministic slice of the campaign: the runs r with r % N == i.
    #[arg(long, value_parser = Shard::parse)]
    pub shard: Option<Shard>,
    /// Continue the campaign in --out: skip the runs it has finished (or
    /// start it, if there is none yet).
    #[arg(long)]
    pub resume: bool,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Runs re-run through the real processes in lockstep and checked bit for
    /// bit against their rows (a sample over the whole campaign; each shard
    /// checks its part) [default: 2].
    #[arg(long)]
    pub check: Option<u64>,
    /// No lockstep check of a sample (the same as --check 0).
    #[arg(long, conflicts_with = "check")]
    pub no_check: bool,
    /// These runs (by number, comma-separated) are checked in lockstep too,
    /// e.g. one that fell: `monitor sweep --resume --check 0 --check-runs 41 ...`;
    /// with --shard, each shard checks those it owns.
    #[arg(long, value_delimiter = ',')]
    pub check_runs: Vec<u64>,
    /// Skip the heat maps.
    #[arg(long)]
    pub no_maps: bool,
    /// No progress bar or messages on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Directory of plant-proc and controller-proc for the check (default: next to this binary).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
}

fn parse_method(s: &str) -> Result<Method, String> {
    [Method::Grid, Method::Random, Method::Lhs]
        .into_iter()
        .find(|m| m.name() == s)
        .ok_or_else(|| format!("'{s}' is not one of grid, random, lhs"))
}

/// A campaign file. Every field is optional; flags override them.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignFile {
    /// Paper case of the base scenario.
    case: Option<u8>,
    /// A base scenario file, relative to the campaign file.
    scenario: Option<PathBuf>,
    /// A controller name, "all", or a list of names.
    controller: Option<ControllerList>,
    seeds: Option<u64>,
    /// A run length, e.g. "100s".
    duration: Option<String>,
    sampling: Option<String>,
    samples: Option<u64>,
    sample_seed: Option<u64>,
    jitter: Option<String>,
    check: Option<u64>,
    /// Runs checked in lockstep too, by number (`--check-runs` replaces them).
    check_runs: Option<Vec<u64>>,
    /// Axis name -> values ("0ms..20ms:1ms", or a list of numbers or strings).
    #[serde(default)]
    axes: BTreeMap<String, AxisValues>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum ControllerList {
    One(String),
    Many(Vec<String>),
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum AxisValues {
    Text(String),
    Number(f64),
    List(Vec<toml::Value>),
}

impl AxisValues {
    fn text(&self) -> String {
        match self {
            Self::Text(t) => t.clone(),
            Self::Number(v) => v.to_string(),
            Self::List(v) => v
                .iter()
                .map(|x| match x {
                    toml::Value::String(s) => s.clone(),
                    toml::Value::Integer(i) => i.to_string(),
                    other => other.to_string(),
                })
                .collect::<Vec<_>>()
                .join(","),
        }
    }
}

/// Bad input to `monitor sweep` or `monitor merge` (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

fn input(m: impl Into<String>) -> anyhow::Error {
    InputError(m.into()).into()
}

/// Which runs the lockstep check re-runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckPlan {
    /// The size of the sample drawn over the whole campaign.
    pub sample: u64,
    /// Runs asked for by number.
    pub runs: Vec<u64>,
}

impl SweepArgs {
    /// The lockstep runs to check: the flags', or else the campaign file's.
    fn check_plan(&self, file: &CampaignFile) -> CheckPlan {
        let sample = if self.no_check {
            0
        } else {
            self.check.or(file.check).unwrap_or(2)
        };
        let runs = if self.check_runs.is_empty() {
            file.check_runs.clone().unwrap_or_default()
        } else {
            self.check_runs.clone()
        };
        CheckPlan { sample, runs }
    }

    /// The campaign these options describe, and the runs to check.
    pub fn campaign(&self) -> Result<(Campaign, CheckPlan)> {
        let (file, dir) = match &self.campaign {
            Some(p) => {
                let text = runtime::read_text(p, "campaign file", runtime::MAX_INPUT_BYTES)?;
                let f: CampaignFile = toml::from_str(&text)
                    .map_err(|e| input(format!("campaign file {}: {e}", p.display())))?;
                (f, p.parent().map(Path::to_path_buf).unwrap_or_default())
            }
            None => (CampaignFile::default(), PathBuf::new()),
        };
        let kinds = controllers(self.controller.as_deref(), file.controller.as_ref())?;
        let seeds = self.seeds.or(file.seeds).unwrap_or(1);
        let duration = match (&self.duration, &file.duration) {
            (Some(d), _) => Some(d.as_secs_f64()),
            (None, Some(t)) => Some(
                humantime::parse_duration(t)
                    .map_err(|e| input(format!("campaign field duration = '{t}': {e}")))?
                    .as_secs_f64(),
            ),
            (None, None) => None,
        };
        if let (Some(c), Some(_)) = (file.case, &file.scenario) {
            return Err(input(format!(
                "campaign file: give either case (= {c}) or scenario, not both"
            )));
        }
        // A flag overrides the file's base, whichever way either gives it.
        let (scenario, case) = match (&self.scenario, self.case) {
            (Some(p), _) => (Some(p.clone()), 2),
            (None, Some(c)) => (None, c),
            (None, None) => (
                file.scenario.as_ref().map(|p| dir.join(p)),
                file.case.unwrap_or(2),
            ),
        };
        let bases = bases(scenario.as_deref(), case, &kinds, duration)?;
        let method = match (&self.sampling, &file.sampling) {
            (Some(m), _) => *m,
            (None, Some(t)) => {
                parse_method(t).map_err(|e| input(format!("campaign field sampling: {e}")))?
            }
            (None, None) => Method::Grid,
        };
        let jitter = match (&self.jitter, &file.jitter) {
            (Some(j), _) => *j,
            (None, Some(t)) => {
                knobs::parse_jitter(t).map_err(|e| input(format!("campaign field jitter: {e}")))?
            }
            (None, None) => JitterKind::Uniform,
        };
        let sampling = Sampling {
            method,
            samples: self.samples.or(file.samples).unwrap_or(0),
            seed: self.sample_seed.or(file.sample_seed).unwrap_or(1),
        };
        let mut axes: BTreeMap<Axis, Values> = BTreeMap::new();
        for (name, v) in &file.axes {
            let axis = Axis::from_name(name)
                .filter(|k| k.spec().axis)
                .ok_or_else(|| {
                    let names: Vec<&str> = Axis::axes().map(Axis::name).collect();
                    let axes = names.join(", ");
                    input(if Axis::from_name(name).is_some() {
                        format!(
                            "campaign file: '{name}' is a setting of a run, not an axis a sweep \
                             varies (the axes: {axes})"
                        )
                    } else {
                        format!("campaign file: unknown axis '{name}' (the axes: {axes})")
                    })
                })?;
            let text = v.text();
            let values = Values::parse(axis, &text)
                .map_err(|e| input(format!("campaign axis {name}: {e}")))?;
            // A knob's earlier name and its name are one axis: given both, which would win?
            if axes.insert(axis, values).is_some() {
                return Err(input(format!(
                    "campaign file: axis '{name}' is {axis}, given twice under its names"
                )));
            }
        }
        for (axis, text) in &self.axes.set {
            let values =
                Values::parse(*axis, text).map_err(|e| input(format!("--{}: {e}", axis.flag())))?;
            axes.insert(*axis, values);
        }
        let spec = Spec {
            bases,
            axes: axes.into_iter().collect(),
            seeds,
            sampling,
            jitter,
        };
        let campaign = Campaign::new(spec)?;
        let plan = self.check_plan(&file);
        Ok((campaign, plan))
    }
}

/// The controllers asked for, in the paper's order.
fn controllers(flag: Option<&str>, file: Option<&ControllerList>) -> Result<Vec<ControllerKind>> {
    let names: Vec<String> = match (flag, file) {
        (Some(f), _) => f.split(',').map(|s| s.trim().to_owned()).collect(),
        (None, Some(ControllerList::One(s))) => vec![s.clone()],
        (None, Some(ControllerList::Many(v))) => v.clone(),
        (None, None) => vec!["hrntsmc".to_owned()],
    };
    if names.iter().any(|n| n == "all") {
        return Ok(ControllerKind::ALL.to_vec());
    }
    let mut kinds = Vec::new();
    for n in &names {
        let k = ControllerKind::from_name(n).ok_or_else(|| {
            input(format!(
                "controller '{n}' is not one of chsmc, hntsmc, hrntsmc, all"
            ))
        })?;
        if !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    kinds.sort_by_key(|k| ControllerKind::ALL.iter().position(|x| x == k));
    Ok(kinds)
}

/// One base scenario per controller: the paper case with that controller's
/// gains, unguarded, or the scenario file with its own gains (the others' from the
/// paper's table of the file's case) and its own `[safety]` (a trip is then in the rows).
fn bases(
    scenario: Option<&Path>,
    case: u8,
    kinds: &[ControllerKind],
    duration: Option<f64>,
) -> Result<Vec<Scenario>> {
    let mut out = Vec::new();
    for &k in kinds {
        let mut s = match scenario {
            // Unguarded, as `monitor paper` and `monitor tune` run the paper's math: the campaign
            // maps where the controller breaks, not where the supervisor steps in (its watchdog
            // trips on two cycles without a fresh command, which jittered latency gives).
            None => {
                let mut s = Scenario::paper(case, k)?;
                s.safety = Safety::OFF;
                s
            }
            Some(p) => {
                let mut s = runtime::load_scenario(p)?;
                if s.controller.kind() != k {
                    let c = s.case.ok_or_else(|| {
                        input(format!(
                            "{}: its gains are for the {} and it names no paper case to take the {k}'s gains from",
                            p.display(),
                            s.controller.kind()
                        ))
                    })?;
                    s.controller = Scenario::paper(c, k)?.controller;
                    s.name = format!("{}-{k}", s.name);
                }
                s
            }
        };
        if let Some(d) = duration {
            s.duration_s = d;
        }
        s.validate()
            .with_context(|| format!("the {k} base scenario"))?;
        out.push(s);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        sweep: SweepArgs,
    }

    fn args(flags: &[&str]) -> SweepArgs {
        Cli::parse_from(std::iter::once("sweep").chain(flags.iter().copied())).sweep
    }

    #[test]
    fn the_check_plan_comes_from_the_flags_or_else_the_file() {
        let file: CampaignFile = toml::from_str("check = 3\ncheck_runs = [5, 9]\n").unwrap();
        let plan = |flags: &[&str]| args(flags).check_plan(&file);
        assert_eq!(
            plan(&[]),
            CheckPlan {
                sample: 3,
                runs: vec![5, 9]
            }
        );
        assert_eq!(
            plan(&["--check", "1", "--check-runs", "7"]),
            CheckPlan {
                sample: 1,
                runs: vec![7]
            }
        );
        // --no-check drops the sample, not the runs asked for by number.
        assert_eq!(plan(&["--no-check"]).sample, 0);
        assert_eq!(plan(&["--no-check"]).runs, [5, 9]);
        let none = args(&[]).check_plan(&CampaignFile::default());
        assert_eq!(
            none,
            CheckPlan {
                sample: 2,
                runs: vec![]
            }
        );
    }
}
