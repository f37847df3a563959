//! The live view (`monitor run --live`) seen by a viewer we did not write: Foxglove's npm
//! `@foxglove/ws-protocol` client (`scripts/readers/live-client.mjs`, over `ws`, asking for the
//! `foxglove.sdk.v1` subprotocol) subscribes to every channel of a lockstep run and receives, for
//! every message it got, exactly the bytes and the log time that `run.mcap` holds for the same
//! link and sequence number.
//!
//! The client is not part of a fresh clone, so the test is `#[ignore]`d: `.ci/run` installs it
//! (`npm ci --prefix scripts/readers`) and runs it with `cargo test -p hil-tests --test
//! live_view -- --ignored`, where a missing client fails the test with what to install.

use base64::Engine as _;
use hil_tests::{
    KillOnDrop, OutDir, live_client as client, monitor_run, spawn_serving, unique_prefix,
    wait_no_children,
};
use record::{Item, Record, Topic};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

/// Starts `monitor run` with `args` and `--live 127.0.0.1:0`; the child and the address the
/// monitor said it serves.
fn start_live(prefix: &str, out: &Path, args: &[&str]) -> (std::process::Child, String) {
    let mut all = args.to_vec();
    all.extend(["--live", "127.0.0.1:0", "--live-wait", "120s"]);
    spawn_serving(monitor_run(prefix, out, &all))
}

/// Runs the npm client against `addr` until the server closes; what it received.
fn watch(addr: &str, out: &Path) -> serde_json::Value {
    let got_path = out.join("client.json");
    let o = client()
        .arg(format!("ws://{addr}"))
        .arg(&got_path)
        .output()
        .expect("node starts");
    assert!(
        o.status.success(),
        "the client failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&std::fs::read(&got_path).expect("the client's file")).unwrap()
}

/// What names one message of a link: its topic, its sender (events: each sender numbers its
/// own) and its sequence number.
type Key = (String, u32, u64);

fn key(topic: &str, r: &Record) -> Key {
    let sender = match r {
        Record::Event(e, _) => e.code,
        _ => 0,
    };
    (topic.to_owned(), sender, r.seq())
}

/// Every message of `run.mcap` on a link, by [`Key`]: its log time and bytes.
fn recorded(out: &Path) -> BTreeMap<Key, (u64, Vec<u8>)> {
    let mut topics = BTreeMap::new();
    let mut found = BTreeMap::new();
    record::scan(&out.join("run.mcap"), |item| match item {
        Item::Channel(c) => {
            topics.insert(c.id, c.topic.clone());
        }
        Item::Message {
            channel,
            log_time,
            data,
            ..
        } => {
            let topic = topics[&channel].clone();
            if let Some(t) = Topic::from_name(&topic) {
                let r = Record::decode(t, log_time, data).expect("our file decodes");
                found.insert(key(&topic, &r), (log_time, data.to_vec()));
            }
        }
        _ => {}
    })
    .expect("run.mcap scans");
    found
}

/// Every message of a link the viewer received, decoded: its key, log time and bytes.
fn received_links(got: &serde_json::Value) -> Vec<(Key, u64, Vec<u8>)> {
    let b64 = base64::engine::general_purpose::STANDARD;
    got["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|m| {
            let topic = m["topic"].as_str().unwrap();
            let t = Topic::from_name(topic)?;
            let bytes = b64.decode(m["data"].as_str().unwrap()).unwrap();
            let log_time: u64 = m["logTime"].as_str().unwrap().parse().unwrap();
            let r = Record::decode(t, log_time, &bytes).expect("what the viewer got decodes");
            Some((key(topic, &r), log_time, bytes))
        })
        .collect()
}

/// The server advertised every link with the file's schema name, text and encoding.
fn every_link_advertised(got: &serde_json::Value) {
    let advertised: Vec<&str> = got["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["topic"].as_str().unwrap())
        .collect();
    for t in Topic::ALL {
        assert!(
            advertised.contains(&t.name()),
            "{} not advertised",
            t.name()
        );
        let ch = got["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == t.name())
            .unwrap();
        assert_eq!(ch["schemaName"], t.schema_name());
        assert_eq!(ch["encoding"], "cdr");
        assert_eq!(ch["schema"], t.schema_text());
    }
}

#[test]
#[ignore = "needs Foxglove's npm client: npm ci --prefix scripts/readers (.ci/run does)"]
fn foxglove_s_own_client_receives_the_bytes_run_mcap_holds_for_every_link_of_a_lockstep_run() {
    let prefix = unique_prefix("live-npm");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let (mut monitor, addr) = start_live(
        &prefix,
        out.path(),
        &["--clock", "lockstep", "--duration", "3s", "--case", "1"],
    );
    let got = watch(&addr, out.path());
    let status = monitor.wait().expect("the monitor ends");
    assert!(status.success(), "monitor run --live: {status}");

    // The server said who it is, advertised every link with the file's schema names, and the
    // client asked for the subprotocol the SDK names.
    assert!(
        got["serverInfo"]["name"]
            .as_str()
            .unwrap()
            .contains(&prefix)
    );
    every_link_advertised(&got);

    let file = recorded(out.path());
    let mut per_topic: BTreeMap<String, u64> = BTreeMap::new();
    for (k, log_time, bytes) in received_links(&got) {
        let (file_time, file_bytes) = file
            .get(&k)
            .unwrap_or_else(|| panic!("{k:?}: served but not in run.mcap"));
        assert_eq!(&bytes, file_bytes, "{k:?}: other bytes than run.mcap's");
        assert_eq!(log_time, *file_time, "{k:?}: another log time");
        *per_topic.entry(k.0).or_default() += 1;
    }
    // A lockstep run waits for the server (nothing is lost before a viewer's queue), and a
    // viewer that reads keeps up: every sample of every link arrived.
    let report = hil_tests::report(out.path());
    let viewers = report["live"]["viewers"].as_array().expect("live.viewers");
    assert_eq!(viewers.len(), 1, "{viewers:?}");
    let dropped = viewers[0]["dropped"].as_u64().unwrap();
    for t in [
        Topic::Measurement,
        Topic::Truth,
        Topic::Command,
        Topic::Telemetry,
    ] {
        let n = per_topic.get(t.name()).copied().unwrap_or(0);
        let in_file = file.keys().filter(|(topic, ..)| topic == t.name()).count() as u64;
        assert!(
            n + dropped >= in_file && n > 0,
            "{}: {n} received, {in_file} in run.mcap, {dropped} dropped for the viewer",
            t.name()
        );
    }
    // The events came as foxglove.Log messages too, and the verdict as a status at the end.
    assert!(
        got["messages"]
            .as_array()
            .unwrap()
            .iter()
            .any(|m| m["topic"] == "/log")
    );
    let last = got["statuses"]
        .as_array()
        .unwrap()
        .last()
        .expect("a status");
    assert!(
        last["message"].as_str().unwrap().contains("run ended"),
        "{last}"
    );
    assert!(wait_no_children(&prefix, LIMIT).is_some());
}

#[test]
#[ignore = "needs Foxglove's npm client: npm ci --prefix scripts/readers (.ci/run does)"]
fn a_recorded_run_streamed_by_replay_live_reaches_foxglove_s_client_byte_for_byte() {
    let prefix = unique_prefix("live-replay");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let o = monitor_run(
        &prefix,
        out.path(),
        &["--clock", "lockstep", "--duration", "1s"],
    )
    .output()
    .expect("monitor runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut cmd = hil_tests::monitor_cmd(&["replay", "--live", "127.0.0.1:0", "--speed", "50"]);
    cmd.arg(out.path().join("run.mcap"))
        .args(["--live-wait", "120s"]);
    let (mut monitor, addr) = spawn_serving(cmd);
    let got = watch(&addr, out.path());
    assert!(monitor.wait().expect("the monitor ends").success());
    every_link_advertised(&got);
    let file = recorded(out.path());
    let mut seen = 0usize;
    for (k, log_time, bytes) in received_links(&got) {
        assert_eq!(file.get(&k), Some(&(log_time, bytes)), "{k:?}");
        seen += 1;
    }
    // Streaming waits for the server, and a viewer that reads misses nothing here: the whole
    // file arrived.
    assert_eq!(seen, file.len(), "messages of the links streamed");
}
