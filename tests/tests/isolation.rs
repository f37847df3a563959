//! End-to-end tests of runs side by side: a prefix in use by a live run is refused at once,
//! naming the prefix and the run that holds it, and the other run is untouched; two runs with
//! default prefixes at once are isolated, with full counts; a peer with another payload
//! version or layout is refused when it connects; the run's shared memory is the user's alone.

use hil_tests::{
    KillOnDrop, OutDir, bin_dir, json_file, monitor_run, read_run, report, run_with_limit,
    unique_prefix, wait_no_children, wait_until_running,
};
use link::foreign::{ImpostorMeasurement, OtherVersionMeasurement};
use link::{Link, LinkError, RunEventKind, Sender, ServiceNames};
use std::os::unix::fs::PermissionsExt as _;
use std::process::{Command, Stdio};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

#[test]
fn a_prefix_in_use_is_refused_at_once_naming_the_holder_and_the_other_run_is_untouched() {
    let prefix = unique_prefix("taken");
    let _cleanup = KillOnDrop(prefix.clone());
    let first = OutDir::new(&prefix);
    let mut cmd = monitor_run(&prefix, first.path(), &["--duration", "10s"]);
    cmd.stdout(Stdio::null()).stderr(Stdio::null());
    let mut running = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(first.path());
    let holder = running.id().unwrap();

    // A second monitor on the same prefix: exit 2 before it writes or starts anything.
    let second = first.path().join("second");
    let (status, stdout, stderr) = run_with_limit(
        "taken-monitor",
        monitor_run(&prefix, &second, &["--duration", "10s"]),
        LIMIT,
    );
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stdout.is_empty());
    assert!(
        stderr.contains(&format!("prefix '{prefix}' is in use by a live run")),
        "{stderr}"
    );
    assert!(
        stderr.contains(&format!("monitor (pid {holder}: ")),
        "{stderr}"
    );
    assert!(
        stderr.contains(&first.path().display().to_string()),
        "names the other run's output directory: {stderr}"
    );
    assert!(!second.exists(), "nothing is written for a refused run");
    // A plant started by hand on it is refused as well, naming the plant that holds it.
    let scenario = first.path().join("scenario.toml");
    let out = Command::new(bin_dir().join("plant-proc"))
        .args(["--prefix", &prefix, "--scenario"])
        .arg(&scenario)
        .output()
        .unwrap();
    let plant_err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        plant_err.contains(&format!(
            "prefix '{prefix}' is in use by a live run: plant (pid "
        )),
        "{plant_err}"
    );
    assert!(
        running.try_wait().unwrap().is_none(),
        "refused while the other run still ran"
    );

    // The other run went on as if nothing happened: one Ready of its monitor, every tick.
    let status = running.wait_or_kill(LIMIT).expect("the first run finished");
    assert!(status.success());
    let rep = report(first.path());
    let ticks = rep["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 10_001);
    // A stalled tick (the plant's overruns, on a loaded machine) publishes no measurement.
    let stalled = rep["overruns"].as_u64().unwrap();
    for (link, never_sent) in [("truth", 0), ("measurement", stalled)] {
        let received = rep["samples"][link].as_u64().unwrap();
        let lost = rep["dropped"][format!("{link}@monitor")].as_u64().unwrap();
        // Exact even when the lost measurement is the one that declared the stall before it:
        // the next one received carries the plant's running total of skipped ticks.
        assert_eq!(
            received + lost + never_sent,
            ticks,
            "{link}: {received} received + {lost} lost + {never_sent} never sent"
        );
    }
    let rec = read_run(first.path());
    let readies = rec
        .events
        .iter()
        .filter(|e| e.event_kind() == Some(RunEventKind::Ready) && e.code == Sender::Monitor.code())
        .count();
    assert_eq!(readies, 1, "one monitor announced itself");
}

#[test]
fn two_runs_with_default_prefixes_at_once_are_isolated_with_full_counts() {
    let a = OutDir::new(&unique_prefix("two-a"));
    let b = OutDir::new(&unique_prefix("two-b"));
    let start = |out: &OutDir, case: &str| {
        let mut c = Command::new(bin_dir().join("monitor"));
        c.args([
            "run",
            "--clock",
            "lockstep",
            "--duration",
            "5s",
            "--no-progress",
            // Case 3's paper gains fall with the LESO from zero: a run all the same.
            "--allow-fall",
        ])
        .args(["--case", case, "--out"])
        .arg(out.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
        runtime::ChildGuard::spawn("monitor", &mut c).unwrap()
    };
    let mut ga = start(&a, "1");
    let mut gb = start(&b, "3");
    assert!(ga.wait_or_kill(LIMIT).unwrap().success());
    assert!(gb.wait_or_kill(LIMIT).unwrap().success());
    // Each recording is its own run alone: every tick once, from its own initial state.
    for (out, x1) in [
        (&a, -std::f64::consts::PI / 15.0),
        (&b, -std::f64::consts::PI / 3.0),
    ] {
        let rec = read_run(out.path());
        assert_eq!(rec.truth.len(), 5001);
        assert!(rec.truth.iter().enumerate().all(|(i, t)| t.seq == i as u64));
        assert_eq!(rec.measurement.len(), 5001);
        assert_eq!(rec.command.len(), 5001);
        assert!(
            (rec.truth[0].x[0] - x1).abs() < 1e-12,
            "{}",
            rec.truth[0].x[0]
        );
        let rep = report(out.path());
        for (link, lost) in rep["dropped"].as_object().unwrap() {
            assert_eq!(lost, 0, "{link}");
        }
    }
}

fn assert_refused(err: &LinkError, theirs: &str, ours: &str) {
    let msg = err.to_string();
    assert!(
        matches!(err, LinkError::IncompatiblePayload { .. }),
        "{err:?}"
    );
    assert!(msg.contains("different payload layout or version"), "{msg}");
    assert!(msg.contains(theirs) && msg.contains(ours), "{msg}");
}

#[test]
fn a_peer_with_another_payload_version_or_layout_is_refused_at_connection() {
    let prefix = unique_prefix("foreign");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let scenario = out.path().join("scenario.toml");
    std::fs::write(&scenario, "base = { case = 2 }\nduration_s = 2\n").unwrap();
    let spawn = |program: &str, name: &str| {
        let mut c = Command::new(bin_dir().join(program));
        c.args([
            "--prefix",
            &prefix,
            "--clock",
            "lockstep",
            "--startup-timeout",
            "60s",
        ])
        .arg("--scenario")
        .arg(&scenario)
        .arg("--stats-out")
        .arg(out.path().join(format!("{name}.json")))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
        runtime::ChildGuard::spawn(program, &mut c).unwrap()
    };
    let mut plant = spawn("plant-proc", "plant");
    let names = ServiceNames::new(&prefix).unwrap();
    let link = Link::open("intruder").unwrap();
    let options = link::Clock::Lockstep.peer_options();
    // Wait until the plant's measurement service exists (the intruder must not create it).
    let mut offers = false;
    for _ in 0..2000 {
        if link
            .holders(&names)
            .unwrap()
            .iter()
            .any(|h| h.node == "plant")
        {
            offers = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(offers, "the plant opened its services");
    std::thread::sleep(Duration::from_millis(200));

    let err = link
        .subscriber::<OtherVersionMeasurement>(names.measurement(), options)
        .unwrap_err();
    let current = |t: &str| format!("pendulum_hil::{t}::v{}", link::PAYLOAD_VERSION);
    assert_refused(
        &err,
        &current("Measurement"),
        "pendulum_hil::Measurement::v99",
    );
    let err = link
        .publisher::<ImpostorMeasurement>(names.measurement(), options)
        .unwrap_err();
    // Same name, other size: both sizes are named.
    let size = std::mem::size_of::<link::Measurement>();
    let impostor = std::mem::size_of::<ImpostorMeasurement>();
    assert_refused(&err, &format!("{size} bytes"), &format!("{impostor} bytes"));
    let err = link
        .subscriber::<link::PlantTruth>(names.measurement(), options)
        .unwrap_err();
    assert_refused(&err, &current("Measurement"), &current("PlantTruth"));

    // The plant is untouched: with its controller it runs every tick, nothing lost.
    let mut controller = spawn("controller-proc", "controller");
    assert!(plant.wait_or_kill(LIMIT).unwrap().success());
    assert!(controller.wait_or_kill(LIMIT).unwrap().success());
    let p = json_file(&out.path().join("plant.json"));
    assert_eq!(p["ticks"], 2001, "{p}");
    let c = json_file(&out.path().join("controller.json"));
    assert_eq!(c["links"]["measurement"]["received"], 2001, "{c}");
    assert_eq!(c["links"]["measurement"]["lost"], 0, "{c}");
    drop(link);
    assert!(wait_no_children(&prefix, Duration::from_secs(20)).is_some());
}

#[test]
fn a_runs_shared_memory_is_readable_and_writable_by_its_user_only() {
    let prefix = unique_prefix("perms");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut cmd = monitor_run(&prefix, out.path(), &["--duration", "8s"]);
    cmd.stdout(Stdio::null()).stderr(Stdio::null());
    let mut g = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(out.path());
    // While the run is live: every iceoryx2 segment and node file is 0600 (or stricter), but
    // for iceoryx2's one global counter segment (0666 by iceoryx2's design, see README).
    let mut checked = 0;
    for dir in ["/dev/shm", "/tmp/iceoryx2/nodes", "/tmp/iceoryx2/services"] {
        for e in walk(std::path::Path::new(dir)) {
            let name = e.file_name().unwrap().to_string_lossy().into_owned();
            if !name.starts_with("iox2_") || name.ends_with(".global_mgmt") {
                continue;
            }
            let Ok(meta) = std::fs::symlink_metadata(&e) else {
                continue; // gone meanwhile: another test's run ended
            };
            let mode = meta.permissions().mode() & 0o777;
            assert_eq!(mode & 0o077, 0, "{} is mode {mode:o}", e.display());
            checked += 1;
        }
    }
    println!("{checked} iceoryx2 files, each accessible by its owner only");
    assert!(checked > 20, "the run's segments were found ({checked})");
    assert!(g.wait_or_kill(LIMIT).unwrap().success());
}

/// Every file under `dir`, recursively (missing directories are empty).
fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_user_who_cannot_use_iceoryx2s_directory_is_told_why() {
    let root = Command::new("id").arg("-u").output().unwrap();
    let iox = std::path::Path::new("/tmp/iceoryx2");
    let others_locked_out =
        std::fs::metadata(iox).is_ok_and(|m| m.permissions().mode() & 0o002 == 0);
    if String::from_utf8_lossy(&root.stdout).trim() != "0"
        || Command::new("setpriv").arg("--version").output().is_err()
        || !others_locked_out
    {
        println!(
            "skipped: needs root and setpriv, to run the monitor as another user while \
             /tmp/iceoryx2 belongs to root"
        );
        return;
    }
    let dir = std::env::temp_dir().join(unique_prefix("nobody"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let mut c = Command::new("setpriv");
    c.args(["--reuid", "65534", "--regid", "65534", "--clear-groups"])
        .arg(bin_dir().join("monitor"))
        .args([
            "run",
            "--duration",
            "1s",
            "--no-progress",
            "--allow-fall",
            "--out",
        ])
        .arg(dir.join("run"));
    let (status, _, stderr) = run_with_limit("nobody", c, LIMIT);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("iceoryx2 keeps its node files in /tmp/iceoryx2, which this user cannot write (it belongs to uid 0"),
        "{stderr}"
    );
}
