//! Stress campaigns, the pure half of `monitor sweep`: a grid or a sample
//! of the fault space (latency, noise, quantization, dropout, the
//! controller's model error), one in-process run per point, controller and
//! seed, and the summaries a campaign is read by.
//!
//! - [`axis`]: the axes, their units, and how their values are written;
//! - [`sampling`]: grid, random and Latin-hypercube points;
//! - [`spec`]: a validated campaign, its numbered runs and its shards;
//! - [`evaluate`]: one run scored as `monitor run` scores a recorded one;
//! - [`aggregate`]: seeds aggregated, levels, and per controller the latency
//!   it tolerates, the LESO error against noise, the noise that doubles AICE.
//!
//! Threads, files and progress live in the monitor.

pub mod aggregate;
pub mod axis;
pub mod evaluate;
pub mod sampling;
pub mod spec;

pub use aggregate::{ControllerSummary, Group, Levels, Metric, Stat, summarise};
pub use axis::{Axis, Values};
pub use evaluate::{LesoRow, Outcome, Row, TripRow, evaluate, run};
pub use sampling::{Method, Sampling};
pub use spec::{Campaign, CampaignError, RunId, Shard, Spec};
