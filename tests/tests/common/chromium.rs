//! Debian's headless chromium, driven over the DevTools protocol on a pipe
//! (`--remote-debugging-pipe`: commands go in on the browser's fd 3, replies and events come out
//! on its fd 4, each a JSON message ended by a NUL). A page test can then wait for a condition in
//! the page instead of guessing how long `--dump-dom` should wait: a live MJPEG image and an
//! event stream never finish loading, so the page's load event says nothing.

use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

/// The Debian package that provides the browser (in `REXARM_APT_PACKAGES`, scripts/lib/setup.sh).
pub const PACKAGE: &str = "chromium";

/// How long one DevTools command may take before the test fails naming it.
const CALL_TIMEOUT: Duration = Duration::from_secs(15);

/// The browser's executable on `PATH`.
///
/// # Panics
/// When there is none: the message names the package and how to install it (a page test must
/// not pass silently on a machine without a browser).
pub fn executable() -> PathBuf {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|dir| dir.join("chromium"))
        .find(|p| p.is_file())
        .unwrap_or_else(|| {
            panic!(
                "no `chromium` on PATH: the page test needs Debian's `{PACKAGE}` package \
                 (`sudo apt-get install --no-install-recommends {PACKAGE}`, or run scripts/test, \
                 which installs REXARM_APT_PACKAGES from scripts/lib/setup.sh)"
            )
        })
}

/// A headless chromium with one page open, stopped when dropped.
pub struct Browser {
    child: Child,
    to_browser: File,
    from_browser: Receiver<Value>,
    next_id: u64,
    session: Option<String>,
    viewport: (u32, u32),
    log: PathBuf,
}

/// Two pipes' ends: (read, write), close-on-exec.
fn pipe() -> (OwnedFd, OwnedFd) {
    let mut fds = [0; 2];
    // SAFETY: `fds` has room for the two descriptors pipe2 writes.
    let rc = unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) };
    assert_eq!(rc, 0, "pipe2: {}", std::io::Error::last_os_error());
    // SAFETY: pipe2 succeeded, so both descriptors are open and owned by nobody else.
    unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) }
}

impl Browser {
    /// Starts chromium headless with its profile and log in `dir`; pages open with a viewport
    /// of `width` x `height` CSS pixels (`--window-size` alone leaves the page less: it counts
    /// the window's frame).
    pub fn launch(dir: &Path, width: u32, height: u32) -> Self {
        let exe = executable();
        let profile = dir.join("chromium-profile");
        std::fs::create_dir_all(&profile).unwrap();
        let log = dir.join("chromium.log");
        let log_file = File::create(&log).unwrap();
        let (cmd_read, cmd_write) = pipe();
        let (reply_read, reply_write) = pipe();
        let (cmd_fd, reply_fd) = (cmd_read.as_raw_fd(), reply_write.as_raw_fd());
        let mut command = Command::new(&exe);
        command
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--no-default-browser-check",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--mute-audio",
                "--hide-scrollbars",
                "--remote-debugging-pipe",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg(format!("--window-size={width},{height}"))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(log_file.try_clone().unwrap())
            .stderr(log_file);
        // SAFETY: only async-signal-safe calls (fcntl, dup2) between fork and exec. The ends are
        // first copied above fd 10 so that moving one to 3 cannot overwrite the other; dup2
        // leaves the copies at 3 and 4 without close-on-exec.
        unsafe {
            command.pre_exec(move || {
                let cmd = libc::fcntl(cmd_fd, libc::F_DUPFD_CLOEXEC, 10);
                let reply = libc::fcntl(reply_fd, libc::F_DUPFD_CLOEXEC, 10);
                if cmd < 0 || reply < 0 || libc::dup2(cmd, 3) < 0 || libc::dup2(reply, 4) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = command
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", exe.display()));
        // The browser's ends now live in the child only: without closing ours, a browser that
        // dies would never show as end of file.
        drop((cmd_read, reply_write));
        let (tx, from_browser) = channel();
        let mut reader = BufReader::new(File::from(reply_read));
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            while matches!(reader.read_until(0, &mut buf), Ok(n) if n > 0) {
                if buf.last() == Some(&0) {
                    buf.pop();
                }
                if let Ok(v) = serde_json::from_slice::<Value>(&buf)
                    && tx.send(v).is_err()
                {
                    break;
                }
                buf.clear();
            }
        });
        Self {
            child,
            to_browser: File::from(cmd_write),
            from_browser,
            next_id: 1,
            session: None,
            viewport: (width, height),
            log,
        }
    }

    /// The browser's own log (stderr), for a failure's message.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Sends one DevTools command (to the page once one is open) and waits for its result.
    ///
    /// # Panics
    /// On an error reply, a browser that exits, or no reply within 15 s.
    pub fn call(&mut self, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let mut msg = json!({"id": id, "method": method, "params": params});
        if let Some(s) = &self.session {
            msg["sessionId"] = json!(s);
        }
        let mut bytes = serde_json::to_vec(&msg).unwrap();
        bytes.push(0);
        self.to_browser
            .write_all(&bytes)
            .unwrap_or_else(|e| panic!("{method}: chromium gone ({e}):\n{}", self.log_text()));
        let deadline = Instant::now() + CALL_TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.from_browser.recv_timeout(left) {
                Ok(reply) if reply["id"] == id => {
                    assert!(reply.get("error").is_none(), "{method}: {reply}");
                    return reply["result"].clone();
                }
                Ok(_event) => {}
                Err(RecvTimeoutError::Timeout) => {
                    panic!(
                        "{method}: no reply in {CALL_TIMEOUT:?}:\n{}",
                        self.log_text()
                    )
                }
                Err(RecvTimeoutError::Disconnected) => {
                    panic!("{method}: chromium exited:\n{}", self.log_text())
                }
            }
        }
    }

    /// Opens `url` in a new page; later calls go to that page.
    pub fn open(&mut self, url: &str) {
        let target = self.call("Target.createTarget", json!({"url": url}));
        let target_id = target["targetId"].as_str().unwrap().to_owned();
        let attached = self.call(
            "Target.attachToTarget",
            json!({"targetId": target_id, "flatten": true}),
        );
        self.session = Some(attached["sessionId"].as_str().unwrap().to_owned());
        let (width, height) = self.viewport;
        self.call(
            "Emulation.setDeviceMetricsOverride",
            json!({"width": width, "height": height, "deviceScaleFactor": 1, "mobile": false}),
        );
    }

    /// The value of a JavaScript expression in the page (a promise is awaited).
    ///
    /// # Panics
    /// When the expression throws.
    pub fn eval(&mut self, expression: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expression, "returnByValue": true, "awaitPromise": true}),
        );
        assert!(
            r.get("exceptionDetails").is_none(),
            "{expression}: {}",
            r["exceptionDetails"]
        );
        r["result"]["value"].clone()
    }

    /// Polls `expression` every 100 ms until `done` accepts its value; the value.
    ///
    /// # Panics
    /// When `timeout` passes first: the message carries the last value.
    pub fn wait_for(
        &mut self,
        expression: &str,
        timeout: Duration,
        mut done: impl FnMut(&Value) -> bool,
    ) -> Value {
        let start = Instant::now();
        loop {
            let v = self.eval(expression);
            if done(&v) {
                return v;
            }
            assert!(
                start.elapsed() < timeout,
                "not within {timeout:?}; the page shows {v:#}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A PNG of the page's viewport as it is drawn now.
    pub fn screenshot_png(&mut self) -> Vec<u8> {
        let shot = self.call("Page.captureScreenshot", json!({"format": "png"}));
        base64_decode(shot["data"].as_str().unwrap())
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        // Ask politely, then make sure: a test must not leave a browser behind.
        let close = b"{\"id\":0,\"method\":\"Browser.close\"}\0";
        let _ = self.to_browser.write_all(close);
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(3) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Standard base64 (as DevTools sends binary data), padding and whitespace ignored.
fn base64_decode(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c:?}"),
    };
    let digits: Vec<u8> = text
        .bytes()
        .filter(|c| !c.is_ascii_whitespace() && *c != b'=')
        .map(value)
        .collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &d)| n | u32::from(d) << (18 - 6 * i));
        out.extend_from_slice(&n.to_be_bytes()[1..chunk.len()]);
    }
    out
}

#[test]
fn base64_decodes_what_devtools_sends() {
    assert_eq!(base64_decode("aGVsbG8="), b"hello");
    assert_eq!(base64_decode("aGVsbG8h"), b"hello!");
    assert_eq!(base64_decode("aGk="), b"hi");
    assert_eq!(base64_decode(""), b"");
}
