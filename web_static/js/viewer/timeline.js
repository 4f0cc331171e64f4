// The transport's readout and the marks on the seek bar. Pure: no DOM.

/** Seconds as m:ss.s. */
export function clock(s) {
  if (s == null || !Number.isFinite(s)) return "–";
  const m = Math.floor(s / 60);
  return `${m}:${(s - 60 * m).toFixed(1).padStart(4, "0")}`;
}

/** "frame 120 / 449 · 0:04.0 / 0:15.0" (the last frame's number and the duration when known). */
export function readout(frame, frameCount, fps) {
  if (frame == null) return "–";
  const last = frameCount ? ` / ${frameCount - 1}` : "";
  const t = fps ? ` · ${clock(frame / fps)}` + (frameCount ? ` / ${clock(frameCount / fps)}` : "") : "";
  return `frame ${frame}${last}${t}`;
}

export const MARK_COLORS = { lost: "#ef4b4b", id_change: "#ff9a2e", handover: "#b46cff", keyframe: "#3ccf7a" };

/** The seek bar's marks from GET /api/sessions/{id}/timeline: [{frame, kind, color}], events
 *  first (they are drawn over the keyframes). */
export function marks(timeline) {
  if (!timeline) return [];
  const out = (timeline.events || []).filter((e) => e.kind in MARK_COLORS)
    .map((e) => ({ frame: e.frame, kind: e.kind, color: MARK_COLORS[e.kind] }));
  for (const f of timeline.keyframes || []) out.push({ frame: f, kind: "keyframe", color: MARK_COLORS.keyframe });
  return out;
}
