// rexarm operator panel: plain JS, no libraries. Telemetry over Server-Sent Events, the camera
// as MJPEG, commands as POSTs that work with the event stream down.
"use strict";

const params = new URLSearchParams(location.search);
let token = params.get("token") || sessionStorage.getItem("panel-token") || "";
if (token) sessionStorage.setItem("panel-token", token);
const withToken = (url) => token ? url + (url.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token) : url;
const $ = (id) => document.getElementById(id);
let info = null;
let last = null;
const trail = []; // [t_s, joints_deg[6], p99_us]

function log(text, error) {
  const li = document.createElement("li");
  li.textContent = new Date().toLocaleTimeString() + "  " + text;
  if (error) li.className = "err";
  $("log").prepend(li);
  while ($("log").children.length > 50) $("log").lastChild.remove();
}

async function post(name, body) {
  const headers = { "Content-Type": "application/json" };
  if (token) headers["Authorization"] = "Bearer " + token;
  try {
    const r = await fetch("/api/" + name, { method: "POST", headers, body: body ? JSON.stringify(body) : "" });
    const j = await r.json().catch(() => ({ ok: false, error: "HTTP " + r.status }));
    log(name + ": " + (j.ok ? j.message : j.error), !j.ok);
    return j;
  } catch (e) {
    log(name + ": " + e, true);
    return { ok: false };
  }
}

$("stop").onclick = () => post("stop");
$("estop").onclick = () => post("estop");
document.addEventListener("keydown", (e) => {
  if (e.target.tagName === "INPUT" && e.target.type !== "checkbox" && e.target.type !== "range") return;
  if (e.code === "Space") { e.preventDefault(); post("stop"); }
  if (e.code === "Escape") { e.preventDefault(); post("estop"); }
});
$("torque-on").onclick = () => post("torque-on");
$("resume").onclick = () => post("resume");
$("motion").onchange = async (e) => {
  const r = await post(e.target.checked ? "enable-motion" : "disable-motion");
  if (!r.ok) e.target.checked = false;
};
$("speed").oninput = (e) => { $("speed-v").textContent = e.target.value + " %"; };
$("speed").onchange = (e) => post("speed", { scale: Number(e.target.value) / 100 });
document.querySelectorAll("#nudges button[data-axis]").forEach((b) => {
  b.onclick = () => post("nudge", { [b.dataset.axis]: Number(b.dataset.sign) * Number($("nstep").value) });
});
$("teach-record").onclick = () => post("teach-record");
$("repeat").onclick = () => post("repeat");
$("teach-clear").onclick = () => post("teach-clear");
$("torque-off").onclick = () => post("torque-off");
let taughtShown = "";
function renderTaught(rows) {
  const key = JSON.stringify(rows);
  if (key === taughtShown) return;
  taughtShown = key;
  const body = $("taught").tBodies[0];
  body.innerHTML = "";
  rows.forEach((w, i) => {
    const tr = document.createElement("tr");
    tr.innerHTML = `<td>${i}</td><td>${w.joints_deg.map((d) => d.toFixed(1)).join(", ")}</td><td>${w.pump_on ? "on" : "off"}</td><td><button>delete</button></td>`;
    tr.querySelector("button").onclick = () => post("teach-delete", { index: i });
    body.appendChild(tr);
  });
}
$("task-start").onclick = () => {
  const task = $("task-kind").value;
  const colors = task === "pick-stack" ? $("task-colors").value.split(",").map((c) => c.trim()).filter(Boolean) : [];
  post("task-start", { task, colors });
};
$("task-pause").onclick = () => post("task-pause");
$("task-resume").onclick = () => post("task-resume");
$("task-cancel").onclick = () => post("task-cancel");
let taskLogSeq = 0;
function renderRun(run) {
  if (!run) return;
  let what = run.running ? `${run.running} running (pid ${run.pid})` : "none running";
  if (run.last) {
    const s = run.last.summary;
    what += ` · last: ${run.last.task} ${run.last.outcome}` +
      (s ? `, ${s.blocks_placed} placed in ${Number(s.duration_s).toFixed(1)} s` : "");
  }
  $("task-run").textContent = what;
  const fresh = run.log.filter((l) => l.seq > taskLogSeq);
  if (!fresh.length) return;
  taskLogSeq = fresh[fresh.length - 1].seq;
  const pre = $("task-log");
  pre.textContent += fresh.map((l) => l.text).join("\n") + "\n";
  const lines = pre.textContent.split("\n");
  if (lines.length > 200) pre.textContent = lines.slice(-200).join("\n");
  pre.scrollTop = pre.scrollHeight;
}
$("pump-on").onclick = () => post("pump", { on: true });
$("pump-off").onclick = () => post("pump", { on: false });
$("snap-rgb").href = withToken("/snapshot.jpg?view=rgb");
$("snap-depth").href = withToken("/snapshot.jpg?view=depth");

function buildJoints() {
  const body = $("joints").tBodies[0];
  info.joint_names.forEach((name, i) => {
    const tr = document.createElement("tr");
    const [lo, hi] = info.joint_limits_deg[i];
    tr.innerHTML = `<td>${i} ${name}</td><td class="q">-</td><td class="g">-</td><td class="s">-</td><td class="l">-</td><td>n/a</td>
      <td><button class="m">-</button><input type="range" class="sl" min="${lo.toFixed(0)}" max="${hi.toFixed(0)}" step="1"><button class="p">+</button></td>`;
    const step = () => Number($("step").value);
    tr.querySelector(".m").onclick = () => post("jog", { joint: i, delta_deg: -step() });
    tr.querySelector(".p").onclick = () => post("jog", { joint: i, delta_deg: step() });
    const sl = tr.querySelector(".sl");
    sl.title = `drag to a target, release to jog there (at most ${info.max_jog_deg} deg a move)`;
    sl.onpointerdown = () => { sl.dataset.dragging = "1"; };
    sl.onchange = () => {
      delete sl.dataset.dragging;
      if (!last || !last.arm) return;
      const d = Number(sl.value) - last.arm.joints_deg[i];
      const clamped = Math.max(-info.max_jog_deg, Math.min(info.max_jog_deg, d));
      post("jog", { joint: i, delta_deg: Number(clamped.toFixed(2)) });
    };
    body.appendChild(tr);
  });
}

const f1 = (v) => v.toFixed(1);
function render(t) {
  last = t;
  const a = t.arm, s = t.status;
  $("mode").textContent = a ? a.mode : (s ? s.mode : "no arm/state");
  $("faults").textContent = s && s.faults.length ? s.faults.join(", ") : "none";
  $("lease").textContent = !s ? "?" : s.lease.holder_id === 0 ? "nobody"
    : (s.lease.ours ? "this panel" : s.lease.holder_name) + ` (${s.lease.remaining_ms} ms)`;
  $("task").textContent = t.task ? `${t.task.task} ${t.task.step}, ${t.task.blocks_placed} placed: ${t.task.message}` : "-";
  $("motion").checked = t.panel.motion_enabled;
  if (document.activeElement !== $("speed")) {
    $("speed").value = Math.round(t.panel.speed_scale * 100);
    $("speed-v").textContent = Math.round(t.panel.speed_scale * 100) + " %";
  }
  const mode = a ? a.mode : "";
  const stuck = ["estopped", "torque-off", "faulted"].includes(mode);
  $("recover").hidden = !stuck;
  if (stuck) {
    $("recover-why").textContent = `The arm is ${mode}` + (s && s.faults.length ? ` (${s.faults.join(", ")})` : "") +
      (s && s.last_command_reject ? `. Last refusal: ${s.last_command_reject}` : "") + ". Never restart the program: come back here.";
  }
  const rows = $("joints").tBodies[0].rows;
  if (a) {
    for (let i = 0; i < rows.length; i++) {
      rows[i].querySelector(".q").textContent = f1(a.joints_deg[i]);
      rows[i].querySelector(".g").textContent = f1(a.goal_deg[i]);
      rows[i].querySelector(".s").textContent = f1(a.speed_deg_s[i]);
      rows[i].querySelector(".l").textContent = f1(a.load_pct[i]);
      const sl = rows[i].querySelector(".sl");
      if (!sl.dataset.dragging) sl.value = a.joints_deg[i];
    }
    const c = a.cup;
    $("cup").textContent = `x ${f1(c.x_mm)} y ${f1(c.y_mm)} z ${f1(c.z_mm)} mm, roll ${f1(c.roll_deg)} pitch ${f1(c.pitch_deg)} yaw ${f1(c.yaw_deg)} deg`;
    $("pump").textContent = (a.pump_on ? "on" : "off") + (a.pump_confirmed === null ? " (unconfirmed)" : a.pump_confirmed ? " (confirmed on)" : " (confirmed off)");
    $("plan").textContent = a.plan_id || "none";
  }
  const l = t.lateness;
  $("lateness").textContent = l ? `${f1(l.p50_us)} / ${f1(l.p99_us)} / ${f1(l.max_us)} us` : "-";
  if (s) {
    $("counters").textContent = `cycles ${s.cycles}, overruns ${s.overruns}, bus timeouts ${s.bus_timeouts}, checksum errors ${s.checksum_errors}, ` +
      `plans ${s.accepted_plans} accepted / ${s.rejected_plans} refused` + (s.last_reject ? ` (last: ${s.last_reject})` : "") +
      `, commands refused ${s.rejected_commands}`;
  }
  $("blocks-n").textContent = t.blocks.length;
  $("blocks-age").textContent = t.blocks_age_ms === null ? "-" : Math.round(t.blocks_age_ms) + " ms old";
  if (a) {
    trail.push([t.stamp_ns / 1e9, a.joints_deg.slice(), l ? l.p99_us : 0]);
    while (trail.length && trail[trail.length - 1][0] - trail[0][0] > 20) trail.shift();
  }
  renderTaught(t.taught || []);
  renderRun(t.run);
  drawOverlay(t);
  drawPlot();
}

const COLORS = { black: "#000", red: "#e00", orange: "#f80", yellow: "#ee0", green: "#0b0", blue: "#03f", violet: "#80f", pink: "#f6c" };
function drawOverlay(t) {
  const g = $("overlay").getContext("2d");
  g.clearRect(0, 0, 640, 480);
  g.lineWidth = 2; g.font = "12px sans-serif";
  for (const b of t.blocks) {
    g.strokeStyle = $("ov-color").checked ? (COLORS[b.color] || "#fff") : "#fff";
    if ($("ov-box").checked && b.corners_px.length === 4) {
      g.beginPath();
      b.corners_px.forEach(([u, v], k) => (k ? g.lineTo(u, v) : g.moveTo(u, v)));
      g.closePath(); g.stroke();
    }
    const label = [$("ov-color").checked ? b.color : "", $("ov-layer").checked ? "L" + b.layer : "", $("ov-yaw").checked ? f1(b.yaw_deg) + "°" : ""].filter(Boolean).join(" ");
    if (label) { g.fillStyle = "#fff"; g.fillText(label, b.u_px + 10, b.v_px - 10); }
  }
  if ($("ov-site").checked && info && info.stack_site_px) {
    const [u, v] = info.stack_site_px;
    g.strokeStyle = "#0ff"; g.beginPath(); g.arc(u, v, 14, 0, 2 * Math.PI); g.moveTo(u - 20, v); g.lineTo(u + 20, v); g.moveTo(u, v - 20); g.lineTo(u, v + 20); g.stroke();
    g.fillStyle = "#0ff"; g.fillText("stack site", u + 16, v + 16);
  }
}

const JOINT_COLORS = ["#e41a1c", "#377eb8", "#4daf4a", "#984ea3", "#ff7f00", "#a65628"];
function drawPlot() {
  const c = $("plot"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  if (trail.length < 2) return;
  const t1 = trail[trail.length - 1][0], t0 = t1 - 20;
  const x = (t) => ((t - t0) / 20) * c.width;
  const y = (d) => c.height / 2 - (d / 180) * (c.height / 2 - 4);
  g.strokeStyle = "#ccc"; g.beginPath(); g.moveTo(0, y(0)); g.lineTo(c.width, y(0)); g.stroke();
  for (let j = 0; j < 6; j++) {
    g.strokeStyle = JOINT_COLORS[j]; g.beginPath();
    trail.forEach(([t, q], k) => (k ? g.lineTo(x(t), y(q[j])) : g.moveTo(x(t), y(q[j]))));
    g.stroke();
  }
  const maxL = Math.max(100, ...trail.map((h) => h[2]));
  g.setLineDash([4, 3]); g.strokeStyle = "#555"; g.beginPath();
  trail.forEach(([t, , l], k) => { const yy = c.height - (l / maxL) * (c.height - 4); k ? g.lineTo(x(t), yy) : g.moveTo(x(t), yy); });
  g.stroke(); g.setLineDash([]);
  g.fillStyle = "#555"; g.fillText(`${Math.round(maxL)} us`, c.width - 50, 12);
}

let pixelBusy = false;
function pointer(view) {
  return async (e) => {
    if (pixelBusy) return;
    const r = e.target.getBoundingClientRect();
    const u = Math.round(((e.clientX - r.left) / r.width) * 640), v = Math.round(((e.clientY - r.top) / r.height) * 480);
    pixelBusy = true;
    try {
      const res = await fetch(withToken(`/api/pixel?view=${view}&u=${u}&v=${v}`));
      const p = await res.json();
      $("pointer").textContent = p.error ? p.error : `under the mouse (${view}): pixel (${p.u_px}, ${p.v_px}), depth ${p.depth_raw === null ? "none" : p.depth_raw + " raw"}, ` +
        (p.world_mm ? `world x ${f1(p.world_mm[0])} y ${f1(p.world_mm[1])} z ${f1(p.world_mm[2])} mm` : p.note);
    } catch (err) { /* the next move asks again */ }
    setTimeout(() => { pixelBusy = false; }, 100);
  };
}
$("overlay").onmousemove = pointer("rgb");
// Click a block, then a spot on the board: a place task (the panel checks the reach first).
const PICK_HINT = "click a block in the RGB view, then the spot on the board: a place task moves it there";
let chosen = null;
$("overlay").onclick = async (e) => {
  const r = e.target.getBoundingClientRect();
  const u = ((e.clientX - r.left) / r.width) * 640, v = ((e.clientY - r.top) / r.height) * 480;
  if (!chosen) {
    let best = null;
    for (const b of (last ? last.blocks : [])) {
      const d = Math.hypot(b.u_px - u, b.v_px - v);
      if (d < 30 && (!best || d < best.d)) best = { d, color: b.color };
    }
    if (!best) { log("place: click on a block first (none within 30 px)", true); return; }
    chosen = best.color;
    $("pick-hint").textContent = `${chosen} chosen: now click where it goes (click a block again to choose another)`;
    return;
  }
  const color = chosen;
  chosen = null;
  $("pick-hint").textContent = PICK_HINT;
  try {
    const res = await fetch(withToken(`/api/pixel?view=rgb&u=${Math.round(u)}&v=${Math.round(v)}`));
    const p = await res.json();
    // The spot on the board under the click (the ray meeting the board: no depth needed).
    if (!p.board_mm) { log("place: no board spot there: " + (p.note || p.error), true); return; }
    post("task-start", { task: "place", colors: [color], to_mm: [Number(p.board_mm[0].toFixed(1)), Number(p.board_mm[1].toFixed(1))] });
  } catch (err) { log("place: " + err, true); }
};
$("depth").onmousemove = pointer("depth");

function connect() {
  const es = new EventSource(withToken("/api/events"));
  es.addEventListener("telemetry", (e) => {
    const t = JSON.parse(e.data), link = $("link");
    link.textContent = "events: live"; link.className = "up";
    render(t);
    // For the page test (tests/tests/panel_page.rs): how many events were rendered, the newest seq.
    link.dataset.events = Number(link.dataset.events || 0) + 1;
    link.dataset.seq = t.seq;
  });
  es.onerror = () => { $("link").textContent = "events: down (commands still work)"; $("link").className = "down"; };
}

// The fleet (panel started with --fleet-connect): every cell on the router, one of them open.
let fleetOpen = null;
async function fleetPost(command) {
  if (!fleetOpen) return;
  await post("fleet/" + encodeURIComponent(fleetOpen) + "/" + command);
}
$("fleet-stop").onclick = () => fleetPost("stop");
$("fleet-estop").onclick = () => fleetPost("estop");
$("fleet-pause").onclick = () => fleetPost("task/pause");
$("fleet-resume").onclick = () => fleetPost("task/resume");
$("fleet-cancel").onclick = () => fleetPost("task/cancel");
function renderFleet(v) {
  $("fleet-router").textContent = v.router + (v.connected ? " (connected)" : " (not connected)");
  const body = $("fleet-cells").tBodies[0];
  body.replaceChildren();
  for (const c of v.cells) {
    const tr = body.insertRow();
    tr.dataset.cell = c.cell;
    const cells = [c.cell, c.alive ? "alive" : "gone", c.mode ?? "-", c.faults ?? "-", c.task ?? "-",
      c.step ?? "-", c.blocks_placed ?? "-", c.age_ms == null ? "-" : (c.age_ms / 1000).toFixed(1) + " s ago"];
    for (const text of cells) tr.insertCell().textContent = text;
    if (!c.fresh) tr.className = "stale";
    const b = document.createElement("button");
    b.textContent = "open";
    b.onclick = () => { fleetOpen = c.cell; $("fleet-open").hidden = false; $("fleet-name").textContent = c.cell; };
    tr.insertCell().append(b);
    if (c.cell === fleetOpen) {
      const joints = c.joints_deg ? c.joints_deg.map((d) => d.toFixed(1)).join(", ") : "-";
      $("fleet-detail").textContent = `joints ${joints} deg · lease ${c.lease_holder ?? "nobody"} · blocks seen ${c.blocks_seen ?? "-"} · ${c.message ?? ""}`;
      if (c.jpegs) $("fleet-img").src = withToken(`/fleet/${encodeURIComponent(c.cell)}/snapshot.jpg?n=${c.jpegs}`);
    }
  }
  $("fleet").dataset.cells = v.cells.map((c) => c.cell).join(",");
}
async function pollFleet() {
  try {
    const r = await fetch(withToken("/api/fleet"));
    if (r.ok) renderFleet(await r.json());
  } catch (e) { /* the next poll tries again */ }
  setTimeout(pollFleet, 1000);
}

async function start() {
  let r = await fetch(withToken("/api/info"));
  if (r.status === 401) {
    token = prompt("This panel needs its token:") || "";
    sessionStorage.setItem("panel-token", token);
    r = await fetch(withToken("/api/info"));
  }
  if (!r.ok) { log("info: HTTP " + r.status, true); return; }
  info = await r.json();
  buildJoints();
  $("rgb").src = withToken("/video/rgb.mjpg");
  $("depth").src = withToken("/video/depth.mjpg");
  connect();
  if (info.fleet) { $("fleet").hidden = false; pollFleet(); }
  log("panel ready: " + (info.calibration ? "calibration " + info.calibration : "no calibration (no world coordinates)"));
}
start();
