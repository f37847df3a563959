//! A campaign's rows summarised: seeds aggregated as mean and spread, each
//! axis cut into levels, and per controller the three answers a campaign is
//! run for:
//! - the largest latency it tolerates before it falls;
//! - how the LESO's estimation error grows with sensor noise;
//! - at what noise level the chattering (AICE) doubles.
//!
//! Along one axis, the other axes are held at their least-fault values when
//! the campaign is a grid (no latency, noise, dropout or model error, the
//! finest encoder), and taken all together (marginally) when it is sampled.
//! The indexes of a run that fell cover only the time up to the fall, so
//! index statistics are over the runs that stayed up.

use super::axis::{Axis, Values};
use super::evaluate::{Outcome, Row};
use super::sampling::Method;
use super::spec::Campaign;
use crate::control::ControllerKind;
use serde::Serialize;
use std::collections::BTreeMap;

/// Mean and spread of one number over a set of runs (non-finite values left out).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Runs counted.
    pub n: u64,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one run).
    pub sd: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

impl Stat {
    /// The statistics of the finite values, `None` if there are none.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = if v.len() > 1 {
            v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        Some(Self {
            n: v.len() as u64,
            mean,
            sd: var.sqrt(),
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}

/// A number a row gives, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// IAE x1 [rad].
    IaeX1,
    /// IAE x3 [m].
    IaeX3,
    /// ECI [N].
    Eci,
    /// AICE with u every 100 ms [N].
    Aice100ms,
    /// AICE with u every 1 ms [N].
    Aice1ms,
    /// RMS of the LESO's n1 error [rad/s^2].
    LesoN1Rms,
    /// RMS of the LESO's n2 error [m/s^2].
    LesoN2Rms,
    /// Largest LESO n1 error [rad/s^2].
    LesoN1Max,
    /// Largest LESO n2 error [m/s^2].
    LesoN2Max,
    /// Largest |u| [N].
    MaxAbsU,
    /// Largest |e3| [m].
    PeakCartError,
}

impl Metric {
    /// Every metric, in column order.
    pub const ALL: [Self; 11] = [
        Self::IaeX1,
        Self::IaeX3,
        Self::Eci,
        Self::Aice100ms,
        Self::Aice1ms,
        Self::LesoN1Rms,
        Self::LesoN2Rms,
        Self::LesoN1Max,
        Self::LesoN2Max,
        Self::MaxAbsU,
        Self::PeakCartError,
    ];

    /// The column name.
    pub fn name(self) -> &'static str {
        match self {
            Self::IaeX1 => "iae_x1",
            Self::IaeX3 => "iae_x3",
            Self::Eci => "eci",
            Self::Aice100ms => "aice_100ms",
            Self::Aice1ms => "aice_1ms",
            Self::LesoN1Rms => "leso_n1_rms",
            Self::LesoN2Rms => "leso_n2_rms",
            Self::LesoN1Max => "leso_n1_max",
            Self::LesoN2Max => "leso_n2_max",
            Self::MaxAbsU => "max_abs_u",
            Self::PeakCartError => "peak_cart_error",
        }
    }

    /// What it is, with its unit, for figures.
    pub fn label(self) -> &'static str {
        match self {
            Self::IaeX1 => "IAE x1 [rad]",
            Self::IaeX3 => "IAE x3 [m]",
            Self::Eci => "ECI [N]",
            Self::Aice100ms => "AICE, u every 100 ms [N]",
            Self::Aice1ms => "AICE, u every 1 ms [N]",
            Self::LesoN1Rms => "LESO n1 error, RMS [rad/s^2]",
            Self::LesoN2Rms => "LESO n2 error, RMS [m/s^2]",
            Self::LesoN1Max => "LESO n1 error, max [rad/s^2]",
            Self::LesoN2Max => "LESO n2 error, max [m/s^2]",
            Self::MaxAbsU => "max |u| [N]",
            Self::PeakCartError => "peak |e3| [m]",
        }
    }

    /// Its value in an outcome (`None`: a LESO error of a controller without one).
    pub fn of(self, o: &Outcome) -> Option<f64> {
        let l = o.leso;
        match self {
            Self::IaeX1 => Some(o.iae_x1),
            Self::IaeX3 => Some(o.iae_x3),
            Self::Eci => Some(o.eci),
            Self::Aice100ms => Some(o.aice_100ms),
            Self::Aice1ms => Some(o.aice_1ms),
            Self::LesoN1Rms => l.map(|l| l.n1_rms),
            Self::LesoN2Rms => l.map(|l| l.n2_rms),
            Self::LesoN1Max => l.map(|l| l.n1_max),
            Self::LesoN2Max => l.map(|l| l.n2_max),
            Self::MaxAbsU => Some(o.max_abs_u),
            Self::PeakCartError => Some(o.peak_cart_error),
        }
    }
}

/// A set of runs summarised: counts, the fall times, each metric over the runs that stayed up.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Group {
    /// Runs.
    pub runs: u64,
    /// Runs that stayed up.
    pub stable: u64,
    /// Fall times of the runs that fell [s].
    pub fell_at_s: Option<Stat>,
    /// Each metric over the runs that stayed up.
    pub metrics: BTreeMap<Metric, Stat>,
}

impl Group {
    /// Summarises `rows`.
    pub fn of<'a>(rows: impl IntoIterator<Item = &'a Row>) -> Self {
        let rows: Vec<&Row> = rows.into_iter().collect();
        let up: Vec<&Outcome> = rows
            .iter()
            .map(|r| &r.outcome)
            .filter(|o| o.stable)
            .collect();
        let metrics = Metric::ALL
            .iter()
            .filter_map(|&m| Stat::of(up.iter().filter_map(|o| m.of(o))).map(|s| (m, s)))
            .collect();
        Self {
            runs: rows.len() as u64,
            stable: up.len() as u64,
            fell_at_s: Stat::of(rows.iter().filter_map(|r| r.outcome.fell_at_s)),
            metrics,
        }
    }

    /// The fraction of runs that stayed up.
    pub fn stable_fraction(&self) -> f64 {
        if self.runs == 0 {
            0.0
        } else {
            self.stable as f64 / self.runs as f64
        }
    }

    /// Mean of a metric over the runs that stayed up.
    pub fn mean(&self, m: Metric) -> Option<f64> {
        self.metrics.get(&m).map(|s| s.mean)
    }
}

/// An axis cut into levels: its values where it has a list of them, equal
/// bins over its range where it is continuous (or has too many values).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Levels {
    /// The axis.
    pub axis: Axis,
    /// The exact values, when the levels are values.
    pub values: Option<Vec<f64>>,
    /// Bin edges, when the levels are bins (one more than the levels).
    pub edges: Option<Vec<f64>>,
}

/// Most levels an axis is cut into.
pub const MAX_LEVELS: usize = 24;

impl Levels {
    /// The levels of axis `i` of `c`: its distinct values if there are at
    /// most [`MAX_LEVELS`], else `bins` equal bins over the values' range.
    pub fn new(c: &Campaign, i: usize, bins: usize) -> Self {
        let (axis, values) = &c.spec().axes[i];
        let mut distinct: Vec<f64> = match values {
            Values::Continuous { .. } => Vec::new(),
            _ => c.points().iter().map(|p| p[i]).collect(),
        };
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        if !distinct.is_empty() && distinct.len() <= MAX_LEVELS {
            return Self {
                axis: *axis,
                values: Some(distinct),
                edges: None,
            };
        }
        let (lo, hi) = values.bounds();
        let bins = bins.max(1);
        let edges = (0..=bins)
            .map(|k| lo + (hi - lo) * k as f64 / bins as f64)
            .collect();
        Self {
            axis: *axis,
            values: None,
            edges: Some(edges),
        }
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        match (&self.values, &self.edges) {
            (Some(v), _) => v.len(),
            (None, Some(e)) => e.len() - 1,
            (None, None) => 0,
        }
    }

    /// Whether there are no levels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The level of value `v`.
    pub fn of(&self, v: f64) -> usize {
        match (&self.values, &self.edges) {
            (Some(vals), _) => vals
                .binary_search_by(|x| x.total_cmp(&v))
                .unwrap_or_else(|i| i.min(vals.len() - 1)),
            (None, Some(e)) => {
                let n = e.len() - 1;
                let (lo, hi) = (e[0], e[n]);
                if hi <= lo {
                    0
                } else {
                    (((v - lo) / (hi - lo) * n as f64) as usize).min(n - 1)
                }
            }
            (None, None) => 0,
        }
    }

    /// A representative value of level `k`: the value, or the bin's middle.
    pub fn value(&self, k: usize) -> f64 {
        match (&self.values, &self.edges) {
            (Some(v), _) => v[k],
            (None, Some(e)) => 0.5 * (e[k] + e[k + 1]),
            (None, None) => f64::NAN,
        }
    }

    /// How level `k` reads: `2 ms`, or `[2, 4) ms` for a bin.
    pub fn label(&self, k: usize) -> String {
        match (&self.values, &self.edges) {
            (Some(v), _) => self.axis.label(v[k]),
            (None, Some(e)) => {
                let u = if self.axis.is_time() { " ms" } else { "" };
                format!("[{:.3e}, {:.3e}){u}", e[k], e[k + 1])
            }
            (None, None) => String::new(),
        }
    }

    /// The level with the smallest fault (see [`Axis::less_fault`]).
    pub fn least_fault(&self) -> usize {
        (1..self.len()).fold(0, |best, k| {
            if self.axis.less_fault(self.value(k), self.value(best)) {
                k
            } else {
                best
            }
        })
    }
}

/// Which runs a one-axis summary counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    /// The other axes at their least-fault values (grid campaigns).
    OthersAtLeastFault,
    /// All runs, whatever the other axes (sampled campaigns).
    Marginal,
}

/// One level of an axis in a one-axis summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Level {
    /// Its value (or the bin's middle).
    pub value: f64,
    /// How it reads.
    pub label: String,
    /// Its runs summarised.
    pub group: Group,
}

/// One controller along one axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Profile {
    /// The axis.
    pub axis: Axis,
    /// Which runs count.
    pub condition: Condition,
    /// Its levels in order.
    pub levels: Vec<Level>,
}

/// The largest latency a controller tolerates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tolerance {
    /// The runs along the axis.
    pub profile: Profile,
    /// The largest level up to which every run stayed up, if the first did.
    pub tolerated: Option<f64>,
    /// The first level at which a run fell, with the fraction that stayed up there.
    pub first_fall: Option<(f64, f64)>,
}

/// When the chattering doubles along a noise axis, at one sampling interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Doubling {
    /// It doubles at this noise level, interpolated linearly between the
    /// levels below and above.
    At {
        /// The level [the axis's unit].
        noise: f64,
        /// AICE at the least noise [N].
        baseline: f64,
    },
    /// It never doubles within the levels run; the largest ratio seen.
    Never {
        /// Largest AICE over the baseline.
        max_ratio: f64,
        /// AICE at the least noise [N].
        baseline: f64,
    },
    /// Every run fell at this level before AICE doubled.
    FallsFirst {
        /// The level.
        noise: f64,
    },
    /// No run stayed up at the least noise: nothing to compare with.
    NoBaseline,
}

/// How the LESO error and the chattering respond to one noise axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseResponse {
    /// The runs along the axis.
    pub profile: Profile,
    /// Least-squares slope of the mean LESO RMS error (n1, n2) against the
    /// noise level, per unit of the axis; `None` without a LESO.
    pub leso_slope: Option<[f64; 2]>,
    /// The mean LESO RMS error (n1, n2) at the largest level that stayed up
    /// over the one at the least noise.
    pub leso_growth: Option<[f64; 2]>,
    /// Where AICE with u every 100 ms doubles.
    pub aice_100ms_doubles: Doubling,
    /// Where AICE with u every 1 ms doubles.
    pub aice_1ms_doubles: Doubling,
}

/// Everything the summary says about one controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerSummary {
    /// The controller.
    pub controller: ControllerKind,
    /// All its runs.
    pub all: Group,
    /// One per latency or jitter axis of the campaign.
    pub latency: Vec<Tolerance>,
    /// One per noise axis of the campaign.
    pub noise: Vec<NoiseResponse>,
}

/// The summaries of every controller of a campaign, from its rows (any order).
pub fn summarise(c: &Campaign, rows: &[Row]) -> Vec<ControllerSummary> {
    let bins = default_bins(c.points().len());
    let levels: Vec<Levels> = (0..c.axes().len())
        .map(|i| Levels::new(c, i, bins))
        .collect();
    let condition = if c.spec().sampling.method == Method::Grid {
        Condition::OthersAtLeastFault
    } else {
        Condition::Marginal
    };
    c.controllers()
        .into_iter()
        .map(|kind| {
            let mine: Vec<&Row> = rows.iter().filter(|r| r.controller == kind).collect();
            let profile = |i: usize| along(&levels, i, condition, &mine);
            let axes = c.axes();
            ControllerSummary {
                controller: kind,
                all: Group::of(mine.iter().copied()),
                latency: (0..axes.len())
                    .filter(|&i| axes[i].is_latency())
                    .map(|i| tolerance(profile(i)))
                    .collect(),
                noise: (0..axes.len())
                    .filter(|&i| axes[i].is_noise())
                    .map(|i| noise_response(profile(i), kind))
                    .collect(),
            }
        })
        .collect()
}

/// How many equal bins a continuous axis gets for `points` points: about
/// the square root of the points per axis pair, between 3 and 12.
pub fn default_bins(points: usize) -> usize {
    ((points as f64).sqrt() / 2.0).ceil().clamp(3.0, 12.0) as usize
}

/// The runs of `rows` along axis `i`, level by level.
fn along(levels: &[Levels], i: usize, condition: Condition, rows: &[&Row]) -> Profile {
    let l = &levels[i];
    let mut by_level: Vec<Vec<&Row>> = vec![Vec::new(); l.len()];
    for r in rows {
        let others_least = levels.iter().enumerate().all(|(j, lj)| {
            j == i || condition == Condition::Marginal || lj.of(r.values[j]) == lj.least_fault()
        });
        if others_least {
            by_level[l.of(r.values[i])].push(r);
        }
    }
    Profile {
        axis: l.axis,
        condition,
        levels: by_level
            .into_iter()
            .enumerate()
            .filter(|(_, rs)| !rs.is_empty())
            .map(|(k, rs)| Level {
                value: l.value(k),
                label: l.label(k),
                group: Group::of(rs),
            })
            .collect(),
    }
}

fn tolerance(profile: Profile) -> Tolerance {
    let mut tolerated = None;
    let mut first_fall = None;
    for lv in &profile.levels {
        if lv.group.stable == lv.group.runs {
            tolerated = Some(lv.value);
        } else {
            first_fall = Some((lv.value, lv.group.stable_fraction()));
            break;
        }
    }
    Tolerance {
        profile,
        tolerated,
        first_fall,
    }
}

fn noise_response(profile: Profile, kind: ControllerKind) -> NoiseResponse {
    let leso = kind == ControllerKind::Hrntsmc;
    let series = |m: Metric| -> Vec<(f64, f64)> {
        profile
            .levels
            .iter()
            .filter_map(|l| l.group.mean(m).map(|y| (l.value, y)))
            .collect()
    };
    let (s1, s2) = (series(Metric::LesoN1Rms), series(Metric::LesoN2Rms));
    let leso_slope = (leso && s1.len() >= 2).then(|| [slope(&s1), slope(&s2)]);
    let leso_growth = (leso && s1.len() >= 2).then(|| {
        let g = |s: &[(f64, f64)]| s[s.len() - 1].1 / s[0].1;
        [g(&s1), g(&s2)]
    });
    NoiseResponse {
        aice_100ms_doubles: doubling(&profile, Metric::Aice100ms),
        aice_1ms_doubles: doubling(&profile, Metric::Aice1ms),
        profile,
        leso_slope,
        leso_growth,
    }
}

/// Least-squares slope of y on x.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    if sxx > 0.0 { sxy / sxx } else { f64::NAN }
}

fn doubling(profile: &Profile, m: Metric) -> Doubling {
    let Some(first) = profile.levels.first() else {
        return Doubling::NoBaseline;
    };
    let Some(baseline) = first.group.mean(m) else {
        return Doubling::NoBaseline;
    };
    let mut prev = (first.value, baseline);
    let mut max_ratio = 1.0_f64;
    for lv in &profile.levels[1..] {
        let Some(y) = lv.group.mean(m) else {
            return Doubling::FallsFirst { noise: lv.value };
        };
        max_ratio = max_ratio.max(y / baseline);
        if y >= 2.0 * baseline {
            let target = 2.0 * baseline;
            let f = if y > prev.1 {
                (target - prev.1) / (y - prev.1)
            } else {
                1.0
            };
            return Doubling::At {
                noise: prev.0 + f.clamp(0.0, 1.0) * (lv.value - prev.0),
                baseline,
            };
        }
        prev = (lv.value, y);
    }
    Doubling::Never {
        max_ratio,
        baseline,
    }
}

/// Rows grouped per controller and point, seeds aggregated, in run order.
pub fn per_point<'a>(c: &Campaign, rows: &'a [Row]) -> Vec<(ControllerKind, u64, Group)> {
    let mut by: BTreeMap<(u64, usize), Vec<&'a Row>> = BTreeMap::new();
    let kinds = c.controllers();
    for r in rows {
        let ci = kinds.iter().position(|k| *k == r.controller).unwrap_or(0);
        by.entry((r.point, ci)).or_default().push(r);
    }
    by.into_iter()
        .map(|((p, ci), rs)| (kinds[ci], p, Group::of(rs)))
        .collect()
}

#[cfg(test)]
// Expected values here are exact by construction.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::campaign::evaluate::{LesoRow, Outcome};
    use crate::campaign::sampling::Sampling;
    use crate::campaign::spec::Spec;
    use crate::faults::JitterKind;
    use crate::scenario::Scenario;

    fn outcome(aice: f64, leso: f64, stable: bool) -> Outcome {
        Outcome {
            iae_x1: 0.1,
            iae_x3: 0.2,
            eci: 1.0,
            aice_100ms: aice,
            aice_1ms: aice / 10.0,
            leso: Some(LesoRow {
                n1_rms: leso,
                n2_rms: 2.0 * leso,
                n1_max: 3.0 * leso,
                n2_max: 4.0 * leso,
                samples: 1001,
            }),
            max_abs_u: 5.0,
            peak_cart_error: 0.5,
            stable,
            fell_at_s: (!stable).then_some(2.0),
            ticks: 1001,
            guard_activations: 0,
            missed_cycles: 0,
            trip: None,
        }
    }

    #[test]
    fn stat_by_hand() {
        let s = Stat::of([1.0, 2.0, 3.0, f64::NAN]).unwrap();
        // mean 2, sample variance (1 + 0 + 1) / 2 = 1
        assert_eq!((s.n, s.mean, s.sd, s.min, s.max), (3, 2.0, 1.0, 1.0, 3.0));
        assert!(Stat::of([f64::NAN]).is_none());
    }

    /// A grid of latency (0, 1, 2 ms) x noise (0, 1e-3, 2e-3), one seed.
    fn campaign() -> Campaign {
        let mut base = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
        base.duration_s = 1.0;
        Campaign::new(Spec {
            bases: vec![base],
            axes: vec![
                (
                    Axis::MeasLatency,
                    Values::parse(Axis::MeasLatency, "0ms..2ms:1ms").unwrap(),
                ),
                (
                    Axis::NoiseAngle,
                    Values::parse(Axis::NoiseAngle, "0..2e-3:1e-3").unwrap(),
                ),
            ],
            seeds: 1,
            sampling: Sampling::default(),
            jitter: JitterKind::Uniform,
        })
        .unwrap()
    }

    /// Made-up outcomes: falls from 2 ms; AICE 1, 1.5, 4 with noise; LESO RMS 1, 2, 3.
    fn rows(c: &Campaign) -> Vec<Row> {
        (0..c.runs())
            .map(|r| {
                let p = &c.points()[c.id(r).point as usize];
                let k = (p[1] / 1e-3).round() as usize;
                Row {
                    run: r,
                    point: c.id(r).point,
                    controller: ControllerKind::Hrntsmc,
                    seed: 0,
                    values: p.clone(),
                    outcome: outcome([1.0, 1.5, 4.0][k], [1.0, 2.0, 3.0][k], p[0] < 2.0),
                }
            })
            .collect()
    }

    #[test]
    fn the_three_answers_by_hand() {
        let c = campaign();
        let s = &summarise(&c, &rows(&c))[0];
        assert_eq!((s.all.runs, s.all.stable), (9, 6));
        let lat = &s.latency[0];
        assert_eq!(lat.profile.condition, Condition::OthersAtLeastFault);
        // At noise 0: up at 0 and 1 ms, down at 2 ms.
        assert_eq!(lat.tolerated, Some(1.0));
        assert_eq!(lat.first_fall, Some((2.0, 0.0)));
        let n = &s.noise[0];
        // Latency held at 0 ms: 1, 2, 3 over 0, 1e-3, 2e-3 -> slope 1000 per rad.
        let [a, b] = n.leso_slope.unwrap();
        assert!((a - 1000.0).abs() < 1e-9 && (b - 2000.0).abs() < 1e-9);
        assert_eq!(n.leso_growth, Some([3.0, 3.0]));
        // AICE 1 -> 1.5 -> 4: doubles between 1e-3 and 2e-3, at 1e-3 + (2 - 1.5)/(4 - 1.5) * 1e-3.
        let Doubling::At { noise, baseline } = n.aice_100ms_doubles else {
            panic!("{:?}", n.aice_100ms_doubles)
        };
        assert_eq!(baseline, 1.0);
        assert!((noise - 1.2e-3).abs() < 1e-12, "{noise}");
    }

    #[test]
    fn levels_of_a_grid_and_of_bins() {
        let c = campaign();
        let l = Levels::new(&c, 1, 4);
        assert_eq!(l.len(), 3);
        assert_eq!((l.of(1e-3), l.value(2), l.least_fault()), (1, 2e-3, 0));
        let bins = Levels {
            axis: Axis::NoiseAngle,
            values: None,
            edges: Some(vec![0.0, 1.0, 2.0, 3.0]),
        };
        assert_eq!((bins.of(0.0), bins.of(1.5), bins.of(3.0)), (0, 1, 2));
        assert_eq!(bins.value(1), 1.5);
        let q = Levels {
            axis: Axis::EncoderCpr,
            values: Some(vec![1024.0, 4096.0, 16384.0]),
            edges: None,
        };
        assert_eq!(q.least_fault(), 2, "the finest encoder");
    }

    #[test]
    fn per_point_aggregates_the_seeds() {
        let c = campaign();
        let groups = per_point(&c, &rows(&c));
        assert_eq!(groups.len(), 9);
        assert!(groups.iter().all(|(_, _, g)| g.runs == 1));
    }
}
