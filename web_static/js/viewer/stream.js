// /ws/tracks: the frame results of the shown session, reconnecting with back-off. The page
// subscribes with ui=1, so it also hears which person was clicked in the 3D view.

import { showInspector, select } from "./inspector.js";
import { FIRST_RETRY_MS, nextRetry } from "./pacing.js";
import { keepResult, requestImage } from "./panorama.js";
import { $, banner, showInfo, showSettingsNote, showTimings } from "./status.js";
import { readout } from "./timeline.js";

export function connectStream(app) {
  const { state } = app;
  if (state.ws) { state.ws.onclose = null; state.ws.close(); }
  const id = state.session;
  const ws = new WebSocket(app.withToken(`${app.wsBase}/ws/tracks?session=${encodeURIComponent(id)}&ui=1`));
  state.ws = ws;
  ws.onopen = () => { state.wsRetry = FIRST_RETRY_MS; };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "frame") onFrame(app, m);
    else if (m.type === "status") showInfo(state, m);
    else if (m.type === "select") select(app, m.track_id);
    else if (m.type === "error") banner(m.detail);
  };
  ws.onclose = () => {
    if (state.ws !== ws) return; // replaced by a newer connection
    setTimeout(() => { if (state.ws === ws && state.session === id) connectStream(app); }, state.wsRetry);
    state.wsRetry = nextRetry(state.wsRetry);
  };
}

function onFrame(app, m) {
  const { state } = app;
  state.lastFrame = m;
  state.framesSeen += 1;
  keepResult(state, m);
  const info = state.info || {};
  if (!state.seeking) {
    $("frame-no").textContent = readout(m.frame, info.frame_count, info.fps_source);
    $("seek").value = String(m.frame);
  }
  const target = m.tracks.find((t) => t.is_target);
  $("tracks").textContent = `${m.tracks.length} · ${target ? "#" + target.id : "none"}`;
  showTimings(m.timing_ms);
  showSettingsNote(state);
  showInspector(app);
  requestImage(app, m.frame);
}
