//! [`SyncAhead`]: the file under an MCAP writer, synced ahead by a helper thread so that the
//! sync that closes it has little left to write.

use std::fs::File;
use std::io::Write;
use std::sync::mpsc::{self, SyncSender};
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;

/// How many bytes the writer may write before [`SyncAhead`] syncs them (on its helper thread).
const SYNC_AHEAD_EVERY: u64 = 4 << 20;

/// The file under an MCAP writer, synced ahead: every [`SYNC_AHEAD_EVERY`] bytes written, a
/// helper thread syncs the data written so far (`sync_data`) while the writer goes on. The
/// sync that closes the file then has at most the last few megabytes left to write, not the
/// whole run: the 30 MB of a 100 s lockstep run, written in about a second, took about 40 ms to
/// sync when the run ended, on this project's machine. (Only starting the write-back, without
/// the sync, is not enough: the disk's cache flush then falls on the next sync of any file, the
/// children's stats files at the end of the run.) The file is still synced when closed, and a
/// failed sync of the helper is reported then ([`SyncAhead::finish`]): both go through one open
/// file, which reports a write-back error to one sync only.
#[derive(Debug)]
pub(super) struct SyncAhead {
    pub(super) file: File,
    /// Bytes written since the helper was last woken.
    pending: u64,
    /// Wakes the helper (`None` if it could not be started: nothing is synced ahead then).
    wake: Option<SyncSender<()>>,
    helper: Option<JoinHandle<()>>,
    /// The helper's first failed sync.
    failed: Arc<OnceLock<std::io::Error>>,
}

impl SyncAhead {
    pub(super) fn new(file: File) -> Self {
        let failed = Arc::new(OnceLock::new());
        let (wake, woken) = mpsc::sync_channel::<()>(1);
        let helper = file.try_clone().ok().and_then(|clone| {
            let failed = Arc::clone(&failed);
            std::thread::Builder::new()
                .name("mcap-sync".into())
                .spawn(move || {
                    while woken.recv().is_ok() {
                        if let Err(e) = clone.sync_data() {
                            let _ = failed.set(e);
                        }
                    }
                })
                .ok()
        });
        Self {
            file,
            pending: 0,
            wake: helper.is_some().then_some(wake),
            helper,
            failed,
        }
    }

    /// Stops the helper (after the sync it is in) and returns its first error, if any.
    pub(super) fn finish(&mut self) -> std::io::Result<()> {
        self.wake = None;
        if let Some(h) = self.helper.take() {
            let _ = h.join();
        }
        match Arc::get_mut(&mut self.failed).and_then(OnceLock::take) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Write for SyncAhead {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.pending += n as u64;
        if self.pending >= SYNC_AHEAD_EVERY {
            self.pending = 0;
            // A helper still syncing syncs this too when it is done: no need to wait for it.
            if let Some(w) = &self.wake {
                let _ = w.try_send(());
            }
        }
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl std::io::Seek for SyncAhead {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.file.seek(pos)
    }
}

impl Drop for SyncAhead {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}
