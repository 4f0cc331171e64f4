// /ws/tracks: the frame results of the shown session, reconnecting with back-off.

import { FIRST_RETRY_MS, nextRetry } from "./pacing.js";
import { requestImage } from "./panorama.js";
import { $, banner, showInfo, showTimings } from "./status.js";

export function connectStream(app) {
  const { state } = app;
  if (state.ws) { state.ws.onclose = null; state.ws.close(); }
  const id = state.session;
  const ws = new WebSocket(app.withToken(`${app.wsBase}/ws/tracks?session=${encodeURIComponent(id)}`));
  state.ws = ws;
  ws.onopen = () => { state.wsRetry = FIRST_RETRY_MS; };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "frame") onFrame(app, m);
    else if (m.type === "status") showInfo(state, m);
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
  $("frame-no").textContent = String(m.frame);
  if (!state.seeking) $("seek").value = String(m.frame);
  const target = m.tracks.find((t) => t.is_target);
  $("tracks").textContent = `${m.tracks.length} · ${target ? "#" + target.id : "none"}`;
  showTimings(m.timing_ms);
  requestImage(app, m.frame);
}
