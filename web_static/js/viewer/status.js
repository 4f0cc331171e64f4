// The live view's status: the banner, the session's figures and the per-stage timings.

import { readout } from "./timeline.js";
import { sceneSentence, settingsNote, stageName } from "./words.js";

export const $ = (id) => document.getElementById(id);

export function banner(msg) {
  const b = $("banner");
  b.hidden = !msg;
  b.textContent = msg || "";
}

/** Show a session's info (GET /api/sessions/{id}, or a status message on /ws/tracks); ignores
 *  the info of a session that is no longer the one shown. */
export function showInfo(state, info) {
  if (!info || info.id !== state.session) return;
  state.info = info;
  state.paused = !info.playing;
  const pill = $("state");
  pill.textContent = info.state;
  pill.className = "pill " + info.state;
  $("message").textContent = info.message || "";
  $("fps").textContent = `${info.fps.toFixed(1)} frames/s`;
  $("process-ms").textContent = `${info.process_ms.toFixed(1)} ms`;
  $("server-ms").textContent = `${info.server_ms.toFixed(2)} ms`;
  $("dropped").textContent = info.kind === "live" ? `${info.dropped} (reconnects ${info.reconnects})` : "–";
  $("btn-play").textContent = info.playing ? "❚❚" : "▶";
  $("btn-loop").setAttribute("aria-pressed", String(!!info.loop));
  $("scene").textContent = sceneSentence(info.scene_updates, info.scene_skipped, info.scene_ms);
  $("params").textContent = Object.entries(info.params).map(([k, v]) => `${k}=${v}`).join(", ") || "defaults";
  const recorded = info.kind === "recorded"; // a live source cannot step, seek, loop or change speed
  for (const id of ["btn-back", "btn-step", "seek", "speed", "btn-loop"]) $(id).disabled = !recorded;
  if (recorded) {
    const max = info.frame_count ? info.frame_count - 1 : Math.max(info.cached - 1, 0);
    $("seek").max = String(max);
    if (!state.seeking && info.frame !== null) $("seek").value = String(info.frame);
  }
  if (!state.seeking) $("frame-no").textContent = readout(info.frame, info.frame_count, info.fps_source);
  if (document.activeElement !== $("strategy")) $("strategy").value = info.strategy;
  showSettingsNote(state);
}

/** Say plainly when the frame shown came from other settings than the controls show. */
export function showSettingsNote(state) {
  const text = settingsNote(state.info, state.lastFrame ? state.lastFrame.frame : null);
  $("settings-note").hidden = !text;
  $("settings-note").textContent = text;
}

export function showTimings(timing) {
  const body = $("timings").querySelector("tbody");
  body.innerHTML = "";
  for (const [k, v] of Object.entries(timing || {})) {
    const tr = document.createElement("tr");
    tr.innerHTML = `<td></td><td>${Number(v).toFixed(1)}</td>`;
    const [words, key] = stageName(k);
    tr.firstChild.textContent = words; // a stage name is text, never markup
    tr.firstChild.title = key;
    body.appendChild(tr);
  }
}
