//! The server against real WebSocket clients (tokio-tungstenite): a viewer that stops reading
//! misses messages, each counted under its address, while a viewer that reads gets every one it
//! was not counted as missing; a client that does not speak the Foxglove protocol is refused.
//! Counts, not times: the assertions hold on a loaded machine.

use futures_util::{SinkExt, StreamExt};
use pendulum_live::{Options, Server};
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(addr: std::net::SocketAddr, subprotocol: &str) -> Result<Ws, String> {
    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_str(subprotocol).unwrap(),
    );
    tokio_tungstenite::connect_async(req)
        .await
        .map(|(ws, _)| ws)
        .map_err(|e| e.to_string())
}

/// Reads the serverInfo and the advertise, subscribes to channel 1 as subscription 7.
async fn subscribe(ws: &mut Ws) {
    for op in ["serverInfo", "advertise"] {
        let m = ws.next().await.unwrap().unwrap();
        let v: serde_json::Value = serde_json::from_str(m.to_text().unwrap()).unwrap();
        assert_eq!(v["op"], op);
    }
    ws.send(Message::text(
        r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":1}]}"#,
    ))
    .await
    .unwrap();
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

#[test]
fn a_viewer_that_stops_reading_misses_messages_counted_under_its_name_and_the_other_gets_the_rest()
{
    const N: u64 = 4000;
    let mut opts = Options::new("127.0.0.1:0".parse().unwrap());
    opts.client_queue = 64;
    // The loop's side waits for the server, so every message reaches the fan-out.
    opts.lossless = true;
    let mut server = Server::start(&opts).unwrap();
    let addr = server.local_addr();
    let rt = runtime();
    let mut reader = rt.block_on(connect(addr, "foxglove.sdk.v1")).unwrap();
    let mut stalled = rt.block_on(connect(addr, "foxglove.websocket.v1")).unwrap();
    rt.block_on(subscribe(&mut reader));
    rt.block_on(subscribe(&mut stalled));
    while !server.watched(1) || server.stats().clients.len() < 2 {
        std::thread::sleep(Duration::from_millis(5));
    }
    // Both subscribed (the counts say two): wait until the second subscription is in too.
    std::thread::sleep(Duration::from_millis(100));
    let counting = rt.spawn(async move {
        let mut got = 0u64;
        while let Some(Ok(m)) = reader.next().await {
            if let Message::Binary(b) = m {
                assert_eq!(b[0], 1, "messageData");
                assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
                assert_eq!(b.len(), 1 + 4 + 8 + 16 * 1024);
                got += 1;
            }
        }
        got
    });
    for i in 0..N {
        server.publish(1, i, vec![0xab; 16 * 1024]);
    }
    let stats = server.stop();
    let got = rt.block_on(counting).unwrap();
    drop(stalled);
    assert_eq!(stats.clients.len(), 2, "{stats:?}");
    assert_eq!(stats.hub_dropped, 0);
    let (r, s) = (&stats.clients[0], &stats.clients[1]);
    // Everything is accounted for, per viewer: the 2 greeting messages and N data messages
    // were either queued for it or counted as missed.
    assert_eq!(r.sent + r.dropped, N + 2, "{r:?}");
    assert_eq!(s.sent + s.dropped, N + 2, "{s:?}");
    // 64 MB for a viewer that never reads: its socket and its queue of 64 fill, the rest is
    // missed and counted.
    assert!(s.dropped > 0, "{s:?}");
    // The reader got what was queued for it, every data message but the ones counted missed.
    assert_eq!(got, r.sent - 2, "{r:?}");
}

#[test]
fn a_client_that_does_not_ask_for_the_foxglove_subprotocol_is_refused_and_counted() {
    let server = Server::start(&Options::new("127.0.0.1:0".parse().unwrap())).unwrap();
    let addr = server.local_addr();
    let rt = runtime();
    let e = rt
        .block_on(connect(addr, "chat"))
        .expect_err("a plain WebSocket client is refused");
    assert!(e.contains("400"), "{e}");
    // The refusal is counted once the server's task has seen it.
    for _ in 0..500 {
        if server.stats().refused == 1 {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(server.stats().refused, 1);
    assert!(server.stats().clients.is_empty());
}

#[test]
fn a_port_in_use_is_an_error_that_names_the_address() {
    let first = Server::start(&Options::new("127.0.0.1:0".parse().unwrap())).unwrap();
    let taken = first.local_addr();
    let Err(e) = Server::start(&Options::new(taken)) else {
        panic!("a second server on {taken} started");
    };
    assert!(format!("{e:#}").contains(&taken.to_string()), "{e:#}");
}

/// Reads until a message with `op` arrives; it.
async fn next_op(ws: &mut Ws, op: &str) -> serde_json::Value {
    loop {
        let m = ws.next().await.unwrap().unwrap();
        if let Ok(t) = m.to_text() {
            let v: serde_json::Value = serde_json::from_str(t).unwrap();
            if v["op"] == op {
                return v;
            }
        }
    }
}

#[test]
fn only_a_viewer_with_the_run_s_token_may_set_parameters() {
    let mut opts = Options::new("127.0.0.1:0".parse().unwrap());
    opts.token = Some("0123abcd".to_owned());
    let server = Server::start(&opts).unwrap();
    assert!(
        server.url().ends_with("/?token=0123abcd"),
        "{}",
        server.url()
    );
    let addr = server.local_addr();
    let rt = runtime();
    let set = r#"{"op":"setParameters","parameters":[{"name":"k1","value":2.5,"type":"float64"}],"id":"x"}"#;
    // Without the token: refused, with a status that says why.
    let mut watcher = rt.block_on(connect(addr, "foxglove.sdk.v1")).unwrap();
    rt.block_on(watcher.send(Message::text(set))).unwrap();
    let status = rt.block_on(next_op(&mut watcher, "status"));
    assert!(
        status["message"].as_str().unwrap().contains("token"),
        "{status}"
    );
    assert!(server.take_requests().is_empty());
    // With a wrong one: the same.
    let mut req = format!("ws://{addr}/?token=0123abce")
        .into_client_request()
        .unwrap();
    req.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_static("foxglove.sdk.v1"),
    );
    let (mut wrong, _) = rt.block_on(tokio_tungstenite::connect_async(req)).unwrap();
    rt.block_on(wrong.send(Message::text(set))).unwrap();
    rt.block_on(next_op(&mut wrong, "status"));
    assert!(server.take_requests().is_empty());
    // With the token: the change goes to the loop.
    let mut req = server.url().into_client_request().unwrap();
    req.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_static("foxglove.sdk.v1"),
    );
    let (mut steer, _) = rt.block_on(tokio_tungstenite::connect_async(req)).unwrap();
    rt.block_on(steer.send(Message::text(set))).unwrap();
    let mut taken = Vec::new();
    for _ in 0..500 {
        taken.extend(server.take_requests());
        if !taken.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(taken.len(), 1, "{taken:?}");
    assert_eq!(taken[0].name, "k1");
    assert_eq!(taken[0].value.to_bits(), 2.5f64.to_bits());
    assert_eq!(taken[0].id.as_deref(), Some("x"));
}

#[test]
fn a_page_from_another_site_is_refused() {
    let server = Server::start(&Options::new("127.0.0.1:0".parse().unwrap())).unwrap();
    let mut req = format!("ws://{}", server.local_addr())
        .into_client_request()
        .unwrap();
    req.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_static("foxglove.sdk.v1"),
    );
    req.headers_mut()
        .insert("origin", HeaderValue::from_static("https://evil.example"));
    let e = runtime()
        .block_on(tokio_tungstenite::connect_async(req))
        .expect_err("refused");
    assert!(e.to_string().contains("403"), "{e}");
}
