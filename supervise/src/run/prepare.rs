//! The first phase of a run: the prefix claimed, the output directory made ready, the scenario
//! written for the children, every consumer created. Nothing is written before the prefix is
//! this run's: a refused run leaves its `--out` as it found it.

use super::feed::{Consumers, Feed, Last};
use super::foxglove::LiveView;
use super::params::ParamsPort;
use super::plan::{Plan, RIG_CALIBRATION_FILE};
use anyhow::{Context, Result, bail};
use link::Link;
use link::protocol::MonitorPorts;
use observe::BadInput;
use record::split_files_and_tmp;
use runtime::Machine;
use std::path::{Path, PathBuf};

/// A run, prepared: its prefix claimed, its files begun.
pub(super) struct Prepared {
    /// The machine, probed at the start.
    pub(super) machine: Machine,
    /// `scenario.toml`, which the children read.
    pub(super) scenario_path: PathBuf,
    /// `rig.toml`, the rig's calibration (`--rig-calibration`), which the plant reads.
    pub(super) rig_calibration_path: Option<PathBuf>,
    /// The monitor's ports and every consumer.
    pub(super) feed: Feed,
    /// The monitor's node, held to the end of the run (dropped after its ports).
    _link: Link,
}

/// Prepares `plan`'s run; see the module docs.
pub(super) fn prepare(plan: &Plan) -> Result<Prepared> {
    let machine = Machine::probe();
    // Read, not touched, until the prefix is this run's.
    let others = other_runs_files(&plan.out, plan.force)?;
    let link = Link::open("monitor")?;
    // A prefix held by a live run is refused before anything of this run exists: the other
    // run is not touched.
    link.claim(&plan.names)
        .map_err(|e| BadInput(e.to_string()))?;
    // Two monitors started on one prefix at the same instant both get past that check. The
    // second one to open a port then either fails to (the first one's subscriber is the only
    // one a tap allows) or opens it beside the first's; in both cases the claim, asked again,
    // names the other run, and that is the error, not the port's.
    let ports = MonitorPorts::open(&link, &plan.names, plan.clock);
    link.claim(&plan.names)
        .map_err(|e| BadInput(e.to_string()))?;
    let ports = ports.context("opening the monitor's ports")?;
    // The live view's port is taken before anything is written too: a port in use leaves the
    // output directory as it was.
    let mut live = LiveView::start(plan)?;
    let remote = plan.remote.as_ref().map(|r| r.controller_on);
    let mut params = ParamsPort::open(&link, &plan.names, &plan.scenario, remote)?;
    if let Some(l) = &mut live {
        // The parameters are there for a viewer that connects while the start waits for one.
        l.steer(&mut params);
        l.wait_for_viewer(plan);
    }
    // Only now is anything written.
    prepare_out_dir(&plan.out, &others)?;
    let scenario_toml = plan.scenario.to_toml_string();
    let scenario_path = plan.out.join("scenario.toml");
    std::fs::write(&scenario_path, &scenario_toml)
        .with_context(|| format!("writing {}", scenario_path.display()))?;
    let rig_calibration_path = plan
        .calibration
        .as_ref()
        .map(|(_, text)| {
            let p = plan.out.join(RIG_CALIBRATION_FILE);
            std::fs::write(&p, text)
                .with_context(|| format!("writing {}", p.display()))
                .map(|()| p)
        })
        .transpose()?;
    let consumers = Consumers::new(plan, &scenario_toml, live)?;
    Ok(Prepared {
        machine,
        scenario_path,
        rig_calibration_path,
        feed: Feed {
            consumers,
            ports,
            last: Last::default(),
            params,
        },
        _link: link,
    })
}

/// Every file `monitor run` writes into its output directory.
pub const RUN_FILES: [&str; 13] = [
    "run.mcap",
    "timing.hlog",
    "report.json",
    "report.md",
    "scenario.toml",
    RIG_CALIBRATION_FILE,
    "plant.json",
    "controller.json",
    "plant.log",
    "controller.log",
    "rig.json",
    "rig.log",
    "rig.addr",
];

/// Looks at `dir`, touching nothing: refuses one holding another run's files (any of
/// [`RUN_FILES`], or a temporary file of one) unless `force`; the names of the files that
/// [`prepare_out_dir`] is to remove.
fn other_runs_files(dir: &Path, force: bool) -> Result<Vec<String>> {
    if dir.exists() && !dir.is_dir() {
        bail!(BadInput(format!(
            "--out {}: is a file, not a directory",
            dir.display()
        )));
    }
    let mut found: Vec<String> = RUN_FILES
        .iter()
        .flat_map(|f| [(*f).to_owned(), format!("{f}.tmp")])
        .filter(|f| dir.join(f).exists())
        .collect();
    // The files of a split recording (`run-000.mcap`, …), and one's temporary file (a monitor
    // killed while opening it).
    found.extend(
        split_files_and_tmp(dir)
            .iter()
            .filter_map(|p| Some(p.file_name()?.to_string_lossy().into_owned())),
    );
    if !found.is_empty() && !force {
        bail!(BadInput(format!(
            "--out {} holds another run's files ({}): choose another --out, or pass --force \
             to remove them first",
            dir.display(),
            found.join(", ")
        )));
    }
    Ok(found)
}

/// Makes `dir` ready for a run, once the run may go ahead: removes `others` (another run's
/// files, found by [`other_runs_files`] with `--force`), so that none of them is left beside
/// the new ones, and creates `dir`. Other files are left alone.
fn prepare_out_dir(dir: &Path, others: &[String]) -> Result<()> {
    for f in others {
        let p = dir.join(f);
        std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}
