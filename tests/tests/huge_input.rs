//! An input file far larger than any scenario, limits, objective or campaign file (a sparse
//! 1 GiB file, `/dev/zero` which never ends) is refused by its size, exit 2, by every command
//! that reads one, with little memory: the size is checked before the file is read, and no
//! more than the 1 MiB limit is ever read.
//!
//! Memory is measured, as behaviour: the peak resident set of the processes this test starts
//! (`getrusage(RUSAGE_CHILDREN)`, this file's only test, so its only children). Each runs
//! under a 4 GiB address-space limit, so that a regression fails the test instead of filling
//! the machine's memory.

use hil_tests::{OutDir, bin_dir, run_with_limit, unique_prefix};
use nix::sys::resource::{UsageWho, getrusage};
use std::process::Command;
use std::time::Duration;

/// A hang guard, not a timing assertion.
const LIMIT: Duration = Duration::from_secs(120);
/// The most a command may take to refuse a huge file [kB]: a process's own start-up is a few
/// MB; reading the file would be 1 GiB.
const MAX_RSS_KB: i64 = 50 * 1024;

fn peak_children_rss_kb() -> i64 {
    // Linux gives ru_maxrss in kB.
    getrusage(UsageWho::RUSAGE_CHILDREN)
        .expect("getrusage")
        .max_rss()
}

#[test]
fn a_sparse_gigabyte_or_an_endless_input_file_is_refused_by_its_size_with_little_memory() {
    let dir = OutDir::new(&unique_prefix("huge-input"));
    let out = dir.path().join("never");
    let sparse = dir.path().join("sparse.toml");
    // 1 GiB of which no block is written: no disk, but 1 GiB to anyone who reads it whole.
    std::fs::File::create(&sparse)
        .unwrap()
        .set_len(1 << 30)
        .unwrap();
    let prefix = unique_prefix("huge-input");
    let o = out.display().to_string();
    for (file, refused) in [
        (sparse.display().to_string(), "is 1073741824 bytes long"),
        ("/dev/zero".to_owned(), "gives more than 1048576 bytes"),
    ] {
        let f = file.as_str();
        let commands: [(&str, &str, Vec<&str>); 9] = [
            (
                "scenario file",
                "monitor",
                vec!["run", "--scenario", f, "--out", &o],
            ),
            (
                "scenario file",
                "monitor",
                vec!["linearize", "--scenario", f, "--out", &o],
            ),
            (
                "scenario file",
                "monitor",
                vec!["tune", "--budget", "0", "--robust", f, "--out", &o],
            ),
            (
                "scenario file",
                "plant-proc",
                vec!["--prefix", &prefix, "--scenario", f],
            ),
            (
                "scenario file",
                "controller-proc",
                vec!["--prefix", &prefix, "--scenario", f],
            ),
            ("scenario file", "rig-emulator", vec!["--scenario", f]),
            (
                "limits file",
                "monitor",
                vec!["soak", "--limits", f, "--out", &o],
            ),
            (
                "objective file",
                "monitor",
                vec!["tune", "--budget", "0", "--objective", f, "--out", &o],
            ),
            (
                "campaign file",
                "monitor",
                vec!["sweep", "--campaign", f, "--out", &o],
            ),
        ];
        for (what, program, args) in commands {
            // A 4 GiB address-space limit for the child alone (kB for ulimit -v).
            let mut c = Command::new("sh");
            c.arg("-c")
                .arg("ulimit -v 4194304 && exec \"$0\" \"$@\"")
                .arg(bin_dir().join(program))
                .args(&args);
            let (status, _, stderr) = run_with_limit("huge-input", c, LIMIT);
            let rss = peak_children_rss_kb();
            println!("{program} {args:?}: {status}, peak resident set so far {rss} kB");
            assert_eq!(status.code(), Some(2), "{program} {args:?}: {stderr}");
            assert!(
                stderr.contains(&format!("{what} {f}, {refused}")),
                "{program} {args:?} names the file and its size: {stderr}"
            );
            assert!(
                stderr.contains(&format!("a {what} has at most 1048576")),
                "{stderr}"
            );
            assert!(
                rss < MAX_RSS_KB,
                "{program} {args:?} took {rss} kB to refuse the file"
            );
            assert!(!out.exists(), "{program} wrote {}", out.display());
        }
    }
}
