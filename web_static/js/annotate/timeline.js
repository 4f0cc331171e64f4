// The strip under the frame: the current person's keyframes (solid), interpolations (light) and
// out-of-view frames on the top row; after Score, tracked (green) / lost (red) below.

import { $ } from "./status.js";

export function drawTimeline(S) {
  const c = $("timeline");
  const dpr = window.devicePixelRatio || 1;
  const w = c.clientWidth, h = c.clientHeight;
  if (!w) return;
  c.width = w * dpr; c.height = h * dpr;
  const g = c.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.fillStyle = "#14171c";
  g.fillRect(0, 0, w, h);
  if (!S.meta || !S.doc) return;
  const n = S.meta.frames;
  const x = (f) => (f / n) * w;
  const fw = Math.max(1, w / n);
  for (const a of S.doc.annotations) {
    if (a.track_id !== S.track) continue;
    g.fillStyle = a.out_of_view ? "#776" : a.keyframe ? "#3d8bfd" : "rgba(154,167,255,.45)";
    g.fillRect(x(a.image_id), 0, fw, 12);
  }
  if (S.score && S.score.sequence) {
    for (const m of S.score.sequence) {
      g.fillStyle = m.status === "tracked" ? "#3ccf7a" : "#ef5b5b";
      g.fillRect(x(m.frame), 14, fw, 12);
    }
  }
  g.strokeStyle = "#fff";
  g.lineWidth = 2;
  g.strokeRect(x(S.frame) + 1, 1, Math.max(2, fw - 2), h - 2);
}

/** The frame under a click at clientX on the timeline (goFrame rounds and clamps it). */
export function frameAtClick(S, e) {
  const r = e.currentTarget.getBoundingClientRect();
  return ((e.clientX - r.left) / r.width) * S.meta.frames;
}
