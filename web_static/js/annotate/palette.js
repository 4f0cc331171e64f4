// Colours of people on the canvas, the timeline and the lists. Pure.

import { mod } from "./cylinder.js";

const COLORS = ["#3d8bfd", "#3ccf7a", "#ff8a3d", "#b46cff", "#28c7d9", "#ff5c8a", "#a3d14b", "#e06c3c"];
export const TARGET_COLOR = "#ffc83d";
export const PROPOSAL_COLOR = "#ff6ad5";

/** The target is gold (the browser test looks for it); others cycle through COLORS by track ID. */
export function colorOf(doc, track) {
  if (doc && track === doc.target_track_id) return TARGET_COLOR;
  return COLORS[mod(track, COLORS.length)];
}
