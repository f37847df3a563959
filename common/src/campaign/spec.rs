//! A campaign: base scenarios (one per controller), the axes and their values,
//! the sampling, the seeds; the runs it makes, numbered; shards of them.
//!
//! Run `r` is point `p`, controller `c`, seed `k` with
//! `r = (p * controllers + c) * seeds + k`: all seeds of a point and
//! controller are neighbours. Seed `k` is the base scenario's seed plus `k`.

use super::axis::{Axis, Values};
use super::sampling::{self, Sampling};
use crate::check::GainError;
use crate::control::ControllerKind;
use crate::faults::JitterKind;
use crate::scenario::Scenario;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The most runs one campaign may have.
pub const MAX_RUNS: u64 = 100_000_000;

/// Why a campaign cannot be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CampaignError {
    /// An option breaks a rule; the message names it.
    #[error("campaign: {0}")]
    Invalid(String),
    /// A run's scenario breaks a rule (shown, not chained: it names the field).
    #[error("campaign: at {point} the {controller} scenario's field {error}")]
    Scenario {
        /// The point, as axis = value pairs.
        point: String,
        /// The controller.
        controller: ControllerKind,
        /// The rule broken.
        error: GainError,
    },
}

/// Everything that defines a campaign's runs. Serialised as the campaign's
/// identity: two directories hold parts of one campaign exactly when their
/// specs are equal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    /// One base scenario per controller, in the order the runs take them. Serialised as each
    /// scenario's TOML text, the file `monitor run` records: TOML writes the infinite limits
    /// of an unguarded supervisor, which JSON cannot.
    #[serde(with = "scenario_text")]
    pub bases: Vec<Scenario>,
    /// The swept axes in table order (`Knob::axes`), each with its values.
    pub axes: Vec<(Axis, Values)>,
    /// Seeds per point and controller.
    pub seeds: u64,
    /// Grid, random or Latin hypercube.
    pub sampling: Sampling,
    /// Jitter distribution of the jitter axes, where the base has none.
    pub jitter: JitterKind,
}

/// Scenarios as their TOML text (validated when read back).
mod scenario_text {
    use crate::scenario::Scenario;
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(v: &[Scenario], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(Scenario::to_toml_string))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Scenario>, D::Error> {
        Vec::<String>::deserialize(d)?
            .iter()
            .map(|t| Scenario::from_toml_str(t).map_err(D::Error::custom))
            .collect()
    }
}

/// A validated campaign with its points.
#[derive(Debug, Clone, PartialEq)]
pub struct Campaign {
    spec: Spec,
    points: Vec<Vec<f64>>,
}

/// The identity of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunId {
    /// Run number.
    pub run: u64,
    /// Point number.
    pub point: u64,
    /// Index of the controller in [`Spec::bases`].
    pub controller: usize,
    /// Seed number (0-based; the seed is the base's plus this).
    pub seed_index: u64,
}

/// A deterministic slice of a campaign: the runs `r` with `r % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, from 0.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Self = Self { index: 0, count: 1 };

    /// Parses `i/N` with `0 <= i < N`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("'{s}': expected i/N, e.g. 0/4"))?;
        let index: u64 = i.trim().parse().map_err(|e| format!("'{s}': {e}"))?;
        let count: u64 = n.trim().parse().map_err(|e| format!("'{s}': {e}"))?;
        if count == 0 || index >= count {
            return Err(format!("'{s}': needs 0 <= i < N"));
        }
        Ok(Self { index, count })
    }

    /// Whether run `r` belongs to this shard.
    pub fn owns(self, r: u64) -> bool {
        r % self.count == self.index
    }
}

impl Campaign {
    /// Validates a spec and draws its points. Every run's scenario is
    /// validated here, so that no run can fail later.
    pub fn new(spec: Spec) -> Result<Self, CampaignError> {
        let bad = |m: String| CampaignError::Invalid(m);
        if spec.bases.is_empty() {
            return Err(bad("no controller to run".into()));
        }
        if spec.seeds == 0 {
            return Err(bad("seeds = 0: must be >= 1".into()));
        }
        for w in spec.axes.windows(2) {
            if w[0].0 >= w[1].0 {
                return Err(bad(format!(
                    "axis {} is given twice or out of order",
                    w[1].0
                )));
            }
        }
        let values: Vec<Values> = spec.axes.iter().map(|(_, v)| v.clone()).collect();
        let n_points = sampling::count(&values, &spec.sampling).map_err(bad)?;
        n_points
            .checked_mul(spec.bases.len() as u64)
            .and_then(|n| n.checked_mul(spec.seeds))
            .filter(|&n| n <= MAX_RUNS)
            .ok_or_else(|| bad(format!("more than {MAX_RUNS} runs")))?;
        let points = sampling::points(&values, &spec.sampling);
        let c = Self { spec, points };
        for p in 0..c.points.len() as u64 {
            for base in &c.spec.bases {
                let s = c.apply(base.clone(), p);
                s.validate().map_err(|error| CampaignError::Scenario {
                    point: c.describe_point(p),
                    controller: base.controller.kind(),
                    error,
                })?;
            }
        }
        Ok(c)
    }

    /// The spec.
    pub fn spec(&self) -> &Spec {
        &self.spec
    }

    /// The points, one value per axis each.
    pub fn points(&self) -> &[Vec<f64>] {
        &self.points
    }

    /// The axes.
    pub fn axes(&self) -> Vec<Axis> {
        self.spec.axes.iter().map(|(a, _)| *a).collect()
    }

    /// The controllers, in run order.
    pub fn controllers(&self) -> Vec<ControllerKind> {
        self.spec
            .bases
            .iter()
            .map(|b| b.controller.kind())
            .collect()
    }

    /// Number of runs.
    pub fn runs(&self) -> u64 {
        self.points.len() as u64 * self.spec.bases.len() as u64 * self.spec.seeds
    }

    /// Which point, controller and seed run `r` is.
    pub fn id(&self, r: u64) -> RunId {
        let seeds = self.spec.seeds;
        let ctrls = self.spec.bases.len() as u64;
        RunId {
            run: r,
            point: r / seeds / ctrls,
            controller: ((r / seeds) % ctrls) as usize,
            seed_index: r % seeds,
        }
    }

    /// The scenario of run `r`.
    pub fn scenario(&self, r: u64) -> Scenario {
        let id = self.id(r);
        let base = &self.spec.bases[id.controller];
        let mut s = self.apply(base.clone(), id.point);
        s.seed = base.seed.wrapping_add(id.seed_index);
        s.name = format!("{}-run{r}", base.name);
        s
    }

    /// The seed of run `r`.
    pub fn seed(&self, r: u64) -> u64 {
        let id = self.id(r);
        self.spec.bases[id.controller]
            .seed
            .wrapping_add(id.seed_index)
    }

    fn apply(&self, mut s: Scenario, point: u64) -> Scenario {
        for ((axis, _), &v) in self.spec.axes.iter().zip(&self.points[point as usize]) {
            axis.apply(&mut s, v, self.spec.jitter);
        }
        s
    }

    /// A point as `axis = value` pairs, for messages.
    pub fn describe_point(&self, point: u64) -> String {
        let p = &self.points[point as usize];
        if p.is_empty() {
            return "the base scenario".into();
        }
        self.spec
            .axes
            .iter()
            .zip(p)
            .map(|((a, _), v)| format!("{a} = {}", a.label(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The runs of `shard`, in order.
    pub fn shard_runs(&self, shard: Shard) -> impl Iterator<Item = u64> + '_ {
        (shard.index..self.runs()).step_by(shard.count as usize)
    }

    /// The `k` runs re-run through the real processes to check them: drawn
    /// at random over the whole campaign (seeded by the sampling seed), so
    /// that every shard checks its part of one and the same sample.
    pub fn check_sample(&self, k: u64) -> Vec<u64> {
        let n = self.runs();
        let mut rng = ChaCha8Rng::seed_from_u64(self.spec.sampling.seed ^ 0x6368_6563_6b00_0011);
        let mut picked: Vec<u64> = if k >= n {
            (0..n).collect()
        } else if n <= 1 << 20 {
            let mut all: Vec<u64> = (0..n).collect();
            all.shuffle(&mut rng);
            all.truncate(k as usize);
            all
        } else {
            // Too many to shuffle: k evenly spaced strata, one run in each.
            (0..k)
                .map(|j| {
                    use rand::RngExt;
                    let lo = j * n / k;
                    let hi = (j + 1) * n / k;
                    rng.random_range(lo..hi)
                })
                .collect()
        };
        picked.sort_unstable();
        picked
    }
}

#[cfg(test)]
// Expected values here are exact by construction.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::campaign::sampling::Method;

    fn spec(seeds: u64) -> Spec {
        let bases = ControllerKind::ALL
            .iter()
            .map(|&k| Scenario::paper(2, k).unwrap())
            .collect();
        Spec {
            bases,
            axes: vec![
                (
                    Axis::MeasLatency,
                    Values::parse(Axis::MeasLatency, "0ms..4ms:2ms").unwrap(),
                ),
                (
                    Axis::NoiseAngle,
                    Values::parse(Axis::NoiseAngle, "0,1e-3").unwrap(),
                ),
            ],
            seeds,
            sampling: Sampling::default(),
            jitter: JitterKind::Uniform,
        }
    }

    #[test]
    fn a_spec_reads_back_from_its_json_unguarded_bases_included() {
        let mut sp = spec(2);
        // The unguarded supervisor's limits are infinite: JSON numbers cannot hold them.
        sp.bases[1].safety = crate::safety::Safety::OFF;
        let text = serde_json::to_string(&sp).unwrap();
        let back: Spec = serde_json::from_str(&text).unwrap();
        assert_eq!(back, sp);
        assert!(back.bases[1].safety.force_limit_n.is_infinite());
        // A base that breaks a rule is refused by name when read back.
        let bad = text.replace("r1 = 1.", "r1 = 0.");
        let e = serde_json::from_str::<Spec>(&bad).unwrap_err().to_string();
        assert!(e.contains("r1"), "{e}");
    }

    #[test]
    fn runs_are_numbered_point_controller_seed() {
        let c = Campaign::new(spec(2)).unwrap();
        // 3 latencies x 2 noises x 3 controllers x 2 seeds
        assert_eq!(c.runs(), 36);
        let id = c.id(13);
        // 13 = (p * 3 + c) * 2 + k: p = 2, c = 0, k = 1
        assert_eq!((id.point, id.controller, id.seed_index), (2, 0, 1));
        let s = c.scenario(13);
        assert_eq!(s.controller.kind(), ControllerKind::Chsmc);
        assert_eq!(s.seed, 1);
        // point 2 = (latency 2 ms, noise 0)
        assert_eq!(s.faults.measurement_latency.fixed_us, 2000.0);
        assert_eq!(s.faults.noise.std[0], 0.0);
        assert_eq!(
            c.describe_point(3),
            "meas_latency = 2 ms, noise_angle = 0.001"
        );
    }

    #[test]
    fn shards_partition_the_runs() {
        let c = Campaign::new(spec(1)).unwrap();
        let mut all: Vec<u64> = (0..4)
            .flat_map(|i| {
                c.shard_runs(Shard { index: i, count: 4 })
                    .collect::<Vec<_>>()
            })
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..c.runs()).collect::<Vec<_>>());
        assert_eq!(Shard::parse("2/4"), Ok(Shard { index: 2, count: 4 }));
        assert!(Shard::parse("4/4").is_err());
        assert!(Shard::parse("1-4").is_err());
        assert!(Shard::parse("0/0").is_err());
    }

    #[test]
    fn the_check_sample_is_fixed_and_within_the_campaign() {
        let c = Campaign::new(spec(2)).unwrap();
        let k = c.check_sample(5);
        assert_eq!(k.len(), 5);
        assert!(k.windows(2).all(|w| w[0] < w[1]));
        assert!(k.iter().all(|&r| r < c.runs()));
        assert_eq!(c.check_sample(5), k);
        assert_eq!(c.check_sample(100).len(), 36);
    }

    #[test]
    fn bad_campaigns_say_why() {
        let mut s = spec(0);
        assert!(
            Campaign::new(s.clone())
                .unwrap_err()
                .to_string()
                .contains("seeds")
        );
        s.seeds = 1;
        s.axes.swap(0, 1);
        assert!(
            Campaign::new(s.clone())
                .unwrap_err()
                .to_string()
                .contains("order")
        );
        let mut s = spec(1);
        s.sampling.method = Method::Lhs;
        assert!(
            Campaign::new(s)
                .unwrap_err()
                .to_string()
                .contains("samples")
        );
        // A model error that the scenario refuses: m_p at 0.188 * 5 > m_t.
        let mut s = spec(1);
        s.axes = vec![(
            Axis::ModelMp,
            Values::parse(Axis::ModelMp, "0,400").unwrap(),
        )];
        let e = Campaign::new(s).unwrap_err().to_string();
        assert!(
            e.contains("model_mp = 400") && e.contains("model_error.m_p_pct"),
            "{e}"
        );
    }
}
