// The header's controls: open a source, the strategy and the run-time parameters.

import { refreshSessions, selectSession } from "./sessions.js";
import { $, banner, showInfo } from "./status.js";

/** "name=value" → [name, value], value a number when it reads as one; null if malformed. */
export function parseParam(text) {
  const m = /^\s*([\w.]+)\s*=\s*(.+?)\s*$/.exec(text);
  if (!m) return null;
  return [m[1], isNaN(Number(m[2])) ? m[2] : Number(m[2])];
}

/** Fill the parameter box's suggestions and the list under "parameters you can set" from
 *  GET /api/info's params: [{name, default, description, range}]. */
export function showParams(params) {
  $("param-names").innerHTML = "";
  const list = $("param-list");
  list.innerHTML = "";
  for (const p of params) {
    const o = document.createElement("option");
    o.value = `${p.name}=${p.default}`;
    $("param-names").appendChild(o);
    const tr = list.insertRow();
    tr.insertCell().textContent = `${p.name} = ${p.default}`;
    tr.insertCell().textContent = (p.description || "") + (p.range ? ` (${p.range})` : "");
  }
  const example = params.find((p) => p.name === "score_threshold") || params[0];
  if (example) $("param").placeholder = `${example.name}=${example.default}`;
}

export function bindControls(app) {
  const { state, api } = app;
  const patch = (body) => api(`/api/sessions/${state.session}/config`, { method: "PATCH", body: JSON.stringify(body) });

  $("session").addEventListener("change", (e) => selectSession(app, e.target.value));

  $("open-form").addEventListener("submit", async (e) => {
    e.preventDefault();
    const source = $("source").value.trim();
    try {
      const s = await api("/api/sessions", { method: "POST", body: JSON.stringify({ source: source || null, strategy: $("strategy").value }) });
      banner("");
      await refreshSessions(app, s.id);
    } catch (err) {
      banner("cannot open " + (source || "the default scene") + ": " + err.message);
    }
  });

  $("strategy").addEventListener("change", (e) =>
    patch({ strategy: e.target.value }).then((info) => showInfo(state, info)).catch((err) => banner(err.message)));
  $("param-form").addEventListener("submit", (e) => {
    e.preventDefault();
    const p = parseParam($("param").value);
    if (!p) { banner(`parameter: write name=value, e.g. ${$("param").placeholder}`); return; }
    patch({ params: { [p[0]]: p[1] } }).then((info) => { banner(""); showInfo(state, info); }).catch((err) => banner(err.message));
  });
}
