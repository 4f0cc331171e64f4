// The header's controls: open a source, play / step / seek / speed, strategy and parameters,
// and the keyboard (space plays, arrows step).

import { refreshSessions, selectSession } from "./sessions.js";
import { $, banner, showInfo } from "./status.js";

/** "name=value" → [name, value], value a number when it reads as one; null if malformed. */
export function parseParam(text) {
  const m = /^\s*([\w.]+)\s*=\s*(.+?)\s*$/.exec(text);
  if (!m) return null;
  return [m[1], isNaN(Number(m[2])) ? m[2] : Number(m[2])];
}

export function bindControls(app) {
  const { state, api } = app;
  const session = () => `/api/sessions/${state.session}`;
  const post = (path, body) => api(path, { method: "POST", body: JSON.stringify(body) });
  const patch = (body) => api(`${session()}/config`, { method: "PATCH", body: JSON.stringify(body) });

  $("session").addEventListener("change", (e) => selectSession(app, e.target.value));

  $("open-form").addEventListener("submit", async (e) => {
    e.preventDefault();
    const source = $("source").value.trim();
    try {
      const s = await post("/api/sessions", { source: source || null, strategy: $("strategy").value });
      banner("");
      await refreshSessions(app, s.id);
    } catch (err) {
      banner("cannot open " + (source || "the default scene") + ": " + err.message);
    }
  });

  const control = (action, value) => post(`${session()}/control`, { action, value })
    .then((info) => showInfo(state, info)).catch((err) => banner(err.message));
  $("btn-play").addEventListener("click", () => control(state.info && state.info.playing ? "pause" : "play"));
  $("btn-step").addEventListener("click", () => control("step", 1));
  $("btn-back").addEventListener("click", () => control("step", -1));
  $("speed").addEventListener("change", (e) => control("speed", parseFloat(e.target.value)));
  // while the slider is dragged the frame number follows it; the seek is sent on release
  $("seek").addEventListener("input", () => { state.seeking = true; $("frame-no").textContent = $("seek").value; });
  $("seek").addEventListener("change", (e) => { state.seeking = false; control("seek", parseInt(e.target.value, 10)); });
  $("strategy").addEventListener("change", (e) =>
    patch({ strategy: e.target.value }).then((info) => showInfo(state, info)).catch((err) => banner(err.message)));
  $("param-form").addEventListener("submit", (e) => {
    e.preventDefault();
    const p = parseParam($("param").value);
    if (!p) { banner("parameter: write name=value, e.g. score_threshold=0.3"); return; }
    patch({ params: { [p[0]]: p[1] } }).then((info) => { banner(""); showInfo(state, info); }).catch((err) => banner(err.message));
  });

  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
    if (e.key === " ") { e.preventDefault(); $("btn-play").click(); }
    if (e.key === "ArrowRight") $("btn-step").click();
    if (e.key === "ArrowLeft") $("btn-back").click();
  });
}
