//! The zenoh side of the gateway: the session, opened on a thread of its own (it waits for the
//! router as long as it takes, so the cell side runs from the start), then the cell's
//! publishers, its command queryable and its liveliness token.
//!
//! Telemetry goes out with congestion control `Drop`: a slow or absent router costs samples,
//! never a wait in the gateway's loop. Once the session is open, zenoh's client mode reconnects
//! by itself after the router goes away (`connect/retry`), and declares the publishers, the
//! queryable and the token again.

use std::sync::mpsc::{self, Receiver};
use std::time::Duration;

use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::{Query, Queryable};
use zenoh::{Config, Session, Wait};

use crate::core::keys::Keys;

/// How long the opener waits after a failed `zenoh::open` (a bad certificate file, say) before
/// it tries again.
pub const REOPEN_DELAY: Duration = Duration::from_secs(2);

/// The session and everything declared on it.
pub struct Link {
    /// The session.
    pub session: Session,
    /// `arm/state`.
    pub arm_state: Publisher<'static>,
    /// `arm/status`.
    pub arm_status: Publisher<'static>,
    /// `vision/blocks`.
    pub blocks: Publisher<'static>,
    /// `task/status`.
    pub task_status: Publisher<'static>,
    /// `camera/jpeg`.
    pub jpeg: Publisher<'static>,
    /// `cmd/**`.
    pub commands: Queryable<FifoChannelHandler<Query>>,
    _alive: LivelinessToken,
}

impl core::fmt::Debug for Link {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Link")
            .field("zid", &self.session.zid())
            .finish_non_exhaustive()
    }
}

fn publisher(
    session: &Session,
    key: &str,
    encoding: Encoding,
    priority: Priority,
) -> zenoh::Result<Publisher<'static>> {
    session
        .declare_publisher(key.to_owned())
        .encoding(encoding)
        .congestion_control(CongestionControl::Drop)
        .priority(priority)
        .wait()
}

impl Link {
    /// Declares the cell's keys on `session`.
    ///
    /// # Errors
    ///
    /// zenoh refused a declaration.
    pub fn declare(session: Session, keys: &Keys) -> zenoh::Result<Self> {
        let json = Encoding::APPLICATION_JSON;
        Ok(Self {
            arm_state: publisher(&session, &keys.arm_state, json.clone(), Priority::Data)?,
            arm_status: publisher(&session, &keys.arm_status, json.clone(), Priority::Data)?,
            blocks: publisher(&session, &keys.vision_blocks, json.clone(), Priority::Data)?,
            task_status: publisher(&session, &keys.task_status, json, Priority::Data)?,
            jpeg: publisher(
                &session,
                &keys.camera_jpeg,
                Encoding::IMAGE_JPEG,
                Priority::DataLow,
            )?,
            commands: session.declare_queryable(keys.commands.clone()).wait()?,
            _alive: session
                .liveliness()
                .declare_token(keys.alive.clone())
                .wait()?,
            session,
        })
    }

    /// Whether a router is connected now.
    pub fn connected(&self) -> bool {
        self.session.info().routers_zid().wait().next().is_some()
    }
}

/// Opens the session on a thread of its own, trying again every [`REOPEN_DELAY`] when
/// `zenoh::open` fails; the session comes out of the receiver once the router has been
/// reached.
///
/// # Errors
///
/// The thread cannot be spawned.
pub fn open_in_background(config: Config, endpoint: String) -> std::io::Result<Receiver<Session>> {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("zenoh-open".into())
        .spawn(move || {
            tracing::info!("connecting to the router at {endpoint}, for as long as it takes");
            loop {
                // Blocks until the router answers (connect/timeout_ms = -1).
                match zenoh::open(config.clone()).wait() {
                    Ok(session) => {
                        let _ = tx.send(session);
                        return;
                    }
                    Err(e) => {
                        tracing::warn!("zenoh session to {endpoint}: {e}; trying again");
                        std::thread::sleep(REOPEN_DELAY);
                    }
                }
            }
        })?;
    Ok(rx)
}
