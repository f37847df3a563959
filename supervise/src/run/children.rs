//! The children of a run: how they are stopped, and how a failed one is described.

use anyhow::Result;
use runtime::ChildGuard;
use std::path::Path;
use std::time::{Duration, Instant};

/// Stops `child` as `ChildGuard::stop` does (it gets `grace` to exit by itself, then SIGTERM
/// and `grace` again, then SIGKILL), calling `read` in between, which reads every queue and
/// says whether it found anything (it pauses `pause` after a pass that found nothing). The exit
/// status, or `None` if the child had to be killed.
pub(super) fn stop_reading(
    child: &mut ChildGuard,
    grace: Duration,
    pause: Duration,
    mut read: impl FnMut() -> Result<bool>,
) -> Result<Option<std::process::ExitStatus>> {
    let mut since = Instant::now();
    let mut terminated = false;
    loop {
        if matches!(child.try_wait(), Ok(Some(_)) | Err(_)) {
            // Exited (or no longer waitable): `stop` reaps it and gives its status at once.
            return Ok(child.stop(Duration::ZERO));
        }
        let any = read()?;
        if since.elapsed() > grace {
            if terminated {
                return Ok(child.wait_or_kill(Duration::ZERO));
            }
            child.terminate();
            terminated = true;
            since = Instant::now();
        }
        if !any {
            std::thread::sleep(pause);
        }
    }
}

/// The children that exited with a failure, each named with how it ended and the last error
/// line of its log (routine status lines are left out: they would bury the cause); `None`
/// while every child runs or succeeded.
pub(super) fn failed_children(children: &mut [ChildGuard], out: &Path) -> Result<Option<String>> {
    let mut exited = Vec::new();
    for c in children.iter_mut() {
        if let Some(status) = c.try_wait()? {
            exited.push((c.name().to_owned(), Some(status)));
        }
    }
    Ok(failures(&exited, out))
}

/// The children among `exited` (name, exit status; `None` if the monitor had to kill it)
/// that failed, described as by [`failed_children`].
pub(super) fn failures(
    exited: &[(String, Option<std::process::ExitStatus>)],
    out: &Path,
) -> Option<String> {
    let failed: Vec<String> = exited
        .iter()
        .filter_map(|(name, status)| {
            let status = status.filter(|s| !s.success())?;
            let log = out.join(format!("{}.log", name.trim_end_matches("-proc")));
            Some(describe_exit(name, status, &log))
        })
        .collect();
    (!failed.is_empty()).then(|| failed.join("; "))
}

/// `"controller-proc was killed by signal 9 (SIGKILL) (log: DIR/controller.log)"`, or
/// `"plant-proc exited with code 1: plant-proc: error: ... (log: DIR/plant.log)"`: how the
/// child ended, then its last error line if its log has one.
pub(super) fn describe_exit(name: &str, status: std::process::ExitStatus, log: &Path) -> String {
    let how = format!("{name} {}", runtime::describe_exit(status));
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let error = text
        .lines()
        .rev()
        .find(|l| l.contains(": error: "))
        .map(|l| format!(": {}", excerpt(l.trim(), 500)));
    format!(
        "{how}{} (log: {})",
        error.unwrap_or_default(),
        log.display()
    )
}

/// At most `max` bytes of `text` (cut at a character boundary, marked with `...`).
pub(super) fn excerpt(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_owned();
    }
    let mut end = max;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}...", &text[..end])
}
