// The sessions the server runs: the drop-down, which one is shown, and its info once a second.

import { connectStream } from "./stream.js";
import { $, showInfo } from "./status.js";

const POLL_MS = 1000;

/** Refill the drop-down and show `selectId` (else the active session, else the first). */
export async function refreshSessions(app, selectId) {
  const list = await app.api("/api/sessions");
  const sel = $("session");
  sel.innerHTML = "";
  for (const s of list) {
    const o = document.createElement("option");
    o.value = s.id;
    o.textContent = `${s.source} (${s.kind})`;
    sel.appendChild(o);
  }
  const pick = selectId || (list.find((s) => s.active) || list[0] || {}).id;
  if (pick) {
    sel.value = pick;
    selectSession(app, pick);
  }
  return list;
}

/** Show session `id`: its download links, its stream, and make it the one the 3D view follows. */
export function selectSession(app, id) {
  const { state } = app;
  if (state.session === id) return;
  state.session = id;
  state.lastFrame = null;
  for (const [el, ext] of [["export-jsonl", "tracks.jsonl"], ["export-viser", "recording.viser"], ["export-html", "recording.html"],
    ["export-rosbag", "rosbag.zip"]]) {
    $(el).href = app.withToken(`/api/sessions/${id}/${ext}`);
  }
  $("play-recording").href = "/viser/?playbackPath=" + encodeURIComponent(app.withToken(`/api/sessions/${id}/recording.viser`));
  app.api(`/api/sessions/${id}/control`, { method: "POST", body: JSON.stringify({ action: "activate" }) }).catch(() => {});
  connectStream(app);
  pollInfo(app);
}

async function pollInfo(app) {
  const { state } = app;
  const id = state.session;
  try {
    if (id) showInfo(state, await app.api(`/api/sessions/${id}`));
  } catch (err) { /* the session may have been deleted; the list refresh tells */ }
  clearTimeout(state.pollTimer);
  state.pollTimer = setTimeout(() => pollInfo(app), POLL_MS);
}
