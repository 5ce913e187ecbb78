//! The operator panel's test set: the virtual cell, the servo loop and camera_ingest on an
//! isolated namespace, the panel beside them on port 0, and a plain HTTP/1.1 client.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::time::Duration;

use shared_types::services::ServiceNames;
use system_tests::{Proc, test_cell_file};

/// One HTTP/1.1 exchange: status, head and body (chunked bodies decoded).
pub struct Reply {
    pub status: u16,
    pub head: String,
    pub body: Vec<u8>,
}

impl Reply {
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.text()))
    }
}

/// One request on its own connection (`Connection: close`); the whole reply.
pub fn request(
    addr: &str,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> Reply {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    req.push_str(body);
    s.write_all(req.as_bytes()).unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    parse_reply(&raw)
}

/// Splits a raw HTTP/1.1 reply into its status, head and (dechunked) body.
pub fn parse_reply(raw: &[u8]) -> Reply {
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .unwrap_or_else(|| panic!("no HTTP head in {:?}", String::from_utf8_lossy(raw)));
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let status = head.split(' ').nth(1).unwrap().parse().unwrap();
    let rest = &raw[split + 4..];
    let body = if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        dechunk(rest)
    } else {
        rest.to_vec()
    };
    Reply { status, head, body }
}

/// Decodes a chunked body (as far as it goes).
fn dechunk(mut rest: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(eol) = rest.windows(2).position(|w| w == b"\r\n") {
        let size_text = String::from_utf8_lossy(&rest[..eol]);
        let Ok(size) = usize::from_str_radix(size_text.trim(), 16) else {
            break;
        };
        let start = eol + 2;
        if size == 0 || rest.len() < start + size {
            out.extend_from_slice(&rest[start.min(rest.len())..rest.len().min(start + size)]);
            break;
        }
        out.extend_from_slice(&rest[start..start + size]);
        rest = &rest[(start + size + 2).min(rest.len())..];
    }
    out
}

/// The address in the panel's `ready:` line.
pub fn panel_addr(panel: &mut Proc) -> String {
    panel.wait_for_line("ready: operator_panel on http://", Duration::from_secs(20));
    let log = panel.log_text();
    let at = log.find("http://").unwrap() + "http://".len();
    log[at..].split('/').next().unwrap().to_owned()
}

/// A running set; its processes are stopped when it drops.
pub struct Set {
    _cell: Proc,
    _servo: Proc,
    _camera: Proc,
    pub names: ServiceNames,
    pub config: String,
    _dir: tempfile::TempDir,
}

/// Starts the set on its own namespace (`tag`), each process ready.
pub fn start_set(tag: &str) -> Set {
    let names = ServiceNames::isolated(tag).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().to_str().unwrap().to_owned();
    let config = test_cell_file(dir.path());
    let ns = names.namespace();
    let mut cell = Proc::spawn(
        "virtual_cell",
        &[
            "--config",
            &config,
            "--run-dir",
            &run_dir,
            "--namespace",
            ns,
            "--arduino-boot-ms",
            "300",
        ],
        dir.path().join("virtual_cell.log"),
    );
    cell.wait_for_line("ready:", Duration::from_secs(30));
    let ports = Path::new(&run_dir).join("ports.toml");
    let mut servo = Proc::spawn(
        "servo_loop",
        &[
            "--config",
            &config,
            "--ports",
            ports.to_str().unwrap(),
            "--namespace",
            ns,
        ],
        dir.path().join("servo_loop.log"),
    );
    servo.wait_for_line("ready:", Duration::from_secs(30));
    let mut camera = Proc::spawn(
        "camera_ingest",
        &[
            "--config",
            &config,
            "--namespace",
            ns,
            "--source",
            "virtual",
        ],
        dir.path().join("camera_ingest.log"),
    );
    camera.wait_for_line("ready:", Duration::from_secs(30));
    Set {
        _cell: cell,
        _servo: servo,
        _camera: camera,
        names,
        config,
        _dir: dir,
    }
}

/// Starts `operator_panel --listen 127.0.0.1:0` beside `set`, logging into `dir`; the panel and
/// its address.
pub fn start_panel(set: &Set, dir: &Path) -> (Proc, String) {
    let mut panel = Proc::spawn(
        "operator_panel",
        &[
            "--config",
            &set.config,
            "--namespace",
            set.names.namespace(),
            "--listen",
            "127.0.0.1:0",
        ],
        dir.join("operator_panel.log"),
    );
    let addr = panel_addr(&mut panel);
    (panel, addr)
}
