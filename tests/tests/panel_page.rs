//! The operator panel's page in a real browser (issue 16): Debian's headless chromium loads
//! `http://127.0.0.1:PORT/` from a panel beside a running set (the virtual cell, the servo loop,
//! camera_ingest, on their own namespace) and the test reads what a user would see:
//!
//! - the page's script connects to the event stream and keeps the live readouts filled: the
//!   joints in degrees (the arm's, as `/api/telemetry` has them), the mode, the servo loop's
//!   counters and lateness; the events keep coming (`#link`'s `data-events` and `data-seq`);
//! - both camera views draw frames, and the RGB one is not a single colour;
//! - STOP and E-STOP are in view, on top (nothing covers their middle), and STOP clicked in the
//!   page reaches the servo loop (the page's message log shows the panel's answer);
//! - E-STOP clicked drops the torque (the arm `estopped`), the way back appears, and its
//!   "torque on, holding the present pose" brings the arm back to `holding`;
//! - a screenshot (1280 x 900) is a PNG with many colours, saved in the test's temp dir (and
//!   copied to `$REXARM_PAGE_SCREENSHOT` when that is set).
//!
//! The browser is driven over the DevTools protocol on a pipe (tests/tests/common/chromium.rs),
//! so the test waits for the page's state instead of guessing a `--dump-dom` delay. Without
//! `chromium` on PATH the test fails naming the package. Run `cargo build --release --workspace
//! --bins` first (as `scripts/test` does).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashSet;
use std::time::Duration;

mod common;
use common::chromium::{self, Browser};
use common::panel::{request, start_panel, start_set};

/// What the page shows, read in the page: readouts, the bar's buttons, the camera's pixels.
const PROBE: &str = r##"(() => {
  const $ = (id) => document.getElementById(id);
  if (document.readyState === "loading" || !$("link")) return null; // not the page yet
  const box = (el) => {
    const r = el.getBoundingClientRect(), cs = getComputedStyle(el);
    const top = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
    return { text: el.textContent.trim(), width: r.width, height: r.height,
      in_view: r.width > 0 && r.height > 0 && r.top >= 0 && r.left >= 0 &&
        r.bottom <= innerHeight && r.right <= innerWidth,
      visible: cs.visibility === "visible" && cs.display !== "none" && Number(cs.opacity) > 0,
      on_top: top !== null && el.contains(top) };
  };
  const colours = (img) => {
    if (!img.complete || img.naturalWidth === 0) return 0;
    const c = document.createElement("canvas");
    c.width = 64; c.height = 48;
    const g = c.getContext("2d");
    g.drawImage(img, 0, 0, 64, 48);
    const px = g.getImageData(0, 0, 64, 48).data, seen = new Set();
    for (let i = 0; i < px.length; i += 4) seen.add((px[i] << 16) | (px[i + 1] << 8) | px[i + 2]);
    return seen.size;
  };
  const link = $("link");
  return {
    link: link.textContent, events: Number(link.dataset.events || 0),
    seq: Number(link.dataset.seq || 0), mode: $("mode").textContent,
    joints: [...document.querySelectorAll("#joints tbody td.q")].map((td) => td.textContent),
    counters: $("counters").textContent, lateness: $("lateness").textContent,
    rgb: { width: $("rgb").naturalWidth, colours: colours($("rgb")) },
    depth: { width: $("depth").naturalWidth, colours: colours($("depth")) },
    stop: box($("stop")), estop: box($("estop")),
    log: [...document.querySelectorAll("#log li")].map((li) => [li.textContent, li.className]),
  };
})()"##;

/// The number after `prefix` in `text` (`cycles 12345, ...` -> 12345).
fn number_after(text: &str, prefix: &str) -> f64 {
    let at = text
        .find(prefix)
        .unwrap_or_else(|| panic!("no {prefix:?} in {text:?}"))
        + prefix.len();
    let digits: String = text[at..]
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == '-')
        .collect();
    digits
        .parse()
        .unwrap_or_else(|e| panic!("{prefix:?} in {text:?}: {e}"))
}

/// A 1280 x 900 PNG, not of one colour: the distinct colours in it.
fn png_colours(bytes: &[u8]) -> (u32, u32, usize) {
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).unwrap();
    let samples = frame.color_type.samples();
    assert_eq!(frame.bit_depth, png::BitDepth::Eight);
    let colours: HashSet<&[u8]> = buf[..frame.buffer_size()]
        .chunks_exact(samples)
        .map(|px| &px[..samples.min(3)])
        .collect();
    (frame.width, frame.height, colours.len())
}

#[test]
fn the_page_shows_the_live_arm_and_its_stop_buttons_in_a_browser() {
    // Before the set: a machine without the browser fails here, naming the package.
    chromium::executable();
    let set = start_set("panel-page");
    let dir = tempfile::tempdir().unwrap();
    let (mut panel, addr) = start_panel(&set, dir.path());
    let mut browser = Browser::launch(dir.path(), 1280, 900);
    browser.open(&format!("http://{addr}/"));

    // The script connected, rendered a few events, and both camera views draw frames.
    let page = browser.wait_for(PROBE, Duration::from_secs(15), |p| {
        p["events"].as_u64() >= Some(3)
            && p["rgb"]["colours"].as_u64() > Some(1)
            && p["depth"]["width"].as_u64() > Some(0)
    });
    println!("the page: {page:#}");
    let telemetry = request(&addr, "GET", "/api/telemetry", &[], "").json();
    assert_eq!(page["link"], "events: live");
    assert_eq!(page["mode"], "holding");
    assert_eq!(page["mode"], telemetry["arm"]["mode"]);
    let joints: Vec<f64> = page["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| {
            q.as_str()
                .unwrap()
                .parse()
                .unwrap_or_else(|e| panic!("joint readout {q}: {e}"))
        })
        .collect();
    assert_eq!(joints.len(), 6, "{page}");
    for (j, shown) in joints.iter().enumerate() {
        // The arm holds still: the page's degrees are the API's, to the readout's 0.1.
        let api = telemetry["arm"]["joints_deg"][j].as_f64().unwrap();
        assert!(
            (shown - api).abs() < 0.5,
            "joint {j}: page {shown}, API {api}"
        );
    }
    let counters = page["counters"].as_str().unwrap();
    assert!(number_after(counters, "cycles ") > 0.0, "{counters}");
    assert!(counters.contains("overruns "), "{counters}");
    let lateness = page["lateness"].as_str().unwrap();
    assert!(lateness.ends_with(" us"), "{lateness}");
    assert!(number_after(lateness, "") >= 0.0, "{lateness}");

    // The events keep coming: a later look shows newer telemetry.
    std::thread::sleep(Duration::from_millis(300));
    let later = browser.eval(PROBE);
    assert!(
        later["events"].as_u64() > page["events"].as_u64()
            && later["seq"].as_u64() > page["seq"].as_u64(),
        "no new events: {} then {}",
        page["events"],
        later["events"]
    );

    // STOP and E-STOP: in the bar, in view, shown, nothing on top of them.
    for (id, label) in [("stop", "STOP"), ("estop", "E-STOP")] {
        let b = &page[id];
        assert!(b["text"].as_str().unwrap().starts_with(label), "{id}: {b}");
        assert_eq!(b["in_view"], true, "{id}: {b}");
        assert_eq!(b["visible"], true, "{id}: {b}");
        assert_eq!(b["on_top"], true, "{id}: {b}");
        assert!(b["height"].as_f64() >= Some(30.0), "{id}: {b}");
    }
    // STOP clicked in the page: its POST reaches the panel, which answers once the servo loop
    // holds; the answer lands in the page's message log.
    browser.eval(r#"document.getElementById("stop").click()"#);
    let after = browser.wait_for(PROBE, Duration::from_secs(5), |p| {
        p["log"]
            .as_array()
            .is_some_and(|l| l.iter().any(|e| e[0].as_str().unwrap().contains("stop: ")))
    });
    let answer = after["log"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e[0].as_str().unwrap().contains("stop: "))
        .unwrap();
    assert_ne!(answer[1], "err", "STOP from the page refused: {answer}");

    // E-STOP clicked in the page drops the torque (latched); the way back appears, and its
    // "torque on, holding the present pose" brings the arm back to holding, no restart.
    browser.eval(r#"document.getElementById("estop").click()"#);
    let mode = |addr: &str| {
        request(addr, "GET", "/api/telemetry", &[], "").json()["arm"]["mode"]
            .as_str()
            .unwrap_or("")
            .to_owned()
    };
    let start = std::time::Instant::now();
    while mode(&addr) != "estopped" {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "no e-stop: {}",
            mode(&addr)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let recover = r#"(() => { const r = document.getElementById("recover");
      return { hidden: r.hidden, why: document.getElementById("recover-why").textContent }; })()"#;
    let shown = browser.wait_for(recover, Duration::from_secs(5), |r| r["hidden"] == false);
    assert!(
        shown["why"].as_str().unwrap().contains("estopped"),
        "{shown}"
    );
    browser.eval(r#"document.getElementById("torque-on").click()"#);
    let start = std::time::Instant::now();
    while mode(&addr) != "holding" {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "not back: {}",
            mode(&addr)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    browser.wait_for(recover, Duration::from_secs(5), |r| r["hidden"] == true);

    // What the user sees, as a picture: the bar, the camera views, the arm's table.
    let png = browser.screenshot_png();
    let shot = dir.path().join("panel.png");
    std::fs::write(&shot, &png).unwrap();
    if let Some(keep) = std::env::var_os("REXARM_PAGE_SCREENSHOT") {
        std::fs::copy(&shot, keep).unwrap(); // a copy to look at: the temp dir goes with the test
    }
    let (width, height, colours) = png_colours(&png);
    println!(
        "screenshot {}: {width} x {height}, {} bytes, {colours} colours",
        shot.display(),
        png.len()
    );
    assert_eq!((width, height), (1280, 900));
    assert!(colours > 100, "{colours} colours in the screenshot");

    drop(browser);
    assert_eq!(panel.stop(), Some(0), "{}", panel.log_text());
}
