//! A run across two hosts (`monitor run --remote`, `bridge serve`): the rig box and the
//! monitor's host are two network namespaces joined by a veth pair where this test may make
//! them (root, `ip netns`), else two loopback endpoints. Either way each "host" has an
//! iceoryx2 root of its own, so nothing crosses but the network. `PENDULUM_TEST_LOOPBACK=1`
//! takes the fallback anyway.
//!
//! What is asserted is behaviour: indexes equal bit for bit, every sample counted at both
//! bridges and at the monitor, the plant left at zero force in its safe stop when a link is
//! lost, the exit codes and the messages that name the lost link. No timing.

use hil_tests::{
    KillOnDrop, OutDir, PrivateRoot, bin_dir, json_file, kill9, live_client, monitor_run, report,
    run_with_limit, signal, spawn_serving, unique_prefix, wait_until_running,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(240);
/// Set, it makes the tests take the loopback fallback even where namespaces can be made (to
/// check the fallback on a machine that has them).
const LOOPBACK_ENV: &str = "PENDULUM_TEST_LOOPBACK";

/// Two "hosts": a pair of network namespaces, or the loopback fallback.
struct Hosts {
    /// The namespaces of the rig box and of the monitor, when made.
    netns: Option<(String, String)>,
    rig_root: PrivateRoot,
    monitor_root: PrivateRoot,
    /// The rig box's endpoint, as the monitor reaches it.
    endpoint: String,
    /// Where the rig box's endpoint listens.
    listen: String,
    /// The veth end in the monitor's namespace.
    monitor_dev: String,
}

impl Hosts {
    /// Two network namespaces joined by a veth pair (10.231.N.1 the rig box, .2 the monitor),
    /// or, where they cannot be made here (not root, no `ip`, namespaces refused), two
    /// loopback endpoints, said on stderr.
    fn new(tag: &str) -> Self {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let port = free_port();
        let (rig_root, monitor_root) = (PrivateRoot::new(tag), PrivateRoot::new(tag));
        let id = format!("{}{n}", std::process::id() % 100_000);
        match make_netns(&id, n) {
            Ok((rig, monitor, ip)) => Self {
                netns: Some((rig, monitor)),
                rig_root,
                monitor_root,
                endpoint: format!("tcp/{ip}:{port}"),
                listen: format!("tcp/{ip}:{port}"),
                monitor_dev: format!("vm{id}"),
            },
            Err(why) => {
                eprintln!("remote: two loopback endpoints, not two network namespaces: {why}");
                Self {
                    netns: None,
                    rig_root,
                    monitor_root,
                    endpoint: format!("tcp/127.0.0.1:{port}"),
                    listen: format!("tcp/127.0.0.1:{port}"),
                    monitor_dev: String::new(),
                }
            }
        }
    }

    /// `cmd` run on the rig box (`ip netns exec`), with its iceoryx2 root.
    fn on_rig(&self, program: &Path) -> Command {
        Self::on(
            self.netns.as_ref().map(|n| n.0.as_str()),
            &self.rig_root,
            program,
        )
    }

    /// `cmd` run on the monitor's host.
    fn on_monitor(&self, cmd: &Command) -> Command {
        let mut c = Self::on(
            self.netns.as_ref().map(|n| n.1.as_str()),
            &self.monitor_root,
            Path::new(cmd.get_program()),
        );
        c.args(cmd.get_args());
        c
    }

    fn on(netns: Option<&str>, root: &PrivateRoot, program: &Path) -> Command {
        let mut c = match netns {
            Some(ns) => {
                let mut c = Command::new("ip");
                c.args(["netns", "exec", ns]).arg(program);
                c
            }
            None => Command::new(program),
        };
        c.env(link::ROOT_ENV, root.dir())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    }

    /// `bridge serve` on the rig box for one run, its files under `dir`, its log in
    /// `dir/serve.log`.
    fn serve(&self, dir: &Path) -> Child {
        std::fs::create_dir_all(dir).unwrap();
        let log = std::fs::File::create(dir.join("serve.log")).unwrap();
        self.on_rig(&bin_dir().join("bridge"))
            .args(["serve", "--listen", &self.listen, "--runs", "1", "--dir"])
            .arg(dir)
            .stderr(log)
            .spawn()
            .expect("starting bridge serve")
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        if let Some((a, b)) = &self.netns {
            for ns in [a, b] {
                let _ = Command::new("ip").args(["netns", "del", ns]).status();
            }
        }
    }
}

/// A loopback port nobody listens on now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// Makes two namespaces joined by a veth pair; their names and the rig box's address.
fn make_netns(id: &str, n: u32) -> Result<(String, String, String), String> {
    if std::env::var_os(LOOPBACK_ENV).is_some() {
        return Err(format!("{LOOPBACK_ENV} is set"));
    }
    let (rig, monitor) = (format!("hilrig{id}"), format!("hilmon{id}"));
    let (va, vb) = (format!("vr{id}"), format!("vm{id}"));
    let subnet = format!("10.231.{}", (std::process::id() + n) % 250);
    let ip = |args: &[&str]| -> Result<(), String> {
        let out = Command::new("ip")
            .args(args)
            .output()
            .map_err(|e| format!("ip: {e}"))?;
        if out.status.success() {
            Ok(())
        } else {
            Err(format!(
                "ip {}: {}",
                args.join(" "),
                String::from_utf8_lossy(&out.stderr).trim()
            ))
        }
    };
    let made = (|| {
        ip(&["netns", "add", &rig])?;
        ip(&["netns", "add", &monitor])?;
        ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
        ip(&["link", "set", &va, "netns", &rig])?;
        ip(&["link", "set", &vb, "netns", &monitor])?;
        for (ns, dev, host) in [(&rig, &va, 1), (&monitor, &vb, 2)] {
            ip(&[
                "-n",
                ns,
                "addr",
                "add",
                &format!("{subnet}.{host}/24"),
                "dev",
                dev,
            ])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(())
    })();
    match made {
        Ok(()) => Ok((rig, monitor, format!("{subnet}.1"))),
        Err(e) => {
            for ns in [&rig, &monitor] {
                let _ = Command::new("ip").args(["netns", "del", ns]).output();
            }
            Err(e)
        }
    }
}

/// The rig box's directory of the one run it served under `dir`.
fn served(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.is_dir())
        .unwrap_or_else(|| panic!("no run directory under {}", dir.display()))
}

/// Waits for `serve` to exit (it serves one run), killing it after `limit`.
fn wait_serve(serve: &mut Child, limit: Duration) {
    let t = std::time::Instant::now();
    while t.elapsed() < limit {
        if serve.try_wait().unwrap().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = serve.kill();
    panic!("bridge serve did not exit after its one run");
}

/// The bridges' route counts of the report, by side and link: (forwarded, lost, undecodable).
fn routes(r: &serde_json::Value, side: &str) -> Vec<(String, String, u64, u64, u64)> {
    r["remote"][side]
        .as_array()
        .unwrap_or_else(|| panic!("no {side} routes in {}", r["remote"]))
        .iter()
        .map(|c| {
            let link = c["service"].as_str().unwrap().rsplit('/').next().unwrap();
            (
                link.to_owned(),
                c["way"].as_str().unwrap().to_owned(),
                c["forwarded"].as_u64().unwrap(),
                c["lost"].as_u64().unwrap(),
                c["undecodable"].as_u64().unwrap(),
            )
        })
        .collect()
}

/// The route of `link` among `routes` (of [`routes`]).
fn route(
    routes: &[(String, String, u64, u64, u64)],
    link: &str,
) -> (String, String, u64, u64, u64) {
    routes
        .iter()
        .find(|c| c.0 == link)
        .cloned()
        .unwrap_or_else(|| panic!("no {link} route in {routes:?}"))
}

#[test]
fn a_lockstep_run_across_the_bridge_gives_the_local_runs_indexes_bit_for_bit() {
    let prefix = unique_prefix("remote-lockstep");
    let _guard = KillOnDrop(prefix.clone());
    let hosts = Hosts::new("rls");
    let local_out = OutDir::new(&format!("{prefix}-local"));
    let remote_out = OutDir::new(&prefix);
    let serve_dir = remote_out.path().join("rig-box");
    // A gain changed and a limit tightened at 1 s: the changes cross to the rig box too.
    let args = [
        "--clock",
        "lockstep",
        "--duration",
        "3s",
        "--set",
        "k1=2.5@1s",
        "--set",
        "force_limit=20@1s",
    ];
    let (status, _, stderr) = run_with_limit(
        "monitor",
        monitor_run(&format!("{prefix}-local"), local_out.path(), &args),
        LIMIT,
    );
    assert!(status.success(), "{stderr}");
    let mut serve = hosts.serve(&serve_dir);
    let mut remote_args = args.to_vec();
    remote_args.extend(["--remote", &hosts.endpoint]);
    let cmd = hosts.on_monitor(&monitor_run(&prefix, remote_out.path(), &remote_args));
    let (status, _, stderr) = run_with_limit("monitor", cmd, LIMIT);
    assert!(status.success(), "{stderr}");
    wait_serve(&mut serve, Duration::from_secs(30));
    let (local, remote) = (report(local_out.path()), report(remote_out.path()));
    for index in ["iae_x1", "iae_x3", "eci", "aice_100ms", "aice_1ms"] {
        assert_eq!(
            local["metrics"][index].as_f64().unwrap().to_bits(),
            remote["metrics"][index].as_f64().unwrap().to_bits(),
            "{index}: local {} remote {}",
            local["metrics"][index],
            remote["metrics"][index]
        );
    }
    assert_eq!(local["ticks"], remote["ticks"]);
    // The same changes, applied at the same ticks (the plant's and the controller's events of
    // one tick arrive in either order, locally too).
    let sorted = |r: &serde_json::Value| {
        let mut v: Vec<String> = r["param_changes"]
            .as_array()
            .unwrap()
            .iter()
            .map(ToString::to_string)
            .collect();
        v.sort();
        v
    };
    assert_eq!(sorted(&local), sorted(&remote));
    let changes = remote["param_changes"].as_array().unwrap();
    assert_eq!(changes.len(), 2, "{changes:?}");
    assert!(changes.iter().all(|c| c["applied"] == true), "{changes:?}");
    for (link, n) in remote["dropped"].as_object().unwrap() {
        assert_eq!(
            n, 0,
            "{link} lost samples across the bridge: {}",
            remote["dropped"]
        );
    }
    let (rig, mon) = (routes(&remote, "rig"), routes(&remote, "monitor"));
    for (link, way, forwarded, lost, undecodable) in rig.iter().chain(&mon) {
        assert_eq!((*lost, *undecodable), (0, 0), "{link} {way}");
        assert!(
            *forwarded > 0 || link == "params",
            "{link} {way} moved nothing"
        );
    }
    // What left the rig box is what arrived: route by route.
    for (link, way, forwarded, ..) in &rig {
        let back = if way == "to-network" {
            "from-network"
        } else {
            "to-network"
        };
        let there = mon
            .iter()
            .find(|m| &m.0 == link && m.1 == back)
            .unwrap_or_else(|| panic!("no {link} {back} route on the monitor's side"));
        assert_eq!(
            *forwarded, there.2,
            "{link}: {way} {forwarded}, {back} {}",
            there.2
        );
    }
    // The timers that would compare the two hosts' clocks are left out.
    assert_eq!(
        remote["timing"]["monitor_lag"]["count"], 0,
        "{}",
        remote["timing"]
    );
}

/// Two hosts for one run: the rig box's `bridge serve` started, the monitor's output
/// directory made; every process of the run killed when dropped.
struct Stage {
    prefix: String,
    hosts: Hosts,
    out: OutDir,
    serve_dir: PathBuf,
    serve: Child,
    _guard: KillOnDrop,
}

impl Stage {
    fn new(test: &str, tag: &str) -> Self {
        let prefix = unique_prefix(test);
        let guard = KillOnDrop(prefix.clone());
        let hosts = Hosts::new(tag);
        let out = OutDir::new(&prefix);
        let serve_dir = out.path().join("rig-box");
        let serve = hosts.serve(&serve_dir);
        Self {
            prefix,
            hosts,
            out,
            serve_dir,
            serve,
            _guard: guard,
        }
    }

    /// `monitor run`'s options for a real-time run of `duration` against this rig box, and
    /// `extra`.
    fn args<'a>(&'a self, duration: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
        let mut args = vec!["--duration", duration, "--remote", &self.hosts.endpoint];
        args.extend(extra);
        args
    }
}

/// A 3 s real-time run across the two hosts, done: the monitor exited 0 and the rig box's
/// `bridge serve` after its one run.
struct ShortRun(Stage);

impl ShortRun {
    /// Runs it, with `extra` options.
    fn run(test: &str, tag: &str, extra: &[&str]) -> Self {
        let mut stage = Stage::new(test, tag);
        let args = stage.args("3s", extra);
        let cmd = stage
            .hosts
            .on_monitor(&monitor_run(&stage.prefix, stage.out.path(), &args));
        let (status, _, stderr) = run_with_limit("monitor", cmd, LIMIT);
        assert!(status.success(), "{stderr}");
        wait_serve(&mut stage.serve, Duration::from_secs(30));
        Self(stage)
    }
}

#[test]
fn a_real_time_run_across_the_bridge_counts_every_sample_that_crossed() {
    let ShortRun(run) = ShortRun::run("remote-rt", "rrt", &[]);
    let (out, serve_dir) = (&run.out, &run.serve_dir);
    let r = report(out.path());
    let plant = json_file(&served(serve_dir).join("plant.json"));
    assert_eq!(plant["ticks"], 3001, "the plant ran its 3 s at 1 kHz");
    let (rig, mon) = (routes(&r, "rig"), routes(&r, "monitor"));
    // The plant's own counts of what it sent; the rig box's bridge read each or counted it
    // lost; the monitor's bridge published each it was sent; the monitor received each or
    // counted it lost (its sequence numbers crossed unchanged).
    for (link, sent) in [
        (
            "measurement",
            plant["links"]["measurement"]["sent"].as_u64().unwrap(),
        ),
        ("truth", plant["links"]["truth"]["sent"].as_u64().unwrap()),
    ] {
        let (_, _, forwarded, lost, undecodable) = route(&rig, link);
        assert_eq!(forwarded + lost, sent, "{link}: the rig box's bridge");
        assert_eq!(undecodable, 0);
        // What left the rig box arrived, or the monitor's bridge counted it missing (real time
        // drops a sample the network cannot take within 1 ms rather than hold the rig box's
        // bridge: `bridge::net::congestion`); a drop after its last sample is counted by the
        // monitor's report below, from the plant's own counts.
        let arrived = route(&mon, link);
        assert!(arrived.2 <= forwarded, "{link}: {arrived:?} {forwarded}");
        assert!(arrived.2 + arrived.3 <= sent, "{link}: {arrived:?} {sent}");
        let received = r["samples"][link]
            .as_u64()
            .unwrap_or_else(|| panic!("{}", r["samples"]));
        let at_monitor = r["dropped"][format!("{link}@monitor")].as_u64().unwrap();
        // None silent. (The report's count of what came after the monitor's last sample is
        // the plant's last number minus the monitor's, which counts the ticks a stall skipped
        // there as lost too: a run beside stress-ng, whose network dropped hundreds, counted
        // 2388 of 2386.)
        assert!(received + at_monitor >= sent, "{link}: the monitor's count");
    }
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(
        md.contains("- remote: the plant and the controller ran on the rig box"),
        "{md}"
    );
    assert!(md.contains("network round trip"), "{md}");
}

/// A 60 s real-time run across the two hosts, under way: its rig box's `bridge serve`, its
/// monitor in the background; every process killed when dropped.
struct LongRun {
    stage: Stage,
    monitor: Child,
}

impl std::ops::Deref for LongRun {
    type Target = Stage;
    fn deref(&self) -> &Stage {
        &self.stage
    }
}

impl std::ops::DerefMut for LongRun {
    fn deref_mut(&mut self) -> &mut Stage {
        &mut self.stage
    }
}

impl LongRun {
    /// Starts it, with `extra` options, and waits until it records.
    fn start(test: &str, tag: &str, extra: &[&str]) -> Self {
        let stage = Stage::new(test, tag);
        let args = stage.args("60s", extra);
        let monitor = spawn_monitor(&stage.hosts, &stage.prefix, stage.out.path(), &args);
        wait_until_running(stage.out.path());
        Self { stage, monitor }
    }

    /// Waits for the monitor: its exit status and stderr.
    fn monitor_ends(&mut self) -> (std::process::ExitStatus, String) {
        let status = wait_child(&mut self.monitor, LIMIT);
        (status, stderr_of(self.out.path()))
    }

    /// Asserts what the rig box's plant says of its end: stopped as on SIGTERM (at its next
    /// tick), zero force, the rig in its safe stop.
    fn assert_plant_stopped_safely(&self) {
        let plant = json_file(&served(&self.serve_dir).join("plant.json"));
        assert_eq!(plant["end"], "interrupted", "{plant}");
        assert_eq!(plant["safe_stopped"], true, "{plant}");
    }

    /// The rig box's log.
    fn serve_log(&self) -> String {
        std::fs::read_to_string(self.serve_dir.join("serve.log")).unwrap_or_default()
    }

    /// Cuts the network between the two hosts: the monitor's veth end set down (nothing more
    /// crosses, nobody is told: each end finds out when the link's lease runs out), or on
    /// loopback, which cannot be cut, the monitor's end of it killed (`bridge attach`).
    fn cut_the_network(&self) {
        match &self.hosts.netns {
            Some((_, monitor_ns)) => {
                let ok = Command::new("ip")
                    .args([
                        "-n",
                        monitor_ns,
                        "link",
                        "set",
                        &self.hosts.monitor_dev,
                        "down",
                    ])
                    .status()
                    .unwrap();
                assert!(ok.success());
            }
            None => {
                for (pid, cmd) in hil_tests::pids_with_arg(&self.prefix) {
                    if cmd.contains("bridge attach") {
                        kill9(pid);
                    }
                }
            }
        }
    }
}

#[test]
fn killing_the_rig_box_bridge_stops_the_plant_safely_and_the_monitor_names_the_lost_link() {
    let mut run = LongRun::start("remote-kill", "rkl", &[]);
    kill9(run.serve.id());
    let _ = run.serve.wait();
    let (status, stderr) = run.monitor_ends();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("lost the link to the rig box"), "{stderr}");
    // The plant's parent-death signal stopped it.
    run.assert_plant_stopped_safely();
    assert_the_recording_reads_back(&run);
}

#[test]
fn killing_the_rig_box_bridge_with_the_controller_on_the_workstation_zeroes_the_force() {
    let mut run = LongRun::start("remote-split2-kill", "rsk", &CONTROLLER_HERE);
    kill9(run.serve.id());
    let _ = run.serve.wait();
    let (status, stderr) = run.monitor_ends();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("lost the link to the rig box"), "{stderr}");
    // The killed bridge published the plant's commands: the plant finds that process gone at
    // its next tick (`controller_lost`), or its parent-death signal stops it first; either
    // way the force is zero and the rig in its safe stop.
    let plant = json_file(&served(&run.serve_dir).join("plant.json"));
    assert_eq!(plant["safe_stopped"], true, "{plant}");
    let lost = plant["trip"]["rule"] == "controller_lost";
    assert!(lost || plant["end"] == "interrupted", "{plant}");
    assert_the_recording_reads_back(&run);
}

/// `monitor analyze` reads what was recorded before the link was lost, and the report says
/// the link was lost.
fn assert_the_recording_reads_back(run: &LongRun) {
    // What was recorded before the loss reads back.
    let mcap = run.out.path().join("run.mcap");
    let analyze = hil_tests::monitor_cmd(&["analyze".as_ref(), mcap.as_os_str()]);
    let (status, _, stderr) = run_with_limit("monitor", analyze, LIMIT);
    assert!(status.success(), "{stderr}");
    let r = report(run.out.path());
    let failure = r["remote"]["failure"].as_str().unwrap_or_default();
    assert!(failure.contains("lost the link"), "{}", r["remote"]);
}

#[test]
fn a_lost_network_stops_the_run_on_the_rig_box_and_the_monitor_names_the_lost_link() {
    let mut run = LongRun::start("remote-lost-net", "rln", &[]);
    run.cut_the_network();
    let (status, stderr) = run.monitor_ends();
    assert_eq!(status.code(), Some(1), "{stderr}");
    if run.hosts.netns.is_some() {
        assert!(stderr.contains("lost the link to the rig box"), "{stderr}");
    }
    wait_serve(&mut run.serve, Duration::from_secs(60));
    run.assert_plant_stopped_safely();
    let log = run.serve_log();
    assert!(log.contains("the monitor's link was lost"), "{log}");
}

#[test]
fn a_second_monitor_is_refused_while_a_run_is_under_way_and_ctrl_c_ends_the_first_cleanly() {
    let mut run = LongRun::start("remote-busy", "rbz", &[]);
    let second = format!("{}-second", run.prefix);
    let second_out = OutDir::new(&second);
    let args = ["--duration", "60s", "--remote", &run.hosts.endpoint];
    let cmd = run
        .hosts
        .on_monitor(&monitor_run(&second, second_out.path(), &args));
    let (status, _, stderr) = run_with_limit("monitor", cmd, LIMIT);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("busy"), "{stderr}");
    // Ctrl-C on the first: the rig box stops its plant, hands back the files, and the run
    // ends as an interrupted local run does.
    signal(hil_tests::pid_of(&run.prefix, "monitor run"), "INT");
    let (status, stderr) = run.monitor_ends();
    assert_eq!(status.code(), Some(130), "{stderr}");
    wait_serve(&mut run.serve, Duration::from_secs(30));
    let plant = json_file(&run.out.path().join("plant.json"));
    assert_eq!(plant["end"], "interrupted", "{plant}");
    assert_eq!(plant["safe_stopped"], true, "{plant}");
    let r = report(run.out.path());
    let why = &r["remote"]["stopped_because"];
    assert_eq!(why, "the monitor asked to stop", "{}", r["remote"]);
}

/// The options of a run whose controller is on the monitor's host. Each measurement and its
/// command cross the network, so the loop's answers come later than on one host, and later
/// still on a loaded machine: what is asserted is the counting, not the control, which the
/// allowances keep from failing the run (a watchdog trip, a fall and its trip: timing;
/// `monitor_run` allows a fall).
const CONTROLLER_HERE: [&str; 6] = [
    "--controller-on",
    "workstation",
    "--allow-trip",
    "watchdog",
    "--allow-trip",
    "fallen",
];

#[test]
fn a_real_time_run_with_the_controller_on_the_workstation_counts_the_loop_across_the_network() {
    let ShortRun(run) = ShortRun::run("remote-split2", "rs2", &CONTROLLER_HERE);
    let (out, serve_dir) = (&run.out, &run.serve_dir);
    let rig_dir = served(serve_dir);
    let log = std::fs::read_to_string(serve_dir.join("serve.log")).unwrap();
    assert!(log.contains("the controller on the workstation"), "{log}");
    // The rig box ran the plant alone; the controller ran here, beside the monitor.
    assert!(!rig_dir.join("controller.json").exists());
    let plant = json_file(&rig_dir.join("plant.json"));
    let controller = json_file(&out.path().join("controller.json"));
    let r = report(out.path());
    let (rig, mon) = (routes(&r, "rig"), routes(&r, "monitor"));
    // The telemetry stays on the workstation.
    assert!(
        rig.iter().chain(&mon).all(|c| c.0 != "telemetry"),
        "{rig:?} {mon:?}"
    );
    let sent =
        |stats: &serde_json::Value, link: &str| stats["links"][link]["sent"].as_u64().unwrap();
    // The measurements out and the commands back, each counted at every hop: the sender's own
    // count; its side's bridge read each or counted it lost; the far bridge published each
    // that arrived or counted it missing; the receiver took each or counted it lost.
    for (link, from, to, sender) in [
        ("measurement", &rig, &mon, sent(&plant, "measurement")),
        ("command", &mon, &rig, sent(&controller, "command")),
    ] {
        let (_, way, forwarded, lost, undecodable) = route(from, link);
        assert_eq!(way, "to-network", "{link}");
        assert_eq!(
            forwarded + lost,
            sender,
            "{link}: the sending side's bridge"
        );
        assert_eq!(undecodable, 0);
        let (_, way, arrived, missing, undecodable) = route(to, link);
        assert_eq!(way, "from-network", "{link}");
        assert_eq!(undecodable, 0);
        assert!(
            arrived <= forwarded,
            "{link}: {arrived} arrived of {forwarded}"
        );
        assert!(
            arrived + missing <= sender,
            "{link}: {arrived} + {missing} of {sender}"
        );
    }
    // The plant took every command the rig box's bridge published, or counted it lost.
    let command_arrived = route(&rig, "command").2;
    let taken = &plant["links"]["command"];
    assert!(
        taken["received"].as_u64().unwrap() + taken["lost"].as_u64().unwrap() >= command_arrived,
        "{taken} of {command_arrived}"
    );
    // The round trip taken apart on the host that owns each end: the plant's late release
    // and network, the controller's compute; wake and delivery would compare the two clocks.
    let timing = &r["timing"];
    for (timer, measured) in [
        ("network", true),
        ("compute", true),
        ("wake", false),
        ("delivery", false),
    ] {
        let n = timing[timer]["count"].as_u64().unwrap();
        assert_eq!(n > 0, measured, "{timer}: {n} values in {timing}");
    }
    assert_eq!(timing["network"]["count"], timing["round_trip"]["count"]);
    assert_eq!(timing["monitor_lag"]["count"], 0);
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(md.contains("the controller and the monitor on"), "{md}");
    let segments = md
        .split("| round trip, segment [us] |")
        .nth(1)
        .unwrap_or_else(|| panic!("no segments table: {md}"));
    let segments = segments.split("\n\n").next().unwrap();
    assert!(segments.contains("| network |"), "{segments}");
    assert!(!segments.contains("| wake |"), "{segments}");
    assert!(!segments.contains("| delivery |"), "{segments}");
}

#[test]
fn a_cut_network_with_the_controller_on_the_workstation_zeroes_the_force_on_the_rig_box() {
    let mut run = LongRun::start("remote-split2-cut", "rsc", &CONTROLLER_HERE);
    run.cut_the_network();
    let (status, stderr) = run.monitor_ends();
    assert_eq!(status.code(), Some(1), "{stderr}");
    wait_serve(&mut run.serve, Duration::from_secs(60));
    let plant = json_file(&served(&run.serve_dir).join("plant.json"));
    // The commands stopped coming: the plant's own rules zeroed the force. A cut cable is
    // found by the watchdog first (100 ms without a fresh command, against the link's 1 s
    // lease); a killed monitor's bridge closes its connection, and the rig box then closes the
    // commands' publisher, which the plant takes for a lost controller at its next tick.
    let rule = plant["trip"]["rule"]
        .as_str()
        .unwrap_or_else(|| panic!("no trip: {plant}"));
    let expected: &[&str] = if run.hosts.netns.is_some() {
        &["watchdog"]
    } else {
        &["watchdog", "controller_lost"]
    };
    assert!(expected.contains(&rule), "{rule}: {plant}");
    assert_eq!(plant["safe_stopped"], true, "{plant}");
    let log = run.serve_log();
    assert!(log.contains("the monitor's link was lost"), "{log}");
    if run.hosts.netns.is_some() {
        assert!(stderr.contains("lost the link to the rig box"), "{stderr}");
    }
}

/// A viewer on the workstation sets a gain and a limit, with the controller on either host:
/// the gain reaches the controller and the limit the plant on the rig box, each applied at
/// its tick and recorded. Ignored by the plain test command: the viewer is Foxglove's npm
/// client, which `.ci/run` installs (`npm ci --prefix scripts/readers`) before it runs the
/// ignored tests.
#[test]
#[ignore = "needs scripts/readers/node_modules (npm ci --prefix scripts/readers); .ci/run runs it"]
fn a_live_viewer_s_changes_reach_the_controller_and_the_plant_across_the_hosts() {
    for (tag, extra) in [("rlv1", &[][..]), ("rlv2", &CONTROLLER_HERE[..])] {
        let mut stage = Stage::new("remote-live", tag);
        let mut args = stage.args("5s", extra);
        args.extend(["--live", "127.0.0.1:0", "--live-wait", "120s"]);
        let cmd = monitor_run(&stage.prefix, stage.out.path(), &args);
        let (mut monitor, addr) = spawn_serving(stage.hosts.on_monitor(&cmd));
        assert!(
            addr.contains("token="),
            "{addr}: the URL that may set parameters"
        );
        let mut viewer = live_client();
        viewer
            .arg(format!("ws://{addr}"))
            .arg(stage.out.path().join("client.json"))
            .args(["--set", "k1=2.5", "--set", "force_limit=20"]);
        let o = stage
            .hosts
            .on_monitor(&viewer)
            .output()
            .expect("node starts");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let status = wait_child(&mut monitor, LIMIT);
        assert!(status.success(), "{tag}: the monitor {status}");
        wait_serve(&mut stage.serve, Duration::from_secs(30));
        let r = report(stage.out.path());
        let changes = r["param_changes"].as_array().unwrap();
        for (name, by) in [("k1", "controller"), ("force_limit", "plant")] {
            assert!(
                changes.iter().any(|c| c["name"] == name
                    && c["by"] == by
                    && c["new"].as_f64() == Some(if name == "k1" { 2.5 } else { 20.0 })
                    && c["applied"] == true),
                "{tag}: {name} by the {by}: {changes:?}"
            );
        }
        let log = std::fs::read_to_string(served(&stage.serve_dir).join("plant.log")).unwrap();
        assert!(
            log.contains("applied force_limit 30.0 -> 20.0"),
            "{tag}: {log}"
        );
    }
}

fn wait_child(c: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let t = std::time::Instant::now();
    while t.elapsed() < limit {
        if let Some(s) = c.try_wait().unwrap() {
            return s;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = c.kill();
    panic!("the monitor did not end within {limit:?}");
}

/// `monitor run` on the monitor's host, in the background, its stderr into `monitor.err`
/// beside `out` (read by [`stderr_of`]).
fn spawn_monitor(hosts: &Hosts, prefix: &str, out: &Path, args: &[&str]) -> Child {
    let err = std::fs::File::create(out.with_extension("err")).unwrap();
    hosts
        .on_monitor(&monitor_run(prefix, out, args))
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .expect("starting the monitor")
}

fn stderr_of(out: &Path) -> String {
    std::fs::read_to_string(out.with_extension("err")).unwrap_or_default()
}
