//! What a run's records cannot tell, learned by the supervisor while it ran: the processes'
//! own counters and real-time settings, how they exited, what the recorder dropped. It is
//! written as the last metadata record of `run.mcap` ([`PROVENANCE_METADATA_NAME`]) and read
//! back by `monitor analyze`, so that everything `report.json` says comes from the file alone.

use std::collections::BTreeMap;

use link::protocol::{ControllerStats, PlantStats};
use runtime::{InForce, Machine};
use serde::{Deserialize, Serialize};

use crate::baseline::Baseline;
use crate::limits::Limits;

use record::{PROVENANCE_METADATA_NAME, RunMetadata};

/// The supervisor's facts about a run; see the module docs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunFacts {
    /// The real-time options asked for (`fifo=… mlockall=… …`).
    pub rt_requested: String,
    /// Stopped by Ctrl-C or SIGTERM.
    pub interrupted: bool,
    /// Why a child crashed, if one did.
    pub crash: Option<String>,
    /// Exit status of each child, by process name (`killed` if it had to be).
    pub exits: BTreeMap<String, String>,
    /// The plant's `--stats-out` file.
    pub plant_stats: Option<PlantStats>,
    /// The controller's `--stats-out` file.
    pub controller_stats: Option<ControllerStats>,
    /// The rig emulator's `--stats-out` file (`rig.json`), when the run started one: what the
    /// rig itself saw (sessions, refused takeovers, foreign packets, clamped forces).
    pub rig_emulator_stats: Option<rig::emulator::EmulatorStats>,
    /// What a remote run's bridges did (`bridge.json`, `monitor run --remote`).
    pub bridge: Option<link::protocol::remote::BridgeStats>,
    /// Records dropped at the recorder's full queue.
    pub recorder_dropped: u64,
    /// The machine the run ran on.
    pub machine: Option<Machine>,
    /// The monitor's own scheduling, read back from the OS.
    pub monitor_in_force: Option<InForce>,
    /// Resident memory of each process at the start and at the end of the run.
    pub resident: BTreeMap<String, Resident>,
    /// The bare loop measured just before the run, in the same sitting (`monitor soak`).
    pub baseline: Option<Baseline>,
    /// The competing load that ran beside the loop (`--load`), if any.
    pub load: Option<String>,
    /// The limits the run was judged against.
    pub limits: Option<Limits>,
}

/// Resident set of one process [kB], when the links were up and when the plant stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Resident {
    /// At the start of the run [kB].
    pub start_kb: u64,
    /// At the end of the run [kB].
    pub end_kb: u64,
}

const EXIT_SUFFIX: &str = "_exit";

/// `v` as JSON (the stats types always serialize).
fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

impl RunFacts {
    /// The key/values of the provenance record. The children's stats are stored whole, as
    /// JSON; the real-time settings they applied also get a key of their own each, for a reader
    /// of the file.
    pub fn to_metadata(&self) -> RunMetadata {
        let mut m = BTreeMap::from([
            ("rt_requested".to_owned(), self.rt_requested.clone()),
            ("interrupted".to_owned(), self.interrupted.to_string()),
            (
                "recorder_dropped".to_owned(),
                self.recorder_dropped.to_string(),
            ),
        ]);
        if let Some(c) = &self.crash {
            m.insert("crash".to_owned(), c.clone());
        }
        for (name, rt, stats) in [
            (
                "plant",
                self.plant_stats.as_ref().map(|s| json(&s.rt)),
                self.plant_stats.as_ref().map(json),
            ),
            (
                "controller",
                self.controller_stats.as_ref().map(|s| json(&s.rt)),
                self.controller_stats.as_ref().map(json),
            ),
        ] {
            m.insert(
                format!("{name}_rt_applied"),
                rt.unwrap_or_else(|| "unknown".to_owned()),
            );
            if let Some(s) = stats {
                m.insert(format!("{name}_stats"), s);
            }
        }
        if let Some(v) = &self.rig_emulator_stats {
            m.insert("rig_emulator_stats".to_owned(), json(v));
        }
        if let Some(v) = &self.bridge {
            m.insert("bridge".to_owned(), json(v));
        }
        for (name, status) in &self.exits {
            m.insert(format!("{name}{EXIT_SUFFIX}"), status.clone());
        }
        if let Some(v) = &self.machine {
            m.insert("machine".to_owned(), json(v));
        }
        if let Some(v) = &self.monitor_in_force {
            m.insert("monitor_in_force".to_owned(), json(v));
        }
        if !self.resident.is_empty() {
            m.insert("resident_kb".to_owned(), json(&self.resident));
        }
        if let Some(v) = &self.baseline {
            m.insert("baseline".to_owned(), json(v));
        }
        if let Some(v) = &self.load {
            m.insert("load".to_owned(), v.clone());
        }
        if let Some(v) = &self.limits {
            m.insert("limits".to_owned(), json(v));
        }
        m
    }

    /// Reads the facts back from a provenance record, and says what in it could not be read
    /// (a child's stats in another version's shape, say): those facts are then unknown, the
    /// rest is kept.
    pub fn from_metadata(m: &RunMetadata) -> (Self, Vec<String>) {
        fn read<T: serde::de::DeserializeOwned>(
            m: &RunMetadata,
            key: &str,
            what: &str,
            unread: &mut Vec<String>,
        ) -> Option<T> {
            match m.get(key).map(|s| serde_json::from_str(s)).transpose() {
                Ok(v) => v,
                Err(e) => {
                    unread.push(format!(
                        "the `{PROVENANCE_METADATA_NAME}` record's {key} could not be read \
                         ({e}; written by another version?): {what} unknown"
                    ));
                    None
                }
            }
        }
        let mut unread = Vec::new();
        let plant_stats: Option<PlantStats> = read(
            m,
            "plant_stats",
            "the plant's own counters are",
            &mut unread,
        );
        let controller_stats: Option<ControllerStats> = read(
            m,
            "controller_stats",
            "the controller's own counters are",
            &mut unread,
        );
        let rig_emulator_stats = read(
            m,
            "rig_emulator_stats",
            "the rig emulator's own counters are",
            &mut unread,
        );
        let bridge = read(m, "bridge", "the bridges' counts are", &mut unread);
        let machine = read(m, "machine", "the machine is", &mut unread);
        let monitor_in_force = read(
            m,
            "monitor_in_force",
            "the monitor's scheduling is",
            &mut unread,
        );
        let resident =
            read(m, "resident_kb", "the resident memory is", &mut unread).unwrap_or_default();
        let baseline = read(m, "baseline", "the machine floor is", &mut unread);
        let limits = read(m, "limits", "the run's limits are", &mut unread);
        let recorder_dropped = match m.get("recorder_dropped").map(|v| v.parse::<u64>()) {
            None => 0,
            Some(Ok(n)) => n,
            Some(Err(e)) => {
                unread.push(format!(
                    "the `{PROVENANCE_METADATA_NAME}` record's recorder_dropped could not be \
                     read ({e})"
                ));
                0
            }
        };
        let facts = Self {
            rt_requested: m.get("rt_requested").cloned().unwrap_or_default(),
            interrupted: m.get("interrupted").is_some_and(|v| v == "true"),
            crash: m.get("crash").cloned(),
            exits: m
                .iter()
                .filter_map(|(k, v)| Some((k.strip_suffix(EXIT_SUFFIX)?.to_owned(), v.clone())))
                .collect(),
            plant_stats,
            controller_stats,
            rig_emulator_stats,
            bridge,
            recorder_dropped,
            machine,
            monitor_in_force,
            resident,
            baseline,
            load: m.get("load").cloned(),
            limits,
        };
        (facts, unread)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn facts_round_trip_through_the_metadata_record() {
        let controller = ControllerStats {
            process: "controller".to_owned(),
            clock: link::Clock::Lockstep,
            rt: runtime::RtApplied {
                warnings: vec!["no CAP_SYS_NICE".to_owned()],
                ..runtime::RtApplied::default()
            },
            answered: 10_001,
            flagged_missed: 25,
            links: link::protocol::ControllerLinks::default(),
            stop: None,
            error: Some("a failure".to_owned()),
        };
        let facts = RunFacts {
            rt_requested: "fifo=None mlockall=false".to_owned(),
            interrupted: true,
            crash: Some("plant-proc exited with signal: 9".to_owned()),
            exits: BTreeMap::from([
                ("plant-proc".to_owned(), "killed".to_owned()),
                ("controller-proc".to_owned(), "exit status: 0".to_owned()),
            ]),
            plant_stats: None,
            controller_stats: Some(controller),
            rig_emulator_stats: Some(rig::emulator::EmulatorStats {
                sessions: 1,
                samples: 20_001,
                ..rig::emulator::EmulatorStats::default()
            }),
            bridge: Some(link::protocol::remote::BridgeStats {
                endpoint: "tcp/10.0.0.2:7447".to_owned(),
                monitor: vec![link::protocol::remote::RouteCount {
                    service: "p/truth".to_owned(),
                    way: "from-network".to_owned(),
                    forwarded: 5001,
                    ..Default::default()
                }],
                ..Default::default()
            }),
            recorder_dropped: 17,
            machine: Some(runtime::Machine::probe()),
            monitor_in_force: Some(runtime::InForce::probe()),
            resident: BTreeMap::from([(
                "plant".to_owned(),
                Resident {
                    start_kb: 100,
                    end_kb: 104,
                },
            )]),
            baseline: None,
            load: Some("cpu:2".to_owned()),
            limits: Some(crate::limits::default_limits()),
        };
        let m = facts.to_metadata();
        assert_eq!(m["plant-proc_exit"], "killed");
        assert!(m["controller_rt_applied"].contains("no CAP_SYS_NICE"));
        assert_eq!(m["plant_rt_applied"], "unknown");
        assert_eq!(RunFacts::from_metadata(&m), (facts.clone(), vec![]));
        // Stats that do not parse (another version's shape) are unknown, and said to be.
        let mut bad = m;
        bad.insert(
            "controller_stats".to_owned(),
            "{\"answered\": 3}".to_owned(),
        );
        let (read, unread) = RunFacts::from_metadata(&bad);
        assert_eq!(read.controller_stats, None);
        assert_eq!(read.exits, facts.exits);
        assert_eq!(unread.len(), 1);
        assert!(
            unread[0].contains("controller_stats could not be read"),
            "{unread:?}"
        );
    }
}
