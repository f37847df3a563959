//! A failing disk: the first write error stops the run safely, is reported naming the file,
//! and every file written is readable (an unfinished `run.mcap` is finished by `monitor
//! recover`).
//!
//! The disk is a 2 MB tmpfs mounted in a private user and mount namespace (`unshare -rm`), so
//! the writes fail as on a full disk, with ENOSPC. Where namespaces are not permitted, each
//! file is limited to 8 MB by RLIMIT_FSIZE instead (with SIGXFSZ ignored, so that the writes
//! fail with EFBIG; 8 MB because the limit applies to iceoryx2's 4.3 MB shared-memory
//! segments too): the same failure to the monitor, a write that the OS refuses, about 30 s
//! into the run instead of 7.

use hil_tests::{
    KillOnDrop, OutDir, PrivateRoot, bin_dir, json_file, monitor_cmd, run_with_limit,
    unique_prefix, wait_no_children,
};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

/// Whether this machine lets an unprivileged process mount a tmpfs in its own namespaces.
fn namespaces_work() -> bool {
    Command::new("unshare")
        .args(["-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn quote(p: &Path) -> String {
    format!("'{}'", p.display())
}

/// What a run on the small disk left: whether it was a tmpfs, the run's length [s], the
/// monitor's exit code and stderr, and where its files were copied to.
struct SmallDisk {
    tmpfs: bool,
    duration_s: u64,
    code: String,
    stderr: String,
    run_dir: std::path::PathBuf,
    files: std::path::PathBuf,
}

/// Runs `monitor run` (real time) with its output directory on a 2 MB disk.
fn run_on_a_small_disk(prefix: &str, out: &OutDir, root: &PrivateRoot) -> SmallDisk {
    let disk = out.path().join("disk");
    let keep = out.path().join("keep");
    std::fs::create_dir_all(&disk).unwrap();
    std::fs::create_dir_all(&keep).unwrap();
    let run_dir = disk.join("run");
    let tmpfs = namespaces_work();
    let duration_s = if tmpfs { 60 } else { 120 };
    let monitor = format!(
        "{} run --prefix {prefix} --out {} --duration {duration_s}s --no-progress > {} 2> {}",
        quote(&bin_dir().join("monitor")),
        quote(&run_dir),
        quote(&keep.join("stdout")),
        quote(&keep.join("stderr")),
    );
    let script = if tmpfs {
        // The run's files live on the small disk, and are copied out before the namespace
        // (and with it the mount) goes away.
        format!(
            "mount -t tmpfs -o size=2m tmpfs {d} && {monitor}; echo $? > {code}; cp -a {r} {k}/",
            d = quote(&disk),
            code = quote(&keep.join("code")),
            r = quote(&run_dir),
            k = quote(&keep),
        )
    } else {
        println!(
            "unshare -rm cannot mount a tmpfs here: each file is limited to 8 MB by RLIMIT_FSIZE"
        );
        format!(
            "trap '' XFSZ; ulimit -f 16000; {monitor}; echo $? > {code}; cp -a {r} {k}/",
            code = quote(&keep.join("code")),
            r = quote(&run_dir),
            k = quote(&keep),
        )
    };
    let mut cmd = Command::new(if tmpfs { "unshare" } else { "sh" });
    // In the namespace, this user is uid 0: an iceoryx2 directory of the run's own, so that
    // its default one is not /tmp/pendulum-hil-0, root's.
    cmd.env(link::ROOT_ENV, root.dir());
    if tmpfs {
        cmd.args(["-rm", "sh", "-c", &script]);
    } else {
        cmd.args(["-c", &script]);
    }
    let (status, _, err) = run_with_limit("full-disk", cmd, LIMIT);
    assert!(status.success(), "{err}");
    SmallDisk {
        tmpfs,
        duration_s,
        code: std::fs::read_to_string(keep.join("code")).unwrap(),
        stderr: std::fs::read_to_string(keep.join("stderr")).unwrap(),
        run_dir,
        files: keep.join("run"),
    }
}

#[test]
fn a_full_disk_stops_the_run_at_the_first_write_error_and_leaves_readable_files() {
    let prefix = unique_prefix("full-disk");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let root = PrivateRoot::new("disk");
    let SmallDisk {
        tmpfs,
        duration_s,
        code,
        stderr,
        run_dir,
        files,
    } = run_on_a_small_disk(&prefix, &out, &root);
    assert!(wait_no_children(&prefix, Duration::from_secs(20)).is_some());
    println!("exit {}: {stderr}", code.trim());
    assert_eq!(code.trim(), "1", "a failed write fails the run: {stderr}");

    // The first error, naming its file; the run stopped there, not at its end.
    let refused = if tmpfs {
        "No space left on device"
    } else {
        "File too large"
    };
    assert!(stderr.contains(refused), "{stderr}");
    let named = ["run.mcap", "timing.hlog"]
        .iter()
        .find(|f| {
            stderr.starts_with(&format!(
                "monitor: error: writing {}",
                run_dir.join(f).display()
            ))
        })
        .unwrap_or_else(|| panic!("the error names the file first: {stderr}"));
    let tick: u64 = stderr
        .split("stopped at tick ")
        .nth(1)
        .and_then(|t| t.split(',').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("the tick it stopped at: {stderr}"));
    assert!(tick < duration_s * 1000, "{named}: stopped at tick {tick}");
    println!("{named} failed first; stopped at tick {tick}");

    // Every file that is there is whole: no cut-off JSON, no temporary file.
    for entry in std::fs::read_dir(&files).unwrap().flatten() {
        let path = entry.path();
        let ext = path.extension().and_then(|e| e.to_str());
        assert_ne!(ext, Some("tmp"), "{} left behind", path.display());
        if ext == Some("json") {
            json_file(&path);
        }
    }
    let scenario = std::fs::read_to_string(files.join("scenario.toml")).unwrap();
    common::scenario::Scenario::from_toml_str(&scenario).expect("scenario.toml is whole");
    let intervals = observe::timing::read_log(&files.join("timing.hlog")).expect("timing.hlog");
    assert!(!intervals.is_empty());

    // The unfinished recording is finished by `monitor recover`, and it analyses.
    let fixed = out.path().join("fixed.mcap");
    let (status, stdout, stderr) = run_with_limit(
        "full-disk-recover",
        monitor_cmd(&[
            "recover".to_owned(),
            files.join("run.mcap").display().to_string(),
            fixed.display().to_string(),
            "--json".to_owned(),
        ]),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let kept: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let truth = kept["kept"]["messages"]["/truth"].as_u64().unwrap();
    println!("recover kept {truth} truth samples of the {tick} ticks");
    assert!(truth > 0 && truth <= tick + 1);
    let (status, _, stderr) = run_with_limit(
        "full-disk-analyze",
        monitor_cmd(&["analyze".to_owned(), fixed.display().to_string()]),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
}
