//! `monitor sweep` and `monitor merge`, run as a user would (in process
//! only: the lockstep check through the real processes is tested in
//! sweep_lockstep.rs, the Slurm array job in slurm.rs).

use hil_tests::{assert_same_files, bin_dir};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn monitor() -> Command {
    let mut c = Command::new(bin_dir().join("monitor"));
    c.stdin(Stdio::null());
    c
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("monitor-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sweep(out: &Path, args: &[&str]) -> Output {
    monitor()
        .arg("sweep")
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .output()
        .unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A campaign with two axes (so there are maps), three controllers and two
/// seeds: 3 x 2 x 3 x 2 = 36 runs of 3 s.
const SMALL: [&str; 12] = [
    "--controller",
    "all",
    "--duration",
    "3s",
    "--latency",
    "0ms,20ms,150ms",
    "--noise-angle",
    "0,1e-3",
    "--seeds",
    "2",
    "--no-check",
    "--jobs=2",
];

#[test]
fn shards_merge_into_the_files_of_one_run_byte_for_byte() {
    let root = tmp("shards");
    let whole = root.join("whole");
    ok(&sweep(&whole, &SMALL));
    let csv = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 37, "a header and 36 rows");
    assert!(
        whole
            .join("maps/stable__meas_latency__noise_angle.png")
            .exists()
    );
    assert!(
        whole
            .join("maps/leso_n1_rms__meas_latency__noise_angle.png")
            .exists()
    );
    let mut dirs = Vec::new();
    for i in 0..3 {
        let d = root.join(format!("shard{i}"));
        let shard = format!("{i}/3");
        let mut args = SMALL.to_vec();
        // Every task of an array gets the same options: run 7 is checked by shard 1, its owner.
        args.extend(["--shard", &shard, "--check-runs", "7"]);
        ok(&sweep(&d, &args));
        let rows = std::fs::read_to_string(d.join("rows.jsonl")).unwrap();
        assert_eq!(rows.lines().count(), 12, "shard {i} has every third run");
        assert_eq!(d.join("check.json").exists(), i == 1, "shard {i}");
        dirs.push(d);
    }
    let merged = root.join("merged");
    let o = monitor()
        .arg("merge")
        .args(&dirs)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    ok(&o);
    assert_same_files(&whole, &merged);
    let checks: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("check.json")).unwrap()).unwrap();
    assert_eq!(checks.as_array().map(Vec::len), Some(1), "{checks}");
    assert_eq!(checks[0]["run"], 7);
    assert_eq!(checks[0]["mismatches"], serde_json::json!([]), "{checks}");
    assert!(checks[0]["error"].is_null(), "{checks}");
    // A shard left out, or given twice, is refused by name.
    let o = monitor()
        .arg("merge")
        .args(&dirs[..2])
        .arg("--out")
        .arg(root.join("bad"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing shards: 2/3"));
    let o = monitor()
        .arg("merge")
        .args([&dirs[0], &dirs[0], &dirs[1], &dirs[2]])
        .arg("--out")
        .arg(root.join("bad"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("are both shard 0/3"));
    let _ = std::fs::remove_dir_all(&root);
}

/// 200 runs of 10 s: long enough to stop half-way (the tests run unoptimised).
const LONG: [&str; 10] = [
    "--latency",
    "0ms..9ms:1ms",
    "--noise-angle",
    "0..1e-3:2.5e-4",
    "--seeds",
    "4",
    "--duration",
    "10s",
    "--no-check",
    "--no-maps",
];

fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p).map_or(0, |t| t.lines().count())
}

#[test]
fn ctrl_c_keeps_every_finished_row_and_resume_completes_the_same_campaign() {
    let root = tmp("resume");
    let dir = root.join("stopped");
    let mut child = monitor()
        .arg("sweep")
        .args(LONG)
        .arg("--out")
        .arg(&dir)
        .arg("--quiet")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let journal = dir.join("rows.jsonl");
    let t0 = Instant::now();
    while lines(&journal) < 5 {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no rows after 300 s"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the sweep ended before it could be stopped"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("--resume"));
    let kept = lines(&journal);
    assert!((5..200).contains(&kept), "{kept} rows kept");
    // Every kept line is a whole row; the partial results say so.
    let sweep_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(sweep_json["complete"], false);
    assert_eq!(sweep_json["rows_written"].as_u64(), Some(kept as u64));

    // A kill in the middle of a write leaves half a line: it is dropped.
    let mut text = std::fs::read_to_string(&journal).unwrap();
    text.push_str("{\"run\":199,\"point\":");
    std::fs::write(&journal, text).unwrap();

    // Without --resume the directory is refused; with it, the campaign completes.
    let o = sweep(&dir, &LONG);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let mut resume = LONG.to_vec();
    resume.push("--resume");
    ok(&sweep(&dir, &resume));
    assert_eq!(lines(&journal), 200);

    // The same as a run that was never stopped, byte for byte.
    let whole = root.join("whole");
    ok(&sweep(&whole, &LONG));
    assert_same_files(&whole, &dir);

    // Resuming with another campaign is refused.
    let mut other = resume.clone();
    other[1] = "0ms..8ms:1ms";
    let o = sweep(&dir, &other);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another campaign"));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_campaign_file_is_the_same_campaign_as_its_flags() {
    let root = tmp("file");
    let file = root.join("campaign.toml");
    std::fs::write(
        &file,
        "case = 2\ncontroller = [\"hrntsmc\", \"chsmc\"]\nseeds = 2\nduration = \"2s\"\n\
         sampling = \"lhs\"\nsamples = 6\nsample_seed = 3\ncheck = 0\n\n[axes]\n\
         cmd_latency = \"0ms..10ms\"\nencoder_cpr = [1024, 4096, 16384]\nmodel_l = \"-20..20\"\n",
    )
    .unwrap();
    let a = root.join("a");
    ok(&sweep(&a, &["--campaign", file.to_str().unwrap()]));
    let b = root.join("b");
    ok(&sweep(
        &b,
        &[
            "--controller",
            "chsmc,hrntsmc",
            "--seeds",
            "2",
            "--duration",
            "2s",
            "--sampling",
            "lhs",
            "--samples",
            "6",
            "--sample-seed",
            "3",
            "--cmd-latency",
            "0ms..10ms",
            "--encoder-cpr",
            "1024,4096,16384",
            "--model-l",
            "-20..20",
            "--no-check",
        ],
    ));
    assert_same_files(&a, &b);
    let csv = std::fs::read_to_string(a.join("sweep.csv")).unwrap();
    // 6 points x 2 controllers x 2 seeds; the columns carry their units.
    assert_eq!(csv.lines().count(), 25);
    let header = csv.lines().next().unwrap();
    assert!(
        header.contains("cmd_latency_ms,encoder_cpr,model_l_pct"),
        "{header}"
    );
    // A flag overrides the file.
    let c = root.join("c");
    ok(&sweep(
        &c,
        &["--campaign", file.to_str().unwrap(), "--seeds", "1"],
    ));
    assert_eq!(lines(&c.join("rows.jsonl")), 12);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn bad_sweep_input_exits_2_naming_what_is_wrong() {
    let root = tmp("bad");
    let cases: [(&[&str], &str); 6] = [
        // Named by the knob's one name: --latency is its earlier name.
        (&["--latency", "0ms..20ms:3ms"], "--meas-latency"),
        (&["--latency", "0..20:1"], "needs a unit"),
        (
            &["--noise-angle", "0..1e-3"],
            "needs random or lhs sampling",
        ),
        (&["--model-mp", "0,400"], "model_error.m_p_pct"),
        (&["--controller", "pid"], "controller 'pid'"),
        (&["--check-runs", "99"], "--check-runs 99"),
    ];
    for (i, (args, says)) in cases.iter().enumerate() {
        let o = sweep(&root.join(format!("case{i}")), args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let file = root.join("bad.toml");
    std::fs::write(&file, "[axes]\nlatencyy = \"0ms\"\n").unwrap();
    let o = sweep(&root.join("file"), &["--campaign", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown axis 'latencyy'"));
    // A run's knob is not an axis; a knob under its name and its earlier name is one axis twice.
    for (i, (axes, says)) in [
        ("watchdog = \"1ms\"\n", "'watchdog' is a setting of a run"),
        (
            "encoder_cpr = [1024]\nquant_cpr = [4096]\n",
            "is encoder_cpr, given twice",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        std::fs::write(&file, format!("[axes]\n{axes}")).unwrap();
        let o = sweep(
            &root.join(format!("file{i}")),
            &["--campaign", file.to_str().unwrap()],
        );
        assert_eq!(o.status.code(), Some(2), "{axes}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{axes}: {err}");
    }
    let _ = std::fs::remove_dir_all(&root);
}
