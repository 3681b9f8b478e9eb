// egodist's live view. Reads the Server-Sent Events of /api/stream (docs/web.md) and draws what
// each record says; it computes nothing of its own but the drawing. Every string from the record is
// shown through textContent or an SVG attribute, never as markup.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);
// As egodist.output.birdseye and egodist.scene.proxemics; the server's run state gives them ("view").
let PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf"];
let ZONES = [["intimate", 0.45], ["personal", 1.2], ["social", 3.6]];
let lastState = 0;
let ended = false;

function text(el, value) { el.textContent = value === null || value === undefined ? "–" : String(value); }
function num(v, digits) { return typeof v === "number" && isFinite(v) ? v.toFixed(digits) : null; }
function el(name, attrs, parent) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, String(v));
  if (parent) parent.appendChild(e);
  return e;
}
function status(cls, label) { const s = $("status"); s.className = "status " + cls; text(s, label); }
function colour(group, groupId) {
  const k = groupId !== null && groupId !== undefined ? groupId : group;
  return PALETTE[((k % PALETTE.length) + PALETTE.length) % PALETTE.length];
}

// ---- the run's state
function showRun(run) {
  if (run.view) { PALETTE = run.view.palette || PALETTE; ZONES = run.view.zones || ZONES; }
  text($("run-source"), (run.command ? run.command + ": " : "") + (run.source || ""));
  const fin = num(run.fps_in, 1), fpr = num(run.fps_processed, 1);
  text($("run-fps"), fin === null ? null : fin + " / " + fpr);
  text($("run-dropped"), run.dropped);
  text($("run-latency"), run.latency_ms === null ? null : num(run.latency_ms, 0) + " ms");
  text($("run-cpu"), run.cpu_percent === null ? null
    : num(run.cpu_percent, 0) + "% of a core (" + run.cpu_cores + " cores)");
  if (run.ended) finish();
}

// ---- one record
function showState(rec) {
  lastState = Date.now();
  if (!ended) status("live", "live");
  text($("run-frame"), rec.frame === undefined ? null : rec.frame + "  (t = " + num(rec.timestamp_s, 2) + " s)");
  const cam = rec.camera;
  text($("run-camera"), cam ? (cam.source || cam.name) + (cam.fx ? "  fx " + num(cam.fx, 0) + " px" : "") : null);
  const scene = rec.scene || null;
  showTable(rec, scene);
  drawScene(scene);
}

function showTable(rec, scene) {
  const body = $("people-rows");
  const groupOf = new Map();
  if (scene) for (const p of scene.people || []) groupOf.set(p.id, p.group_id);
  const rows = [];
  (rec.people || []).forEach((p, k) => {
    const tr = document.createElement("tr");
    const tid = p.track_id;
    const sm = p.smoothed;
    const depth = sm ? sm.depth_m : p.depth_m;
    const iv = sm ? sm.interval68_m : p.interval68_m;
    const sceneId = tid !== null && tid !== undefined ? tid : -1 - (p.index !== undefined ? p.index : k);
    const g = groupOf.get(sceneId);
    tr.dataset.trackId = tid === null || tid === undefined ? "" : String(tid);
    if (depth !== null && depth !== undefined) tr.dataset.distance = String(depth);
    const cells = [
      tid === null || tid === undefined ? "new" : "#" + tid,
      depth === null || depth === undefined ? (p.reason || "no distance") : num(depth, 2) + " m",
      iv ? num(iv[0], 2) + " – " + num(iv[1], 2) + " m" : null,
      p.range_m === null || p.range_m === undefined ? null : num(p.range_m, 2) + " m",
      p.bearing_deg === null || p.bearing_deg === undefined ? null : num(p.bearing_deg, 1) + "°",
      p.posture,
      g === null || g === undefined ? null : "G" + g,
      p.tracked_s === null || p.tracked_s === undefined ? null : num(p.tracked_s, 1) + " s",
    ];
    cells.forEach((c, i) => {
      const td = document.createElement("td");
      text(td, c);
      if (i === 0) { td.className = "swatch"; td.style.color = g !== undefined && g !== null ? colour(0, g) : ""; }
      tr.appendChild(td);
    });
    rows.push(tr);
  });
  body.replaceChildren(...rows);
  body.dataset.frame = rec.frame === undefined ? "" : String(rec.frame);  // which record the rows show
  $("nobody").hidden = rows.length > 0;
}

// ---- the bird's-eye view: floor metres, REP 103 (x forward, y left) -> SVG (right = -y, down = -x)
function drawScene(scene) {
  const svg = $("birdseye");
  const people = scene ? scene.people || [] : [];
  let reach = 4, side = 2.5;
  for (const p of people) {
    reach = Math.max(reach, p.position_m[0] + 1);
    side = Math.max(side, Math.abs(p.position_m[1]) + 1);
  }
  side = Math.max(side, reach / 2);
  svg.setAttribute("viewBox", [-side, -reach - 0.2, 2 * side, reach + 0.9].map((v) => v.toFixed(2)).join(" "));
  const font = (reach + 0.9) / 32;
  const root = document.createElementNS(SVG, "g");
  // field of view
  const hfov = scene && typeof scene.hfov_deg === "number" ? scene.hfov_deg : null;
  if (hfov) {
    const h = (hfov / 2) * Math.PI / 180, r = reach * 1.5;
    el("path", { d: `M0 0 L${-r * Math.sin(h)} ${-r * Math.cos(h)} L${r * Math.sin(h)} ${-r * Math.cos(h)} Z`,
      fill: "#cccccc", "fill-opacity": 0.35, class: "fov" }, root);
  }
  // Hall's zones around the robot
  for (const [name, upper] of ZONES) {
    el("circle", { cx: 0, cy: 0, r: upper, fill: "none", stroke: "#8888aa", "stroke-dasharray": "2 3",
      "stroke-width": 1, class: "zone" }, root);
    const t = el("text", { x: upper * 0.5, y: -upper * 0.866, "font-size": font * 0.8, fill: "#8888aa" }, root);
    text(t, name);
  }
  // robot
  el("path", { d: `M0 ${-0.22} L0.16 0.12 L-0.16 0.12 Z`, fill: "#111", class: "robot" }, root);
  const rt = el("text", { x: 0.22, y: 0.35, "font-size": font, fill: "#111" }, root);
  text(rt, "robot");
  // groups: o-space, centre, id, join spot
  for (const g of (scene && scene.groups) || []) {
    const c = colour(g.index, g.group_id);
    const [gx, gy] = [-g.centre_m[1], -g.centre_m[0]];
    const gg = el("g", { class: "group", "data-group-id": g.group_id === null ? "" : g.group_id }, root);
    el("circle", { cx: gx, cy: gy, r: g.radius_m, fill: "none", stroke: c, "stroke-width": 2,
      "stroke-dasharray": "6 4" }, gg);
    el("path", { d: `M${gx - 0.08} ${gy} H${gx + 0.08} M${gx} ${gy - 0.08} V${gy + 0.08}`, stroke: c,
      "stroke-width": 2 }, gg);
    const lbl = el("text", { x: gx + 0.08, y: gy - 0.1, "font-size": font, fill: c, "font-weight": "bold" }, gg);
    text(lbl, "G" + (g.group_id !== null && g.group_id !== undefined ? g.group_id : g.index));
    if (g.join_spot_m) el("path", { d: star(-g.join_spot_m[1], -g.join_spot_m[0], 0.16), fill: c, stroke: "#000",
      "stroke-width": 0.5, class: "join" }, gg);
  }
  // people: uncertainty, body, orientation, label
  for (const p of people) {
    const x = -p.position_m[1], y = -p.position_m[0];
    const c = p.group >= 0 ? colour(p.group, p.group_id) : "#555555";
    const pg = el("g", { class: "person", "data-id": p.id, "data-x": p.position_m[0], "data-y": p.position_m[1],
      "data-distance": p.distance_m }, root);
    const sd = p.position_sd_m;
    if (sd && sd.along_ray !== null && sd.across_ray !== null) {
      // 2 SD along the viewing ray and across it, turned to the person's bearing
      const rot = -(p.bearing_deg || 0);
      el("ellipse", { cx: x, cy: y, rx: Math.max(2 * sd.across_ray, 0.02), ry: Math.max(2 * sd.along_ray, 0.02),
        transform: `rotate(${rot.toFixed(2)} ${x} ${y})`, fill: c, "fill-opacity": 0.12, stroke: c,
        "stroke-opacity": 0.5, "stroke-width": 1, class: "sd" }, pg);
    }
    el("circle", { cx: x, cy: y, r: 0.14, fill: c, "fill-opacity": 0.85 }, pg);
    if (p.body_yaw_deg !== null && p.body_yaw_deg !== undefined) {
      const t = p.body_yaw_deg * Math.PI / 180;
      el("line", { x1: x, y1: y, x2: x - 0.5 * Math.sin(t), y2: y - 0.5 * Math.cos(t), stroke: "#000",
        "stroke-width": 2, "stroke-opacity": 0.4 + 0.6 * (p.body_confidence || 0), class: "yaw" }, pg);
    }
    const lbl = el("text", { x: x + 0.18, y: y - 0.12, "font-size": font }, pg);
    text(lbl, "#" + p.id + "  " + num(p.distance_m, 1) + " m");
  }
  if (!scene) {
    const t = el("text", { x: -side + 0.2, y: -reach + 0.3, "font-size": font, fill: "#66707a" }, root);
    text(t, "no scene in the record");
  }
  svg.replaceChildren(root);
  svg.dataset.frame = scene ? "scene" : "";
}

function star(cx, cy, r) {
  const pts = [];
  for (let i = 0; i < 10; i++) {
    const a = (i * Math.PI) / 5, rr = i % 2 ? r * 0.45 : r;
    pts.push(`${(cx + rr * Math.sin(a)).toFixed(3)} ${(cy - rr * Math.cos(a)).toFixed(3)}`);
  }
  return "M" + pts.join(" L") + " Z";
}

// ---- the video: MJPEG in an <img>; not fetched while the tab is hidden (the server then encodes nothing)
function videoOn() { $("video").src = "/api/video.mjpg?t=" + Date.now(); }
function videoOff() { $("video").removeAttribute("src"); }
document.addEventListener("visibilitychange", () => { if (ended) return; document.hidden ? videoOff() : videoOn(); });
$("video").addEventListener("error", () => { if (!ended && !document.hidden) setTimeout(videoOn, 2000); });

function finish() {
  if (ended) return;
  ended = true;
  status("ended", "run ended");
}

// ---- the stream
const events = new EventSource("/api/stream");
events.addEventListener("state", (e) => showState(JSON.parse(e.data)));
events.addEventListener("run", (e) => showRun(JSON.parse(e.data)));
events.addEventListener("end", () => { finish(); events.close(); });
events.addEventListener("error", () => { if (!ended) status("wait", "reconnecting…"); });
setInterval(() => { if (!ended && lastState && Date.now() - lastState > 3000) status("wait", "no new frame"); }, 1000);
