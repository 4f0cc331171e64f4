// The transport bar: play / step / loop / speed, the seek bar with its marks (target lost, ID
// changes, hand-overs, annotated keyframes) and the frame / time readout.

import { fitCanvas } from "./canvas.js";
import { $, banner, showInfo } from "./status.js";
import { marks, readout } from "./timeline.js";

const TIMELINE_MS = 2000; // the marks are re-read at most this often (each read walks every result)

export function control(app, action, value) {
  const { state } = app;
  return app.api(`/api/sessions/${state.session}/control`, { method: "POST", body: JSON.stringify({ action, value }) })
    .then((info) => { showInfo(state, info); return info; }).catch((err) => banner(err.message));
}

export function bindTransport(app) {
  const { state } = app;
  $("btn-play").addEventListener("click", () => control(app, state.info && state.info.playing ? "pause" : "play"));
  $("btn-step").addEventListener("click", () => control(app, "step", 1));
  $("btn-back").addEventListener("click", () => control(app, "step", -1));
  $("btn-loop").addEventListener("click", () => control(app, "loop", state.info && state.info.loop ? 0 : 1));
  $("speed").addEventListener("change", (e) => control(app, "speed", parseFloat(e.target.value)));
  // while the slider is dragged the readout follows it; the seek is sent on release
  $("seek").addEventListener("input", () => {
    state.seeking = true;
    const info = state.info || {};
    $("frame-no").textContent = readout(Number($("seek").value), info.frame_count, info.fps_source);
  });
  $("seek").addEventListener("change", (e) => { state.seeking = false; control(app, "seek", parseInt(e.target.value, 10)); });
  window.addEventListener("resize", () => drawMarks(state));
}

/** Re-read the session's timeline when frames were processed since the last read. */
export async function refreshTimeline(app) {
  const { state } = app;
  const info = state.info;
  if (!info || info.kind !== "recorded") return;
  const now = performance.now();
  if (state.timeline && state.timeline.processed_count === info.cached && now - state.timelineAt < 30 * TIMELINE_MS) return;
  if (now - state.timelineAt < TIMELINE_MS) return;
  state.timelineAt = now;
  try {
    state.timeline = await app.api(`/api/sessions/${state.session}/timeline`);
    drawMarks(state);
  } catch (err) { /* the session went away; the list refresh tells */ }
}

/** The strip under the seek bar: the processed part, then one tick per mark. */
export function drawMarks(state) {
  if (!$("seek-marks").clientWidth) return;
  const { g, w } = fitCanvas($("seek-marks"));
  const tl = state.timeline;
  if (!tl) return;
  const n = Math.max(tl.frame_count || (tl.processed ? tl.processed[1] + 1 : 1), 1);
  // the slider's thumb travels between its half-widths: match its ends roughly
  const x = (f) => 7 + (f / Math.max(n - 1, 1)) * (w - 14);
  if (tl.processed) {
    g.fillStyle = "#3a3f4b";
    g.fillRect(x(tl.processed[0]), 3, Math.max(1, x(tl.processed[1]) - x(tl.processed[0])), 4);
  }
  for (const m of marks(tl).reverse()) {
    g.fillStyle = m.color;
    g.fillRect(Math.round(x(m.frame)) - (m.kind === "keyframe" ? 0 : 1), m.kind === "keyframe" ? 6 : 0, m.kind === "keyframe" ? 1 : 2, m.kind === "keyframe" ? 4 : 10);
  }
}
