// panotrack live view: 3D (viser, same origin through /viser/ws) beside the panorama with
// overlays. ES modules, no build step (index.html loads this one). Frame results arrive on
// /ws/tracks (stream.js); the panorama is pulled one image at a time (panorama.js, pacing.js),
// so a slow browser sees fewer images but never slows the tracker. The modules, by job:
//   api.js, pacing.js, keys.js, tracks.js, timeline.js, words.js   pure (tested in Node)
//   status.js      the banner, the figures, the timings
//   sessions.js    the session list, which one is shown, its info once a second
//   transport.js   play / step / loop / speed, the seek bar and its marks
//   controls.js    open a source, strategy, parameters
//   panorama.js    the panorama and the ring round the selected person
//   inspector.js   the selected person: figures, history plots, "make target"
//   sheets.js      legend (L) and shortcut sheet (?);  keyboard.js  the keys
// ?session=ID shows that session; ?video=NAME the session of that video (opened if none is).

import { createApi, withToken } from "./api.js";
import { bindControls, showParams } from "./controls.js";
import { bindInspector } from "./inspector.js";
import { bindKeyboard } from "./keyboard.js";
import { FIRST_RETRY_MS } from "./pacing.js";
import { bindPanorama } from "./panorama.js";
import { refreshSessions } from "./sessions.js";
import { bindSheets } from "./sheets.js";
import { $, banner } from "./status.js";
import { bindTransport } from "./transport.js";

const QUERY = new URLSearchParams(location.search);
// The token opened the page once (?token=...); the server answered with an HttpOnly cookie that
// every later request of this origin carries (images, downloads, WebSockets), so the token leaves
// the address bar and no URL carries it again (no history, no logs, no Referer). Fetches also
// send it as a header.
const TOKEN = QUERY.get("token");
if (TOKEN) {
  QUERY.delete("token");
  history.replaceState(history.state, "", location.pathname + (QUERY.size ? `?${QUERY}` : "") + location.hash);
}

// the page's one mutable object; the browser tests read it as window.__panotrack
const state = { session: null, info: null, ws: null, wsRetry: FIRST_RETRY_MS, lastFrame: null, results: new Map(),
                imgBusy: false, imgWanted: null, imgRequested: null, imgFrame: null, imgLast: -1e9, imgTimer: null,
                paused: true, framesSeen: 0, imagesShown: 0, seeking: false, pollTimer: null,
                timeline: null, timelineAt: -1e9, selected: null, history: null, historyAt: -1e9, handover: null };
window.__panotrack = state;

const app = Object.freeze({
  state,
  api: createApi(TOKEN),
  withToken: (url) => withToken(url, null), // the cookie carries it (see TOKEN above)
  wsBase: (location.protocol === "https:" ? "wss://" : "ws://") + location.host,
});

$("viser").src = "/viser/?websocket=" + encodeURIComponent(app.withToken(app.wsBase + "/viser/ws"));
bindControls(app);
bindTransport(app);
bindPanorama(app);
bindInspector(app);
bindSheets();
bindKeyboard(app);

/** The session the address asks for: ?session=ID, or the one playing ?video=NAME (else open it). */
async function wantedSession() {
  if (QUERY.get("session")) return QUERY.get("session");
  const video = QUERY.get("video");
  if (!video) return undefined;
  const list = await app.api("/api/sessions");
  const s = list.find((x) => x.video === video);
  if (s) return s.id;
  const made = await app.api("/api/sessions", { method: "POST", body: JSON.stringify({ source: video }) });
  return made.id;
}

(async function start() {
  try {
    const info = await app.api("/api/info");
    if (info.startup_error) banner("the start-up source failed: " + info.startup_error);
    showParams(info.params);
    const files = await app.api("/api/files");
    $("files").innerHTML = files.files.map((f) => `<option value="${f.name.replace(/"/g, "&quot;")}">`).join("");
    let want;
    try { want = await wantedSession(); } catch (err) { banner(`cannot open ${QUERY.get("video")}: ${err.message}`); }
    const list = await refreshSessions(app, want);
    if (!list.length && !info.startup_error) banner("no session: open a source above");
  } catch (err) {
    banner("cannot reach the server: " + err.message);
  }
})();
