// What the screen calls things: plain words first, the code's (or the paper's) name beside them.
// Pure: no DOM.

// timing_ms keys of a frame result (pipeline/runner.py, pipeline/strategies.py)
const STAGES = {
  detect: "detection, all of it",
  detect_preprocess: "cutting and resizing the image",
  detect_inference: "pose model",
  detect_postprocess: "reading the model's output",
  detect_merge: "duplicate removal (people seen by two tiles)",
  detect_total: "detection, inside the strategy",
  egomotion: "robot turn estimate",
  track: "tracking (UKF + association)",
  reid: "target re-identification",
  total: "whole frame",
};

/** [words, key] for a timing key; unknown keys are shown as they are. */
export const stageName = (key) => [STAGES[key] || key, key];

/** The 3D view's counters as a sentence. */
export function sceneSentence(updates, skipped, ms) {
  const each = Number.isFinite(ms) ? `, ${ms.toFixed(1)} ms each` : "";
  if (!skipped) return `${updates} frames drawn${each}`;
  return `${updates} frames drawn${each}; ${skipped} not drawn because a newer one had already arrived (the 3D view keeps up with the newest frame)`;
}

const settingsText = (r) => `${r.strategy}` + (Object.keys(r.params || {}).length
  ? ", " + Object.entries(r.params).map(([k, v]) => `${k}=${v}`).join(", ") : ", defaults");

/** The settings revision that tracked `frame`, from a session's settings_runs [[f0, f1, rev]]. */
export function revisionOf(runs, frame) {
  const run = (runs || []).find(([f0, f1]) => frame >= f0 && frame <= f1);
  return run ? run[2] : null;
}

/** A plain sentence when the frame shown was tracked with other settings than the ones chosen
 *  now (GET /api/sessions/{id}: settings, settings_runs), else "". */
export function settingsNote(info, frame) {
  if (!info || !info.settings || frame == null) return "";
  const rev = revisionOf(info.settings_runs, frame);
  const now = info.settings.length - 1;
  if (rev == null || rev === now) return "";
  const from = info.settings[now].from_frame;
  return `Frame ${frame} was tracked with ${settingsText(info.settings[rev])}. Your settings (${settingsText(info.settings[now])}) ` +
    (from == null ? "apply to the next frame tracked." : `apply from frame ${from} on.`);
}
