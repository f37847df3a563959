//! End-to-end over the rig's wire: what a rig's firmware must do, `rig-emulator` does, whatever
//! another socket sends it during a run, and the recording shows the force the rig applied.
//!
//! Each test runs the real binaries on its own prefix (and its own emulator where it needs
//! other rig rules), and kills whatever is left of them when it ends, also when it fails. They
//! assert counts and values, never times.

// Forces are the rig's own numbers, copied: exact comparison is the point.
#![allow(clippy::float_cmp)]

use hil_tests::{
    KillOnDrop, OutDir, bin_dir, json_file, monitor_run, read_run, report, run_with_limit,
    unique_prefix, wait_until_running,
};
use rig::wire::{Body, Packet, Verdict};
use runtime::ChildGuard;
use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

/// The first line the emulator printed into `file` (`127.0.0.1:PORT`), waiting up to 20 s.
fn address_in(file: &Path) -> SocketAddr {
    for _ in 0..400 {
        let text = std::fs::read_to_string(file).unwrap_or_default();
        if let Some(line) = text.lines().next().filter(|_| text.contains('\n')) {
            let host = line.trim().split('?').next().unwrap_or_default();
            return host.parse().unwrap_or_else(|e| panic!("'{line}': {e}"));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("no address in {}", file.display());
}

/// A socket of another local process, speaking the wire's packets to the rig at `rig`.
struct Stranger(UdpSocket);

impl Stranger {
    fn new(rig: SocketAddr) -> Self {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.connect(rig).unwrap();
        Self(s)
    }

    fn send(&self, seq: u32, tick: u64, session: u32, body: Body) {
        let p = Packet {
            seq,
            tick,
            session,
            body,
        };
        self.0.send(&p.to_bytes()).unwrap();
    }

    /// Up to `most` answers, each within `wait` of the one before.
    fn answers(&self, most: usize, wait: Duration) -> Vec<Packet> {
        self.0.set_read_timeout(Some(wait)).unwrap();
        let mut buf = [0u8; 256];
        let mut out = Vec::new();
        while out.len() < most
            && let Ok(n) = self.0.recv(&mut buf)
        {
            out.push(Packet::decode(&buf[..n]).unwrap());
        }
        out
    }
}

/// The takeover, through the real processes: while `monitor run --rig emulator` runs,
/// another socket sends a `Hello`, then 300 forces of 20 N (without a token, with a guessed one)
/// and 300 samples. On the code before this fix its `Hello` took the session over and its
/// forces were applied (the pendulum went to 2.36 rad; the recording showed 3.2 N at most). Now
/// it is refused, counted, and nothing it sends is applied: every force and sample the rig
/// took is the plant's.
#[test]
fn a_second_socket_cannot_take_over_the_rig_emulator_during_a_run() {
    let prefix = unique_prefix("rig-takeover");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    // Lockstep, so that a loaded machine loses no reading; long enough for the attempt, then
    // stopped with SIGTERM.
    let mut cmd = monitor_run(
        &prefix,
        out.path(),
        &[
            "--clock",
            "lockstep",
            "--rig",
            "emulator",
            "--duration",
            "600s",
            "--watchdog-cycles",
            "1000",
        ],
    );
    cmd.stdout(Stdio::null());
    cmd.stderr(std::fs::File::create(out.path().join("monitor.err")).unwrap());
    let mut monitor = ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(out.path());
    let rig = address_in(&out.path().join("rig.addr"));

    let stranger = Stranger::new(rig);
    stranger.send(0, 0, 0, Body::Hello(0));
    // The refusal (a generous hang guard), then the forces and samples, which get no answer.
    let mut answers = stranger.answers(1, Duration::from_secs(20));
    for i in 1..=300 {
        stranger.send(2 * i - 1, u64::from(i), i % 7, Body::Force(20.0));
        stranger.send(2 * i, u64::from(i), 0, Body::Sample);
        std::thread::sleep(Duration::from_millis(1));
    }
    answers.extend(stranger.answers(usize::MAX, Duration::from_secs(1)));
    monitor.terminate();
    let status = monitor.wait_or_kill(LIMIT).expect("the monitor stops");
    let err = std::fs::read_to_string(out.path().join("monitor.err")).unwrap_or_default();
    assert_eq!(status.code(), Some(130), "{err}");

    // One answer, the refusal of the Hello, with no token and no force in it.
    assert_eq!(answers.len(), 1, "{answers:?}");
    let p = &answers[0];
    assert!(
        p.session == 0
            && matches!(p.body, Body::Ack(a) if a.verdict == Verdict::Busy && a.force.is_nan()),
        "{p:?}"
    );
    let rig = json_file(&out.path().join("rig.json"));
    println!("the rig counted {rig}");
    assert_eq!(rig["sessions"], 1, "{rig}");
    assert_eq!(rig["refused"]["busy"], 1, "{rig}");
    assert_eq!(rig["rejected"]["foreign"], 600, "{rig}");
    // The report says what the rig saw, from the run's provenance, live and offline alike.
    let rep = report(out.path());
    assert_eq!(rep["rig"]["rig_side"], rig, "{}", rep["rig"]);
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(
        md.contains("1 takeovers refused (another PC's Hello), 600 packets of another session"),
        "{md}"
    );
    // Every force and sample the rig took was the plant's (each request once, or again when its
    // answer was more than 50 ms late on a loaded machine).
    let plant = json_file(&out.path().join("plant.json"));
    let st = &plant["rig_stats"];
    let n = |v: &serde_json::Value| v.as_u64().unwrap();
    let (writes, reads, resent) = (n(&st["writes"]), n(&st["reads"]), n(&st["retransmits"]));
    let (forces, samples) = (n(&rig["forces"]), n(&rig["samples"]));
    assert!(
        writes <= forces && forces <= writes + resent,
        "{forces} forces applied, the plant wrote {writes}: {st}"
    );
    assert!(
        reads <= samples && samples <= reads + resent,
        "{samples} samples answered, the plant read {reads}: {st}"
    );
    assert_eq!(n(&st["refused"]["busy"]), 0, "{st}");
    // The run itself went on: no trip, the pendulum up.
    let rec = read_run(out.path());
    let trips: Vec<_> = rec
        .events
        .iter()
        .filter(|e| e.kind == link::RunEventKind::Trip as u32)
        .map(link::RunEvent::text_str)
        .collect();
    assert!(trips.is_empty(), "{trips:?}");
    let x1 = rec.truth.iter().map(|t| t.x[0].abs()).fold(0.0, f64::max);
    println!("max |x1| {x1:.3} rad over {} ticks", rec.truth.len());
    assert!(x1 < 0.5, "the pendulum went to {x1} rad");
}

/// The force recorded as applied is the one the rig reported applying, not the one commanded:
/// a rig whose own limit (2 N) is below the controller's commands (case 1's reach 3.2 N) clamps
/// them, and the recording shows 2 N where the controller asked for more. On the code before this fix the
/// recording showed the command.
#[test]
fn the_recording_shows_the_force_the_rig_applied_when_it_clamps_the_commands() {
    let prefix = unique_prefix("rig-clamp");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let scenario = out.path().join("case1.toml");
    std::fs::write(&scenario, "base = { case = 1 }\n").unwrap();
    let started = supervise::rig_choice::start_emulator(
        &bin_dir().join("rig-emulator"),
        supervise::rig_choice::Line::Udp,
        &scenario,
        out.path(),
        LIMIT,
        &["--force-limit-n".to_owned(), "2".to_owned()],
    )
    .expect("rig-emulator listens");
    let mut emulator = started.child;
    let run = out.path().join("run");
    let rig = started.spec.to_string();
    let s = scenario.to_str().unwrap();
    let (status, _, stderr) = run_with_limit(
        "rig-clamp",
        monitor_run(
            &prefix,
            &run,
            &[
                "--clock",
                "lockstep",
                "--scenario",
                s,
                "--rig",
                &rig,
                "--duration",
                "3s",
            ],
        ),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    emulator.terminate();
    assert!(emulator.wait_or_kill(LIMIT).is_some());

    let rec = read_run(&run);
    // A trip (the pendulum may fall with 2 N) zeroes the force from its tick on.
    let trip = rec
        .events
        .iter()
        .find(|e| e.kind == link::RunEventKind::Trip as u32)
        .map(|e| e.value);
    let commanded = |seq: u64| {
        rec.command
            .iter()
            .find(|c| c.answers_seq == seq)
            .map(|c| c.u)
    };
    let (mut clamped, mut within) = (0, 0);
    for t in rec
        .truth
        .iter()
        .filter(|t| t.command_seq != link::NO_COMMAND)
    {
        let asked = commanded(t.command_seq).expect("the applied command is recorded");
        assert!(!t.force_unreported(), "tick {}", t.seq);
        if trip.is_some_and(|k| t.seq >= k) {
            continue;
        }
        assert_eq!(
            t.u_applied,
            asked.clamp(-2.0, 2.0),
            "tick {}: the controller asked for {asked} N",
            t.seq
        );
        clamped += u64::from(asked.abs() > 2.0);
        within += u64::from(asked.abs() <= 2.0);
    }
    println!(
        "{clamped} of {} ticks clamped to 2 N, {within} within it (trip at {trip:?})",
        rec.truth.len()
    );
    assert!(
        clamped > 0 && within > 0,
        "{clamped} commands beyond 2 N, {within} within: the test proves nothing"
    );
    // Both ends counted each clamp.
    let plant = json_file(&run.join("plant.json"));
    let rig = json_file(&out.path().join("rig.json"));
    assert_eq!(plant["rig_stats"]["refused"]["clamped"], clamped, "{plant}");
    // The rig counts each force it clamped as it came, a resent one again (the driver resends
    // a force whose answer it did not get in time: a loaded machine's, seen beside stress-ng
    // as 939 clamps at the rig against 937 clamped ticks).
    let at_rig = rig["refused"]["clamped"].as_u64().unwrap();
    let resent = plant["rig_stats"]["retransmits"].as_u64().unwrap();
    assert!(
        (clamped..=clamped + resent).contains(&at_rig),
        "{at_rig} clamps at the rig, {clamped} clamped ticks, {resent} resent: {rig}"
    );
}
