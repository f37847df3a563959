//! The in-process tools: the paper's reproduction (`paper`, and its Figures 4-14 in
//! `figures`), the controller design tools (`tune`: CMA-ES over the Table 4 indexes;
//! `linearize`: the closed loop's poles about the upright), and stress campaigns (`sweep`, on
//! every core through `parallel`). The case / controller / scenario choice they share is
//! `knobs::case`.
//!
//! Everything here runs the math of `common` in process. It may use `common`, `runtime`, `knobs`
//! and `charts`; it does not use `supervise` (the sweep's lockstep check starts the `monitor`
//! binary as a separate process). Its charts (the paper's figures, the tuner's convergence, the
//! pole-zero map, the sweep's heat maps) are drawn by `charts`: here is only what they show.

pub mod command;
pub mod figures;
pub mod linearize;
pub mod paper;
pub mod parallel;
pub mod sweep;
pub mod tune;
