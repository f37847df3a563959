//! End-to-end tests of runs side by side: a prefix in use by a live run is refused at once,
//! naming the prefix and the run that holds it, and the other run is untouched; two runs with
//! default prefixes at once are isolated, with full counts; a peer with another payload
//! version or layout is refused when it connects; the run's shared memory is the user's alone,
//! in a directory of iceoryx2's that is the user's alone (one others may use is refused, naming
//! its owner and mode), and a damaged node counter segment is named with how to clear it.

use hil_tests::{
    KillOnDrop, OutDir, PrivateRoot, bin_dir, json_file, monitor_run, read_run, report,
    run_with_limit, unique_prefix, wait_no_children, wait_until_running,
};
use link::foreign::{ImpostorMeasurement, OtherVersionMeasurement};
use link::{IpcRoot, Link, LinkError, ROOT_ENV, RunEventKind, Sender, ServiceNames};
use std::os::unix::fs::{MetadataExt as _, PermissionsExt as _};
use std::process::{Command, Stdio};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

#[test]
fn a_prefix_in_use_is_refused_at_once_naming_the_holder_and_the_other_run_is_untouched() {
    let prefix = unique_prefix("taken");
    let _cleanup = KillOnDrop(prefix.clone());
    let first = OutDir::new(&prefix);
    // A loaded machine can hold a real-time run's controller off for the watchdog's 100 ms (a
    // trip, exit 3): the machine's timing, not what this test is about.
    let mut cmd = monitor_run(
        &prefix,
        first.path(),
        &["--duration", "10s", "--allow-trip", "watchdog"],
    );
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

/// The files of `dir` and their bytes; `None` if it does not exist.
fn snapshot(dir: &std::path::Path) -> Option<Vec<(String, Vec<u8>)>> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap_or_default(),
            )
        })
        .collect();
    files.sort();
    Some(files)
}

#[test]
fn runs_started_at_once_on_one_prefix_leave_the_refused_ones_out_dirs_as_they_found_them() {
    const RUNS: usize = 8;
    let prefix = unique_prefix("same-instant");
    let _cleanup = KillOnDrop(prefix.clone());
    let root = OutDir::new(&prefix);
    // Half of the output directories do not exist yet, half hold a file of the user's.
    let outs: Vec<std::path::PathBuf> = (0..RUNS)
        .map(|i| {
            let out = root.path().join(format!("out{i}"));
            if i % 2 == 1 {
                std::fs::create_dir_all(&out).unwrap();
                std::fs::write(out.join("notes.txt"), format!("mine {i}")).unwrap();
            }
            out
        })
        .collect();
    let before: Vec<_> = outs.iter().map(|o| snapshot(o)).collect();
    let results: Vec<(Option<i32>, String)> = std::thread::scope(|scope| {
        let handles: Vec<_> = outs
            .iter()
            .map(|out| {
                let prefix = &prefix;
                scope.spawn(move || {
                    let (status, _, stderr) = run_with_limit(
                        "same-instant",
                        monitor_run(prefix, out, &["--clock", "lockstep", "--duration", "1s"]),
                        LIMIT,
                    );
                    (status.code(), stderr)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut ran = 0;
    for (i, (code, stderr)) in results.iter().enumerate() {
        match code {
            Some(0) => {
                ran += 1;
                assert_eq!(report(&outs[i])["ticks"], 1001, "run {i}");
            }
            Some(2) => {
                assert!(
                    stderr.contains(&format!("prefix '{prefix}' is in use by a live run")),
                    "run {i}: {stderr}"
                );
                let names = |s: &Option<Vec<(String, Vec<u8>)>>| {
                    s.as_ref()
                        .map(|f| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>())
                };
                let after = snapshot(&outs[i]);
                assert_eq!(
                    names(&after),
                    names(&before[i]),
                    "the refused run {i} left {} as it found it (None: no directory)",
                    outs[i].display()
                );
                assert!(after == before[i], "the refused run {i} changed a file");
            }
            other => panic!("run {i}: exit {other:?}: {stderr}"),
        }
    }
    println!("{RUNS} runs started at once on one prefix: {ran} ran, the others were refused");
    assert!(ran <= 1, "{ran} runs shared one prefix");
    assert!(wait_no_children(&prefix, LIMIT).is_some());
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
            // Case 3's paper gains fall with the LESO from zero: a run all the same, to its
            // end (the fall trips the supervisor's `fallen` rule, which would end it 1 s later).
            "--allow-fall",
            "--continue-after-trip",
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
    // As above: a watchdog trip on a loaded machine is its timing, not this test's subject.
    let mut cmd = monitor_run(
        &prefix,
        out.path(),
        &["--duration", "8s", "--allow-trip", "watchdog"],
    );
    cmd.stdout(Stdio::null()).stderr(Stdio::null());
    let mut g = runtime::ChildGuard::spawn("monitor", &mut cmd).unwrap();
    wait_until_running(out.path());
    // While the run is live: iceoryx2's directory is the user's alone (0700), and every
    // segment and node file of its root is 0600 (or stricter), iceoryx2's node counter segment
    // too (iceoryx2 makes it 0666; the harness narrows it).
    let root = IpcRoot::from_env().unwrap();
    let meta = std::fs::metadata(root.dir()).unwrap();
    assert_eq!(meta.permissions().mode() & 0o777, 0o700);
    assert_eq!(meta.uid(), runtime::effective_uid());
    let (mut checked, mut counters) = (0, 0);
    let shm = walk(std::path::Path::new(link::root::SHM_DIR));
    let files = walk(&root.dir().join("nodes"))
        .into_iter()
        .chain(walk(&root.dir().join("services")));
    for e in shm.into_iter().chain(files) {
        let name = e.file_name().unwrap().to_string_lossy().into_owned();
        if !name.starts_with(root.shm_prefix()) {
            continue;
        }
        let Ok(meta) = std::fs::symlink_metadata(&e) else {
            continue; // gone meanwhile: another test's run ended
        };
        let mode = meta.permissions().mode() & 0o777;
        assert_eq!(mode & 0o077, 0, "{} is mode {mode:o}", e.display());
        counters += usize::from(name.ends_with(link::root::GLOBAL_SEGMENT_SUFFIX));
        checked += 1;
    }
    println!("{checked} iceoryx2 files, each accessible by its owner only");
    assert!(checked > 20, "the run's segments were found ({checked})");
    assert_eq!(counters, 1, "the node counter segment was among them");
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

/// A short lockstep `monitor run` with its iceoryx2 root at `root` (no prefix of its own: a
/// fresh one).
fn run_in_root(root: &std::path::Path, out: &std::path::Path) -> Command {
    let mut c = Command::new(bin_dir().join("monitor"));
    c.args([
        "run",
        "--clock",
        "lockstep",
        "--duration",
        "0.3s",
        "--no-rt",
        "--no-progress",
        "--allow-fall",
        "--out",
    ])
    .arg(out)
    .env(ROOT_ENV, root);
    c
}

#[test]
fn an_iceoryx2_directory_others_may_use_is_refused_naming_its_owner_and_mode() {
    let private = PrivateRoot::new("open");
    let dir = private.dir();
    std::fs::create_dir_all(dir).unwrap();
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let out = OutDir::new(&unique_prefix("open-root"));
    let never = out.path().join("never");
    let uid = runtime::effective_uid();
    let (status, _, stderr) = run_with_limit("open-root", run_in_root(dir, &never), LIMIT);
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "iceoryx2's directory {} belongs to this user (uid {uid}) but has mode 0777: it \
             must be this user's (uid {uid}) alone, mode 0700, or another user could change the \
             files of a live run; `chmod 700 {}`",
            dir.display(),
            dir.display()
        )),
        "{stderr}"
    );
    assert!(!never.exists(), "nothing is written for a refused run");
    assert!(
        std::fs::read_dir(dir).unwrap().next().is_none(),
        "iceoryx2 made nothing in it"
    );
    // Every process refuses it alike: a plant started by hand.
    let mut plant = Command::new(bin_dir().join("plant-proc"));
    plant
        .args(["--prefix", &unique_prefix("open-root"), "--scenario"])
        .arg(out.path().join("none.toml"))
        .env(ROOT_ENV, dir);
    std::fs::write(out.path().join("none.toml"), "base = { case = 2 }\n").unwrap();
    let (status, _, stderr) = run_with_limit("open-root-plant", plant, LIMIT);
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!("iceoryx2's directory {} belongs", dir.display())),
        "{stderr}"
    );
    // Narrowed as told, the directory is used.
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700)).unwrap();
    let (status, _, stderr) = run_with_limit("open-root", run_in_root(dir, &never), LIMIT);
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert!(dir.join("nodes").is_dir());
}

#[test]
fn a_damaged_node_counter_segment_is_named_with_how_to_clear_it() {
    // A root of the test's own: its node counter segment is no other run's.
    let private = PrivateRoot::new("damaged");
    let out = OutDir::new(&unique_prefix("damaged-counter"));
    let run = |name: &str| {
        let dir = out.path().join(name);
        run_with_limit("damaged-counter", run_in_root(private.dir(), &dir), LIMIT)
    };
    let (status, _, stderr) = run("first");
    assert_eq!(status.code(), Some(0), "{stderr}");
    let segments = private.root().global_segments();
    assert_eq!(segments.len(), 1, "{segments:?}");
    let segment = &segments[0];
    let meta = std::fs::metadata(segment).unwrap();
    assert_eq!(
        meta.permissions().mode() & 0o777,
        0o600,
        "narrowed from 0666"
    );
    // 16 bytes over its header and counter.
    std::fs::write(segment, b"0123456789abcdef").unwrap();
    let (status, _, stderr) = run("second");
    assert_eq!(status.code(), Some(1), "{stderr}");
    let s = segment.display();
    assert!(
        stderr.contains(&format!(
            "iceoryx2's node counter segment {s} is damaged: it does not hold the header this \
             iceoryx2 version writes"
        )),
        "{stderr}"
    );
    assert!(
        stderr.contains(&format!(
            "once no run of this user is live (none has a node in {}/nodes), clear it with `rm \
             {s}`",
            private.dir().display()
        )),
        "{stderr}"
    );
    assert!(!out.path().join("second").exists(), "nothing written");
    // Cleared as told, the next run makes it anew.
    std::fs::remove_file(segment).unwrap();
    let (status, _, stderr) = run("third");
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert_eq!(private.root().global_segments(), segments);
}

#[test]
fn another_users_runs_get_their_own_directory_and_one_made_for_them_by_someone_else_is_refused() {
    let root = Command::new("id").arg("-u").output().unwrap();
    if String::from_utf8_lossy(&root.stdout).trim() != "0"
        || Command::new("setpriv").arg("--version").output().is_err()
    {
        println!("skipped: needs root and setpriv, to run the monitor as another user");
        return;
    }
    let theirs = std::path::Path::new("/tmp/pendulum-hil-65534");
    let dir = std::env::temp_dir().join(unique_prefix("nobody"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let nobody = |out: &str| {
        let mut c = Command::new("setpriv");
        c.args(["--reuid", "65534", "--regid", "65534", "--clear-groups"])
            .arg(bin_dir().join("monitor"))
            .args([
                "run",
                "--clock",
                "lockstep",
                "--duration",
                "0.3s",
                "--no-rt",
                "--no-progress",
                "--allow-fall",
                "--out",
            ])
            .arg(dir.join(out))
            .env_remove(ROOT_ENV);
        c
    };
    let cleanup = || {
        let _ = std::fs::remove_dir_all(theirs);
        for e in walk(std::path::Path::new(link::root::SHM_DIR)) {
            // Their segments (uid 65534's prefix), whatever the root's hash.
            let name = e.file_name().unwrap().to_string_lossy().into_owned();
            if name.starts_with("iox2_hil_65534_") {
                let _ = std::fs::remove_file(&e);
            }
        }
    };
    cleanup();
    // Another user (root here) made uid 65534's directory first, open to all: refused, naming
    // it, its owner and its mode; nothing of the run is written.
    std::fs::create_dir(theirs).unwrap();
    std::fs::set_permissions(theirs, std::fs::Permissions::from_mode(0o777)).unwrap();
    let (status, _, stderr) = run_with_limit("nobody", nobody("refused"), LIMIT);
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(
            "iceoryx2's directory /tmp/pendulum-hil-65534 belongs to uid 0, mode 0777: it must \
             be this user's (uid 65534) alone, mode 0700"
        ),
        "{stderr}"
    );
    assert!(
        stderr.contains("have it removed (by its owner or root)"),
        "{stderr}"
    );
    assert!(!dir.join("refused").exists());
    // Without it, their run makes its own, theirs alone, and runs.
    std::fs::remove_dir(theirs).unwrap();
    let (status, _, stderr) = run_with_limit("nobody", nobody("run"), LIMIT);
    let meta = std::fs::metadata(theirs).map(|m| (m.uid(), m.permissions().mode() & 0o777));
    let segments: Vec<_> = walk(std::path::Path::new(link::root::SHM_DIR))
        .into_iter()
        .filter(|e| {
            let name = e.file_name().unwrap().to_string_lossy().into_owned();
            name.starts_with("iox2_hil_65534_") && name.ends_with(link::root::GLOBAL_SEGMENT_SUFFIX)
        })
        .filter_map(|e| std::fs::metadata(e).ok())
        .map(|m| (m.uid(), m.permissions().mode() & 0o777))
        .collect();
    cleanup();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert_eq!(meta.unwrap(), (65534, 0o700));
    assert_eq!(segments, [(65534, 0o600)], "their node counter segment");
}

#[test]
fn a_user_in_a_user_namespace_of_its_own_runs_in_an_iceoryx2_directory_of_its_own() {
    // In `unshare -r` (as in a rootless container) the user is uid 0 and the machine's
    // directories (/, /tmp) belong to a uid not mapped into the namespace (65534): those count
    // as root's, and the run works. As root, the test becomes uid 65534 first (root's own
    // namespace maps root to root, where nothing is unmapped).
    let as_root = runtime::effective_uid() == 0;
    let enter = |c: &mut Command| {
        if as_root {
            c.args(["--reuid", "65534", "--regid", "65534", "--clear-groups"])
                .args(["unshare", "-rm"]);
        } else {
            c.arg("-rm");
        }
    };
    let program = if as_root { "setpriv" } else { "unshare" };
    let mut probe = Command::new(program);
    enter(&mut probe);
    if !probe.arg("true").output().is_ok_and(|o| o.status.success()) {
        println!("skipped: this machine does not let a user make a user namespace of its own");
        return;
    }
    let private = PrivateRoot::new("userns");
    let dir = std::env::temp_dir().join(unique_prefix("userns"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let mut c = Command::new(program);
    enter(&mut c);
    c.arg(bin_dir().join("monitor"))
        .args([
            "run",
            "--clock",
            "lockstep",
            "--duration",
            "0.3s",
            "--no-rt",
            "--no-progress",
            "--allow-fall",
            "--out",
        ])
        .arg(dir.join("run"))
        .env(ROOT_ENV, private.dir());
    let (status, _, stderr) = run_with_limit("userns", c, LIMIT);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(status.code(), Some(0), "{stderr}");
}
