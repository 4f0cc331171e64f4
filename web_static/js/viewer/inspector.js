// The selected person: the inspector (figures, history plots, "make target") and the ring
// around them in the panorama. A person is selected by a click in the panorama or the 3D view,
// or with Tab.

import { fitCanvas } from "./canvas.js";
import { drawPanoramaMarks, imageRect, shownResult } from "./panorama.js";
import { $, banner } from "./status.js";
import { describe, trackAt, trackKind } from "./tracks.js";

const HISTORY_MS = 1500; // the history plots are re-read at most this often

export function select(app, id) {
  const { state } = app;
  state.selected = id;
  delete $("insp-title").dataset.note; // "target handed to #N" belongs to the person it was said for
  state.history = null;
  state.historyAt = -1e9;
  $("inspector").hidden = id == null;
  showInspector(app);
  drawPanoramaMarks(app);
}

/** POST /api/sessions/{id}/target: hand the target to track `id`, or release it (null). */
export async function makeTarget(app, id) {
  const { state } = app;
  try {
    const r = await app.api(`/api/sessions/${state.session}/target`, { method: "POST", body: JSON.stringify({ track_id: id }) });
    state.handover = r;
    banner("");
    $("insp-title").dataset.note = id == null ? "target released" : `target handed to #${id}`;
    showInspector(app);
  } catch (err) {
    banner(err.message);
  }
}

/** Fill the inspector from the newest frame result (called on every frame). */
export function showInspector(app) {
  const { state } = app;
  const id = state.selected;
  if (id == null) return;
  const frame = state.lastFrame;
  const t = frame && frame.tracks.find((x) => x.id === id);
  const title = $("insp-title");
  const note = title.dataset.note ? ` · ${title.dataset.note}` : "";
  if (!t) {
    title.innerHTML = `#${id} <span class="tag gone">not in this frame</span>`;
    $("insp-table").innerHTML = "";
  } else {
    const kind = trackKind(t);
    title.innerHTML = `#${id} <span class="tag ${kind}">${kind}</span><span class="muted"></span>`;
    title.lastChild.textContent = note;
    const table = $("insp-table");
    table.innerHTML = "";
    for (const [label, value, help] of describe(t)) {
      const tr = table.insertRow();
      const th = document.createElement("th");
      th.textContent = label;
      th.title = help || "";
      tr.appendChild(th);
      tr.insertCell().textContent = value;
    }
  }
  $("btn-make-target").disabled = !t || t.is_target;
  $("btn-release-target").disabled = !frame || frame.target_id == null;
  refreshHistory(app);
}

async function refreshHistory(app) {
  const { state } = app;
  const now = performance.now();
  if (now - state.historyAt < HISTORY_MS) return drawHistory(state);
  state.historyAt = now;
  const id = state.selected;
  try {
    const h = await app.api(`/api/sessions/${state.session}/tracks/${id}/history`);
    if (state.selected === id) state.history = h;
  } catch (err) { /* a track the session no longer has: the plots stay empty */ }
  drawHistory(state);
}

function drawHistory(state) {
  const h = state.history;
  const shown = state.lastFrame ? state.lastFrame.frame : null;
  plot($("plot-range"), h ? h.frames : [], h ? h.range : [], shown, h ? h.target : []);
  plot($("plot-bearing"), h ? h.frames : [], h ? h.bearing : [], shown, h ? h.target : []);
}

// a line over frames, orange where the track was the target, with the shown frame marked
function plot(c, xs, ys, shown, target) {
  const { g, w, h: hgt } = fitCanvas(c, 260, 70);
  if (!xs.length) return;
  const x0 = xs[0], x1 = Math.max(xs[xs.length - 1], x0 + 1);
  let lo = Math.min(...ys), hi = Math.max(...ys);
  if (hi - lo < 1e-6) { lo -= 1; hi += 1; }
  const X = (x) => 30 + ((x - x0) / (x1 - x0)) * (w - 36);
  const Y = (y) => 6 + (1 - (y - lo) / (hi - lo)) * (hgt - 18);
  g.font = "10px system-ui";
  g.fillStyle = "#888";
  g.fillText(hi.toFixed(1), 2, 10);
  g.fillText(lo.toFixed(1), 2, hgt - 12);
  g.fillText(String(x0), 30, hgt - 1);
  g.fillText(String(xs[xs.length - 1]), w - 30, hgt - 1);
  g.lineWidth = 1.5;
  for (let i = 1; i < xs.length; i++) {
    g.strokeStyle = target[i] ? "#eb5a1e" : "#5b9cf0";
    g.beginPath();
    g.moveTo(X(xs[i - 1]), Y(ys[i - 1]));
    g.lineTo(X(xs[i]), Y(ys[i]));
    g.stroke();
  }
  if (shown != null && shown >= x0 && shown <= x1) {
    g.strokeStyle = "#fff";
    g.setLineDash([2, 2]);
    g.beginPath();
    g.moveTo(X(shown), 4); g.lineTo(X(shown), hgt - 12);
    g.stroke();
  }
}

export function bindInspector(app) {
  $("btn-make-target").addEventListener("click", () => { if (app.state.selected != null) makeTarget(app, app.state.selected); });
  $("btn-release-target").addEventListener("click", () => makeTarget(app, null));
  $("btn-insp-close").addEventListener("click", () => select(app, null));
  // a click on a person in the panorama selects them; on empty ground it clears the selection
  $("pano").addEventListener("click", (e) => {
    const r = shownResult(app.state);
    const img = $("pano");
    if (!r || !img.naturalWidth) return;
    const rect = imageRect(img), box = img.getBoundingClientRect();
    const px = e.clientX - box.left - rect.x, py = e.clientY - box.top - rect.y;
    if (px < 0 || py < 0 || px > rect.w || py > rect.h) return;
    const [W, H] = r.image_size;
    select(app, trackAt(r.tracks, (px / rect.w) * W, (py / rect.h) * H, W));
  });
}
