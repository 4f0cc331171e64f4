// The sessions the server runs: the drop-down, which one is shown, and its info once a second.

import { select } from "./inspector.js";
import { connectStream } from "./stream.js";
import { $, showInfo } from "./status.js";
import { control, refreshTimeline } from "./transport.js";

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
    await selectSession(app, pick);
  }
  return list;
}

/** Show session `id`: its links, its stream, and make it the one the 3D view follows. A
 *  recorded session nobody has played yet starts now, from its first frame: the server waits
 *  for a page (or a play request) so that nobody arrives in the middle of the video. */
export async function selectSession(app, id) {
  const { state } = app;
  if (state.session === id) return;
  state.session = id;
  state.lastFrame = null;
  state.results.clear();
  state.timeline = null;
  state.timelineAt = -1e9;
  select(app, null);
  for (const [el, ext] of [["export-jsonl", "tracks.jsonl"], ["export-viser", "recording.viser"], ["export-html", "recording.html"],
    ["export-rosbag", "rosbag.zip"]]) {
    $(el).href = app.withToken(`/api/sessions/${id}/${ext}`);
  }
  $("play-recording").href = "/viser/?playbackPath=" + encodeURIComponent(app.withToken(`/api/sessions/${id}/recording.viser`));
  let info = null;
  try {
    info = await app.api(`/api/sessions/${id}/control`, { method: "POST", body: JSON.stringify({ action: "activate" }) });
    showInfo(state, info);
    if (info.kind === "recorded" && !info.played) info = await control(app, "play");
  } catch (err) { /* the list refresh tells */ }
  annotateLink(app, info);
  connectStream(app);
  pollInfo(app);
}

/** The panel link opens the video shown here (recorded sessions of a video file). */
export function annotateLink(app, info) {
  const a = $("annotate-link");
  if (info && info.video) {
    a.href = app.withToken(`/annotate.html?video=${encodeURIComponent(info.video)}&frame=${info.frame || 0}`);
    a.textContent = `annotate ${info.video}`;
  } else {
    a.href = app.withToken("/annotate.html");
    a.textContent = "annotation panel";
  }
}

async function pollInfo(app) {
  const { state } = app;
  const id = state.session;
  try {
    if (id) {
      const info = await app.api(`/api/sessions/${id}`);
      showInfo(state, info);
      annotateLink(app, info);
      refreshTimeline(app);
    }
  } catch (err) { /* the session may have been deleted; the list refresh tells */ }
  clearTimeout(state.pollTimer);
  state.pollTimer = setTimeout(() => pollInfo(app), POLL_MS);
}
