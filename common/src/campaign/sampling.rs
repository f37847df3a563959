//! Where a campaign samples the fault space: every combination of the axes'
//! values (a grid), or a number of points drawn at random or by Latin
//! hypercube. The points are a pure function of the axes and the seed.

use super::axis::Values;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How the points are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Every combination of the axes' values (no continuous axis allowed).
    #[default]
    Grid,
    /// Independent uniform draws: a continuous range anywhere within it, a
    /// list or stepped range one of its values.
    Random,
    /// Latin hypercube: each axis cut into as many strata as there are
    /// points, each stratum used once, strata paired at random.
    Lhs,
}

impl Method {
    /// Its name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Grid => "grid",
            Self::Random => "random",
            Self::Lhs => "lhs",
        }
    }
}

/// The sampling of a campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sampling {
    /// Grid, random or Latin hypercube.
    pub method: Method,
    /// Number of points (random and Latin hypercube).
    pub samples: u64,
    /// Seed of the draws (random and Latin hypercube).
    pub seed: u64,
}

impl Default for Sampling {
    fn default() -> Self {
        Self {
            method: Method::Grid,
            samples: 0,
            seed: 1,
        }
    }
}

/// The number of points `axes` give under `sampling`, or why there are none.
pub fn count(axes: &[Values], sampling: &Sampling) -> Result<u64, String> {
    match sampling.method {
        Method::Grid => axes.iter().try_fold(1u64, |n, v| {
            let k = v.grid().ok_or_else(|| {
                "a continuous range (A..B without a step) needs random or lhs sampling".to_owned()
            })?;
            n.checked_mul(k.len() as u64)
                .ok_or_else(|| "the grid has too many points".to_owned())
        }),
        Method::Random | Method::Lhs if sampling.samples == 0 => Err(format!(
            "{} sampling needs a number of samples >= 1",
            sampling.method.name()
        )),
        Method::Random | Method::Lhs => Ok(sampling.samples),
    }
}

/// The points: one value per axis each, in a fixed order.
///
/// # Panics
/// If [`count`] refuses the axes (callers check it first).
pub fn points(axes: &[Values], sampling: &Sampling) -> Vec<Vec<f64>> {
    let n = count(axes, sampling).expect("a valid sampling");
    match sampling.method {
        Method::Grid => grid(axes),
        Method::Random => {
            let mut rng = ChaCha8Rng::seed_from_u64(sampling.seed);
            (0..n)
                .map(|_| {
                    axes.iter()
                        .map(|v| {
                            if let Some(g) = v.grid() {
                                g[rng.random_range(0..g.len())]
                            } else {
                                let (lo, hi) = v.bounds();
                                lo + rng.random::<f64>() * (hi - lo)
                            }
                        })
                        .collect()
                })
                .collect()
        }
        Method::Lhs => {
            let mut rng = ChaCha8Rng::seed_from_u64(sampling.seed);
            let n_us = n as usize;
            let columns: Vec<Vec<f64>> = axes
                .iter()
                .map(|v| {
                    let mut strata: Vec<usize> = (0..n_us).collect();
                    strata.shuffle(&mut rng);
                    strata
                        .into_iter()
                        .map(|k| {
                            // A point anywhere within its stratum of [0, 1).
                            let q = (k as f64 + rng.random::<f64>()) / n as f64;
                            if let Some(g) = v.grid() {
                                g[((q * g.len() as f64) as usize).min(g.len() - 1)]
                            } else {
                                let (lo, hi) = v.bounds();
                                lo + q * (hi - lo)
                            }
                        })
                        .collect()
                })
                .collect();
            (0..n_us)
                .map(|p| columns.iter().map(|c| c[p]).collect())
                .collect()
        }
    }
}

/// Every combination, the first axis varying slowest.
fn grid(axes: &[Values]) -> Vec<Vec<f64>> {
    let values: Vec<Vec<f64>> = axes.iter().filter_map(Values::grid).collect();
    let mut out = vec![Vec::new()];
    for vals in &values {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                vals.iter().map(move |&v| {
                    let mut p = prefix.clone();
                    p.push(v);
                    p
                })
            })
            .collect();
    }
    out
}

#[cfg(test)]
// Expected values here are exact by construction.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::campaign::axis::Axis;

    fn v(axis: Axis, t: &str) -> Values {
        Values::parse(axis, t).unwrap()
    }

    #[test]
    fn a_grid_is_every_combination_first_axis_slowest() {
        let axes = [
            v(Axis::MeasLatency, "0ms..2ms:1ms"),
            v(Axis::EncoderCpr, "1024,4096"),
        ];
        let s = Sampling::default();
        assert_eq!(count(&axes, &s), Ok(6));
        let p = points(&axes, &s);
        assert_eq!(p[0], [0.0, 1024.0]);
        assert_eq!(p[1], [0.0, 4096.0]);
        assert_eq!(p[5], [2.0, 4096.0]);
        assert!(count(&[v(Axis::NoiseAngle, "0..1e-3")], &s).is_err());
    }

    #[test]
    fn latin_hypercube_uses_each_stratum_once() {
        let axes = [
            v(Axis::NoiseAngle, "0..1e-3"),
            v(Axis::MeasLatency, "0ms..9ms:1ms"),
        ];
        let s = Sampling {
            method: Method::Lhs,
            samples: 10,
            seed: 4,
        };
        let p = points(&axes, &s);
        assert_eq!(p.len(), 10);
        // Each tenth of the noise range holds exactly one point ...
        let mut strata: Vec<usize> = p.iter().map(|x| (x[0] / 1e-4) as usize).collect();
        strata.sort_unstable();
        assert_eq!(strata, (0..10).collect::<Vec<_>>());
        // ... and each of the ten latencies is used once.
        let mut lat: Vec<f64> = p.iter().map(|x| x[1]).collect();
        lat.sort_by(f64::total_cmp);
        assert_eq!(lat, (0..10).map(f64::from).collect::<Vec<_>>());
        assert_eq!(points(&axes, &s), p, "the same seed gives the same points");
        let other = Sampling { seed: 5, ..s };
        assert_ne!(points(&axes, &other), p);
    }

    #[test]
    fn random_points_stay_within_their_axes() {
        let axes = [
            v(Axis::NoiseAngle, "1e-4..1e-3"),
            v(Axis::EncoderCpr, "1024,4096"),
        ];
        let s = Sampling {
            method: Method::Random,
            samples: 200,
            seed: 1,
        };
        let p = points(&axes, &s);
        assert!(p.iter().all(|x| (1e-4..=1e-3).contains(&x[0])));
        assert!(p.iter().all(|x| x[1] == 1024.0 || x[1] == 4096.0));
        assert!(p.iter().any(|x| x[1] == 1024.0) && p.iter().any(|x| x[1] == 4096.0));
        assert!(count(&axes, &Sampling { samples: 0, ..s }).is_err());
    }
}
