//! The fleet tests' support (`tests/fleet.rs` and `tests/fleet_set.rs`, each using part of
//! it): a throwaway PKI made with the `openssl` CLI, the users files, the router, zenoh
//! clients and what they receive, and the operator panel's HTTP.

// Test support: every failure here is the failing test's panic, with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]
// Two test crates include this file, each using part of it.
#![allow(dead_code)]

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use system_tests::Proc;
use zenoh::{Session, Wait};

/// The throwaway PKI and the credentials files.
pub struct Pki {
    /// Where it all is (`a.txt`, `b.txt`, `s.txt`, `m.txt`: the gateways' credentials of cells
    /// A, B, S and M; `ops.txt`: the operator panel's; `roles.txt`: the router's roles).
    pub dir: tempfile::TempDir,
    /// The CA that signed the router's certificate.
    pub ca: PathBuf,
    /// A CA that signed nothing.
    pub other_ca: PathBuf,
    /// The router's certificate (127.0.0.1, localhost).
    pub cert: PathBuf,
    /// Its key.
    pub key: PathBuf,
    /// The router's users: `cell-a`, `cell-b`, `cell-s`, `cell-m`, `ops`.
    pub users: PathBuf,
}

fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl")
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the openssl CLI (Debian: apt-get install openssl)");
    assert!(
        out.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn self_signed_ca(dir: &Path, name: &str) {
    openssl(
        dir,
        &[
            "req",
            "-x509",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-days",
            "1",
            "-subj",
            "/CN=rexarm fleet test CA",
            "-keyout",
            &format!("{name}.key"),
            "-out",
            &format!("{name}.pem"),
        ],
    );
}

/// A CA, a server certificate it signs for 127.0.0.1 and localhost, a second CA that signs
/// nothing, and the users file (`cell-a`, `cell-b`, `ops`).
pub fn make_pki() -> Pki {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    self_signed_ca(d, "ca");
    self_signed_ca(d, "other_ca");
    openssl(
        d,
        &[
            "req",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-subj",
            "/CN=localhost",
            "-keyout",
            "server.key",
            "-out",
            "server.csr",
        ],
    );
    std::fs::write(
        d.join("ext.cnf"),
        "subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n\
         keyUsage=digitalSignature\nextendedKeyUsage=serverAuth\n",
    )
    .unwrap();
    openssl(
        d,
        &[
            "x509",
            "-req",
            "-in",
            "server.csr",
            "-CA",
            "ca.pem",
            "-CAkey",
            "ca.key",
            "-CAcreateserial",
            "-days",
            "1",
            "-extfile",
            "ext.cnf",
            "-out",
            "server.pem",
        ],
    );
    std::fs::write(d.join("a.txt"), "cell-a:pass-of-a\n").unwrap();
    std::fs::write(d.join("b.txt"), "cell-b:pass-of-b\n").unwrap();
    std::fs::write(d.join("ops.txt"), "ops:pass-of-ops\n").unwrap();
    std::fs::write(d.join("s.txt"), "cell-s:pass-of-s\n").unwrap();
    std::fs::write(d.join("m.txt"), "cell-m:pass-of-m\n").unwrap();
    std::fs::write(
        d.join("users.txt"),
        "cell-a:pass-of-a\ncell-b:pass-of-b\ncell-s:pass-of-s\ncell-m:pass-of-m\nops:pass-of-ops\n",
    )
    .unwrap();
    // zenoh's access control on the router: each cell user speaks only as its cell.
    std::fs::write(
        d.join("roles.txt"),
        "cell cell-a A\ncell cell-b B\ncell cell-s S\ncell cell-m M\noperator ops\n",
    )
    .unwrap();
    Pki {
        ca: d.join("ca.pem"),
        other_ca: d.join("other_ca.pem"),
        cert: d.join("server.pem"),
        key: d.join("server.key"),
        users: d.join("users.txt"),
        dir,
    }
}

pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

pub fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

pub fn start_router(pki: &Pki, endpoint: &str, log: &str) -> Proc {
    let mut router = Proc::spawn(
        "cell_router",
        &[
            "--listen",
            endpoint,
            "--cert",
            p(&pki.cert),
            "--key",
            p(&pki.key),
            "--users",
            p(&pki.users),
            "--roles",
            p(&pki.dir.path().join("roles.txt")),
        ],
        pki.dir.path().join(log),
    );
    router.wait_for_line("ready:", Duration::from_secs(20));
    router
}

/// A zenoh client of `endpoint` trusting `ca`, one attempt (no retry).
pub fn client(
    endpoint: &str,
    ca: &Path,
    credentials: Option<(&str, &str)>,
) -> zenoh::Result<Session> {
    let mut c = zenoh::Config::default();
    let mut set = |k: &str, v: Value| c.insert_json5(k, &v.to_string()).unwrap();
    set("mode", json!("client"));
    set("connect/endpoints", json!([endpoint]));
    set("connect/timeout_ms", json!(0));
    set("connect/exit_on_failure", json!(true));
    set("scouting/multicast/enabled", json!(false));
    set("transport/link/tls/root_ca_certificate", json!(p(ca)));
    if let Some((user, password)) = credentials {
        set("transport/auth/usrpwd/user", json!(user));
        set("transport/auth/usrpwd/password", json!(password));
    }
    zenoh::open(c).wait()
}

pub fn ops(endpoint: &str, pki: &Pki) -> Session {
    client(endpoint, &pki.ca, Some(("ops", "pass-of-ops"))).unwrap()
}

/// A zenoh subscriber with its FIFO.
pub type Sub =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// What `sub` receives within `d`: the keys.
pub fn keys_within(sub: &Sub, d: Duration) -> Vec<String> {
    let start = Instant::now();
    let mut keys = Vec::new();
    while start.elapsed() < d {
        if let Ok(Some(s)) = sub.recv_timeout(Duration::from_millis(20)) {
            keys.push(s.key_expr().as_str().to_owned());
        }
    }
    keys
}

/// The payloads of the replies to `key` within `d`.
pub fn replies_within(session: &Session, key: &str, d: Duration) -> Vec<String> {
    let replies = session.get(key).timeout(d).wait().unwrap();
    let mut out = Vec::new();
    while let Ok(r) = replies.recv() {
        if let Ok(s) = r.result() {
            out.push(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned());
        }
    }
    out
}

/// One HTTP request to the operator panel at `addr`: (status, JSON body).
pub fn panel(addr: &str, method: &str, path: &str) -> (u16, Value) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(15))).unwrap();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let text = String::from_utf8_lossy(&raw);
    let (head, body) = text.split_once("\r\n\r\n").unwrap();
    let status = head.split(' ').nth(1).unwrap().parse().unwrap();
    (status, serde_json::from_str(body).unwrap_or(Value::Null))
}
