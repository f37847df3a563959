//! State and disturbance observers.

mod leso;

pub use leso::{Leso, LesoGains, Schedule};

/// One sample's inputs to an observer of a second-order channel
/// `y'' = f + b u + n`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObserverInput {
    /// Schedule time [s] of the sample (plant time since start).
    pub t: f64,
    /// Measured output y (an angle or a position).
    pub y: f64,
    /// Nominal drift f at this sample.
    pub f: f64,
    /// Nominal input gain b at this sample.
    pub b: f64,
    /// Force applied from this sample on [N] (saturated).
    pub u: f64,
}

/// The observer's estimates at the current sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// Estimated output y_hat.
    pub y: f64,
    /// Estimated rate y'_hat.
    pub rate: f64,
    /// Estimated lumped disturbance n_hat.
    pub n: f64,
}

/// A discrete-time observer advanced once per sample, explicitly:
/// `advance(dt)` integrates from the previous sample to this one using the
/// inputs latched at the previous sample, then `latch` records this sample's.
pub trait Observer: Send {
    /// Integrates over `dt` [s] with the inputs of the previous `latch`.
    /// Does nothing before the first `latch`.
    fn advance(&mut self, dt: f64);
    /// Records this sample's inputs for the next `advance`.
    fn latch(&mut self, input: &ObserverInput);
    /// The current estimates.
    fn estimate(&self) -> Estimate;
    /// Sets the estimates (used for the initial state).
    fn set(&mut self, e: Estimate);
}
