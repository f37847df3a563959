//! The README's examples, run. Every command line of its example blocks is either run, in a fast
//! version of itself, against the debug binaries, with its exit code checked; or listed here as
//! excluded, with the reason. A line this file does not know fails the test, so a new example
//! cannot go untested, and a changed one must be looked at again.
//!
//! A fast version is the README's command with only its length cut: a shorter `--duration`, a
//! shorter floor, fewer seeds, a coarser grid, a smaller search budget ([`EXAMPLES`] says which,
//! line by line). Everything else is as written: the subcommand, its other options, the files it
//! names (read from the repository, so every file the README names must exist), the real-time
//! settings, and the output directories, relative to a fresh directory the commands run in one
//! after the other, so that a command reads what an earlier one wrote, as a reader's would. The
//! real-rig example runs against the emulator that the README's `rig-emulator` line starts.
//!
//! Each run gets its own iceoryx2 prefix; every process left of them is killed when the test
//! ends, and the directory is removed unless the test failed. No time is asserted.
//!
//! Also here: `--help` shows the defaults that are used, and a missing or unreadable input file
//! is bad input (exit 2) naming the file, as the README says.

use hil_tests::{KillOnDrop, OutDir, assert_same_files, bin_dir, run_with_limit, unique_prefix};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// A hang guard for one command, never a timing assertion (the paper's runs in a debug build on
/// a loaded machine take a minute or more).
const LIMIT: Duration = Duration::from_secs(900);

const README: &str = include_str!("../../README.md");

/// What a README command's exit code must be.
#[derive(Debug, Clone, Copy)]
enum Expect {
    /// This code.
    Code(i32),
    /// The verdict's: 0 when every limit held, 3 when one broke (the README: "exit 3 if one
    /// broke"), read from the run's `report.json`, which must judge the limits `judged`. Only
    /// those of `may_break` may break: the loop's timing on the machine the test runs on (a
    /// debug build, often loaded) is the machine's, and so is a trip of a timing rule in real
    /// time ([`machines_trip`]), but a trip by another rule or a fall is never.
    Verdict {
        judged: &'static [&'static str],
        may_break: &'static [&'static str],
    },
}

/// Something a command needs before it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Needs {
    Nothing,
    /// The rig at `--rig`: the emulator of the README's `rig-emulator` line, whose address
    /// replaces the one written.
    Emulator,
    /// `out/shard-0` and `out/shard-1`: the README's sweep in two shards.
    Shards,
    /// `broken.mcap`: a copy of `out/run/run.mcap` cut short, as a killed writer leaves it.
    Broken,
}

/// A README command the test runs.
struct Example {
    /// The README's line, without its comment.
    line: &'static str,
    /// The fast version: options whose value is replaced, or added where the line lacks them.
    fast: &'static [(&'static str, &'static str)],
    needs: Needs,
    expect: Expect,
}

const fn example(line: &'static str, fast: &'static [(&'static str, &'static str)]) -> Example {
    Example {
        line,
        fast,
        needs: Needs::Nothing,
        expect: Expect::Code(0),
    }
}

/// The shorter length of every real-time run.
const SHORT: &[(&str, &str)] = &[("--duration", "2s")];
/// A soak: shorter, and a shorter floor first.
const SHORT_SOAK: &[(&str, &str)] = &[("--duration", "2s"), ("--baseline", "1s")];
/// A search of a few candidates on short runs (a generation is at least its population).
const SHORT_TUNE: &[(&str, &str)] = &[("--budget", "4"), ("--duration", "1s")];
/// The README's sweep on a 2 x 2 grid of one seed, short runs, one lockstep check.
const SHORT_SWEEP: &[(&str, &str)] = &[
    ("--latency", "0ms..20ms:20ms"),
    ("--noise-angle", "0..2e-3:2e-3"),
    ("--seeds", "1"),
    ("--duration", "1s"),
    ("--check", "1"),
];

/// The limits of a soak's defaults that the machine may break: its timing, and the samples a
/// consumer starved of its CPU lost (in a loaded 10-minute soak, 4504 at the monitor's recorder).
const SOAK_DEFAULTS: &[&str] = &[
    "lateness p99.9",
    "round trip p99",
    "missed cycles",
    "dropped samples",
    "overruns",
    "stalls",
];
/// Those and the limits only scenarios/ci-limits.toml sets.
const SOAK_CI: &[&str] = &[
    "lateness p99",
    "lateness p99.9",
    "round trip p99",
    "round trip p99.9",
    "missed cycles",
    "dropped samples",
    "overruns",
    "stalls",
];

/// The README's `rig-emulator` line: the real-rig example runs against it.
const EMULATOR_LINE: &str = "./target/release/rig-emulator --scenario scenarios/bench.toml \
                             --listen 127.0.0.1:9000 --rt-fifo 80";
const SWEEP_LINE: &str = "./target/release/monitor sweep --controller all --latency \
                          0ms..20ms:1ms --noise-angle 0..2e-3:5e-4 --seeds 8 --out out/sweep";

/// Every command the test runs, in any order (they run in the README's).
const EXAMPLES: &[Example] = &[
    // The two commands.
    example("./target/release/monitor run", SHORT),
    // Other things it does. The paper's ten runs have no shorter form: they run as written.
    example("./target/release/monitor paper --out out/paper", &[]),
    example(
        "./target/release/monitor run --clock lockstep --duration 100s --out out/lockstep",
        &[("--duration", "1s")],
    ),
    example(
        "./target/release/monitor run --clock lockstep --duration 10s --set k1=2.5@1s --set \
         force_limit=20@1s --out out/gains",
        &[("--duration", "2s")],
    ),
    example(
        "./target/release/monitor run --case 3 --controller hntsmc --noise-angle 1e-3 \
         --encoder-cpr 4096 --out out/case3",
        SHORT,
    ),
    // Its stall is at measurement 2000: the run must reach it.
    example(
        "./target/release/monitor run --scenario scenarios/example.toml --out out/example",
        &[("--duration", "3s")],
    ),
    Example {
        expect: Expect::Verdict {
            judged: &["missed cycles"],
            may_break: &["missed cycles"],
        },
        ..example(
            "./target/release/monitor run --max-missed-cycles 0 --out out/strict",
            SHORT,
        )
    },
    example(
        "./target/release/monitor run --rig emulator --out out/emulator",
        SHORT,
    ),
    example(
        "./target/release/monitor run --rig serial-emulator --out out/serial",
        SHORT,
    ),
    Example {
        needs: Needs::Emulator,
        ..example(
            "./target/release/monitor run --rig udp://192.168.1.50:9000 --scenario \
             scenarios/bench.toml --out out/rig",
            &[("--duration", "3s")],
        )
    },
    example(
        "./target/release/monitor baseline --duration 30s",
        &[("--duration", "1s")],
    ),
    Example {
        expect: Expect::Verdict {
            judged: SOAK_DEFAULTS,
            may_break: SOAK_DEFAULTS,
        },
        ..example("./target/release/monitor soak --duration 1h", SHORT_SOAK)
    },
    Example {
        expect: Expect::Verdict {
            judged: SOAK_CI,
            may_break: SOAK_CI,
        },
        ..example(
            "./target/release/monitor soak --duration 10m --limits scenarios/ci-limits.toml \
             --load cpu:2 --out out/soak-ci",
            SHORT_SOAK,
        )
    },
    example(
        "./target/release/monitor tune --case 2 --out out/tune",
        SHORT_TUNE,
    ),
    example(
        "./target/release/monitor tune --case 2 --robust scenarios/rig-faults.toml --out \
         out/tune-robust",
        SHORT_TUNE,
    ),
    example("./target/release/monitor linearize --case 2", &[]),
    example(SWEEP_LINE, SHORT_SWEEP),
    Example {
        needs: Needs::Shards,
        ..example(
            "./target/release/monitor merge out/shard-0 out/shard-1 --out out/sweep-merged",
            &[],
        )
    },
    // Offline analysis of the runs above.
    example("./target/release/monitor analyze out/run/run.mcap", &[]),
    example(
        "./target/release/monitor compare out/run/run.mcap out/emulator/run.mcap",
        &[],
    ),
    example("./target/release/monitor replay out/run/run.mcap", &[]),
    example(
        "./target/release/monitor replay out/run/run.mcap --controller chsmc",
        &[],
    ),
    example(
        "./target/release/monitor plot out/run/run.mcap --out out/figs",
        &[],
    ),
    example(
        "./target/release/monitor export out/run/run.mcap --csv out/csv",
        &[],
    ),
    Example {
        needs: Needs::Broken,
        ..example(
            "./target/release/monitor recover broken.mcap fixed.mcap",
            &[],
        )
    },
    // Recording for hours: a split every second instead of every 10 minutes.
    example(
        "./target/release/monitor run --duration 8h --split 10m --out out/split",
        &[("--duration", "3s"), ("--split", "1s")],
    ),
    example(
        "./target/release/monitor run --duration 8h --record decimate:10 --out out/decimated",
        SHORT,
    ),
    example(
        "./target/release/monitor run --duration 8h --record timing --out out/timing-only",
        SHORT,
    ),
    example("./target/release/monitor analyze out/split", &[]),
];

/// The README's lines the test does not run, and why.
const EXCLUDED: &[(&str, &str)] = &[
    (
        "cargo build --release",
        "the test runs the debug binaries that `cargo test --workspace` built",
    ),
    ("cargo test --workspace --locked", "it runs this test"),
    (
        "./target/release/bridge serve --listen tcp/0.0.0.0:7447 --rig serial:/dev/ttyACM0 \
         --rig-calibration rig.toml",
        "two hosts and a rig on serial: tests/tests/remote.rs runs `bridge serve` and `monitor \
         run --remote` in two network namespaces (or on two loopback endpoints)",
    ),
    (
        "./target/release/monitor run --remote tcp/192.168.1.20:7447 --out out/remote",
        "two hosts: tests/tests/remote.rs runs it against a `bridge serve` in another network \
         namespace (or on another loopback endpoint)",
    ),
    (
        "cargo bench -p pendulum-common",
        "benchmarks measure speed on optimised builds, minutes long; clippy --all-targets \
         compiles them",
    ),
    (
        "python3 scripts/ab-closed-loop.py OLD/closed_loop NEW/closed_loop",
        "it compares two builds' outputs, which a test does not have",
    ),
    (
        "python3 scripts/bench-hil.py",
        "a benchmark of minutes of real-time runs; it measures speed",
    ),
    (
        "python3 scripts/bench-analyze.py",
        "a benchmark on an hour-long recording; it measures speed",
    ),
    (
        "jid=$(sbatch --parsable --array=0-7 deploy/slurm/sweep-array.sbatch /shared/sweep1 \
         --controller all --latency 0ms..20ms:1ms --noise-angle 0..2e-3:5e-4 --seeds 8)",
        "it needs a Slurm cluster: tests/tests/slurm.rs runs these jobs on one (--ignored)",
    ),
    (
        "sbatch --dependency=afterok:$jid deploy/slurm/merge.sbatch /shared/sweep1",
        "it needs a Slurm cluster: tests/tests/slurm.rs runs these jobs on one (--ignored)",
    ),
    (
        "docker build -f deploy/k8s/Dockerfile -t pendulum-hil:latest .",
        "it needs Docker and a registry, and the README says no cluster was at hand",
    ),
    (
        "kubectl apply -f deploy/k8s/sweep-indexed-job.yaml",
        "it needs a Kubernetes cluster",
    ),
    (
        "kubectl wait --for=condition=complete job/pendulum-sweep --timeout=24h",
        "it needs a Kubernetes cluster",
    ),
    (
        "kubectl apply -f deploy/k8s/sweep-merge-job.yaml",
        "it needs a Kubernetes cluster",
    ),
];

/// `text` with its runs of whitespace made single spaces (the table's lines are wrapped).
fn squeeze(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The command lines of the README's example blocks (every fenced block but the TOML ones),
/// each without its comment and joined across `\` continuations; a `a && b` line gives both,
/// a line of only a comment nothing.
fn readme_commands(readme: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut block: Option<bool> = None; // Some(is a command block) inside a fence
    let mut pending = String::new();
    for line in readme.lines() {
        if let Some(lang) = line.strip_prefix("```") {
            block = match block {
                None => Some(lang.trim().is_empty() || lang.trim() == "sh"),
                Some(_) => None,
            };
            continue;
        }
        if block != Some(true) {
            continue;
        }
        let code = line.find(" #").map_or(line, |i| &line[..i]).trim();
        if code.starts_with('#') {
            continue;
        }
        if let Some(head) = code.strip_suffix('\\') {
            pending.push_str(head);
            pending.push(' ');
            continue;
        }
        pending.push_str(code);
        let command = squeeze(&std::mem::take(&mut pending));
        out.extend(
            command
                .split(" && ")
                .filter(|c| !c.is_empty())
                .map(str::to_owned),
        );
    }
    out
}

/// The repository's root.
fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace")
        .to_path_buf()
}

/// `tokens` with `option`'s value replaced by `value`, or both appended where it is missing.
fn set(tokens: &mut Vec<String>, option: &str, value: &str) {
    match tokens.iter().position(|t| t == option) {
        Some(i) => value.clone_into(&mut tokens[i + 1]),
        None => tokens.extend([option.to_owned(), value.to_owned()]),
    }
}

/// The value of `option` in `tokens`.
fn value_of<'a>(tokens: &'a [String], option: &str) -> Option<&'a str> {
    let i = tokens.iter().position(|t| t == option)?;
    tokens.get(i + 1).map(String::as_str)
}

/// The words of a README line with its fast options set.
fn fast(line: &str, options: &[(&str, &str)]) -> Vec<String> {
    let mut tokens: Vec<String> = squeeze(line).split(' ').map(str::to_owned).collect();
    for (option, value) in options {
        set(&mut tokens, option, value);
    }
    tokens
}

/// A README command as the test runs it: the debug binary for `./target/release/`, the
/// repository's files for the paths it names, the fast options; in `dir`.
fn command(tokens: &[String], dir: &Path) -> Command {
    let program = tokens[0]
        .strip_prefix("./target/release/")
        .unwrap_or_else(|| panic!("{:?} is not one of ./target/release/", tokens[0]));
    let mut c = Command::new(bin_dir().join(program));
    for t in &tokens[1..] {
        if ["scenarios/", "docs/", "deploy/"]
            .iter()
            .any(|d| t.starts_with(d))
        {
            c.arg(repo().join(t));
        } else {
            c.arg(t);
        }
    }
    c.current_dir(dir).stdin(Stdio::null());
    c
}

/// The default `monitor SUB --help` shows for `option`, if it shows one.
fn help_default(sub: &str, option: &str) -> Option<String> {
    let (status, stdout, stderr) = run_with_limit(
        "help",
        {
            let mut c = Command::new(bin_dir().join("monitor"));
            c.args([sub, "--help"]);
            c
        },
        LIMIT,
    );
    assert!(status.success(), "monitor {sub} --help: {stderr}");
    // `      --out <OUT>` and its help, on the same line or the lines below (clap's long form),
    // until the next option: `[default: X]` in them.
    let mut lines = stdout
        .lines()
        .skip_while(|l| !l.trim_start().starts_with(&format!("{option} ")));
    let first = lines.next()?;
    std::iter::once(first)
        .chain(lines.take_while(|l| !l.trim_start().starts_with('-')))
        .find_map(|l| {
            let (_, v) = l.split_once("[default: ")?;
            v.split_once(']').map(|(v, _)| v.to_owned())
        })
}

/// Whether the verdict's check `c` is a trip of a timing rule, the watchdog (100 ms without a
/// fresh command) or `link_lost` (the rig's readings missing for `lost_after` periods): in a
/// real-time run on a loaded machine that is the machine's timing, as missed cycles are. Beside
/// `stress-ng --cpu 2` the plant (SCHED_FIFO 80) "woke 99.9 ms late" three runs in a row, and
/// the emulator's readings stopped for 10 periods. A trip by any other rule (the track, the
/// angle, a fall), or a fall, is never the machine's.
fn machines_trip(c: &serde_json::Value) -> bool {
    c["limit"] == "safety trips"
        && c["measured"]
            .as_str()
            .is_some_and(|m| m.contains("(watchdog at tick") || m.contains("(link_lost at tick"))
}

/// Whether `tokens` start a real-time loop (`run` or `soak` without `--clock lockstep`).
fn real_time(tokens: &[String]) -> bool {
    matches!(tokens.get(1).map(String::as_str), Some("run" | "soak"))
        && value_of(tokens, "--clock") != Some("lockstep")
}

/// The exit code `report`'s verdict gives (0 held, 3 broken); checks that it judged each limit
/// of `judged` and that no other than those of `may_break` (or a timing rule's trip,
/// [`machines_trip`]) broke.
fn verdict_code(report: &Path, judged: &[&str], may_break: &[&str]) -> Result<i32, String> {
    let r = hil_tests::json_file(report);
    let checks = r["verdict"]["checks"].as_array().expect("a verdict");
    for n in judged {
        if !checks.iter().any(|c| c["limit"] == *n) {
            return Err(format!(
                "{}: no check of {n} in {checks:?}",
                report.display()
            ));
        }
    }
    let broken: Vec<_> = checks.iter().filter(|c| c["held"] != true).collect();
    if let Some(c) = broken
        .iter()
        .find(|c| !may_break.iter().any(|n| c["limit"] == *n) && !machines_trip(c))
    {
        return Err(format!("{}: {c} broke", report.display()));
    }
    Ok(if broken.is_empty() { 0 } else { 3 })
}

/// The README's commands, run one after the other in `dir`.
struct Run<'a> {
    dir: &'a Path,
    /// Of the iceoryx2 prefixes, one per run.
    prefix: &'a str,
    count: usize,
    commands: &'a [String],
    /// What went wrong, one paragraph each.
    failures: Vec<String>,
}

impl Run<'_> {
    /// Runs one example in its fast version and checks its exit code and its output directory
    /// (its `--out`, or `--help`'s default).
    fn example(&mut self, ex: &Example) {
        let started = std::time::Instant::now();
        let dir = self.dir;
        let mut tokens = fast(ex.line, ex.fast);
        let out_dir = match value_of(&tokens, "--out") {
            Some(o) => Some(o.to_owned()),
            None => help_default(&tokens[1], "--out"),
        };
        if let Some(o) = &out_dir {
            assert!(
                !dir.join(o).exists(),
                "`{}`: {o} is there before it ran",
                ex.line
            );
        }
        let emulator = match ex.needs {
            Needs::Nothing => None,
            Needs::Emulator => {
                let e = start_readme_emulator(dir, self.commands);
                set(&mut tokens, "--rig", &e.spec.to_string());
                Some(e)
            }
            Needs::Shards => {
                self.shards();
                None
            }
            Needs::Broken => {
                make_broken(dir);
                None
            }
        };
        let (code, stdout, stderr) = self.go(&tokens);
        let expected = match ex.expect {
            // A real-time run's verdict may only have been broken by the machine's timing.
            Expect::Code(0) if code == Some(3) && real_time(&tokens) => {
                let o = out_dir.as_ref().expect("a run has an output directory");
                verdict_code(&dir.join(o).join("report.json"), &[], &[])
            }
            Expect::Code(c) => Ok(c),
            Expect::Verdict { judged, may_break } => {
                let o = out_dir.as_ref().expect("a run has an output directory");
                verdict_code(&dir.join(o).join("report.json"), judged, may_break)
            }
        };
        let expected = expected.unwrap_or_else(|e| {
            self.failures.push(format!("`{}`: {e}", ex.line));
            -1
        });
        if code != Some(expected) {
            self.failures.push(format!(
                "`{}` as `{}`: exit {code:?}, expected {expected}\nstdout:\n{}\nstderr:\n{}",
                ex.line,
                tokens.join(" "),
                tail(&stdout),
                tail(&stderr)
            ));
        } else if let Some(o) = &out_dir {
            assert!(dir.join(o).is_dir(), "`{}` wrote no {o}", ex.line);
        }
        // What ran, and how long it took (for whoever makes the test faster; never asserted).
        eprintln!(
            "readme: {:6.1} s  {}",
            started.elapsed().as_secs_f64(),
            tokens.join(" ")
        );
        if let Some(mut e) = emulator {
            self.check_emulator_served(&mut e);
        }
        if ex.needs == Needs::Shards {
            // The README: the files one unsharded run writes, byte for byte.
            assert_same_files(&dir.join("out/sweep"), &dir.join("out/sweep-merged"));
        }
    }

    /// The emulator ends on SIGTERM with exit 0, having served the run's one session.
    fn check_emulator_served(&mut self, e: &mut supervise::rig_choice::StartedEmulator) {
        e.child.terminate();
        let status = e.child.wait_or_kill(LIMIT);
        let log =
            std::fs::read_to_string(self.dir.join("rig-emulator/rig.log")).unwrap_or_default();
        if status.and_then(|s| s.code()) != Some(0) {
            self.failures.push(format!(
                "rig-emulator ended with {status:?}:\n{}",
                tail(&log)
            ));
            return;
        }
        let stats = hil_tests::json_file(&self.dir.join("rig-emulator/rig.json"));
        if stats["sessions"] != 1 || stats["samples"].as_u64().unwrap_or(0) == 0 {
            self.failures.push(format!(
                "rig-emulator served no run: {stats}\n{}",
                tail(&log)
            ));
        }
    }

    /// `out/shard-0` and `out/shard-1`: the README's sweep (fast) with `--shard i/2`, without
    /// the lockstep check (the unsharded sweep had it; the merge is compared without it).
    fn shards(&mut self) {
        for i in 0..2 {
            let mut tokens = fast(SWEEP_LINE, SHORT_SWEEP);
            set(&mut tokens, "--check", "0");
            set(&mut tokens, "--shard", &format!("{i}/2"));
            set(&mut tokens, "--out", &format!("out/shard-{i}"));
            let (code, _, stderr) = self.go(&tokens);
            if code != Some(0) {
                self.failures.push(format!(
                    "`{}`: exit {code:?}\n{}",
                    tokens.join(" "),
                    tail(&stderr)
                ));
            }
        }
    }

    /// Runs `tokens` (already fast); its exit code, stdout and stderr.
    fn go(&mut self, tokens: &[String]) -> (Option<i32>, String, String) {
        let mut tokens = tokens.to_vec();
        // Each run its own iceoryx2 prefix (a subcommand that starts the loop takes one).
        if matches!(tokens.get(1).map(String::as_str), Some("run" | "soak")) {
            self.count += 1;
            set(
                &mut tokens,
                "--prefix",
                &format!("{}-{}", self.prefix, self.count),
            );
        }
        let (status, stdout, stderr) = run_with_limit("readme", command(&tokens, self.dir), LIMIT);
        (status.code(), stdout, stderr)
    }
}

/// Writes `broken.mcap`: the first two thirds of `out/run/run.mcap`, without its summary and
/// footer, as a writer killed in the middle leaves a file.
fn make_broken(dir: &Path) {
    let whole = std::fs::read(dir.join("out/run/run.mcap")).expect("out/run/run.mcap");
    std::fs::write(dir.join("broken.mcap"), &whole[..whole.len() * 2 / 3]).unwrap();
}

#[test]
fn every_readme_example_runs_and_exits_as_documented() {
    let prefix = unique_prefix("readme");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let commands = readme_commands(README);
    let unknown = coverage(&commands);
    assert!(unknown.is_empty(), "{}", unknown.join("\n"));
    let mut run = Run {
        dir: out.path(),
        prefix: &prefix,
        count: 0,
        commands: &commands,
        failures: Vec::new(),
    };
    // In the README's order. Excluded lines are not run, and the emulator's runs with the
    // real-rig example, which drives it.
    for line in &commands {
        if let Some(ex) = EXAMPLES.iter().find(|e| squeeze(e.line) == *line) {
            run.example(ex);
        }
    }
    assert!(run.failures.is_empty(), "{}", run.failures.join("\n\n"));
}

/// What the tables and the README disagree on: a README command the test does not know (it
/// must be run or excluded), a table line the README no longer has (stale). Empty when they
/// agree.
fn coverage(commands: &[String]) -> Vec<String> {
    let mut problems = Vec::new();
    for line in commands {
        let known = EXAMPLES.iter().any(|e| squeeze(e.line) == *line)
            || EXCLUDED.iter().any(|(l, _)| squeeze(l) == *line)
            || *line == squeeze(EMULATOR_LINE);
        if !known {
            problems.push(format!(
                "a README command the test does not know: `{line}` (add it to EXAMPLES, with \
                 its fast version, or to EXCLUDED, with the reason)"
            ));
        }
    }
    let lines = EXAMPLES
        .iter()
        .map(|e| e.line)
        .chain(EXCLUDED.iter().map(|(l, _)| *l))
        .chain([EMULATOR_LINE, SWEEP_LINE]);
    for l in lines {
        if !commands.contains(&squeeze(l)) {
            problems.push(format!("the test has `{l}`, the README does not"));
        }
    }
    problems
}

#[test]
fn a_readme_command_the_test_does_not_know_fails_it() {
    assert_eq!(coverage(&readme_commands(README)), Vec::<String>::new());
    // A new example, and a changed one: each unknown, the changed one's old form stale.
    let changed = README
        .replace(
            "./target/release/monitor baseline --duration 30s ",
            "./target/release/monitor baseline --duration 60s ",
        )
        .replace(
            "## Recording for hours\n",
            "## Recording for hours\n\n```\n./target/release/monitor run --new-thing   # new\n```\n",
        );
    let problems = coverage(&readme_commands(&changed));
    assert_eq!(problems.len(), 3, "{problems:#?}");
    assert!(problems[0].contains("`./target/release/monitor baseline --duration 60s`"));
    assert!(problems[1].contains("`./target/release/monitor run --new-thing`"));
    assert!(
        problems[2].contains("the test has `./target/release/monitor baseline --duration 30s`")
    );
}

/// The last lines of a command's output.
fn tail(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(40)..].join("\n")
}

/// The README's `rig-emulator` line, started on a free port instead of the one written (the
/// address replaces the real-rig example's).
fn start_readme_emulator(
    dir: &Path,
    commands: &[String],
) -> supervise::rig_choice::StartedEmulator {
    let line = squeeze(EMULATOR_LINE);
    assert!(
        commands.contains(&line),
        "the README has no `{line}` for its real-rig example to run against"
    );
    let tokens: Vec<String> = line.split(' ').map(str::to_owned).collect();
    let scenario = repo().join(value_of(&tokens, "--scenario").expect("--scenario"));
    // Its other options as written, but --listen (start_emulator listens on a free port).
    let mut args = Vec::new();
    let mut rest = tokens[1..].iter();
    while let Some(t) = rest.next() {
        if t == "--scenario" || t == "--listen" {
            rest.next();
        } else {
            args.push(t.clone());
        }
    }
    let rig_dir = dir.join("rig-emulator");
    std::fs::create_dir_all(&rig_dir).unwrap();
    supervise::rig_choice::start_emulator(
        &bin_dir().join("rig-emulator"),
        supervise::rig_choice::Line::Udp,
        &scenario,
        &rig_dir,
        Duration::from_secs(60),
        &args,
    )
    .expect("starting the README's rig-emulator")
}

#[test]
fn the_readme_finds_its_commands_and_excludes_only_what_it_lists() {
    let commands = readme_commands(README);
    // A line of each block: the two commands, the continued Slurm line, a Kubernetes line.
    for expected in [
        "./target/release/monitor run",
        "cargo test --workspace --locked",
        &squeeze(
            EXCLUDED
                .iter()
                .find(|(l, _)| l.starts_with("jid="))
                .unwrap()
                .0,
        ),
        "kubectl apply -f deploy/k8s/sweep-merge-job.yaml",
        "./target/release/monitor analyze out/split",
    ] {
        assert!(
            commands.iter().any(|c| c == expected),
            "{expected}: {commands:#?}"
        );
    }
    // Nothing of the TOML block, and no comment.
    assert!(
        commands
            .iter()
            .all(|c| !c.contains('#') && !c.contains(" = ")),
        "{commands:#?}"
    );
    // Every command the test runs is one of the binaries.
    for e in EXAMPLES {
        assert!(e.line.starts_with("./target/release/"), "{}", e.line);
    }
}

/// The README's scenario example is a file of the repository, which `--scenario` runs.
#[test]
fn the_readme_scenario_is_scenarios_example_toml() {
    let block: String = README
        .split("```toml\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("a ```toml block in the README")
        .to_owned();
    let file = std::fs::read_to_string(repo().join("scenarios/example.toml")).unwrap();
    assert_eq!(
        block, file,
        "the README's TOML block and scenarios/example.toml differ"
    );
    for name in ["example.toml", "bench.toml", "rig-faults.toml"] {
        let path = repo().join("scenarios").join(name);
        runtime::load_scenario(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

/// `--help` shows the default each subcommand uses: `monitor run` writes to out/run,
/// `monitor soak` to out/soak (it said out/run), for an hour.
#[test]
fn help_shows_the_defaults_that_are_used() {
    assert_eq!(
        help_default("run", "--out").as_deref(),
        Some(supervise::run::DEFAULT_OUT)
    );
    assert_eq!(
        help_default("soak", "--out").as_deref(),
        Some(supervise::soak::DEFAULT_OUT)
    );
    assert_eq!(help_default("soak", "--duration").as_deref(), Some("1h"));
    assert_eq!(help_default("run", "--duration"), None);
    for (sub, out) in [
        ("paper", "out/paper"),
        ("tune", "out/tune"),
        ("linearize", "out/linearize"),
        ("sweep", "out/sweep"),
    ] {
        assert_eq!(help_default(sub, "--out").as_deref(), Some(out), "{sub}");
    }
    // The default a soak uses is the one shown: it writes into out/soak of where it runs.
    let prefix = unique_prefix("readme-soak-default");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut c = Command::new(bin_dir().join("monitor"));
    c.args([
        "soak",
        "--duration",
        "1s",
        "--baseline",
        "0s",
        "--no-rt",
        "--no-progress",
    ])
    .args([
        "--allow-fall",
        "--max-trips",
        "1000",
        "--max-missed",
        "100000000",
    ])
    .args(["--max-lateness-p999", "60s", "--max-round-trip-p99", "60s"])
    .args(["--max-overruns", "100000000", "--max-stalls", "100000000"])
    .args(["--max-dropped", "100000000", "--prefix", &prefix])
    .current_dir(out.path())
    .stdin(Stdio::null());
    let (status, stdout, stderr) = run_with_limit("soak-default", c, LIMIT);
    assert!(status.success(), "{stdout}\n{stderr}");
    assert!(
        out.path().join("out/soak/report.json").is_file(),
        "{stdout}"
    );
    assert!(!out.path().join("out/run").exists());
}

/// Every input file of every subcommand, missing or not a file: exit 2 (bad input, as the
/// README says), with an error that names the file; nothing written.
#[test]
fn a_missing_or_unreadable_input_file_is_bad_input_naming_the_file() {
    let prefix = unique_prefix("readme-inputs");
    let out = OutDir::new(&prefix);
    let d = out.path();
    // MISSING, MCAP: files that do not exist; DIR: a directory where a file belongs; NEVER: an
    // output that must not be written. Each line, and the file its error must name.
    let cases: &[(&str, &str)] = &[
        ("monitor run --scenario MISSING --out NEVER", "MISSING"),
        ("monitor run --scenario DIR --out NEVER", "DIR"),
        ("monitor run --bin-dir DIR --duration 1s --out NEVER", "DIR"),
        ("monitor soak --scenario MISSING --out NEVER", "MISSING"),
        ("monitor soak --limits MISSING --out NEVER", "MISSING"),
        ("monitor soak --limits DIR --out NEVER", "DIR"),
        ("monitor analyze MCAP", "MCAP"),
        ("monitor analyze MCAP --out NEVER", "MCAP"),
        ("monitor compare MCAP MCAP", "MCAP"),
        ("monitor replay MCAP", "MCAP"),
        ("monitor plot MCAP --out NEVER", "MCAP"),
        ("monitor export MCAP --csv NEVER", "MCAP"),
        ("monitor recover MCAP NEVER", "MCAP"),
        ("monitor tune --robust MISSING --out NEVER", "MISSING"),
        ("monitor tune --scenario MISSING --out NEVER", "MISSING"),
        ("monitor tune --objective MISSING --out NEVER", "MISSING"),
        (
            "monitor linearize --scenario MISSING --out NEVER",
            "MISSING",
        ),
        ("monitor sweep --scenario MISSING --out NEVER", "MISSING"),
        ("monitor sweep --campaign MISSING --out NEVER", "MISSING"),
        ("monitor merge DIR --out NEVER", "DIR"),
        ("rig-emulator --scenario MISSING", "MISSING"),
    ];
    let path = |word: &str| match word {
        "MISSING" => d.join("missing.toml"),
        "MCAP" => d.join("missing.mcap"),
        "DIR" => d.to_path_buf(),
        "NEVER" => d.join("never"),
        w => PathBuf::from(w),
    };
    for (line, named) in cases {
        let words: Vec<PathBuf> = line.split(' ').map(path).collect();
        let mut c = Command::new(bin_dir().join(&words[0]));
        c.args(&words[1..]).stdin(Stdio::null());
        let (status, _, stderr) = run_with_limit("input", c, LIMIT);
        assert_eq!(status.code(), Some(2), "{line}: {stderr}");
        let file = path(named).display().to_string();
        assert!(
            stderr.contains(&file),
            "{line} does not name {file}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{line}: {stderr}");
        assert!(!path("NEVER").exists(), "{line} wrote its output");
    }
}
