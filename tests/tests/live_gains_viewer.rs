//! A gain set by a viewer mid-run: a WebSocket client of our own (tokio-tungstenite) opens the
//! live view of a real-time run with the run's token, reads the parameters, sets `k1` once the
//! run is going, and is told the tick it applies before. The change is then in `run.mcap` as the
//! controller's applied event at that tick (`monitor analyze` of the file lists it), `monitor
//! replay` reproduces every force bit for bit with it, and without it (`--ignore-changes`) the
//! forces part exactly at that tick's measurement: the change took effect from the named tick.
//! A viewer without the token is refused.

use futures_util::{SinkExt, StreamExt};
use hil_tests::{KillOnDrop, OutDir, monitor_cmd, monitor_run, unique_prefix, wait_no_children};
use record::{Record, RunFile};
use std::io::{BufRead, BufReader};
use std::process::Stdio;
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(url: &str) -> Ws {
    let mut req = url.into_client_request().unwrap();
    req.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_static("foxglove.sdk.v1"),
    );
    tokio_tungstenite::connect_async(req).await.unwrap().0
}

/// The next JSON message with `op` (binary data messages skipped).
async fn next_op(ws: &mut Ws, op: &str) -> serde_json::Value {
    loop {
        let m = ws
            .next()
            .await
            .expect("the server sends")
            .expect("a message");
        if let Ok(t) = m.to_text() {
            let v: serde_json::Value = serde_json::from_str(t).unwrap();
            if v["op"] == op {
                return v;
            }
        }
    }
}

async fn send(ws: &mut Ws, v: &serde_json::Value) {
    ws.send(Message::text(v.to_string())).await.unwrap();
}

/// Sets k1 to 2.5 through `url` once a second of the run has gone by; the tick the monitor
/// says it applies before, and what a viewer without the token was told.
async fn steer(url: &str, watch_only: &str) -> (u64, String) {
    let mut ws = connect(url).await;
    next_op(&mut ws, "advertise").await;
    send(
        &mut ws,
        &serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 103}]}),
    )
    .await;
    send(
        &mut ws,
        &serde_json::json!({"op": "getParameters", "parameterNames": [], "id": "all"}),
    )
    .await;
    let values = next_op(&mut ws, "parameterValues").await;
    let k1 = values["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "k1")
        .unwrap_or_else(|| panic!("k1 among the parameters: {values}"));
    assert_eq!(k1["value"].as_f64(), Some(2.0), "Table 1's k1");
    // The status channel's first message comes a second into the run.
    loop {
        let m = ws.next().await.unwrap().unwrap();
        if m.is_binary() {
            break;
        }
    }
    let set = serde_json::json!({"op": "setParameters", "id": "k",
        "parameters": [{"name": "k1", "value": 2.5, "type": "float64"}]});
    let mut watcher = connect(watch_only).await;
    send(&mut watcher, &set).await;
    let refused = next_op(&mut watcher, "status").await["message"]
        .as_str()
        .unwrap()
        .to_owned();
    send(&mut ws, &set).await;
    let status = next_op(&mut ws, "status").await;
    let text = status["message"].as_str().unwrap();
    let tick = text
        .split("applies before tick ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("the tick in: {status}"));
    // The rest until the run ends and the server closes.
    while let Some(Ok(_)) = ws.next().await {}
    (tick, refused)
}

#[test]
fn a_gain_set_by_a_viewer_mid_run_applies_from_the_tick_it_names_is_recorded_and_replays() {
    let prefix = unique_prefix("live-gain");
    let _cleanup = KillOnDrop(prefix.clone());
    let out = OutDir::new(&prefix);
    let mut monitor = monitor_run(
        &prefix,
        out.path(),
        &[
            "--case",
            "1",
            "--duration",
            "4s",
            "--live",
            "127.0.0.1:0",
            "--live-wait",
            "120s",
            // The machine's timing, not the change, may trip these on a loaded VM.
            "--allow-trip",
            "watchdog,link_lost",
        ],
    )
    .stdout(Stdio::null())
    .spawn()
    .expect("monitor starts");
    let mut lines = BufReader::new(monitor.stderr.take().unwrap()).lines();
    let (url, watch_only) = loop {
        let line = lines.next().expect("the live view's line").unwrap();
        if let Some(rest) = line.split("live view at ").nth(1) {
            let url = rest.split_whitespace().next().unwrap().to_owned();
            let bare = url.split("/?token=").next().unwrap().to_owned();
            break (url, bare);
        }
    };
    std::thread::spawn(move || for _ in lines {});
    assert!(url.contains("/?token="), "{url}");
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (tick, refused) = rt.block_on(steer(&url, &watch_only));
    assert!(refused.contains("token"), "{refused}");
    let status = monitor.wait().unwrap();
    assert!(status.success(), "monitor run: {status}");

    // In the file: the controller's applied change at that tick, as analyze reads it.
    let file = out.path().join("run.mcap");
    let o = monitor_cmd(&["analyze", "--json"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let changes = report["param_changes"].as_array().expect("param_changes");
    let applied: Vec<_> = changes
        .iter()
        .filter(|c| c["name"] == "k1" && c["applied"] == true)
        .collect();
    assert_eq!(applied.len(), 1, "{changes:?}");
    assert_eq!(applied[0]["tick"].as_u64(), Some(tick), "{changes:?}");
    assert_eq!(applied[0]["new"].as_f64(), Some(2.5));
    assert_eq!(applied[0]["old"].as_f64(), Some(2.0));

    // Replayed with it: every force bit for bit.
    let o = monitor_cmd(&["replay", "--json"])
        .arg(&file)
        .output()
        .unwrap();
    let replay: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(replay["reproduced"], true, "{replay}");
    assert_eq!(replay["gain_changes"], 1, "{replay}");
    // Without it: the same forces up to the measurement of the named tick, another from there
    // (the first measurement at or after the tick that a recorded command answers: on a loaded
    // machine the controller may skip a stale measurement, and replay feeds only the answered).
    let tick_ns = 1_000_000;
    let records = RunFile::open(&file).unwrap().read_all().unwrap();
    let answered: std::collections::BTreeSet<u64> = records
        .iter()
        .filter_map(|r| match r {
            Record::Command(c, _) => Some(c.answers_seq),
            _ => None,
        })
        .collect();
    let at = records
        .iter()
        .filter_map(|r| match r {
            Record::Measurement(m, _) if m.t_ns >= tick * tick_ns && answered.contains(&m.seq) => {
                Some(m.seq)
            }
            _ => None,
        })
        .min()
        .expect("an answered measurement at or after the tick");
    let o = monitor_cmd(&["replay", "--json", "--ignore-changes"])
        .arg(&file)
        .output()
        .unwrap();
    let without: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(without["reproduced"], false, "{without}");
    assert_eq!(
        without["first_divergence"]["seq"].as_u64(),
        Some(at),
        "{without}"
    );
    assert!(wait_no_children(&prefix, Duration::from_secs(60)).is_some());
}
