//! The pure math of pendulum-hil: the cart-pole of eqs 1-8, the CHSMC,
//! HNTSMC and HRNTSMC controllers, the LESO of eqs 32-40, the fault models,
//! the indexes of eqs 66-68, scenarios, the [`rig::Rig`] boundary at the
//! hardware with its simulated cart-pole, the safety supervisor, and the
//! tick-by-tick loop that the in-process simulation and the processes share.
//!
//! This crate must not depend on I/O, a clock, iceoryx2 or MCAP: time is data
//! (integer nanoseconds of plant time), and every random draw is seeded.
//!
//! One closed-loop tick, by hand:
//! ```
//! use common::control::{Controller, ControllerKind, Sample};
//! use common::model::{Plant, State};
//! use common::scenario::Scenario;
//!
//! let s = Scenario::paper(2, ControllerKind::Hrntsmc).unwrap();
//! let mut ctrl = s.controller.build(s.plant, s.readings);
//! let plant = Plant { params: s.plant, disturbance: s.plant_disturbance() };
//! let x = State::from(s.initial_state);
//! let out = ctrl.update(&Sample { t_ns: 0, x: s.initial_state });
//! assert!(out.u.abs() <= 30.0);
//! let next = plant.rk4_step(0.0, &x, out.u, 1e-3);
//! assert!(next[0] > x[0]); // pushed back towards the upright
//! ```

pub mod campaign;
pub mod check;
pub mod control;
pub mod design;
pub mod estimation;
pub mod faults;
pub mod knob;
pub mod linear;
pub mod metrics;
pub mod model;
pub mod params;
pub mod rig;
pub mod round_trip;
pub mod safety;
pub mod scenario;
pub mod sim;
pub mod text;
