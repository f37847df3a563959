//! What a run was: one fold over its records, live and offline alike, and what is said of it.
//!
//! | module | what |
//! |---|---|
//! | `analysis` | [`analysis::RunAnalysis`], the fold over a run's records (the scorer of eqs 66-68, the LESO errors, timing, gaps, missed cycles, events) |
//! | `consumer` | [`consumer::Consumer`], what takes a run's records in order (the fold, the timing log; live, the recording too) |
//! | `timing` | HdrHistogram interval logs (`timing.hlog`) and the timing quantiles |
//! | `report` | [`report::Report`], `report.json` and `report.md` |
//! | `verdict` | the limits a run is judged against, and the verdict |
//! | `provenance` | the facts of a run (machine, build, real-time settings in force) recorded beside it |
//! | `baseline` | the machine's timer floor, as the report carries it |
//! | `input` | [`BadInput`], the error of input that breaks a rule (exit code 2) |
//! | `analyze`, `compare`, `export`, `recover`, `replay` | the offline tools on a recorded run |
//! | `command` | those tools as the `monitor` binary's subcommands: options in, [`runtime::Done`] out |
//!
//! It owns no process, reads no clock and draws no plot: `supervise` feeds the same fold live,
//! and `charts` draws what it finds. It may use `common`, `link` (the payload types),
//! `runtime` (bounded file reads and whole writes) and `record`.

pub mod analysis;
pub mod analyze;
pub mod baseline;
pub mod command;
pub mod compare;
pub mod consumer;
pub mod export;
pub mod input;
pub mod limits;
pub mod provenance;
pub mod recover;
pub mod replay;
pub mod report;
pub mod timing;
pub mod verdict;

pub use input::BadInput;
