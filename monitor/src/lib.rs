//! The monitor's library: the machine's timer baseline (`baseline`), the paper reproduction (`paper`, `figures`),
//! the controller design tools (`tune`, `linearize`), a HIL
//! run's supervision (`run`), its recording (`record`: the only code that
//! writes MCAP; `timing`: HdrHistogram interval logs) and its report.
//! The `monitor` binary is a thin command line over these; the end-to-end
//! tests and the offline tools read recorded files back through `record`.

pub mod analysis;
pub mod analyze;
pub mod baseline;
pub mod case_args;
pub mod figures;
pub mod linearize;
pub mod paper;
pub mod provenance;
pub mod record;
pub mod recover;
pub mod report;
pub mod rig_choice;
pub mod run;
pub mod timing;
pub mod tune;
