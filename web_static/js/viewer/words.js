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
