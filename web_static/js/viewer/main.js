// panotrack live view: 3D (viser, same origin through /viser/ws) beside the panorama with
// overlays. ES modules, no build step (index.html loads this one). Frame results arrive on
// /ws/tracks (stream.js); the panorama is pulled one image at a time (panorama.js, pacing.js),
// so a slow browser sees fewer images but never slows the tracker. The REST client is api.js,
// the figures status.js, the session list sessions.js, the header's controls controls.js.

import { createApi, withToken } from "./api.js";
import { bindControls } from "./controls.js";
import { FIRST_RETRY_MS } from "./pacing.js";
import { bindPanorama } from "./panorama.js";
import { refreshSessions } from "./sessions.js";
import { $, banner } from "./status.js";

const TOKEN = new URLSearchParams(location.search).get("token");

// the page's one mutable object; the browser test reads it as window.__panotrack
const state = { session: null, info: null, ws: null, wsRetry: FIRST_RETRY_MS, lastFrame: null, imgBusy: false, imgWanted: null,
                imgLast: -1e9, imgTimer: null, paused: true, framesSeen: 0, imagesShown: 0, seeking: false, pollTimer: null };
window.__panotrack = state;

const app = Object.freeze({
  state,
  api: createApi(TOKEN),
  withToken: (url) => withToken(url, TOKEN),
  wsBase: (location.protocol === "https:" ? "wss://" : "ws://") + location.host,
});

$("viser").src = "/viser/?websocket=" + encodeURIComponent(app.withToken(app.wsBase + "/viser/ws"));
bindControls(app);
bindPanorama(app);

(async function start() {
  try {
    const info = await app.api("/api/info");
    if (info.startup_error) banner("the start-up source failed: " + info.startup_error);
    $("param-names").innerHTML = info.params.map((p) => `<option value="${p}=">`).join("");
    const files = await app.api("/api/files");
    $("files").innerHTML = files.files.map((f) => `<option value="${f.name.replace(/"/g, "&quot;")}">`).join("");
    const list = await refreshSessions(app);
    if (!list.length && !info.startup_error) banner("no session: open a source above");
  } catch (err) {
    banner("cannot reach the server: " + err.message);
  }
})();
