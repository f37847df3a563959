//! Injected faults as pure, seeded transforms: sensor noise, quantization,
//! dropout, and latency on the measurement and command links.
//!
//! Every random draw comes from its own ChaCha8 stream derived from the
//! scenario seed, so switching one fault on never shifts another's draws, and
//! the same seed gives the same perturbations in-process and across processes.

use crate::check::{Check, GainError};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp, Normal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// All faults of a scenario. `Default` is no fault at all: the paper's scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Faults {
    /// Latency of the measurement link (plant -> controller).
    pub measurement_latency: Latency,
    /// Latency of the command link (controller -> plant).
    pub command_latency: Latency,
    /// Gaussian noise per sensed channel.
    pub noise: Noise,
    /// Quantization of the sensed positions.
    pub quantization: Quantization,
    /// Whole-sample sensor dropout.
    pub dropout: Dropout,
    /// A controller stall; none by default.
    pub stall: Option<Stall>,
}

impl Faults {
    /// Whether any fault is configured.
    pub fn any(&self) -> bool {
        *self != Self::default()
    }

    /// Validates every field.
    pub fn validate(&self) -> Result<(), GainError> {
        self.measurement_latency
            .validate()
            .map_err(|e| e.within("measurement_latency"))?;
        self.command_latency
            .validate()
            .map_err(|e| e.within("command_latency"))?;
        for (i, s) in self.noise.std.iter().enumerate() {
            Check::non_negative(&format!("noise.std[{i}]"), *s)?;
        }
        Check::non_negative(
            "quantization.encoder_counts_per_rev",
            self.quantization.encoder_counts_per_rev,
        )?;
        Check::rule(
            "quantization.encoder_counts_per_rev",
            self.quantization.encoder_counts_per_rev,
            self.quantization.encoder_counts_per_rev.fract() == 0.0,
            "must be a whole number of counts",
        )?;
        Check::non_negative(
            "quantization.cart_resolution_m",
            self.quantization.cart_resolution_m,
        )?;
        Check::finite("dropout.probability", self.dropout.probability)?;
        Check::rule(
            "dropout.probability",
            self.dropout.probability,
            (0.0..=1.0).contains(&self.dropout.probability),
            "must be within [0, 1]",
        )?;
        Check::rule(
            "dropout.burst",
            f64::from(self.dropout.burst),
            self.dropout.burst >= 1,
            "must be >= 1 sample",
        )?;
        match &self.stall {
            Some(stall) => stall.validate().map_err(|e| e.within("stall")),
            None => Ok(()),
        }
    }
}

/// An injected controller stall: the controller stops answering for `ticks` periods at the
/// measurement with sequence number `at_seq`.
///
/// * **Lockstep** (and the in-process [`simulate`](crate::sim::simulate)): the answers to
///   measurements `at_seq..at_seq + ticks` are flagged missed. The controller still updates on
///   each of them (its state advances exactly as without the stall); only its force is withheld,
///   so the plant holds the last force and counts exactly `ticks` missed cycles (once a first
///   command has been applied: `at_seq` must be past the first answer to count all of them).
/// * **Real time**: the controller sleeps `ticks` periods before answering the first measurement
///   with `seq >= at_seq`, as a real stalled controller would; what the plant misses then depends
///   on timing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stall {
    /// Sequence number of the measurement the stall starts at (= its tick).
    pub at_seq: u64,
    /// Length of the stall [ticks], >= 1.
    pub ticks: u64,
}

impl Stall {
    /// Validates the stall.
    pub fn validate(&self) -> Result<(), GainError> {
        Check::rule(
            "ticks",
            self.ticks as f64,
            self.ticks >= 1,
            "must be >= 1 tick",
        )
    }

    /// Lockstep: whether the answer to measurement `seq` is withheld (flagged missed).
    pub fn withholds(&self, seq: u64) -> bool {
        (self.at_seq..self.at_seq.saturating_add(self.ticks)).contains(&seq)
    }
}

/// The distribution of the random part of a latency.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum JitterKind {
    /// No jitter.
    #[default]
    None,
    /// Uniform on `[0, jitter_us]`.
    Uniform,
    /// Exponential with mean `jitter_us`: a long tail, as seen on shared machines.
    Exponential,
}

/// A link latency: `fixed_us` plus a random jitter. In lockstep it is rounded
/// to whole samples; in real time it is applied in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Latency {
    /// Fixed part [us], typically 0-20000.
    pub fixed_us: f64,
    /// Scale of the jitter [us]: the upper bound (uniform) or the mean (exponential).
    pub jitter_us: f64,
    /// Distribution of the jitter.
    pub jitter: JitterKind,
}

impl Latency {
    /// Validates the latency.
    pub fn validate(&self) -> Result<(), GainError> {
        Check::non_negative("fixed_us", self.fixed_us)?;
        Check::non_negative("jitter_us", self.jitter_us)
    }

    /// Whether this latency is zero.
    pub fn is_zero(&self) -> bool {
        self.fixed_us == 0.0 && (self.jitter == JitterKind::None || self.jitter_us == 0.0)
    }
}

/// Per-channel Gaussian noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    /// Standard deviation per channel `[x1 rad, x2 rad/s, x3 m, x4 m/s]`, typically 1e-4-1e-2.
    pub std: [f64; 4],
}

/// Quantization of the positions (after noise, as an encoder's output is always on its grid).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Quantization {
    /// Angle encoder counts per revolution [1/rev], typically 1024-40000; 0 = off.
    pub encoder_counts_per_rev: f64,
    /// Cart position resolution [m], typically 1e-5-1e-3; 0 = off.
    pub cart_resolution_m: f64,
}

impl Quantization {
    /// Rounds `x1` and `x3` to their grids.
    pub fn apply(&self, x: &mut [f64; 4]) {
        if self.encoder_counts_per_rev > 0.0 {
            let q = std::f64::consts::TAU / self.encoder_counts_per_rev;
            x[0] = (x[0] / q).round() * q;
        }
        if self.cart_resolution_m > 0.0 {
            let q = self.cart_resolution_m;
            x[2] = (x[2] / q).round() * q;
        }
    }
}

/// Whole-sample dropout: at each sample a burst starts with `probability` and
/// marks `burst` consecutive samples invalid (the controller holds the last valid reading).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Dropout {
    /// Probability that a burst starts at a sample, in [0, 1].
    pub probability: f64,
    /// Burst length [samples], >= 1.
    pub burst: u32,
}

impl Default for Dropout {
    fn default() -> Self {
        Self {
            probability: 0.0,
            burst: 1,
        }
    }
}

/// Bit mask with all four channels valid.
pub const ALL_VALID: u32 = 0b1111;

/// Stream identifiers mixed into the seed.
const STREAM_NOISE: u64 = 0x6e6f_6973_6500_0001;
const STREAM_DROPOUT: u64 = 0x6472_6f70_0000_0002;
const STREAM_MEAS_LATENCY: u64 = 0x6d6c_6174_0000_0003;
const STREAM_CMD_LATENCY: u64 = 0x636c_6174_0000_0004;

fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ id)
}

/// The sensor: turns the true state into the published, perturbed one.
#[derive(Debug, Clone)]
pub struct Sensor {
    faults: Faults,
    /// No noise, quantization or dropout: the sensed state is the true one.
    clean: bool,
    noise: [Option<Normal<f64>>; 4],
    noise_rng: ChaCha8Rng,
    dropout_rng: ChaCha8Rng,
    burst_left: u32,
}

impl Sensor {
    /// A sensor with validated faults and the scenario seed.
    ///
    /// # Panics
    /// If a noise standard deviation is negative or not finite (validation refuses both).
    pub fn new(faults: &Faults, seed: u64) -> Self {
        let clean = faults.noise == Noise::default()
            && faults.quantization == Quantization::default()
            && faults.dropout.probability == 0.0;
        Self {
            faults: *faults,
            clean,
            noise: faults
                .noise
                .std
                .map(|s| (s > 0.0).then(|| Normal::new(0.0, s).expect("validated std"))),
            noise_rng: stream(seed, STREAM_NOISE),
            dropout_rng: stream(seed, STREAM_DROPOUT),
            burst_left: 0,
        }
    }

    /// Senses `x`: noise, then quantization, then dropout. Returns the
    /// perturbed channels and their validity mask. Invalid channels carry the
    /// perturbed value anyway, so that the record is complete.
    pub fn sense(&mut self, x: &[f64; 4]) -> ([f64; 4], u32) {
        if self.clean {
            return (*x, ALL_VALID);
        }
        let mut y = *x;
        for (v, n) in y.iter_mut().zip(&self.noise) {
            if let Some(n) = n {
                *v += n.sample(&mut self.noise_rng);
            }
        }
        self.faults.quantization.apply(&mut y);
        let d = self.faults.dropout;
        if self.burst_left == 0
            && d.probability > 0.0
            && self.dropout_rng.random_bool(d.probability)
        {
            self.burst_left = d.burst;
        }
        let valid = if self.burst_left > 0 {
            self.burst_left -= 1;
            0
        } else {
            ALL_VALID
        };
        (y, valid)
    }
}

/// Draws per-sample latencies for one link.
#[derive(Debug, Clone)]
pub struct LatencyModel {
    latency: Latency,
    rng: ChaCha8Rng,
    /// Without jitter every draw is the same and takes nothing from the
    /// stream: the last `(period_ns, samples)` asked for.
    fixed_samples: Option<(u64, u64)>,
}

impl LatencyModel {
    fn new(latency: Latency, rng: ChaCha8Rng) -> Self {
        Self {
            latency,
            rng,
            fixed_samples: None,
        }
    }

    /// Whether draws are constant (no jitter): `draw_us` is then `fixed_us`
    /// and draws nothing from the random stream.
    fn jitter_free(&self) -> bool {
        self.latency.jitter_us <= 0.0 || self.latency.jitter == JitterKind::None
    }

    /// The measurement link's model.
    pub fn measurement(faults: &Faults, seed: u64) -> Self {
        Self::new(
            faults.measurement_latency,
            stream(seed, STREAM_MEAS_LATENCY),
        )
    }

    /// The command link's model.
    pub fn command(faults: &Faults, seed: u64) -> Self {
        Self::new(faults.command_latency, stream(seed, STREAM_CMD_LATENCY))
    }

    /// The next sample's latency [us].
    ///
    /// # Panics
    /// If `jitter_us` is not finite (validation refuses it).
    pub fn draw_us(&mut self) -> f64 {
        let l = self.latency;
        let jitter = match l.jitter {
            _ if l.jitter_us <= 0.0 => 0.0,
            JitterKind::None => 0.0,
            JitterKind::Uniform => self.rng.random::<f64>() * l.jitter_us,
            JitterKind::Exponential => Exp::new(1.0 / l.jitter_us)
                .expect("validated jitter")
                .sample(&mut self.rng),
        };
        l.fixed_us + jitter
    }

    /// The next sample's latency in whole samples of `period_ns` (lockstep), rounded to nearest.
    pub fn draw_samples(&mut self, period_ns: u64) -> u64 {
        match self.fixed_samples {
            Some((p, n)) if p == period_ns => n,
            _ => {
                let us = self.draw_us();
                let n = (us * 1e3 / period_ns as f64).round() as u64;
                if self.jitter_free() {
                    self.fixed_samples = Some((period_ns, n));
                }
                n
            }
        }
    }
}

/// A first-in first-out delay line: items come out in the order they went
/// in, each no earlier than its due time (a tick index in lockstep, or
/// nanoseconds in real time). A jittered latency never reorders samples.
#[derive(Debug, Clone)]
pub struct DelayLine<T> {
    queue: VecDeque<(u64, T)>,
    last_due: u64,
}

impl<T> Default for DelayLine<T> {
    fn default() -> Self {
        Self {
            queue: VecDeque::new(),
            last_due: 0,
        }
    }
}

impl<T> DelayLine<T> {
    /// Queues `item`, due at `due` or after the previous item, whichever is later.
    pub fn push(&mut self, due: u64, item: T) {
        let due = due.max(self.last_due);
        self.last_due = due;
        self.queue.push_back((due, item));
    }

    /// Takes the oldest item due at or before `now`.
    pub fn pop_due(&mut self, now: u64) -> Option<T> {
        if self.queue.front().is_some_and(|(d, _)| *d <= now) {
            self.queue.pop_front().map(|(_, t)| t)
        } else {
            None
        }
    }

    /// Takes the oldest item, due or not (to flush at the end of a run).
    pub fn pop(&mut self) -> Option<T> {
        self.queue.pop_front().map(|(_, t)| t)
    }

    /// When the oldest item is due, if any (to sleep until then).
    pub fn next_due(&self) -> Option<u64> {
        self.queue.front().map(|(d, _)| *d)
    }

    /// Number of items in flight.
    pub fn len(&self) -> usize {
        self.queue.len()
    }

    /// Whether nothing is in flight.
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
}

#[cfg(test)]
// Expected values here are exact by construction (0, +-1, clamps, powers of two).
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn a_stall_withholds_exactly_its_ticks_and_needs_one() {
        let s = Stall {
            at_seq: 10,
            ticks: 3,
        };
        let withheld: Vec<u64> = (0..20).filter(|&q| s.withholds(q)).collect();
        assert_eq!(withheld, [10, 11, 12]);
        let far = Stall {
            at_seq: u64::MAX - 1,
            ticks: 5,
        };
        assert!(far.withholds(u64::MAX - 1) && !far.withholds(3));
        let faults = Faults {
            stall: Some(Stall {
                at_seq: 5,
                ticks: 0,
            }),
            ..Faults::default()
        };
        assert!(faults.any());
        let e = faults.validate().unwrap_err();
        assert_eq!(e.to_string(), "stall.ticks = 0: must be >= 1 tick");
    }

    #[test]
    fn quantization_by_hand() {
        let q = Quantization {
            encoder_counts_per_rev: 4.0,
            cart_resolution_m: 0.01,
        };
        // Grid pi/2: 1.0 rad rounds to pi/2 (1.0/1.5708 = 0.64 -> 1).
        let mut x = [1.0, 0.3, 0.123, 0.4];
        q.apply(&mut x);
        assert!((x[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((x[2] - 0.12).abs() < 1e-12);
        assert_eq!((x[1], x[3]), (0.3, 0.4));
    }

    #[test]
    fn delay_line_keeps_order_and_tells_the_next_due_time() {
        let mut d = DelayLine::default();
        assert_eq!(d.next_due(), None);
        d.push(5, 'a');
        d.push(3, 'b'); // due 3 but behind 'a': comes out at 5
        d.push(7, 'c');
        assert_eq!((d.next_due(), d.len()), (Some(5), 3));
        assert_eq!(d.pop_due(4), None);
        assert_eq!(d.pop_due(5), Some('a'));
        assert_eq!(d.pop_due(5), Some('b'));
        assert_eq!(d.next_due(), Some(7));
        assert_eq!(d.pop(), Some('c'));
        assert!(d.is_empty());
    }

    #[test]
    fn dropout_bursts_have_the_set_length() {
        let f = Faults {
            dropout: Dropout {
                probability: 0.01,
                burst: 7,
            },
            ..Faults::default()
        };
        let mut s = Sensor::new(&f, 42);
        let mut run = 0;
        let mut runs = Vec::new();
        for _ in 0..100_000 {
            let (_, v) = s.sense(&[0.0; 4]);
            if v == 0 {
                run += 1;
            } else if run > 0 {
                runs.push(run);
                run = 0;
            }
        }
        assert!(!runs.is_empty());
        // Back-to-back bursts merge into multiples of 7.
        assert!(runs.iter().all(|r| r % 7 == 0), "{runs:?}");
    }

    #[test]
    fn a_jitter_free_latency_is_the_same_every_draw_and_cached_per_period() {
        let f = Faults {
            measurement_latency: Latency {
                fixed_us: 2600.0,
                // A scale without a distribution is no jitter at all.
                jitter_us: 500.0,
                jitter: JitterKind::None,
            },
            ..Faults::default()
        };
        let mut m = LatencyModel::measurement(&f, 3);
        // 2600 us at 1 ms is 2.6 -> 3 samples; at 0.5 ms 5.2 -> 5.
        assert_eq!(m.draw_samples(1_000_000), 3);
        assert_eq!(m.draw_samples(1_000_000), 3);
        assert_eq!(m.draw_samples(500_000), 5);
        assert_eq!(m.draw_samples(1_000_000), 3);
        // With jitter every draw is fresh, and the same seed repeats them.
        let mut f = f;
        f.measurement_latency.jitter = JitterKind::Uniform;
        let draws = |seed| {
            let mut m = LatencyModel::measurement(&f, seed);
            (0..50).map(|_| m.draw_samples(100_000)).collect::<Vec<_>>()
        };
        let a = draws(3);
        assert_eq!(a, draws(3));
        assert!(a.iter().any(|&n| n != a[0]), "{a:?}");
        // 2600..3100 us at 0.1 ms: 26..31 samples.
        assert!(a.iter().all(|n| (26..=31).contains(n)), "{a:?}");
    }

    #[test]
    fn a_sensor_without_faults_passes_the_state_through() {
        let mut s = Sensor::new(&Faults::default(), 1);
        let x = [0.1, -0.2, 0.3, -0.0];
        let (y, valid) = s.sense(&x);
        assert_eq!(y.map(f64::to_bits), x.map(f64::to_bits));
        assert_eq!(valid, ALL_VALID);
        // A burst length alone (no probability) is no fault either.
        let f = Faults {
            dropout: Dropout {
                probability: 0.0,
                burst: 9,
            },
            ..Faults::default()
        };
        assert_eq!(Sensor::new(&f, 1).sense(&x).1, ALL_VALID);
    }

    #[test]
    fn same_seed_same_noise() {
        let f = Faults {
            noise: Noise {
                std: [1e-3, 0.0, 1e-3, 0.0],
            },
            ..Faults::default()
        };
        let (mut a, mut b) = (Sensor::new(&f, 7), Sensor::new(&f, 7));
        for _ in 0..100 {
            assert_eq!(a.sense(&[0.1; 4]), b.sense(&[0.1; 4]));
        }
        let mut c = Sensor::new(&f, 8);
        assert_ne!(a.sense(&[0.1; 4]), c.sense(&[0.1; 4]));
    }
}
