//! In-process runs on every core: the one place `monitor tune` (its start
//! runs) and `monitor sweep` (its campaign) evaluate scenarios in parallel.
//! The work is spread with rayon; results come back to the calling thread,
//! which alone writes files and draws progress.

use anyhow::{Context, Result};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

/// A pool of `threads` workers (0: one per core).
fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("eval-{i}"))
        .build()
        .context("starting the evaluation threads")
}

/// The number of workers `threads` means (0: one per core).
pub fn workers(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism().map_or(1, usize::from)
    } else {
        threads
    }
}

/// `f` of every item, on `threads` workers (0: one per core), in item order.
pub fn map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync + Send,
) -> Result<Vec<R>> {
    Ok(pool(threads)?.install(|| items.par_iter().map(f).collect()))
}

/// Evaluates `f` on every item on `threads` workers (0: one per core) and
/// hands each result to `done`, on the calling thread, as soon as it is ready
/// (so in the order they finish). Once `stop()` is true no further item is
/// started; those already running finish and are handed over too. An error
/// from `done` stops the rest in the same way and is returned. Returns the
/// number of results handed over.
pub fn stream<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync + Send,
    stop: impl Fn() -> bool + Sync + Send,
    mut done: impl FnMut(R) -> Result<()>,
) -> Result<u64> {
    let pool = pool(threads)?;
    let abort = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<R>();
    std::thread::scope(|scope| {
        let (abort, f, stop, pool) = (&abort, &f, &stop, &pool);
        scope.spawn(move || {
            pool.install(|| {
                items.par_iter().for_each_with(tx, |tx, item| {
                    if abort.load(Ordering::Relaxed) || stop() {
                        return;
                    }
                    // The receiver only goes away after an error; nothing to hand over then.
                    let _ = tx.send(f(item));
                });
            });
        });
        let mut handed = 0u64;
        let mut first_error = None;
        for r in rx {
            if first_error.is_some() {
                continue;
            }
            match done(r) {
                Ok(()) => handed += 1,
                Err(e) => {
                    abort.store(true, Ordering::Relaxed);
                    first_error = Some(e);
                }
            }
        }
        first_error.map_or(Ok(handed), Err)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    #[test]
    fn map_keeps_the_order() {
        let v: Vec<u64> = (0..1000).collect();
        assert_eq!(
            map(&v, 2, |x| x * x).unwrap(),
            v.iter().map(|x| x * x).collect::<Vec<_>>()
        );
    }

    #[test]
    fn stream_hands_over_everything_once() {
        let v: Vec<u64> = (0..500).collect();
        let mut got = Vec::new();
        let n = stream(
            &v,
            2,
            |x| x + 1,
            || false,
            |r| {
                got.push(r);
                Ok(())
            },
        )
        .unwrap();
        got.sort_unstable();
        assert_eq!(n, 500);
        assert_eq!(got, (1..=500).collect::<Vec<_>>());
    }

    #[test]
    fn a_stop_starts_nothing_new_but_hands_over_what_ran() {
        let v: Vec<u64> = (0..10_000).collect();
        let started = AtomicU64::new(0);
        let stop = AtomicBool::new(false);
        let mut handed = 0u64;
        let n = stream(
            &v,
            2,
            |x| {
                // The tenth run to start asks for the stop (as Ctrl-C would).
                if started.fetch_add(1, Ordering::SeqCst) + 1 == 10 {
                    stop.store(true, Ordering::SeqCst);
                }
                *x
            },
            || stop.load(Ordering::SeqCst),
            |_| {
                handed += 1;
                Ok(())
            },
        )
        .unwrap();
        let started = started.load(Ordering::SeqCst);
        assert_eq!(n, handed);
        assert_eq!(n, started, "every run started was handed over");
        // Ten, and at most one more per other worker that had already checked.
        assert!((10..=11).contains(&started), "{started}");
    }

    #[test]
    fn an_error_from_done_stops_the_rest_and_is_returned() {
        let v: Vec<u64> = (0..10_000).collect();
        let mut seen = 0;
        let e = stream(
            &v,
            2,
            |x| *x,
            || false,
            |_| {
                seen += 1;
                if seen == 3 {
                    anyhow::bail!("disk full")
                }
                Ok(())
            },
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "disk full");
        assert_eq!(seen, 3, "nothing is handed over after the error");
    }
}
