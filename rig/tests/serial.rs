//! `SerialRig` and `rig-emulator --serial`'s line, with faults on the bytes: every corrupted
//! frame is counted and never applied, and a line that stops talking is a lost link. The tests
//! assert values and counts, never times.

use common::control::ControllerKind;
use common::rig::{Reading, Rig, RigFaults};
use common::scenario::Scenario;
use rig::calibration::Calibration;
use rig::serial::DEFAULT_BAUD;
use rig::serial_emulator::{LineFaults, SerialEmulator, SerialEmulatorStats};
use rig::{Pacing, SerialConfig, SerialRig};
use runtime::{Pacer, Sleep, now_ns};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

fn at_rest() -> Scenario {
    let mut s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
    s.initial_state = [0.0; 4];
    s
}

/// A serial emulator with `faults` on its line, served on a thread; its counts once stopped.
struct Served {
    path: String,
    stop: Arc<AtomicBool>,
    stats: Arc<Mutex<SerialEmulatorStats>>,
    thread: Option<JoinHandle<()>>,
}

impl Served {
    fn start(faults: LineFaults) -> Self {
        let mut e = SerialEmulator::open(
            &at_rest(),
            Calibration::default(),
            DEFAULT_BAUD,
            Duration::from_secs(5),
            Duration::from_secs(1),
            faults,
        )
        .expect("opening the serial emulator");
        let path = e.path().to_owned();
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(Mutex::new(SerialEmulatorStats::default()));
        let (flag, out) = (Arc::clone(&stop), Arc::clone(&stats));
        let thread = std::thread::spawn(move || {
            e.serve(|| flag.load(Ordering::Relaxed)).unwrap();
            *out.lock().unwrap() = e.stats();
        });
        Self {
            path,
            stop,
            stats,
            thread: Some(thread),
        }
    }

    fn finish(mut self) -> SerialEmulatorStats {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.join().unwrap();
        }
        *self.stats.lock().unwrap()
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A force that changes every tick (so that a wrongly applied one shows in the state).
fn force(k: u64) -> f64 {
    2.0 * ((k as f64) * 0.05).sin()
}

/// Reads and writes `ticks` ticks in lockstep; every reading, and the driver's counts.
fn drive(path: &str, ticks: u64) -> (Vec<Reading>, common::rig::RigStats) {
    let mut rig = SerialRig::connect(
        SerialConfig::new(path, DEFAULT_BAUD),
        Calibration::default(),
        Pacing::Lockstep,
    )
    .expect("connecting");
    let mut out = Vec::new();
    for k in 0..ticks {
        out.push(rig.read(k));
        rig.write(k, force(k));
    }
    rig.safe_stop();
    (out, rig.stats())
}

#[test]
fn a_line_that_flips_drops_and_adds_bytes_never_gets_a_corrupted_frame_applied() {
    const TICKS: u64 = 1500;
    let clean = Served::start(LineFaults::default());
    let (want, clean_counts) = drive(&clean.path, TICKS);
    let clean_line = clean.finish();
    // A clean line breaks no frame. (On a loaded machine an answer may take longer than the
    // 50 ms after which lockstep asks again; the answer to the first ask is then a late one,
    // counted out of order: at most one per re-send.)
    let late = clean_counts.rejected.out_of_order;
    assert_eq!(clean_counts.rejected.total(), late, "{clean_counts:?}");
    assert!(late <= clean_counts.retransmits, "{clean_counts:?}");
    assert_eq!(clean_line.session.rejected.total(), 0, "{clean_line:?}");
    assert_eq!(clean_line.line.flipped + clean_line.line.dropped, 0);
    assert!(want.iter().all(|r| r.valid == 0b1111));

    let faults = LineFaults {
        flip_prob: 2e-4,
        drop_prob: 2e-4,
        noise_prob: 5e-3,
        seed: 7,
        ..LineFaults::default()
    };
    let noisy = Served::start(faults);
    let (got, counts) = drive(&noisy.path, TICKS);
    let line = noisy.finish();
    // The faults were hit, in both directions, and each broken frame was counted by its
    // receiver.
    assert!(
        line.line.flipped > 0 && line.line.dropped > 0 && line.line.noise > 0,
        "{line:?}"
    );
    let broken = counts.rejected;
    assert!(
        broken.framing + broken.bad_checksum + broken.truncated + broken.malformed > 0,
        "{counts:?}"
    );
    assert!(line.session.rejected.total() > 0, "{line:?}");
    assert!(counts.retransmits > 0, "{counts:?}");
    // A lost answer is re-asked for: every tick was read, and every reading is the clean
    // line's, bit for bit (the same forces were applied, at the same ticks, and nothing else).
    assert_eq!(counts.missing, 0, "{counts:?}");
    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(
            (g.x.map(f64::to_bits), g.valid),
            (w.x.map(f64::to_bits), w.valid),
            "tick {k}: {counts:?} {line:?}"
        );
    }
}

#[test]
fn a_line_that_stops_talking_is_a_lost_link_and_the_readings_come_back_after_it() {
    // The line pauses for 150 ms every 400 ms: far longer than lost_after (10) ticks.
    let served = Served::start(LineFaults {
        pause_every: Some(Duration::from_millis(400)),
        pause_for: Duration::from_millis(150),
        ..LineFaults::default()
    });
    let mut rig = SerialRig::connect(
        SerialConfig::new(&served.path, DEFAULT_BAUD),
        Calibration::default(),
        Pacing::Realtime,
    )
    .expect("connecting");
    let tick_ns = 1_000_000;
    let pacer = Pacer::new(now_ns() + tick_ns, tick_ns, Sleep::Absolute);
    let mut lost_at = None;
    let mut valid_after = 0;
    for k in 0..900 {
        pacer.wait(k);
        let r = rig.read(k);
        rig.write(k, 0.0);
        if lost_at.is_none() && rig.faults().contains(RigFaults::LINK_LOST) {
            lost_at = Some(k);
        }
        if lost_at.is_some() && r.valid != 0 {
            valid_after += 1;
        }
    }
    let counts = rig.stats();
    drop(rig);
    let line = served.finish();
    assert!(line.line.pauses >= 1, "{line:?}");
    assert!(
        lost_at.is_some(),
        "the pause never became a lost link: {counts:?}"
    );
    assert!(counts.missing >= 10, "{counts:?}");
    // The link stays lost (latched, the supervisor tripped), but the record shows the rig
    // talking again.
    assert!(valid_after > 0, "{counts:?} {line:?}");
}
