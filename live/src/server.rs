//! The server: a Foxglove WebSocket protocol v1 endpoint on a thread of its own, fed by the
//! monitor's live loop through a bounded queue, and fanning out to each viewer through a bounded
//! queue of its own.
//!
//! Why not the SDK's `WebSocketServer`: it drops a slow viewer's oldest messages and discards the
//! count (`send_data_lossy`'s result in foxglove 0.30's `connected_client.rs`), and a dropped
//! message here is always counted. The wire messages, their encoding and the `foxglove.Log`
//! schema are the SDK's; the socket is tokio-tungstenite's, which the SDK uses too.
//!
//! The loop never waits on a viewer: [`Server::publish`] in real time is a `try_send` into the
//! hub queue (a full one is counted in [`LiveStats::hub_dropped`]); in lockstep it waits for room
//! there, as the recording does, since lockstep has no deadline. The server thread moves each
//! message into every subscribed viewer's queue with `try_send`: a viewer that stops reading
//! fills its own queue, and what it misses is counted under its address
//! ([`ClientStats::dropped`]), while the others and the loop go on.

use crate::channels::{self, ChannelId};
use anyhow::{Context, Result};
use foxglove::ws_protocol::client::ClientMessage;
use foxglove::ws_protocol::parameter::{Parameter, ParameterValue};
use foxglove::ws_protocol::server::server_info::Capability;
use foxglove::ws_protocol::server::{MessageData, ParameterValues, ServerInfo, Status};
use futures_util::{SinkExt, StreamExt};
use std::collections::{HashMap, HashSet};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError, mpsc as std_mpsc};
use std::time::Duration;
use tokio::sync::{mpsc, oneshot};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;

/// The subprotocols a viewer may ask for: the SDK's name and the one the npm
/// `@foxglove/ws-protocol` client (and older Foxglove apps) send; both are protocol v1 with
/// inline schemas.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// The address the live view binds to unless told otherwise: loopback, so that only this host's
/// users can watch and, through the parameters, move the controller (port 8765 is Foxglove's
/// own default for a WebSocket connection).
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Viewers at once: each holds a queue of up to [`Options::client_queue`] messages.
pub const MAX_CLIENTS: usize = 16;

/// A viewer's messages are small JSON requests; anything larger is refused by the socket.
const MAX_CLIENT_MESSAGE: usize = 1 << 20;

/// How long a connection may take to complete the WebSocket handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);

/// How long the end of a run waits for the viewers' queues to drain (the verdict is in them).
const DRAIN_TIMEOUT: Duration = Duration::from_secs(2);

/// How long a viewer's subscriptions must stay unchanged before [`Server::wait_for_viewer`]
/// lets the run start: Foxglove and the npm client send one subscription per channel, back to
/// back, and a start on the first would lose the others' first messages.
pub const SETTLE: Duration = Duration::from_millis(500);

/// Parameter changes waiting for the loop, from every viewer together.
const REQUEST_QUEUE: usize = 256;

/// How the server is set up.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where to listen.
    pub addr: SocketAddr,
    /// The server's name in `serverInfo`.
    pub name: String,
    /// Messages each viewer may have waiting: 8192 is 2 s of the four links at 1 kHz (about
    /// 2 MB), enough for a viewer on a busy machine to catch up without a gap.
    pub client_queue: usize,
    /// Messages the loop may have handed over and the server not yet fanned out.
    pub hub_queue: usize,
    /// Lockstep: [`Server::publish`] waits for room in the hub queue instead of dropping.
    pub lossless: bool,
    /// Offer parameters (`getParameters`, `setParameters`, updates).
    pub parameters: bool,
    /// Parameter changes are taken only from a viewer that opened the URL with
    /// `?token=THIS` ([`Server::url`]); every other viewer may watch and read the parameters,
    /// not set them. `None`: no viewer may set them.
    pub token: Option<String>,
}

impl Options {
    /// The defaults, at `addr`.
    pub fn new(addr: SocketAddr) -> Self {
        Self {
            addr,
            name: "pendulum-hil".to_owned(),
            client_queue: 8192,
            hub_queue: 8192,
            lossless: false,
            parameters: true,
            token: None,
        }
    }
}

/// A fresh token for [`Options::token`]: 128 bits from the kernel's random source, in hex.
///
/// # Errors
/// `/dev/urandom` cannot be read.
pub fn new_token() -> Result<String> {
    use std::io::Read as _;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .context("reading /dev/urandom for the live view's token")?;
    Ok(bytes.iter().fold(String::new(), |mut s, b| {
        use std::fmt::Write as _;
        let _ = write!(s, "{b:02x}");
        s
    }))
}

/// Whether a browser page from `origin` may connect: none (a native client), the Foxglove
/// web app, the desktop app (`file://`, `null`) and pages of this host. Any other page a
/// browser on this machine opens could otherwise reach the loopback port and watch the run.
fn origin_allowed(origin: Option<&str>) -> bool {
    let Some(o) = origin else { return true };
    if matches!(
        o,
        "null" | "file://" | "https://app.foxglove.dev" | "https://studio.foxglove.dev"
    ) {
        return true;
    }
    let host = o
        .strip_prefix("http://")
        .or_else(|| o.strip_prefix("https://"))
        .unwrap_or("");
    let host = if host.starts_with('[') {
        host.split(']').next().map_or("", |h| &h[1..])
    } else {
        host.split(':').next().unwrap_or("")
    };
    matches!(host, "localhost" | "127.0.0.1" | "::1")
}

/// A viewer's id, for the replies to its parameter changes.
pub type ClientId = u32;

/// A parameter change asked for by a viewer, for the loop to apply (or refuse) and answer
/// through [`Server::parameters`] or [`Server::refuse`].
#[derive(Debug, Clone, PartialEq)]
pub struct SetRequest {
    /// Who asked.
    pub client: ClientId,
    /// The request's id, for the reply.
    pub id: Option<String>,
    /// The parameter.
    pub name: String,
    /// The new value.
    pub value: f64,
}

/// What one viewer was sent and missed.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ClientStats {
    /// Its address.
    pub addr: String,
    /// Messages queued for it (data, logs, status, replies).
    pub sent: u64,
    /// Messages it missed because its queue was full: it read too slowly, or stopped.
    pub dropped: u64,
    /// Parameter changes it asked for.
    pub set_requests: u64,
    /// Why it went, if it did.
    pub closed: Option<String>,
}

/// What the live view did over a run.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct LiveStats {
    /// Where it listened.
    pub addr: String,
    /// Messages the loop could not hand over (real time, hub queue full).
    pub hub_dropped: u64,
    /// Connections refused (a wrong subprotocol, too many viewers, a failed handshake).
    pub refused: u64,
    /// Every viewer, in the order they came.
    pub clients: Vec<ClientStats>,
}

/// What the loop hands the server.
enum Out {
    Data {
        channel: ChannelId,
        log_time: u64,
        bytes: Arc<[u8]>,
    },
    Parameters {
        values: Vec<Parameter>,
        reply: Option<(ClientId, Option<String>)>,
    },
    Status {
        to: Option<ClientId>,
        status: Status,
    },
}

struct ClientEntry {
    id: ClientId,
    tx: Option<mpsc::Sender<Message>>,
    /// channel → subscription id
    subs: HashMap<ChannelId, u32>,
    param_subs: HashSet<String>,
    /// It opened the URL with the run's token: it may set parameters.
    may_set: bool,
    stats: ClientStats,
}

impl ClientEntry {
    fn send(&mut self, m: Message) {
        let Some(tx) = &self.tx else { return };
        match tx.try_send(m) {
            Ok(()) => self.stats.sent += 1,
            Err(mpsc::error::TrySendError::Full(_)) => self.stats.dropped += 1,
            Err(mpsc::error::TrySendError::Closed(_)) => self.tx = None,
        }
    }
}

/// The channels, by slot, for the loop's cheap "is anyone watching this" check.
const SLOTS: usize = 8;

fn slot(channel: ChannelId) -> Option<usize> {
    match channel {
        1..=5 => Some(channel as usize - 1),
        channels::LOG => Some(5),
        channels::TIMING => Some(6),
        channels::STATUS => Some(7),
        _ => None,
    }
}

#[derive(Default)]
struct Shared {
    clients: Mutex<Vec<ClientEntry>>,
    params: Mutex<Vec<Parameter>>,
    watching: [AtomicU32; SLOTS],
    refused: AtomicU32,
    /// When a viewer last subscribed to something (`None`: nobody yet).
    subscribed: (Mutex<Option<std::time::Instant>>, Condvar),
}

impl Shared {
    fn clients(&self) -> std::sync::MutexGuard<'_, Vec<ClientEntry>> {
        self.clients.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn recount(&self, clients: &[ClientEntry]) {
        let mut counts = [0u32; SLOTS];
        for c in clients.iter().filter(|c| c.tx.is_some()) {
            for ch in c.subs.keys() {
                if let Some(s) = slot(*ch) {
                    counts[s] += 1;
                }
            }
        }
        for (a, n) in self.watching.iter().zip(counts) {
            a.store(n, Ordering::Relaxed);
        }
        if counts.iter().any(|&n| n > 0) {
            let (lock, cv) = &self.subscribed;
            *lock.lock().unwrap_or_else(PoisonError::into_inner) = Some(std::time::Instant::now());
            cv.notify_all();
        }
    }
}

/// The running server; see the module docs. Dropping it stops it.
pub struct Server {
    hub: mpsc::Sender<Out>,
    requests: std_mpsc::Receiver<SetRequest>,
    shared: Arc<Shared>,
    local_addr: SocketAddr,
    token: Option<String>,
    lossless: bool,
    hub_dropped: u64,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Server {
    /// Binds `opts.addr` and starts serving on a thread of its own.
    ///
    /// # Errors
    /// The address cannot be bound (in use, not this host's), or the thread cannot start.
    pub fn start(opts: &Options) -> Result<Self> {
        let listener = std::net::TcpListener::bind(opts.addr)
            .with_context(|| format!("--live {}: cannot listen there", opts.addr))?;
        listener.set_nonblocking(true)?;
        let local_addr = listener.local_addr()?;
        let (hub, hub_rx) = mpsc::channel(opts.hub_queue.max(1));
        let (req_tx, requests) = std_mpsc::sync_channel(REQUEST_QUEUE);
        let (stop, stop_rx) = oneshot::channel();
        let shared = Arc::new(Shared::default());
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .context("starting the live view's runtime")?;
        let ctx = Ctx {
            shared: shared.clone(),
            requests: req_tx,
            info: server_info(opts),
            client_queue: opts.client_queue.max(1),
            token: opts.token.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("live-view".to_owned())
            .spawn(move || {
                runtime.block_on(async move {
                    let Ok(listener) = tokio::net::TcpListener::from_std(listener) else {
                        return;
                    };
                    serve(listener, hub_rx, stop_rx, ctx).await;
                });
            })
            .context("starting the live view's thread")?;
        Ok(Self {
            hub,
            requests,
            shared,
            local_addr,
            token: opts.token.clone(),
            lossless: opts.lossless,
            hub_dropped: 0,
            stop: Some(stop),
            thread: Some(thread),
        })
    }

    /// Where it listens (the port, when `:0` was asked for).
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The URL to open: with the token, when there is one (a viewer that opens it may set
    /// parameters).
    pub fn url(&self) -> String {
        match &self.token {
            Some(t) => format!("ws://{}/?token={t}", self.local_addr),
            None => format!("ws://{}", self.local_addr),
        }
    }

    /// Whether any viewer is subscribed to `channel`: the loop encodes a message only then.
    pub fn watched(&self, channel: ChannelId) -> bool {
        slot(channel).is_some_and(|s| self.shared.watching[s].load(Ordering::Relaxed) > 0)
    }

    /// Waits up to `timeout` for a first viewer to subscribe, then until its subscriptions
    /// have settled ([`SETTLE`]: a viewer subscribes channel by channel, as its panels ask);
    /// whether one did.
    pub fn wait_for_viewer(&self, timeout: Duration) -> bool {
        let deadline = std::time::Instant::now() + timeout;
        let (lock, cv) = &self.shared.subscribed;
        let mut guard = lock.lock().unwrap_or_else(PoisonError::into_inner);
        loop {
            let now = std::time::Instant::now();
            let wait = match *guard {
                Some(last) if now >= last + SETTLE => return true,
                Some(last) => last + SETTLE - now,
                None if now >= deadline => return false,
                None => deadline - now,
            };
            guard = cv
                .wait_timeout(guard, wait)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }

    /// Hands `bytes` on `channel`, stamped `log_time_ns`, to every viewer subscribed to it.
    pub fn publish(&mut self, channel: ChannelId, log_time_ns: u64, bytes: Vec<u8>) {
        self.hand(Out::Data {
            channel,
            log_time: log_time_ns,
            bytes: bytes.into(),
        });
    }

    /// The parameters' values now (all, or the changed ones): cached for `getParameters`,
    /// sent to the viewers subscribed to them, and, when `reply` names a request, to its viewer.
    pub fn parameters(
        &mut self,
        values: Vec<Parameter>,
        reply: Option<(ClientId, Option<String>)>,
    ) {
        {
            let mut cache = self
                .shared
                .params
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            for v in &values {
                match cache.iter_mut().find(|c| c.name == v.name) {
                    Some(c) => *c = v.clone(),
                    None => cache.push(v.clone()),
                }
            }
        }
        self.hand(Out::Parameters { values, reply });
    }

    /// Tells `client` (or every viewer) `message` as a Foxglove status of `level`.
    pub fn status(&mut self, to: Option<ClientId>, level: channels::Level, message: &str) {
        let status = match level {
            channels::Level::Info => Status::info(message),
            channels::Level::Warning => Status::warning(message),
            channels::Level::Error => Status::error(message),
        };
        self.hand(Out::Status { to, status });
    }

    /// The parameter changes asked for since the last call, in order.
    pub fn take_requests(&self) -> Vec<SetRequest> {
        self.requests.try_iter().collect()
    }

    /// What it did so far.
    pub fn stats(&self) -> LiveStats {
        LiveStats {
            addr: self.local_addr.to_string(),
            hub_dropped: self.hub_dropped,
            refused: u64::from(self.shared.refused.load(Ordering::Relaxed)),
            clients: self
                .shared
                .clients()
                .iter()
                .map(|c| c.stats.clone())
                .collect(),
        }
    }

    /// Stops: the viewers get what is queued for them (for up to 2 s), then a close; what it did.
    pub fn stop(mut self) -> LiveStats {
        self.shutdown();
        self.stats()
    }

    fn shutdown(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    fn hand(&mut self, out: Out) {
        if self.lossless {
            // Waits only while the server thread fans out what it holds; fails only once it is
            // gone, and then nobody is watching.
            if self.hub.blocking_send(out).is_err() {
                self.hub_dropped += 1;
            }
        } else if self.hub.try_send(out).is_err() {
            self.hub_dropped += 1;
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn server_info(opts: &Options) -> ServerInfo {
    let caps = if opts.parameters {
        vec![Capability::Parameters, Capability::ParametersSubscribe]
    } else {
        vec![]
    };
    ServerInfo::new(opts.name.clone()).with_capabilities(caps)
}

/// What every connection's task shares.
#[derive(Clone)]
struct Ctx {
    shared: Arc<Shared>,
    requests: std_mpsc::SyncSender<SetRequest>,
    info: ServerInfo,
    client_queue: usize,
    token: Option<String>,
}

async fn serve(
    listener: tokio::net::TcpListener,
    mut hub: mpsc::Receiver<Out>,
    mut stop: oneshot::Receiver<()>,
    ctx: Ctx,
) {
    let mut tasks = tokio::task::JoinSet::new();
    let mut next_id: ClientId = 1;
    loop {
        tokio::select! {
            _ = &mut stop => break,
            accepted = listener.accept() => {
                if let Ok((stream, addr)) = accepted {
                    let _ = stream.set_nodelay(true);
                    tasks.spawn(connection(stream, addr, next_id, ctx.clone()));
                    next_id = next_id.wrapping_add(1);
                }
            }
            out = hub.recv() => match out {
                Some(out) => fan_out(&ctx.shared, out),
                None => break,
            }
        }
    }
    // What the loop handed over before the stop is still fanned out.
    while let Ok(out) = hub.try_recv() {
        fan_out(&ctx.shared, out);
    }
    // Each writer ends once its queue is empty: the senders go, the viewers get a close.
    for c in ctx.shared.clients().iter_mut() {
        c.tx = None;
    }
    let _ = tokio::time::timeout(DRAIN_TIMEOUT, async {
        while tasks.join_next().await.is_some() {}
    })
    .await;
    tasks.abort_all();
}

fn fan_out(shared: &Shared, out: Out) {
    let mut clients = shared.clients();
    match out {
        Out::Data {
            channel,
            log_time,
            bytes,
        } => {
            for c in clients.iter_mut() {
                if let Some(&sub) = c.subs.get(&channel) {
                    let m = MessageData::new(sub, log_time, &bytes[..]);
                    c.send(Message::from(&m));
                }
            }
        }
        Out::Parameters { values, reply } => {
            for c in clients.iter_mut() {
                let replying = reply.as_ref().is_some_and(|(id, _)| *id == c.id);
                let wanted: Vec<Parameter> = values
                    .iter()
                    .filter(|p| replying || c.param_subs.contains(&p.name))
                    .cloned()
                    .collect();
                if wanted.is_empty() {
                    continue;
                }
                let mut msg = ParameterValues::new(wanted);
                if let Some((_, Some(id))) = reply.as_ref().filter(|_| replying) {
                    msg = msg.with_id(id.clone());
                }
                c.send(Message::from(&msg));
            }
        }
        Out::Status { to, status } => {
            for c in clients
                .iter_mut()
                .filter(|c| to.is_none_or(|id| id == c.id))
            {
                c.send(Message::from(&status));
            }
        }
    }
}

fn pick_subprotocol(req: &Request) -> Option<&'static str> {
    let offered: Vec<String> = req
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(',').map(|s| s.trim().to_owned()))
        .collect();
    SUBPROTOCOLS
        .into_iter()
        .find(|p| offered.iter().any(|o| o == p))
}

async fn connection(stream: tokio::net::TcpStream, addr: SocketAddr, id: ClientId, ctx: Ctx) {
    let refuse = |shared: &Shared| {
        shared.refused.fetch_add(1, Ordering::Relaxed);
    };
    if ctx
        .shared
        .clients()
        .iter()
        .filter(|c| c.tx.is_some())
        .count()
        >= MAX_CLIENTS
    {
        refuse(&ctx.shared);
        return;
    }
    let Some((ws, may_set)) = handshake(stream, ctx.token.clone()).await else {
        refuse(&ctx.shared);
        return;
    };
    let (mut sink, mut source) = ws.split();
    let (tx, mut rx) = mpsc::channel::<Message>(ctx.client_queue);
    {
        let mut clients = ctx.shared.clients();
        let mut entry = ClientEntry {
            id,
            tx: Some(tx),
            subs: HashMap::new(),
            param_subs: HashSet::new(),
            may_set,
            stats: ClientStats {
                addr: addr.to_string(),
                sent: 0,
                dropped: 0,
                set_requests: 0,
                closed: None,
            },
        };
        entry.send(Message::from(&ctx.info));
        entry.send(Message::from(&channels::advertise()));
        clients.push(entry);
    }
    let writer = async move {
        while let Some(m) = rx.recv().await {
            if sink.send(m).await.is_err() {
                return "its connection broke";
            }
        }
        let _ = sink.close().await;
        "the run ended"
    };
    let reader = async {
        while let Some(m) = source.next().await {
            match m {
                Ok(Message::Close(_)) | Err(_) => return "it closed the connection",
                Ok(m @ (Message::Text(_) | Message::Binary(_))) => handle(&ctx, id, &m),
                Ok(_) => {}
            }
        }
        "it closed the connection"
    };
    tokio::pin!(writer);
    let why = tokio::select! {
        why = &mut writer => why,
        why = reader => why,
    };
    let mut clients = ctx.shared.clients();
    if let Some(c) = clients.iter_mut().find(|c| c.id == id) {
        c.tx = None;
        c.subs.clear();
        c.stats.closed = Some(why.to_owned());
    }
    ctx.shared.recount(&clients);
}

/// The WebSocket handshake of a new connection, within [`HANDSHAKE_TIMEOUT`]: a Foxglove
/// subprotocol asked for, an allowed origin; the socket and whether the URL carried `token`.
async fn handshake(
    stream: tokio::net::TcpStream,
    token: Option<String>,
) -> Option<(
    tokio_tungstenite::WebSocketStream<tokio::net::TcpStream>,
    bool,
)> {
    let mut may_set = false;
    let callback = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let refuse = |status: StatusCode, why: String| {
            let mut e = ErrorResponse::new(Some(why));
            *e.status_mut() = status;
            Err(e)
        };
        let origin = req.headers().get("origin").and_then(|v| v.to_str().ok());
        if !origin_allowed(origin) {
            return refuse(
                StatusCode::FORBIDDEN,
                format!(
                    "a page from {} may not watch this run",
                    origin.unwrap_or_default()
                ),
            );
        }
        let Some(p) = pick_subprotocol(req) else {
            return refuse(
                StatusCode::BAD_REQUEST,
                format!(
                    "a Foxglove WebSocket viewer is expected: ask for the subprotocol {}",
                    SUBPROTOCOLS.join(" or ")
                ),
            );
        };
        may_set = token.as_ref().is_some_and(|t| {
            req.uri()
                .query()
                .is_some_and(|q| q.split('&').any(|kv| kv == format!("token={t}")))
        });
        resp.headers_mut()
            .insert("sec-websocket-protocol", HeaderValue::from_static(p));
        Ok(resp)
    };
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_CLIENT_MESSAGE))
        .max_frame_size(Some(MAX_CLIENT_MESSAGE));
    let handshake = tokio_tungstenite::accept_hdr_async_with_config(stream, callback, Some(config));
    let Ok(Ok(ws)) = tokio::time::timeout(HANDSHAKE_TIMEOUT, handshake).await else {
        return None;
    };
    Some((ws, may_set))
}

/// One message from viewer `id`.
fn handle(ctx: &Ctx, id: ClientId, m: &Message) {
    let mut clients = ctx.shared.clients();
    let Some(c) = clients.iter_mut().find(|c| c.id == id) else {
        return;
    };
    let msg = match ClientMessage::try_from(m) {
        Ok(msg) => msg,
        Err(e) => {
            c.send(Message::from(&Status::error(format!(
                "a message the server cannot read: {e}"
            ))));
            return;
        }
    };
    match msg {
        ClientMessage::Subscribe(s) => {
            for sub in s.subscriptions {
                // The advertised channels are the slots' (a test holds the two together).
                if slot(sub.channel_id).is_some() {
                    c.subs.insert(sub.channel_id, sub.id);
                } else {
                    c.send(Message::from(&Status::warning(format!(
                        "subscribe: no channel {}",
                        sub.channel_id
                    ))));
                }
            }
            ctx.shared.recount(&clients);
        }
        ClientMessage::Unsubscribe(u) => {
            c.subs.retain(|_, sub| !u.subscription_ids.contains(sub));
            ctx.shared.recount(&clients);
        }
        ClientMessage::GetParameters(g) => {
            let params = ctx
                .shared
                .params
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            let values: Vec<Parameter> = params
                .iter()
                .filter(|p| g.parameter_names.is_empty() || g.parameter_names.contains(&p.name))
                .cloned()
                .collect();
            let mut msg = ParameterValues::new(values);
            if let Some(rid) = g.id {
                msg = msg.with_id(rid);
            }
            c.send(Message::from(&msg));
        }
        ClientMessage::SetParameters(s) => {
            for p in s.parameters {
                c.stats.set_requests += 1;
                if !c.may_set {
                    c.send(Message::from(&Status::error(format!(
                        "setParameters: {} not taken: this viewer may watch, not steer; open \
                         the URL with the token the monitor printed (ws://…/?token=…)",
                        p.name
                    ))));
                    continue;
                }
                let value = match p.value {
                    Some(ParameterValue::Float64(v)) => v,
                    Some(ParameterValue::Integer(v)) => v as f64,
                    _ => {
                        c.send(Message::from(&Status::error(format!(
                            "setParameters: {} needs a number",
                            p.name
                        ))));
                        continue;
                    }
                };
                let req = SetRequest {
                    client: id,
                    id: s.id.clone(),
                    name: p.name.clone(),
                    value,
                };
                if ctx.requests.try_send(req).is_err() {
                    c.send(Message::from(&Status::error(format!(
                        "setParameters: {} not taken: {REQUEST_QUEUE} changes are already waiting",
                        p.name
                    ))));
                }
            }
        }
        ClientMessage::SubscribeParameterUpdates(s) => {
            c.param_subs.extend(s.parameter_names);
        }
        ClientMessage::UnsubscribeParameterUpdates(s) => {
            c.param_subs.retain(|n| !s.parameter_names.contains(n));
        }
        _ => c.send(Message::from(&Status::warning(
            "this server serves channels and parameters only: the request is ignored",
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::origin_allowed;

    #[test]
    fn every_advertised_channel_has_a_slot_and_no_other_does() {
        let ids: Vec<u64> = crate::channels::advertise()
            .channels
            .iter()
            .map(|c| c.id)
            .collect();
        assert_eq!(ids.len(), super::SLOTS);
        let mut slots: Vec<usize> = ids.iter().filter_map(|id| super::slot(*id)).collect();
        slots.sort_unstable();
        slots.dedup();
        assert_eq!(slots.len(), super::SLOTS, "{ids:?}");
        for other in [0, 6, 100, 104] {
            assert!(super::slot(other).is_none(), "{other}");
        }
    }

    #[test]
    fn only_native_clients_foxglove_s_apps_and_this_host_s_pages_may_connect() {
        for ok in [
            None,
            Some("null"),
            Some("file://"),
            Some("https://app.foxglove.dev"),
            Some("http://localhost:8080"),
            Some("http://127.0.0.1"),
            Some("http://[::1]:3000"),
        ] {
            assert!(origin_allowed(ok), "{ok:?}");
        }
        for bad in [
            "https://evil.example",
            "http://localhost.evil.example",
            "https://app.foxglove.dev.evil.example",
            "http://127.0.0.1.nip.io",
            "",
        ] {
            assert!(!origin_allowed(Some(bad)), "{bad}");
        }
    }
}
