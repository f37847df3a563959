//! Watching a peer process for its death, cheaply enough to ask once a tick.
//!
//! A [`ProcessWatch`] holds a pidfd (Linux 5.3 and later) of the process. The kernel makes it
//! readable once the process has exited (a zombie included), so [`ProcessWatch::gone`] is one
//! `poll` with a zero timeout: no listing of nodes, no `/proc` read, no signal, and no wrong
//! answer when the pid is reused, since the descriptor names the process itself. Measured on the
//! project's 2-vCPU VM (`cargo bench -p hil-runtime --bench watch`, 2026-12-21): 0.61 us per
//! check of a live process, 0.57 us of a dead one.

use std::os::fd::OwnedFd;

/// A process watched through its pidfd.
#[derive(Debug)]
pub struct ProcessWatch {
    pid: u32,
    fd: OwnedFd,
}

/// Why a process cannot be watched.
#[derive(Debug, thiserror::Error)]
#[error("watching process {pid} (pidfd_open): {source}")]
pub struct WatchError {
    /// The process.
    pub pid: u32,
    /// The OS's reason (`ESRCH`: it is already gone; `ENOSYS`: a kernel before 5.3).
    #[source]
    pub source: std::io::Error,
}

impl ProcessWatch {
    /// Watches process `pid`. A process already gone is an error (`ESRCH`).
    pub fn open(pid: u32) -> Result<Self, WatchError> {
        let err = |source| WatchError { pid, source };
        let raw = i32::try_from(pid)
            .ok()
            .and_then(rustix::process::Pid::from_raw)
            .ok_or_else(|| err(std::io::Error::from(std::io::ErrorKind::InvalidInput)))?;
        let fd = rustix::process::pidfd_open(raw, rustix::process::PidfdFlags::empty())
            .map_err(|e| err(e.into()))?;
        Ok(Self { pid, fd })
    }

    /// The watched process's pid.
    pub fn pid(&self) -> u32 {
        self.pid
    }

    /// Whether the process has exited (or was killed). Never blocks. A poll that fails (it
    /// does not, on a valid pidfd) counts as alive: the watchdog is still there behind it.
    pub fn gone(&self) -> bool {
        use rustix::event::{PollFd, PollFlags, Timespec, poll};
        let mut fds = [PollFd::new(&self.fd, PollFlags::IN)];
        let zero = Timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        matches!(poll(&mut fds, Some(&zero)), Ok(n) if n > 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Command;

    #[test]
    fn a_killed_process_is_gone_and_a_live_one_is_not() {
        let mut child = Command::new("sleep").arg("30").spawn().unwrap();
        let w = ProcessWatch::open(child.id()).unwrap();
        assert_eq!(w.pid(), child.id());
        assert!(!w.gone());
        child.kill().unwrap();
        // Not reaped yet (a zombie): already gone. Wait for the kernel to mark it, without
        // a time limit in the assertion.
        while !w.gone() {
            std::thread::yield_now();
        }
        assert!(w.gone(), "stays gone");
        child.wait().unwrap();
        assert!(w.gone(), "reaped: still gone");
        assert!(ProcessWatch::open(std::process::id()).is_ok_and(|me| !me.gone()));
    }

    #[test]
    fn a_process_that_does_not_exist_cannot_be_watched() {
        let mut child = Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        let e = ProcessWatch::open(pid).unwrap_err();
        assert_eq!(e.pid, pid);
        assert!(ProcessWatch::open(0).is_err());
        assert!(ProcessWatch::open(u32::MAX).is_err());
    }
}
