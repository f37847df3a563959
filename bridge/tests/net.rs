//! The zenoh session the bridges open: a run request is answered while the rig box still holds
//! the query (it keeps it for the whole run).

use std::time::Duration;
use zenoh::Wait;

/// A loopback port of this test process's own (the pid spreads parallel runs apart).
fn port() -> u16 {
    20_000 + u16::try_from(std::process::id() % 20_000).unwrap()
}

#[test]
fn an_answer_arrives_while_the_query_is_still_held() {
    let endpoint = format!("tcp/127.0.0.1:{}", port());
    let listen = bridge::net::open(bridge::net::Role::Listen, &endpoint).unwrap();
    let q = listen.declare_queryable("hil/serve/run").wait().unwrap();
    let serve = std::thread::spawn(move || {
        let query = q.recv_timeout(Duration::from_secs(10)).unwrap().unwrap();
        query
            .reply(query.key_expr().clone(), b"yes".to_vec())
            .wait()
            .unwrap();
        // Held well past the asker's timeout, as a rig box holds it through a run.
        std::thread::sleep(Duration::from_secs(3));
        drop(query);
    });
    let connect = bridge::net::open(bridge::net::Role::Connect, &endpoint).unwrap();
    let mut answer = Err(anyhow::anyhow!("not asked"));
    // The connection comes up in the background: asked until it is there.
    for _ in 0..50 {
        answer = bridge::net::ask(
            &connect,
            "hil/serve/run",
            b"q".to_vec(),
            Duration::from_secs(1),
        );
        if answer.is_ok() {
            break;
        }
    }
    assert_eq!(answer.unwrap(), b"yes");
    serve.join().unwrap();
}

#[test]
fn a_port_in_use_is_an_error_at_once() {
    let endpoint = format!("tcp/127.0.0.1:{}", port() + 1);
    let _first = bridge::net::open(bridge::net::Role::Listen, &endpoint).unwrap();
    let second = bridge::net::open(bridge::net::Role::Listen, &endpoint);
    assert!(second.is_err(), "a second rig box on the same port");
}
