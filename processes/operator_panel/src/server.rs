//! The web server: the page, the event stream, the video and the commands, on axum.
//!
//! Every route but the page's own files checks the token when the panel has one
//! ([`Access`]). Commands are plain POSTs answered with JSON (`{"ok": true, "message": ..}` or
//! `{"ok": false, "error": ..}`), independent of the event stream: a stop works with the stream
//! down.

use std::convert::Infallible;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::{Path, Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, Uri, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use rt_config::timer::monotonic_ns;
use serde::{Deserialize, Serialize};
use tokio::sync::{oneshot, watch};
use vision::Calibration;

use crate::bridge::{CommandError, Links, Request};
use crate::core::auth::{Access, bearer, check_origin, query_token};
use crate::core::command::{self, RequestError};
use crate::core::image::{View, pixel_info};
use crate::encoder::Jpegs;
use crate::fleet::FleetLinks;

/// The page.
const INDEX_HTML: &str = include_str!("web/index.html");
/// Its script.
const APP_JS: &str = include_str!("web/app.js");
/// Its style.
const STYLE_CSS: &str = include_str!("web/style.css");

/// How long a snapshot keeps frames coming after it was asked for, ns.
const SNAPSHOT_DEMAND_NS: u64 = 3_000_000_000;
/// How long a snapshot waits for a fresh frame.
const SNAPSHOT_WAIT: Duration = Duration::from_secs(2);

/// What the page needs to know at start.
#[derive(Debug, Clone, Serialize)]
pub struct Info {
    /// Whether requests need the token.
    pub token_required: bool,
    /// Telemetry events a second.
    pub telemetry_hz: u32,
    /// Video frames a second.
    pub video_fps: u32,
    /// The largest jog, deg.
    pub max_jog_deg: f64,
    /// The largest nudge, mm.
    pub max_nudge_mm: f64,
    /// The joints' names.
    pub joint_names: [&'static str; 6],
    /// The joints' limits, deg.
    pub joint_limits_deg: Vec<[f64; 2]>,
    /// The stack site, world mm, and its RGB pixel (with a calibration).
    pub stack_site_mm: [f64; 2],
    /// The stack site's pixel, if a calibration is loaded.
    pub stack_site_px: Option<[f64; 2]>,
    /// The calibration, described.
    pub calibration: Option<String>,
    /// The fleet's router, when the panel lists the fleet (`--fleet-connect`).
    pub fleet: Option<String>,
}

/// The server's state.
#[derive(Debug)]
pub struct AppState {
    /// The bridge.
    pub links: Links,
    /// The newest encoded frame.
    pub jpegs: watch::Receiver<Option<Arc<Jpegs>>>,
    /// Who may use it.
    pub access: Access,
    /// The camera calibration.
    pub calibration: Option<Arc<Calibration>>,
    /// For the page.
    pub info: Info,
    /// The fleet, when the panel lists it.
    pub fleet: Option<FleetLinks>,
}

/// The routes.
pub fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { page(INDEX_HTML, "text/html; charset=utf-8") }),
        )
        .route(
            "/app.js",
            get(|| async { page(APP_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/style.css",
            get(|| async { page(STYLE_CSS, "text/css; charset=utf-8") }),
        )
        .route("/api/info", get(info))
        .route("/api/telemetry", get(telemetry))
        .route("/api/events", get(events))
        .route("/api/pixel", get(pixel))
        .route("/api/fleet", get(fleet_view))
        .route("/api/fleet/{cell}/{*command}", post(fleet_command))
        .route("/fleet/{cell}/snapshot.jpg", get(fleet_snapshot))
        .route("/api/{name}", post(command))
        .route("/video/{name}", get(video))
        .route("/snapshot.jpg", get(snapshot))
        .with_state(state)
}

fn page(body: &'static str, content_type: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

#[derive(Serialize)]
struct Failure<'a> {
    ok: bool,
    error: &'a str,
}

fn failure(status: StatusCode, error: &str) -> Response {
    let mut r = (status, axum::Json(Failure { ok: false, error })).into_response();
    if status == StatusCode::UNAUTHORIZED {
        r.headers_mut()
            .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
    }
    r
}

/// Checks where the request comes from ([`check_origin`]: 403) and its token (header
/// `Authorization: Bearer`, `X-Panel-Token`, or `?token=`: 401).
fn authorize(state: &AppState, headers: &HeaderMap, uri: &Uri) -> Result<(), Response> {
    authorize_as(state, headers, uri, false)
}

fn authorize_as(
    state: &AppState,
    headers: &HeaderMap,
    uri: &Uri,
    is_command: bool,
) -> Result<(), Response> {
    let text = |name: header::HeaderName| headers.get(name).and_then(|v| v.to_str().ok());
    check_origin(
        state.access.required(),
        is_command,
        text(header::HOST),
        text(header::ORIGIN),
    )
    .map_err(|e| failure(StatusCode::FORBIDDEN, &e.to_string()))?;
    let from_header = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(bearer)
        .or_else(|| headers.get("x-panel-token").and_then(|v| v.to_str().ok()));
    let presented = from_header.or_else(|| uri.query().and_then(query_token));
    state
        .access
        .check(presented)
        .map_err(|e| failure(StatusCode::UNAUTHORIZED, &e.to_string()))
}

async fn info(State(s): State<Arc<AppState>>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = authorize(&s, &headers, &uri) {
        // The page asks first to learn whether it needs a token: say so, and nothing else.
        return r;
    }
    axum::Json(s.info.clone()).into_response()
}

async fn telemetry(State(s): State<Arc<AppState>>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = authorize(&s, &headers, &uri) {
        return r;
    }
    let json = s.links.telemetry.borrow().clone();
    (
        [(header::CONTENT_TYPE, "application/json")],
        json.to_string(),
    )
        .into_response()
}

/// Server-Sent Events: one `telemetry` event per event the bridge shapes; a slow reader gets the
/// newest when it is ready, never a queue.
async fn events(State(s): State<Arc<AppState>>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = authorize(&s, &headers, &uri) {
        return r;
    }
    let mut rx = s.links.telemetry.clone();
    rx.mark_changed();
    let stream = futures_util::stream::unfold(rx, |mut rx| async move {
        rx.changed().await.ok()?;
        let json = rx.borrow_and_update().clone();
        Some((
            Ok::<_, Infallible>(Event::default().event("telemetry").data(&*json)),
            rx,
        ))
    });
    Sse::new(stream)
        .keep_alive(KeepAlive::default())
        .into_response()
}

/// Counts an open video stream while it lives.
struct Viewer(Arc<AtomicUsize>);

impl Viewer {
    fn new(count: &Arc<AtomicUsize>) -> Self {
        count.fetch_add(1, Ordering::Relaxed);
        Self(count.clone())
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

fn view_of(name: &str) -> Option<View> {
    match name {
        "rgb" | "rgb.mjpg" | "rgb.jpg" => Some(View::Rgb),
        "depth" | "depth.mjpg" | "depth.jpg" => Some(View::Depth),
        _ => None,
    }
}

fn image_of(j: &Jpegs, view: View) -> Bytes {
    match view {
        View::Rgb => j.rgb.clone(),
        View::Depth => j.depth.clone(),
    }
}

/// MJPEG (`multipart/x-mixed-replace`): `/video/rgb.mjpg`, `/video/depth.mjpg`.
async fn video(
    State(s): State<Arc<AppState>>,
    Path(name): Path<String>,
    headers: HeaderMap,
    uri: Uri,
) -> Response {
    if let Err(r) = authorize(&s, &headers, &uri) {
        return r;
    }
    let Some(view) = view_of(&name).filter(|_| name.ends_with(".mjpg")) else {
        return failure(
            StatusCode::NOT_FOUND,
            &format!("/video/{name}: no such stream (rgb.mjpg, depth.mjpg)"),
        );
    };
    let viewer = Viewer::new(&s.links.viewers);
    let mut rx = s.jpegs.clone();
    rx.mark_changed();
    let stream = futures_util::stream::unfold((rx, viewer), move |(mut rx, viewer)| async move {
        loop {
            rx.changed().await.ok()?;
            let Some(j) = rx.borrow_and_update().clone() else {
                continue;
            };
            let img = image_of(&j, view);
            let mut part = format!(
                "--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\n\r\n",
                img.len()
            )
            .into_bytes();
            part.extend_from_slice(&img);
            part.extend_from_slice(b"\r\n");
            return Some((Ok::<_, Infallible>(Bytes::from(part)), (rx, viewer)));
        }
    });
    (
        [
            (
                header::CONTENT_TYPE,
                "multipart/x-mixed-replace; boundary=frame",
            ),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        Body::from_stream(stream),
    )
        .into_response()
}

#[derive(Debug, Deserialize)]
struct SnapshotQuery {
    view: Option<String>,
}

/// The newest frame as one JPEG (`?view=rgb|depth`), fresh within the wait.
async fn snapshot(
    State(s): State<Arc<AppState>>,
    Query(q): Query<SnapshotQuery>,
    headers: HeaderMap,
    uri: Uri,
) -> Response {
    if let Err(r) = authorize(&s, &headers, &uri) {
        return r;
    }
    let name = q.view.as_deref().unwrap_or("rgb");
    let Some(view) = view_of(name) else {
        return failure(
            StatusCode::BAD_REQUEST,
            &format!("view = {name:?}: no such image (rgb, depth)"),
        );
    };
    let asked_ns = monotonic_ns();
    s.links
        .demand_until_ns
        .fetch_max(asked_ns + SNAPSHOT_DEMAND_NS, Ordering::Relaxed);
    let mut rx = s.jpegs.clone();
    let fresh = |j: &Option<Arc<Jpegs>>| {
        j.as_ref()
            .filter(|j| j.stamp_ns + 1_000_000_000 >= asked_ns)
            .cloned()
    };
    let found = tokio::time::timeout(SNAPSHOT_WAIT, async {
        loop {
            if let Some(j) = fresh(&rx.borrow_and_update()) {
                return Some(j);
            }
            rx.changed().await.ok()?;
        }
    })
    .await
    .ok()
    .flatten();
    match found {
        Some(j) => (
            [
                (header::CONTENT_TYPE, "image/jpeg"),
                (header::CACHE_CONTROL, "no-cache"),
            ],
            image_of(&j, view),
        )
            .into_response(),
        None => failure(
            StatusCode::SERVICE_UNAVAILABLE,
            "no camera frame within 2 s: is camera_ingest running?",
        ),
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PixelQuery {
    view: String,
    u: u32,
    v: u32,
    #[serde(default)]
    #[allow(dead_code)]
    token: Option<String>,
}

/// What the mouse points at: `/api/pixel?view=rgb|depth&u=U&v=V`.
async fn pixel(State(s): State<Arc<AppState>>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = authorize(&s, &headers, &uri) {
        return r;
    }
    let q: PixelQuery = match serde_urlencoded_query(uri.query().unwrap_or("")) {
        Ok(q) => q,
        Err(e) => return failure(StatusCode::BAD_REQUEST, &format!("/api/pixel: {e}")),
    };
    let Some(view) = view_of(&q.view) else {
        return failure(
            StatusCode::BAD_REQUEST,
            &format!(
                "/api/pixel: view = {:?}: no such image (rgb, depth)",
                q.view
            ),
        );
    };
    s.links
        .demand_until_ns
        .fetch_max(monotonic_ns() + SNAPSHOT_DEMAND_NS, Ordering::Relaxed);
    // Frames are encoded only while asked for: the first question may wait for one.
    let mut rx = s.jpegs.clone();
    let first = tokio::time::timeout(SNAPSHOT_WAIT, async {
        loop {
            if let Some(j) = rx.borrow_and_update().clone() {
                return Some(j);
            }
            rx.changed().await.ok()?;
        }
    });
    let Some(j) = first.await.ok().flatten() else {
        return failure(
            StatusCode::SERVICE_UNAVAILABLE,
            "no camera frame within 2 s: is camera_ingest running?",
        );
    };
    match pixel_info(view, q.u, q.v, &j.depth_raw, s.calibration.as_deref()) {
        Ok(p) => axum::Json(p).into_response(),
        Err(e) => failure(
            StatusCode::UNPROCESSABLE_ENTITY,
            &format!("/api/pixel: {e}"),
        ),
    }
}

fn serde_urlencoded_query<T: serde::de::DeserializeOwned>(q: &str) -> Result<T, String> {
    axum::extract::Query::<T>::try_from_uri(
        &format!("/?{q}").parse::<Uri>().map_err(|e| e.to_string())?,
    )
    .map(|Query(t)| t)
    .map_err(|e| e.body_text())
}

#[derive(Serialize)]
struct Done {
    ok: bool,
    message: String,
}

/// The HTTP status of a refusal.
pub fn status_of(e: &CommandError) -> StatusCode {
    match e {
        CommandError::Request(RequestError::Malformed { .. }) => StatusCode::BAD_REQUEST,
        CommandError::Request(RequestError::Unknown { .. }) => StatusCode::NOT_FOUND,
        CommandError::Request(_) => StatusCode::UNPROCESSABLE_ENTITY,
        CommandError::Conflict(_) => StatusCode::CONFLICT,
        CommandError::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
    }
}

/// `POST /api/NAME`: parsed and checked here, carried out by the bridge.
async fn command(
    State(s): State<Arc<AppState>>,
    Path(name): Path<String>,
    headers: HeaderMap,
    uri: Uri,
    body: Bytes,
) -> Response {
    if let Err(r) = authorize_as(&s, &headers, &uri, true) {
        return r;
    }
    let parsed = command::parse(&name, &body, s.info.max_jog_deg, s.info.max_nudge_mm)
        .map_err(CommandError::from);
    let command = match parsed {
        Ok(c) => c,
        Err(e) => return failure(status_of(&e), &e.to_string()),
    };
    let (reply, answer) = oneshot::channel();
    if s.links
        .commands
        .send(Request { command, reply })
        .await
        .is_err()
    {
        return failure(StatusCode::SERVICE_UNAVAILABLE, "the panel is stopping");
    }
    match answer.await {
        Ok(Ok(message)) => axum::Json(Done { ok: true, message }).into_response(),
        Ok(Err(e)) => failure(status_of(&e), &e.to_string()),
        Err(_) => failure(StatusCode::SERVICE_UNAVAILABLE, "the panel is stopping"),
    }
}

fn fleet_of(s: &AppState) -> Result<&FleetLinks, Response> {
    s.fleet.as_ref().ok_or_else(|| {
        failure(
            StatusCode::NOT_FOUND,
            "no fleet: start the panel with --fleet-connect (and --fleet-ca, --fleet-auth)",
        )
    })
}

/// `GET /api/fleet`: every cell on the router, its mode, faults, task and joints.
async fn fleet_view(State(s): State<Arc<AppState>>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = authorize(&s, &headers, &uri) {
        return r;
    }
    match fleet_of(&s) {
        Ok(f) => {
            let json = f.view.borrow().clone();
            (
                [(header::CONTENT_TYPE, "application/json")],
                json.to_string(),
            )
                .into_response()
        }
        Err(r) => r,
    }
}

/// `GET /fleet/CELL/snapshot.jpg`: the cell's newest camera JPEG from its gateway.
async fn fleet_snapshot(
    State(s): State<Arc<AppState>>,
    Path(cell): Path<String>,
    headers: HeaderMap,
    uri: Uri,
) -> Response {
    if let Err(r) = authorize(&s, &headers, &uri) {
        return r;
    }
    let f = match fleet_of(&s) {
        Ok(f) => f,
        Err(r) => return r,
    };
    let jpeg = f.jpegs.borrow().get(&cell).cloned();
    match jpeg {
        Some(bytes) => (
            [
                (header::CONTENT_TYPE, "image/jpeg"),
                (header::CACHE_CONTROL, "no-store"),
            ],
            bytes,
        )
            .into_response(),
        None => failure(
            StatusCode::NOT_FOUND,
            &format!("cell {cell:?}: no camera image from its gateway yet"),
        ),
    }
}

/// `POST /api/fleet/CELL/COMMAND` (`stop`, `estop`, `task/pause`, `task/resume`,
/// `task/cancel`): a query to the cell's gateway; its reply as the answer (200 done, 409
/// refused by the cell, 504 no answer).
async fn fleet_command(
    State(s): State<Arc<AppState>>,
    Path((cell, command)): Path<(String, String)>,
    headers: HeaderMap,
    uri: Uri,
) -> Response {
    if let Err(r) = authorize_as(&s, &headers, &uri, true) {
        return r;
    }
    let f = match fleet_of(&s) {
        Ok(f) => f,
        Err(r) => return r,
    };
    let answer = match f.request(&cell, &command) {
        Ok(a) => a,
        Err(e) => return failure(StatusCode::UNPROCESSABLE_ENTITY, &e),
    };
    match answer.await {
        Ok(Ok(reply)) => {
            let status = if reply["ok"] == true {
                StatusCode::OK
            } else {
                StatusCode::CONFLICT
            };
            (status, axum::Json(reply)).into_response()
        }
        Ok(Err(why)) => failure(StatusCode::GATEWAY_TIMEOUT, &why),
        Err(_) => failure(
            StatusCode::SERVICE_UNAVAILABLE,
            "the fleet link has stopped",
        ),
    }
}
