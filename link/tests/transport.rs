//! Behaviour of the link crate over real iceoryx2 shared memory (threads and processes of one
//! machine). Every test uses its own service prefix. No test asserts timings.

use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

use link::foreign::{ImpostorMeasurement, OtherVersionMeasurement};
use link::{
    ForceCommand, Link, LinkError, LinkOptions, Measurement, Payload, PlantTruth, RunEvent,
    RunEventKind, Rx, Sequenced, ServiceNames, Telemetry, fresh_run_id,
};

/// Generous bound for anything that waits on another thread or process.
const PATIENCE: Duration = Duration::from_secs(30);

fn names(test: &str) -> ServiceNames {
    ServiceNames::new(&format!("{}-{test}", fresh_run_id())).unwrap()
}

/// Polls `rx` until a sample arrives or [`PATIENCE`] runs out.
fn recv_patiently<T: Payload + Sequenced>(rx: &mut Rx<T>) -> Option<T> {
    let start = Instant::now();
    while start.elapsed() < PATIENCE {
        if let Some(v) = rx.try_recv().unwrap() {
            return Some(v);
        }
        thread::sleep(Duration::from_micros(200));
    }
    None
}

fn round_trip<T: Payload + Sequenced + PartialEq>(link: &Link, service: &str, values: &[T]) {
    let options = LinkOptions::block(8);
    let mut rx = link.subscriber::<T>(service, options).unwrap();
    let mut tx = link.publisher::<T>(service, options).unwrap();
    for v in values {
        tx.send(v).unwrap();
    }
    for v in values {
        assert_eq!(rx.try_recv().unwrap().as_ref(), Some(v));
    }
    assert_eq!(rx.try_recv().unwrap(), None);
    assert_eq!(tx.sent(), values.len() as u64);
    assert_eq!(rx.received(), values.len() as u64);
    assert_eq!(rx.lost(), 0);
}

#[test]
fn every_payload_type_round_trips_unchanged() {
    let n = names("roundtrip");
    let link = Link::open("roundtrip").unwrap();

    let m: Vec<Measurement> = (0..3)
        .map(|i| Measurement {
            seq: i,
            t_ns: 1_000_000 * i,
            stamp_ns: 42 + i,
            x: [0.1, -0.2, 0.3 * i as f64, f64::MAX],
            valid: 0b1011,
            skipped: 0,
            skipped_total: 0,
        })
        .collect();
    round_trip(&link, n.measurement(), &m);

    let truth = PlantTruth {
        seq: 0,
        t_ns: 5,
        stamp_ns: 6,
        x: [1.0, 2.0, 3.0, 4.0],
        sensed: [1.1, 2.1, 3.1, 4.1],
        valid: 0xf,
        flags: PlantTruth::RAW,
        n1: 0.5,
        n2: -0.5,
        u_applied: 7.25,
        u_age_ns: 1_500,
        command_seq: link::NO_COMMAND,
        missed_cycles: 3,
        tick_lateness_ns: 12,
        round_trip_ns: 13,
        wake_ns: 14,
        compute_ns: 15,
        delivery_ns: 16,
        network_ns: 17,
        missed_by_cause: [1, 0, 2, 0, 0, 0],
        raw_counts: [-1, 2, -3, 4],
        raw_actuator: -5,
        raw_rig_us: 6,
        raw_valid: 0xf,
        _pad: 0,
    };
    round_trip(&link, n.truth(), &[truth, PlantTruth { seq: 1, ..truth }]);

    let cmd = ForceCommand {
        seq: 0,
        answers_seq: 9,
        t_ns: 10,
        u: -3.5,
        u_unsat: -12.0,
        recv_stamp_ns: 100,
        send_stamp_ns: 200,
        flags: ForceCommand::MISSED,
        _pad: 0,
    };
    round_trip(&link, n.command(), &[cmd, ForceCommand { seq: 1, ..cmd }]);

    let tel = Telemetry {
        seq: 0,
        answers_seq: 1,
        t_ns: 2,
        s1: 3.0,
        s2: 4.0,
        sigma1: 5.0,
        sigma2: 6.0,
        s_total: 7.0,
        n1_hat: 8.0,
        n2_hat: 9.0,
        x_hat: [10.0, 11.0, 12.0, 13.0],
        ueq: 14.0,
        usw: 15.0,
        u: 16.0,
        u_unsat: 17.0,
        guard_active: 1,
        _pad: 0,
        exec_ns: 18,
    };
    round_trip(&link, n.telemetry(), &[tel, Telemetry { seq: 1, ..tel }]);

    let mut ev = RunEvent::new(RunEventKind::Fault, "encoder glitch: ±3 counts");
    ev.code = 7;
    ev.value = 99;
    let ev2 = RunEvent {
        seq: 1,
        ..RunEvent::new(RunEventKind::Stop, "done")
    };
    round_trip(&link, n.events(), &[ev, ev2]);
}

#[test]
fn round_trip_between_threads() {
    let n = names("threads");
    let service = n.command().to_owned();
    let link = Link::open("threads-rx").unwrap();
    let mut rx = link
        .subscriber::<ForceCommand>(&service, LinkOptions::block(4))
        .unwrap();
    let (done_tx, done_rx) = mpsc::channel::<()>();
    let sender = thread::spawn(move || {
        let link = Link::open("threads-tx").unwrap();
        let mut tx = link
            .publisher::<ForceCommand>(&service, LinkOptions::block(4))
            .unwrap();
        tx.send(&ForceCommand {
            seq: 0,
            u: 1.5,
            ..ForceCommand::default()
        })
        .unwrap();
        // Keep the publisher alive until the sample was read.
        done_rx.recv_timeout(PATIENCE).ok();
    });
    let got = recv_patiently(&mut rx).expect("no command arrived");
    done_tx.send(()).unwrap();
    sender.join().unwrap();
    assert!((got.u - 1.5).abs() < f64::EPSILON);
}

#[test]
fn gaps_are_counted() {
    let n = names("gaps");
    let link = Link::open("gaps").unwrap();
    let mut rx = link
        .subscriber::<Measurement>(n.measurement(), LinkOptions::block(4))
        .unwrap();
    let mut tx = link
        .publisher::<Measurement>(n.measurement(), LinkOptions::block(4))
        .unwrap();
    let skipped = [10, 50, 51];
    let mut seen = Vec::new();
    for seq in (0..100).filter(|s| !skipped.contains(s)) {
        tx.send(&Measurement {
            seq,
            ..Measurement::default()
        })
        .unwrap();
        while let Some(m) = rx.try_recv().unwrap() {
            seen.push(m.seq);
        }
    }
    assert_eq!(seen.len(), 97);
    assert_eq!(rx.lost(), 3);
    assert_eq!(rx.received(), 97);
    assert_eq!(rx.out_of_order(), 0);
    assert_eq!(rx.expected_next(), Some(100));
}

#[test]
fn first_sample_counts_from_zero_and_backwards_is_out_of_order() {
    let n = names("first");
    let link = Link::open("first").unwrap();
    let mut rx = link
        .subscriber::<RunEvent>(n.events(), LinkOptions::block(8))
        .unwrap();
    let mut tx = link
        .publisher::<RunEvent>(n.events(), LinkOptions::block(8))
        .unwrap();
    for seq in [5, 6, 2, 7] {
        tx.send(&RunEvent {
            seq,
            ..RunEvent::default()
        })
        .unwrap();
    }
    let got: Vec<u64> = std::iter::from_fn(|| rx.try_recv().unwrap().map(|e| e.seq)).collect();
    assert_eq!(got, [5, 6, 2, 7]);
    assert_eq!(rx.lost(), 5);
    assert_eq!(rx.out_of_order(), 1);
    assert_eq!(rx.expected_next(), Some(8));
}

#[test]
fn block_loses_nothing_with_a_slow_subscriber() {
    const N: u64 = 10_000;
    let n = names("block");
    let service = n.measurement().to_owned();
    let link = Link::open("block-rx").unwrap();
    let mut rx = link
        .subscriber::<Measurement>(&service, LinkOptions::block(4))
        .unwrap();
    let (go_tx, go_rx) = mpsc::channel::<()>();
    let (done_tx, done_rx) = mpsc::channel::<()>();
    let publisher = thread::spawn(move || {
        let link = Link::open("block-tx").unwrap();
        let mut tx = link
            .publisher::<Measurement>(&service, LinkOptions::block(4))
            .unwrap();
        // Fail instead of hanging forever if something is broken.
        tx.set_block_timeout(Some(PATIENCE));
        // Start only once the subscriber has attached (see `Rx` docs, "Connecting").
        go_rx.recv_timeout(PATIENCE).unwrap();
        for seq in 0..N {
            tx.send(&Measurement {
                seq,
                t_ns: seq * 1000,
                ..Measurement::default()
            })
            .unwrap();
        }
        // Keep the publisher (and its shared memory) until everything was read.
        done_rx.recv_timeout(PATIENCE).ok();
        (tx.sent(), tx.missed_deliveries())
    });

    let start = Instant::now();
    while rx.publisher_count() == 0 && start.elapsed() < PATIENCE {
        thread::sleep(Duration::from_micros(200));
    }
    go_tx.send(()).unwrap();
    let mut next = 0;
    while next < N && start.elapsed() < PATIENCE {
        match rx.try_recv().unwrap() {
            Some(m) => {
                assert_eq!(m.seq, next);
                assert_eq!(m.t_ns, next * 1000);
                next += 1;
                if next % 500 == 0 {
                    // Drain slowly so the publisher has to wait on a full buffer.
                    thread::sleep(Duration::from_millis(2));
                }
            }
            None => thread::yield_now(),
        }
    }
    done_tx.send(()).unwrap();
    let (sent, missed) = publisher.join().unwrap();
    assert_eq!(sent, N);
    assert_eq!(missed, 0);
    assert_eq!(rx.received(), N);
    assert_eq!(rx.lost(), 0);
    assert_eq!(rx.out_of_order(), 0);
}

#[test]
fn overwrite_never_blocks_and_counts_what_it_overwrote() {
    let n = names("overwrite");
    let link = Link::open("overwrite").unwrap();
    let mut rx = link
        .subscriber::<Telemetry>(n.telemetry(), LinkOptions::overwrite(4))
        .unwrap();
    let mut tx = link
        .publisher::<Telemetry>(n.telemetry(), LinkOptions::overwrite(4))
        .unwrap();
    for seq in 0..100 {
        tx.send(&Telemetry {
            seq,
            ..Telemetry::default()
        })
        .unwrap();
    }
    let mut last = None;
    while let Some(t) = rx.try_recv().unwrap() {
        last = Some(t.seq);
    }
    assert_eq!(last, Some(99), "the subscriber sees the newest sample");
    assert!(rx.received() <= 4);
    assert_eq!(rx.received() + rx.lost(), 100);
}

#[test]
fn recv_latest_drains_and_returns_the_newest() {
    let n = names("latest");
    let link = Link::open("latest").unwrap();
    let mut rx = link
        .subscriber::<Measurement>(n.measurement(), LinkOptions::overwrite(8))
        .unwrap();
    let mut tx = link
        .publisher::<Measurement>(n.measurement(), LinkOptions::overwrite(8))
        .unwrap();
    assert_eq!(rx.recv_latest().unwrap(), None);
    for seq in 0..3 {
        tx.send(&Measurement {
            seq,
            ..Measurement::default()
        })
        .unwrap();
    }
    assert_eq!(rx.recv_latest().unwrap().map(|m| m.seq), Some(2));
    assert_eq!(rx.received(), 3);
    assert_eq!(rx.try_recv().unwrap(), None);
}

#[test]
fn late_subscriber_gets_the_history() {
    let n = names("history");
    let link = Link::open("history").unwrap();
    let mut tx = link
        .publisher::<Measurement>(n.measurement(), LinkOptions::block(8))
        .unwrap();
    for seq in 0..6 {
        tx.send(&Measurement {
            seq,
            ..Measurement::default()
        })
        .unwrap();
    }
    assert_eq!(tx.unreceived(), 6);
    let mut rx = link
        .subscriber::<Measurement>(n.measurement(), LinkOptions::block(8))
        .unwrap();
    // iceoryx2 hands the history over on the publisher's next send. (With `Block`, a history
    // that fills the late subscriber's buffer makes that send wait until the subscriber reads.)
    tx.send(&Measurement {
        seq: 6,
        ..Measurement::default()
    })
    .unwrap();
    let got: Vec<u64> = std::iter::from_fn(|| rx.try_recv().unwrap().map(|m| m.seq)).collect();
    assert_eq!(got, (0..7).collect::<Vec<_>>());
    assert_eq!(rx.lost(), 0);
}

fn assert_incompatible_payload(err: &LinkError, service: &str, op: &str) {
    let msg = err.to_string();
    assert!(
        matches!(err, LinkError::IncompatiblePayload { service: s, .. } if s == service),
        "{err:?}"
    );
    assert!(msg.contains("different payload layout or version"), "{msg}");
    assert!(msg.contains(service), "{msg}");
    assert!(msg.contains(op), "{msg}");
    let current = format!("pendulum_hil::Measurement::v{}", link::PAYLOAD_VERSION);
    assert!(msg.contains(&current), "{msg}");
}

#[test]
fn a_peer_with_another_payload_version_or_layout_is_refused() {
    let n = names("incompatible");
    let link = Link::open("incompatible").unwrap();
    let _tx = link
        .publisher::<Measurement>(n.measurement(), LinkOptions::block(4))
        .unwrap();

    let err = link
        .subscriber::<OtherVersionMeasurement>(n.measurement(), LinkOptions::block(4))
        .unwrap_err();
    assert_incompatible_payload(&err, n.measurement(), "subscribing");

    let err = link
        .publisher::<ImpostorMeasurement>(n.measurement(), LinkOptions::block(4))
        .unwrap_err();
    assert_incompatible_payload(&err, n.measurement(), "publishing");

    // The right type still connects.
    link.subscriber::<Measurement>(n.measurement(), LinkOptions::block(4))
        .unwrap();
}

#[test]
fn both_sides_must_use_the_same_options() {
    let n = names("options");
    let link = Link::open("options").unwrap();
    let _tx = link
        .publisher::<Measurement>(n.measurement(), LinkOptions::block(4))
        .unwrap();

    let err = link
        .subscriber::<Measurement>(n.measurement(), LinkOptions::overwrite(4))
        .unwrap_err();
    assert!(
        matches!(err, LinkError::IncompatibleSettings { .. }),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(msg.contains("overflow mode"), "{msg}");
    assert!(msg.contains("same LinkOptions"), "{msg}");

    let err = link
        .subscriber::<Measurement>(n.measurement(), LinkOptions::block(16))
        .unwrap_err();
    assert!(
        matches!(err, LinkError::IncompatibleSettings { .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("depth 4"), "{err}");

    let err = link
        .subscriber::<Measurement>(n.measurement(), LinkOptions::block(0))
        .unwrap_err();
    assert!(matches!(err, LinkError::InvalidOptions { .. }), "{err:?}");
}

#[test]
fn notify_wakes_a_listener_in_another_thread() {
    let n = names("wake");
    let service = n.measurement_ready().to_owned();
    let link = Link::open("wake-listener").unwrap();
    let listener = link.listener(&service).unwrap();
    assert!(!listener.try_wait().unwrap(), "nothing notified yet");

    let notifier_thread = thread::spawn(move || {
        let link = Link::open("wake-notifier").unwrap();
        let notifier = link.notifier(&service).unwrap();
        assert_eq!(notifier.listener_count(), 1);
        thread::sleep(Duration::from_millis(20));
        notifier.notify().unwrap()
    });
    let woken = listener.wait(PATIENCE).unwrap();
    assert!(woken);
    assert_eq!(notifier_thread.join().unwrap(), 1, "one listener notified");
    assert!(
        !listener.try_wait().unwrap(),
        "the wait consumed the wake-up"
    );
    assert_eq!(listener.drain().unwrap(), 0);
}

#[test]
fn wait_without_notification_times_out() {
    let n = names("timeout");
    let link = Link::open("timeout").unwrap();
    let listener = link.listener(n.command_ready()).unwrap();
    let notifier = link.notifier(n.command_ready()).unwrap();
    assert!(!listener.wait(Duration::from_millis(5)).unwrap());
    notifier.notify().unwrap();
    notifier.notify().unwrap();
    assert!(listener.drain().unwrap() > 0);
    assert!(!listener.try_wait().unwrap());
    assert_eq!(listener.notifier_count(), 1);
}

#[test]
fn peer_counts_follow_the_ports() {
    let n = names("peers");
    let link = Link::open("peers").unwrap();
    let rx = link
        .subscriber::<ForceCommand>(n.command(), LinkOptions::overwrite(4))
        .unwrap();
    assert_eq!(rx.publisher_count(), 0);
    let tx = link
        .publisher::<ForceCommand>(n.command(), LinkOptions::overwrite(4))
        .unwrap();
    assert_eq!(rx.publisher_count(), 1);
    assert_eq!(tx.subscriber_count(), 1);
    let status = rx.publishers().unwrap();
    assert_eq!((status.registered, status.alive, status.dead), (1, 1, 0));
    let status = tx.subscribers().unwrap();
    assert_eq!((status.registered, status.alive, status.dead), (1, 1, 0));
    drop(tx);
    assert_eq!(rx.publisher_count(), 0);
}

/// Environment variable that turns [`crash_child`] into a publisher on the named service.
const CRASH_SERVICE_ENV: &str = "PENDULUM_LINK_TEST_CRASH_SERVICE";

#[test]
#[ignore = "helper process of crashed_peer_is_detected_and_cleaned_up"]
fn crash_child() {
    let Ok(service) = std::env::var(CRASH_SERVICE_ENV) else {
        return;
    };
    let link = Link::open("crash-child").unwrap();
    let mut tx = link
        .publisher::<Measurement>(&service, LinkOptions::overwrite(4))
        .unwrap();
    let start = Instant::now();
    let mut seq = 0;
    // Runs until killed (bounded, in case the parent dies).
    while start.elapsed() < Duration::from_secs(120) {
        tx.send(&Measurement {
            seq,
            ..Measurement::default()
        })
        .unwrap();
        seq += 1;
        thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn crashed_peer_is_detected_and_cleaned_up() {
    let n = names("crash");
    let link = Link::open("crash-parent").unwrap();
    let mut rx = link
        .subscriber::<Measurement>(n.measurement(), LinkOptions::overwrite(4))
        .unwrap();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--ignored", "--exact", "crash_child", "--nocapture"])
        .env(CRASH_SERVICE_ENV, n.measurement())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let first = recv_patiently(&mut rx);
    let alive = rx.publishers().unwrap();
    child.kill().unwrap(); // SIGKILL: no chance to clean up
    child.wait().unwrap();
    assert!(first.is_some(), "the child never published");
    assert_eq!((alive.registered, alive.alive, alive.dead), (1, 1, 0));

    // Another test's `Link::open` may clean the dead node up first; both outcomes are fine.
    let start = Instant::now();
    let dead = loop {
        let status = rx.publishers().unwrap();
        if status.dead == 1 || status.registered == 0 || start.elapsed() > PATIENCE {
            break status;
        }
        thread::sleep(Duration::from_millis(5));
    };
    assert_eq!(dead.alive, 0, "{dead:?}");
    assert!(dead.dead == 1 || dead.registered == 0, "{dead:?}");

    link.cleanup_dead_nodes();
    assert_eq!(rx.publisher_count(), 0);
    while rx.try_recv().unwrap().is_some() {}
}

#[test]
fn samples_outlive_their_publisher_once_connected() {
    let n = names("outlive");
    let link = Link::open("outlive-rx").unwrap();
    let mut rx = link
        .subscriber::<RunEvent>(n.events(), LinkOptions::block(8))
        .unwrap();
    {
        let link = Link::open("outlive-tx").unwrap();
        let mut tx = link
            .publisher::<RunEvent>(n.events(), LinkOptions::block(8))
            .unwrap();
        // Attach to the new publisher (see `Rx` docs, "Connecting").
        assert_eq!(rx.publisher_count(), 1);
        for seq in 0..3 {
            tx.send(&RunEvent {
                seq,
                ..RunEvent::new(RunEventKind::Stop, "bye")
            })
            .unwrap();
        }
    }
    assert_eq!(rx.publisher_count(), 0);
    let got: Vec<u64> = std::iter::from_fn(|| rx.try_recv().unwrap().map(|e| e.seq)).collect();
    assert_eq!(got, [0, 1, 2]);
}

#[test]
fn drops_for_an_unattached_subscriber_are_reported_on_both_sides() {
    let n = names("unattached");
    let link = Link::open("unattached").unwrap();
    // Subscriber first, then publisher, and no `try_recv`/`publisher_count` in between: the
    // subscriber has not attached, so a full buffer drops samples even under `Block`.
    let mut rx = link
        .subscriber::<Measurement>(n.measurement(), LinkOptions::block(4))
        .unwrap();
    let mut tx = link
        .publisher::<Measurement>(n.measurement(), LinkOptions::block(4))
        .unwrap();
    for seq in 0..10 {
        tx.send(&Measurement {
            seq,
            ..Measurement::default()
        })
        .unwrap();
    }
    assert_eq!(tx.sent(), 10);
    assert_eq!(tx.missed_deliveries(), 6);
    let got: Vec<u64> = std::iter::from_fn(|| rx.try_recv().unwrap().map(|m| m.seq)).collect();
    assert_eq!(got, [0, 1, 2, 3]);
    tx.send(&Measurement {
        seq: 10,
        ..Measurement::default()
    })
    .unwrap();
    assert_eq!(rx.try_recv().unwrap().map(|m| m.seq), Some(10));
    assert_eq!(rx.lost(), 6);
}

#[test]
fn block_timeout_reports_a_stuck_subscriber() {
    let n = names("stuck");
    let link = Link::open("stuck").unwrap();
    let rx = link
        .subscriber::<ForceCommand>(n.command(), LinkOptions::block(2))
        .unwrap();
    let mut tx = link
        .publisher::<ForceCommand>(n.command(), LinkOptions::block(2))
        .unwrap();
    assert_eq!(rx.publisher_count(), 1); // attach, so Block really blocks
    assert_eq!(tx.block_timeout(), None);
    tx.set_block_timeout(Some(Duration::from_millis(20)));
    for seq in 0..2 {
        tx.send(&ForceCommand {
            seq,
            ..ForceCommand::default()
        })
        .unwrap();
    }
    let err = tx
        .send(&ForceCommand {
            seq: 2,
            ..ForceCommand::default()
        })
        .unwrap_err();
    assert!(matches!(err, LinkError::SendTimeout { .. }), "{err:?}");
    assert!(err.to_string().contains(n.command()), "{err}");
    assert_eq!(tx.sent(), 2);
}
