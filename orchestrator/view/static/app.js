// Spotter's operator page: plain DOM and SVG, no framework, no build step, no CDN.
// State arrives from /api/state once, then as Server-Sent Events from /events.
"use strict";
const SVG = "http://www.w3.org/2000/svg";
const S = { operator: null, site: {}, runs: {}, robots: {}, current: null };
window.__latency = [];   // seconds from a transition in the tree to its drawing here
window.__latencyDetail = [];  // [node, status, tick, arrived - t, drawn - t] per transition
window.__seen = {};      // node id -> statuses drawn, in order (for tests)
window.__dplot = [];     // [points in the D plot, when drawn (s)] each time the number changed
let pendingLatency = [];

function el(tag, attrs, parent, text) {
  const e = document.createElementNS(SVG, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  if (parent) parent.appendChild(e);
  return e;
}
function html(tag, attrs, parent, text) {
  const e = document.createElement(tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  if (parent) parent.appendChild(e);
  return e;
}
function newRun(id) {
  return { run_id: id, tree: null, status: {}, was: {}, feedback: {}, blackboard: {}, views: { views: [] },
           estimate: null, outcome: null, poses: {}, waiting: {}, log: [], alive: false, viewPoses: [] };
}
function run(id) { return S.runs[id] || (S.runs[id] = newRun(id)); }

function applyEvents(r, events) {
  for (const e of events) {
    if (e.type === "status") {
      const id = e.id || e.node;
      // Live events name IDLE as py_trees does (INVALID); a record's events.jsonl as BT.CPP does.
      if (e.status === "IDLE") e.status = "INVALID";
      r.status[id] = e.status;
      // Reset to IDLE, the node keeps showing what it returned, faded, as Groot2 shows BT.CPP's
      // "idle, was SUCCESS".
      if (e.status === "INVALID" && (e.previous === "SUCCESS" || e.previous === "FAILURE")) r.was[id] = e.previous;
      else delete r.was[id];
      if (e.status !== "RUNNING") delete r.waiting[e.node];
      e._arrived = Date.now() / 1000;
      pendingLatency.push(e);
    } else if (e.type === "feedback") r.feedback[e.node] = { feedback: e.feedback, progress: e.progress };
    else if (e.type === "blackboard") r.blackboard[e.key] = e.value;
    else if (e.type === "pose") {
      (r.poses[e.robot] = r.poses[e.robot] || []).push([e.t, e.x_m, e.y_m, e.yaw_rad]);
    } else if (e.type === "operator_wait") r.waiting[e.node] = { prompt: e.prompt, deadline_t: e.deadline_t };
    else if (e.type === "operator_answer") delete r.waiting[e.node];
    else if (e.type === "end" && !r.outcome) r.outcome = { outcome: e.outcome, reason: e.reason };
    if (e.type !== "pose" && e.type !== "blackboard") { r.log.push(e); if (r.log.length > 300) r.log.shift(); }
  }
}

function onMessage(m) {
  if (m.kind === "robot") { S.robots[m.payload.name] = m.payload; return schedule(); }
  if (m.kind === "camera") return showFrame(m.payload);
  const r = run(m.run);
  if (m.kind === "state") { Object.assign(r, m.payload, { alive: r.alive, viewPoses: r.viewPoses }); }
  else if (m.kind === "alive") r.alive = m.payload;
  else if (m.kind === "tree") r.tree = m.payload;
  else if (m.kind === "events") applyEvents(r, m.payload);
  else if (m.kind === "views") {
    // Where the monitor stood when each view was measured, for the map.
    const mon = Object.entries((r.tree && r.tree.site && r.tree.site.robots) || S.site.robots || {})
      .find(([, role]) => role === "monitor");
    const p = mon && r.poses[mon[0]] && r.poses[mon[0]].slice(-1)[0];
    while (r.viewPoses.length < m.payload.views.length) r.viewPoses.push(p || null);
    r.views = m.payload;
  }
  else if (m.kind === "estimate") r.estimate = m.payload;
  else if (m.kind === "outcome") r.outcome = m.payload;
  if (!S.current || (!S.runs[S.current].alive && r.alive)) S.current = m.run;
  schedule();
}

let scheduled = false;
function schedule() {
  if (scheduled) return;
  scheduled = true;
  setTimeout(() => { scheduled = false; render(); }, 0);
}

function render() {
  document.getElementById("site").textContent = S.site.name ? "· " + S.site.name : "";
  document.getElementById("who").textContent = S.operator ? "operator " + S.operator : "viewer (read only)";
  renderRuns();
  const r = S.current && S.runs[S.current];
  if (r) { renderTree(r); renderMap(r); renderD(r); renderLog(r); renderApprovals(r); renderOutcome(r); }
  renderRobots(r);
  const stop = document.getElementById("stop");
  stop.hidden = !(S.operator && r && r.alive && !r.outcome);
  const now = Date.now() / 1000;
  for (const e of pendingLatency) {
    window.__latency.push(now - e.t);
    window.__latencyDetail.push([e.node, e.status, e.tick, e._arrived - e.t, now - e.t]);
    (window.__seen[e.id || e.node] = window.__seen[e.id || e.node] || []).push(e.status);
  }
  pendingLatency = [];
}

function renderRuns() {
  const sel = document.getElementById("runs");
  const ids = Object.keys(S.runs);
  if (sel.options.length !== ids.length || [...sel.options].some((o, i) => o.value !== ids[i])) {
    sel.innerHTML = "";
    for (const id of ids) html("option", { value: id }, sel, id);
  }
  for (const o of sel.options) {
    const r = S.runs[o.value];
    o.textContent = o.value + (r.outcome ? " · " + r.outcome.outcome : r.alive ? " · running" : "");
  }
  sel.value = S.current || "";
}

function short(name) { return name.split(".").pop(); }

function renderTree(r) {
  const svg = document.getElementById("tree");
  svg.innerHTML = "";
  if (!r.tree) return;
  const B = r.tree.behaviours, W = 150, H = 64;
  let next = 0; const pos = {};
  (function place(id, depth) {
    const kids = B[id].children;
    kids.forEach(k => place(k, depth + 1));
    pos[id] = { x: kids.length ? (pos[kids[0]].x + pos[kids[kids.length - 1]].x) / 2 : next++ * W, y: depth * H };
  })(r.tree.root, 0);
  const maxY = Math.max(...Object.values(pos).map(p => p.y));
  svg.setAttribute("viewBox", `-10 -10 ${next * W + 10} ${maxY + H + 20}`);
  svg.setAttribute("width", "100%");  // scaled to the panel: a wide tree stays whole
  const status = id => r.status[id] || "INVALID";
  for (const id in B) for (const k of B[id].children) {
    const a = pos[id], b = pos[k];
    el("path", { class: "edge " + status(k), d: `M${a.x + 65},${a.y + 30} C${a.x + 65},${a.y + 45} ${b.x + 65},${b.y - 15} ${b.x + 65},${b.y}` }, svg);
  }
  for (const id in B) {
    const n = B[id], p = pos[id];
    const was = r.was[id] ? " was-" + r.was[id] : "";
    const g = el("g", { class: "node " + status(id) + was, "data-id": id, "data-status": status(id), transform: `translate(${p.x},${p.y})` }, svg);
    el("rect", { width: 130, height: 30 }, g);
    el("text", { x: 4, y: 12 }, g, n.kind);
    el("text", { x: 4, y: 25, "font-weight": "bold" }, g, short(n.name).slice(0, 22));
    const fb = r.feedback[id];
    if (!n.children.length && status(id) === "RUNNING" && fb) {
      const frac = fb.progress && typeof fb.progress.fraction === "number" ? fb.progress.fraction
        : fb.progress && fb.progress.total ? fb.progress.done / fb.progress.total : null;
      if (frac !== null) {
        el("rect", { class: "progress-bg", y: 33, width: 130, height: 6, fill: "#ddd" }, g);
        el("rect", { class: "progress", y: 33, width: 130 * Math.max(0, Math.min(1, frac)), height: 6, fill: "#f57f17" }, g);
      }
      el("text", { x: 0, y: 50, "font-size": 9 }, g, (fb.feedback || "").slice(0, 40));
    }
  }
}

function runningLeafOf(r, robot) {
  if (!r || !r.tree) return null;
  for (const id in r.tree.behaviours) {
    const n = r.tree.behaviours[id];
    if (!n.children.length && r.status[id] === "RUNNING" && n.data && n.data.ports && n.data.ports.robot === robot) return id;
  }
  return null;
}

function renderRobots(r) {
  const box = document.getElementById("robots");
  box.innerHTML = "";
  const names = new Set([...Object.keys(S.site.robots || {}), ...Object.keys(S.robots)]);
  for (const name of names) {
    const a = S.robots[name] || {};
    const path = r && r.poses[name];
    const pose = a.pose || (path && path.length ? path[path.length - 1].slice(1) : null);
    const leaf = runningLeafOf(r, name);
    const fb = leaf && r.feedback[leaf];
    const alive = S.robots[name] ? a.alive : null;
    const card = html("div", { class: "robot" + (alive === false ? " gone" : ""), "data-robot": name }, box);
    html("b", {}, card, name + " ");
    html("span", {}, card, ((S.site.robots || {})[name] || a.role || "") + " · " +
      (alive === null ? "in the run's process" : alive ? "alive" : "gone"));
    html("div", {}, card, "pose " + (pose ? `x ${pose[0].toFixed(2)} m, y ${pose[1].toFixed(2)} m, yaw ${(pose[2] * 57.2958).toFixed(0)}°` : "unknown"));
    if (alive === false) {  // its last state is stale: the goal and owner it showed are not known now
      html("div", {}, card, "goal unknown (robot gone)");
      html("div", {}, card, "owner run unknown");
      continue;
    }
    html("div", {}, card, "goal " + (leaf ? short(leaf) : (a.active_goals || []).join(", ") || "none") +
      (fb && fb.feedback ? " · " + fb.feedback : ""));
    html("div", {}, card, "owner run " + (a.owner || (r && r.alive && leaf ? r.run_id : "none")));
  }
}

function renderMap(r) {
  const svg = document.getElementById("map");
  svg.innerHTML = "";
  const site = (r.tree && r.tree.site) || S.site;
  const g = el("g", { transform: "scale(1,-1)" }, svg);
  const pts = [];
  for (const t of site.tables || []) {
    const deg = t.yaw_rad * 57.2958;
    el("rect", { x: -t.length_m / 2, y: -t.width_m / 2, width: t.length_m, height: t.width_m, fill: "#d7ccc8",
                 transform: `translate(${t.x_m},${t.y_m}) rotate(${deg})` }, g);
    pts.push([t.x_m - t.length_m, t.y_m - t.length_m], [t.x_m + t.length_m, t.y_m + t.length_m]);
  }
  for (const [n, s] of Object.entries(site.spots || {})) {
    el("circle", { class: "spot", cx: s[0], cy: s[1], r: 0.06, fill: "none", stroke: "#1565c0", "stroke-width": 0.02 }, g);
    pts.push(s);
  }
  const colours = ["#e53935", "#43a047", "#1e88e5", "#8e24aa"];
  const named = Object.keys(site.robots || {});  // a robot keeps its colour, whoever moved first
  Object.entries(r.poses).forEach(([name, path], j) => {
    const i = named.includes(name) ? named.indexOf(name) : named.length + j;
    el("polyline", { points: path.map(p => p[1] + "," + p[2]).join(" "), fill: "none", stroke: colours[i % 4], "stroke-width": 0.02 }, g);
    const last = path[path.length - 1];
    el("circle", { class: "robot-dot", cx: last[1], cy: last[2], r: 0.1, fill: colours[i % 4] }, g);
    el("line", { x1: last[1], y1: last[2], x2: last[1] + 0.2 * Math.cos(last[3]), y2: last[2] + 0.2 * Math.sin(last[3]), stroke: "#000", "stroke-width": 0.02 }, g);
    path.forEach(p => pts.push([p[1], p[2]]));
  });
  const thr = r.views.threshold_cm6 || site.threshold_cm6;
  r.views.views.forEach((v, i) => {
    const p = r.viewPoses[i];
    if (!p || typeof v.d_optimality !== "number") return;
    el("circle", { class: "view-dot", cx: p[1], cy: p[2], r: 0.07, fill: above(v, thr) ? "#2e7d32" : "#f9a825", stroke: "#000", "stroke-width": 0.01 }, g);
  });
  const t = r.blackboard["/target"];
  if (t && t.centre) { el("rect", { x: t.centre.x_m - 0.05, y: t.centre.y_m - 0.05, width: 0.1, height: 0.1, fill: "#000" }, g); pts.push([t.centre.x_m, t.centre.y_m]); }
  if (pts.length) {
    const xs = pts.map(p => p[0]), ys = pts.map(p => p[1]);
    const x0 = Math.min(...xs) - 0.5, x1 = Math.max(...xs) + 0.5, y0 = Math.min(...ys) - 0.5, y1 = Math.max(...ys) + 0.5;
    svg.setAttribute("viewBox", `${x0} ${-y1} ${x1 - x0} ${y1 - y0}`);
  }
}

function above(v, thr) {  // the run's decision when it says; else D against the threshold in its unit
  if (typeof v.above_threshold === "boolean") return v.above_threshold;
  const t = typeof v.threshold_applied === "number" ? v.threshold_applied : thr;
  return t ? v.d_optimality >= t : false;
}

function renderD(r) {
  const svg = document.getElementById("dplot");
  svg.innerHTML = "";
  const views = r.views.views.filter(v => typeof v.d_optimality === "number" && v.d_optimality > 0);
  const drawn = window.__dplot;
  if (!drawn.length ? views.length : drawn[drawn.length - 1][0] !== views.length) drawn.push([views.length, Date.now() / 1000]);
  // A view's D is in its own unit (cm^-4 for a cylinder's two parameters): the line is the
  // threshold the run applied in that unit, and a point's colour is the run's own decision.
  const last = views[views.length - 1];
  const thr = last && typeof last.threshold_applied === "number" ? last.threshold_applied
    : r.views.threshold_cm6 || ((r.tree && r.tree.site) || S.site).threshold_cm6;
  const unit = (last && last.d_unit) || "cm^-6";
  const logs = views.flatMap(v => [Math.log10(v.d_optimality), ...(v.ci95 || []).filter(c => c > 0).map(Math.log10)]);
  if (thr) logs.push(Math.log10(thr));
  if (!logs.length) return;
  const lo = Math.floor(Math.min(...logs)) - 0.5, hi = Math.ceil(Math.max(...logs)) + 0.5;
  const X = i => 40 + (i + 0.5) * 270 / Math.max(views.length, 1), Y = l => 150 - (l - lo) / (hi - lo) * 140;
  el("line", { x1: 40, y1: 10, x2: 40, y2: 150, stroke: "#000" }, svg);
  for (let l = Math.ceil(lo); l <= hi; l++) el("text", { x: 2, y: Y(l) + 3, "font-size": 9 }, svg, "1e" + l);
  el("text", { class: "d-unit", x: 44, y: 9, "font-size": 9 }, svg, "D, " + unit);
  if (thr) el("line", { class: "threshold", x1: 40, x2: 315, y1: Y(Math.log10(thr)), y2: Y(Math.log10(thr)), stroke: "#c62828", "stroke-dasharray": "4 3" }, svg);
  views.forEach((v, i) => {
    if (v.ci95 && v.ci95[0] > 0) el("line", { class: "interval", x1: X(i), x2: X(i), y1: Y(Math.log10(v.ci95[0])), y2: Y(Math.log10(v.ci95[1])), stroke: "#555" }, svg);
    el("circle", { class: "dpoint", cx: X(i), cy: Y(Math.log10(v.d_optimality)), r: 4, fill: above(v, thr) ? "#2e7d32" : "#f9a825" }, svg);
    el("text", { x: X(i) - 8, y: 159, "font-size": 8 }, svg, Math.round(v.alpha_deg) + "°");
  });
  const est = document.getElementById("estimate");
  const g = r.estimate && r.estimate.global;
  est.textContent = g ? `estimate ${r.estimate.label || ""}: ${g.dims_m.map(d => (d * 100).toFixed(1)).join(" × ")} cm at (${g.centre_m[0].toFixed(2)}, ${g.centre_m[1].toFixed(2)}) m` : "";
}

// A view angle as the console shows it (behaviours/viewpoint/shown_angle.py): wrapped to [0, 360),
// rounded to 0.1 degree, so a bearing measured back from a pose reads 0, not 0.000525 or 359.985.
function shownDeg(deg) {
  const v = ((Math.round(deg * 10) / 10) % 360 + 360) % 360;
  return String(Math.round(v * 10) / 10 + 0);
}

// A logged value: angles in degrees as above, other numbers to 4 significant digits.
function shownValue(key, v) {
  if (typeof v !== "number") return JSON.stringify(v);
  if (key.endsWith("_deg")) return shownDeg(v);
  if (Number.isInteger(v)) return String(v);
  const p = v.toPrecision(4);
  return p.includes("e") ? p : String(Number(p));
}

function renderLog(r) {
  const ol = document.getElementById("log");
  ol.innerHTML = "";
  for (const e of r.log.slice(-80).reverse()) {
    const t = new Date(e.t * 1000).toISOString().slice(11, 23);
    const what = e.type === "status" ? `${short(e.node)} ${e.status}${e.feedback ? ": " + e.feedback : ""}`
      : e.type === "feedback" ? `${short(e.node)}: ${e.feedback || ""}`
      : `${e.type} ${Object.entries(e).filter(([k]) => !["t", "tick", "type"].includes(k)).map(([k, v]) => k + "=" + shownValue(k, v)).join(" ")}`;
    html("li", { class: "ev-" + e.type }, ol, `${t} tick ${e.tick} ${what}`);
  }
}

function renderApprovals(r) {
  const box = document.getElementById("approvals");
  box.innerHTML = "";
  for (const [node, w] of Object.entries(r.waiting || {})) {
    const d = html("div", { class: "approval", "data-node": node }, box, `${short(node)} asks: ${w.prompt} `);
    if (!S.operator) { html("i", {}, d, "(an operator answers)"); continue; }
    for (const [label, yes] of [["Approve", true], ["Refuse", false]]) {
      const b = html("button", { class: yes ? "approve" : "refuse" }, d, label);
      b.onclick = () => post(`/api/runs/${r.run_id}/approve`, { node, approve: yes });
    }
  }
}

function renderOutcome(r) {
  document.getElementById("outcome").textContent = r.outcome ? `${r.outcome.outcome}${r.outcome.reason ? ": " + r.outcome.reason : ""}` : r.alive ? "running" : "";
}

function showFrame(c) {
  // The frame itself is fetched as a JPEG; the detections are drawn over it in its pixels.
  document.getElementById("frame").src = `/api/camera/${c.robot}.jpg?n=${c.n}`;
  const svg = document.getElementById("overlay");
  svg.innerHTML = "";
  const o = c.overlay;
  // The frame shown is the last one perception read: say when (an idle monitor sends none).
  document.getElementById("camera-caption").textContent = o && c.received_s ? `${c.robot} · frame ${o.frame_number}, ` +
    `arrived ${new Date(c.received_s * 1000).toISOString().slice(11, 21)}` +
    (c.cuboid ? ` · pink: run ${c.cuboid.run}'s estimate` : "") : "";
  if (!o) return;
  svg.setAttribute("viewBox", `0 0 ${o.width_px} ${o.height_px}`);
  for (const d of o.detections) {
    if (!d.box_px) continue;
    const [x1, y1, x2, y2] = d.box_px;
    el("rect", { class: "detection", x: x1, y: y1, width: x2 - x1, height: y2 - y1, fill: "none", stroke: "#00e676", "stroke-width": 2 }, svg);
    el("text", { x: x1, y: y1 - 3, fill: "#00e676", "font-size": 14 }, svg, `${d.label} ${d.score.toFixed(2)}`);
  }
  // The run's estimated cuboid, projected by the server through the camera's pose at this frame.
  const q = c.cuboid;
  if (!q) return;
  for (const [a, b] of q.edges) {
    const [u1, v1] = q.corners_px[a], [u2, v2] = q.corners_px[b];
    el("line", { class: "cuboid-edge", x1: u1, y1: v1, x2: u2, y2: v2, stroke: "#ff4081", "stroke-width": 2 }, svg);
  }
  q.corners_px.forEach(([u, v], i) =>
    el("circle", { class: "cuboid-corner", "data-i": i, cx: u, cy: v, r: 3, fill: "#ff4081" }, svg));
}

async function post(url, body) {
  const resp = await fetch(url, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body || {}) });
  const data = await resp.json();
  window.__lastAnswer = { status: resp.status, data };
  return data;
}

document.getElementById("stop").onclick = () => post(`/api/runs/${S.current}/stop`, {});
document.getElementById("runs").onchange = e => { S.current = e.target.value; render(); };

(async function start() {
  const st = await (await fetch("/api/state")).json();
  S.operator = st.operator; S.site = st.site || {}; S.robots = st.robots || {};
  for (const c of Object.values(st.cameras || {})) showFrame(c);
  for (const [id, r] of Object.entries(st.runs)) { S.runs[id] = Object.assign(newRun(id), r); }
  S.current = Object.keys(S.runs).find(id => S.runs[id].alive) || Object.keys(S.runs)[0] || null;
  render();
  const es = new EventSource("/events");
  es.onmessage = ev => onMessage(JSON.parse(ev.data));
  window.__connected = true;
})();
