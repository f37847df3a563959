//! A HIL run, supervised: `run` (one run of the three processes), `soak` (a long one judged
//! against tail limits) and `baseline` (the machine's own timer floor).
//!
//! | module | what |
//! |---|---|
//! | `run` | one run, as a sequence of phases (`run::run_plan`): the plan from the options, the prefix and the output directory, spawning `plant-proc` and `controller-proc`, the handshake, the live loop (a `run::Source` into every `observe::consumer::Consumer`), the stop, the facts, the report |
//! | `soak` | a long real-time run after a baseline, with a live status, judged by `observe::verdict`: the run's plan first, then its phases |
//! | `baseline` | a bare loop on the plant's pacer, to measure the machine's timer jitter |
//! | `status` | the live status line |
//! | `command` | run, soak and baseline as the `monitor` binary's subcommands: options in, [`runtime::Done`] out |
//! | `rig_choice` | `--rig`: the simulated plant, or a rig driver (and its emulator) |
//!
//! This is the only crate of the monitor that starts processes for a run and reads the clock
//! for it. It may use everything below it (`common`, `link`, `runtime`, `rig`, `record`,
//! `observe`), and nothing above (`charts`, `lab`, the `monitor` binary).

pub mod baseline;
pub mod command;
pub mod rig_choice;
pub mod run;
pub mod soak;
pub mod status;
pub mod stream;
