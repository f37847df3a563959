//! The scenario a command runs: a paper case and controller, or a scenario file
//! (`--case`, `--controller`, `--scenario`).

use anyhow::Result;
use common::control::ControllerKind;
use common::scenario::Scenario;
use std::path::PathBuf;

/// Parses a controller name for the command line.
pub fn parse_controller(s: &str) -> Result<ControllerKind, String> {
    ControllerKind::from_name(&s.to_ascii_lowercase())
        .ok_or_else(|| format!("'{s}' is not one of chsmc, hntsmc, hrntsmc"))
}

/// `--case`, `--controller` or `--scenario`.
#[derive(Debug, Clone, clap::Args)]
pub struct CaseArgs {
    /// Paper case 1, 2 or 3 (ignored with --scenario).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=3))]
    pub case: u8,
    /// Controller (ignored with --scenario).
    #[arg(long, value_parser = parse_controller, default_value = "hrntsmc")]
    pub controller: ControllerKind,
    /// A scenario TOML (e.g. a tuned.toml) instead of a paper case; its gains are used.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
}

impl CaseArgs {
    /// The scenario file, or the paper case with the controller's Table 1-2 gains.
    pub fn load(&self) -> Result<Scenario> {
        Ok(match &self.scenario {
            Some(p) => runtime::load_scenario(p)?,
            None => Scenario::paper(self.case, self.controller)?,
        })
    }

    /// Where the scenario comes from, for reports.
    pub fn source(&self) -> String {
        self.scenario.as_ref().map_or_else(
            || format!("case {}", self.case),
            |p| p.display().to_string(),
        )
    }
}
