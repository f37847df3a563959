//! The monitor's library: the machine's timer baseline (`baseline`), the paper reproduction
//! (`paper`, `figures`), the controller design tools (`tune`, `linearize`), a HIL run's
//! supervision (`run`), its recording (`record`: the only code that writes MCAP, and the
//! checked reader; `timing`: HdrHistogram interval logs), its analysis (`analysis`: one fold,
//! live and offline) and report (`report`, `provenance`), and the offline tools on a recorded
//! run (`analyze`, `compare`, `replay`, `plot`, `export`, `recover`). The `monitor` binary is a
//! thin command line over these.

pub mod analysis;
pub mod analyze;
pub mod baseline;
pub mod case_args;
pub mod compare;
pub mod export;
pub mod figures;
pub mod linearize;
pub mod paper;
pub mod parallel;
pub mod plot;
pub mod provenance;
pub mod record;
pub mod recover;
pub mod replay;
pub mod report;
pub mod rig_choice;
pub mod run;
pub mod soak;
pub mod status;
pub mod sweep;
pub mod timing;
pub mod tune;
pub mod verdict;
