// panotrack annotation panel: click neck and ankles on 360° frames, every change saved at once.
// ES modules, no build step (annotate.html loads this one). The modules, by job:
//   state.js        the one mutable object S every module below is handed
//   document.js     the annotation document and ops on it      ┐
//   edits.js        the user's edits as ops                     │ pure: no DOM,
//   history.js      undo / redo                                 │ tested in Node
//   cylinder.js     the view transform on the 360° cylinder     │ (tests/js)
//   keymap.js       keys → actions                              │
//   save-queue.js   PUT queue with 409 replay                   │
//   api.js          the REST client                             │
//   palette.js      people's colours                            ┘
//   viewport.js, canvas-view.js, timeline.js, side-panel.js, score-panel.js, status.js: the view
//   editing.js, navigation.js, tracker-tools.js: the actions; input.js, toolbar.js: their wiring
// `app` is the context the actions get: the state, the server, the save queue, the canvas and
// render(). It is built once here and never changes.

import { createApi } from "./api.js";
import { drawFrame } from "./canvas-view.js";
import { bindKeyboard, bindPointer } from "./input.js";
import { goFrame, loadVideoList, openVideo } from "./navigation.js";
import { createSaveQueue } from "./save-queue.js";
import { updateSide } from "./side-panel.js";
import { createState } from "./state.js";
import { $, setStatus } from "./status.js";
import { STEP_KEY, bindToolbar } from "./toolbar.js";
import { imageAt, screenAt } from "./viewport.js";

const S = createState();
// As in the live view (js/viewer/main.js): the token opened the page, the HttpOnly cookie the
// server set then carries it; it leaves the address bar and no URL carries it again.
const QUERY = new URLSearchParams(location.search);
const TOKEN = null;
if (QUERY.get("token")) {
  QUERY.delete("token");
  history.replaceState(history.state, "", location.pathname + (QUERY.size ? `?${QUERY}` : "") + location.hash);
}
const api = createApi(TOKEN);

// one redraw per animation frame, however many changes asked for it
function render() {
  if (S.renderQueued) return;
  S.renderQueued = true;
  requestAnimationFrame(() => { S.renderQueued = false; drawFrame(S, app.canvas); updateSide(app); });
}

const app = Object.freeze({
  S, api, render, token: TOKEN,
  canvas: $("canvas"),
  save: createSaveQueue(S, api, { status: setStatus, render }),
});

bindPointer(app);
bindKeyboard(app);
bindToolbar(app);

// for the browser tests and the console: the state and the view transform
window.panel = {
  state: S,
  toImage: (sx, sy) => imageAt(S, sx, sy),
  toScreen: (u, v, k = 0) => screenAt(S, u, v, k),
  idle: () => app.save.idle(),
  openVideo: (name, frame = 0) => openVideo(app, name, frame),
  goFrame: (f) => goFrame(app, f),
};

(async function start() {
  const saved = Number(localStorage.getItem(STEP_KEY));
  if (saved > 0) { S.step = saved; $("step-input").value = saved; }
  let listing;
  try {
    listing = await loadVideoList(app);
  } catch (e) {
    setStatus(`cannot list videos: ${e.message}`, "error");
    return;
  }
  const { videos, data_dirs: dirs } = listing;
  const q = new URLSearchParams(location.search);
  // the video asked for, else the one the live view is showing, else the first
  const name = q.get("video") || ((videos.find((v) => v.active) || videos[0] || {}).name);
  if (!name) {
    $("empty-dirs").textContent = (dirs || []).join(", ") || "the data folders";
    $("empty").hidden = false;
    setStatus("no video yet: see the note on the left", "");
    window.panel.ready = true;
    return;
  }
  await openVideo(app, name, Number(q.get("frame") || 0));
  window.panel.ready = true;
})();
