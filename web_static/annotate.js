// panotrack annotation panel: click neck and ankles on 360° frames, every change saved at once.
//
// View model (all in CSS pixels of the canvas): a screen point (sx, sy) shows the image point
//   u = (ox + sx / scale) mod W,   v = oy + sy / scale
// so the frame is drawn tiled horizontally (the panorama is a cylinder) and panning never ends.
//
// Editing model: each change is an op {items: [{frame, track, before, after}], target} that sets
// whole person-in-frame annotations. Ops are applied locally at once and queued for a PUT that
// carries the base version; on 409 the server's document is taken and the queued ops are
// re-applied to it, so a click is never lost. Undo applies the inverse op (and saves it too).
"use strict";

const JOINTS = ["neck", "left_ankle", "right_ankle"];
const JOINT_LABEL = ["N", "L", "R"];
const JOINT_NAME = ["neck", "left ankle", "right ankle"];
const COLORS = ["#3d8bfd", "#3ccf7a", "#ff8a3d", "#b46cff", "#28c7d9", "#ff5c8a", "#a3d14b", "#e06c3c"];
const HIT_PX = 9; // grab radius of a joint handle
const DRAG_PX = 4; // movement that turns a press into a drag

const $ = (id) => document.getElementById(id);
const mod = (a, n) => ((a % n) + n) % n;
const round2 = (x) => Math.round(x * 100) / 100;
const clone = (x) => (x == null ? x : JSON.parse(JSON.stringify(x)));

const S = {
  video: null, meta: null, doc: null,
  baseVersion: 0, pending: [], inflight: null, retryTimer: null, lastError: null,
  undo: [], redo: [],
  frame: 0, step: 10, track: 1, joint: 0, selJoint: -1,
  view: { scale: 1, ox: 0, oy: 0 },
  img: null, imgFrame: -1,
  proposals: null, propIndex: 0,
  score: null, pointer: null, hover: null,
};

// -- document helpers ----------------------------------------------------------------------

function findAnn(doc, frame, track) {
  return doc.annotations.find((a) => a.image_id === frame && a.track_id === track) || null;
}

function setAnn(doc, frame, track, ann) {
  doc.annotations = doc.annotations.filter((a) => !(a.image_id === frame && a.track_id === track));
  if (ann) {
    const a = clone(ann);
    a.image_id = frame;
    a.track_id = track;
    a.is_target = doc.target_track_id != null && track === doc.target_track_id;
    a.num_keypoints = [0, 1, 2].filter((j) => a.keypoints[j * 3 + 2] > 0).length;
    if (!a.id) a.id = doc.annotations.reduce((m, b) => Math.max(m, b.id || 0), 0) + 1;
    doc.annotations.push(a);
    if (!doc.images.some((im) => im.id === frame)) {
      doc.images.push({ id: frame, frame, width: S.meta.width, height: S.meta.height,
        t: S.meta.fps ? round2(frame / S.meta.fps) : undefined });
      doc.images.sort((p, q) => p.id - q.id);
    }
  }
}

function setTarget(doc, track) {
  doc.target_track_id = track;
  for (const a of doc.annotations) a.is_target = track != null && a.track_id === track;
}

function applyOp(doc, op) {
  if ("target" in op) setTarget(doc, op.target.after);
  for (const it of op.items || []) setAnn(doc, it.frame, it.track, it.after);
}

function inverse(op) {
  const inv = { items: (op.items || []).map((it) => ({ frame: it.frame, track: it.track, before: it.after, after: it.before })) };
  if ("target" in op) inv.target = { before: op.target.after, after: op.target.before };
  return inv;
}

function blankAnn() {
  return { keypoints: [0, 0, 0, 0, 0, 0, 0, 0, 0], keyframe: true, out_of_view: false };
}

// -- editing (every change is an op) -------------------------------------------------------

function commit(op, { fromHistory = false } = {}) {
  if (!S.doc) return;
  if (!fromHistory && S.doc.target_track_id == null && !("target" in op)) {
    // the first person annotated is the target until the user says otherwise (T)
    const first = (op.items || []).find((it) => it.after);
    if (first) op.target = { before: null, after: first.track };
  }
  applyOp(S.doc, op);
  if (!fromHistory) {
    S.undo.push(op);
    S.redo = [];
  }
  S.pending.push(op);
  flush();
  render();
}

function editPerson(mutate) {
  // apply `mutate` to (a copy of) the current person's annotation in this frame
  const before = findAnn(S.doc, S.frame, S.track);
  const after = before ? clone(before) : blankAnn();
  if (mutate(after) === false) return;
  after.keyframe = true; // an edited interpolation becomes a keyframe
  commit({ items: [{ frame: S.frame, track: S.track, before: clone(before), after }] });
}

function placeJoint(j, u, v) {
  editPerson((a) => {
    const vis = a.keypoints[j * 3 + 2] === 1 ? 1 : 2; // keep "occluded" when moving an occluded joint
    a.keypoints.splice(j * 3, 3, round2(mod(u, S.meta.width)), round2(v), vis);
    a.out_of_view = false;
  });
  S.selJoint = j;
}

function nextJointAfter(j) {
  const a = findAnn(S.doc, S.frame, S.track);
  for (let k = j + 1; k < 3; k++) if (!a || a.keypoints[k * 3 + 2] === 0) return k;
  return -1; // the sequence is done; 1/2/3 picks a joint to place again
}

function toggleOccluded() {
  const j = S.selJoint >= 0 ? S.selJoint : S.joint;
  const a = findAnn(S.doc, S.frame, S.track);
  if (j < 0 || !a || a.keypoints[j * 3 + 2] === 0) return hint("select a labelled joint first (click it or press 1/2/3)");
  editPerson((b) => { b.keypoints[j * 3 + 2] = b.keypoints[j * 3 + 2] === 1 ? 2 : 1; });
}

function toggleOutOfView() {
  editPerson((a) => {
    a.out_of_view = !a.out_of_view;
    if (a.out_of_view) a.keypoints = [0, 0, 0, 0, 0, 0, 0, 0, 0];
  });
  S.joint = 0;
}

function deleteSelected(whole) {
  const a = findAnn(S.doc, S.frame, S.track);
  if (!a) return;
  const j = S.selJoint;
  const after = clone(a);
  if (!whole && j >= 0) after.keypoints.splice(j * 3, 3, 0, 0, 0);
  const empty = [0, 1, 2].every((k) => after.keypoints[k * 3 + 2] === 0) && !after.out_of_view;
  if (whole || j < 0 || empty) {
    commit({ items: [{ frame: S.frame, track: S.track, before: clone(a), after: null }] });
    S.joint = 0;
  } else {
    after.keyframe = true;
    commit({ items: [{ frame: S.frame, track: S.track, before: clone(a), after }] });
    S.joint = j;
  }
  S.selJoint = -1;
  render();
}

function makeTarget(track) {
  if (!S.doc || S.doc.target_track_id === track) return;
  commit({ items: [], target: { before: S.doc.target_track_id, after: track } });
}

function doUndo() {
  const op = S.undo.pop();
  if (!op) return hint("nothing to undo");
  S.redo.push(op);
  commit(inverse(op), { fromHistory: true });
}

function doRedo() {
  const op = S.redo.pop();
  if (!op) return hint("nothing to redo");
  S.undo.push(op);
  commit(op, { fromHistory: true });
}

// -- saving ---------------------------------------------------------------------------------

async function flush() {
  if (S.inflight || !S.pending.length || !S.video) return;
  clearTimeout(S.retryTimer);
  const ops = S.pending;
  S.pending = [];
  S.inflight = ops;
  const body = clone(S.doc);
  body.version = S.baseVersion;
  setStatus("saving…", "saving");
  let resp;
  try {
    resp = await fetch(api(`annotations/${enc(S.video)}`), {
      method: "PUT", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
    });
  } catch (e) {
    S.pending = ops.concat(S.pending);
    S.inflight = null;
    setStatus("server unreachable; retrying (your edits are kept)", "error");
    S.retryTimer = setTimeout(flush, 2000);
    return;
  }
  if (resp.ok) {
    const saved = await resp.json();
    S.baseVersion = saved.version;
    S.inflight = null;
    S.lastError = null;
    setStatus(`saved · version ${saved.version}`, "saved");
  } else if (resp.status === 409) {
    // another tab saved first: take its document and re-apply what we have not saved yet
    const current = (await resp.json()).document;
    const replay = ops.concat(S.pending);
    for (const op of replay) applyOp(current, op);
    S.doc = current;
    S.baseVersion = current.version;
    S.pending = replay;
    S.inflight = null;
    setStatus(`another tab saved version ${current.version}: reloaded it and re-applied ${replay.length} edit(s)`, "saving");
    render();
  } else {
    let msg = `${resp.status}`;
    try { msg = (await resp.json()).detail || msg; } catch (e) { /* not JSON */ }
    S.inflight = null;
    S.lastError = msg;
    // the server refused this state: drop the refused ops locally (it kept its file) and reload
    setStatus(`not saved: ${msg}`, "error");
    await reloadDoc();
    return;
  }
  if (S.pending.length) flush();
  else notifyIdle();
}

async function reloadDoc() {
  const r = await fetch(api(`annotations/${enc(S.video)}`));
  S.doc = await r.json();
  S.baseVersion = S.doc.version;
  S.pending = [];
  render();
  notifyIdle();
}

let idleWaiters = [];
function notifyIdle() {
  if (S.inflight || S.pending.length) return;
  const w = idleWaiters;
  idleWaiters = [];
  w.forEach((f) => f());
}
function idle() {
  return new Promise((res) => { idleWaiters.push(res); notifyIdle(); });
}

// -- server ----------------------------------------------------------------------------------

const TOKEN = new URLSearchParams(location.search).get("token");
function api(path) {
  return `/api/${path}` + (TOKEN ? (path.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(TOKEN) : "");
}
const enc = encodeURIComponent;

async function getJSON(path) {
  const r = await fetch(api(path));
  const body = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(body.detail || `${r.status}`);
  return body;
}

async function loadVideoList() {
  const { videos } = await getJSON("videos");
  const sel = $("video-select");
  sel.innerHTML = "";
  for (const v of videos) {
    const o = document.createElement("option");
    o.value = v.name;
    o.textContent = v.name + (v.annotated ? "  ✓" : "");
    sel.appendChild(o);
  }
  return videos;
}

async function openVideo(name, frame = 0) {
  try {
    S.meta = await getJSON(`videos/${enc(name)}`);
    S.video = name;
    S.doc = await getJSON(`annotations/${enc(name)}`);
  } catch (e) {
    setStatus(`cannot open ${name}: ${e.message}`, "error");
    return;
  }
  S.baseVersion = S.doc.version;
  S.pending = []; S.undo = []; S.redo = []; S.score = null; S.proposals = null;
  const tracks = trackIds();
  S.track = S.doc.target_track_id != null ? S.doc.target_track_id : tracks.length ? tracks[0] : 1;
  $("video-select").value = name;
  $("frame-slider").max = S.meta.frames - 1;
  $("frame-input").max = S.meta.frames - 1;
  $("frame-count").textContent = `/ ${S.meta.frames - 1}`;
  $("export-coco").href = api(`annotations/${enc(name)}/export/coco`);
  $("export-csv").href = api(`annotations/${enc(name)}/export/csv`);
  $("score-panel").hidden = true;
  $("btn-prefill").disabled = $("btn-accept").disabled = $("auto-prefill").disabled = !(S.meta.tracks_file || S.meta.session);
  setStatus(`version ${S.doc.version}` + (S.meta.tracks_file ? ` · tracker output: ${S.meta.tracks_file}` : ""), "saved");
  fitView();
  await goFrame(frame);
}

async function goFrame(f) {
  if (!S.meta) return;
  f = Math.max(0, Math.min(S.meta.frames - 1, Math.round(f)));
  S.frame = f;
  S.joint = nextJointAfter(-1);
  S.selJoint = -1;
  S.proposals = null;
  $("frame-slider").value = f;
  $("frame-input").value = f;
  const params = new URLSearchParams(location.search);
  params.set("video", S.video);
  params.set("frame", f);
  history.replaceState(null, "", "?" + params.toString());
  render();
  const img = new Image();
  img.decoding = "async";
  const want = f;
  await new Promise((res) => {
    img.onload = res;
    img.onerror = res;
    img.src = api(`videos/${enc(S.video)}/frames/${f}.jpg`);
  });
  if (S.frame !== want) return;
  if (img.naturalWidth) {
    S.img = img;
    S.imgFrame = f;
  } else {
    setStatus(`frame ${f} could not be loaded`, "error");
  }
  render();
  if ($("auto-prefill").checked) showProposals();
}

// -- tracker proposals and interpolation -----------------------------------------------------

async function showProposals() {
  if (!S.meta || !(S.meta.tracks_file || S.meta.session)) return hint("no tracker output for this video: press Track");
  try {
    const p = await getJSON(`annotations/${enc(S.video)}/prefill/${S.frame}`);
    if (p.frame !== S.frame) return;
    S.proposals = p.people;
    const t = p.people.findIndex((a) => a.is_target);
    S.propIndex = t >= 0 ? t : 0;
    if (!p.people.length) hint(p.in_tracks ? "the tracker has nobody in this frame" : "this frame is not in the tracker's output");
  } catch (e) {
    hint(e.message);
  }
  render();
}

function acceptProposal() {
  if (!S.proposals || !S.proposals.length) return hint("no proposal (press P first)");
  const p = S.proposals[S.propIndex];
  const before = findAnn(S.doc, S.frame, S.track);
  const after = { keypoints: p.keypoints.slice(), keyframe: true, out_of_view: false, id: before ? before.id : 0 };
  commit({ items: [{ frame: S.frame, track: S.track, before: clone(before), after }] });
  S.proposals = null;
  S.joint = -1;
  render();
}

async function interpolate(all) {
  if (!S.doc) return;
  await idle();
  const q = all ? "" : `?track_id=${S.track}`;
  const body = clone(S.doc);
  body.version = S.baseVersion;
  const r = await fetch(api(`annotations/${enc(S.video)}/interpolate${q}`), {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  });
  const out = await r.json();
  if (!r.ok) return setStatus(`interpolation refused: ${out.detail}`, "error");
  // the difference between the two documents becomes one undoable op
  const key = (a) => `${a.image_id}/${a.track_id}`;
  const now = new Map(S.doc.annotations.map((a) => [key(a), a]));
  const next = new Map(out.annotations.map((a) => [key(a), a]));
  const items = [];
  const same = (a, b) => a && b && a.keyframe === b.keyframe && a.out_of_view === b.out_of_view &&
    a.keypoints.every((x, i) => Math.abs(x - b.keypoints[i]) < 0.006);
  for (const k of new Set([...now.keys(), ...next.keys()])) {
    const a = now.get(k), b = next.get(k);
    if (same(a, b)) continue;
    const [frame, track] = k.split("/").map(Number);
    items.push({ frame, track, before: clone(a) || null, after: b ? { ...clone(b), id: a ? a.id : 0 } : null });
  }
  if (!items.length) return hint("nothing to interpolate: put keyframes on both sides of a gap");
  commit({ items });
  hint(`${items.length} frame(s) interpolated`);
}

async function runTracker() {
  if (!S.video) return;
  const name = S.video;
  const r = await fetch(api(`videos/${enc(name)}/track?strategy=roi`), { method: "POST" });
  let info = await r.json();
  if (!r.ok) return setStatus(`track: ${info.detail}`, "error");
  $("btn-track").disabled = true;
  while (info.state === "running" && S.video === name) {
    setStatus(`tracking ${info.done}/${info.total || "?"} frames…`, "saving");
    await new Promise((res) => setTimeout(res, 1000));
    info = await getJSON(`videos/${enc(name)}/track`);
  }
  $("btn-track").disabled = false;
  if (S.video !== name) return;
  if (info.state !== "done") return setStatus(`tracking ${info.state}: ${info.message}`, "error");
  S.meta = await getJSON(`videos/${enc(name)}`);
  $("btn-prefill").disabled = $("btn-accept").disabled = $("auto-prefill").disabled = !(S.meta.tracks_file || S.meta.session);
  setStatus(`${info.message} → ${info.tracks_file}`, "saved");
}

// -- scoring -----------------------------------------------------------------------------------

async function runScore() {
  if (!S.video) return;
  await idle();
  setStatus("scoring…", "saving");
  const r = await fetch(api(`annotations/${enc(S.video)}/score`), { method: "POST" });
  const out = await r.json();
  if (!r.ok) {
    setStatus(`score: ${out.detail}`, "error");
    return;
  }
  S.score = out;
  setStatus(`scored version ${out.annotations_version} against ${out.tracks_file}`, "saved");
  showScore();
  render();
}

function fmt(x, nd = 3) { return x == null ? "–" : Number(x).toFixed(nd); }

function showScore() {
  const s = S.score;
  $("score-panel").hidden = false;
  $("m1").textContent = fmt(s.M1);
  $("m2").textContent = fmt(s.M2);
  $("m3").textContent = s.M3 == null ? "–" : `${fmt(s.M3)} m`;
  $("range").textContent = s.detection_range_m == null ? "–" : `${fmt(s.detection_range_m, 2)} m`;
  $("score-meta").textContent = `${s.tracked_frames}/${s.annotated_frames} frames · ${s.frag} id(s)`;
  const bins = s.error_by_distance || [];
  const tbl = $("dist-table");
  tbl.innerHTML = "<tr><th>distance</th><th>frames</th><th>tracked</th><th>error (m)</th></tr>" +
    bins.map((b) => `<tr><td>${b.lo_m}-${b.hi_m} m</td><td>${b.annotated}</td><td>${b.tracked}</td><td>${fmt(b.mean_error_m)}</td></tr>`).join("");
  drawDistChart(bins);
}

function drawDistChart(bins) {
  const c = $("dist-chart");
  const dpr = window.devicePixelRatio || 1;
  const w = c.clientWidth || 280, h = c.clientHeight || 110;
  c.width = w * dpr; c.height = h * dpr;
  const g = c.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  if (!bins.length) return;
  const maxErr = Math.max(0.05, ...bins.map((b) => b.mean_error_m || 0));
  const bw = (w - 30) / bins.length;
  g.font = "10px system-ui";
  g.fillStyle = "#8d96a3";
  g.fillText(`${maxErr.toFixed(2)} m`, 2, 10);
  bins.forEach((b, i) => {
    const x = 26 + i * bw;
    if (b.mean_error_m != null) {
      const bh = (b.mean_error_m / maxErr) * (h - 28);
      g.fillStyle = "#3d8bfd";
      g.fillRect(x + 2, h - 14 - bh, bw - 4, bh);
    }
    if (b.tracked_fraction != null) {
      g.fillStyle = "#3ccf7a";
      g.beginPath();
      g.arc(x + bw / 2, h - 14 - b.tracked_fraction * (h - 28), 3, 0, 2 * Math.PI);
      g.fill();
    }
    g.fillStyle = "#8d96a3";
    g.fillText(`${b.lo_m}`, x + 2, h - 3);
  });
}

// -- view ------------------------------------------------------------------------------------

const canvas = $("canvas");
const ctx = canvas.getContext("2d");

function canvasSize() {
  return { w: canvas.clientWidth, h: canvas.clientHeight };
}

function fitView() {
  if (!S.meta) return;
  const { w, h } = canvasSize();
  const scale = Math.min(w / S.meta.width, h / S.meta.height);
  S.view = { scale, ox: 0, oy: -(h / scale - S.meta.height) / 2 };
  if (w / scale > S.meta.width) S.view.ox = -(w / scale - S.meta.width) / 2;
  render();
}

function toImage(sx, sy) {
  const raw = S.view.ox + sx / S.view.scale;
  return { u: mod(raw, S.meta.width), v: S.view.oy + sy / S.view.scale, raw };
}

function toScreen(u, v, k = 0) {
  return { x: (u + k * S.meta.width - S.view.ox) * S.view.scale, y: (v - S.view.oy) * S.view.scale };
}

function zoomAt(sx, sy, factor) {
  const p = toImage(sx, sy);
  const vy = S.view.oy + sy / S.view.scale;
  const { w, h } = canvasSize();
  const fit = Math.min(w / S.meta.width, h / S.meta.height);
  const scale = Math.max(fit * 0.5, Math.min(64, S.view.scale * factor));
  S.view.scale = scale;
  S.view.ox = p.raw - sx / scale;
  S.view.oy = vy - sy / scale;
  render();
}

function tileRange() {
  // which copies k of the image (shifted by k*W) are on screen
  const W = S.meta.width;
  const { w } = canvasSize();
  return [Math.floor(S.view.ox / W), Math.floor((S.view.ox + w / S.view.scale) / W)];
}

// -- drawing ---------------------------------------------------------------------------------

function trackIds() {
  const ids = new Set(S.doc ? S.doc.annotations.map((a) => a.track_id) : []);
  if (S.doc && S.doc.target_track_id != null) ids.add(S.doc.target_track_id);
  ids.add(S.track);
  return [...ids].sort((a, b) => a - b);
}

function colorOf(track) {
  if (S.doc && track === S.doc.target_track_id) return "#ffc83d";
  return COLORS[mod(track, COLORS.length)];
}

function render() {
  if (render.queued) return;
  render.queued = true;
  requestAnimationFrame(() => { render.queued = false; draw(); updateSide(); });
}

function draw() {
  const dpr = window.devicePixelRatio || 1;
  const { w, h } = canvasSize();
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.fillStyle = "#0c0e11";
  ctx.fillRect(0, 0, w, h);
  if (!S.meta) return;
  const W = S.meta.width, H = S.meta.height, sc = S.view.scale;
  const [k0, k1] = tileRange();
  ctx.imageSmoothingEnabled = sc < 2;
  for (let k = k0; k <= k1; k++) {
    const p = toScreen(0, 0, k);
    if (S.img && S.imgFrame === S.frame) ctx.drawImage(S.img, p.x, p.y, W * sc, H * sc);
    else { ctx.fillStyle = "#1a1e24"; ctx.fillRect(p.x, p.y, W * sc, H * sc); }
    // the seam: column W is column 0
    ctx.save();
    ctx.strokeStyle = "rgba(255,255,255,.35)";
    ctx.setLineDash([4, 6]);
    ctx.beginPath();
    ctx.moveTo(p.x, p.y); ctx.lineTo(p.x, p.y + H * sc);
    ctx.stroke();
    ctx.restore();
  }
  if (!S.doc) return;
  if (S.proposals) S.proposals.forEach((p, i) => drawPerson(p, { proposal: true, highlighted: i === S.propIndex }, k0, k1));
  for (const a of S.doc.annotations) if (a.image_id === S.frame) drawPerson(a, { current: a.track_id === S.track }, k0, k1);
  // score overlay: where the scorer put the target's track in this frame
  if (S.score && S.score.sequence) {
    const m = S.score.sequence.find((x) => x.frame === S.frame);
    if (m) hintScore(m);
  }
}

function drawPerson(a, opt, k0, k1) {
  const W = S.meta.width;
  const kp = a.keypoints;
  const pts = [0, 1, 2].map((j) => (kp[j * 3 + 2] > 0 ? { u: kp[j * 3], v: kp[j * 3 + 1], vis: kp[j * 3 + 2] } : null));
  const anchor = pts.find((p) => p);
  if (!anchor) return;
  // unwrap around the first joint so a person on the seam is drawn in one piece
  const un = pts.map((p) => (p ? { ...p, u: anchor.u + (mod(p.u - anchor.u + W / 2, W) - W / 2) } : null));
  const color = opt.proposal ? "#ff6ad5" : colorOf(a.track_id);
  const interp = !opt.proposal && a.keyframe === false;
  for (let k = k0 - 1; k <= k1 + 1; k++) {
    const s = un.map((p) => (p ? toScreen(p.u, p.v, k) : null));
    ctx.save();
    ctx.lineWidth = opt.current ? 2.5 : 1.5;
    ctx.strokeStyle = color;
    ctx.globalAlpha = opt.proposal && !opt.highlighted ? 0.45 : 1;
    if (interp || opt.proposal) ctx.setLineDash([6, 4]);
    if (s[0]) for (const j of [1, 2]) if (s[j]) { ctx.beginPath(); ctx.moveTo(s[0].x, s[0].y); ctx.lineTo(s[j].x, s[j].y); ctx.stroke(); }
    ctx.setLineDash([]);
    s.forEach((p, j) => {
      if (!p) return;
      const sel = opt.current && j === S.selJoint;
      const r = sel ? 7 : 5.5;
      ctx.beginPath();
      if (j === 0) ctx.arc(p.x, p.y, r, 0, 2 * Math.PI);
      else ctx.rect(p.x - r, p.y - r, 2 * r, 2 * r);
      ctx.fillStyle = interp ? "rgba(154,167,255,.25)" : pts[j].vis === 1 ? "rgba(0,0,0,.4)" : color;
      if (!opt.proposal) ctx.fill();
      ctx.strokeStyle = sel ? "#fff" : interp ? "#9aa7ff" : color;
      ctx.stroke();
      if (pts[j].vis === 1) { // occluded: a cross
        ctx.beginPath();
        ctx.moveTo(p.x - r, p.y - r); ctx.lineTo(p.x + r, p.y + r);
        ctx.moveTo(p.x + r, p.y - r); ctx.lineTo(p.x - r, p.y + r);
        ctx.stroke();
      }
      ctx.fillStyle = "#fff";
      ctx.font = "11px system-ui";
      ctx.fillText(JOINT_LABEL[j], p.x + r + 2, p.y - r);
    });
    if (s[0] || anchor) {
      const top = s[0] || s.find((p) => p);
      ctx.font = "bold 12px system-ui";
      ctx.fillStyle = color;
      const label = opt.proposal ? `tracker #${a.track_id}${a.is_target ? " (target)" : ""}` : `#${a.track_id}${interp ? " interp." : ""}`;
      ctx.fillText(label, top.x - 12, top.y - 12);
    }
    ctx.restore();
  }
}

function hintScore(m) {
  const txt = m.status === "tracked" ? `tracked by #${m.track_id}, error ${fmt(m.error_m)} m` : `target ${m.status.replace(/_/g, " ")}`;
  ctx.save();
  ctx.font = "12px system-ui";
  const { w } = canvasSize();
  ctx.fillStyle = m.status === "tracked" ? "rgba(60,207,122,.85)" : "rgba(239,91,91,.85)";
  const tw = ctx.measureText(txt).width + 12;
  ctx.fillRect(w - tw - 8, 8, tw, 20);
  ctx.fillStyle = "#111";
  ctx.fillText(txt, w - tw - 2, 22);
  ctx.restore();
}

function drawTimeline() {
  const c = $("timeline");
  const dpr = window.devicePixelRatio || 1;
  const w = c.clientWidth, h = c.clientHeight;
  if (!w) return;
  c.width = w * dpr; c.height = h * dpr;
  const g = c.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.fillStyle = "#14171c";
  g.fillRect(0, 0, w, h);
  if (!S.meta || !S.doc) return;
  const n = S.meta.frames;
  const x = (f) => (f / n) * w;
  const fw = Math.max(1, w / n);
  for (const a of S.doc.annotations) {
    if (a.track_id !== S.track) continue;
    g.fillStyle = a.out_of_view ? "#776" : a.keyframe ? "#3d8bfd" : "rgba(154,167,255,.45)";
    g.fillRect(x(a.image_id), 0, fw, 12);
  }
  if (S.score && S.score.sequence) {
    for (const m of S.score.sequence) {
      g.fillStyle = m.status === "tracked" ? "#3ccf7a" : "#ef5b5b";
      g.fillRect(x(m.frame), 14, fw, 12);
    }
  }
  g.strokeStyle = "#fff";
  g.lineWidth = 2;
  g.strokeRect(x(S.frame) + 1, 1, Math.max(2, fw - 2), h - 2);
}

// -- side panel ------------------------------------------------------------------------------

function updateSide() {
  drawTimeline();
  if (!S.doc) return;
  const people = $("people");
  people.innerHTML = "";
  for (const t of trackIds()) {
    const li = document.createElement("li");
    li.className = t === S.track ? "current" : "";
    li.dataset.track = t;
    const n = S.doc.annotations.filter((a) => a.track_id === t && a.keyframe).length;
    const isT = t === S.doc.target_track_id;
    li.innerHTML = `<span class="swatch" style="background:${colorOf(t)}"></span>person #${t}` +
      `<span class="tag">${n} key</span>` + (isT ? `<span class="tag target">target</span>` : `<button class="small set-target" title="make target (T)">target</button>`);
    li.onclick = (e) => {
      if (e.target.classList.contains("set-target")) makeTarget(t);
      selectTrack(t);
    };
    people.appendChild(li);
  }
  const a = findAnn(S.doc, S.frame, S.track);
  const joints = $("joints");
  joints.innerHTML = "";
  JOINTS.forEach((_, j) => {
    const li = document.createElement("li");
    li.className = j === S.joint ? "active" : "";
    const vis = a ? a.keypoints[j * 3 + 2] : 0;
    const coord = vis ? `${a.keypoints[j * 3].toFixed(1)}, ${a.keypoints[j * 3 + 1].toFixed(1)}` : "–";
    li.innerHTML = `<kbd>${j + 1}</kbd> ${JOINT_NAME[j]}` + (vis === 1 ? ' <span class="tag occ">occluded</span>' : "") +
      `<span class="coord">${coord}</span>`;
    li.onclick = () => { S.joint = j; S.selJoint = vis ? j : -1; render(); };
    joints.appendChild(li);
  });
  if (a && a.out_of_view) joints.insertAdjacentHTML("beforeend", '<li><span class="tag oov">out of view</span></li>');
  if (a && !a.keyframe) joints.insertAdjacentHTML("beforeend", '<li><span class="tag interp">interpolated</span> edit to make it a keyframe</li>');
  const pr = $("proposals");
  pr.textContent = S.proposals ? (S.proposals.length ? `${S.proposals.length} tracker proposal(s): G next, Enter accepts #${S.proposals[S.propIndex].track_id} for person #${S.track}` : "no tracker proposal in this frame") : "";

  const byFrame = new Map();
  for (const b of S.doc.annotations) {
    if (!byFrame.has(b.image_id)) byFrame.set(b.image_id, []);
    byFrame.get(b.image_id).push(b);
  }
  const frames = [...byFrame.keys()].sort((p, q) => p - q);
  const keyFrames = frames.filter((f) => byFrame.get(f).some((b) => b.keyframe));
  $("ann-count").textContent = `${keyFrames.length} key · ${frames.length - keyFrames.length} interp.`;
  const list = $("frames-list");
  const sig = JSON.stringify([frames.length, keyFrames.length, S.frame, S.track, S.doc.version, S.undo.length, S.pending.length]);
  if (list.dataset.sig !== sig) {
    list.dataset.sig = sig;
    list.innerHTML = "";
    for (const f of frames) {
      const anns = byFrame.get(f);
      const key = anns.some((b) => b.keyframe);
      if (!key && f !== S.frame) continue; // interpolated frames are on the timeline, not in the list
      const li = document.createElement("li");
      li.className = f === S.frame ? "current" : "";
      li.dataset.frame = f;
      li.innerHTML = `frame ${f}` + anns.map((b) => `<span class="tag ${b.out_of_view ? "oov" : b.keyframe ? "key" : "interp"}" style="${b.keyframe && !b.out_of_view ? `background:${colorOf(b.track_id)}` : ""}">#${b.track_id}</span>`).join("");
      li.onclick = () => goFrame(f);
      list.appendChild(li);
    }
    const cur = list.querySelector("li.current");
    if (cur) cur.scrollIntoView({ block: "nearest" });
  }
  $("btn-undo").disabled = !S.undo.length;
  $("btn-redo").disabled = !S.redo.length;
  $("mode").textContent = S.joint >= 0 ? `next click: ${JOINT_NAME[S.joint]} of person #${S.track}` : `person #${S.track} done · 1/2/3 to re-place a joint`;
}

function selectTrack(t) {
  S.track = t;
  S.joint = nextJointAfter(-1);
  S.selJoint = -1;
  render();
}

function newPerson() {
  const ids = trackIds();
  selectTrack(ids.length ? Math.max(...ids) + 1 : 1);
  if (S.doc && S.doc.target_track_id == null) makeTarget(S.track);
}

function setStatus(text, cls) {
  const el = $("save-status");
  el.textContent = text;
  el.className = cls || "";
}

let hintTimer = null;
function hint(text) {
  const el = $("hint");
  el.textContent = text;
  el.style.display = text ? "block" : "none";
  clearTimeout(hintTimer);
  hintTimer = setTimeout(() => { el.style.display = "none"; }, 2500);
}

// -- pointer: click places, drag on a joint moves it, drag elsewhere pans, wheel zooms -------

function pos(e) {
  const r = canvas.getBoundingClientRect();
  return { x: e.clientX - r.left, y: e.clientY - r.top };
}

function jointAt(sx, sy) {
  // the current person's joints first, then anybody's in this frame; any copy of the tiling
  if (!S.doc || !S.meta) return null;
  const anns = S.doc.annotations.filter((a) => a.image_id === S.frame && !a.out_of_view)
    .sort((a, b) => (b.track_id === S.track) - (a.track_id === S.track));
  const [k0, k1] = tileRange();
  for (const a of anns) {
    for (let j = 0; j < 3; j++) {
      if (a.keypoints[j * 3 + 2] === 0) continue;
      for (let k = k0 - 1; k <= k1 + 1; k++) {
        const p = toScreen(a.keypoints[j * 3], a.keypoints[j * 3 + 1], k);
        if (Math.hypot(p.x - sx, p.y - sy) <= HIT_PX) return { track: a.track_id, joint: j, k };
      }
    }
  }
  return null;
}

canvas.addEventListener("pointerdown", (e) => {
  if (!S.meta) return;
  canvas.focus();
  canvas.setPointerCapture(e.pointerId);
  const p = pos(e);
  const hit = e.button === 0 ? jointAt(p.x, p.y) : null;
  S.pointer = { start: p, last: p, moved: false, hit, button: e.button, before: null };
  if (hit) {
    if (hit.track !== S.track) selectTrack(hit.track);
    S.selJoint = hit.joint;
    S.pointer.before = clone(findAnn(S.doc, S.frame, hit.track));
    render();
  }
});

canvas.addEventListener("pointermove", (e) => {
  if (!S.meta) return;
  const p = pos(e);
  const ip = toImage(p.x, p.y);
  $("cursor-pos").textContent = ip.v >= 0 && ip.v <= S.meta.height ? `u ${ip.u.toFixed(1)}  v ${ip.v.toFixed(1)}  ·  zoom ${S.view.scale.toFixed(2)}×` : "";
  const ptr = S.pointer;
  if (!ptr) {
    canvas.classList.toggle("over-joint", !!jointAt(p.x, p.y));
    return;
  }
  if (!ptr.moved && Math.hypot(p.x - ptr.start.x, p.y - ptr.start.y) >= DRAG_PX) ptr.moved = true;
  if (!ptr.moved) return;
  if (ptr.hit) {
    // live move without saving; the save happens once, on release
    const a = findAnn(S.doc, S.frame, ptr.hit.track);
    const j = ptr.hit.joint;
    a.keypoints[j * 3] = round2(ip.u);
    a.keypoints[j * 3 + 1] = round2(Math.max(0, Math.min(S.meta.height, ip.v)));
  } else {
    canvas.classList.add("panning");
    S.view.ox -= (p.x - ptr.last.x) / S.view.scale;
    S.view.oy -= (p.y - ptr.last.y) / S.view.scale;
    S.view.ox = mod(S.view.ox, S.meta.width); // the cylinder: same view, small numbers
  }
  ptr.last = p;
  render();
});

canvas.addEventListener("pointerup", (e) => {
  const ptr = S.pointer;
  S.pointer = null;
  canvas.classList.remove("panning");
  if (!ptr || !S.meta) return;
  const p = pos(e);
  const ip = toImage(p.x, p.y);
  if (ptr.hit && ptr.moved) {
    const a = findAnn(S.doc, S.frame, ptr.hit.track);
    const after = clone(a);
    after.keyframe = true;
    setAnn(S.doc, S.frame, ptr.hit.track, ptr.before); // restore, then commit the move as one op
    commit({ items: [{ frame: S.frame, track: ptr.hit.track, before: ptr.before, after }] });
    return;
  }
  if (ptr.moved || ptr.button !== 0 || ptr.hit) return;
  if (ip.v < 0 || ip.v > S.meta.height) return hint("outside the image");
  if (S.joint < 0) return hint("all three joints placed: press 1, 2 or 3 to place one again, or drag it");
  const j = S.joint;
  placeJoint(j, ip.u, ip.v);
  S.joint = nextJointAfter(j);
  render();
});

canvas.addEventListener("wheel", (e) => {
  if (!S.meta) return;
  e.preventDefault();
  const p = pos(e);
  const dy = e.deltaMode === 1 ? e.deltaY * 33 : e.deltaY;
  zoomAt(p.x, p.y, Math.pow(2, Math.max(-1, Math.min(1, -dy / 300))));
}, { passive: false });

canvas.addEventListener("contextmenu", (e) => e.preventDefault());
window.addEventListener("resize", () => render());

// -- keyboard (CVAT-like) --------------------------------------------------------------------

document.addEventListener("keydown", (e) => {
  const typing = (e.target.tagName === "INPUT" && !["checkbox", "range", "button"].includes(e.target.type)) || e.target.tagName === "SELECT";
  if (e.target.type === "range" && e.key.startsWith("Arrow")) return; // the slider steps frames itself
  if (typing) {
    if (e.key === "Escape") e.target.blur();
    return;
  }
  if (!$("help").hidden && (e.key === "Escape" || e.key === "?")) { $("help").hidden = true; return; }
  const k = e.key, ctrl = e.ctrlKey || e.metaKey;
  const { w, h } = canvasSize();
  let handled = true;
  if (ctrl && (k === "z" || k === "Z") && !e.shiftKey) doUndo();
  else if (ctrl && (k === "y" || k === "Y" || ((k === "z" || k === "Z") && e.shiftKey))) doRedo();
  else if (ctrl) handled = false;
  else if (k === "1" || k === "2" || k === "3") { S.joint = Number(k) - 1; S.selJoint = S.joint; render(); }
  else if (k === "o" || k === "O") toggleOccluded();
  else if (k === "x" || k === "X") toggleOutOfView();
  else if (k === "Delete" || k === "Backspace") deleteSelected(e.shiftKey);
  else if (k === "ArrowLeft" || k === "d" || k === "D") goFrame(S.frame - (e.shiftKey && k === "ArrowLeft" ? S.step : 1));
  else if (k === "ArrowRight" || k === "f" || k === "F") goFrame(S.frame + (e.shiftKey && k === "ArrowRight" ? S.step : 1));
  else if (k === "c" || k === "C") goFrame(S.frame - S.step);
  else if (k === "v" || k === "V") goFrame(S.frame + S.step);
  else if (k === "[" || k === "]") jumpAnnotated(k === "]" ? 1 : -1);
  else if (k === "Home") goFrame(0);
  else if (k === "End") goFrame(S.meta ? S.meta.frames - 1 : 0);
  else if (k === "n" || k === "N") newPerson();
  else if (k === "Tab") { const ids = trackIds(); selectTrack(ids[(ids.indexOf(S.track) + (e.shiftKey ? ids.length - 1 : 1)) % ids.length]); }
  else if (k === "t" || k === "T") makeTarget(S.track);
  else if (k === "p" || k === "P") showProposals();
  else if (k === "g" || k === "G") { if (S.proposals && S.proposals.length) { S.propIndex = (S.propIndex + 1) % S.proposals.length; render(); } }
  else if (k === "Enter") acceptProposal();
  else if (k === "i" || k === "I") interpolate(e.shiftKey);
  else if (k === "s" || k === "S") runScore();
  else if (k === "0") fitView();
  else if (k === "+" || k === "=") zoomAt(w / 2, h / 2, 1.25);
  else if (k === "-") zoomAt(w / 2, h / 2, 0.8);
  else if (k === "?") $("help").hidden = false;
  else if (k === "Escape") { S.proposals = null; S.joint = -1; S.selJoint = -1; render(); }
  else handled = false;
  if (handled) e.preventDefault();
});

function jumpAnnotated(dir) {
  if (!S.doc) return;
  const frames = [...new Set(S.doc.annotations.filter((a) => a.track_id === S.track && a.keyframe).map((a) => a.image_id))].sort((a, b) => a - b);
  const f = dir > 0 ? frames.find((x) => x > S.frame) : [...frames].reverse().find((x) => x < S.frame);
  if (f == null) return hint(dir > 0 ? "no later keyframe" : "no earlier keyframe");
  goFrame(f);
}

// -- toolbar ---------------------------------------------------------------------------------

$("video-select").onchange = (e) => openVideo(e.target.value, 0);
$("frame-slider").oninput = (e) => goFrame(Number(e.target.value));
$("frame-input").onchange = (e) => goFrame(Number(e.target.value));
$("step-input").onchange = (e) => { S.step = Math.max(1, Number(e.target.value) || 10); e.target.value = S.step; localStorage.setItem("panotrack.step", S.step); };
$("btn-prev").onclick = () => goFrame(S.frame - 1);
$("btn-next").onclick = () => goFrame(S.frame + 1);
$("btn-prev-step").onclick = () => goFrame(S.frame - S.step);
$("btn-next-step").onclick = () => goFrame(S.frame + S.step);
$("btn-prefill").onclick = () => showProposals();
$("btn-accept").onclick = () => acceptProposal();
$("btn-interp").onclick = (e) => interpolate(e.shiftKey);
$("btn-score").onclick = () => runScore();
$("btn-track").onclick = () => runTracker();
$("btn-undo").onclick = () => doUndo();
$("btn-redo").onclick = () => doRedo();
$("btn-help").onclick = () => { $("help").hidden = false; };
$("help").onclick = () => { $("help").hidden = true; };
$("btn-new-person").onclick = () => newPerson();
$("btn-occluded").onclick = () => toggleOccluded();
$("btn-outofview").onclick = () => toggleOutOfView();
$("btn-delete").onclick = (e) => deleteSelected(e.shiftKey);
$("timeline").onclick = (e) => {
  if (!S.meta) return;
  const r = e.currentTarget.getBoundingClientRect();
  goFrame(((e.clientX - r.left) / r.width) * S.meta.frames);
};
window.addEventListener("beforeunload", (e) => {
  if (S.pending.length || S.inflight) { e.preventDefault(); e.returnValue = ""; }
});

// for tests and the console: the state and the view transform
window.panel = { state: S, toImage, toScreen, idle, openVideo, goFrame };

(async function start() {
  const saved = Number(localStorage.getItem("panotrack.step"));
  if (saved > 0) { S.step = saved; $("step-input").value = saved; }
  let videos = [];
  try {
    videos = await loadVideoList();
  } catch (e) {
    setStatus(`cannot list videos: ${e.message}`, "error");
    return;
  }
  const q = new URLSearchParams(location.search);
  const name = q.get("video") || (videos[0] && videos[0].name);
  if (!name) { setStatus("no video in the server's data folders", "error"); return; }
  await openVideo(name, Number(q.get("frame") || 0));
  window.panel.ready = true;
})();
