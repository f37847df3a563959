//! `monitor replay --live`: a recorded run streamed to the live view's server, paced by its
//! recorded log times at 1x (or `--speed` times faster), for a viewer on another machine or one
//! who wants the run as it happened. The same channels as a live run, with the file's bytes:
//! every link's messages as `run.mcap` holds them, the events also as `foxglove.Log`, and a
//! status at the end. Nothing is re-simulated (that is `monitor replay` without `--live`).

use anyhow::{Context, Result};
use live::channels::{self, Level};
use live::{Options, Server};
use observe::BadInput;
use observe::analysis::events::sender_name;
use record::{Item, Record, Topic};
use runtime::{Done, Shutdown, Sleep, now_ns, sleep_until};
use serde_json::json;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;

/// The options `monitor replay` takes for streaming.
#[derive(Debug, Clone, clap::Args)]
pub struct StreamArgs {
    /// Stream the recording to Foxglove over its WebSocket protocol at ADDR (127.0.0.1:8765
    /// when given alone), paced as recorded, instead of replaying it into a controller.
    /// Loopback unless told otherwise.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = live::DEFAULT_ADDR)]
    pub live: Option<SocketAddr>,
    /// With --live: how many times faster than recorded (1: as recorded; at most 1000).
    #[arg(long, default_value_t = 1.0, requires = "live")]
    pub speed: f64,
    /// With --live: how long to wait for a viewer to subscribe before streaming.
    #[arg(long, value_parser = humantime::parse_duration, default_value = "60s", value_name = "DURATION", requires = "live")]
    pub live_wait: Duration,
}

/// The fastest `--speed`: 1000x streams a 10-minute run in under a second, faster than a
/// viewer reads it.
const MAX_SPEED: f64 = 1000.0;

/// Streams `file` as `a` says (`a.live` is set); stops early on `shutdown`.
///
/// # Errors
/// A bad `--speed` (a [`BadInput`]), an address that cannot be bound, a file that is not MCAP.
pub fn run(file: &Path, a: &StreamArgs, shutdown: &Shutdown) -> Result<Done> {
    let Some(addr) = a.live else {
        anyhow::bail!("monitor replay --live: no address");
    };
    if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= MAX_SPEED) {
        anyhow::bail!(BadInput(format!(
            "--speed {}: must be above 0 and at most {MAX_SPEED}",
            a.speed
        )));
    }
    if !file.is_file() {
        anyhow::bail!(BadInput(format!("{}: no such file", file.display())));
    }
    let mut opts = Options::new(addr);
    opts.name = format!("pendulum-hil replay of {}", file.display());
    // Nothing here has a deadline: the file waits for the server.
    opts.lossless = true;
    opts.parameters = false;
    let mut server = Server::start(&opts)?;
    eprintln!(
        "monitor: live view of {} at ws://{}",
        file.display(),
        server.local_addr()
    );
    if !server.wait_for_viewer(a.live_wait) {
        eprintln!(
            "monitor: warning: no viewer subscribed within {}; streaming without one",
            humantime::format_duration(a.live_wait)
        );
    }
    let mut topics: BTreeMap<u16, Topic> = BTreeMap::new();
    let mut pace: Option<(u64, u64)> = None;
    let mut streamed = 0u64;
    let mut last_log = 0u64;
    let end = record::scan(file, |item| {
        if shutdown.requested() {
            return;
        }
        match item {
            Item::Channel(c) => {
                if let Some(t) = Topic::from_name(&c.topic) {
                    topics.insert(c.id, t);
                }
            }
            Item::Message {
                channel,
                log_time,
                data,
                ..
            } => {
                let Some(&topic) = topics.get(&channel) else {
                    return;
                };
                let (t0, w0) = *pace.get_or_insert((log_time, now_ns()));
                let due = w0 + (log_time.saturating_sub(t0) as f64 / a.speed) as u64;
                if due > now_ns() {
                    sleep_until(due, Sleep::Absolute);
                }
                last_log = log_time;
                server.publish(channels::topic_channel(topic), log_time, data.to_vec());
                if topic == Topic::Events
                    && let Ok(Record::Event(e, _)) = Record::decode(topic, log_time, data)
                {
                    let text = e.text_str().to_owned();
                    let bytes =
                        channels::encode_log(log_time, Level::Info, &sender_name(e.code), &text);
                    server.publish(channels::LOG, log_time, bytes);
                }
                streamed += 1;
            }
            _ => {}
        }
    })
    .with_context(|| format!("reading {}", file.display()))?;
    let summary = format!(
        "replay of {} ended: {streamed} messages streamed{}",
        file.display(),
        if end.finished {
            ""
        } else {
            " (the file ends early: `monitor recover` finishes it)"
        }
    );
    server.publish(
        channels::STATUS,
        last_log,
        json!({"phase": "ended", "line": summary})
            .to_string()
            .into_bytes(),
    );
    server.status(None, Level::Info, &summary);
    let stats = server.stop();
    let mut done = Done::ok(format!("{summary}\n"));
    for c in &stats.clients {
        done.line(format_args!(
            "viewer {}: sent {}, missed {}",
            c.addr, c.sent, c.dropped
        ));
    }
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_speed_out_of_range_is_refused_naming_the_option() {
        for speed in [0.0, -1.0, f64::NAN, 1e9] {
            let a = StreamArgs {
                live: Some("127.0.0.1:0".parse().unwrap()),
                speed,
                live_wait: Duration::ZERO,
            };
            let e = run(Path::new("/nonexistent.mcap"), &a, &Shutdown::manual()).unwrap_err();
            assert!(e.downcast_ref::<BadInput>().is_some(), "{e:#}");
            assert!(format!("{e:#}").contains("--speed"), "{e:#}");
        }
    }
}
