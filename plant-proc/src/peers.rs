//! The plant's watch on its peers' processes, cheap enough for every tick.
//!
//! Once the controller is Ready, the plant asks iceoryx2 which processes publish its commands
//! (the pids recorded in their nodes' ids) and opens a `runtime::ProcessWatch` on each, and one
//! on the monitor that started it (`--parent-pid`). A look is one zero-timeout poll of a pidfd
//! (0.6 us, `cargo bench -p hil-runtime --bench watch`), so the real-time loop looks at the
//! controller at every tick and a killed controller's force is zero from the next tick on,
//! whatever the watchdog's setting. The
//! 100 ms peer check (`crate::controller_gone`) still reads the controller's Stop event, and
//! lists iceoryx2's nodes (0.3-0.4 ms) only when no process could be watched (a kernel before
//! Linux 5.3, or a publisher whose node does not say its pid).

use link::protocol::PlantPorts;
use runtime::ProcessWatch;

/// The watched peers of one run.
#[derive(Debug, Default)]
pub struct Peers {
    controller: Vec<ProcessWatch>,
    monitor: Option<ProcessWatch>,
}

impl Peers {
    /// Watches the command publishers of `ports` and the monitor `monitor_pid`. A process that
    /// cannot be watched is a warning on stderr (the slower checks remain).
    pub fn open(ports: &PlantPorts, monitor_pid: Option<u32>) -> Self {
        let mut controller = Vec::new();
        for pid in ports.controller_pids() {
            match ProcessWatch::open(pid) {
                Ok(w) => controller.push(w),
                Err(e) => eprintln!("plant-proc: warning: the controller: {e}"),
            }
        }
        if controller.is_empty() {
            eprintln!(
                "plant-proc: warning: no controller process to watch: a dead controller is \
                 found by the 100 ms peer check or the watchdog"
            );
        }
        let monitor = monitor_pid.and_then(|pid| {
            ProcessWatch::open(pid)
                .inspect_err(|e| eprintln!("plant-proc: warning: the monitor: {e}"))
                .ok()
        });
        Self {
            controller,
            monitor,
        }
    }

    /// Whether the controller's processes are watched (else only the peer check finds it gone).
    pub fn watching_controller(&self) -> bool {
        !self.controller.is_empty()
    }

    /// Why the controller is lost at tick `tick`, if every watched publisher of commands is gone.
    pub fn controller_dead(&self, tick: u64) -> Option<String> {
        // Once a tick: one poll per watched process, nothing allocated unless all are gone.
        if self.controller.is_empty() || !self.controller.iter().all(ProcessWatch::gone) {
            return None;
        }
        let pids: Vec<u32> = self.controller.iter().map(ProcessWatch::pid).collect();
        Some(format!(
            "the controller is gone (at tick {tick}): its process {pids:?} exited"
        ))
    }

    /// Whether the watched monitor is gone.
    pub fn monitor_dead(&self) -> bool {
        self.monitor.as_ref().is_some_and(ProcessWatch::gone)
    }
}
