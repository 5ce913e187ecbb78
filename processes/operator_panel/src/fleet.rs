//! The panel's link to the fleet (`--fleet-connect`): a zenoh client session to the router
//! (TLS, user/password, `cell_gateway`'s configuration), on a thread of its own, that lists
//! every cell publishing under `rexarm/<cell>/` ([`crate::core::fleet`]) and sends a cell's
//! stop, e-stop and task commands as queries to its gateway, which carries them out through
//! the cell's own services. The panel never moves another cell's arm: there is no motion
//! command on the fleet.
//!
//! The session waits for the router as long as it takes and reconnects by itself (zenoh's
//! client mode); the page shows whether it is connected.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::time::{Duration, Instant};

use axum::body::Bytes;
use cell_gateway::core::auth;
use cell_gateway::zconf::{self, Retry};
use serde_json::Value;
use tokio::sync::{oneshot, watch};
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

use crate::core::fleet::{FleetTable, command_key};

/// How often the thread drains its subscribers.
const POLL: Duration = Duration::from_millis(5);
/// How often the view is published to the page.
const VIEW_EVERY: Duration = Duration::from_millis(200);
/// How long a command waits for its cell's answer (the gateway answers once the cell shows it).
pub const COMMAND_TIMEOUT: Duration = Duration::from_secs(5);

/// Where the fleet is.
#[derive(Debug, Clone)]
pub struct FleetConfig {
    /// The router's endpoint (`tls/HOST:PORT`).
    pub connect: String,
    /// The CA certificate the router's is checked against.
    pub ca: PathBuf,
    /// The panel's `user:password` file.
    pub auth: PathBuf,
}

/// A command for a cell, answered with the gateway's JSON reply.
#[derive(Debug)]
pub struct FleetRequest {
    /// The query key (checked).
    pub key: String,
    /// The answer: the reply's JSON (ok or refused), or why there is none.
    pub reply: oneshot::Sender<Result<Value, String>>,
}

/// The server's ends.
#[derive(Debug, Clone)]
pub struct FleetLinks {
    /// The view's JSON, newest.
    pub view: watch::Receiver<Arc<String>>,
    /// The newest camera JPEG per cell.
    pub jpegs: watch::Receiver<Arc<BTreeMap<String, Bytes>>>,
    /// Commands to the fleet thread.
    pub commands: Sender<FleetRequest>,
}

impl FleetLinks {
    /// Checks `cell` and `command` and sends the query; `None` with the reason when refused
    /// before it leaves.
    pub fn request(
        &self,
        cell: &str,
        command: &str,
    ) -> Result<oneshot::Receiver<Result<Value, String>>, String> {
        let key = command_key(cell, command).map_err(|e| e.to_string())?;
        let (reply, answer) = oneshot::channel();
        self.commands
            .send(FleetRequest { key, reply })
            .map_err(|_| "the fleet link has stopped".to_owned())?;
        Ok(answer)
    }
}

/// Checks the configuration (the files and the endpoint) and starts the fleet thread.
pub fn start(cfg: &FleetConfig) -> Result<FleetLinks, String> {
    let credentials = auth::read_one(&cfg.auth).map_err(|e| format!("--fleet-auth: {e}"))?;
    let config = zconf::client(&cfg.connect, &cfg.ca, Some(&credentials), Retry::default())
        .map_err(|e| format!("--fleet-connect: {e}"))?;
    let router = cfg.connect.clone();
    let (view_tx, view) = watch::channel(Arc::new(empty_view(&router)));
    let (jpegs_tx, jpegs) = watch::channel(Arc::new(BTreeMap::new()));
    let (commands, requests) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("zenoh-fleet".into())
        .spawn(move || run(config, &router, &view_tx, &jpegs_tx, &requests))
        .map_err(|e| format!("the fleet thread: {e}"))?;
    Ok(FleetLinks {
        view,
        jpegs,
        commands,
    })
}

fn empty_view(router: &str) -> String {
    let view = FleetTable::default().view(router, false, 0);
    serde_json::to_string(&view).unwrap_or_default()
}

fn run(
    config: zenoh::Config,
    router: &str,
    view: &watch::Sender<Arc<String>>,
    jpegs: &watch::Sender<Arc<BTreeMap<String, Bytes>>>,
    requests: &Receiver<FleetRequest>,
) {
    // Waits for the router (the configuration's connect timeout is infinite).
    let session = match zenoh::open(config).wait() {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("fleet: cannot open a session to {router}: {e}");
            return;
        }
    };
    let samples = session.declare_subscriber("rexarm/*/**").wait();
    let alive = session
        .liveliness()
        .declare_subscriber("rexarm/*/gateway")
        .history(true)
        .wait();
    let (samples, alive) = match (samples, alive) {
        (Ok(s), Ok(a)) => (s, a),
        (Err(e), _) | (_, Err(e)) => {
            tracing::error!("fleet: subscribing on {router}: {e}");
            return;
        }
    };
    tracing::info!("fleet: connected to {router}");
    let start = Instant::now();
    let now_ns = || u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
    let mut table = FleetTable::default();
    let mut frames: BTreeMap<String, Bytes> = BTreeMap::new();
    let mut next_view = Instant::now();
    let mut refused = 0u64;
    loop {
        let mut new_jpeg = false;
        while let Ok(Some(s)) = samples.try_recv() {
            let key = s.key_expr().as_str();
            let payload = s.payload().to_bytes();
            if let Err(e) = table.ingest(key, &payload, now_ns()) {
                refused += 1;
                if refused.is_power_of_two() {
                    tracing::warn!("fleet: {e} ({refused} refused so far)");
                }
            } else if let Some(cell) = key
                .strip_suffix("/camera/jpeg")
                .and_then(|k| k.rsplit('/').next())
            {
                frames.insert(cell.to_owned(), Bytes::copy_from_slice(&payload));
                new_jpeg = true;
            }
        }
        while let Ok(Some(s)) = alive.try_recv() {
            let _ = table.liveliness(s.key_expr().as_str(), s.kind() == SampleKind::Put);
        }
        if new_jpeg {
            jpegs.send_replace(Arc::new(frames.clone()));
        }
        loop {
            match requests.try_recv() {
                Ok(r) => ask(&session, r),
                Err(TryRecvError::Empty) => break,
                // The panel is gone.
                Err(TryRecvError::Disconnected) => return,
            }
        }
        if Instant::now() >= next_view {
            next_view = Instant::now() + VIEW_EVERY;
            let connected = session.info().routers_zid().wait().next().is_some();
            let v = table.view(router, connected, now_ns());
            view.send_replace(Arc::new(serde_json::to_string(&v).unwrap_or_default()));
        }
        std::thread::sleep(POLL);
    }
}

/// Sends one command's query on a thread of its own (the gateway answers once the cell shows
/// the command done, up to seconds): the table keeps being fed meanwhile.
fn ask(session: &Session, request: FleetRequest) {
    let session = session.clone();
    let spawned = std::thread::Builder::new()
        .name("fleet-command".into())
        .spawn(move || {
            let FleetRequest { key, reply } = request;
            let answer = query(&session, &key);
            let _ = reply.send(answer);
        });
    if let Err(e) = spawned {
        tracing::error!("fleet: cannot start a command thread: {e}");
    }
}

fn query(session: &Session, key: &str) -> Result<Value, String> {
    let replies = session
        .get(key)
        .timeout(COMMAND_TIMEOUT)
        .wait()
        .map_err(|e| format!("{key}: {e}"))?;
    let Ok(reply) = replies.recv() else {
        return Err(format!(
            "{key}: no answer within {} s (is the cell's gateway on the router?)",
            COMMAND_TIMEOUT.as_secs()
        ));
    };
    let payload = match reply.result() {
        Ok(sample) => sample.payload().to_bytes().into_owned(),
        Err(e) => e.payload().to_bytes().into_owned(),
    };
    serde_json::from_slice(&payload).map_err(|e| format!("{key}: the answer is not JSON: {e}"))
}
