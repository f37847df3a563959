//! What was actually in force for a run: per process ([`InForce`], read back from the OS after
//! the real-time settings were applied) and for the machine ([`Machine`]: kernel, CPU, frequency
//! governor, virtualisation). Both go into the run's provenance and its report, so a timing
//! number is never read without the conditions it was measured under.
//!
//! Everything is read from the OS (`pthread_getschedparam`, `sched_getaffinity`,
//! `/proc/self/status`, `prctl`, `/proc` and `/sys`). A fact the OS does not give is `None`
//! (a container without `cpufreq`, for instance), never a guess.

use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// The scheduling of the calling thread and its process, as the OS reports it.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct InForce {
    /// The thread's scheduling policy: `SCHED_OTHER`, `SCHED_FIFO`, `SCHED_RR`, ...
    pub policy: String,
    /// Its static priority (1-99 under `SCHED_FIFO`/`SCHED_RR`, 0 otherwise).
    pub priority: i32,
    /// The CPUs the thread may run on.
    pub affinity: Vec<usize>,
    /// Memory locked in the process (`VmLck`) [kB]: non-zero after a granted mlockall.
    pub locked_kb: Option<u64>,
    /// The thread's timer slack [ns].
    pub timer_slack_ns: Option<u64>,
    /// Whether this binary was built without optimisation (a debug build).
    pub debug_build: bool,
}

impl InForce {
    /// Reads the calling thread's settings back from the OS.
    pub fn probe() -> Self {
        use thread_priority::{
            NormalThreadSchedulePolicy as N, RealtimeThreadSchedulePolicy as R,
            ThreadSchedulePolicy as P, thread_native_id, thread_schedule_policy_param,
        };
        let (policy, priority) = match thread_schedule_policy_param(thread_native_id()) {
            Ok((p, params)) => {
                let name = match p {
                    P::Realtime(R::Fifo) => "SCHED_FIFO",
                    P::Realtime(R::RoundRobin) => "SCHED_RR",
                    P::Realtime(R::Deadline) => "SCHED_DEADLINE",
                    P::Normal(N::Other) => "SCHED_OTHER",
                    P::Normal(N::Batch) => "SCHED_BATCH",
                    P::Normal(N::Idle) => "SCHED_IDLE",
                };
                (name.to_owned(), params.sched_priority)
            }
            Err(e) => (format!("unknown ({e:?})"), 0),
        };
        let affinity = {
            use nix::sched::{CpuSet, sched_getaffinity};
            use nix::unistd::Pid;
            sched_getaffinity(Pid::from_raw(0)).map_or_else(
                |_| Vec::new(),
                |set| {
                    (0..CpuSet::count())
                        .filter(|&c| set.is_set(c).unwrap_or(false))
                        .collect()
                },
            )
        };
        let locked_kb = std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| status_kb(&s, "VmLck"));
        let timer_slack_ns = nix::sys::prctl::get_timerslack()
            .ok()
            .and_then(|v| u64::try_from(v).ok());
        Self {
            policy,
            priority,
            affinity,
            locked_kb,
            timer_slack_ns,
            debug_build: cfg!(debug_assertions),
        }
    }

    /// One line: `SCHED_FIFO 80, CPUs [1], 2048 kB locked, slack 1000 ns`.
    pub fn summary(&self) -> String {
        let mut s = if self.priority > 0 {
            format!("{} {}", self.policy, self.priority)
        } else {
            self.policy.clone()
        };
        let _ = write!(s, ", CPUs {:?}", self.affinity);
        if let Some(kb) = self.locked_kb {
            let _ = write!(s, ", {kb} kB locked");
        }
        if let Some(ns) = self.timer_slack_ns {
            let _ = write!(s, ", timer slack {ns} ns");
        }
        if self.debug_build {
            s += ", DEBUG BUILD";
        }
        s
    }
}

/// A `kB` field of `/proc/<pid>/status` (`VmRSS`, `VmLck`, ...).
pub fn status_kb(status: &str, field: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// The resident set of process `pid` [kB], if it is alive and readable.
pub fn resident_kb(pid: u32) -> Option<u64> {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| status_kb(&s, "VmRSS"))
}

/// The machine a run ran on.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Machine {
    /// Kernel release (`/proc/sys/kernel/osrelease`).
    pub kernel: Option<String>,
    /// Whether the kernel is a PREEMPT_RT one (`/sys/kernel/realtime`, or `PREEMPT_RT` in its
    /// version string).
    pub preempt_rt: bool,
    /// CPU model name (`/proc/cpuinfo`).
    pub cpu_model: Option<String>,
    /// CPUs online.
    pub cpus: usize,
    /// The frequency governor of each CPU that has one, deduplicated (`performance`,
    /// `powersave`, ...); empty without cpufreq (common in virtual machines).
    pub governors: Vec<String>,
    /// The hypervisor, when the machine is a virtual machine (`kvm`, `vmware`, `qemu`, ...), or
    /// `"unknown hypervisor"` when the CPU says it runs under one that is not named.
    pub virtual_machine: Option<String>,
}

impl Machine {
    /// Reads the machine's facts from `/proc` and `/sys`.
    pub fn probe() -> Self {
        Self::probe_under(Path::new("/"))
    }

    /// As [`probe`](Self::probe), with `/proc` and `/sys` under `root` (for tests).
    pub fn probe_under(root: &Path) -> Self {
        let read = |p: &str| std::fs::read_to_string(root.join(p)).ok();
        let cpuinfo = read("proc/cpuinfo").unwrap_or_default();
        let kernel = read("proc/sys/kernel/osrelease").map(|s| s.trim().to_owned());
        let version = read("proc/sys/kernel/version").unwrap_or_default();
        let preempt_rt = read("sys/kernel/realtime").is_some_and(|s| s.trim() == "1")
            || version.contains("PREEMPT_RT");
        let cpu_model = cpuinfo
            .lines()
            .find_map(|l| {
                let (k, v) = l.split_once(':')?;
                (k.trim() == "model name").then(|| v.trim().to_owned())
            })
            .filter(|s| !s.is_empty());
        let cpus = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
        let mut governors: Vec<String> = (0..cpus)
            .filter_map(|c| {
                read(&format!(
                    "sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"
                ))
            })
            .map(|s| s.trim().to_owned())
            .collect();
        governors.sort();
        governors.dedup();
        let hypervisor_flag = cpuinfo
            .lines()
            .filter(|l| l.starts_with("flags"))
            .any(|l| l.split_whitespace().any(|f| f == "hypervisor"));
        let dmi = [
            "sys/class/dmi/id/sys_vendor",
            "sys/class/dmi/id/product_name",
        ]
        .iter()
        .filter_map(|p| read(p))
        .map(|s| s.trim().to_lowercase())
        .collect::<Vec<_>>()
        .join(" ");
        let named = [
            ("kvm", "kvm"),
            ("qemu", "qemu"),
            ("vmware", "vmware"),
            ("virtualbox", "virtualbox"),
            ("xen", "xen"),
            ("microsoft corporation", "hyper-v"),
            ("amazon ec2", "amazon ec2"),
            ("google compute engine", "google compute engine"),
            ("cloud hypervisor", "cloud-hypervisor"),
            ("firecracker", "firecracker"),
        ]
        .iter()
        .find(|(key, _)| dmi.contains(key))
        .map(|(_, name)| (*name).to_owned());
        let virtual_machine =
            named.or_else(|| hypervisor_flag.then(|| "unknown hypervisor".to_owned()));
        Self {
            kernel,
            preempt_rt,
            cpu_model,
            cpus,
            governors,
            virtual_machine,
        }
    }

    /// One line for a report.
    pub fn summary(&self) -> String {
        format!(
            "{} ({} CPUs), kernel {}{}, governor {}, {}",
            self.cpu_model.as_deref().unwrap_or("unknown CPU"),
            self.cpus,
            self.kernel.as_deref().unwrap_or("unknown"),
            if self.preempt_rt { " PREEMPT_RT" } else { "" },
            if self.governors.is_empty() {
                "none (no cpufreq)".to_owned()
            } else {
                self.governors.join("/")
            },
            self.virtual_machine.as_ref().map_or_else(
                || "bare metal".to_owned(),
                |v| format!("virtual machine ({v})")
            ),
        )
    }
}

/// The CPU the plant and the controller share by default in real time at SCHED_FIFO: the
/// highest of the monitor's CPUs, when it has two or more (the monitor keeps the others), and
/// only where SCHED_FIFO is permitted ([`crate::fifo_permitted`]); `--plant-cpu` or
/// `--controller-cpu` replace it.
///
/// Why one CPU for both: a virtual machine's vCPU can be held off for up to 100 ms when the host
/// is busy. Measured 2026-12-24 on the project's 2-vCPU VM beside `stress-ng --cpu 2`:
/// `monitor baseline --rt-fifo 80 --mlockall` had lateness p99 78 ms and max 100.1 ms (912
/// overruns in 20 s). Unpinned, the README's main job tripped the 100 ms watchdog twice in two
/// runs (at 13.4 s and 60.7 s, exit 3): the controller's vCPU stopped while the plant's ran, so
/// commands stopped coming (202 and 721 measurements lost in the controller's full link).
/// Pinned to one CPU, a held vCPU stops both: the plant passes it as a stall (counted, the force
/// held, the watchdog not fed stale ticks), and the run ended upright with exit 0 (77 stalls,
/// the longest 100 ms, no sample lost). Their work per tick is microseconds, so sharing costs
/// nothing a period notices (BENCHMARKS.md, "The main job, pinned and unpinned").
pub fn default_shared_cpu(affinity: &[usize]) -> Option<usize> {
    (affinity.len() >= 2)
        .then(|| affinity.iter().copied().max())
        .flatten()
}

/// This host's name (`/proc/sys/kernel/hostname`), or `unknown host`.
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_owned())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown host".to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_fields_are_read_in_kilobytes() {
        let s = "Name:\tplant-proc\nVmLck:\t    2048 kB\nVmRSS:\t   10532 kB\n";
        assert_eq!(status_kb(s, "VmRSS"), Some(10_532));
        assert_eq!(status_kb(s, "VmLck"), Some(2_048));
        assert_eq!(status_kb(s, "VmSwap"), None);
    }

    #[test]
    fn the_calling_thread_is_read_back() {
        let f = InForce::probe();
        // A test thread is not real time unless someone made it so.
        assert!(f.policy.starts_with("SCHED_"), "{f:?}");
        assert!(!f.affinity.is_empty(), "{f:?}");
        assert_eq!(f.debug_build, cfg!(debug_assertions));
    }

    #[test]
    fn a_virtual_machine_is_named_from_dmi_or_the_cpu_flag() {
        let root = std::env::temp_dir().join(format!("machine-probe-{}", std::process::id()));
        let put = |p: &str, s: &str| {
            let f = root.join(p);
            std::fs::create_dir_all(f.parent().unwrap()).unwrap();
            std::fs::write(f, s).unwrap();
        };
        put(
            "proc/cpuinfo",
            "processor\t: 0\nmodel name\t: Test CPU @ 2.0GHz\nflags\t\t: fpu hypervisor sse\n",
        );
        put("proc/sys/kernel/osrelease", "6.1.0-rt\n");
        put("proc/sys/kernel/version", "#1 SMP PREEMPT_RT\n");
        let m = Machine::probe_under(&root);
        assert_eq!(m.cpu_model.as_deref(), Some("Test CPU @ 2.0GHz"));
        assert_eq!(m.kernel.as_deref(), Some("6.1.0-rt"));
        assert!(m.preempt_rt);
        assert_eq!(m.virtual_machine.as_deref(), Some("unknown hypervisor"));
        put("sys/class/dmi/id/sys_vendor", "QEMU\n");
        assert_eq!(
            Machine::probe_under(&root).virtual_machine.as_deref(),
            Some("qemu")
        );
        std::fs::remove_dir_all(&root).unwrap();
    }
}
